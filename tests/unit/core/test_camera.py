"""Camera-occlusion relation: closed-form values and gradients vs central differences.

Gradient tolerance as in test_navfn (h = 1e-6, |error| <= 1e-6 (1 + |g|)): differences of
O(1) smooth functions; any sign/term error is O(|g|).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core import se3
from companion.core.camera import CameraParams, CameraParamsError, camera_beta, camera_log_factor

H = 1e-6
CP = CameraParams()


def test_beta_closed_form_is_cos_alpha_minus_cos_angle():
    """beta_cam = cos(alpha) - cos(angle between boresight and the neighbour) (PAPER_NOTES 5)."""
    R = se3.so3_exp(np.array([0.0, 0.0, 0.7]))
    q = np.array([1.0, 2.0, -3.0])
    for ang in (0.0, 0.3, math.pi / 4, 1.2, math.pi):
        d = R @ np.array([math.cos(ang), math.sin(ang), 0.0]) * 4.0
        beta, *_ = camera_beta(R[None], q[None], (q + d)[None, None], np.array([1.0, 0, 0]), CP.half_angle_rad)
        assert abs(beta[0, 0] - (math.cos(CP.half_angle_rad) - math.cos(ang))) < 1e-12
    # zero on the cone's edge
    d = R @ np.array([math.cos(CP.half_angle_rad), math.sin(CP.half_angle_rad), 0.0]) * 4.0
    beta, *_ = camera_beta(R[None], q[None], (q + d)[None, None], np.array([1.0, 0, 0]), CP.half_angle_rad)
    assert abs(beta[0, 0]) < 1e-12


def test_factor_values():
    """phi = floor on the boresight within fade_start, 1 outside the cone + margin, 1 beyond range."""
    R, q = np.eye(3), np.zeros(3)
    nbr = np.array([[[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [CP.range_m + 0.1, 0.0, 0.0], [-5.0, 0.0, 0.0]]])
    lphi, _, _ = camera_log_factor(R[None], q[None], nbr, np.ones((1, 4), bool), CP)
    np.testing.assert_allclose(np.exp(lphi[0]), [CP.floor, 1.0, 1.0, 1.0], atol=1e-14)
    # invalid neighbours are neutral
    lphi, g1, g2 = camera_log_factor(R[None], q[None], nbr, np.zeros((1, 4), bool), CP)
    assert np.all(lphi == 0) and np.all(g1 == 0) and np.all(g2 == 0)
    # strictly inside the cone: 0 < phi < 1 and lower than at a wider angle
    inner = np.array([[[5.0, 1.0, 0.0], [5.0, 3.0, 0.0]]])
    lphi, _, _ = camera_log_factor(R[None], q[None], inner, np.ones((1, 2), bool), CP)
    assert CP.floor < np.exp(lphi[0, 0]) < np.exp(lphi[0, 1]) < 1.0


@given(st.integers(min_value=0, max_value=2**31 - 1))
@settings(max_examples=60, deadline=None)
def test_factor_gradients(seed):
    """d log phi / d omega (left-trivialized) and d/dq vs central differences."""
    rng = np.random.default_rng(seed)
    R = se3.so3_exp(rng.normal(size=3))
    q = rng.normal(size=3)
    # neighbours around the boresight at 2..16 m so that cone, edge and range fade all appear
    dirs = R @ (np.array([1.0, 0, 0]) + rng.normal(size=(5, 3)) * 0.6).T
    dirs = (dirs / np.linalg.norm(dirs, axis=0)).T
    nbr = q + dirs * rng.uniform(2.0, 16.0, size=(5, 1))
    valid = np.ones((1, 5), bool)
    _, g_rot, g_q = camera_log_factor(R[None], q[None], nbr[None], valid, CP)
    f = lambda R_, q_: camera_log_factor(R_[None], q_[None], nbr[None], valid, CP)[0][0]  # noqa: E731
    for k in range(6):
        e = np.zeros(6)
        e[k] = H
        Rp, qp = se3.right_perturb(R, q, e)
        Rm, qm = se3.right_perturb(R, q, -e)
        fd = (f(Rp, qp) - f(Rm, qm)) / (2 * H)
        an = g_rot[0, :, k] if k < 3 else (R.T @ g_q[0].T)[k - 3]
        np.testing.assert_allclose(an, fd, atol=1e-6 * (1 + np.abs(an).max()))


def test_params_validation():
    """Typed errors for impossible cones."""
    with pytest.raises(CameraParamsError):
        CameraParams(half_angle_rad=2.0)
    with pytest.raises(CameraParamsError):
        CameraParams(fade_start_m=20.0, range_m=15.0)
    with pytest.raises(CameraParamsError):
        CameraParams(floor=0.0)

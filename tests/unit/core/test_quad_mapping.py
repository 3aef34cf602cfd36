"""Quadrotor mapping: quaternion conversions against scipy, the law -> attitude + thrust map
against closed forms, and the heading's gradient flow against finite differences of psi."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from companion.core import navfn
from companion.core.quad_mapping import (
    QuadParams,
    attitude_from_force,
    law_to_quad,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    thrust_to_normalized,
)
from companion.units import G0_M_S2

quats = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 1e-3)


@settings(max_examples=300, deadline=None)
@given(quats)
def test_quaternion_conversions_match_scipy(v):
    # Reference: scipy's Rotation (scalar-last order); both are exact up to round-off (1e-12).
    q = np.array(v) / np.linalg.norm(v)
    R_ref = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    np.testing.assert_allclose(matrix_from_quat_wxyz(q), R_ref, atol=1e-12)
    qq = quat_wxyz_from_matrix(R_ref)
    x, y, z, w = Rotation.from_matrix(R_ref).as_quat()
    ref = np.array([w, x, y, z]) * (1 if w >= 0 else -1)
    if abs(ref[0]) < 1e-9:  # w = 0: q and -q are the same rotation with w >= 0 on both
        assert min(np.abs(qq - ref).max(), np.abs(qq + ref).max()) < 1e-9
    else:
        np.testing.assert_allclose(qq, ref, atol=1e-9)


def test_attitude_from_force_aligns_thrust_axis_and_heading():
    # Closed form: body z = -F/|F| and the body x axis lies in the vertical plane of the heading.
    rng = np.random.default_rng(3)
    for _ in range(50):
        F = rng.normal(size=3) + np.array([0, 0, -15.0])
        yaw = rng.uniform(-math.pi, math.pi)
        q, T = attitude_from_force(F, yaw)
        R = matrix_from_quat_wxyz(q)
        np.testing.assert_allclose(R[:, 2], -F / np.linalg.norm(F), atol=1e-12)
        assert T == pytest.approx(np.linalg.norm(F), rel=1e-12)
        assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(yaw, abs=1e-9)


def test_law_force_is_m_R_u_and_tilt_limit():
    # Closed form: F = m R u_lin (NED), within the tilt cone; beyond it the vertical part kept.
    p = QuadParams(max_tilt_rad=math.radians(30))
    m = 1.3
    R = Rotation.from_euler("zyx", [0.7, 0.05, -0.03]).as_matrix()
    u = R.T @ np.array([1.0, -0.5, -G0_M_S2])  # small horizontal demand, hover
    sp = law_to_quad(R, u, np.zeros(3), m, 10.0, p)
    np.testing.assert_allclose(sp.force_ned_n, m * (R @ u), atol=1e-12)
    assert not sp.tilt_limited
    u_big = R.T @ np.array([20.0, 0.0, -G0_M_S2])
    sp = law_to_quad(R, u_big, np.zeros(3), m, 10.0, p)
    assert sp.tilt_limited
    F = sp.force_ned_n
    assert -F[2] == pytest.approx(m * G0_M_S2)
    assert math.atan2(np.hypot(F[0], F[1]), -F[2]) == pytest.approx(math.radians(30), abs=1e-12)
    # a downward demand still leaves the minimum thrust upward
    sp = law_to_quad(R, R.T @ np.array([0.0, 0.0, 5.0]), np.zeros(3), m, 10.0, p)
    assert -sp.force_ned_n[2] == pytest.approx(p.min_thrust_frac * m * G0_M_S2)


def test_heading_flow_decreases_psi():
    # Reference: a central finite difference of psi along a rotation about NED down. The yaw
    # rate the mapping commands must have the opposite sign of d psi / d yaw (gradient flow).
    nav = navfn.NavParams(camera=None)
    q = np.array([1.0, 2.0, -5.0])
    R_d = np.eye(3)
    for yaw in (-2.0, -0.4, 0.3, 1.5):
        R = Rotation.from_euler("z", yaw).as_matrix()
        psi, dpsi = navfn.potential(R, q, R_d, q, np.zeros((0, 3)), nav), navfn.gradient(R, q, R_d, q, np.zeros((0, 3)), nav)[0]
        h = 1e-6
        fd = (navfn.potential(Rotation.from_euler("z", yaw + h).as_matrix(), q, R_d, q, np.zeros((0, 3)), nav)
              - navfn.potential(Rotation.from_euler("z", yaw - h).as_matrix(), q, R_d, q, np.zeros((0, 3)), nav)) / (2 * h)
        sp = law_to_quad(R, R.T @ np.array([0, 0, -G0_M_S2]), dpsi[:3], 1.3, 50.0, QuadParams())
        assert np.sign(sp.yaw_rate_rad_s) == -np.sign(fd)
        assert psi > 0


def test_yaw_setpoint_stays_near_measured_heading():
    p = QuadParams(max_yaw_lead_rad=0.2)
    R = np.eye(3)
    sp = law_to_quad(R, np.array([0, 0, -G0_M_S2]), np.array([0, 0, -1.0]), 1.3, 50.0, p)
    assert sp.yaw_sp_rad == pytest.approx(0.2)


def test_thrust_normalization_through_hover_throttle():
    # Closed form: hover thrust m g maps to MPC_THR_HOVER exactly.
    assert thrust_to_normalized(1.3 * G0_M_S2, 1.3, 0.42) == pytest.approx(0.42)


def test_yaw_setpoint_is_proportional_to_the_gradient_without_memory():
    """Heading setpoint = measured + T x (-yaw_gain dpsi . R^T e3), written out here: no
    integrator (the same inputs give the same setpoint whatever came before; the integrating
    form wound up against PX4's slow yaw loop), and the lead is the rate times T."""
    p = QuadParams()
    R = Rotation.from_euler("z", 0.3).as_matrix()
    dpsi = np.array([0.0, 0.0, 0.01])
    sp1 = law_to_quad(R, R.T @ np.array([0, 0, -G0_M_S2]), dpsi, 1.3, 50.0, p)
    sp2 = law_to_quad(R, R.T @ np.array([0, 0, -G0_M_S2]), dpsi, 1.3, 50.0, p)
    rate = -50.0 * float(dpsi @ R[2, :])
    assert sp1.yaw_rate_rad_s == pytest.approx(rate)
    assert sp1.yaw_sp_rad == pytest.approx(0.3 + rate * p.yaw_lead_time_s) == sp2.yaw_sp_rad
    w, x, y, z = sp1.quat_wxyz
    assert Rotation.from_quat([x, y, z, w]).as_euler("ZYX")[0] == pytest.approx(sp1.yaw_sp_rad, abs=1e-9)

"""Outer loop and thrust mapping.

References: closed forms (hover trim T = m g; R(q)·(−T e3) equals the requested force), and
the linear double integrator a = u, whose closed loop with these gains is stable with
known poles, so a step settles to the target.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from companion.core.position_control import (
    PositionGains,
    Reference,
    min_jerk_segment,
    position_control_step,
)
from companion.core.quad_mapping import attitude_from_force, matrix_from_quat_wxyz, thrust_to_normalized
from companion.units import G0_M_S2

M = 1.3


def test_hover_trim():
    cmd, integ = position_control_step(
        np.zeros(3), np.zeros(3), Reference(pos_ned_m=np.zeros(3)), np.zeros(3), 0.02, M, PositionGains()
    )
    assert_allclose(cmd.thrust_n, M * G0_M_S2, rtol=1e-12)
    assert_allclose(integ, 0.0)
    assert_allclose(thrust_to_normalized(cmd.thrust_n, M, 0.42), 0.42, rtol=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-20, 20), st.floats(-20, 20), st.floats(-30, -1.0), st.floats(-np.pi, np.pi)
)
def test_attitude_delivers_force(fx, fy, fz, yaw):
    f = np.array([fx, fy, fz])
    q, T = attitude_from_force(f, yaw)
    R = matrix_from_quat_wxyz(q)
    assert_allclose(R @ np.array([0.0, 0.0, -T]), f, atol=1e-9)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12


def test_tilt_limit_keeps_vertical_component():
    gains = PositionGains(max_tilt_rad=0.3)
    cmd, _ = position_control_step(
        np.array([50.0, 0, 0]), np.zeros(3), Reference(pos_ned_m=np.zeros(3)), np.zeros(3), 0.02, M, gains
    )
    f = cmd.force_ned_n
    tilt = np.arctan2(np.linalg.norm(f[:2]), -f[2])
    assert tilt <= 0.3 + 1e-12


def test_closed_loop_double_integrator_settles():
    """Point mass a = F/m + g e3 under the controller: a 5 m climb settles within 2 cm in 10 s."""
    p, v, integ = np.zeros(3), np.zeros(3), np.zeros(3)
    target = np.array([1.0, -2.0, -5.0])
    dt = 0.01
    for _ in range(1000):
        cmd, integ = position_control_step(p, v, Reference(pos_ned_m=target), integ, dt, M, PositionGains())
        a = cmd.force_ned_n / M + np.array([0, 0, G0_M_S2])
        v = v + a * dt
        p = p + v * dt
    assert np.linalg.norm(p - target) < 0.02


def test_min_jerk_endpoints_and_derivatives():
    p0, p1, T = np.zeros(3), np.array([0, 0, -5.0]), 5.0
    assert_allclose(min_jerk_segment(p0, p1, T, 0.0)[0], p0)
    assert_allclose(min_jerk_segment(p0, p1, T, T)[0], p1)
    # central differences of position give the velocity (O(h²) error, h = 1e-4 s)
    h, t = 1e-4, 1.7
    pp, pm = min_jerk_segment(p0, p1, T, t + h)[0], min_jerk_segment(p0, p1, T, t - h)[0]
    assert_allclose((pp - pm) / (2 * h), min_jerk_segment(p0, p1, T, t)[1], atol=1e-6)
    vp, vm = min_jerk_segment(p0, p1, T, t + h)[1], min_jerk_segment(p0, p1, T, t - h)[1]
    assert_allclose((vp - vm) / (2 * h), min_jerk_segment(p0, p1, T, t)[2], atol=1e-6)

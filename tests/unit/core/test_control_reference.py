"""The law's moving-reference mode: yield, catch-up, descent funnel, tie-break side, theta.

References: closed forms written here (straight-line closest approach, the smoothstep
clearance, the damping identity D (v - v_cmd) of the module docstring), and the geometry
of the encounters (which side a neighbour passes on). Each term is isolated by flying the
law twice with the term on and off and comparing the difference with its closed form;
the other terms cancel exactly in that difference (tolerance 1e-9 on O(1) terms).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from companion.core import control as ctl
from companion.core import navfn

NAV = navfn.NavParams(camera=None)
CTRL = ctl.ControlParams()
I3 = np.eye(3)
ZERO = np.zeros(3)


def _smooth(t: float) -> float:
    t = min(max(t, 0.0), 1.0)
    return t * t * (3 - 2 * t)


def _law(q, v, q_ref, v_ref, nbr=np.zeros((0, 3)), nbr_vel=np.zeros((0, 3)), ctrl=CTRL, a_ref=ZERO):
    """Level attitude (R = I, so body = NED), at rest in rotation."""
    return ctl.control_law(I3[None], np.asarray(q, float)[None], ZERO[None], np.asarray(v, float)[None], I3[None],
                           np.asarray(q_ref, float)[None], np.asarray(nbr, float)[None],
                           np.asarray(nbr_vel, float)[None], NAV, ctrl, ref_vel_ned=np.asarray(v_ref, float)[None],
                           ref_acc_ned=np.asarray(a_ref, float)[None])


def test_closest_approach_closed_forms():
    """Head-on with a 1 m offset: closest at t = 20/10 = 2 s, offset (0, 1, 0); a receding
    neighbour counts at its current offset; the horizon cuts the prediction off."""
    q, v = np.zeros((1, 3)), np.array([[5.0, 0, 0]])
    nbr = np.array([[[20.0, 1.0, 0.0], [-5.0, 0.0, 0.0]]])
    vel = np.array([[[-5.0, 0, 0], [-2.0, 0, 0]]])
    d, closing = ctl.closest_approach(q, v, nbr, vel, 3.0)
    np.testing.assert_allclose(d[0, 0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(d[0, 1], [-5.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(closing[0], [10.0 * 20 / np.hypot(20, 1), -7.0], atol=1e-12)
    d1, _ = ctl.closest_approach(q, v, nbr, vel, 1.0)
    np.testing.assert_allclose(d1[0, 0], [10.0, 1.0, 0.0], atol=1e-12)


def test_parallel_traffic_keeps_full_feed_forward():
    """Two agents flying side by side 5 m apart at the same velocity never close in: the
    predicted clearance is 5 m > r_i + r_j + margin = 3 m, so s = 1 (the earlier yield from
    G_rel gave S((0.508 - 0.3)/0.7) = 0.20 here and made parallel hops late)."""
    v = np.array([[4.0, 0, 0]])
    s = ctl.approach_clearance(np.zeros((1, 3)), v, np.array([[[0.0, 5.0, 0.0]]]), v[:, None], NAV, CTRL)
    assert s[0] == 1.0
    G = navfn.G_value(I3, ZERO, np.array([[0.0, 5.0, 0.0]]), NAV)
    assert _smooth((G - NAV.x_threshold) / (1 - NAV.x_threshold)) < 0.25


@pytest.mark.parametrize("miss_m", [1.6, 2.0, 2.5, 2.9])
def test_clearance_is_the_smoothstep_of_the_predicted_miss(miss_m):
    """s = S((d_ca - 2 r)/margin) for one approaching neighbour, written out here."""
    s = ctl.approach_clearance(np.zeros((1, 3)), np.array([[3.0, 0, 0]]), np.array([[[3.0, miss_m, 0.0]]]),
                               np.array([[[-3.0, 0, 0]]]), NAV, CTRL)
    assert s[0] == pytest.approx(_smooth((miss_m - 2 * NAV.radius_m) / CTRL.yield_margin_m), abs=1e-12)


def test_catch_up_is_damping_towards_the_reference_point():
    """Free space, at rest 3 m behind a reference at rest: the catch-up adds D k e
    (= 2.5 x 0.5 x 3 = 3.75 m/s^2 along e) to the translational demand and nothing else."""
    on = _law(ZERO, ZERO, [3.0, 0, 0], ZERO)
    off = _law(ZERO, ZERO, [3.0, 0, 0], ZERO, ctrl=dataclasses.replace(CTRL, catchup_gain_1_s=0.0))
    dd = on.u[0] - off.u[0]
    np.testing.assert_allclose(dd, [0, 0, 0, CTRL.damping_lin_1_s * CTRL.catchup_gain_1_s * 3.0, 0, 0], atol=1e-9)


def test_catch_up_never_asks_beyond_the_airframe_speed():
    """Flying with a reference at 6 m/s, 10 m behind it: v_ref + sat(k e, 4) = 10 m/s is
    capped at max_speed_m_s = 8 m/s, so the damping target adds only 2 m/s: D x 2 on top
    of the catch-up-free law (both below the actuator limit)."""
    v = [6.0, 0, 0]
    on = _law(ZERO, v, [10.0, 0, 0], v)
    off = _law(ZERO, v, [10.0, 0, 0], v, ctrl=dataclasses.replace(CTRL, catchup_gain_1_s=0.0))
    assert not on.saturated[0] and not off.saturated[0]
    np.testing.assert_allclose(on.u[0, 3] - off.u[0, 3], CTRL.damping_lin_1_s * (8.0 - 6.0), atol=1e-9)


def test_descent_towards_the_ground_is_funnelled():
    """At 0.5 m above the ground with the reference descending at 3 m/s, the damping target
    descends at most land_speed + slope h = 0.7 + 0.5 = 1.2 m/s: the demand differs from
    the unfunnelled law by D (3 - 1.2) upwards (NED z), and not at all at 20 m."""
    ctrl_free = dataclasses.replace(CTRL, ground_ned_z_m=None, catchup_gain_1_s=0.0)
    ctrl = dataclasses.replace(CTRL, catchup_gain_1_s=0.0)
    low = _law([0, 0, -0.5], ZERO, [0, 0, -0.5], [0, 0, 3.0], ctrl=ctrl).u[0] - \
        _law([0, 0, -0.5], ZERO, [0, 0, -0.5], [0, 0, 3.0], ctrl=ctrl_free).u[0]
    np.testing.assert_allclose(low, [0, 0, 0, 0, 0, -CTRL.damping_lin_1_s * (3.0 - 1.2)], atol=1e-9)
    high = _law([0, 0, -20], ZERO, [0, 0, -20], [0, 0, 3.0], ctrl=ctrl).u[0] - \
        _law([0, 0, -20], ZERO, [0, 0, -20], [0, 0, 3.0], ctrl=ctrl_free).u[0]
    np.testing.assert_allclose(high, 0.0, atol=1e-12)


@pytest.mark.parametrize("off_m, limit_m_s", [(0.5, 0.7 * 0.5 + 0.5), (1.0, 0.5), (2.0, 0.5)])
def test_descent_waits_for_the_landing_point(off_m, limit_m_s):
    """Off the reference point by off_m horizontally, the land-speed part of the funnel shrinks
    by 1 - off_m/land_align_m (1 m; floor 0): at 0.5 m height the descent is at most
    0.7 (1 - off_m) + 0.5 m/s, and at 1 m or more only the height term, 0.5 m/s."""
    ctrl_free = dataclasses.replace(CTRL, ground_ned_z_m=None, catchup_gain_1_s=0.0)
    ctrl = dataclasses.replace(CTRL, catchup_gain_1_s=0.0)
    q, q_ref = [0.0, 0.0, -0.5], [off_m, 0.0, -0.5]
    diff = _law(q, ZERO, q_ref, [0, 0, 3.0], ctrl=ctrl).u[0] - _law(q, ZERO, q_ref, [0, 0, 3.0], ctrl=ctrl_free).u[0]
    np.testing.assert_allclose(diff, [0, 0, 0, 0, 0, -CTRL.damping_lin_1_s * (3.0 - limit_m_s)], atol=1e-9)


def _tiebreak_ned(q, v, q_ref, v_ref, nbr, nbr_vel):
    on = _law(q, v, q_ref, v_ref, nbr, nbr_vel)
    off = _law(q, v, q_ref, v_ref, nbr, nbr_vel, ctrl=dataclasses.replace(CTRL, tiebreak_m_s2=0.0))
    return on.u[0, 3:] - off.u[0, 3:]  # R = I: body = NED


@pytest.mark.parametrize("offset_m", [-1.5, -0.8, 0.0, 0.8, 1.5])
def test_head_on_pair_evades_apart_whichever_side_they_start(offset_m):
    """Head-on at 6 m/s each, 10 m apart, the second agent ``offset_m`` east of the first's
    line (east = the first one's right when flying north). Whatever the offset, both
    agents' tie-breaks push them apart across the line: a_tb_i . (p_i - p_j)_east > 0 for
    both, and at offset 0 both keep right (PAPER_NOTES 7's saddle). Keep-right alone pushes
    a pair that starts on the "wrong" sides (offset > 0 here) through each other, the
    1.08 m pass measured at the paper's q7 before the side rule."""
    p1, p2 = np.array([0.0, 0.0, -5.0]), np.array([10.0, offset_m, -5.0])
    v1, v2 = np.array([6.0, 0, 0]), np.array([-6.0, 0, 0])
    a1 = _tiebreak_ned(p1, v1, p1 + [3, 0, 0], v1, p2[None], v2[None])
    a2 = _tiebreak_ned(p2, v2, p2 - [3, 0, 0], v2, p1[None], v1[None])
    east_gap = p1[1] - p2[1]
    if offset_m == 0.0:
        assert a1[1] > 0 and a2[1] < 0  # each to its own right: 1 east, 2 west
    else:
        assert a1[1] * east_gap > 0 and a2[1] * -east_gap > 0
    assert abs(a1[1]) > 0.5 and abs(a2[1]) > 0.5


def test_static_neighbour_keeps_right():
    """No closing speed (a jam): the side rule is off and the tie-break keeps right even
    with the neighbour on the right (the roundabout of control's module docstring)."""
    p = np.array([0.0, 0.0, -5.0])
    a = _tiebreak_ned(p, ZERO, p + [3, 0, 0], ZERO, np.array([[2.0, 1.0, -5.0]]), np.zeros((1, 3)))
    assert a[1] > 0


def test_theta_brakes_only_when_the_neighbours_raise_psi():
    """Theorem 1 needs K psi_t + theta <<xi, xi>> <= 0; theta = -c max(psi_t, 0)/tanh(...)
    meets it (psi_t <= 0 needs no braking), so a neighbour moving away (psi_t < 0) gives
    theta = 0 and no deficit, and one moving closer gives the |psi_t| value."""
    q, v, q_d = np.zeros(3), np.array([1.0, 0, 0]), np.array([-3.0, 0, 0])
    nbr = np.array([[4.0, 0.0, 0.0]])
    away = ctl.control_law(I3[None], q[None], ZERO[None], v[None], I3[None], q_d[None], nbr[None],
                           np.array([[[2.0, 0, 0]]]), NAV, CTRL)
    near = ctl.control_law(I3[None], q[None], ZERO[None], v[None], I3[None], q_d[None], nbr[None],
                           np.array([[[-2.0, 0, 0]]]), NAV, CTRL)
    assert away.psi_t[0] < 0 and away.theta[0] == 0.0 and away.theta_deficit[0] == 0.0
    assert near.psi_t[0] > 0
    x = CTRL.mass_kg * 1.0
    assert near.theta[0] == pytest.approx(-CTRL.theta_c * near.psi_t[0] / max(np.tanh(x), CTRL.theta_floor))


def test_camera_band_widens_while_the_reference_moves():
    """The law hands the camera cost the band of its reference's speed (camera.camera_target_margin):
    with the geometry of test_navfn's closed form (camera east onto j 5 m east, target boresight
    north), c with the reference at rest is chi's value at target_margin, moving at 2 m/s the value
    at target_margin_moving."""
    nav = navfn.NavParams()
    cam = nav.camera
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])   # yaw 90 deg: camera east
    M, ca = cam.cost_margin, np.cos(cam.half_angle_rad)
    h = ((M - (ca - 1.0)) / M) ** 2

    def c_at(v_ref):
        out = ctl.control_law(R[None], ZERO[None], ZERO[None], ZERO[None], I3[None], ZERO[None],
                              np.array([[[0.0, 5.0, 0.0]]]), np.zeros((1, 1, 3)), nav, CTRL,
                              ref_vel_ned=np.asarray(v_ref, float)[None], ref_acc_ned=ZERO[None])
        return out.nav.camera_cost[0]

    for v_ref, mt in ((ZERO, cam.target_margin), ([2.0, 0.0, 0.0], cam.target_margin_moving)):
        expect = cam.cost_gain * nav.w_rot * h * (1.0 - _smooth((ca - M) / mt))
        assert abs(c_at(v_ref) - expect) < 1e-15

"""The comparison's baselines against closed forms.

- ORCA (rvo23d): two agents head-on along x with relative velocity inside the velocity
  obstacle's cut-off sphere; van den Berg et al.'s construction gives u = (R/tau - |w|) w_hat
  with w = v_rel - p/tau, and each agent takes half: v_A' = v_A + u/2 on the axis, by
  symmetry. RVO2-3D computes in single precision: tolerance 1e-5 m/s (float32 resolution
  of numbers ~1 is 1.2e-7, times a few operations and the 2-D linear program's steps).
- CBF: the barrier row c.a <= b against the closed-form derivative of Wang et al.'s h along
  the double-integrator flow (central differences, step 1e-5 s: truncation O(1e-10)
  relative; tolerance 1e-6 relative), and the QP's solution against the closed-form
  projection onto one half-space (OSQP at eps 1e-7 with polishing: tolerance 1e-6).
- Tracking: the law's value at zero error is the feed-forward, its saturation (our law's
  actuator budget, closed form) and its integral (closed form, held on the ground).
- The heading seam: law_to_quad's heading setpoint is the reference's (closed form).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.quad_mapping import QuadParams, law_to_quad
from companion.units import G0_M_S2
from harness.methods import METHODS, UnknownMethod, agent_factory
from harness.methods.base import heading_gradient
from harness.methods.cbf import CbfParams, barrier, barrier_row, solve_qp
from harness.methods.orca import OrcaParams, orca_velocity
from harness.methods.tracking import (TrackingGains, VelocityLoop, airborne, budget_reach, rotor_budget,
                                      tracking_setpoint)


def orca_headon_closed_form(d: float, v: float, R: float, tau: float) -> float:
    """v_A' along x for A at -d/2 moving +v and B at +d/2 moving -v, inside the cut-off sphere."""
    w = 2.0 * v - d / tau  # v_rel - p/tau along x (negative: towards A)
    u = (R / tau - abs(w)) * math.copysign(1.0, w)
    return v + u / 2.0


@pytest.mark.parametrize("d,v", [(4.0, 0.8), (3.0, 0.5), (2.5, 0.4), (5.0, 1.1)])
def test_orca_headon_matches_half_plane(d: float, v: float) -> None:
    p = OrcaParams(radius_m=0.75, time_horizon_s=2.0, neighbour_dist_m=10.0, max_speed_m_s=8.0)
    R, tau = 2 * p.radius_m, p.time_horizon_s
    assert abs(2 * v - d / tau) < R / tau and d > R  # the cut-off sphere's case, not colliding
    v_new = orca_velocity(np.array([-d / 2, 0, 0]), np.array([v, 0, 0]), np.array([v, 0, 0]),
                          np.array([[d / 2, 0, 0]]), np.array([[-v, 0, 0]]), np.array([p.radius_m]), p)
    np.testing.assert_allclose(v_new, [orca_headon_closed_form(d, v, R, tau), 0, 0], atol=1e-5)
    assert v_new[0] < v  # it does yield


def test_orca_keeps_preferred_velocity_without_conflict() -> None:
    """Parting neighbours: the velocity obstacle does not contain v_pref, ORCA returns it."""
    p = OrcaParams()
    v_pref = np.array([1.0, 0.5, -0.2])
    v_new = orca_velocity(np.zeros(3), v_pref, v_pref, np.array([[-5.0, 0, 0]]), np.array([[-1.0, 0, 0]]),
                          np.array([0.75]), p)
    np.testing.assert_allclose(v_new, v_pref, atol=1e-6)


def _flow(p: np.ndarray, v: np.ndarray, a: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    return p + v * t + 0.5 * a * t * t, v + a * t


@pytest.mark.parametrize("seed", range(5))
def test_barrier_row_is_the_barrier_condition(seed: int) -> None:
    """The two agents' rows (shares alpha_i/A and alpha_j/A) add up to h_dot + gamma h^3 >= 0,
    h_dot by central differences along p_dot = v, v_dot = a_i - a_j."""
    rng = np.random.default_rng(seed)
    p_rel = rng.uniform(-6, 6, 3)
    p_rel *= (2.0 + rng.uniform(0, 4)) / np.linalg.norm(p_rel)
    v_rel = rng.uniform(-3, 3, 3)
    a_i, a_j = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
    ds, al_i, al_j, gamma = 1.5, 2.0, 3.0, 0.7
    c_i, b_i = barrier_row(p_rel, v_rel, ds, al_i, al_j, gamma)
    c_j, b_j = barrier_row(-p_rel, -v_rel, ds, al_j, al_i, gamma)
    a = a_i - a_j
    eps = 1e-5
    hp = barrier(*_flow(p_rel, v_rel, a, eps), ds, al_i + al_j)
    hm = barrier(*_flow(p_rel, v_rel, a, -eps), ds, al_i + al_j)
    h_dot = (hp - hm) / (2 * eps)
    h = barrier(p_rel, v_rel, ds, al_i + al_j)
    d = np.linalg.norm(p_rel)
    slack_rows = (b_i - c_i @ a_i) + (b_j - c_j @ a_j)
    np.testing.assert_allclose(slack_rows, d * (h_dot + gamma * h**3), rtol=1e-6, atol=1e-8)


def test_qp_is_the_projection_onto_one_half_space() -> None:
    a_nom = np.array([1.0, -0.5, 0.3])
    c = np.array([[0.6, 0.8, 0.0]])
    b = np.array([-0.2])
    assert c[0] @ a_nom > b[0]  # the row is active
    sol = solve_qp(a_nom, c, b, box_m_s2=10.0, slack_weight=1e3, eps=1e-7)
    expected = a_nom - (c[0] @ a_nom - b[0]) / (c[0] @ c[0]) * c[0]
    np.testing.assert_allclose(sol.accel_m_s2, expected, atol=1e-6)
    assert sol.solved and sol.max_slack < 1e-6


@pytest.mark.parametrize("seed", range(5))
def test_qp_satisfies_feasible_rows(seed: int) -> None:
    """Rows that a = 0 satisfies with margin: the solution satisfies all of them (to OSQP's 1e-6)."""
    rng = np.random.default_rng(seed)
    C = rng.normal(size=(4, 3))
    b = rng.uniform(0.1, 1.0, 4)
    a_nom = rng.uniform(-3, 3, 3)
    sol = solve_qp(a_nom, C, b, box_m_s2=4.0, slack_weight=1e3, eps=1e-7)
    assert np.all(C @ sol.accel_m_s2 <= b + 1e-6)
    assert np.all(np.abs(sol.accel_m_s2) <= 4.0 + 1e-6)
    assert sol.max_slack < 1e-5


def test_qp_relaxes_rows_the_box_cannot_meet() -> None:
    """-a_x <= -6 needs a_x >= 6 beyond the 4 m/s^2 box: the box holds, the row is relaxed."""
    sol = solve_qp(np.zeros(3), np.array([[-1.0, 0, 0]]), np.array([-6.0]), box_m_s2=4.0, slack_weight=1e3, eps=1e-7)
    assert sol.accel_m_s2[0] == pytest.approx(4.0, abs=1e-3)
    assert sol.max_slack == pytest.approx(2.0, abs=1e-3)


def test_tracking_is_feed_forward_at_zero_error_and_saturates() -> None:
    """Zero error: the feed-forward alone. A target 100 m north: the rotors' acceleration
    a - g e3 on the budget's sphere g + a_max (our law's budget, closed form), gravity first:
    the command is horizontal up to the feed-forward's small vertical part."""
    g = TrackingGains(max_accel_m_s2=4.0)
    p, v, a = np.array([1.0, 2, -3]), np.array([0.5, 0, 0]), np.array([0.1, -0.2, 0.3])
    loop = VelocityLoop(g)
    np.testing.assert_allclose(loop.accel(0.0, tracking_setpoint(p, v, p, g), v, a), a, atol=1e-15)
    far = VelocityLoop(g).accel(0.0, tracking_setpoint(p + np.array([100.0, 0, 0]), v, p, g), v, a)
    assert np.linalg.norm(far - np.array([0, 0, G0_M_S2])) == pytest.approx(G0_M_S2 + 4.0, rel=1e-12)
    assert far[0] > 0.99 * budget_reach(4.0)


def test_rotor_budget_is_our_laws() -> None:
    """rotor_budget in NED, our law's translational budget (|u_lin| <= g + a_max, gravity first),
    against closed forms: a horizontal demand beyond it leaves sqrt((g + 4)^2 - g^2) = 9.71 m/s^2,
    a climb demand a_max = 4 m/s^2 (1e-12 relative: a square root of doubles); within it the
    demand is unchanged (exact)."""
    assert budget_reach(4.0) == pytest.approx(math.sqrt(13.80665**2 - 9.80665**2), rel=1e-12)
    np.testing.assert_allclose(rotor_budget(np.array([50.0, 0, 0]), 4.0), [budget_reach(4.0), 0, 0], rtol=1e-12)
    small = np.array([1.0, -2.0, 0.5])
    np.testing.assert_array_equal(rotor_budget(small, 4.0), small)
    up = rotor_budget(np.array([0.0, 0.0, -30.0]), 4.0)  # climb: all of a_max upwards
    np.testing.assert_allclose(up, [0, 0, -4.0], rtol=1e-12)


def test_velocity_integral_held_until_take_off() -> None:
    """On the ground before take-off (PX4 resets its velocity integrator until take-off) the
    integral stays zero whatever the error; airborne it integrates (K_i e dt per step, the
    closed form above), and after take-off it goes on integrating below 1 m (a landing)."""
    g = TrackingGains(max_accel_m_s2=4.0)
    loop = VelocityLoop(g)
    e = np.array([0.5, -0.25, 0.1])
    for k in range(50):
        loop.accel(0.02 * k, e, np.zeros(3), np.zeros(3), flying=airborne(np.array([0.0, 0.0, -0.5])))
    np.testing.assert_array_equal(loop.integral_m_s2, np.zeros(3))
    for k in range(50, 150):  # 100 steps of 20 ms airborne: T = 2 s
        loop.accel(0.02 * k, e, np.zeros(3), np.zeros(3), flying=airborne(np.array([0.0, 0.0, -1.5])))
    np.testing.assert_allclose(loop.integral_m_s2, np.asarray(g.ki_1_s2) * e * 2.0, rtol=1e-9)
    loop.accel(3.0, e, np.zeros(3), np.zeros(3), flying=False)  # descending below 1 m: one more step
    np.testing.assert_allclose(loop.integral_m_s2, np.asarray(g.ki_1_s2) * e * 2.02, rtol=1e-9)


def test_velocity_integral_closed_form_and_clamp() -> None:
    """A constant velocity error e for T s: the integral term is K_i e T (exact for the rectangle
    rule on a constant), per axis clamped to a_max (PX4's anti-windup)."""
    g = TrackingGains(max_accel_m_s2=4.0)
    loop = VelocityLoop(g)
    e = np.array([0.5, -0.25, 0.1])
    for k in range(101):  # 100 steps of 20 ms: T = 2 s
        loop.accel(0.02 * k, e, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(loop.integral_m_s2, np.asarray(g.ki_1_s2) * e * 2.0, rtol=1e-9)
    for k in range(101, 5000):
        loop.accel(0.02 * k, e, np.zeros(3), np.zeros(3))
    assert loop.integral_m_s2[2] == pytest.approx(4.0)  # 2.0 x 0.1 x 98 s > 4: clamped


@pytest.mark.parametrize("yaw_meas,yaw_ref", [(0.0, 0.3), (1.0, 0.6), (3.0, -3.0), (-0.5, -0.45)])
def test_heading_seam_sets_the_reference_heading(yaw_meas: float, yaw_ref: float) -> None:
    """law_to_quad's heading setpoint = measured + clip(wrapped error, max lead) (closed form)."""
    c, s = math.cos(yaw_meas), math.sin(yaw_meas)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    q = QuadParams()
    gain = 133.0
    sp = law_to_quad(R, np.array([0, 0, -9.8]), heading_gradient(R, yaw_ref, gain, q.yaw_lead_time_s), 1.3, gain, q)
    err = math.atan2(math.sin(yaw_ref - yaw_meas), math.cos(yaw_ref - yaw_meas))
    expected = yaw_meas + float(np.clip(err, -q.max_yaw_lead_rad, q.max_yaw_lead_rad))
    assert math.atan2(math.sin(sp.yaw_sp_rad - expected), math.cos(sp.yaw_sp_rad - expected)) == pytest.approx(0, abs=1e-9)


def test_unknown_method_refused() -> None:
    assert set(METHODS) >= {"ours", "tracking", "orca", "cbf"}
    with pytest.raises(UnknownMethod):
        agent_factory("potential_fields")


def test_cbf_params_refuse_nonsense() -> None:
    with pytest.raises(ValueError):
        CbfParams(braking_frac=0.0)

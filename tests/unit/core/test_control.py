"""Control law of Theorems 1-2: structure, regularization, saturation, V_dot <= 0.

References: the closed-loop identities the law is built from (cancellation of
II# ad*_xi(II xi) and gravity, -D xi damping), the paper's Lyapunov function
V = sum_i (K psi_i + 1/2 <<xi_i, xi_i>>) along simulated trajectories of the exact plant
(companion.core.agent_sim), and the stated actuator limits.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from companion.core import agent_sim as asim
from companion.core import control as ctl
from companion.core import navfn, se3

NAV = navfn.NavParams()
CTRL = ctl.ControlParams()


def _law(R, q, om, v, R_d, q_d, nbr, nbr_vel, ctrl=CTRL, nav=NAV, **kw):
    return ctl.control_law(R[None], q[None], om[None], v[None], R_d[None], q_d[None], nbr[None],
                           nbr_vel[None], nav, ctrl, **kw)


def test_params_require_c_above_K():
    """Theorem 1 needs c > max K_i; the dataclass refuses otherwise."""
    with pytest.raises(ctl.ControlParamsError):
        ctl.ControlParams(gain_K=10.0, theta_c=5.0)


def _newton_euler_free(R, om, v, ctrl):
    """Reference, written here: the plant's acceleration without input, J^-1 (J w x w),
    v x w + R^T (0, 0, g0) (Newton-Euler in the body frame, NED down; numpy.cross)."""
    J = np.diag(ctrl.inertia_kg_m2)
    return np.concatenate([np.linalg.solve(J, np.cross(J @ om, om)),
                           np.cross(v, om) + R.T @ np.array([0.0, 0.0, ctrl.gravity_m_s2])])


def test_closed_loop_at_target_is_pure_damping():
    """At g_d with nobody near: xi_dot = u + (Newton-Euler reference terms) = -D xi exactly.
    The reference is written in this file, not control.coriolis / gravity_body, so a sign
    error there shows (the law would not cancel the plant's terms). Distinct inertia
    entries so that J w x w is not zero; tolerance 1e-12 on O(10) terms."""
    ctrl = dataclasses.replace(CTRL, inertia_kg_m2=(0.02, 0.03, 0.05))
    rng = np.random.default_rng(0)
    R = se3.so3_exp(rng.normal(size=3))
    q = np.array([1.0, 2.0, -10.0])
    om, v = rng.normal(size=3) * 2, rng.normal(size=3)
    out = _law(R, q, om, v, R, q, np.zeros((0, 3)), np.zeros((0, 3)), ctrl=ctrl)
    xi_dot = out.u[0] + _newton_euler_free(R, om, v, ctrl)
    D = np.array([ctrl.damping_rot_1_s] * 3 + [ctrl.damping_lin_1_s] * 3)
    np.testing.assert_allclose(xi_dot, -D * np.concatenate([om, v]), atol=1e-12)


@given(st.tuples(*[st.floats(-5, 5) for _ in range(6)]))
@settings(max_examples=100, deadline=None)
def test_coriolis_against_ad_star_and_closed_form(x):
    """control.coriolis = II# ad*_xi(II xi) by se3.ad_star / inertia maps, and = the closed form
    (J^-1 (J w x w), v x w) written with numpy.cross; inertia with distinct entries.
    Tolerance 1e-9: rounding of terms up to ~25 / 0.02."""
    ctrl = dataclasses.replace(CTRL, inertia_kg_m2=(0.02, 0.03, 0.05))
    J, m = np.diag(ctrl.inertia_kg_m2), ctrl.mass_kg
    xi = np.array(x)
    om, v = xi[:3], xi[3:]
    got = ctl.coriolis(om[None], v[None], ctrl)[0]
    np.testing.assert_allclose(got, se3.inertia_sharp(J, m, se3.ad_star(xi, se3.inertia_map(J, m, xi))), atol=1e-9)
    np.testing.assert_allclose(got, np.concatenate([np.linalg.solve(J, np.cross(J @ om, om)), np.cross(v, om)]),
                               atol=1e-9)


def test_coriolis_signs_by_hand():
    """Signs from the physics, not from a formula: a body moving forward (+x) while turning
    right (yaw rate +z, FRD) sees its velocity turn to its left in the body frame:
    v_dot = v x w = (0, -1, 0); a body spinning about its intermediate axis with a small
    roll component is pushed by the gyroscopic term J w x w as Euler's equations say:
    w_dot_z = (J_x - J_y) w_x w_y / J_z."""
    ctrl = dataclasses.replace(CTRL, inertia_kg_m2=(0.02, 0.03, 0.05))
    a = ctl.coriolis(np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]), ctrl)[0]
    np.testing.assert_allclose(a, [0, 0, 0, 0, -1, 0], atol=1e-15)
    w = np.array([[0.3, 2.0, 0.0]])
    a = ctl.coriolis(w, np.zeros((1, 3)), ctrl)[0]
    Jx, Jy, Jz = ctrl.inertia_kg_m2
    np.testing.assert_allclose(a[:3], [(Jy - Jz) * 2.0 * 0.0 / Jx, (Jz - Jx) * 0.0 * 0.3 / Jy,
                                       (Jx - Jy) * 0.3 * 2.0 / Jz], atol=1e-12)


def test_gravity_body_is_Rt_g():
    """gravity_body(R) = (0, R^T (0, 0, g0)) for rotations from scipy (reference: scipy's
    inverse rotation applied to NED down), and by hand: level -> +z body; rolled right by
    90 deg (body y points down) -> +y body; pitched up by 90 deg (nose up, body x up) -> -x body."""
    Rs = Rotation.random(20, random_state=3)
    g = np.array([0.0, 0.0, CTRL.gravity_m_s2])
    got = ctl.gravity_body(Rs.as_matrix(), CTRL)
    np.testing.assert_allclose(got[:, :3], 0.0, atol=0)
    np.testing.assert_allclose(got[:, 3:], Rs.inv().apply(g), atol=1e-12)
    for rotvec, body in (([0, 0, 0], [0, 0, 1]), ([np.pi / 2, 0, 0], [0, 1, 0]), ([0, np.pi / 2, 0], [-1, 0, 0])):
        R = Rotation.from_rotvec(rotvec).as_matrix()[None]
        np.testing.assert_allclose(ctl.gravity_body(R, CTRL)[0, 3:], CTRL.gravity_m_s2 * np.array(body), atol=1e-12)


def test_gravity_compensation_holds_hover():
    """At rest at the target the command is exactly minus gravity in the body frame."""
    R = se3.so3_exp(np.array([0.1, -0.2, 0.3]))
    out = _law(R, np.zeros(3), np.zeros(3), np.zeros(3), R, np.zeros(3), np.zeros((0, 3)), np.zeros((0, 3)))
    np.testing.assert_allclose(out.u[0, 3:], -R.T @ np.array([0.0, 0.0, CTRL.gravity_m_s2]), atol=1e-12)
    np.testing.assert_allclose(out.u[0, :3], 0.0, atol=1e-12)


def test_theta_regularized_at_rest_and_saturated():
    """At xi = 0 with a neighbour rushing in, theta is finite (floor eps) and |xi theta| bounded;
    with xi moderately large, theta is the paper's -c|psi_t|/tanh(<<xi,xi>>)."""
    R, q = np.eye(3), np.zeros(3)
    nbr = np.array([[0.0, 3.0, 0.0]])
    nv = np.array([[0.0, -5.0, 0.0]])
    out = _law(R, q, np.zeros(3), np.zeros(3), R, np.array([5.0, 0, 0]), nbr, nv)
    assert out.psi_t[0] > 0 and np.isfinite(out.theta[0])
    assert abs(out.theta[0] + CTRL.theta_c * abs(out.psi_t[0]) / CTRL.theta_floor) < 1e-9 * abs(out.theta[0])
    om, v = np.array([0.5, 0.0, 0.0]), np.array([2.0, 0.0, 0.0])
    unsat = dataclasses.replace(CTRL, theta_max_rad_s2=1e9, theta_max_m_s2=1e9)
    out = _law(R, q, om, v, R, np.array([5.0, 0, 0]), nbr, nv, ctrl=unsat)
    x = ctl.kinetic(om, v, CTRL)
    assert abs(out.theta[0] + CTRL.theta_c * abs(out.psi_t[0]) / np.tanh(x)) < 1e-9 * abs(out.theta[0])
    # the Theorem-1 inequality K psi_t + theta <<xi, xi>> <= 0 holds away from the floor
    assert out.theta_deficit[0] == 0.0
    # ... and the saturation of |xi theta| is what breaks it (reported as deficit)
    sat = _law(R, q, om, v, R, np.array([5.0, 0, 0]), nbr, nv)
    assert np.linalg.norm(sat.u[0, 3:] - out.u[0, 3:]) > 0 and sat.theta_deficit[0] > 0


def test_actuator_saturation_limits_and_keeps_gravity():
    """Huge demands are clipped to the stated limits; gravity compensation comes first."""
    ctrl = dataclasses.replace(CTRL, gain_K=5000.0, theta_c=6000.0)
    R = se3.so3_exp(np.array([2.0, 0.0, 0.0]))
    out = _law(R, np.zeros(3), np.zeros(3), np.zeros(3), np.eye(3), np.array([0.0, 0.0, -3.0]),
               np.zeros((0, 3)), np.zeros((0, 3)), ctrl=ctrl)
    assert out.saturated[0]
    assert np.linalg.norm(out.u[0, :3]) <= ctrl.max_ang_accel_rad_s2 + 1e-9
    assert np.linalg.norm(out.u[0, 3:]) <= ctrl.max_lin_accel_m_s2 + 1e-9
    # the world-frame acceleration still points up (-z NED) towards the target above
    assert (R @ out.u[0, 3:])[2] < -ctrl.gravity_m_s2 + 1e-9


def test_tiebreak_pushes_right_and_vanishes_in_free_space():
    """a_tb is along e_down x n (to the right of the target direction) and 0 when G_rel = 1."""
    R, q = np.eye(3), np.zeros(3)
    q_d = np.array([10.0, 0.0, 0.0])  # target north: right is east (+y)
    nbr = np.array([[4.0, 0.0, 0.0]])
    on = _law(R, q, np.zeros(3), np.zeros(3), R, q_d, nbr, np.zeros((1, 3)))
    off = _law(R, q, np.zeros(3), np.zeros(3), R, q_d, nbr, np.zeros((1, 3)),
               ctrl=dataclasses.replace(CTRL, tiebreak_m_s2=0.0))
    d = on.u[0, 3:] - off.u[0, 3:]
    w = 1.0 - np.exp(on.nav.log_G_rel[0])
    np.testing.assert_allclose(d, [0.0, CTRL.tiebreak_m_s2 * w, 0.0], atol=1e-12)
    far = _law(R, q, np.zeros(3), np.zeros(3), R, q_d, np.array([[0.0, -40.0, 0.0]]), np.zeros((1, 3)))
    far0 = _law(R, q, np.zeros(3), np.zeros(3), R, q_d, np.array([[0.0, -40.0, 0.0]]), np.zeros((1, 3)),
                ctrl=dataclasses.replace(CTRL, tiebreak_m_s2=0.0))
    np.testing.assert_allclose(far.u, far0.u, atol=0)


def test_tiebreak_fades_with_the_distance_to_the_target():
    """a_tb = kappa (1 - G_rel) S((|e| - r_in)/(r_out - r_in)) R^T (e_down x n): 0 within r_in
    (so the law is Theorem 1's there), the smoothstep in between, full beyond r_out; exactly
    zero at the target (no direction there). Neighbour fixed 4 m away; values from the
    formula written here."""
    R = se3.so3_exp(np.array([0.0, 0.0, 0.4]))
    nbr = np.array([[0.0, 4.0, 0.0]])
    off = dataclasses.replace(CTRL, tiebreak_m_s2=0.0)
    r_in, r_out = CTRL.tiebreak_inner_m, CTRL.tiebreak_outer_m
    for dist in (0.0, 0.3, r_in, 0.5 * (r_in + r_out), r_out, 5.0):
        q_d = np.array([dist, 0.0, 0.0])  # target north, right = east
        on = _law(R, np.zeros(3), np.zeros(3), np.zeros(3), R, q_d, nbr, np.zeros((1, 3)))
        ref = _law(R, np.zeros(3), np.zeros(3), np.zeros(3), R, q_d, nbr, np.zeros((1, 3)), ctrl=off)
        t = min(max((dist - r_in) / (r_out - r_in), 0.0), 1.0)
        mag = CTRL.tiebreak_m_s2 * (1.0 - np.exp(on.nav.log_G_rel[0])) * t * t * (3 - 2 * t)
        np.testing.assert_allclose(on.u[0, 3:] - ref.u[0, 3:], mag * R.T @ np.array([0.0, 1.0, 0.0]), atol=1e-12)
        if dist <= r_in:
            assert np.all(on.u == ref.u)


def test_tiebreak_params_validated():
    """Typed errors: the fade needs 0 <= inner < outer."""
    with pytest.raises(ctl.ControlParamsError):
        ctl.ControlParams(tiebreak_inner_m=2.0, tiebreak_outer_m=1.0)
    with pytest.raises(ctl.ControlParamsError):
        ctl.ControlParams(tiebreak_inner_m=-0.1)


def test_mu_gp_is_subtracted():
    """mu_GP enters with a minus sign, unchanged when no saturation is active."""
    R, q = np.eye(3), np.zeros(3)
    mu = np.array([[0.1, -0.2, 0.3, 0.5, -0.4, 0.2]])
    a = _law(R, q, np.zeros(3), np.zeros(3), R, q, np.zeros((0, 3)), np.zeros((0, 3)))
    b = _law(R, q, np.zeros(3), np.zeros(3), R, q, np.zeros((0, 3)), np.zeros((0, 3)), mu_gp=mu)
    np.testing.assert_allclose(b.u - a.u, -mu, atol=1e-12)


def _crossing_world(seed: int):
    """Three agents whose set-point paths cross, targets 9+ m apart (G = 1 there)."""
    rng = np.random.default_rng(seed)
    S = np.array([[0.0, 0.0, -10.0], [9.0, 0.0, -10.0], [4.5, 8.0, -10.0]]) + rng.normal(0, 0.3, (3, 3))
    Gl = S[[1, 2, 0]] + rng.normal(0, 0.3, (3, 3))
    R0 = se3.so3_exp(rng.normal(0, 0.4, (3, 3)))
    return S, Gl, R0


def test_lyapunov_non_increasing_without_disturbance():
    """Theorem 1: V = sum K psi + 1/2 <<xi, xi>> never increases along the continuous-time law
    (control evaluated at every RK stage), except by the documented regularization
    slack: per step at most dt * sum_i theta_deficit_i (floor eps of theta). Tie-break and
    saturations off (kappa = 0, limits out of reach) so that the theorem's law is flown.
    Tolerance 1e-6 J per step: RK4 local error with dt = 0.01 s on V ~ 100 J."""
    ctrl = dataclasses.replace(CTRL, tiebreak_m_s2=0.0, max_ang_accel_rad_s2=1e9, max_lin_accel_m_s2=1e9,
                               theta_max_rad_s2=1e9, theta_max_m_s2=1e9)
    S, Gl, R0 = _crossing_world(1)
    sim = asim.SwarmSim(NAV, ctrl, 1, 3, hold_control=False)
    tg = asim.Targets(np.broadcast_to(np.eye(3), (3, 3, 3)).copy(), Gl)
    dt = 0.01
    tr = asim.simulate(sim, asim.rest_state(S, R0), lambda t: tg, 8.0, dt)
    V = ctl.lyapunov(tr.psi, tr.omega_frd, tr.v_frd, ctrl)
    dV = np.diff(V)
    slack = dt * tr.theta_deficit.sum(axis=1)[:-1]
    print(f"V: {V[0]:.2f} J -> {V[-1]:.2f} J in 8 s; max step increase {dV.max():.3e} J, "
          f"max (dV - slack) {np.max(dV - slack):.3e} J, total slack {slack.sum():.3e} J")
    assert np.all(dV <= slack + 1e-6), f"max violation {np.max(dV - slack):.3e} J"
    assert V[-1] < 0.8 * V[0]  # and it does decrease substantially (non-trivial run)
    assert tr.min_sep_m.min() > 2 * NAV.radius_m


def test_lyapunov_with_tiebreak_bounded_by_its_power():
    """With the keep-right tie-break on, V may rise only by the tie-break's power
    m a_tb . v (documented) plus the theta slack: dV <= dt (deficit + max(P_tb, 0)) + 1e-6 J."""
    ctrl = dataclasses.replace(CTRL, max_ang_accel_rad_s2=1e9, max_lin_accel_m_s2=1e9,
                               theta_max_rad_s2=1e9, theta_max_m_s2=1e9)
    S, Gl, R0 = _crossing_world(2)
    sim = asim.SwarmSim(NAV, ctrl, 1, 3, hold_control=False)
    tg = asim.Targets(np.broadcast_to(np.eye(3), (3, 3, 3)).copy(), Gl)
    dt = 0.01
    tr = asim.simulate(sim, asim.rest_state(S, R0), lambda t: tg, 6.0, dt)
    V = ctl.lyapunov(tr.psi, tr.omega_frd, tr.v_frd, ctrl)
    # the power varies within a step; bound it by the larger end value of the step
    p = np.maximum(tr.tiebreak_power, 0.0).sum(axis=1)
    slack = dt * (tr.theta_deficit.sum(axis=1)[:-1] + np.maximum(p[:-1], p[1:]))
    assert np.abs(tr.tiebreak_power).max() > 0  # the tie-break was active
    assert np.all(np.diff(V) <= slack + 1e-6), f"max violation {np.max(np.diff(V) - slack):.3e} J"


def test_dpsi_dt_is_time_derivative_along_neighbour_motion():
    """dpsi_i/dt = sum_j <dpsi_i/dq_j, q_dot_j> vs a central difference in time of psi_i with
    neighbours moving at constant velocity (h = 1e-6 s; tolerance as for gradients)."""
    rng = np.random.default_rng(4)
    R = se3.so3_exp(rng.normal(size=3))
    q = np.zeros(3)
    nbr = np.array([[3.0, 1.0, 0.5], [-2.0, 2.5, 0.0], [6.0, 0.0, 1.0]]) + rng.normal(0, 0.1, (3, 3))
    nv = rng.normal(size=(3, 3)) * 3
    R_d, q_d = np.eye(3), np.array([4.0, -1.0, 0.0])
    out = _law(R, q, np.zeros(3), np.zeros(3), R_d, q_d, nbr, nv)
    h = 1e-6
    psi = lambda t: navfn.potential(R, q, R_d, q_d, nbr + t * nv, NAV)  # noqa: E731
    fd = (psi(h) - psi(-h)) / (2 * h)
    assert abs(out.psi_t[0] - fd) <= 1e-6 * (1 + abs(fd))
    assert abs(out.psi_t[0]) > 1e-4

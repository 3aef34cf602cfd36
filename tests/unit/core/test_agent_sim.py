"""Fully actuated SE(3) swarm: integrator vs scipy, GP target, convergence, no collision.

References: scipy.integrate.solve_ivp (rtol 1e-11) on the quaternion form of the same
rigid-body equations (independent of se3's exp/log); conservation of energy and world
angular momentum of a torque-free body; the paper's Theorem 1 claims (convergence, no
pair closer than r_i + r_j) on seeded random swaps; the paper's section V coordinates
for the collinear head-on of PAPER_NOTES 7 (converted from the paper's z-up frame as
local ENU -> NED: n = y, e = x, d = -z, as missions/aerial_filming.yaml reads it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from companion.core import agent_sim as asim
from companion.core import control as ctl
from companion.core import navfn, reference, se3

NAV = navfn.NavParams()
CTRL = ctl.ControlParams()
J = np.diag(CTRL.inertia_kg_m2)
SAFETY_M = 2 * NAV.radius_m  # r_i + r_j = 1.5 m (PAPER_NOTES 6)


def _free_body_accel(t, R, q, om, v):
    return np.concatenate([np.linalg.solve(J, np.cross(J @ om[0], om[0]))[None], np.cross(v, om)], axis=-1)


def test_rkmk4_matches_scipy_on_torque_free_body():
    """Torque-free tumbling body: R, Omega, q after 3 s vs solve_ivp on quaternions.

    RK4 global error ~ C dt^4 with dt = 1 ms: ~1e-10 here; asserted 1e-7."""
    om0 = np.array([2.0, -1.0, 3.0])
    v0 = np.array([1.0, 0.5, -0.2])
    R0 = Rotation.from_rotvec([0.3, -0.4, 0.2]).as_matrix()
    st = asim.SwarmState(0.0, R0[None], np.zeros((1, 3)), om0[None], v0[None])
    for _ in range(3000):
        st = asim.rkmk4_step(st, _free_body_accel, 1e-3)

    def f(t, y):
        qx = y[:4]  # scipy [x, y, z, w]
        om, v = y[4:7], y[7:10]
        R = Rotation.from_quat(qx).as_matrix()
        x, yy, z, w = qx
        wx, wy, wz = om
        qdot = 0.5 * np.array([w * wx + yy * wz - z * wy, w * wy + z * wx - x * wz,
                               w * wz + x * wy - yy * wx, -x * wx - yy * wy - z * wz])
        return np.concatenate([qdot, np.linalg.solve(J, np.cross(J @ om, om)), np.cross(v, om), R @ v])

    y0 = np.concatenate([Rotation.from_matrix(R0).as_quat(), om0, v0, np.zeros(3)])
    sol = solve_ivp(f, (0, 3.0), y0, rtol=1e-11, atol=1e-12)
    yT = sol.y[:, -1]
    np.testing.assert_allclose(st.R[0], Rotation.from_quat(yT[:4] / np.linalg.norm(yT[:4])).as_matrix(), atol=1e-7)
    np.testing.assert_allclose(st.omega_frd[0], yT[4:7], atol=1e-7)
    np.testing.assert_allclose(st.q_ned[0], yT[10:13], atol=1e-7)
    # invariants: R orthonormal, kinetic energy and world angular momentum conserved
    np.testing.assert_allclose(st.R[0].T @ st.R[0], np.eye(3), atol=1e-13)
    assert abs(om0 @ J @ om0 - st.omega_frd[0] @ J @ st.omega_frd[0]) < 1e-9
    np.testing.assert_allclose(st.R[0] @ J @ st.omega_frd[0], R0 @ J @ om0, atol=1e-9)
    np.testing.assert_allclose(st.vel_ned[0], R0 @ v0, atol=1e-9)  # free body: straight line


def test_plant_and_gp_target_against_newton_euler():
    """The plant (SwarmSim.xi_dot) equals the Newton-Euler reference above, and the GP target
    y = xi_dot - II# ad*_xi(II xi) - u - g_body computed from that REFERENCE xi_dot returns
    the injected acceleration: a sign error in control.coriolis or control.gravity_body
    would no longer cancel between plant and law. Distinct inertia entries so that
    J w x w does not vanish; rotations from scipy. Tolerance 1e-12: rounding of O(10) terms."""
    rng = np.random.default_rng(2)
    ctrl = dataclasses.replace(CTRL, inertia_kg_m2=(0.02, 0.03, 0.05))
    Jc = np.diag(ctrl.inertia_kg_m2)
    dist = lambda t, R, q, om, v: np.concatenate([np.sin(q), 0.3 * v], axis=-1)  # noqa: E731
    sim = asim.SwarmSim(NAV, ctrl, 1, 3, disturbance=dist)
    R = Rotation.random(3, random_state=5).as_matrix()
    st = asim.SwarmState(0.0, R, rng.normal(size=(3, 3)) * 10, rng.normal(size=(3, 3)) * 2, rng.normal(size=(3, 3)))
    tg = asim.Targets(np.broadcast_to(np.eye(3), (3, 3, 3)).copy(), np.zeros((3, 3)))
    out = sim.control(st, tg)
    d = dist(0, st.R, st.q_ned, st.omega_frd, st.v_frd)
    g = np.array([0.0, 0.0, ctrl.gravity_m_s2])
    rot = np.linalg.solve(Jc, np.cross(st.omega_frd @ Jc.T, st.omega_frd)[..., None])[..., 0]
    ref = out.u + np.concatenate([rot, np.cross(st.v_frd, st.omega_frd) + np.einsum("nji,j->ni", R, g)], axis=-1) + d
    np.testing.assert_allclose(sim.xi_dot(st, out.u), ref, atol=1e-12)
    y = ctl.gp_target(st.R, st.omega_frd, st.v_frd, ref, out.u, ctrl)
    np.testing.assert_allclose(y, d, atol=1e-12)
    assert np.abs(rot).max() > 1.0  # the gyroscopic term is exercised


def test_settle_time():
    """settle_time: first sample from which ok holds to the end; inf if not at the end."""
    t = np.arange(5.0)
    assert asim.settle_time(t, np.array([[1, 0], [1, 1], [0, 1], [1, 1], [1, 1]])) == 3.0
    assert asim.settle_time(t, np.ones((5, 2))) == 0.0
    assert asim.settle_time(t, np.array([1, 1, 1, 1, 0])) == float("inf")


def test_hover_at_target_with_gravity():
    """At rest at its target, with gravity in the plant, an agent stays put (1e-9 m in 5 s)."""
    R = se3.so3_exp(np.array([0.0, 0.0, 1.0]))
    sim = asim.SwarmSim(NAV, CTRL, 1, 1)
    st = asim.rest_state(np.array([[3.0, 4.0, -10.0]]), R[None])
    tg = asim.Targets(R[None], st.q_ned.copy())
    tr = asim.simulate(sim, st, lambda t: tg, 5.0, 0.02)
    assert np.abs(tr.q_ned - st.q_ned).max() < 1e-9


def test_set_point_convergence_with_attitude():
    """Set-point law (theorem mode): two agents > d_c apart converge from 5 m and 90 deg
    errors; converged = within 1 cm and 0.01 rad of g_d, measured time printed."""
    tgt_R = se3.so3_exp(np.array([[0.0, 0.0, np.pi / 2], [0.0, 0.3, -1.0]]))
    q_d = np.array([[0.0, 0.0, -10.0], [30.0, 0.0, -10.0]])
    st = asim.rest_state(q_d + np.array([[4.0, 3.0, 0.0], [0.0, -3.0, 4.0]]), np.broadcast_to(np.eye(3), (2, 3, 3)).copy())
    sim = asim.SwarmSim(NAV, CTRL, 1, 2)
    tr = asim.simulate(sim, st, lambda t: asim.Targets(tgt_R, q_d), 20.0, 0.02)
    pos_err = np.linalg.norm(tr.q_ned - q_d, axis=-1).max(axis=1)
    att_err = np.linalg.norm(se3.so3_log(np.swapaxes(tgt_R, -1, -2)[None] @ tr.R), axis=-1).max(axis=1)
    ok = (pos_err < 0.01) & (att_err < 0.01)
    assert ok[-1], f"final errors {pos_err[-1]:.3g} m, {att_err[-1]:.3g} rad"
    t_conv = tr.t_s[np.argmax(ok & np.flip(np.cumprod(np.flip(ok))).astype(bool))]
    print(f"set-point convergence (1 cm, 0.01 rad): {t_conv:.2f} s")
    assert t_conv < 15.0


def _swap_worlds(n_worlds: int, seed: int, n: int = 7, radius_m: float = 12.0):
    """Random 7-agent swaps through a common region: starts on a circle at evenly spaced
    angles with a random rotation and +-0.09 rad jitter (chords >= 8.2 m), targets a random
    derangement of the starts (paths cross the middle), heights uniform in [-12, -8] m NED,
    and a target yaw per agent, uniform, redrawn until no target camera films a neighbour
    (navfn.camera_cost_value = 0 at the target pose). Why: where the target attitude
    films a neighbour the camera cost moves psi's minimum away from g_d on purpose (the
    camera turns away; test_paper_scenario), so such a target cannot be a convergence
    target; with c = 0 and G_i > X (asserted), g_d is the exact minimum. Returns starts,
    goals (N,3), goal attitudes (N,3,3) and the number of yaw redraws."""
    rng = np.random.default_rng(seed)
    S, Gl, Rd = [], [], []
    redraws = 0
    while len(S) < n_worlds:
        ang = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(n) / n + rng.uniform(-0.09, 0.09, n)
        start = np.stack([radius_m * np.cos(ang), radius_m * np.sin(ang), rng.uniform(-12, -8, n)], 1)
        perm = rng.permutation(n)
        if np.any(perm == np.arange(n)):
            continue
        goal = start[perm]
        R_goal = np.empty((n, 3, 3))
        for i in range(n):
            others = np.delete(goal, i, 0)
            assert navfn.G_value(np.eye(3), goal[i], others, NAV, include_camera=False) > NAV.x_threshold
            while True:  # c_i depends on agent i's own attitude only: redraw its yaw alone
                R_goal[i] = se3.so3_exp(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))
                if navfn.camera_cost_value(R_goal[i], goal[i], others, NAV) == 0.0:
                    break
                redraws += 1
        S.append(start)
        Gl.append(goal)
        Rd.append(R_goal)
    return np.concatenate(S), np.concatenate(Gl), np.concatenate(Rd), redraws


@pytest.mark.slow
def test_100_random_swaps_no_pair_closer_than_safety_distance():
    """100 seeded 7-agent swaps (moving reference, 10 s hops, run 40 s, camera term on),
    batched: no pair ever closer than r_i + r_j = 1.5 m, and every agent converges to its
    camera-compatible target (see _swap_worlds). Convergence criterion at t = 40 s (30 s
    after the reference stopped, ~50 translational time constants 1/(zeta w_n)): every
    agent within 5 cm and 0.05 rad of g_d with speed < 5 cm/s and rate < 0.05 rad/s; a
    limit cycle or a displaced minimum (a target whose camera films a neighbour settles
    ~60 deg off in attitude) fails it. Control at 50 Hz with zero-order hold (dt = 20 ms),
    as the companion flies it."""
    W = 100
    S, Gl, Rd, redraws = _swap_worlds(W, seed=2024)
    sim = asim.SwarmSim(NAV, CTRL, W, 7)
    sch = reference.MinJerkSchedule(np.array([0.0, 10.0]), np.stack([S, Gl]))
    I = np.broadcast_to(np.eye(3), (7 * W, 3, 3)).copy()

    def tf(t):
        r = reference.sample(sch, t)
        return asim.Targets(Rd, r.pos_ned, r.vel_ned, r.acc_ned)

    tr = asim.simulate(sim, asim.rest_state(S, I), tf, 40.0, 0.02)
    min_sep = tr.min_sep_m.min()
    err = np.linalg.norm(tr.q_ned - Gl[None], axis=-1)
    att = np.linalg.norm(se3.so3_log(np.swapaxes(Rd, -1, -2)[None] @ tr.R), axis=-1)
    speed = np.linalg.norm(tr.v_frd[-1], axis=-1)
    rate = np.linalg.norm(tr.omega_frd[-1], axis=-1)
    done = (err < 0.05) & (att < 0.05)
    t_all = [tr.t_s[np.argmax(np.all(done[:, w * 7:(w + 1) * 7], axis=1))] for w in range(W)]
    print(f"100 swaps ({redraws} target yaws redrawn for camera compatibility): min separation {min_sep:.3f} m; "
          f"per-world time to all within 5 cm / 0.05 rad: median {np.median(t_all):.1f} s, max {np.max(t_all):.1f} s; "
          f"final max err {err[-1].max():.4f} m, {att[-1].max():.4f} rad, speed {speed.max():.4f} m/s, "
          f"rate {rate.max():.4f} rad/s")
    assert min_sep > SAFETY_M
    assert np.all(err[-1] < 0.05) and np.all(att[-1] < 0.05)
    assert np.all(speed < 0.05) and np.all(rate < 0.05)


PAPER_Q = np.array([(130, -40, 10), (140, -40, 10), (140, -50, 10), (140, -60, 10),
                    (130, -60, 15), (130, -50, 15), (130, -20, 0)], float)  # paper section V, z up
PAPER_NED = np.stack([PAPER_Q[:, 1], PAPER_Q[:, 0], -PAPER_Q[:, 2]], axis=1)  # ENU -> NED
CAMERA_EAST = se3.so3_exp(np.array([0.0, 0.0, np.pi / 2]))  # cameras along the paper's +x (east): yaw 90 deg


def _paper_hop(idx_from, idx_to, duration_s):
    S, Gl = PAPER_NED[idx_from], PAPER_NED[idx_to]
    n = len(S)
    R = np.broadcast_to(CAMERA_EAST, (n, 3, 3)).copy()
    sim = asim.SwarmSim(NAV, CTRL, 1, n)
    sch = reference.MinJerkSchedule(np.array([0.0, 8.0]), np.stack([S, Gl]))

    def tf(t):
        r = reference.sample(sch, t)
        return asim.Targets(R, r.pos_ned, r.vel_ned, r.acc_ned)

    tr = asim.simulate(sim, asim.rest_state(S, R), tf, duration_s, 0.02)
    return tr, np.linalg.norm(tr.q_ned - Gl[None], axis=-1)


def test_paper_collinear_head_on_resolves_without_contact():
    """PAPER_NOTES 7: q6 -> q7 while q7 -> q1 on one line (straight hops meet 4.8 s in at
    7.9 m/s peak); the keep-right tie-break resolves it: never closer than 1.5 m, both
    within 0.5 m of their targets by 20 s."""
    assert np.allclose(PAPER_NED[5] - PAPER_NED[6], 1.5 * (PAPER_NED[0] - PAPER_NED[6]))  # collinear
    tr, err = _paper_hop([5, 6], [6, 0], 20.0)
    k = int(np.argmin(tr.min_sep_m[:, 0]))
    done = np.all(err < 0.5, axis=1)
    t_done = tr.t_s[np.argmax(done)] if done.any() else np.inf
    print(f"head-on: min distance {tr.min_sep_m.min():.3f} m at t = {tr.t_s[k]:.2f} s; both within 0.5 m at {t_done:.2f} s")
    assert tr.min_sep_m.min() > SAFETY_M
    assert done[-1]


@pytest.mark.slow
def test_paper_full_hop_with_head_on_inside():
    """All seven agents fly the hop q_i -> q_(i+1) (q7 -> q1) together: no pair below 1.5 m."""
    tr, err = _paper_hop(list(range(7)), [1, 2, 3, 4, 5, 6, 0], 25.0)
    done = np.all(err < 0.5, axis=1)
    print(f"full paper hop: min distance {tr.min_sep_m.min():.3f} m; all within 0.5 m at "
          f"{tr.t_s[np.argmax(done)] if done.any() else float('inf'):.2f} s")
    assert tr.min_sep_m.min() > SAFETY_M
    assert done[-1]


def test_camera_turns_away_from_the_neighbour_it_films():
    """Paper section V: UAV 2 (at q2, 10 m east) sits in the view of UAV 1 at q1 (cameras east);
    with the camera term UAV 1 turns until UAV 2 is outside the cone (angle >= alpha) and
    comes to rest (rate < 0.01 rad/s), without it the camera stays on UAV 2. Start 0.5 deg
    off the boresight (the paper's attitude-noise sigma): exactly on it the gradient
    vanishes by symmetry. The seven-agent version: test_paper_scenario."""
    q = PAPER_NED[[0, 1]]
    R = np.broadcast_to(CAMERA_EAST, (2, 3, 3)).copy()
    R0 = R.copy()
    R0[0] = se3.so3_exp(np.array([0.0, 0.0, np.pi / 2 + np.radians(0.5)]))
    angles, rates = {}, {}
    for cam in (True, False):
        nav = navfn.NavParams() if cam else navfn.NavParams(camera=None)
        sim = asim.SwarmSim(nav, CTRL, 1, 2)
        tr = asim.simulate(sim, asim.rest_state(q, R0), lambda t: asim.Targets(R, q), 10.0, 0.02)
        c = tr.R[-1, 0, :, 0]
        u = (tr.q_ned[-1, 1] - tr.q_ned[-1, 0]) / np.linalg.norm(tr.q_ned[-1, 1] - tr.q_ned[-1, 0])
        angles[cam] = np.degrees(np.arccos(np.clip(c @ u, -1, 1)))
        rates[cam] = np.linalg.norm(tr.omega_frd[-1, 0])
    print(f"camera term: UAV1-to-UAV2 angle after 10 s {angles[True]:.2f} deg, rate {rates[True]:.1e} rad/s "
          f"(without: {angles[False]:.2f} deg)")
    assert angles[True] >= np.degrees(NAV.camera.half_angle_rad)
    assert rates[True] < 0.01
    assert angles[False] < 0.5


def test_moving_reference_flies_each_paper_hop_in_its_8_s_slot():
    """PAPER_NOTES 4: alone, every hop of the paper's cycle (10 m to 33.5 m in 8 s) is tracked
    within 5 cm and ends within 5 cm at t = 8 s (feed-forward); the set-point law's times
    for the shortest and longest hops are printed for comparison (measured, not asserted)."""
    R = CAMERA_EAST[None]
    for a, b in [(i, (i + 1) % 7) for i in range(7)]:
        S, Gl = PAPER_NED[[a]], PAPER_NED[[b]]
        sim = asim.SwarmSim(NAV, CTRL, 1, 1)
        sch = reference.MinJerkSchedule(np.array([0.0, 8.0]), np.stack([S, Gl]))
        tr = asim.simulate(sim, asim.rest_state(S, R), lambda t: (lambda r: asim.Targets(R, r.pos_ned, r.vel_ned, r.acc_ned))(reference.sample(sch, t)), 8.02, 0.02)
        track = np.array([np.linalg.norm(tr.q_ned[k, 0] - reference.sample(sch, t).pos_ned[0]) for k, t in enumerate(tr.t_s)])
        assert track.max() < 0.05, (a, b, track.max())
        assert np.linalg.norm(tr.q_ned[-1, 0] - Gl[0]) < 0.05
    for a, b in ((0, 1), (5, 6)):
        sim = asim.SwarmSim(NAV, CTRL, 1, 1)
        tr = asim.simulate(sim, asim.rest_state(PAPER_NED[[a]], R), lambda t: asim.Targets(R, PAPER_NED[[b]]), 30.0, 0.02)
        err = np.linalg.norm(tr.q_ned[:, 0] - PAPER_NED[b], axis=-1)
        t_in = tr.t_s[np.argmax(err < 0.5)] if np.any(err < 0.5) else float("inf")
        print(f"set-point hop q{a + 1}->q{b + 1} ({err[0]:.1f} m): within 0.5 m at {t_in:.2f} s (reference: 8 s)")

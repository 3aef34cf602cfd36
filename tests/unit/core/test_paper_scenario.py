"""The paper's own scenario (section V): seven UAVs at q1..q7, cameras along the paper's x.

References: the paper's claims that the UAV at q1 turns its camera away from the one at
q2 ("the control algorithm adjusts the attitude of the UAV at q1 to prevent filming the
other UAV") and that the hops q_i -> q_(i+1) (q7 -> q1) are flown without collision,
including the landing at q7 / take-off from q7 head-on (PAPER_NOTES 7). Coordinates from
the paper, z up, read as local ENU -> NED (n = y, e = x, d = -z) as
missions/aerial_filming.yaml does; cameras along the paper's +x = east (yaw 90 deg).
Plant: companion.core.agent_sim (fully actuated), control held at 50 Hz.

At q5 and q6 the neighbour ahead (q4, q3) sits 26.6 deg below the boresight at 11.2 m,
inside the 45 deg cone; at q1, q2 sits on the boresight at 10 m. Everywhere else no
neighbour is within the camera's range inside its cone.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.core import agent_sim as asim
from companion.core import camera, control as ctl
from companion.core import navfn, reference, se3

NAV = navfn.NavParams()
CTRL = ctl.ControlParams()
SAFETY_M = 2 * NAV.radius_m
DT_S = 0.02
HALF_ANGLE_DEG = math.degrees(NAV.camera.half_angle_rad)
POS_TOL_M, SPEED_TOL_M_S, RATE_TOL_RAD_S = 0.05, 0.01, 0.01
PAPER_Q = np.array([(130, -40, 10), (140, -40, 10), (140, -50, 10), (140, -60, 10),
                    (130, -60, 15), (130, -50, 15), (130, -20, 0)], float)  # paper section V, z up
PAPER_NED = np.stack([PAPER_Q[:, 1], PAPER_Q[:, 0], -PAPER_Q[:, 2]], axis=1)  # ENU -> NED
CAMERA_EAST = se3.so3_exp(np.array([0.0, 0.0, np.pi / 2]))
FILMING = (0, 4, 5)  # q1, q5, q6: a neighbour inside the cone at the paper's yaw


def _view_angles_deg(R: np.ndarray, q: np.ndarray, i: int, cam: camera.CameraParams) -> np.ndarray:
    """Angles [deg] between agent i's boresight and every neighbour within the camera's range."""
    c = R[i] @ np.asarray(cam.boresight_frd)
    d = np.delete(q, i, 0) - q[i]
    r = np.linalg.norm(d, axis=1)
    cosang = (d @ c) / r
    return np.degrees(np.arccos(np.clip(cosang[r < cam.range_m], -1.0, 1.0)))


def test_paper_yaws_film_a_neighbour_at_q1_q5_q6_only():
    """The premise: at the paper's yaws the camera sees a neighbour inside its cone at q1
    (0 deg), q5 and q6 (26.6 deg), nowhere else; the relations' G is 1 at every target
    (all >= 10 m apart), so only the camera term can move anything."""
    R = np.broadcast_to(CAMERA_EAST, (7, 3, 3))
    for i in range(7):
        inside = _view_angles_deg(R, PAPER_NED, i, NAV.camera) < HALF_ANGLE_DEG
        assert inside.any() == (i in FILMING)
        assert navfn.G_value(R[i], PAPER_NED[i], np.delete(PAPER_NED, i, 0), NAV) == 1.0
    np.testing.assert_allclose(np.sort(_view_angles_deg(R, PAPER_NED, 4, NAV.camera))[0], 26.565, atol=1e-3)


def test_as_a_factor_of_G_the_camera_cannot_move_at_q5():
    """The fault of the factor form (camera module docstring): at q5 the factor for q4
    leaves G = 0.33 > X, so f = 0 and psi(g_d) = gamma/(gamma + G) = 0, the global minimum:
    the camera keeps filming q4. Reference: psi written out here from the factor."""
    cam = camera.CameraParams()
    R, q = CAMERA_EAST[None], PAPER_NED[[4]]
    log_phi, _, _ = camera.camera_log_factor(R, q, PAPER_NED[[3]][None], np.ones((1, 1), bool), cam)
    G = math.exp(log_phi[0, 0])
    print(f"factor form at q5: G = {G:.3f} (X = {NAV.x_threshold})")
    assert G > NAV.x_threshold
    gamma = 0.0  # at g_d
    assert gamma / (gamma + G) == 0.0
    # the cost form: psi(g_d) > 0 there, so g_d is not the minimum
    ev = navfn.evaluate(R, q, R, q, np.delete(PAPER_NED, 4, 0)[None], NAV)
    assert ev.camera_cost[0] > 0 and ev.psi[0] > 0 and np.linalg.norm(ev.dpsi[0, :3]) > 0


def _hover_at_targets(nav: navfn.NavParams, duration_s: float) -> asim.Trajectory:
    q = PAPER_NED
    R = np.broadcast_to(CAMERA_EAST, (7, 3, 3)).copy()
    R0 = R.copy()
    R0[0] = se3.so3_exp(np.array([0.0, 0.0, np.pi / 2 + np.radians(0.5)]))  # off q1's symmetric point
    sim = asim.SwarmSim(nav, CTRL, 1, 7)
    return asim.simulate(sim, asim.rest_state(q, R0), lambda t: asim.Targets(R, q), duration_s, DT_S)


def test_cameras_turn_away_at_q1_q5_q6_and_positions_converge():
    """All seven hold their targets (set point) with the paper's yaws; q1 starts 0.5 deg off
    (the paper's attitude-noise sigma: exactly on the boresight the gradient vanishes by
    symmetry). After 20 s, at rest (speed < 1 cm/s, rate < 0.01 rad/s): at q1, q5 and q6
    every neighbour in range is at least the half-angle off the boresight; every position
    within 5 cm of its target (the camera holds the attitude off g_d, and the position
    settles ~(l^2/2) w_R (g_a + g_b)/d ~ 2.6 cm off at 10 m, camera module docstring); the
    other four keep their exact targets. Without the camera term the three keep filming
    (angles 0 and 26.6 deg): the test discriminates."""
    tr = _hover_at_targets(NAV, 20.0)
    R, q = tr.R[-1], tr.q_ned[-1]
    err = np.linalg.norm(q - PAPER_NED, axis=1)
    speed = np.linalg.norm(tr.v_frd[-1], axis=1)
    rate = np.linalg.norm(tr.omega_frd[-1], axis=1)
    angles = {i: _view_angles_deg(R, q, i, NAV.camera).min() for i in FILMING}
    turned = np.degrees(np.linalg.norm(se3.so3_log(np.swapaxes(CAMERA_EAST, 0, 1)[None] @ R), axis=-1))
    print("cameras at rest: nearest neighbour off the boresight "
          + ", ".join(f"q{i + 1} {a:.2f} deg" for i, a in angles.items())
          + f"; attitude off g_d {np.round(turned[list(FILMING)], 1)} deg; position errors "
          + ", ".join(f"q{i + 1} {err[i] * 100:.2f} cm" for i in FILMING)
          + f"; max speed {speed.max():.2e} m/s, max rate {rate.max():.2e} rad/s")
    assert all(a >= HALF_ANGLE_DEG for a in angles.values())
    assert np.all(err < POS_TOL_M) and np.all(speed < SPEED_TOL_M_S) and np.all(rate < RATE_TOL_RAD_S)
    others = [i for i in range(7) if i not in FILMING]
    assert np.all(err[others] < 1e-6) and np.all(turned[others] < 1e-4)
    tr0 = _hover_at_targets(dataclasses.replace(NAV, camera=None), 20.0)
    angles0 = [_view_angles_deg(tr0.R[-1], tr0.q_ned[-1], i, NAV.camera).min() for i in FILMING]
    print(f"without the camera term: {np.round(angles0, 2)} deg")
    assert max(angles0) < HALF_ANGLE_DEG


# ----------------------------------------------------------------------------- hop by hop

LONGEST_HOP_M = float(np.linalg.norm(PAPER_NED[6] - PAPER_NED[5]))  # q6 -> q7, 33.5 m
HOP_S = 8.0
REST_FOR_S = 1.0  # the next hop departs once every agent has been at rest this long


def _fly_hops(n_hops: int) -> list[dict]:
    """Hop by hop: each hop is the paper's 8 s move q_i -> q_(i+1) (q7 -> q1) for all seven,
    flown on the moving reference; the next departs once all seven have been at rest for
    REST_FOR_S (within 5 cm, 1 cm/s, 0.01 rad/s), or at the hop's T_bound
    (agent_sim.time_bound_s: the longest hop plus half a circle of radius d_c/2 round the
    head-on partner). Hop 1 starts from rest at q_i with the paper's yaws (q1 0.5 deg off);
    later hops from where the previous one ended, cameras as they settled."""
    T_b = asim.time_bound_s(NAV, CTRL, HOP_S, LONGEST_HOP_M, math.pi * NAV.sensing_radius_m / 2, POS_TOL_M)
    R = np.broadcast_to(CAMERA_EAST, (7, 3, 3)).copy()
    R0 = R.copy()
    R0[0] = se3.so3_exp(np.array([0.0, 0.0, np.pi / 2 + np.radians(0.5)]))
    sim = asim.SwarmSim(NAV, CTRL, 1, 7)
    state = asim.rest_state(PAPER_NED, R0)
    slot = np.arange(7)
    out = []
    for _ in range(n_hops):
        nxt = (slot + 1) % 7
        start, goal = state.q_ned.copy(), PAPER_NED[nxt]
        sch = reference.MinJerkSchedule(np.array([state.t_s, state.t_s + HOP_S]), np.stack([start, goal]))
        t0, min_sep, rest_since, t_rest = state.t_s, np.inf, None, np.inf
        while state.t_s - t0 < T_b:
            r = reference.sample(sch, state.t_s)
            state, _ = sim.step(state, asim.Targets(R, r.pos_ned, r.vel_ned, r.acc_ned), DT_S)
            min_sep = min(min_sep, float(asim.min_separation(sim, state.q_ned)[0]))
            at_rest = (np.all(np.linalg.norm(state.q_ned - goal, axis=1) < POS_TOL_M)
                       and np.all(np.linalg.norm(state.v_frd, axis=1) < SPEED_TOL_M_S)
                       and np.all(np.linalg.norm(state.omega_frd, axis=1) < RATE_TOL_RAD_S)
                       and state.t_s - t0 > HOP_S)
            rest_since = (rest_since if rest_since is not None else state.t_s) if at_rest else None
            if rest_since is not None and state.t_s - rest_since >= REST_FOR_S:
                t_rest = rest_since - t0
                break
        filming = {int(s) + 1: float(_view_angles_deg(state.R, state.q_ned, a, NAV.camera).min())
                   for a, s in enumerate(nxt) if s in FILMING}
        out.append({"t_rest": t_rest, "bound": T_b, "min_sep": min_sep, "filming": filming,
                    "err": float(np.linalg.norm(state.q_ned - goal, axis=1).max())})
        slot = nxt
    return out


def _check_hops(hops: list[dict]) -> None:
    for h, res in enumerate(hops, 1):
        print(f"hop {h}: at rest {res['t_rest']:.1f} s after departure (bound {res['bound']:.1f} s), "
              f"min separation {res['min_sep']:.2f} m, max error {res['err'] * 100:.2f} cm, nearest neighbour "
              "off the boresight " + ", ".join(f"q{k} {v:.2f} deg" for k, v in sorted(res["filming"].items())))
    for res in hops:
        assert res["t_rest"] < res["bound"]
        assert res["min_sep"] >= SAFETY_M
        assert all(v >= HALF_ANGLE_DEG for v in res["filming"].values())


def test_paper_hops_first_two():
    """Bounded form: hop 1 (from the paper's start) and hop 2 (from hop 1's end, cameras at
    q1, q5, q6 turned away). Every later hop starts from the same slot-wise state as hop 2
    (the slots, not the agents, set the equilibria), so hops 3-7 repeat hop 2 with the
    agents relabelled; the slow test flies them anyway."""
    _check_hops(_fly_hops(2))


@pytest.mark.slow
def test_paper_hops_full_cycle():
    """All seven hops of the 56 s cycle, hop by hop."""
    _check_hops(_fly_hops(7))

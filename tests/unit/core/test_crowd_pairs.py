"""Two agents whose targets lie inside each other's sensing radius come to rest AT them.

Reference: the paper's Theorem 1 claim (every agent converges to g_d, no collision) for
targets closer than d_c = 8 m, where G_rel < 1 at the targets and the keep-right
tie-break of companion.core.control used to stay on and circle the agents round them
(control module docstring). Plant: companion.core.agent_sim (fully actuated, RKMK4),
control held at 50 Hz (dt = 20 ms) as the companion flies it, the moving min-jerk
reference with feed-forward over an 8 s hop (the paper's hop time).

Targets (0, -d/2, -10) and (0, +d/2, -10) NED, three approaches flown as three worlds of
one batch:
  head-on  starts (0, +12) and (0, -12): collinear, each flies through the other's target
           (the saddle of PAPER_NOTES 7: only the tie-break breaks it);
  crossing starts (-10, +(d/2 + 5)) and (-10, -(d/2 + 5)): the paths cross between the targets;
  parallel starts (-15, -d/2) and (-15, +d/2): side by side all the way.
Cameras north, as the paper points all cameras along one axis; at the targets the other
agent is 90 deg off the boresight, so the targets are camera-compatible.

Criteria (the issue's): from T_bound on, to T_bound + 5 s, every agent within 5 cm of its
target with speed below 1 cm/s (an orbit or a slow circulation fails the speed), and no
pair ever closer than r_i + r_j = 1.5 m (the safety distance the potential keeps; physical
contact is near 0.5 m). T_bound = agent_sim.time_bound_s with the straight path and a
detour of half a circle of radius d_c/2 around the other agent.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from companion.core import agent_sim as asim
from companion.core import control as ctl
from companion.core import navfn, reference

NAV = navfn.NavParams()
CTRL = ctl.ControlParams()
SAFETY_M = 2 * NAV.radius_m
HOP_S = 8.0
DT_S = 0.02
POS_TOL_M, SPEED_TOL_M_S = 0.05, 0.01
HOLD_CHECK_S = 5.0  # the at-rest criterion must hold this long after T_bound
APPROACHES = ("head-on", "crossing", "parallel")


def _pair_worlds(d_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Starts and goals (6, 3): three worlds of two agents, in APPROACHES order."""
    goal = np.array([[0.0, -d_m / 2, -10.0], [0.0, d_m / 2, -10.0]])
    starts = {
        "head-on": np.array([[0.0, 12.0, -10.0], [0.0, -12.0, -10.0]]),
        "crossing": np.array([[-10.0, d_m / 2 + 5, -10.0], [-10.0, -d_m / 2 - 5, -10.0]]),
        "parallel": np.array([[-15.0, -d_m / 2, -10.0], [-15.0, d_m / 2, -10.0]]),
    }
    return np.concatenate([starts[a] for a in APPROACHES]), np.concatenate([goal] * len(APPROACHES))


def _fly(nav: navfn.NavParams, ctrl: ctl.ControlParams, d_m: float, duration_s: float) -> tuple:
    S, Gl = _pair_worlds(d_m)
    R = np.broadcast_to(np.eye(3), (len(S), 3, 3)).copy()  # cameras north
    sim = asim.SwarmSim(nav, ctrl, len(APPROACHES), 2)
    sch = reference.MinJerkSchedule(np.array([0.0, HOP_S]), np.stack([S, Gl]))

    def tf(t):
        r = reference.sample(sch, t)
        return asim.Targets(R, r.pos_ned, r.vel_ned, r.acc_ned)

    tr = asim.simulate(sim, asim.rest_state(S, R), tf, duration_s, DT_S)
    return S, Gl, tr


def _bound_s(nav: navfn.NavParams, ctrl: ctl.ControlParams, S: np.ndarray, Gl: np.ndarray) -> float:
    path = float(np.linalg.norm(Gl - S, axis=1).max())
    return asim.time_bound_s(nav, ctrl, HOP_S, path, math.pi * nav.sensing_radius_m / 2, POS_TOL_M)


def _check_at_rest(nav: navfn.NavParams, ctrl: ctl.ControlParams, d_m: float, label: str) -> None:
    S, Gl = _pair_worlds(d_m)
    T_b = _bound_s(nav, ctrl, S, Gl)
    _, _, tr = _fly(nav, ctrl, d_m, T_b + HOLD_CHECK_S)
    err = np.linalg.norm(tr.q_ned - Gl[None], axis=-1)
    speed = np.linalg.norm(tr.v_frd, axis=-1)
    ok = (err < POS_TOL_M) & (speed < SPEED_TOL_M_S)
    t_rest = [asim.settle_time(tr.t_s, ok[:, 2 * w:2 * w + 2]) for w in range(len(APPROACHES))]
    tail = tr.t_s >= T_b
    min_sep = tr.min_sep_m.min(axis=0)
    for w, a in enumerate(APPROACHES):
        print(f"{label}, targets {d_m:g} m apart, {a}: at rest (5 cm, 1 cm/s) from {t_rest[w]:.1f} s "
              f"(bound {T_b:.1f} s); final error {err[-1, 2 * w:2 * w + 2].max() * 1e3:.2f} mm, "
              f"speed {speed[-1, 2 * w:2 * w + 2].max() * 1e3:.3f} mm/s; min separation {min_sep[w]:.2f} m")
    assert np.all(ok[tail]), f"not at rest after T_bound = {T_b:.1f} s: times {t_rest}"
    assert np.all(min_sep >= SAFETY_M)


def test_targets_5_m_apart_reached_at_rest():
    """Defaults (X = 0.3; G at 5 m = 0.508 > X): all three approaches at rest at the targets."""
    assert navfn.G_value(np.eye(3), np.zeros(3), np.array([[0.0, 5.0, 0.0]]), NAV) > NAV.x_threshold
    _check_at_rest(NAV, CTRL, 5.0, "defaults")


def test_targets_3_m_apart_reached_at_rest_when_they_satisfy_G_above_X():
    """G(3 m) = 0.157: below the default X = 0.3, so 3 m targets violate the paper's
    requirement G_i > X (the validator rejects them). With X = 0.1 they satisfy it and the
    law comes to rest at them. X also sets the reference's yield and f's reach (G <= X)."""
    G3 = navfn.G_value(np.eye(3), np.zeros(3), np.array([[0.0, 3.0, 0.0]]), NAV)
    assert 0.1 < G3 < NAV.x_threshold
    _check_at_rest(dataclasses.replace(NAV, x_threshold=0.1), CTRL, 3.0, "X = 0.1")


def test_targets_3_m_apart_at_default_X_settle_where_G_reaches_X():
    """The documented outcome for targets that violate G_i > X (X = 0.3, 3 m): f > 0 at the
    targets moves psi's minimum out to where G = X, i.e. the pair ends about 4 m apart
    (G(4 m) = 0.313), each ~0.5 m off its target. Asserted: no agent within 0.3 m of its
    target, and the final separation between 3.6 and 4.4 m (G = X lies at 3.97 m for one
    neighbour; the slack covers the held-control wobble measured at ~4 cm/s there)."""
    S, Gl, tr = _fly(NAV, CTRL, 3.0, 30.0)
    err = np.linalg.norm(tr.q_ned[-1] - Gl, axis=-1)
    sep = np.linalg.norm(tr.q_ned[-1, 0::2] - tr.q_ned[-1, 1::2], axis=-1)
    print(f"3 m targets at X = 0.3: final errors {np.round(err, 3)} m, separations {np.round(sep, 2)} m")
    assert np.all(err > 0.3)
    assert np.all((sep > 3.6) & (sep < 4.4))


def test_without_the_fade_the_tie_break_circles_the_targets():
    """The test discriminates: with the tie-break at full strength down to the target
    (inner radius 0, outer 1 mm; the earlier law) the same 5 m pair does not come to rest:
    at the end some agent still moves faster than 1 cm/s or sits more than 5 cm off."""
    old = dataclasses.replace(CTRL, tiebreak_inner_m=0.0, tiebreak_outer_m=1e-3)
    S, Gl, tr = _fly(NAV, old, 5.0, 40.0)
    err = np.linalg.norm(tr.q_ned[-1] - Gl, axis=-1)
    speed = np.linalg.norm(tr.v_frd[-1], axis=-1)
    print(f"no fade: final errors {np.round(err, 3)} m, speeds {np.round(speed, 3)} m/s")
    assert np.any((err > POS_TOL_M) | (speed > SPEED_TOL_M_S))


def test_tie_break_off_leaves_the_head_on_pair_deadlocked():
    """And the tie-break is needed: with kappa = 0 the collinear head-on (world 0) stops
    short and stays (PAPER_NOTES 7's saddle), more than 4 m from its targets at 30 s; with
    the default kappa it resolves (tests above)."""
    S, Gl, tr = _fly(NAV, dataclasses.replace(CTRL, tiebreak_m_s2=0.0), 5.0, 30.0)
    err = np.linalg.norm(tr.q_ned[-1, :2] - Gl[:2], axis=-1)
    print(f"kappa = 0: head-on errors at 30 s {np.round(err, 2)} m")
    assert np.all(err > 4.0)

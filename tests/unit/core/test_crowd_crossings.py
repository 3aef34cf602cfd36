"""Crowds crossing through one point to targets inside each other's sensing radius.

Reference: the paper's Theorem 1 claim (convergence to g_d, no collision), for n = 5, 6
and 8 agents on a circle swapping antipodally through its centre (goal_i = -start_i in
the horizontal plane), so that every path crosses every other one at the centre, and the
targets (the antipodes) are closer than d_c = 8 m to their neighbours (chords 7.05 m for
five and 6.0 m for six on a 6 m circle, 6.1 m for eight on an 8 m circle). Eight on a 6 m
circle would put the targets 4.6 m apart with G = 0.122 < X: that violates the paper's
requirement G_i > X at targets (asserted below) and is not a convergence case.
Plant: companion.core.agent_sim, fully actuated, control held at 50 Hz, moving min-jerk
reference with feed-forward; the hop takes R seconds (2 m/s mean across the diameter).

Variants per n, each over seeds: coplanar (all at 10 m height) and with altitude offsets
of -0.3, 0, +0.3 m by index; per seed a random rotation of the circle, +-0.03 rad of angular
jitter and 5 cm (1 sigma) of position noise on starts and goals. Target yaws point
radially outward, so no target camera sees a neighbour (camera cost 0, asserted): the
targets are exact minima of psi. The start attitudes are the target ones, so at the start
every camera looks across the circle at the others (the camera term is active in flight).

Criteria: from T_bound (agent_sim.time_bound_s: the diameter plus a detour of half a circle
of radius R + d_c/2, i.e. round the outside of the crowd) to T_bound + 3 s, every agent
within 5 cm and 0.05 rad of g_d with speed < 1 cm/s (no deadlock: a stuck agent fails the
distance; no orbit: a circulating one fails the speed), and no pair ever closer than
r_i + r_j = 1.5 m (the safety distance of the potential; physical contact ~0.5 m).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core import agent_sim as asim
from companion.core import control as ctl
from companion.core import navfn, reference, se3

NAV = navfn.NavParams()
CTRL = ctl.ControlParams()
SAFETY_M = 2 * NAV.radius_m
DT_S = 0.02
POS_TOL_M, ATT_TOL_RAD, SPEED_TOL_M_S = 0.05, 0.05, 0.01
HOLD_CHECK_S = 3.0
RINGS = {5: 6.0, 6: 6.0, 8: 8.0}  # n -> circle radius [m]


def _ring_worlds(n: int, radius_m: float, seeds: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starts, goals (W n, 3) and goal attitudes (W n, 3, 3): for each seed a coplanar and
    an altitude-offset world (module docstring)."""
    S, Gl, Rd = [], [], []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        ang = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(n) / n + rng.uniform(-0.03, 0.03, n)
        for dz in (0.0, 0.3):
            z = -10.0 + dz * ((np.arange(n) % 3) - 1)
            s = np.stack([radius_m * np.cos(ang), radius_m * np.sin(ang), z], 1) + rng.normal(0, 0.05, (n, 3))
            g = np.stack([-radius_m * np.cos(ang), -radius_m * np.sin(ang), z], 1) + rng.normal(0, 0.05, (n, 3))
            yaw = np.arctan2(g[:, 1], g[:, 0])  # radially outward at the target
            S.append(s)
            Gl.append(g)
            Rd.append(se3.so3_exp(np.stack([np.zeros(n), np.zeros(n), yaw], 1)))
    return np.concatenate(S), np.concatenate(Gl), np.concatenate(Rd)


def _check_crossing(n: int, seeds: list[int]) -> None:
    radius = RINGS[n]
    S, Gl, Rd = _ring_worlds(n, radius, seeds)
    W = len(S) // n
    for w in range(W):
        g = Gl[w * n:(w + 1) * n]
        for i in range(n):
            others = np.delete(g, i, 0)
            assert navfn.G_value(Rd[w * n + i], g[i], others, NAV) > NAV.x_threshold
            assert navfn.camera_cost_value(Rd[w * n + i], g[i], others, NAV) == 0.0
    hop_s = radius
    T_b = asim.time_bound_s(NAV, CTRL, hop_s, 2 * radius + 0.5, math.pi * (radius + NAV.sensing_radius_m / 2),
                            POS_TOL_M)
    sim = asim.SwarmSim(NAV, CTRL, W, n)
    sch = reference.MinJerkSchedule(np.array([0.0, hop_s]), np.stack([S, Gl]))

    def tf(t):
        r = reference.sample(sch, t)
        return asim.Targets(Rd, r.pos_ned, r.vel_ned, r.acc_ned)

    tr = asim.simulate(sim, asim.rest_state(S, Rd), tf, T_b + HOLD_CHECK_S, DT_S)
    err = np.linalg.norm(tr.q_ned - Gl[None], axis=-1)
    att = np.linalg.norm(se3.so3_log(np.swapaxes(Rd, -1, -2)[None] @ tr.R), axis=-1)
    speed = np.linalg.norm(tr.v_frd, axis=-1)
    ok = (err < POS_TOL_M) & (att < ATT_TOL_RAD) & (speed < SPEED_TOL_M_S)
    t_rest = np.array([asim.settle_time(tr.t_s, ok[:, w * n:(w + 1) * n]) for w in range(W)])
    min_sep = tr.min_sep_m.min(axis=0)
    print(f"{n} agents, {radius:g} m circle, seeds {seeds} (coplanar, offset): at rest from "
          f"{np.round(t_rest, 1).tolist()} s (bound {T_b:.1f} s); min separation {np.round(min_sep, 2).tolist()} m; "
          f"final max error {err[-1].max() * 1e3:.2f} mm, speed {speed[-1].max() * 1e3:.3f} mm/s")
    assert np.all(ok[tr.t_s >= T_b]), f"not at rest after T_bound = {T_b:.1f} s: {t_rest}"
    assert np.all(min_sep >= SAFETY_M)


def test_eight_on_a_6_m_circle_violates_G_above_X():
    """Why eight agents fly on an 8 m circle: on a 6 m one their targets have G = 0.122 < X."""
    ang = 2 * np.pi * np.arange(8) / 8
    g = np.stack([6 * np.cos(ang), 6 * np.sin(ang), np.full(8, -10.0)], 1)
    assert navfn.G_value(np.eye(3), g[0], g[1:], NAV) < NAV.x_threshold


@pytest.mark.parametrize("n", sorted(RINGS))
def test_crossing_through_the_centre(n):
    """Bounded form: one seed (a coplanar and an altitude-offset world)."""
    _check_crossing(n, [1])


@pytest.mark.slow
@pytest.mark.parametrize("n", sorted(RINGS))
def test_crossing_through_the_centre_more_seeds(n):
    """Three more seeds (six worlds per n)."""
    _check_crossing(n, [2, 3, 4])

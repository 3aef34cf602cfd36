"""Moving reference between waypoints, with feed-forward (pure numpy).

PAPER_NOTES 4: with k = 1 the navigation function attracts weakly far from the goal (a
set-point hop of the paper's scenario took 18-25 s or stalled). So the target of gamma_i
moves along a smooth path between consecutive waypoints and the law gets its velocity
and acceleration as feed-forward (companion.core.control): an 8 s hop is flown in its
8 s slot. The plain set-point form (a constant target, ``vel = acc = 0``) stays
available for the theorems' checks.

Each hop is a minimum-jerk (quintic) segment with zero velocity and acceleration at both
ends (Flash & Hogan 1985):
    p(t) = p0 + (p1 - p0) s(tau),  s = 10 tau^3 - 15 tau^4 + 6 tau^5,  tau = (t - t0)/T,
    v = (p1 - p0) s'(tau)/T,  a = (p1 - p0) s''(tau)/T^2,
with peak speed 1.875 |p1 - p0|/T and peak acceleration 5.774 |p1 - p0|/T^2. Before
the first time the reference waits at the first waypoint; after the last it holds the
last one. The attitude target of a hop is the hop's end attitude (a step at the hop
start; the attitude loop is fast compared with an 8 s hop).

API
---
``MinJerkSchedule(times_s (K,), pos_ned (K, N, 3), R (K, N, 3, 3) | None)``: waypoint
    k is reached at times_s[k] (strictly increasing); N agents share the times.
``sample(schedule, t_s) -> RefSample(pos_ned (N,3), vel_ned (N,3), acc_ned (N,3), R (N,3,3))``
``hop_fraction(tau) -> (s, s', s'')`` the quintic and its derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class ReferenceError(ValueError):
    """Ill-formed waypoint schedule."""


@dataclass(frozen=True)
class MinJerkSchedule:
    """Waypoints reached at ``times_s``; positions NED [m], attitudes body->NED."""

    times_s: np.ndarray  # (K,)
    pos_ned: np.ndarray  # (K, N, 3)
    R: np.ndarray | None = None  # (K, N, 3, 3); None = identity

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=float)
        p = np.asarray(self.pos_ned, dtype=float)
        if t.ndim != 1 or t.size < 1 or np.any(np.diff(t) <= 0):
            raise ReferenceError("times_s must be a non-empty strictly increasing 1-D array")
        if p.ndim != 3 or p.shape[0] != t.size or p.shape[2] != 3:
            raise ReferenceError(f"pos_ned must have shape (K, N, 3) with K = {t.size}, got {p.shape}")
        if self.R is not None and np.asarray(self.R).shape != p.shape[:2] + (3, 3):
            raise ReferenceError("R must have shape (K, N, 3, 3)")


@dataclass(frozen=True)
class RefSample:
    """Reference at one instant for N agents."""

    pos_ned: np.ndarray
    vel_ned: np.ndarray
    acc_ned: np.ndarray
    R: np.ndarray


def hop_fraction(tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk fraction s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1], s', s''."""
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    s = t**3 * (10.0 - 15.0 * t + 6.0 * t * t)
    ds = 30.0 * t * t * (1.0 - t) ** 2
    dds = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    return s, ds, dds


def sample(schedule: MinJerkSchedule, t_s: float) -> RefSample:
    """Reference position, velocity, acceleration and attitude at time ``t_s``."""
    times = np.asarray(schedule.times_s, dtype=float)
    P = np.asarray(schedule.pos_ned, dtype=float)
    N = P.shape[1]
    Rs = None if schedule.R is None else np.asarray(schedule.R, dtype=float)
    if t_s <= times[0] or times.size == 1:
        k = 0 if t_s <= times[0] else times.size - 1
        R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy() if Rs is None else Rs[k].copy()
        z = np.zeros((N, 3))
        return RefSample(P[k].copy(), z, z.copy(), R)
    if t_s >= times[-1]:
        R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy() if Rs is None else Rs[-1].copy()
        z = np.zeros((N, 3))
        return RefSample(P[-1].copy(), z, z.copy(), R)
    k = int(np.searchsorted(times, t_s, side="right")) - 1
    T = times[k + 1] - times[k]
    s, ds, dds = hop_fraction((t_s - times[k]) / T)
    d = P[k + 1] - P[k]
    R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy() if Rs is None else Rs[k + 1].copy()
    return RefSample(P[k] + s * d, d * (ds / T), d * (dds / T**2), R)

"""Truth collision detection between vehicles and minimum-separation tracking.

Between two checks the vehicles are assumed to move in straight lines, so the closest
approach of every pair inside the interval is found exactly (a quadratic in s in [0, 1]
for the relative position d0 + s (d1 - d0)): checking at the 50 Hz tick does not miss a
near miss that happens between ticks. A contact is a pair closer than
``contact_distance_m`` (default 0.5 m: 450 mm frame plus propellers, DESIGN §4); a
contact event is counted when a pair enters contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CollisionConfig:
    """Contact threshold between vehicle centres [m] (DESIGN §4: ~0.5 m)."""

    contact_distance_m: float = 0.5


@dataclass(frozen=True)
class ContactEvent:
    """A pair (0-based indices i < j) entering contact at t_s, closest distance [m]."""

    t_s: float
    i: int
    j: int
    distance_m: float


@dataclass(frozen=True)
class CollisionState:
    """Running truth: minimum separation (and when, which pair), contacts so far."""

    min_separation_m: float
    min_pair: tuple[int, int] | None
    min_time_s: float | None
    in_contact: np.ndarray          # (N, N) bool, pairs currently in contact
    contacts: tuple[ContactEvent, ...]
    pos_prev_ned_m: np.ndarray | None
    t_prev_s: float | None

    @classmethod
    def initial(cls, n: int) -> "CollisionState":
        """Nothing seen yet."""
        return cls(np.inf, None, None, np.zeros((n, n), dtype=bool), (), None, None)


def pairwise_distances(pos_ned_m: np.ndarray) -> np.ndarray:
    """(N, N) Euclidean distances between vehicle positions (N, 3)."""
    d = pos_ned_m[:, None, :] - pos_ned_m[None, :, :]
    return np.sqrt((d * d).sum(axis=2))


def closest_approach(pos0_ned_m: np.ndarray, pos1_ned_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, N) minimum distance over linear motion pos0 -> pos1, and the fraction s in [0, 1]."""
    d0 = pos0_ned_m[:, None, :] - pos0_ned_m[None, :, :]
    d1 = pos1_ned_m[:, None, :] - pos1_ned_m[None, :, :]
    rel = d1 - d0
    a = (rel * rel).sum(axis=2)
    b = (d0 * rel).sum(axis=2)
    s = np.clip(np.where(a > 0.0, -b / np.where(a > 0.0, a, 1.0), 0.0), 0.0, 1.0)
    closest = d0 + s[:, :, None] * rel
    return np.sqrt((closest * closest).sum(axis=2)), s


def update(state: CollisionState, pos_ned_m: np.ndarray, t_s: float,
           config: CollisionConfig) -> tuple[CollisionState, tuple[ContactEvent, ...]]:
    """Fold the positions at t_s into the running state; returns (state, new contacts)."""
    n = pos_ned_m.shape[0]
    if state.pos_prev_ned_m is None or n < 2:
        dist = pairwise_distances(pos_ned_m)
        frac = np.ones((n, n))
        t0 = t_s
    else:
        dist, frac = closest_approach(state.pos_prev_ned_m, pos_ned_m)
        t0 = state.t_prev_s
    upper = np.triu(np.ones((n, n), dtype=bool), k=1)
    min_sep, min_pair, min_time = state.min_separation_m, state.min_pair, state.min_time_s
    if n >= 2:
        masked = np.where(upper, dist, np.inf)
        k = int(np.argmin(masked))
        i, j = divmod(k, n)
        if masked[i, j] < min_sep:
            min_sep, min_pair = float(masked[i, j]), (i, j)
            min_time = float(t0 + frac[i, j] * (t_s - t0))
    touching = (dist < config.contact_distance_m) & upper
    fresh = touching & ~state.in_contact
    events = tuple(
        ContactEvent(float(t0 + frac[i, j] * (t_s - t0)), int(i), int(j), float(dist[i, j]))
        for i, j in zip(*np.nonzero(fresh))
    )
    # a pair stays "in contact" while the current positions are within the threshold
    now = (pairwise_distances(pos_ned_m) < config.contact_distance_m) & upper
    new_state = CollisionState(min_sep, min_pair, min_time, now, state.contacts + events,
                               pos_ned_m.copy(), t_s)
    return new_state, events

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

from sitl_mock.base import kernels
from sitl_mock.base.jit import use_compiled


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
    pairs: tuple[np.ndarray, ...] = ()
    """Index arrays (i, j), i < j, of all pairs (row-major upper triangle); () = not yet."""

    @classmethod
    def initial(cls, n: int) -> "CollisionState":
        """Nothing seen yet."""
        return cls(np.inf, None, None, np.zeros((n, n), dtype=bool), (), None, None,
                   tuple(np.triu_indices(n, k=1)))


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


def _closest_pairs(prev: np.ndarray, pos: np.ndarray, iu: np.ndarray, ju: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(closest distance, its fraction of the interval, distance now) per pair, numpy."""
    d1 = pos[iu] - pos[ju]
    now_dist = np.sqrt((d1 * d1).sum(axis=1))
    d0 = prev[iu] - prev[ju]
    rel = d1 - d0
    a = (rel * rel).sum(axis=1)
    b = (d0 * rel).sum(axis=1)
    frac = np.minimum(np.maximum(-b / np.maximum(a, 1e-300), 0.0), 1.0)
    closest = d0 + frac[:, None] * rel
    return np.sqrt((closest * closest).sum(axis=1)), frac, now_dist


def update(state: CollisionState, pos_ned_m: np.ndarray, t_s: float,
           config: CollisionConfig, compiled: bool | None = None,
           ) -> tuple[CollisionState, tuple[ContactEvent, ...]]:
    """Fold the positions at t_s into the running state; returns (state, new contacts).

    Works on the vector of the N (N - 1) / 2 pairs; the closest approach of each pair over
    the straight-line motion since the previous call is what counts (see module doc).
    ``compiled``: the pair loop in ``kernels.closest_approach_kernel`` (True) or numpy
    (False); None the default (sitl_mock.base.jit.use_compiled). Both give the same numbers."""
    n = pos_ned_m.shape[0]
    if n < 2:
        return CollisionState(state.min_separation_m, state.min_pair, state.min_time_s,
                              state.in_contact, state.contacts, pos_ned_m.copy(), t_s,
                              state.pairs), ()
    pairs = state.pairs or tuple(np.triu_indices(n, k=1))
    iu, ju = pairs
    first = state.pos_prev_ned_m is None
    prev = pos_ned_m if first else state.pos_prev_ned_m
    if use_compiled(compiled):
        m = iu.shape[0]
        dist, frac, now_dist = np.empty(m), np.empty(m), np.empty(m)
        kernels.closest_approach_kernel(np.ascontiguousarray(prev, dtype=float),
                                        np.ascontiguousarray(pos_ned_m, dtype=float),
                                        iu, ju, dist, frac, now_dist)
    else:
        dist, frac, now_dist = _closest_pairs(prev, pos_ned_m, iu, ju)
    if first:
        dist, frac, t0 = now_dist, np.ones_like(now_dist), t_s
    else:
        t0 = state.t_prev_s
    min_sep, min_pair, min_time = state.min_separation_m, state.min_pair, state.min_time_s
    k = int(np.argmin(dist))
    if dist[k] < min_sep:
        min_sep, min_pair = float(dist[k]), (int(iu[k]), int(ju[k]))
        min_time = float(t0 + frac[k] * (t_s - t0))
    thr = config.contact_distance_m
    was = state.in_contact[iu, ju]
    fresh = np.nonzero((dist < thr) & ~was)[0]
    events = tuple(ContactEvent(float(t0 + frac[m] * (t_s - t0)), int(iu[m]), int(ju[m]), float(dist[m]))
                   for m in fresh)
    in_contact = np.zeros((n, n), dtype=bool)
    in_contact[iu, ju] = now_dist < thr  # in contact while the current positions are close
    return CollisionState(min_sep, min_pair, min_time, in_contact, state.contacts + events,
                          pos_ned_m.copy(), t_s, pairs), events

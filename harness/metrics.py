"""Metrics of one flown scenario, from truth trajectories and the agents' step records (pure).

Inputs: truth sample times ``t_s`` (T,) and positions ``pos_m`` (T, N, 3) restricted to the
comparison window (mission time 0 to the end of the hold), each UAV's start and goal, and
per-agent step records (harness.methods.base.StepRecord). Definitions:

- ``contacts``: pair contact events, a pair entering ``contact_m`` (the mission's
  contact_distance_m, 0.5 m: frames touching) counted once per entry.
- ``min_sep_m``: the smallest distance between any two UAVs.
- ``time_below_s``: time during which some pair is closer than ``safety_m`` (1.5 m).
- ``time_to_goal_s``: per UAV, from departure to the first instant after which it stays within
  ``goal_tol_m`` of its goal to the window's end (NaN if it does not); the mean over UAVs
  that arrive, and ``arrived`` how many did.
- ``success``: every UAV arrived and no contact.
- ``deadlocks``: UAVs that, away from their goal (> goal_tol_m), made less than ``progress_m``
  of progress towards it over some ``deadlock_s`` (5 s) interval after their reference had
  arrived (before that the reference itself sets the pace).
- ``orbiting``: UAVs whose mean speed over the last ``settle_s`` of the window, within
  2 goal_tol_m of the goal, exceeds ``orbit_speed_m_s`` (circling or chattering at the goal);
  ``goal_speed_m_s`` the largest such mean speed.
- ``path_ratio``: path length over the window over the straight start-goal distance, mean over
  the UAVs that arrived (one that stalled short of its goal would count as efficient).
- ``effort_m2_s3``: per UAV, the integral of |u|^2 over the window, u the commanded
  acceleration above gravity, mean over UAVs (rectangle rule on the record times).
- ``compute_us``: mean CPU time of one control step per agent [us]; ``compute_p95_us``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class MetricParams:
    """Thresholds (module docstring)."""

    contact_m: float = 0.5  # the mission's contact_distance_m
    safety_m: float = 1.5  # the paper's safety distance r_i + r_j
    goal_tol_m: float = 1.0  # within this of the goal counts as there
    deadlock_s: float = 5.0
    progress_m: float = 0.5  # less progress than this over deadlock_s is a stall
    settle_s: float = 4.0
    orbit_speed_m_s: float = 0.3

    def __post_init__(self) -> None:
        if min(asdict(self).values()) <= 0:
            raise ValueError("metric thresholds must be positive")


@dataclass(frozen=True)
class RunMetrics:
    """One run's metrics (module docstring)."""

    success: bool
    contacts: int
    min_sep_m: float
    time_below_s: float
    time_to_goal_s: float
    arrived: int
    n: int
    deadlocks: int
    orbiting: int
    goal_speed_m_s: float
    path_ratio: float
    effort_m2_s3: float
    compute_us: float
    compute_p95_us: float
    solver_failures: int


def pair_distances(pos_m: np.ndarray) -> np.ndarray:
    """(T, P) distances of every pair i < j."""
    n = pos_m.shape[1]
    i, j = np.triu_indices(n, 1)
    return np.linalg.norm(pos_m[:, i, :] - pos_m[:, j, :], axis=2)


def contact_events(d_pairs: np.ndarray, contact_m: float) -> int:
    """Entries of any pair into d < contact_m (a pair already inside at the start counts once)."""
    inside = d_pairs < contact_m
    starts = inside[0].sum() + np.logical_and(inside[1:], ~inside[:-1]).sum()
    return int(starts)


def sample_dt(t_s: np.ndarray) -> np.ndarray:
    """Duration each sample stands for (forward difference, the last one repeats the previous)."""
    if len(t_s) < 2:
        return np.zeros(len(t_s))
    d = np.diff(t_s)
    return np.append(d, d[-1])


def arrival_time(t_s: np.ndarray, dist_to_goal_m: np.ndarray, tol_m: float) -> float:
    """First time after which the distance stays <= tol_m to the end; NaN if it ends outside."""
    outside = dist_to_goal_m > tol_m
    if outside[-1]:
        return math.nan
    if not outside.any():
        return float(t_s[0])
    k = int(np.nonzero(outside)[0][-1]) + 1
    return float(t_s[k])


def stalled(t_s: np.ndarray, dist_to_goal_m: np.ndarray, t_from_s: float, p: MetricParams) -> bool:
    """Some deadlock_s interval after t_from_s, away from the goal, with less than progress_m of progress."""
    for k in np.nonzero(t_s >= t_from_s)[0]:
        k2 = int(np.searchsorted(t_s, t_s[k] + p.deadlock_s))
        if k2 >= len(t_s):
            break
        seg = dist_to_goal_m[k:k2 + 1]
        if seg.min() > p.goal_tol_m and dist_to_goal_m[k] - seg.min() < p.progress_m:
            return True
    return False


def path_length(pos_m: np.ndarray) -> float:
    """Length of a (T, 3) polyline [m]."""
    return float(np.linalg.norm(np.diff(pos_m, axis=0), axis=1).sum())


def effort(t_s: Sequence[float], accel_m_s2: np.ndarray) -> float:
    """Integral of |u|^2 dt by the rectangle rule on the sample times [m^2/s^3]."""
    t = np.asarray(t_s, float)
    if len(t) < 2:
        return 0.0
    u2 = np.sum(np.asarray(accel_m_s2, float) ** 2, axis=1)
    return float(np.sum(u2 * sample_dt(t)))


def run_metrics(t_s: np.ndarray, pos_m: np.ndarray, starts_m: np.ndarray, goals_m: np.ndarray, depart_s: float,
                ref_arrive_s: float, records: Sequence[Sequence], p: MetricParams = MetricParams()) -> RunMetrics:
    """All metrics of one run (module docstring); ``records`` one list of StepRecord per UAV."""
    n = pos_m.shape[1]
    dp = pair_distances(pos_m)
    dmin = dp.min(axis=1) if dp.size else np.full(len(t_s), math.inf)
    dt = sample_dt(t_s)
    dist_goal = np.linalg.norm(pos_m - goals_m[None], axis=2)  # (T, N)
    arrivals = [arrival_time(t_s, dist_goal[:, i], p.goal_tol_m) for i in range(n)]
    ttg = [a - depart_s for a in arrivals if not math.isnan(a)]
    deadlocks = sum(stalled(t_s, dist_goal[:, i], ref_arrive_s, p) for i in range(n))
    late = t_s >= t_s[-1] - p.settle_s
    speeds = []
    for i in range(n):
        seg = pos_m[late, i]
        if len(seg) > 1 and np.all(dist_goal[late, i] <= 2 * p.goal_tol_m):
            speeds.append(path_length(seg) / (t_s[late][-1] - t_s[late][0]))
    straight = np.linalg.norm(goals_m - starts_m, axis=1)
    ratios = [path_length(pos_m[:, i]) / straight[i] for i in range(n)
              if straight[i] > p.goal_tol_m and not math.isnan(arrivals[i])]
    efforts = [effort([r.t_mission_s for r in rec], np.array([r.accel_cmd_ned_m_s2 for r in rec]))
               for rec in records if len(rec)]
    comp = np.array([r.compute_s for rec in records for r in rec]) * 1e6
    contacts = contact_events(dp, p.contact_m) if dp.size else 0
    return RunMetrics(
        success=bool(len(ttg) == n and contacts == 0), contacts=contacts, min_sep_m=float(dmin.min()),
        time_below_s=float(dt[dmin < p.safety_m].sum()), time_to_goal_s=float(np.mean(ttg)) if ttg else math.nan,
        arrived=len(ttg), n=n, deadlocks=int(deadlocks), orbiting=int(sum(s > p.orbit_speed_m_s for s in speeds)),
        goal_speed_m_s=float(max(speeds)) if speeds else math.nan,
        path_ratio=float(np.mean(ratios)) if ratios else math.nan,
        effort_m2_s3=float(np.mean(efforts)) if efforts else math.nan,
        compute_us=float(comp.mean()) if comp.size else math.nan,
        compute_p95_us=float(np.percentile(comp, 95)) if comp.size else math.nan,
        solver_failures=sum(int(r.solver_failed) for rec in records for r in rec))

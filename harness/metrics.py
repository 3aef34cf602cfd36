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

A mission of several hops (``mission_metrics``, harness.scenarios' ``paper_mission``: 21 hops
of 8 s per UAV, no hold, the window ending with the last hop's arrival) keeps contacts,
min_sep_m, time_below_s, effort and compute as above (they are about the whole window
whatever its hops). The others were written for one hop and an arrival that is followed by a
hold; their mission forms:

- per-hop arrival, as ``mission report``'s "hops on time" (mission.report_flight.hop_metrics):
  a hop is reached if the UAV comes within ``goal_tol_m`` (1 m, report_flight.HOP_REACHED_M)
  of its target between the hop's departure and the next hop's departure (the last hop: its
  arrival plus hold, the window's end); ``hops_reached`` of ``hops_total``. Passing through
  counts: the next hop departs at the arrival, so there is no hold in which to stay.
- ``arrived``: UAVs that reached every hop of theirs; ``success``: every hop of every UAV
  reached and no contact.
- ``time_to_goal_s``: per reached hop, from its departure to its first instant within
  ``goal_tol_m``; the mean over reached hops (the schedule's own is hop_time_s, 8 s).
- ``path_ratio``: per UAV, path length over the window over the sum of its hops' straight
  origin-target distances (the route's polyline), mean over the UAVs that reached every hop
  (one that cut a hop short of its target would count as efficient).
- ``deadlocks``: not applicable (None, "—"): with no hold, every reference arrival is the
  next departure, so there is no interval after the reference has arrived in which a stall
  is the UAV's own and not the reference's pace; a UAV that stalls misses its hops and shows
  in ``hops_reached``.
- ``orbiting`` and ``goal_speed_m_s``: not applicable (None, NaN): the window's last
  ``settle_s`` lie inside the last hop, every UAV flying to its target by schedule.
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
    deadlocks: int | None
    """None: not applicable (a mission of several hops)."""
    orbiting: int | None
    goal_speed_m_s: float
    path_ratio: float
    effort_m2_s3: float
    compute_us: float
    compute_p95_us: float
    solver_failures: int
    hops_reached: int | None = None
    """Hops reached (a mission of several hops, ``mission_metrics``); None for one hop."""
    hops_total: int | None = None


@dataclass(frozen=True)
class HopWindow:
    """One scheduled hop of one UAV: from ``origin_m`` departing at ``depart_s`` to ``target_m``,
    counted as reached if within goal_tol_m of it by ``end_s`` (the next hop's departure)."""

    depart_s: float
    end_s: float
    origin_m: tuple[float, float, float]
    target_m: tuple[float, float, float]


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


def hop_reached_time(t_s: np.ndarray, pos_m: np.ndarray, hop: HopWindow, tol_m: float) -> float:
    """First instant in [depart_s, end_s] at which the (T, 3) positions are within tol_m of the
    hop's target (mission.report_flight.hop_metrics); NaN if none."""
    w = (t_s >= hop.depart_s) & (t_s <= hop.end_s + 1e-9)
    hit = np.flatnonzero(np.linalg.norm(pos_m[w] - np.asarray(hop.target_m), axis=1) <= tol_m)
    return float(t_s[w][hit[0]]) if hit.size else math.nan


@dataclass(frozen=True)
class _Common:
    """The metrics a window has whatever its hops."""

    contacts: int
    min_sep_m: float
    time_below_s: float
    effort_m2_s3: float
    compute_us: float
    compute_p95_us: float
    solver_failures: int


def _common(t_s: np.ndarray, pos_m: np.ndarray, records: Sequence[Sequence], p: MetricParams) -> _Common:
    dp = pair_distances(pos_m)
    dmin = dp.min(axis=1) if dp.size else np.full(len(t_s), math.inf)
    efforts = [effort([r.t_mission_s for r in rec], np.array([r.accel_cmd_ned_m_s2 for r in rec]))
               for rec in records if len(rec)]
    comp = np.array([r.compute_s for rec in records for r in rec]) * 1e6
    return _Common(
        contacts=contact_events(dp, p.contact_m) if dp.size else 0, min_sep_m=float(dmin.min()),
        time_below_s=float(sample_dt(t_s)[dmin < p.safety_m].sum()),
        effort_m2_s3=float(np.mean(efforts)) if efforts else math.nan,
        compute_us=float(comp.mean()) if comp.size else math.nan,
        compute_p95_us=float(np.percentile(comp, 95)) if comp.size else math.nan,
        solver_failures=sum(int(r.solver_failed) for rec in records for r in rec))


def run_metrics(t_s: np.ndarray, pos_m: np.ndarray, starts_m: np.ndarray, goals_m: np.ndarray, depart_s: float,
                ref_arrive_s: float, records: Sequence[Sequence], p: MetricParams = MetricParams()) -> RunMetrics:
    """All metrics of one run (module docstring); ``records`` one list of StepRecord per UAV."""
    n = pos_m.shape[1]
    c = _common(t_s, pos_m, records, p)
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
    return RunMetrics(
        success=bool(len(ttg) == n and c.contacts == 0), contacts=c.contacts, min_sep_m=c.min_sep_m,
        time_below_s=c.time_below_s, time_to_goal_s=float(np.mean(ttg)) if ttg else math.nan,
        arrived=len(ttg), n=n, deadlocks=int(deadlocks), orbiting=int(sum(s > p.orbit_speed_m_s for s in speeds)),
        goal_speed_m_s=float(max(speeds)) if speeds else math.nan,
        path_ratio=float(np.mean(ratios)) if ratios else math.nan, effort_m2_s3=c.effort_m2_s3,
        compute_us=c.compute_us, compute_p95_us=c.compute_p95_us, solver_failures=c.solver_failures)


def mission_metrics(t_s: np.ndarray, pos_m: np.ndarray, hops: Sequence[Sequence[HopWindow]],
                    records: Sequence[Sequence], p: MetricParams = MetricParams()) -> RunMetrics:
    """The metrics of a mission of several hops (module docstring); ``hops`` each UAV's hops in order."""
    n = pos_m.shape[1]
    c = _common(t_s, pos_m, records, p)
    reached = [[hop_reached_time(t_s, pos_m[:, i], h, p.goal_tol_m) for h in hops[i]] for i in range(n)]
    ttg = [r - h.depart_s for i in range(n) for h, r in zip(hops[i], reached[i]) if not math.isnan(r)]
    every = [i for i in range(n) if not any(math.isnan(r) for r in reached[i])]
    ratios = []
    for i in every:
        straight = sum(math.dist(h.origin_m, h.target_m) for h in hops[i])
        if straight > p.goal_tol_m:
            ratios.append(path_length(pos_m[:, i]) / straight)
    total = sum(len(h) for h in hops)
    return RunMetrics(
        success=bool(len(ttg) == total and c.contacts == 0), contacts=c.contacts, min_sep_m=c.min_sep_m,
        time_below_s=c.time_below_s, time_to_goal_s=float(np.mean(ttg)) if ttg else math.nan,
        arrived=len(every), n=n, deadlocks=None, orbiting=None, goal_speed_m_s=math.nan,
        path_ratio=float(np.mean(ratios)) if ratios else math.nan, effort_m2_s3=c.effort_m2_s3,
        compute_us=c.compute_us, compute_p95_us=c.compute_p95_us, solver_failures=c.solver_failures,
        hops_reached=len(ttg), hops_total=total)

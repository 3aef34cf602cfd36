"""How the swarm flew, from truth: separation and contacts, camera occupancy (per cycle of a
repeating route), touchdowns, the hops reached on time, and the start skew of hop 0 (from truth
motion and from the companions' hop index).

Each function gives part of report.json, which :func:`mission.report.compute_report` assembles;
:data:`mission.report.DEFINITIONS` defines every number. ``t0`` is each vehicle's sim time of
mission t = 0 (:func:`mission.report.mission_starts`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mission.model import Mission, Vehicle
from mission.report_rotations import camera_in_cone
from mission.runlogs import RunLogs, Truth

__all__ = [
    "DEPART_CONFIRM_M", "DEPART_LEAVE_M", "HARD_TOUCHDOWN_M_S", "HOP_REACHED_M", "camera_occupancy", "cycle_period_s",
    "hop_metrics", "mission_cycle", "pair_distances", "separation_metrics", "start_skew", "touchdowns", "true_runs",
]

HOP_REACHED_M = 1.0
"""A hop's target counts as reached within this distance [m] (issue 9: "within 1 m")."""
DEPART_LEAVE_M = 0.2
"""Truth departure of hop 0: the last instant the vehicle is within this distance along the
hop direction of where it stood at its scheduled departure [m] ..."""
DEPART_CONFIRM_M = 1.0
"""... before it first gets farther than this [m] (robust to hover drift below 1 m)."""


def pair_distances(truth: Truth) -> tuple[list[tuple[int, int]], np.ndarray]:
    """(pairs of sysids, (T, P) distances [m]); NaN where a vehicle has no row."""
    n = len(truth.sysids)
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    if not pairs:
        return [], np.zeros((truth.t_s.size, 0))
    ia = np.array([p[0] for p in pairs])
    ib = np.array([p[1] for p in pairs])
    d = np.linalg.norm(truth.pos_ned_m[:, ia] - truth.pos_ned_m[:, ib], axis=-1)
    return [(truth.sysids[a], truth.sysids[b]) for a, b in pairs], d


def _interp_min(truth: Truth, pairs: list[tuple[int, int]]) -> float | None:
    """Smallest distance with positions linear between consecutive rows."""
    best = math.inf
    for a, b in pairs:
        r = truth.pos_ned_m[:, truth.column(a)] - truth.pos_ned_m[:, truth.column(b)]
        r0, r1 = r[:-1], r[1:]
        ok = np.isfinite(r0).all(axis=1) & np.isfinite(r1).all(axis=1)
        r0, dr = r0[ok], (r1 - r0)[ok]
        if r0.size == 0:
            continue
        den = np.sum(dr * dr, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.where(den > 0, -np.sum(r0 * dr, axis=1) / den, 0.0)
        tau = np.clip(tau, 0.0, 1.0)
        best = min(best, float(np.min(np.linalg.norm(r0 + tau[:, None] * dr, axis=1))))
    return best if math.isfinite(best) else None


def separation_metrics(truth: Truth, contact_m: float, safety_m: float) -> dict[str, Any]:
    """Minimum separation, contact entries and time below the safety distance (truth, whole run)."""
    pairs, d = pair_distances(truth)
    out: dict[str, Any] = {"min_separation_m": None, "min_separation_pair": None, "min_separation_t_s": None,
                           "min_separation_interp_m": None, "contacts": 0, "contact_events": [],
                           "safety_violations_s": 0.0, "safety_violation_events": []}
    if not pairs or not np.isfinite(d).any():
        return out
    k, p = np.unravel_index(np.nanargmin(d), d.shape)
    out.update(min_separation_m=float(d[k, p]), min_separation_pair=list(pairs[p]),
               min_separation_t_s=float(truth.t_s[k]), min_separation_interp_m=_interp_min(truth, pairs))
    dt = truth.dt_s
    for threshold, key in ((contact_m, "contact_events"), (safety_m, "safety_violation_events")):
        for j, pair in enumerate(pairs):
            for start, stop in true_runs(np.nan_to_num(d[:, j], nan=np.inf) < threshold):
                out[key].append({"pair": list(pair), "t_s": float(truth.t_s[start]),
                                 "duration_s": float(dt[start:stop].sum()),
                                 "min_m": float(np.min(d[start:stop, j]))})
    out["contacts"] = len(out["contact_events"])
    below = (np.nan_to_num(d, nan=np.inf) < safety_m).any(axis=1)
    out["safety_violations_s"] = float(dt[below].sum())
    return out


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``mask`` is True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def cycle_period_s(vehicle: Vehicle) -> float | None:
    """Period of a repeating route (same targets and departures shifted by one period), else None."""
    hops = vehicle.hops
    for length in range(1, len(hops) // 2 + 1):
        period = hops[length].depart_s - hops[0].depart_s
        if period <= 0:
            continue
        ok = all(
            math.dist(hops[k].target.pos_ned_m, hops[k + length].target.pos_ned_m) < 1e-6
            and abs(hops[k].target.yaw_deg - hops[k + length].target.yaw_deg) < 1e-6
            and abs(hops[k + length].depart_s - hops[k].depart_s - period) < 1e-6
            for k in range(len(hops) - length))
        if ok:
            return period
    return None


def mission_cycle(mission: Mission) -> tuple[float, float] | None:
    """(period, start) of the mission's cycle if every vehicle repeats with one period; start = end of hop 0."""
    periods = {cycle_period_s(v) for v in mission.vehicles}
    if len(periods) != 1 or None in periods:
        return None
    period = periods.pop()
    assert period is not None
    start = min(v.hops[0].arrive_s + v.hops[0].hold_s for v in mission.vehicles)
    return period, start


def camera_occupancy(logs: RunLogs, t0: dict[int, float | None]) -> dict[str, Any]:
    """Per UAV: mission time with a neighbour in its camera cone; per cycle; who is in view at t = 0."""
    m, truth = logs.mission, logs.truth
    cam = m.controller.camera
    cycle = mission_cycle(m)
    dt = truth.dt_s
    total: dict[str, float | None] = {}
    per_cycle: dict[str, list[dict[str, float]]] = {}
    at_start: dict[str, list[int]] = {}
    max_cycle: dict[str, float | None] = {}
    for s in m.sysids:
        i = truth.column(s)
        start = t0.get(s)
        if start is None:
            total[str(s)] = None
            continue
        tm = truth.t_s - start
        seen = np.zeros(truth.t_s.size, dtype=bool)
        k0 = int(np.argmin(np.abs(tm)))
        in_view0 = []
        for o in truth.sysids:
            if o == s:
                continue
            inside = camera_in_cone(truth.quat[:, i], truth.pos_ned_m[:, i], truth.pos_ned_m[:, truth.column(o)],
                                    cam.half_angle_deg, cam.range_m)
            seen |= inside
            if inside[k0]:
                in_view0.append(o)
        window = (tm >= 0.0) & (tm <= m.end_s)
        total[str(s)] = float(dt[seen & window].sum())
        at_start[str(s)] = in_view0
        if cycle is not None:
            period, c0 = cycle
            rows = []
            a = c0
            while a < m.end_s - 1e-9:
                b = min(a + period, m.end_s)
                w = (tm >= a) & (tm < b)
                rows.append({"start_s": a, "end_s": b, "occupancy_s": float(dt[seen & w].sum())})
                a += period
            per_cycle[str(s)] = rows
            full = [r["occupancy_s"] for r in rows if r["end_s"] - r["start_s"] >= period - 1e-6]
            max_cycle[str(s)] = max(full) if full else None
    return {"camera_occupancy_s": total, "camera_occupancy_per_cycle_s": per_cycle if cycle else None,
            "camera_occupancy_max_cycle_s": max_cycle if cycle else None,
            "cycle_period_s": cycle[0] if cycle else None, "camera_in_view_at_start": at_start}


HARD_TOUCHDOWN_M_S = 2.0
"""A touchdown faster than this (truth speed) counts as hard: ~3x PX4's MPC_LAND_SPEED
default of 0.7 m/s, and faster than a 450 mm quad's legs take sideways."""


def touchdowns(logs: RunLogs, t0: dict[int, float | None]) -> dict[str, Any]:
    """Every arrival at the ground (truth: height above the mission's ground plane falls to
    the mission's ground tolerance from above it) with the speed it arrives at."""
    truth, tol = logs.truth, logs.mission.ground_tolerance_m
    out: dict[str, list[dict[str, float]]] = {}
    worst, hard = 0.0, 0
    for s in truth.sysids:
        i = truth.column(s)
        z = truth.pos_ned_m[:, i, 2]
        with np.errstate(invalid="ignore"):
            k = np.flatnonzero((z[:-1] < -tol) & (z[1:] >= -tol)) + 1
        start = t0.get(s)
        rows = []
        for j in k:
            v = truth.vel_ned_m_s[j, i]
            sp = float(np.linalg.norm(v))
            rows.append({"t_s": float(truth.t_s[j] - start) if start is not None else None,
                         "speed_m_s": sp, "descent_m_s": float(v[2]), "horizontal_m_s": float(np.hypot(v[0], v[1]))})
            worst = max(worst, sp)
            hard += sp > HARD_TOUCHDOWN_M_S
        out[str(s)] = rows
    return {"touchdowns": out, "max_touchdown_speed_m_s": worst, "hard_touchdowns": hard}


def hop_metrics(logs: RunLogs, t0: dict[int, float | None]) -> dict[str, Any]:
    """Hops flown on time (truth within HOP_REACHED_M of the target before the next departure)."""
    truth = logs.truth
    detail: dict[str, list[dict[str, Any]]] = {}
    total = on_time = 0
    for v in logs.mission.vehicles:
        start = t0.get(v.sysid)
        i = truth.column(v.sysid)
        rows = []
        for k, hop in enumerate(v.hops):
            total += 1
            end = v.hops[k + 1].depart_s if k + 1 < len(v.hops) else hop.arrive_s + hop.hold_s
            row: dict[str, Any] = {"index": hop.index, "depart_s": hop.depart_s, "arrive_s": hop.arrive_s,
                                   "window_end_s": end, "reached_s": None, "min_dist_m": None, "on_time": False}
            if start is not None:
                tm = truth.t_s - start
                w = (tm >= hop.depart_s) & (tm <= end + 1e-9)
                dist = np.linalg.norm(truth.pos_ned_m[w, i] - np.asarray(hop.target.pos_ned_m), axis=-1)
                if np.isfinite(dist).any():
                    row["min_dist_m"] = float(np.nanmin(dist))
                    hit = np.flatnonzero(dist <= HOP_REACHED_M)
                    if hit.size:
                        row["reached_s"] = float(tm[w][hit[0]])
                        row["on_time"] = True
                        on_time += 1
            rows.append(row)
        detail[str(v.sysid)] = rows
    return {"hops_total": total, "hops_on_time": on_time, "hops": detail}


def _truth_departure(truth: Truth, i: int, t_dep_sim: float, origin: np.ndarray, target: np.ndarray) -> float | None:
    u = target - origin
    if np.linalg.norm(u) < 1e-9:
        return None
    u = u / np.linalg.norm(u)
    k0 = truth.index_of(np.array([t_dep_sim]))[0]
    if k0 < 0:
        return None
    p = truth.pos_ned_m[:, i]
    s = (p - p[k0]) @ u
    after = np.flatnonzero((np.arange(s.size) >= k0) & (s > DEPART_CONFIRM_M))
    if after.size == 0:
        return None
    near = np.flatnonzero(s[: after[0]] <= DEPART_LEAVE_M)
    near = near[near >= k0]
    k = near[-1] if near.size else k0
    return float(truth.t_s[k])


def start_skew(logs: RunLogs, t0: dict[int, float | None]) -> dict[str, Any]:
    """Spread of the hop-0 departures: from the companions' hop index, and from truth motion."""
    by_index: dict[str, float | None] = {}
    by_truth: dict[str, float | None] = {}
    scheduled: dict[str, float] = {}
    for v in logs.mission.vehicles:
        if not v.hops:
            continue
        c = logs.companions[v.sysid]
        hop = c.col("hop")
        first = np.flatnonzero(hop >= 0)
        hop0 = v.hops[0]
        by_index[str(v.sysid)] = float(c.t_s[first[0]]) if first.size else None
        scheduled[str(v.sysid)] = hop0.depart_s
        start = t0.get(v.sysid)
        dep = None
        if start is not None:
            dep = _truth_departure(logs.truth, logs.truth.column(v.sysid), start + hop0.depart_s,
                                   np.asarray(hop0.origin.pos_ned_m), np.asarray(hop0.target.pos_ned_m))
        by_truth[str(v.sysid)] = dep

    def spread(d: dict[str, float | None]) -> float | None:
        vals = [x - scheduled[s] for s, x in d.items() if x is not None]
        return float(max(vals) - min(vals)) if len(vals) == len(d) and vals else None

    return {"start_skew_s": spread(by_index), "start_skew_truth_s": spread(by_truth),
            "hop0_start_sim_s": by_index, "hop0_departure_truth_sim_s": by_truth}

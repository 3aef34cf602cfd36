"""The report of a flown mission, computed only from the logs of its run directory.

``compute_report(load_run(run_dir, mission)) -> dict`` reads nothing but what the run
wrote: ``truth.csv`` (the mock's ground truth, DESIGN §7), ``companion_<sysid>.csv`` (each
companion's internals) and ``sitl-mock.log`` (its first line describes the run, its last
one the stop), read by :mod:`mission.runlogs`. The mission file gives the schedule, the geometry of the cameras and the
airframes' mass and inertia, never a result. Safety and tracking come from truth.
``write_report`` writes ``report.json``, the figures (:mod:`mission.figures`) and
``report.html`` (:mod:`mission.report_html`) into the run directory; :mod:`mission.report_runs` folds
the reports of several seeds into min / median / max per number.

Conventions: truth ``t_s`` is sim time; a companion's ``t_s`` is its vehicle's time, which
in the mock is sim time; each companion logs its mission time too once t = 0 is agreed
(t_mission_s = t_s - mission_start_sim_s). Positions NED [m] at the mission origin,
quaternions [w, x, y, z] body FRD -> NED. ``python -m mission.report RUN_DIR --mission
FILE`` is the command-line entry.

The definition of every number is in :data:`DEFINITIONS` (written into report.json).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from mission.model import Mission, MissionError, Vehicle, load_mission
from mission.runlogs import CompanionLog, MockLog, ReportError, RunLogs, Truth, load_run, read_truth

__all__ = [
    "CompanionLog", "DEFINITIONS", "HOP_REACHED_M", "MockLog", "PAPER_POINTS_ENU_M", "ReportError", "RunLogs",
    "Truth", "angle_between_quats_deg", "camera_in_cone", "compute_report", "cycle_period_s", "default_uav",
    "enu_of", "load_run", "main", "mission_cycle", "paper_point_name", "phase_masks", "quat_to_euler_deg",
    "json_safe", "quat_to_matrix", "tracking_series", "true_runs", "write_report",
]

SCHEMA = "swarmnav.report/1"
HOP_REACHED_M = 1.0
"""A hop's target counts as reached within this distance [m] (issue 9: "within 1 m")."""
DEPART_LEAVE_M = 0.2
"""Truth departure of hop 0: the last instant the vehicle is within this distance along the
hop direction of where it stood at its scheduled departure [m] ..."""
DEPART_CONFIRM_M = 1.0
"""... before it first gets farther than this [m] (robust to hover drift below 1 m)."""
ACTIVE_LOG_G = 1e-3
"""|log G| below this counts as free space in the companion's G (G normalized to 1, PAPER_NOTES 2)."""
GP_OUTPUTS = ("wx", "wy", "wz", "ax", "ay", "az")
"""The GP's six outputs: angular acceleration [rad/s^2] and linear acceleration [m/s^2], body FRD."""
PHASES = ("undisturbed", "disturbed_no_gp", "disturbed_gp")

DEFINITIONS = {
    "mission_start_sim_s": "sim time of mission t = 0: median over each companion's rows of t_s - t_mission_s, "
                           "median over vehicles; mission_start_spread_s is the spread over vehicles",
    "min_separation_m": "smallest distance between two vehicles over the truth rows (all pairs, whole run); "
                        "min_separation_interp_m the same between samples, positions linear between rows",
    "contacts": "entries of a pair below contact_distance_m (truth), counted per pair and entry",
    "safety_violations_s": "total time some pair is closer than the safety distance (truth rows, each row "
                           "counting its interval to the next)",
    "camera_occupancy_s": "per UAV, mission time in [0, schedule end] with some other vehicle inside its camera "
                          "cone (boresight body +x, the mission's half-angle and range), truth attitude and "
                          "positions; per cycle: windows of the schedule's period starting at the end of hop 0",
    "touchdowns": "per UAV, each arrival at the ground (truth height above the mission's ground plane falling "
                  "to safety.ground_tolerance_m): mission time and truth speed; hard_touchdowns counts those "
                  "faster than HARD_TOUCHDOWN_M_S = 2 m/s",
    "hops_on_time": "hops whose target the vehicle (truth) comes within 1 m of between its departure and the "
                    "next hop's departure (the last hop: its arrival plus hold)",
    "start_skew_s": "spread over vehicles of the sim time at which the companion's hop index becomes 0, minus "
                    "the scheduled departure of hop 0 (the start each companion flies by)",
    "start_skew_truth_s": "spread over vehicles of the truth departure of hop 0 minus its scheduled time: the "
                          "last instant within 0.2 m (along the hop direction) of the position at the scheduled "
                          "departure before first exceeding 1 m",
    "rms_pos_err_m": "RMS over rows in phase 'mission' of |truth position - the companion's reference ref_*|, "
                     "all vehicles pooled, split by mission time into the phases",
    "rms_att_err_deg": "RMS of the angle between the truth attitude and the law's attitude setpoint q*_law "
                       "(before GP compensation), same rows and phases",
    "rms_pos_err_m_compare": "the same RMS over the mission-time window rms_compare_window_s = [the later of the "
                             "disturbance start and the mission file's gp.switch_on_s, schedule end], whatever "
                             "the run's GP mode: the window in which ablations compare GP on with GP off",
    "rms_att_err_deg_compare": "the attitude RMS over rms_compare_window_s",
    "median_pos_err_m_compare": "median over the same rows of |truth position - ref_*|: the typical error, "
                                "which the few metres of an evasion do not dominate as they do the RMS",
    "rms_pos_err_m_compare_by_hop": "the compare window's position RMS split by the kind of hop in force: cruise "
                                    "(origin and target in the air), takeoff (origin on the ground), landing "
                                    "(target on the ground). On the paper's mission the take-off and landing hops "
                                    "fly the collinear head-on q7-q1-q6 and the descent funnel: the deliberate "
                                    "deviations of an evasion, which no disturbance model removes",
    "rms_att_err_deg_compare_by_hop": "the attitude RMS over the same rows, split the same way",
    "phases": "undisturbed: [0, disturbance start); disturbed_no_gp: [disturbance start, GP on); disturbed_gp: "
              "from GP on. Disturbance start: the earlier of the mission's schedule and the first non-zero "
              "wrench in truth; GP on: each vehicle's first row with gp_on = 1",
    "gp_coverage_2sigma": "per GP output, fraction of a companion's rows with a GP prediction while its vehicle is "
                          "not landed (truth) where the true disturbance (truth force / mass rotated into body FRD, "
                          "truth torque / inertia) lies in mu +- 2 sigma; gp_rmse the RMS of true - mu on those rows",
    "gp_bound_coverage": "fraction of rows where |true - mu| (six outputs, Euclidean) <= gp_bound_cg",
    "wall_time_s": "the mock's own stop line: wall time of the simulation",
    "sim_time_s": "the mock's own stop line: sim time at stop",
}


# ---------------------------------------------------------------------------------------------
# Rotations (own implementation: the report checks the companion, it must not share its math)

def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) [w, x, y, z], body -> NED."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def quat_to_euler_deg(q: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) [deg], ZYX (aerospace) angles of quaternions (..., 4) [w, x, y, z]."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack([roll, pitch, yaw], axis=-1))


def angle_between_quats_deg(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle [deg] taking attitude q1 to q2 (both (..., 4), either sign)."""
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    dot = np.abs(np.sum(a * b, axis=-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def camera_in_cone(quat_obs: np.ndarray, pos_obs_ned: np.ndarray, pos_other_ned: np.ndarray,
                   half_angle_deg: float, range_m: float) -> np.ndarray:
    """True where the other vehicle is inside the observer's camera cone (boresight body +x).

    Shapes: quat_obs (T, 4), pos_obs_ned (T, 3), pos_other_ned (T, 3); NaN rows give False.
    """
    boresight_ned = quat_to_matrix(quat_obs)[..., :, 0]
    d = pos_other_ned - pos_obs_ned
    dist = np.linalg.norm(d, axis=-1)
    with np.errstate(invalid="ignore"):
        inside = (dist <= range_m) & (dist > 0) & (
            np.sum(d * boresight_ned, axis=-1) >= dist * math.cos(math.radians(half_angle_deg)))
    return np.asarray(inside & np.isfinite(dist), dtype=bool)


# ---------------------------------------------------------------------------------------------
# Metrics

def _f(x: Any) -> float | None:
    """A JSON-safe float (None for NaN/inf/None)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def mission_starts(logs: RunLogs) -> dict[int, float | None]:
    """Per vehicle: sim time of mission t = 0 (median of t_s - t_mission_s), None if never agreed."""
    out: dict[int, float | None] = {}
    for s, c in logs.companions.items():
        off = c.t_s - c.col("t_mission_s")
        off = off[np.isfinite(off)]
        out[s] = float(np.median(off)) if off.size else None
    return out


def _within_vehicle_spread(c: CompanionLog) -> float | None:
    off = c.t_s - c.col("t_mission_s")
    off = off[np.isfinite(off)]
    return float(off.max() - off.min()) if off.size else None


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


def disturbance_start_schedule_s(mission: Mission) -> float | None:
    """Mission time the file schedules the first disturbance at (0 for steady wind or turbulence)."""
    w = mission.disturbances.wind
    starts = [g.start_s for g in w.gusts if g.peak_m_s > 0]
    starts += [x.start_s for x in mission.disturbances.wrenches
               if any(abs(c) > 0 for c in (*x.force_ned_n, *x.torque_frd_nm))]
    if any(abs(c) > 0 for c in w.mean_ned_m_s) or (w.turbulence is not None and w.turbulence.intensity_m_s > 0):
        starts.append(0.0)
    return min(starts) if starts else None


def disturbance_onset_truth_sim_s(truth: Truth) -> float | None:
    """First sim time with a non-zero applied force or torque in truth (any vehicle)."""
    nz = (np.nan_to_num(np.abs(truth.fdist_ned_n)).sum(axis=(1, 2))
          + np.nan_to_num(np.abs(truth.tdist_frd_nm)).sum(axis=(1, 2))) > 0
    k = np.flatnonzero(nz)
    return float(truth.t_s[k[0]]) if k.size else None


def gp_on_mission_s(c: CompanionLog) -> float | None:
    """Mission time of the companion's first row with GP compensation on."""
    if "gp_on" not in c.numeric:
        return None
    k = np.flatnonzero((c.col("gp_on") > 0.5) & np.isfinite(c.col("t_mission_s")))
    return float(c.col("t_mission_s")[k[0]]) if k.size else None


def phase_bounds(logs: RunLogs, t0: dict[int, float | None]) -> dict[str, Any]:
    """Disturbance start and GP switch-on in mission time, scheduled and measured."""
    sched = disturbance_start_schedule_s(logs.mission)
    onset_sim = disturbance_onset_truth_sim_s(logs.truth)
    starts = [x for x in t0.values() if x is not None]
    onset_m = onset_sim - float(np.median(starts)) if onset_sim is not None and starts else None
    cands = [x for x in (sched, onset_m) if x is not None]
    gp = logs.mission.controller.gp
    return {"disturbance_start_scheduled_s": sched, "disturbance_onset_truth_s": _f(onset_m),
            "disturbance_start_s": min(cands) if cands else None,
            "gp_switch_on_scheduled_s": gp.switch_on_s if gp.enabled else None,
            "gp_on_s": {str(s): gp_on_mission_s(c) for s, c in logs.companions.items()}}


def phase_masks(tm: np.ndarray, dist_start: float | None, gp_on: float | None) -> dict[str, np.ndarray]:
    d = math.inf if dist_start is None else dist_start
    g = math.inf if gp_on is None else max(gp_on, d)
    return {"undisturbed": tm < d, "disturbed_no_gp": (tm >= d) & (tm < g), "disturbed_gp": tm >= g}


def tracking_series(logs: RunLogs, sysid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]:
    """One companion's rows: (mission time, rows in phase 'mission' within the schedule, position error [m],
    attitude error [deg], which setpoint the attitude is compared with: 'law' or 'sp')."""
    truth, c = logs.truth, logs.companions[sysid]
    tm = c.col("t_mission_s")
    k = truth.index_of(c.t_s)
    with np.errstate(invalid="ignore"):
        rows = (c.phase() == "mission") & (k >= 0) & np.isfinite(tm) & (tm >= 0) & (tm <= logs.mission.end_s)
    i = truth.column(sysid)
    ref = np.stack([c.col("ref_x_m"), c.col("ref_y_m"), c.col("ref_z_m")], axis=-1)
    kk = np.where(k >= 0, k, 0)
    e_pos = np.where(k >= 0, np.linalg.norm(truth.pos_ned_m[kk, i] - ref, axis=-1), np.nan)
    suffix = "law" if c.has("qw_law") else "sp"
    e_att = np.full(tm.shape, np.nan)
    if c.has(f"qw_{suffix}"):
        e_att = np.where(k >= 0, angle_between_quats_deg(truth.quat[kk, i], c.quat(suffix)), np.nan)
    return tm, rows, e_pos, e_att, suffix


HOP_KINDS = ("cruise", "takeoff", "landing")


def hop_kinds(mission: Mission, sysid: int, hop_index: np.ndarray) -> np.ndarray:
    """Per companion row, the kind of the hop in force: 'landing' (its target on the ground), 'takeoff'
    (its origin on the ground), 'cruise' (both in the air); '' before hop 0 or for an unknown index."""
    hops = next(v for v in mission.vehicles if v.sysid == sysid).hops
    table = np.array(["landing" if mission.on_ground(h.target) else "takeoff" if mission.on_ground(h.origin)
                      else "cruise" for h in hops] + [""])
    idx = np.where(np.isfinite(hop_index), hop_index, -1).astype(int)
    return table[np.where((idx >= 0) & (idx < len(hops)), idx, len(hops))]


def tracking_errors(logs: RunLogs, t0: dict[int, float | None], phases: dict[str, Any]) -> dict[str, Any]:
    """RMS position (truth vs ref_*) and attitude (truth vs q*_law) errors per phase, pooled over vehicles."""
    truth = logs.truth
    pos_sq: dict[str, list[np.ndarray]] = {p: [] for p in PHASES}
    att_sq: dict[str, list[np.ndarray]] = {p: [] for p in PHASES}
    per_uav: dict[str, dict[str, float | None]] = {}
    reference = "law"
    series: dict[int, tuple] = {}  # per companion, read once for the phases and the compare window
    for s, c in logs.companions.items():
        series[s] = tm, rows, e_pos, e_att, suffix = tracking_series(logs, s)
        if suffix == "sp":
            reference = "sp"
        masks = phase_masks(tm, phases["disturbance_start_s"], phases["gp_on_s"].get(str(s)))
        for p, mk in masks.items():
            sel = rows & mk
            ep, ea = e_pos[sel], e_att[sel]
            pos_sq[p].append(ep[np.isfinite(ep)] ** 2)
            att_sq[p].append(ea[np.isfinite(ea)] ** 2)
            per_uav.setdefault(str(s), {})[p] = _rms(ep[np.isfinite(ep)] ** 2)

    d = phases["disturbance_start_s"]
    gp = logs.mission.controller.gp
    w0 = None if d is None else max(d, gp.switch_on_s) if gp.switch_on_s is not None else d
    cmp_pos: list[np.ndarray] = []
    cmp_att: list[np.ndarray] = []
    cmp_abs: list[np.ndarray] = []
    kind_pos: dict[str, list[np.ndarray]] = {k: [] for k in HOP_KINDS}
    kind_att: dict[str, list[np.ndarray]] = {k: [] for k in HOP_KINDS}
    if w0 is not None:
        for s, c in logs.companions.items():
            tm, rows, e_pos, e_att, _ = series[s]
            sel = rows & (tm >= w0)
            cmp_abs.append(e_pos[sel][np.isfinite(e_pos[sel])])
            cmp_pos.append(e_pos[sel][np.isfinite(e_pos[sel])] ** 2)
            cmp_att.append(e_att[sel][np.isfinite(e_att[sel])] ** 2)
            kinds = hop_kinds(logs.mission, s, c.col("hop"))
            for k in HOP_KINDS:
                ep, ea = e_pos[sel & (kinds == k)], e_att[sel & (kinds == k)]
                kind_pos[k].append(ep[np.isfinite(ep)] ** 2)
                kind_att[k].append(ea[np.isfinite(ea)] ** 2)
    return {"rms_pos_err_m": {p: _rms(np.concatenate(pos_sq[p])) for p in PHASES},
            "rms_att_err_deg": {p: _rms(np.concatenate(att_sq[p])) for p in PHASES},
            "rms_compare_window_s": None if w0 is None else [w0, logs.mission.end_s],
            "rms_pos_err_m_compare": _rms(np.concatenate(cmp_pos)) if cmp_pos else None,
            "rms_att_err_deg_compare": _rms(np.concatenate(cmp_att)) if cmp_att else None,
            "median_pos_err_m_compare": (float(np.median(np.concatenate(cmp_abs)))
                                         if cmp_abs and np.concatenate(cmp_abs).size else None),
            "rms_pos_err_m_compare_by_hop": {k: _rms(np.concatenate(v)) if v else None for k, v in kind_pos.items()},
            "rms_att_err_deg_compare_by_hop": {k: _rms(np.concatenate(v)) if v else None for k, v in kind_att.items()},
            "rms_pos_err_m_per_uav": per_uav,
            "rms_att_err_reference": "q*_law (before GP compensation)" if reference == "law" else
            "q*_sp (the attitude sent, GP compensation included: a companion log has no q*_law columns)"}


def tracking_rms_m(run_dir: str | Path, sysid: int, t_from_s: float, t_to_s: float) -> float:
    """RMS of truth position minus the companion's reference (ref_*) over mission time
    [t_from_s, t_to_s] for one vehicle, truth interpolated at the companion's ticks."""
    import csv
    run = Path(run_dir)
    with (run / f"companion_{sysid}.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["t_mission_s"] and t_from_s <= float(r["t_mission_s"]) <= t_to_s]
    if not rows:
        raise ReportError(f"{run / f'companion_{sysid}.csv'}: no rows in mission time [{t_from_s}, {t_to_s}]")
    t_c = np.array([float(r["t_s"]) for r in rows])
    ref = np.array([[float(r[k]) for k in ("ref_x_m", "ref_y_m", "ref_z_m")] for r in rows])
    tr = read_truth(run / "truth.csv")
    k = tr.column(sysid)
    truth = np.column_stack([np.interp(t_c, tr.t_s, tr.pos_ned_m[:, k, j]) for j in range(3)])
    return float(np.sqrt(np.mean(np.sum((truth - ref) ** 2, axis=1))))


def _rms(sq: np.ndarray) -> float | None:
    return float(math.sqrt(float(np.mean(sq)))) if sq.size else None


def true_disturbance_gp_units(logs: RunLogs, sysid: int, k: np.ndarray) -> np.ndarray:
    """(len(k), 6): truth torque / inertia [rad/s^2] and force / mass rotated into body FRD
    [m/s^2]. The force is the injected wrench plus the aerodynamic force truth logs (what
    the wind does acts through drag, and the companion's model has no drag, so the GP
    learns both); a truth log without the aero columns gives the wrench alone
    (:func:`gp_truth_terms` says which)."""
    truth = logs.truth
    i = truth.column(sysid)
    frame = logs.mission.vehicle(sysid).airframe
    kk = np.where(k >= 0, k, 0)
    r = quat_to_matrix(truth.quat[kk, i])
    f_ned = truth.fdist_ned_n[kk, i]
    if truth.faero_ned_n is not None:
        f_ned = f_ned + truth.faero_ned_n[kk, i]
    f_frd = np.einsum("kji,kj->ki", r, f_ned) / frame.mass_kg
    w = truth.tdist_frd_nm[kk, i] / np.asarray(frame.inertia_kg_m2)
    out = np.concatenate([w, f_frd], axis=1)
    out[k < 0] = np.nan
    return out


def gp_truth_terms(logs: RunLogs) -> str:
    """What the GP's estimates are compared against (report.json ``gp_truth``)."""
    return ("injected wrench + aerodynamic force" if logs.truth.faero_ned_n is not None
            else "injected wrench only (truth.csv has no faero_* columns)")


def gp_metrics(logs: RunLogs) -> dict[str, Any]:
    """Coverage of mu +- 2 sigma, RMS prediction error and bound coverage against the true disturbance."""
    inside: list[np.ndarray] = []
    err: list[np.ndarray] = []
    bound_ok: list[np.ndarray] = []
    for s, c in logs.companions.items():
        names = [f"gp_mu_{o}" for o in GP_OUTPUTS] + [f"gp_sigma_{o}" for o in GP_OUTPUTS]
        if not all(n in c.numeric for n in names):
            continue
        mu = np.stack([c.col(f"gp_mu_{o}") for o in GP_OUTPUTS], axis=-1)
        sd = np.stack([c.col(f"gp_sigma_{o}") for o in GP_OUTPUTS], axis=-1)
        k = logs.truth.index_of(c.t_s)
        y = true_disturbance_gp_units(logs, s, k)
        airborne = np.nan_to_num(logs.truth.landed[np.where(k >= 0, k, 0), logs.truth.column(s)], nan=1.0) < 0.5
        rows = (np.isfinite(mu).all(axis=1) & np.isfinite(sd).all(axis=1) & np.isfinite(y).all(axis=1)
                & airborne & (k >= 0))
        inside.append(np.abs(y[rows] - mu[rows]) <= 2.0 * sd[rows])
        err.append(y[rows] - mu[rows])
        if "gp_bound_cg" in c.numeric:
            b = c.col("gp_bound_cg")[rows]
            ok = np.isfinite(b)
            bound_ok.append(np.linalg.norm((y[rows] - mu[rows])[ok], axis=1) <= b[ok])
    n = int(sum(x.shape[0] for x in inside))
    if n == 0:
        return {"gp_coverage_2sigma": None, "gp_rmse": None, "gp_bound_coverage": None, "gp_samples": 0,
                "gp_truth": gp_truth_terms(logs)}
    ins, e = np.concatenate(inside), np.concatenate(err)
    bnd = np.concatenate(bound_ok) if bound_ok else np.zeros(0, dtype=bool)
    return {"gp_coverage_2sigma": {o: float(ins[:, j].mean()) for j, o in enumerate(GP_OUTPUTS)},
            "gp_rmse": {o: float(np.sqrt(np.mean(e[:, j] ** 2))) for j, o in enumerate(GP_OUTPUTS)},
            "gp_bound_coverage": float(bnd.mean()) if bnd.size else None, "gp_samples": n,
            "gp_truth": gp_truth_terms(logs)}


def software_versions() -> dict[str, str | None]:
    """Versions of the software installed where the report is computed (the run's venv)."""
    out: dict[str, str | None] = {}
    for dist in ("swarmnav", "numpy", "scipy", "pymavlink", "matplotlib"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = None
    out["python"] = platform.python_version()
    repo = Path(__file__).resolve().parents[1]
    try:
        r = subprocess.run(["git", "-C", str(repo), "describe", "--always", "--dirty"], capture_output=True,
                           text=True, timeout=10)
        out["swarmnav_git"] = (r.stdout.strip() or None) if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        out["swarmnav_git"] = None
    return out


# ---------------------------------------------------------------------------------------------
# The paper's scenario (data of paper §V, to name points and check its claims; never a result)

PAPER_POINTS_ENU_M = {
    "q1": (130.0, -40.0, 10.0), "q2": (140.0, -40.0, 10.0), "q3": (140.0, -50.0, 10.0),
    "q4": (140.0, -60.0, 10.0), "q5": (130.0, -60.0, 15.0), "q6": (130.0, -50.0, 15.0),
    "q7": (130.0, -20.0, 0.0),
}
"""q1..q7 as printed in paper §V (x, y, z up; read as ENU like missions/aerial_filming.yaml)."""


def enu_of(pos_ned_m: Sequence[float]) -> tuple[float, float, float]:
    """(east, north, up) of a NED position."""
    return (float(pos_ned_m[1]), float(pos_ned_m[0]), -float(pos_ned_m[2]))


def paper_point_name(pos_ned_m: Sequence[float], tol_m: float = 0.01) -> str | None:
    """The paper's name (q1..q7) of a mission position, if it is one of the paper's points."""
    e = enu_of(pos_ned_m)
    for name, q in PAPER_POINTS_ENU_M.items():
        if math.dist(e, q) <= tol_m:
            return name
    return None


def default_uav(mission: Mission) -> int:
    """The UAV of the single-UAV figures: the one starting at the paper's q1 (PAPER_NOTES 18: the
    captions fit a vehicle that starts at q1), else the lowest sysid."""
    for v in mission.vehicles:
        if paper_point_name(v.start.pos_ned_m) == "q1":
            return v.sysid
    return min(mission.sysids)


# ---------------------------------------------------------------------------------------------
# The report

def compute_report(logs: RunLogs) -> dict[str, Any]:
    """Every number of report.json from the logs (see :data:`DEFINITIONS`)."""
    m = logs.mission
    warnings: list[str] = []
    t0 = mission_starts(logs)
    known = [x for x in t0.values() if x is not None]
    if len(known) < len(t0):
        never = [s for s, x in t0.items() if x is None]
        warnings.append(f"companion(s) {never} never logged a mission time: their mission-time figures are null")
    spread = float(max(known) - min(known)) if known else None
    period = _control_period_s(logs)
    if spread is not None and period is not None and spread > period + 1e-6:
        warnings.append(f"the companions' mission t = 0 differ by {spread:.3f} s (> one control period, "
                        f"{period:.3f} s)")
    for s, c in logs.companions.items():
        w = _within_vehicle_spread(c)
        if w is not None and w > 0.002:
            warnings.append(f"companion {s}: t_s - t_mission_s varies by {w:.3f} s over its log")
    t0_all = float(np.median(known)) if known else None
    if (t0_all is not None and logs.mock.mission_start_sim_s is not None
            and disturbance_start_schedule_s(m) is not None
            and abs(logs.mock.mission_start_sim_s - t0_all) > (period or 0.02)):
        warnings.append(
            f"the mock schedules the mission's disturbances from sim {logs.mock.mission_start_sim_s:.3f} s but the "
            f"companions agreed mission t = 0 at sim {t0_all:.3f} s: scheduled disturbances happen "
            f"{t0_all - logs.mock.mission_start_sim_s:.2f} s early in mission time")

    rep: dict[str, Any] = {
        "schema": SCHEMA,
        "mission": {"name": m.name, "file": m.path, "sysids": list(m.sysids), "end_s": m.end_s},
        "run_dir": str(logs.run_dir),
        "seed": logs.mock.seed, "noise": logs.mock.noise, "clock": logs.mock.clock,
        "mission_start_sim_s": t0_all, "mission_start_spread_s": spread,
        "mission_start_sim_s_per_uav": {str(s): x for s, x in t0.items()},
        "control_period_s": period,
        "contact_distance_m": m.contact_distance_m, "safety_distance_m": m.controller.safety_distance_m,
    }
    sep = separation_metrics(logs.truth, m.contact_distance_m, m.controller.safety_distance_m)
    rep.update(sep)
    rep["min_separation_mission_s"] = (sep["min_separation_t_s"] - t0_all
                                       if sep["min_separation_t_s"] is not None and t0_all is not None else None)
    rep["contacts_mock"] = logs.mock.contacts
    if logs.mock.contacts is not None and logs.mock.contacts != rep["contacts"]:
        warnings.append(f"the mock counted {logs.mock.contacts} contacts, truth rows show {rep['contacts']} "
                        f"(the mock checks every physics step, truth.csv every {np.median(logs.truth.dt_s):.3f} s)")
    rep.update(camera_occupancy(logs, t0))
    rep.update(hop_metrics(logs, t0))
    rep.update(touchdowns(logs, t0))
    rep.update(start_skew(logs, t0))
    phases = phase_bounds(logs, t0)
    if (phases["disturbance_onset_truth_s"] is not None and phases["disturbance_start_scheduled_s"] is not None
            and abs(phases["disturbance_onset_truth_s"] - phases["disturbance_start_scheduled_s"]) > 0.05):
        warnings.append(f"the first wrench in truth is at mission {phases['disturbance_onset_truth_s']:.2f} s, the "
                        f"mission schedules the disturbance at {phases['disturbance_start_scheduled_s']:.2f} s; the "
                        f"phases use the earlier")
    rep["phases"] = phases
    rep.update(tracking_errors(logs, t0, phases))
    if rep["rms_att_err_reference"].startswith("q*_sp"):
        warnings.append("attitude error is measured against the attitude sent (q*_sp): the companion logs lack "
                        "q*_law")
    rep.update(gp_metrics(logs))
    rep["wall_time_s"] = logs.mock.wall_time_s
    rep["sim_time_s"] = logs.mock.sim_time_s
    if logs.mock.sim_time_s is None:
        warnings.append(f"{logs.mock.path}: no stop line (the mock did not stop cleanly): wall and sim time null")
    rep["versions"] = software_versions()
    rep["warnings"] = warnings
    rep["definitions"] = DEFINITIONS
    return rep


def _control_period_s(logs: RunLogs) -> float | None:
    d = [np.median(np.diff(c.t_s)) for c in logs.companions.values() if c.t_s.size > 1]
    return float(np.median(d)) if d else None


def json_safe(x: Any) -> Any:
    """``x`` with numpy scalars made Python numbers, non-finite floats None, keys strings (JSON-ready)."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return _f(x)
    return x


def write_report(run_dir: str | Path, mission_file: str | Path, uav: int | None = None, figures: bool = True,
                 seed: int | None = None, wall_time_s: float | None = None) -> dict[str, Any]:
    """Compute the report of ``run_dir`` and write report.json, the PNGs and report.html into it.

    ``uav``: the UAV of the single-UAV figures (default: :func:`default_uav`). A runner may pass
    what it knows as cross-checks, never as the numbers: ``seed`` (the report's seed stays the
    one the mock logged; a mismatch is a warning) and ``wall_time_s`` (its own wall time of the
    whole run, start-up and upload included, kept as ``runner_wall_time_s`` beside the mock's).
    """
    try:
        mission = load_mission(mission_file)
    except MissionError as exc:
        raise ReportError(str(exc)) from None
    if uav is not None and uav not in mission.sysids:
        raise ReportError(f"--uav {uav}: not a vehicle of {mission_file} (sysids {list(mission.sysids)})")
    logs = load_run(run_dir, mission)
    rep = compute_report(logs)
    if seed is not None and rep["seed"] != seed:
        rep["warnings"].append(f"the runner asked for seed {seed}, the mock logged seed {rep['seed']}")
    rep["runner_wall_time_s"] = wall_time_s
    rep = json_safe(rep)
    figs: dict[str, str | None] = {}
    if figures:
        from mission.figures import make_figures
        figs = make_figures(logs, rep, Path(run_dir), uav=uav)
    rep["figures"] = figs
    (Path(run_dir) / "report.json").write_text(json.dumps(rep, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    from mission.report_html import write_html
    write_html(logs, rep, Path(run_dir) / "report.html", uav=uav)
    return rep


def summary_lines(rep: dict[str, Any]) -> list[str]:
    """A few lines for a terminal."""
    def g(x: Any, fmt: str = ".2f") -> str:
        return "n/a" if x is None else format(x, fmt)

    pair = rep.get("min_separation_pair")
    rms_p, rms_a = rep["rms_pos_err_m"], rep["rms_att_err_deg"]
    occ = rep["camera_occupancy_s"]
    lines = [
        f"{rep['mission']['name']} seed {rep['seed']}: sim {g(rep['sim_time_s'], '.1f')} s in "
        f"{g(rep['wall_time_s'], '.1f')} s wall, mission t=0 at sim {g(rep['mission_start_sim_s'], '.3f')} s",
        f"min separation {g(rep['min_separation_m'])} m (UAVs {pair}, sim {g(rep['min_separation_t_s'])} s), "
        f"contacts {rep['contacts']}, below {rep['safety_distance_m']:g} m for {g(rep['safety_violations_s'])} s",
        f"hops on time {rep['hops_on_time']}/{rep['hops_total']}, start skew {g(rep['start_skew_s'], '.3f')} s "
        f"(truth {g(rep['start_skew_truth_s'], '.3f')} s)",
        f"touchdowns faster than {HARD_TOUCHDOWN_M_S:g} m/s: {rep['hard_touchdowns']} "
        f"(fastest {g(rep['max_touchdown_speed_m_s'], '.2f')} m/s)",
        "camera occupancy [s]: " + ", ".join(f"{s}: {g(v, '.1f')}" for s, v in occ.items()),
        "RMS position error [m]: " + ", ".join(f"{p} {g(rms_p[p])}" for p in PHASES),
        "RMS attitude error [deg]: " + ", ".join(f"{p} {g(rms_a[p])}" for p in PHASES),
    ]
    w, by_p, by_a = rep.get("rms_compare_window_s"), rep.get("rms_pos_err_m_compare_by_hop"), rep.get("rms_att_err_deg_compare_by_hop")
    if w and by_p and by_a:
        lines.append(f"over mission time {w[0]:g}-{w[1]:g} s, by hop: RMS position [m] "
                     + ", ".join(f"{k} {g(by_p[k])}" for k in HOP_KINDS) + "; RMS attitude [deg] "
                     + ", ".join(f"{k} {g(by_a[k])}" for k in HOP_KINDS))
    if rep.get("gp_coverage_2sigma"):
        lines.append("GP 2-sigma coverage: " + ", ".join(f"{o} {v:.2f}" for o, v in rep["gp_coverage_2sigma"].items()))
    lines += [f"warning: {w}" for w in rep["warnings"]]
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mission.report RUN_DIR --mission FILE [--uav SYSID] [--no-figures]``."""
    ap = argparse.ArgumentParser(prog="python -m mission.report",
                                 description="Write report.json, report.html and figures from a run's logs.")
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--mission", required=True, type=Path, help="the mission file the run flew")
    ap.add_argument("--uav", type=int, default=None, help="sysid of the UAV of the single-UAV figures")
    ap.add_argument("--no-figures", action="store_true")
    a = ap.parse_args(argv)
    try:
        rep = write_report(a.run_dir, a.mission, uav=a.uav, figures=not a.no_figures)
    except ReportError as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2
    for line in summary_lines(rep):
        print(line)
    print(f"wrote {a.run_dir / 'report.json'} and {a.run_dir / 'report.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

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

This module assembles the report, splits a run into phases and measures the tracking errors; the
other numbers come from :mod:`mission.report_flight` (separation, camera occupancy, touchdowns,
hops, start skew) and :mod:`mission.report_gp` (the disturbances and the GP's estimates against
truth), the rotations from :mod:`mission.report_rotations`.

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

from mission.model import Mission, MissionError, load_mission
from mission.report_flight import (
    HARD_TOUCHDOWN_M_S, camera_occupancy, hop_metrics, separation_metrics, start_skew, touchdowns,
)
from mission.report_gp import disturbance_onset_truth_sim_s, disturbance_start_schedule_s, gp_metrics, gp_on_mission_s
from mission.report_rotations import angle_between_quats_deg
from mission.runlogs import CompanionLog, MockLog, ReportError, RunLogs, Truth, load_run, read_truth

__all__ = [
    "CompanionLog", "DEFINITIONS", "MockLog", "PAPER_POINTS_ENU_M", "ReportError", "RunLogs", "Truth",
    "compute_report", "default_uav", "enu_of", "load_run", "main", "paper_point_name", "phase_masks", "json_safe",
    "tracking_series", "write_report",
]

SCHEMA = "swarmnav.report/1"
ACTIVE_LOG_G = 1e-3
"""|log G| below this counts as free space in the companion's G (G normalized to 1, PAPER_NOTES 2)."""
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

"""report.html beside report.json and the PNGs: the metrics, the figures, and where the paper's
claims cannot be reproduced, each with the nearest equivalent computed from the mission and
the logs.

``write_html(logs, report, path, uav=None)`` for one run; ``write_summary_html(summary,
path, runs)`` for several seeds (the runner writes summary.json with
:func:`mission.report_runs.summarize`); ``write_comparison_html(runs, path)`` puts the headline
numbers of several runs side by side (the ablations: GP off / on / on at 80 s, camera term
on / off). The paper's statements are data here (:data:`PAPER_CLAIMS`,
quoted from seed/paper.tex §V); every number set against them is computed.
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from mission.report import ACTIVE_LOG_G, DEFINITIONS, PHASES, RunLogs, default_uav, paper_point_name
from mission.report_flight import cycle_period_s, pair_distances, true_runs
from mission.report_rotations import camera_in_cone, quat_to_euler_deg

__all__ = ["PAPER_CLAIMS", "claims_rows", "comparison_rows", "write_comparison_html", "write_html",
           "write_summary_html"]

PAPER_CLAIMS = {
    "manoeuvre_s": 54.0,
    "manoeuvre_again_s": 125.0,
    "caption_start": "q2",
    "caption_timeline_s": {"q6": 40.0, "q7": 49.0, "q1": 58.0},
    "avoidance_s": (42.5, 52.5),
    "disturbance_s": 50.0,
    "gp_on_s": 80.0,
}
"""Times stated in paper §V: the camera manoeuvre approaching q1 'at 54 seconds' and 'the same
maneuver' 'at approximately second 125'; the captions' vehicle 'starts from position q2',
'is at q6 after 40 seconds, lands at q7 at 49 seconds and passes by q1 after 58 seconds';
collision avoidance 'at 42.5 seconds' and 'at 52.5 seconds'; the disturbance 'around second
50'; GP compensation 'around second 80'."""

_FIGURE_CAPTIONS = {
    "layout": "Spatial distribution of the UAVs: every target with its camera cone (paper Fig. 'Spatial "
              "distribution of UAVs').",
    "trajectories_3d": "Truth trajectories of all UAVs; black segments join a pair at its closest approaches "
                       "(paper: 'the vehicles evade each other during landing and takeoff').",
    "attitude": "Attitude of one UAV (truth) with the law's setpoint; shaded: the camera cost active in its "
                "potential, and a neighbour inside its cone (paper Fig. 'UAV attitude, avoiding filming other "
                "vehicles').",
    "position": "Position of the same UAV (truth) and its reference; shaded: avoidance (paper Fig. 'UAV position "
                "avoiding collision with other vehicles').",
    "tracking_gp": "Position and attitude error before the disturbance, disturbed without GP and with GP "
                   "compensation (paper Figs. 'with and without GP compensation').",
    "gp_torque": "GP estimate of the torque disturbance (as torque / inertia) with the true one and mu +- 2 sigma "
                 "(paper Fig. 'GP-based estimation of torque disturbances').",
    "gp_force": "GP estimate of the force disturbance (as force / mass, body FRD) with the true one and mu +- 2 "
                "sigma (paper Fig. 'GP-based estimation of force disturbances').",
    "min_separation": "Minimum pairwise distance over the whole run against the safety and contact distances.",
}

_CSS = """
body { font-family: sans-serif; max-width: 1200px; margin: 1em auto; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
td, th { border: 1px solid #bbb; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #eee; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.warn { background: #fff3cd; border: 1px solid #e0c060; padding: 0.5em 1em; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; }
"""


def _e(x: Any) -> str:
    return html.escape(str(x))


def _num(x: Any, fmt: str = ".4g") -> str:
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return format(x, fmt)
    return _e(x)


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td class='num'>{_num(c)}</td>" if isinstance(c, (int, float)) or c is None
                         else f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _metrics_rows(rep: dict[str, Any]) -> list[list[Any]]:
    rp, ra = rep["rms_pos_err_m"], rep["rms_att_err_deg"]
    pair = rep["min_separation_pair"]
    rows: list[list[Any]] = [
        ["mission_start_sim_s", rep["mission_start_sim_s"], "s (sim)", _e(DEFINITIONS["mission_start_sim_s"])],
        ["mission_start_spread_s", rep["mission_start_spread_s"], "s", "spread over vehicles"],
        ["min_separation_m", rep["min_separation_m"], "m",
         _e(f"UAVs {pair} at sim {_num(rep['min_separation_t_s'], '.2f')} s (mission "
            f"{_num(rep['min_separation_mission_s'], '.2f')} s); between rows "
            f"{_num(rep['min_separation_interp_m'], '.3f')} m")],
        ["contacts", rep["contacts"], "", _e(f"below {rep['contact_distance_m']} m; the mock counted "
                                             f"{_num(rep['contacts_mock'])}")],
        ["safety_violations_s", rep["safety_violations_s"], "s", _e(f"below {rep['safety_distance_m']} m")],
        ["hops_on_time", rep["hops_on_time"], f"of {rep['hops_total']}", _e(DEFINITIONS["hops_on_time"])],
        ["hard_touchdowns", rep.get("hard_touchdowns"), "",
         _e(f"fastest {_num(rep.get('max_touchdown_speed_m_s'), '.2f')} m/s; {DEFINITIONS['touchdowns']}")],
        ["start_skew_s", rep["start_skew_s"], "s", _e(DEFINITIONS["start_skew_s"])],
        ["start_skew_truth_s", rep["start_skew_truth_s"], "s", _e(DEFINITIONS["start_skew_truth_s"])],
    ]
    for p in PHASES:
        rows.append([f"rms_pos_err_m.{p}", rp[p], "m", ""])
    for p in PHASES:
        rows.append([f"rms_att_err_deg.{p}", ra[p], "deg", _e(rep["rms_att_err_reference"]) if p == PHASES[0] else ""])
    cov = rep.get("gp_coverage_2sigma") or {}
    for o, v in cov.items():
        rows.append([f"gp_coverage_2sigma.{o}", v, "fraction",
                     _e(f"{rep['gp_samples']} rows, against {rep.get('gp_truth', 'the truth wrench')}")])
    if rep.get("gp_bound_coverage") is not None:
        rows.append(["gp_bound_coverage", rep["gp_bound_coverage"], "fraction", _e(DEFINITIONS["gp_bound_coverage"])])
    rows += [["wall_time_s", rep["wall_time_s"], "s", "the mock's stop line"],
             ["sim_time_s", rep["sim_time_s"], "s", "the mock's stop line"]]
    if rep.get("runner_wall_time_s") is not None:
        rows.append(["runner_wall_time_s", rep["runner_wall_time_s"], "s", "the runner's wall time of the whole run"])
    return rows


def _per_uav_rows(rep: dict[str, Any]) -> tuple[list[str], list[list[Any]]]:
    header = ["UAV", "camera occupancy [s]", "in view at t = 0", "hops on time", "RMS pos. err. [m] per phase",
              "hop 0 start (hop index) [sim s]", "hop 0 departure (truth) [sim s]"]
    cycles = rep.get("camera_occupancy_per_cycle_s")
    if cycles:
        header.insert(2, f"occupancy per {rep['cycle_period_s']:g} s cycle [s]")
    rows = []
    for s in rep["mission"]["sysids"]:
        k = str(s)
        hops = rep["hops"].get(k, [])
        per = rep["rms_pos_err_m_per_uav"].get(k, {})
        row: list[Any] = [s, rep["camera_occupancy_s"].get(k), _e(rep["camera_in_view_at_start"].get(k, [])),
                          _e(f"{sum(h['on_time'] for h in hops)}/{len(hops)}"),
                          _e(", ".join(f"{p}: {_num(per.get(p), '.2f')}" for p in PHASES)),
                          rep["hop0_start_sim_s"].get(k), rep["hop0_departure_truth_sim_s"].get(k)]
        if cycles:
            row.insert(2, _e(", ".join(f"[{c['start_s']:g}, {c['end_s']:g}): {c['occupancy_s']:.2f}"
                                       for c in cycles.get(k, []))))
        rows.append(row)
    return header, rows


def _arrivals_at(logs: RunLogs, sysid: int, name: str) -> list[float]:
    """Scheduled arrival times of a UAV at the paper's point ``name``."""
    return [h.arrive_s for h in logs.mission.vehicle(sysid).hops if paper_point_name(h.target.pos_ned_m) == name]


def _camera_activity(logs: RunLogs, sysid: int, t0: float | None, a: float, b: float) -> tuple[float, float]:
    """(time with the camera relation active [s], largest |yaw - scheduled yaw| [deg]) in mission [a, b]."""
    c = logs.companions[sysid]
    tm = c.col("t_mission_s")
    with np.errstate(invalid="ignore"):
        w = (tm >= a) & (tm <= b)
    active = 0.0
    if "camera_cost" in c.numeric and w.any():
        dt = np.median(np.diff(c.t_s)) if c.t_s.size > 1 else 0.0
        active = float(np.sum(np.nan_to_num(c.col("camera_cost")[w]) > ACTIVE_LOG_G) * dt)
    dev = math.nan
    if t0 is not None and w.any():
        tr = logs.truth
        i = tr.column(sysid)
        k = tr.index_of(c.t_s[w])
        ok = k >= 0
        yaw = quat_to_euler_deg(tr.quat[k[ok], i])[:, 2]
        v = logs.mission.vehicle(sysid)
        sched = np.array([v.target_at(float(x)).yaw_deg for x in tm[w][ok]])
        diff = (yaw - sched + 180.0) % 360.0 - 180.0
        dev = float(np.max(np.abs(diff))) if diff.size else math.nan
    return active, dev


def _avoidance_row(logs: RunLogs, uav: int, t0: float | None) -> list[str]:
    """The paper's avoidance moments against this UAV's closest approaches (truth, mission time)."""
    c = PAPER_CLAIMS
    tr = logs.truth
    sensing = logs.mission.controller.sensing_radius_m
    pairs, d = pair_distances(tr)
    events = []
    if t0 is not None:
        for j, (a, b) in enumerate(pairs):
            if uav not in (a, b):
                continue
            col = np.nan_to_num(d[:, j], nan=np.inf)
            for s0, s1 in true_runs(col < sensing):
                k = s0 + int(np.argmin(col[s0:s1]))
                events.append((float(tr.t_s[k] - t0), b if a == uav else a, float(col[k])))
    events.sort()
    lo, hi = min(c["avoidance_s"]) - 10.0, max(c["avoidance_s"]) + 10.0
    near = [e for e in events if lo <= e[0] <= hi]
    return [_e(f"collision avoidance at {c['avoidance_s'][0]:g} s and {c['avoidance_s'][1]:g} s"),
            _e(f"UAV {uav}'s closest approaches (inside {sensing:g} m) in [{lo:g}, {hi:g}] s: "
               + ("; ".join(f"{t:.1f} s with UAV {o} at {dist:.2f} m" for t, o, dist in near) or "none")),
            _e("truth; times in mission time")]


def claims_rows(logs: RunLogs, rep: dict[str, Any], uav: int) -> list[list[str]]:
    """[claim, what this mission and run give, note] for the paper's statements of §V."""
    m = logs.mission
    rows: list[list[str]] = []
    paper_mission = all(paper_point_name(v.start.pos_ned_m) for v in m.vehicles)
    period = cycle_period_s(m.vehicle(uav))
    t0 = rep["mission_start_sim_s_per_uav"].get(str(uav))
    start_name = paper_point_name(m.vehicle(uav).start.pos_ned_m)
    c = PAPER_CLAIMS

    # 1. The manoeuvre "at 125 s" against the cycle.
    if not paper_mission:
        rows.append([_e("the timeline of §V (manoeuvres at 54 s and 125 s, the captions' vehicle, avoidance at 42.5 "
                        "and 52.5 s, the camera at the start)"),
                     _e("this mission does not start its vehicles on the paper's points q1..q7: those claims do not "
                        "apply; the disturbance and GP rows below do"), "not applicable"])
    elif period is None:
        rows.append([_e(f"the same camera manoeuvre at {c['manoeuvre_s']:g} s and again at "
                        f"{c['manoeuvre_again_s']:g} s"),
                     _e(f"UAV {uav}'s route does not repeat: no cycle to compare"), "not applicable"])
    else:
        equiv = [c["manoeuvre_s"] + k * period for k in range(0, 10) if c["manoeuvre_s"] + k * period <= m.end_s]
        before = max((x for x in equiv if x <= c["manoeuvre_again_s"]), default=None)
        after = min((x for x in equiv if x > c["manoeuvre_again_s"]), default=None)
        q1_arrivals = _arrivals_at(logs, uav, "q1")
        measured = []
        for x in (c["manoeuvre_s"], before, after, c["manoeuvre_again_s"]):
            if x is None:
                continue
            act, dev = _camera_activity(logs, uav, t0, x - 4.0, x + 4.0)
            measured.append(f"[{x - 4:g}, {x + 4:g}] s: camera relation active {act:.2f} s, largest yaw off the "
                            f"schedule {_num(dev, '.1f')} deg")
        rows.append([
            _e(f"'at approximately second {c['manoeuvre_again_s']:g}, the vehicle attempts the same maneuver it tried "
               f"at second {c['manoeuvre_s']:g}'"),
            _e(f"the schedule repeats every {period:g} s, so the manoeuvre of {c['manoeuvre_s']:g} s recurs at "
               f"{', '.join(f'{x:g}' for x in equiv)} s; nearest to {c['manoeuvre_again_s']:g} s: "
               f"{_num(before)} s and {_num(after)} s"
               + (f"; UAV {uav} arrives at q1 at {', '.join(f'{x:g}' for x in q1_arrivals)} s" if q1_arrivals else ""))
            + "<br>" + "<br>".join(_e(x) for x in measured),
            _e(f"{c['manoeuvre_again_s']:g} s is off the {period:g} s cycle (PAPER_NOTES 18): compare at the "
               "nearest cycle times"),
        ])

    # 2. The captions' timeline.
    if paper_mission:
        cells = []
        match = None
        for v in m.vehicles:
            times = {q: _arrivals_at(logs, v.sysid, q) for q in c["caption_timeline_s"]}
            first = {q: (t[0] if t else None) for q, t in times.items()}
            name = paper_point_name(v.start.pos_ned_m)
            if name == c["caption_start"]:
                cells.append(f"UAV {v.sysid} (starts at {name}): q6 at {_num(first['q6'])} s, q7 at "
                             f"{_num(first['q7'])} s, q1 at {_num(first['q1'])} s")
            if all(first[q] is not None and abs(first[q] - ts) <= 2.5 for q, ts in c["caption_timeline_s"].items()):
                match = (v.sysid, name, first)
        if match:
            cells.append(f"the timeline fits UAV {match[0]}, which starts at {match[1]}: q6 at {match[2]['q6']:g} s, "
                         f"q7 at {match[2]['q7']:g} s, q1 at {match[2]['q1']:g} s")
        rows.append([_e(f"the captions' vehicle 'starts from position {c['caption_start']}' and 'is at q6 after 40 "
                        "seconds, lands at q7 at 49 seconds and passes by q1 after 58 seconds'"),
                     "<br>".join(_e(x) for x in cells),
                     _e(f"the single-UAV figures here show UAV {uav} (starts at {start_name})")])

    # 3. Avoidance moments.
    if paper_mission:
        rows.append(_avoidance_row(logs, uav, t0))

    # 4. Disturbance and GP switch-on.
    ph = rep["phases"]
    gp_on = [x for x in ph["gp_on_s"].values() if x is not None]
    gp_txt = "never (no row with gp_on = 1)"
    if gp_on:
        lo_on, hi_on = min(gp_on), max(gp_on)
        gp_txt = f"{lo_on:.2f} s" if hi_on - lo_on < 0.005 else f"{lo_on:.2f} to {hi_on:.2f} s"
        if len(gp_on) < len(ph["gp_on_s"]):
            gp_txt += f" ({len(gp_on)} of {len(ph['gp_on_s'])} UAVs; the others never)"
    rows.append([_e(f"disturbance 'around second {c['disturbance_s']:g}', GP compensation 'around second "
                    f"{c['gp_on_s']:g}'"),
                 _e(f"scheduled disturbance {_num(ph['disturbance_start_scheduled_s'])} s, first wrench in truth "
                    f"{_num(ph['disturbance_onset_truth_s'], '.2f')} s; GP compensating from {gp_txt}"),
                 _e("mission time")])

    # 5. The oscillations disappear with GP.
    rp, ra = rep["rms_pos_err_m"], rep["rms_att_err_deg"]
    if rp["disturbed_no_gp"] and rp["disturbed_gp"]:
        txt = (f"RMS position error {rp['disturbed_no_gp']:.2f} m without GP, {rp['disturbed_gp']:.2f} m with "
               f"(with / without = {rp['disturbed_gp'] / rp['disturbed_no_gp']:.2f})")
        if ra["disturbed_no_gp"] and ra["disturbed_gp"]:
            txt += (f"; attitude {ra['disturbed_no_gp']:.2f} deg without, {ra['disturbed_gp']:.2f} deg with "
                    f"(with / without = {ra['disturbed_gp'] / ra['disturbed_no_gp']:.2f})")
    else:
        txt = "one of the phases is empty in this run: no comparison"
    rows.append([_e("with GP compensation 'the oscillations disappear'"), _e(txt),
                 _e("same run, different phases (the disturbance and route differ between them); the ablation "
                    "GP off / on compares runs")])

    # 6. The camera at t = 0.
    if paper_mission:
        at1 = [v.sysid for v in m.vehicles if paper_point_name(v.start.pos_ned_m) == "q1"]
        at2 = [v.sysid for v in m.vehicles if paper_point_name(v.start.pos_ned_m) == "q2"]
        if at1 and at2:
            seen = rep["camera_in_view_at_start"].get(str(at1[0]), [])
            v1, v2 = m.vehicle(at1[0]), m.vehicle(at2[0])
            cam = m.controller.camera
            geometric = bool(camera_in_cone(_level_quat(v1.start.yaw_deg)[None], np.array([v1.start.pos_ned_m]),
                                            np.array([v2.start.pos_ned_m]), cam.half_angle_deg, cam.range_m)[0])
            rows.append([_e("at the start 'the UAV located at q2 appears within the field of view of the UAV at q1'"),
                         _e(f"in the mission's start poses (level, at the start headings) q2 is "
                            f"{'inside' if geometric else 'outside'} q1's cone; in truth at mission t = 0 UAV "
                            f"{at1[0]} has {seen or 'no vehicle'} in its cone (UAV {at2[0]} started at q2)"),
                         _e("truth attitude and positions: the camera term acts from take-off on")])
    return rows


def _level_quat(yaw_deg: float) -> np.ndarray:
    """[w, x, y, z] of level flight at heading yaw_deg."""
    h = math.radians(yaw_deg) / 2.0
    return np.array([math.cos(h), 0.0, 0.0, math.sin(h)])


def _figures_html(rep: dict[str, Any]) -> str:
    parts = []
    for name, fname in rep.get("figures", {}).items():
        cap = _FIGURE_CAPTIONS.get(name, name)
        if fname is None:
            parts.append(f"<p><b>{_e(name)}</b>: not drawn: the logs have nothing to show for it "
                         "(e.g. no GP predictions).</p>")
            continue
        parts.append(f"<figure><img src='{_e(fname)}' alt='{_e(name)}'><figcaption>{_e(cap)}</figcaption></figure>")
    return "\n".join(parts)


def write_html(logs: RunLogs, rep: dict[str, Any], path: Path, uav: int | None = None) -> Path:
    """Write report.html for one run (figures referenced by file name beside it)."""
    sel = default_uav(logs.mission) if uav is None else uav
    m = rep["mission"]
    versions = ", ".join(f"{k} {v}" for k, v in rep["versions"].items())
    warn = ""
    if rep["warnings"]:
        warn = "<div class='warn'><b>Warnings</b><ul>" + "".join(f"<li>{_e(w)}</li>" for w in rep["warnings"]) + \
            "</ul></div>"
    per_header, per_rows = _per_uav_rows(rep)
    noise = rep["noise"]
    noise_txt = ("sensor noise on in the mock: the companions' estimators fuse noisy measurements (noise is "
                 "applied before the vehicle's own estimator)" if noise == "on" else f"sensor noise {_e(noise)}")
    body = f"""<!doctype html><html><head><meta charset='utf-8'><title>swarmnav report: {_e(m['name'])}</title>
<style>{_CSS}</style></head><body>
<h1>Mission {_e(m['name'])}: report</h1>
<p>Mission file {_e(m['file'])}, UAVs {_e(m['sysids'])}, schedule {_num(m['end_s'])} s. Run directory
{_e(rep['run_dir'])}; seed {_num(rep['seed'])}, clock {_e(rep['clock'])}; {noise_txt}.
Sim time {_num(rep['sim_time_s'], '.2f')} s in {_num(rep['wall_time_s'], '.2f')} s wall.
Software: {_e(versions)}.</p>
{warn}
<h2>Metrics</h2>
<p>Every number is computed from this run's logs: truth.csv for safety and tracking, the companions' CSVs for
mission time, references and GP predictions, sitl-mock.log for seed and times.</p>
{_table(["metric", "value", "unit", "definition"], _metrics_rows(rep))}
<h2>Per UAV</h2>
{_table(per_header, per_rows)}
<h2>Figures</h2>
<p>Single-UAV figures show UAV {sel}.</p>
{_figures_html(rep)}
<h2>Where the paper's claims cannot be reproduced</h2>
<p>The paper's statements of §V against what this mission schedules and this run did (PAPER_NOTES lists the
reasons).</p>
{_table(["paper", "this mission and run", "note"], claims_rows(logs, rep, sel))}
<h2>Definitions</h2>
{_table(["number", "definition"], [[_e(k), _e(v)] for k, v in rep["definitions"].items()])}
</body></html>
"""
    path.write_text(body, encoding="utf-8")
    return path


def write_summary_html(summary: dict[str, Any], path: Path, runs: Sequence[str] = ()) -> Path:
    """Write an HTML table of :func:`mission.report_runs.summarize`'s min / median / max, linking each run's report."""
    rows = [[_e(k), v["min"], v["median"], v["max"], v["n"]] for k, v in summary["metrics"].items()]
    links = "".join(f"<li><a href='{_e(r)}'>{_e(r)}</a></li>" for r in runs)
    body = f"""<!doctype html><html><head><meta charset='utf-8'><title>swarmnav summary</title>
<style>{_CSS}</style></head><body>
<h1>Summary over {summary['n_runs']} runs (seeds {_e(summary['seeds'])})</h1>
<ul>{links}</ul>
{_table(["number", "min", "median", "max", "runs"], rows)}
</body></html>
"""
    path.write_text(body, encoding="utf-8")
    return path


def _max_of(d: dict[str, Any] | None) -> float | None:
    vals = [v for v in (d or {}).values() if isinstance(v, (int, float))]
    return max(vals) if vals else None


def comparison_rows(reports: Sequence[dict[str, Any]]) -> list[list[Any]]:
    """[number, value per report] for the headline numbers of several runs."""
    def hops(r: dict[str, Any]) -> str:
        return f"{r['hops_on_time']}/{r['hops_total']}"

    def cov(r: dict[str, Any]) -> float | None:
        c = r.get("gp_coverage_2sigma")
        return float(np.mean(list(c.values()))) if c else None

    spec: list[tuple[str, Any]] = [
        ("min_separation_m", lambda r: r["min_separation_m"]),
        ("contacts", lambda r: r["contacts"]),
        ("safety_violations_s", lambda r: r["safety_violations_s"]),
        ("hops on time", lambda r: _e(hops(r))),
        ("start_skew_s", lambda r: r["start_skew_s"]),
        ("hard_touchdowns (> 2 m/s)", lambda r: r.get("hard_touchdowns")),
        ("max_touchdown_speed_m_s", lambda r: r.get("max_touchdown_speed_m_s")),
        ("camera_occupancy_s, largest UAV", lambda r: _max_of(r["camera_occupancy_s"])),
        ("camera occupancy per cycle, largest [s]", lambda r: _max_of(r.get("camera_occupancy_max_cycle_s"))),
        *((f"rms_pos_err_m.{p}", (lambda p: lambda r: r["rms_pos_err_m"][p])(p)) for p in PHASES),
        *((f"rms_att_err_deg.{p}", (lambda p: lambda r: r["rms_att_err_deg"][p])(p)) for p in PHASES),
        ("gp_coverage_2sigma, mean of the outputs", cov),
        ("rms_pos_err_m_compare", lambda r: r.get("rms_pos_err_m_compare")),
        ("rms_att_err_deg_compare", lambda r: r.get("rms_att_err_deg_compare")),
        ("median_pos_err_m_compare", lambda r: r.get("median_pos_err_m_compare")),
        ("wall_time_s", lambda r: r["wall_time_s"]),
    ]
    return [[_e(name), *(get(r) for r in reports)] for name, get in spec]


def write_comparison_html(runs: Sequence[tuple[str, dict[str, Any], str]], path: Path,
                          effects: dict[str, dict[str, Any]] | None = None) -> Path:
    """Write a side-by-side table of several runs: ``runs`` = (label, report, link to its report.html);
    ``effects`` (mission.report_runs.ablation_effects) as a table above it."""
    header = ["number", *(label for label, _, _ in runs)]
    links = "".join(f"<li><a href='{_e(link)}'>{_e(label)}</a></li>" for label, _, link in runs)
    if effects:
        rows = [[_e(e["what"]), _e(" vs ".join(reversed(e["runs"]))), e["without"], e["with"],
                 None if e["cut"] is None else f"{100 * e['cut']:+.0f} %"] for e in effects.values()]
        links += "</ul><h2>What each feature changes</h2>" + _table(
            ["number", "runs (with vs without)", "without", "with", "cut"], rows) + "<ul>"
    body = f"""<!doctype html><html><head><meta charset='utf-8'><title>swarmnav comparison</title>
<style>{_CSS}</style></head><body>
<h1>Runs side by side</h1>
<ul>{links}</ul>
{_table(header, comparison_rows([r for _, r, _ in runs]))}
</body></html>
"""
    path.write_text(body, encoding="utf-8")
    return path

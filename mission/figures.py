"""The report's figures (paper §V) as PNGs, drawn from a run's logs with matplotlib's Agg canvas.

``make_figures(logs, report, out_dir, uav=None) -> {name: file name or None}``. Every
figure is drawn from :class:`mission.report.RunLogs` (truth for where the vehicles were,
the companion CSV for what the controller saw and wanted) and the numbers of the report;
a figure the logs cannot support (no GP predictions, say) is not drawn and maps to None.
Plots show the paper's frame: east, north, up [m] (the mission file's ENU), times in
mission time [s] (t = 0 agreed by the companions). Figures are ``matplotlib.figure.Figure``
objects, never pyplot's global state, so nothing is left open.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Wedge

from mission.report import (
    ACTIVE_LOG_G, CompanionLog, RunLogs, default_uav, enu_of, paper_point_name, phase_masks, tracking_series,
)
from mission.report_flight import pair_distances, true_runs
from mission.report_gp import GP_OUTPUTS, true_disturbance_gp_units
from mission.report_rotations import camera_in_cone, quat_to_euler_deg

__all__ = ["FIGURES", "make_figures"]

DPI = 110
PHASE_COLOURS = {"undisturbed": "#e8f4e8", "disturbed_no_gp": "#fde4d0", "disturbed_gp": "#dce8f8"}
PHASE_LABELS = {"undisturbed": "undisturbed", "disturbed_no_gp": "disturbed, GP off",
                "disturbed_gp": "disturbed, GP compensating"}


def _colours(n: int) -> list[Any]:
    from matplotlib import colormaps
    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def _t0(report: dict[str, Any], sysid: int | None = None) -> float:
    """Sim time of mission t = 0 (of one vehicle if given); 0 when never agreed (then axes are sim time)."""
    if sysid is not None:
        v = report["mission_start_sim_s_per_uav"].get(str(sysid))
        if v is not None:
            return float(v)
    v = report.get("mission_start_sim_s")
    return float(v) if v is not None else 0.0


def _time_label(report: dict[str, Any]) -> str:
    return "mission time [s]" if report.get("mission_start_sim_s") is not None else "sim time [s] (no mission t = 0)"


def _shade(ax: Any, t: np.ndarray, mask: np.ndarray, colour: str, alpha: float = 0.25,
           label: str | None = None) -> None:
    for k, (a, b) in enumerate(true_runs(mask)):
        ax.axvspan(t[a], t[min(b, t.size - 1)], color=colour, alpha=alpha, lw=0, label=label if k == 0 else None)


def _break_wraps(deg: np.ndarray) -> np.ndarray:
    """An angle in [0, 360) with NaN where it wraps, so a line does not cross the whole axis."""
    out = np.array(deg, dtype=float)
    jump = np.abs(np.diff(out)) > 180.0
    out[1:][jump] = np.nan
    return out


def _event_lines(ax: Any, report: dict[str, Any], uav: int) -> None:
    """Disturbance start and GP switch-on of this UAV as vertical lines (when they happened)."""
    ph = report["phases"]
    if ph["disturbance_start_s"] is not None:
        ax.axvline(ph["disturbance_start_s"], color="tab:orange", lw=1.2, label="disturbance start")
    g_on = ph["gp_on_s"].get(str(uav))
    if g_on is not None:
        ax.axvline(g_on, color="tab:green", lw=1.2, label="GP compensation on")


def _figure_legend(fig: Figure, ax: Any) -> None:
    """One legend under the title for all panels (from the first panel's artists)."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=min(len(labels), 4),
               fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.92))


def _hop_lines(ax: Any, logs: RunLogs, sysid: int) -> None:
    for hop in logs.mission.vehicle(sysid).hops:
        ax.axvline(hop.depart_s, color="0.6", lw=0.6, ls=":")


def _flying(logs: RunLogs, i: int) -> np.ndarray:
    return np.nan_to_num(logs.truth.armed[:, i]) > 0.5


def _where(pos: tuple[float, float, float]) -> str:
    e, n, u = enu_of(pos)
    return paper_point_name(pos) or f"east {e:g}, north {n:g}, up {u:g} m"


def _pose_label(logs: RunLogs, pos: tuple[float, float, float]) -> str:
    name = paper_point_name(pos)
    starts = [v.sysid for v in logs.mission.vehicles if math.dist(v.start.pos_ned_m, pos) < 1e-6]
    tag = f"start of UAV {', '.join(map(str, starts))}" if starts else ""
    return f"{name} ({tag})" if name and tag else (name or tag or "target")


def _poses(logs: RunLogs) -> list[tuple[tuple[float, float, float], float]]:
    """Distinct (position NED, yaw) of every start and hop target."""
    out: list[tuple[tuple[float, float, float], float]] = []
    for v in logs.mission.vehicles:
        for pose in (v.start, *(h.target for h in v.hops)):
            if not any(math.dist(p, pose.pos_ned_m) < 1e-6 and abs(y - pose.yaw_deg) < 1e-6 for p, y in out):
                out.append((pose.pos_ned_m, pose.yaw_deg))
    return out


def _short_label(logs: RunLogs, pos: tuple[float, float, float]) -> str:
    """Two short lines: the paper's point name and who starts there; the height."""
    starts = [v.sysid for v in logs.mission.vehicles if math.dist(v.start.pos_ned_m, pos) < 1e-6]
    first = " / ".join(x for x in (paper_point_name(pos), f"UAV {', '.join(map(str, starts))}" if starts else "")
                       if x) or "target"
    return f"{first}\n{enu_of(pos)[2] + 0.0:g} m up"


def fig_layout(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> None:
    """Targets with each camera's cone (half-angle and range of the mission), top view and 3-D."""
    cam = logs.mission.controller.camera
    poses = _poses(logs)
    fig = Figure(figsize=(13, 6.5), dpi=DPI)
    grid = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.3))
    ax = fig.add_subplot(grid[0, 0])
    ax3 = fig.add_subplot(grid[0, 1], projection="3d")
    half = math.radians(cam.half_angle_deg)
    pts = []
    for pos, yaw in poses:
        e, n, u = enu_of(pos)
        heading = 90.0 - yaw   # compass heading -> angle from east, counter-clockwise
        ax.add_patch(Wedge((e, n), cam.range_m, heading - cam.half_angle_deg, heading + cam.half_angle_deg,
                           alpha=0.07, color="tab:blue"))
        ax.plot(e, n, "o", color="tab:red" if u <= logs.mission.ground_tolerance_m else "k", ms=5)
        ax.annotate(_short_label(logs, pos), (e, n), textcoords="offset points", xytext=(-3, 5), ha="right",
                    fontsize=7)
        d = np.array([math.sin(math.radians(yaw)), math.cos(math.radians(yaw)), 0.0])   # ENU boresight, level
        apex = np.array([e, n, u])
        side = np.cross(d, [0.0, 0.0, 1.0])
        side /= np.linalg.norm(side)
        up = np.cross(side, d)
        phi = np.linspace(0, 2 * math.pi, 40)
        rim = (apex + cam.range_m * math.cos(half) * d)[:, None] + cam.range_m * math.sin(half) * (
            np.outer(side, np.cos(phi)) + np.outer(up, np.sin(phi)))
        ax3.plot(rim[0], rim[1], rim[2], color="tab:blue", lw=0.4, alpha=0.4)
        for k in range(0, 40, 10):
            ax3.plot([e, rim[0, k]], [n, rim[1, k]], [u, rim[2, k]], color="tab:blue", lw=0.4, alpha=0.4)
        ax3.scatter([e], [n], [u], color="tab:red" if u <= logs.mission.ground_tolerance_m else "k", s=14)
        ax3.text(e, n, u + 1.0, paper_point_name(pos) or "", fontsize=8)
        pts += [apex, apex + cam.range_m * d, *rim.T]
    xyz = np.array(pts)
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    ax.set_xlim(lo[0] - 2, hi[0] + 2)
    ax.set_ylim(lo[1] - 2, hi[1] + 2)
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(f"Top view: camera cones of half-angle {cam.half_angle_deg:g} deg and range {cam.range_m:g} m "
                 "at every target heading", fontsize=8)
    ax.legend(handles=[Patch(color="tab:blue", alpha=0.2, label="camera cone (boresight body +x, level flight)"),
                       Patch(color="tab:red", label="point on the ground (take-off / landing)")], fontsize=7,
              loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=1)
    ax.grid(alpha=0.3)
    _box_aspect(ax3, xyz)
    ax3.set_xlabel("east [m]")
    ax3.set_ylabel("north [m]")
    ax3.set_zlabel("up [m]")
    ax3.set_title("3-D: targets and camera cones", fontsize=9)
    fig.suptitle(f"Spatial distribution of the UAVs - {logs.mission.name}")
    fig.tight_layout()
    fig.savefig(path)


SIDE_VIEW_HALF_WIDTH_M = 5.0
"""The side view of a take-off/landing point shows the truth within this distance of its plane [m]."""


def _side_axis(logs: RunLogs, g: np.ndarray) -> np.ndarray:
    """Horizontal unit vector (NED) of the hops landing at or taking off from ground point g (their main line)."""
    vecs = []
    for v in logs.mission.vehicles:
        for h in v.hops:
            for a, b in ((h.origin.pos_ned_m, h.target.pos_ned_m), (h.target.pos_ned_m, h.origin.pos_ned_m)):
                if math.dist(a, g) < 1e-6:
                    d = np.array(b, dtype=float) - g
                    d[2] = 0.0
                    if np.linalg.norm(d) > 1e-6:
                        vecs.append(d / np.linalg.norm(d))
    if not vecs:
        return np.array([0.0, 1.0, 0.0])
    m = np.array(vecs)
    w, vec = np.linalg.eigh(m.T @ m)   # principal direction, sign-free
    u = vec[:, -1]
    return u if u[0] + u[1] >= 0 else -u


def _side_view(ax: Any, logs: RunLogs, g: np.ndarray, marks: list[tuple[int, int, int, float]],
               colours: list[Any]) -> None:
    """Distance along the take-off/landing line against height, near a ground point; closest approaches there."""
    tr = logs.truth
    u = _side_axis(logs, g)
    name = "north" if abs(u[0]) >= abs(u[1]) else "east"
    half = SIDE_VIEW_HALF_WIDTH_M

    def along(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rel = p - g
        s = rel @ u
        lateral = np.linalg.norm(rel[..., :2] - s[..., None] * u[:2], axis=-1)
        return s, lateral

    for i, sid in enumerate(tr.sysids):
        p = np.where(_flying(logs, i)[:, None], tr.pos_ned_m[:, i], np.nan)
        s, lateral = along(p)
        with np.errstate(invalid="ignore"):
            keep = lateral < half
        ax.plot(np.where(keep, s, np.nan), np.where(keep, -p[:, 2], np.nan), color=colours[i], lw=0.8,
                label=f"UAV {sid}")
    shown = 0
    for a, b, k, dist in marks:
        pa, pb = tr.pos_ned_m[k, tr.column(a)], tr.pos_ned_m[k, tr.column(b)]
        (sa, la), (sb, lb) = along(pa), along(pb)
        if la < half and lb < half and shown < 6:
            ax.plot([sa, sb], [-pa[2], -pb[2]], color="k", lw=1.5, label="closest approach" if shown == 0 else None)
            ax.annotate(f"UAVs {a}-{b}: {dist:.1f} m", ((sa + sb) / 2, (-pa[2] - pb[2]) / 2), fontsize=7,
                        textcoords="offset points", xytext=(4, 4))
            shown += 1
    for pos, _ in _poses(logs):
        s, lateral = along(np.array(pos))
        if lateral < half:
            ax.plot(s, -pos[2], "v" if math.dist(pos, g) < 1e-6 else "o", color="tab:red", ms=7)
            ax.annotate(paper_point_name(pos) or "", (s, -pos[2]), textcoords="offset points", xytext=(4, -10),
                        fontsize=8, color="tab:red")
    ax.set_xlabel(f"along the take-off/landing line from {_where(tuple(g))} [m] (+ towards {name})")
    ax.set_ylabel("up [m]")
    ax.set_title(f"Side view within {half:g} m of that line: landings and take-offs, the 6 closest approaches",
                 fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")


def fig_trajectories(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> None:
    """Truth 3-D trajectories of all UAVs while armed, closest approaches marked; a side view of the
    take-off/landing point(s) where the evasions at landing and take-off happen."""
    tr = logs.truth
    colours = _colours(len(tr.sysids))
    sensing = logs.mission.controller.sensing_radius_m
    ground = [p for p, _ in _poses(logs) if -p[2] <= logs.mission.ground_tolerance_m]
    fig = Figure(figsize=(13, 6), dpi=DPI)
    ax = fig.add_subplot(1, 2 if ground else 1, 1, projection="3d")
    enu_all = []
    for i, s in enumerate(tr.sysids):
        fly = _flying(logs, i)
        p = np.where(fly[:, None], tr.pos_ned_m[:, i], np.nan)
        ax.plot(p[:, 1], p[:, 0], -p[:, 2], color=colours[i], lw=0.8, label=f"UAV {s}")
        enu_all.append(np.stack([p[:, 1], p[:, 0], -p[:, 2]], axis=1))
    _box_aspect(ax, np.concatenate(enu_all))
    pairs, d = pair_distances(tr)
    marks = []
    for j, (a, b) in enumerate(pairs):
        col = np.nan_to_num(d[:, j], nan=np.inf)
        for start, stop in true_runs(col < sensing):
            k = start + int(np.argmin(col[start:stop]))
            marks.append((a, b, k, float(col[k])))
    marks.sort(key=lambda x: x[3])
    for n_mark, (a, b, k, dist) in enumerate(marks[:12]):
        pa, pb = tr.pos_ned_m[k, tr.column(a)], tr.pos_ned_m[k, tr.column(b)]
        ax.plot([pa[1], pb[1]], [pa[0], pb[0]], [-pa[2], -pb[2]], color="k", lw=1.5,
                label="closest approaches (12 smallest)" if n_mark == 0 else None)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("up [m]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Truth trajectories (armed)", fontsize=9)
    if ground:
        _side_view(fig.add_subplot(1, 2, 2), logs, np.array(ground[0]), marks, colours)
    fig.suptitle(f"Trajectories of the UAVs (truth) - {logs.mission.name}")
    fig.tight_layout()
    fig.savefig(path)


def _box_aspect(ax: Any, xyz: np.ndarray, floor: float = 0.25) -> None:
    """3-D box proportional to the data's extents (each at least ``floor`` of the largest), so metres look alike."""
    pts = xyz[np.isfinite(xyz).all(axis=1)]
    if pts.size == 0:
        return
    span = np.ptp(pts, axis=0)
    span = np.maximum(span, floor * max(float(span.max()), 1e-9))
    ax.set_box_aspect(tuple(float(x) for x in span))


def _camera_active(c: CompanionLog) -> np.ndarray:
    if "camera_cost" not in c.numeric:
        return np.zeros(c.t_s.size, dtype=bool)
    return np.nan_to_num(c.col("camera_cost")) > ACTIVE_LOG_G


def _avoidance_active(c: CompanionLog, sensing_m: float) -> np.ndarray:
    g = c.col("G") if "G" in c.numeric else np.full(c.t_s.size, np.nan)
    log_g = np.log(np.where(g > 0, g, np.nan))
    near = np.nan_to_num(c.col("nearest_m"), nan=np.inf) < sensing_m if "nearest_m" in c.numeric else False
    return (np.nan_to_num(log_g) < -ACTIVE_LOG_G) | near


def fig_attitude(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> None:
    """Roll, pitch, yaw (truth) of one UAV with the law's setpoint; camera manoeuvres marked."""
    tr, c = logs.truth, logs.companions[uav]
    i = tr.column(uav)
    t = tr.t_s - _t0(report, uav)
    eul = quat_to_euler_deg(tr.quat[:, i])
    tc = c.t_s - _t0(report, uav)
    suffix = "law" if c.has("qw_law") else "sp"
    eul_sp = quat_to_euler_deg(c.quat(suffix)) if c.has(f"qw_{suffix}") else None
    cam = logs.mission.controller.camera
    seen = np.zeros(t.size, dtype=bool)
    for o in tr.sysids:
        if o != uav:
            seen |= camera_in_cone(tr.quat[:, i], tr.pos_ned_m[:, i], tr.pos_ned_m[:, tr.column(o)],
                                   cam.half_angle_deg, cam.range_m)
    fly = _flying(logs, i)
    fig = Figure(figsize=(11, 7.5), dpi=DPI)
    axes = [fig.add_subplot(3, 1, k + 1) for k in range(3)]
    names = ("roll", "pitch", "yaw")
    for k, ax in enumerate(axes):
        y = np.where(fly, eul[:, k], np.nan)
        if k == 2:
            y = _break_wraps(y % 360.0)
        ax.plot(t, y, color="k", lw=0.8, label="truth")
        if eul_sp is not None:
            ys = _break_wraps(eul_sp[:, k] % 360.0) if k == 2 else eul_sp[:, k]
            ax.plot(tc, ys, color="tab:blue", lw=0.7, ls="--", label=f"setpoint q*_{suffix}")
        _shade(ax, tc, _camera_active(c), "tab:orange", 0.3, "camera cost active (camera_cost > 0)")
        _shade(ax, t, seen & fly, "tab:red", 0.25, "a neighbour inside the camera cone (truth)")
        _hop_lines(ax, logs, uav)
        _event_lines(ax, report, uav)
        ax.set_ylabel(f"{names[k]} [deg]")
        ax.grid(alpha=0.3)
    axes[2].set_ylim(0, 360)
    axes[-1].set_xlabel(_time_label(report) + "; dotted: hop departures")
    start = _where(logs.mission.vehicle(uav).start.pos_ned_m)
    fig.suptitle(f"Attitude of UAV {uav} (starts at {start}) avoiding filming other vehicles "
                 "(ZYX angles, yaw from north)")
    _figure_legend(fig, axes[0])
    fig.savefig(path)


def fig_position(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> None:
    """North, east, up (truth) of one UAV with the companion's reference; avoidance moments marked."""
    tr, c = logs.truth, logs.companions[uav]
    i = tr.column(uav)
    t = tr.t_s - _t0(report, uav)
    tc = c.t_s - _t0(report, uav)
    fly = _flying(logs, i)
    p = np.where(fly[:, None], tr.pos_ned_m[:, i], np.nan)
    ref = np.stack([c.col("ref_x_m"), c.col("ref_y_m"), c.col("ref_z_m")], axis=-1)
    ref[np.isin(c.phase(), ("preflight", "done"))] = np.nan   # the reference is flown from take-off to landing
    active = _avoidance_active(c, logs.mission.controller.sensing_radius_m)
    fig = Figure(figsize=(11, 7.5), dpi=DPI)
    axes = [fig.add_subplot(3, 1, k + 1) for k in range(3)]
    comps = ((0, "north", 1.0), (1, "east", 1.0), (2, "up", -1.0))
    for ax, (k, name, sign) in zip(axes, comps):
        ax.plot(t, sign * p[:, k], color="k", lw=0.9, label="truth")
        ax.plot(tc, sign * ref[:, k], color="tab:blue", lw=0.7, ls="--", label="reference (ref_*)")
        _shade(ax, tc, active, "tab:red", 0.2,
               f"avoidance: G < 1 from a neighbour or nearest < {logs.mission.controller.sensing_radius_m:g} m")
        _hop_lines(ax, logs, uav)
        _event_lines(ax, report, uav)
        ax.set_ylabel(f"{name} [m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(_time_label(report) + "; dotted: hop departures")
    start = _where(logs.mission.vehicle(uav).start.pos_ned_m)
    fig.suptitle(f"Position of UAV {uav} (starts at {start}) avoiding collisions with other vehicles")
    _figure_legend(fig, axes[0])
    fig.savefig(path)


def _phase_shading(ax: Any, tm: np.ndarray, report: dict[str, Any], uav: int, end_s: float) -> None:
    ph = report["phases"]
    masks = phase_masks(tm, ph["disturbance_start_s"], ph["gp_on_s"].get(str(uav)))
    with np.errstate(invalid="ignore"):
        inside = np.isfinite(tm) & (tm >= 0) & (tm <= end_s)
    for name, mk in masks.items():
        _shade(ax, tm, mk & inside, PHASE_COLOURS[name], 1.0, PHASE_LABELS[name])


def fig_tracking(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> None:
    """Position and attitude tracking error over time, phases (disturbance, GP) shaded."""
    fig = Figure(figsize=(11, 6.5), dpi=DPI)
    ax_p, ax_a = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    tm_sel = None
    suffix = "law"
    for s in logs.companions:
        tm, rows, e_pos, e_att, suffix = tracking_series(logs, s)
        e_pos, e_att = np.where(rows, e_pos, np.nan), np.where(rows, e_att, np.nan)
        bold = s == uav
        kw = dict(color="k", lw=0.9, label=f"UAV {s}") if bold else dict(color="0.6", lw=0.4)
        ax_p.plot(tm, e_pos, **kw)
        ax_a.plot(tm, e_att, **kw)
        if bold:
            tm_sel = tm
    others = Patch(color="0.6", label="other UAVs")
    for ax in (ax_p, ax_a):
        if tm_sel is not None:
            _phase_shading(ax, tm_sel, report, uav, logs.mission.end_s)
        ax.grid(alpha=0.3)
        ax.set_xlim(left=0)
    ax_p.set_ylabel("|truth - reference| [m]")
    ax_a.set_ylabel(f"angle truth to q*_{suffix} [deg]")
    handles, labels = ax_p.get_legend_handles_labels()
    if len(logs.companions) > 1:
        handles, labels = handles + [others], labels + ["other UAVs"]
    ax_p.legend(handles, labels, fontsize=7, loc="upper left", ncol=3)
    ax_a.set_xlabel("mission time [s] (rows in phase 'mission')")
    rp, ra = report["rms_pos_err_m"], report["rms_att_err_deg"]

    def g(x: Any, unit: str) -> str:
        return "n/a" if x is None else f"{x:.2f} {unit}"

    fig.suptitle("Tracking error with and without GP compensation; RMS (all UAVs): position "
                 + ", ".join(f"{PHASE_LABELS[p]} {g(rp[p], 'm')}" for p in rp) + "\nattitude "
                 + ", ".join(f"{PHASE_LABELS[p]} {g(ra[p], 'deg')}" for p in ra), fontsize=9)
    fig.tight_layout()
    fig.savefig(path)


def _gp_series(logs: RunLogs, uav: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    c = logs.companions[uav]
    if not all(f"gp_mu_{o}" in c.numeric and f"gp_sigma_{o}" in c.numeric for o in GP_OUTPUTS):
        return None
    mu = np.stack([c.col(f"gp_mu_{o}") for o in GP_OUTPUTS], axis=-1)
    sd = np.stack([c.col(f"gp_sigma_{o}") for o in GP_OUTPUTS], axis=-1)
    if not np.isfinite(mu).any():
        return None
    y = true_disturbance_gp_units(logs, uav, logs.truth.index_of(c.t_s))
    return c.col("t_mission_s"), mu, sd, y


def _fig_gp(logs: RunLogs, report: dict[str, Any], path: Path, uav: int, block: slice, title: str,
            unit: str, names: tuple[str, ...]) -> bool:
    series = _gp_series(logs, uav)
    if series is None:
        return False
    tm, mu, sd, y = series
    fig = Figure(figsize=(11, 7), dpi=DPI)
    for k, j in enumerate(range(block.start, block.stop)):
        ax = fig.add_subplot(3, 1, k + 1)
        ax.fill_between(tm, mu[:, j] - 2 * sd[:, j], mu[:, j] + 2 * sd[:, j], color="0.8", lw=0,
                        label="mu +- 2 sigma")
        ax.plot(tm, y[:, j], color="tab:red", lw=1.0,
                label="true (" + ("wrench + drag" if logs.truth.faero_ned_n is not None else "truth wrench") + ")")
        ax.plot(tm, mu[:, j], color="tab:blue", lw=0.9, ls="--", label="GP mean mu")
        cov = report.get("gp_coverage_2sigma") or {}
        ax.set_ylabel(f"{names[k]} [{unit}]")
        ax.set_title(f"{GP_OUTPUTS[j]}: 2-sigma coverage (all UAVs) "
                     + (f"{cov[GP_OUTPUTS[j]]:.2f}" if GP_OUTPUTS[j] in cov else "n/a"), fontsize=8)
        ax.grid(alpha=0.3)
        ph = report["phases"]
        for key, ls in (("disturbance_start_s", "-"), ):
            if ph[key] is not None:
                ax.axvline(ph[key], color="tab:orange", ls=ls, lw=1, label="disturbance start")
        g_on = ph["gp_on_s"].get(str(uav))
        if g_on is not None:
            ax.axvline(g_on, color="tab:green", lw=1, label="GP compensation on")
        if k == 0:
            ax.legend(fontsize=7, loc="upper left", ncol=5)
    fig.axes[-1].set_xlabel("mission time [s]")
    fig.suptitle(f"{title} of UAV {uav}: GP estimate against the true disturbance (body FRD)")
    fig.tight_layout()
    fig.savefig(path)
    return True


def fig_gp_torque(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> bool:
    """GP estimate of the torque disturbance (as angular acceleration, torque / inertia)."""
    return _fig_gp(logs, report, path, uav, slice(0, 3), "Torque disturbance / inertia", "rad/s^2",
                   ("about x (roll)", "about y (pitch)", "about z (yaw)"))


def fig_gp_force(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> bool:
    """GP estimate of the force disturbance (as linear acceleration, force / mass)."""
    return _fig_gp(logs, report, path, uav, slice(3, 6), "Force disturbance / mass", "m/s^2",
                   ("forward x", "right y", "down z"))


def fig_min_separation(logs: RunLogs, report: dict[str, Any], path: Path, uav: int) -> None:
    """Minimum pairwise distance (truth) over time against the safety and contact distances."""
    tr = logs.truth
    pairs, d = pair_distances(tr)
    t = tr.t_s - _t0(report)
    dmin = np.nanmin(np.where(np.isfinite(d), d, np.inf), axis=1) if pairs else np.full(t.size, np.nan)
    dmin = np.where(np.isfinite(dmin), dmin, np.nan)
    fig = Figure(figsize=(11, 4.5), dpi=DPI)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(t, dmin, color="k", lw=0.8, label="minimum over all pairs (truth)")
    safety, contact = report["safety_distance_m"], report["contact_distance_m"]
    _shade(ax, t, np.nan_to_num(dmin, nan=np.inf) < safety, "tab:red", 0.3, f"closer than {safety:g} m")
    ax.axhline(safety, color="tab:orange", lw=1.2, label=f"safety distance {safety:g} m")
    ax.axhline(contact, color="tab:red", lw=1.2, ls="--", label=f"contact distance {contact:g} m")
    if report["min_separation_t_s"] is not None:
        tmin = report["min_separation_t_s"] - _t0(report)
        ax.plot(tmin, report["min_separation_m"], "o", color="tab:red",
                label=f"minimum {report['min_separation_m']:.2f} m, UAVs {report['min_separation_pair']}, "
                      f"t = {tmin:.2f} s")
    finite = dmin[np.isfinite(dmin)]
    top = 1.05 * float(finite.max()) if finite.size else 10.0
    ax.set_ylim(0, max(3 * safety, min(top, 40.0)))
    ax.set_xlabel(_time_label(report) + " (whole run)")
    ax.set_ylabel("distance [m]")
    ax.set_title(f"Minimum pairwise distance; below {safety:g} m for {report['safety_violations_s']:.2f} s, "
                 f"{report['contacts']} contact(s)", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


FIGURES: dict[str, tuple[str, Callable[..., Any]]] = {
    "layout": ("fig_layout.png", fig_layout),
    "trajectories_3d": ("fig_trajectories_3d.png", fig_trajectories),
    "attitude": ("fig_attitude_uav{uav}.png", fig_attitude),
    "position": ("fig_position_uav{uav}.png", fig_position),
    "tracking_gp": ("fig_tracking_gp.png", fig_tracking),
    "gp_torque": ("fig_gp_torque_uav{uav}.png", fig_gp_torque),
    "gp_force": ("fig_gp_force_uav{uav}.png", fig_gp_force),
    "min_separation": ("fig_min_separation.png", fig_min_separation),
}
"""name -> (file name pattern, drawing function(logs, report, path, uav)); a function returning
False had nothing to draw."""


def make_figures(logs: RunLogs, report: dict[str, Any], out_dir: Path, uav: int | None = None) -> dict[str, str | None]:
    """Draw every figure into ``out_dir``; {name: file name, or None when the logs do not support it}."""
    sel = default_uav(logs.mission) if uav is None else uav
    if sel not in logs.companions:
        raise ValueError(f"UAV {sel} is not in the mission (sysids {sorted(logs.companions)})")
    out: dict[str, str | None] = {}
    for name, (pattern, draw) in FIGURES.items():
        fname = pattern.format(uav=sel)
        drawn = draw(logs, report, out_dir / fname, sel)
        out[name] = None if drawn is False else fname
    return out

"""Checks of meaning on a loaded mission: what the schema alone cannot see.

- sysids unique; wrench sysids name vehicles of the mission;
- every hop flyable: its time is at least the minimum time of a rest-to-rest move of
  that length under the airframe's max speed and acceleration (trapezoidal profile:
  t = 2 sqrt(d/a) if d <= v^2/a, else d/v + v/a); no hop to the point it starts from;
  a route that does not repeat ends by schedule.end_s; no target below the ground;
- target separation: at every target configuration (the poses all vehicles are heading
  to or holding at, at t = 0 and at every departure) each pair is at least the safety
  distance r_i + r_j apart;
- the paper's condition (§III) G_i(g_1, ..., g_s) > X for every agent at every target
  configuration (where its target keeps the safety distance: inside it the separation
  error says it all), computed with ``companion.core.navfn.G_value`` on the collision
  relations, as the paper's G_i (§III) has only those. The camera relation is our
  addition (PAPER_NOTES 5), a soft objective the potential resolves in flight (the
  paper's own targets put the UAV at q2 on the boresight of the one at q1, §V), so it
  is left out of this check;
- parameter consistency: c > K (Theorem 1), contact distance < safety distance, the
  GP switch-on and the disturbances inside the mission;
- for information (not an error): where the nominal straight-line paths come closer
  than the safety distance (:mod:`mission.paths`), which the controller must resolve.

A check that cannot run is an error, never a silent pass: when ``companion.core.navfn``
is missing, has another interface than documented, or returns a G that is not a number,
the report carries an issue on ``controller`` saying that G_i > X could not be checked.

``validate(mission) -> Report``; ``Report.issues`` are :class:`mission.source.Issue`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from mission.model import Mission, Pose, Vehicle
from mission.params import ControllerParams
from mission.paths import ClosePass, close_passes
from mission.source import Issue

GFunction = Callable[[int, Sequence[Pose], Mission], float]
"""G_i for agent index i among the target poses of all agents (same order as mission.vehicles)."""


class GCheckUnavailable(Exception):
    """The navigation-function library cannot evaluate G (not installed, incompatible, or no number)."""


_G_FAILURES = (ImportError, AttributeError, TypeError, ValueError, ArithmeticError, IndexError, KeyError)
"""What a missing or incompatible companion.core.navfn raises when called as documented."""


@dataclass(frozen=True)
class Report:
    issues: tuple[Issue, ...]
    notes: tuple[str, ...] = ()
    """Warnings that do not make the mission invalid (a check that could not run is an issue, not a note)."""
    close_passes: tuple[ClosePass, ...] = ()
    """Encounters of the nominal straight-line paths below the safety distance (informational)."""

    @property
    def ok(self) -> bool:
        return not self.issues


def min_hop_time_s(distance_m: float, max_speed_m_s: float, max_accel_m_s2: float) -> float:
    """Shortest rest-to-rest time over ``distance_m`` with bounded speed and acceleration."""
    d, v, a = distance_m, max_speed_m_s, max_accel_m_s2
    if d <= v * v / a:
        return 2.0 * math.sqrt(d / a)
    return d / v + v / a


def yaw_rotation_ned(yaw_deg: float) -> np.ndarray:
    """R body FRD -> NED for a level attitude with heading ``yaw_deg`` (rotation about NED z)."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def navfn_params(controller: ControllerParams, camera: bool = True):  # type: ignore[no-untyped-def]
    """companion.core.navfn.NavParams from a mission's controller parameters.

    The camera term gets the mission's half-angle and range (navfn's defaults for the
    rest); ``camera=False`` or ``controller.camera.enabled`` false leaves it out.
    """
    from companion.core import navfn
    from companion.core.camera import CameraParams
    cam = None
    if camera and controller.camera.enabled:
        defaults = CameraParams()
        cam = CameraParams(half_angle_rad=math.radians(controller.camera.half_angle_deg),
                           range_m=controller.camera.range_m,
                           fade_start_m=defaults.fade_start_m if defaults.fade_start_m < controller.camera.range_m
                           else 0.5 * controller.camera.range_m)
    return navfn.NavParams(
        k=controller.k, x_threshold=controller.X, a0=controller.a0, lambda_rvf=controller.lambda_,
        sigma_rvf=controller.sigma, radius_m=controller.radius_m, sensing_radius_m=controller.sensing_radius_m,
        max_neighbours=controller.max_neighbours, w_rot=controller.attitude_weight,
        g_hat=controller.attitude_axis_weights, length_m=controller.position_scale_m, camera=cam,
    )


def camera_notes(mission: Mission) -> list[str]:
    """Targets whose camera would film a neighbour (companion.core.navfn.camera_cost_value > 0
    at the target configuration): the law turns the camera away, so the target heading is
    not held there. A note, not an error: the paper's own q1, q5 and q6 are such targets."""
    from companion.core import navfn
    params = navfn_params(mission.controller, camera=True)
    if params.camera is None:
        return []
    seen: dict[tuple[float, ...], list] = {}
    for t in mission.configuration_times_s():
        poses = mission.targets_at(t)
        ids = list(poses)
        for i in ids:
            p = poses[i]
            others = [j for j in ids if j != i]
            nbr = np.array([poses[j].pos_ned_m for j in others]).reshape(-1, 3)
            R = yaw_rotation_ned(p.yaw_deg)
            if navfn.camera_cost_value(R, np.array(p.pos_ned_m), nbr, params, R_d=R) > 0:
                key = tuple(round(x, 1) for x in p.pos_ned_m)
                hit = seen.setdefault(key, [p.yaw_deg, 0, t])
                hit[1] += 1
    notes = [f"target NED {k} with heading {yaw:g} deg films a neighbour's target ({n} time(s), first at t = {t0:g} s): "
             f"the camera turns away there and the heading is not held" for k, (yaw, n, t0) in seen.items()]
    return notes


def navfn_g_function(mission: Mission) -> GFunction:
    """G_i from companion.core.navfn with the mission's controller parameters (no camera term)."""
    try:
        from companion.core import navfn
        params = navfn_params(mission.controller, camera=False)
        g_value = navfn.G_value
    except (ImportError, AttributeError, TypeError) as exc:
        raise GCheckUnavailable(f"companion.core.navfn cannot evaluate G ({type(exc).__name__}: {exc})") from exc
    except ValueError as exc:       # NavParamsError: the parameters themselves are inconsistent
        raise ValueError(str(exc)) from exc

    def g_of(i: int, poses: Sequence[Pose], _mission: Mission) -> float:
        q = np.array(poses[i].pos_ned_m)
        others = np.array([p.pos_ned_m for j, p in enumerate(poses) if j != i]).reshape(-1, 3)
        try:
            return float(g_value(yaw_rotation_ned(poses[i].yaw_deg), q, others, params, include_camera=False))
        except _G_FAILURES as exc:
            raise GCheckUnavailable(f"companion.core.navfn.G_value failed ({type(exc).__name__}: {exc})") from exc

    return g_of


def validate(mission: Mission, g_function: GFunction | None = None) -> Report:
    """Every meaning check; ``g_function`` defaults to :func:`navfn_g_function`."""
    issues: list[Issue] = []
    notes: list[str] = []
    _check_ids(mission, issues)
    for i, v in enumerate(mission.vehicles):
        _check_vehicle(mission, i, v, issues)
    _check_params(mission, issues)
    _check_separation(mission, issues)
    try:
        if g_function is None:
            try:
                g_function = navfn_g_function(mission)
            except ValueError as exc:
                issues.append(mission.issue("controller", f"parameters rejected by the navigation function: {exc}",
                                            "consistent controller parameters"))
        if g_function is not None:
            _check_g(mission, g_function, issues)
            if not issues:
                notes.extend(camera_notes(mission))
    except GCheckUnavailable as exc:
        issues.append(mission.issue(
            "controller", f"G_i > X could not be checked: {exc}",
            "an installed companion.core.navfn with the documented G_value (the check is required, not optional)"))
    return Report(issues=tuple(issues), notes=tuple(notes), close_passes=tuple(close_passes(mission)))


def _vpath(i: int, field: str) -> str:
    return f"vehicles[{i}].{field}"


def _check_ids(mission: Mission, issues: list[Issue]) -> None:
    seen: dict[int, int] = {}
    for i, v in enumerate(mission.vehicles):
        if v.sysid in seen:
            issues.append(mission.issue(_vpath(i, "sysid"),
                                        f"duplicate sysid {v.sysid} (also vehicles[{seen[v.sysid]}])",
                                        "a sysid no other vehicle uses"))
        else:
            seen[v.sysid] = i
    for k, w in enumerate(mission.disturbances.wrenches):
        for s in w.sysids:
            if s not in seen:
                issues.append(mission.issue(f"disturbances.wrenches[{k}].sysids", f"no vehicle with sysid {s}",
                                            f"sysids of this mission ({', '.join(map(str, seen))}) or 'all'"))


def _check_vehicle(mission: Mission, i: int, v: Vehicle, issues: list[Issue]) -> None:
    af = v.airframe
    if -v.start.pos_ned_m[2] < -mission.ground_tolerance_m:
        issues.append(mission.issue(_vpath(i, "start"), f"start {v.start.pos_ned_m[2]:.2f} m below the ground",
                                    "a height >= 0 (z = 0 is the origin's ground)"))
    reported: set[str] = set()
    for hop in v.hops:
        if hop.source in reported:
            continue            # a repeating route: report each entry once
        up = -hop.target.pos_ned_m[2]
        if up < -mission.ground_tolerance_m:
            reported.add(hop.source)
            issues.append(mission.issue(hop.source, f"target {-up:.2f} m below the ground",
                                        "a height >= 0 (z = 0 is the origin's ground)"))
            continue
        d = hop.distance_m
        if d < 0.01:
            reported.add(hop.source)
            issues.append(mission.issue(hop.source, f"hop {hop.index} goes nowhere (target = where it starts)",
                                        "a different target, or hold_s on the previous one to stay"))
            continue
        need = min_hop_time_s(d, af.max_speed_m_s, af.max_accel_m_s2)
        if hop.duration_s < need:
            reported.add(hop.source)
            issues.append(mission.issue(
                hop.source,
                f"impossible hop {hop.index}: {d:.1f} m in {hop.duration_s:g} s needs at least {need:.2f} s "
                f"with max_speed_m_s {af.max_speed_m_s:g} and max_accel_m_s2 {af.max_accel_m_s2:g}",
                f"hop_time_s >= {need:.2f} or a faster airframe"))
    if v.hops and v.hops[-1].arrive_s > mission.end_s + 1e-9:
        last = v.hops[-1]
        issues.append(mission.issue(last.source, f"route ends at {last.arrive_s:g} s, after schedule.end_s "
                                                 f"{mission.end_s:g}", f"schedule.end_s >= {last.arrive_s:g} "
                                                                       "or a shorter route"))


def _check_params(mission: Mission, issues: list[Issue]) -> None:
    c = mission.controller
    if c.gain_c <= c.gain_K:
        issues.append(mission.issue("controller.gain_c", f"gain_c {c.gain_c:g} is not > gain_K {c.gain_K:g}",
                                    f"gain_c > {c.gain_K:g} (Theorem 1 needs c > max K_i)"))
    if c.sensing_radius_m <= c.safety_distance_m:
        issues.append(mission.issue("controller.sensing_radius_m",
                                    f"sensing radius {c.sensing_radius_m:g} m within the safety distance",
                                    f"sensing_radius_m > safety_distance_m ({c.safety_distance_m:g})"))
    if mission.contact_distance_m >= c.safety_distance_m:
        issues.append(mission.issue("safety.contact_distance_m",
                                    f"contact distance {mission.contact_distance_m:g} m is not below the safety "
                                    f"distance {c.safety_distance_m:g} m",
                                    "contact_distance_m < controller.safety_distance_m"))
    gp = c.gp
    if gp.enabled and gp.switch_on_s is not None and gp.switch_on_s > mission.end_s:
        issues.append(mission.issue("controller.gp.switch_on_s", f"switch-on at {gp.switch_on_s:g} s is after "
                                    f"the mission ends ({mission.end_s:g} s)", f"a time <= {mission.end_s:g}"))
    for k, g in enumerate(mission.disturbances.wind.gusts):
        if g.start_s >= mission.end_s:
            issues.append(mission.issue(f"disturbances.wind.gusts[{k}].start_s", f"gust starts at {g.start_s:g} s, "
                                        "after the mission", f"start_s < {mission.end_s:g}"))
    for k, w in enumerate(mission.disturbances.wrenches):
        if w.start_s >= mission.end_s:
            issues.append(mission.issue(f"disturbances.wrenches[{k}].start_s", f"wrench starts at {w.start_s:g} s, "
                                        "after the mission", f"start_s < {mission.end_s:g}"))


def _config_source(mission: Mission, vi: int, t_s: float) -> str:
    v = mission.vehicles[vi]
    src = _vpath(vi, "start")
    for hop in v.hops:
        if hop.depart_s <= t_s:
            src = hop.source
    return src


def _check_separation(mission: Mission, issues: list[Issue]) -> None:
    c = mission.controller
    done: set[tuple[int, int]] = set()
    for t in mission.configuration_times_s():
        poses = [v.target_at(t) for v in mission.vehicles]
        for i in range(len(poses)):
            for j in range(i + 1, len(poses)):
                if (i, j) in done:
                    continue
                d = math.dist(poses[i].pos_ned_m, poses[j].pos_ned_m)
                if d < c.safety_distance_m:
                    done.add((i, j))
                    a, b = mission.vehicles[i], mission.vehicles[j]
                    issues.append(mission.issue(
                        _config_source(mission, j, t),
                        f"targets of sysid {a.sysid} and {b.sysid} are {d:.2f} m apart at t = {t:g} s",
                        f"at least the safety distance {c.safety_distance_m:g} m (r_i + r_j)"))


def g_text(g: float) -> str:
    """G for an operator: three digits, or for a G below 1e-3 "≈ 0" with its log10."""
    if g >= 1e-3:
        return f"= {g:.3g}"
    if g > 0:
        return f"≈ 0 (log10 G = {math.log10(g):.1f})"
    return "= 0"


def _check_g(mission: Mission, g_function: GFunction, issues: list[Issue]) -> None:
    """G_i > X at every target configuration, except for an agent whose target is inside
    the safety distance of another there: the separation check reports that, and G is
    ~0 there by construction (the barrier is at its contact floor), which says nothing more."""
    x = mission.controller.X
    safety_m = mission.controller.safety_distance_m
    reported: set[int] = set()
    for t in mission.configuration_times_s():
        poses = [v.target_at(t) for v in mission.vehicles]
        for i, v in enumerate(mission.vehicles):
            if i in reported:
                continue
            if any(j != i and math.dist(poses[i].pos_ned_m, p.pos_ned_m) < safety_m for j, p in enumerate(poses)):
                continue
            g = g_function(i, poses, mission)
            if not math.isfinite(g):
                raise GCheckUnavailable(f"G_{v.sysid} evaluated to {g} at the target configuration of t = {t:g} s")
            if not g > x:
                reported.add(i)
                issues.append(mission.issue(
                    _config_source(mission, i, t),
                    f"G_{v.sysid} {g_text(g)} <= X = {x:g} at the target configuration of t = {t:g} s",
                    "targets far enough apart that every G_i > X (paper §III), or a smaller controller.X"))

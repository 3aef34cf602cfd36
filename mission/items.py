"""A vehicle's schedule <-> its MISSION_ITEM_INT list (global frame, degE7), both ways.

Encoding (one list per vehicle; PX4 accepts only global frames in missions):

====  =====================  ====================================================================
seq   command                meaning
====  =====================  ====================================================================
0     NAV_WAYPOINT (16)      the start pose; param1 = hold [s] until the first departure,
                             param4 = yaw [deg]; current = 1 (the only one)
then, for each hop:
      DO_CHANGE_SPEED (178)  param1 = 1 (ground speed), param2 = distance / hop time [m/s],
                             param3 = -1 (throttle unchanged), param4 = 0 (absolute); frame MISSION
      NAV_TAKEOFF (22)       when the hop starts on the ground; x, y, z = the hop's target,
                             param4 = yaw [deg]
      NAV_LAND (21)          when the hop ends on the ground; x, y, z = where, param4 = yaw
      NAV_WAYPOINT (16)      otherwise; param1 = hold after arrival [s], param4 = yaw [deg]
      NAV_DELAY (93)         after a TAKEOFF or LAND with a hold: param1 = hold [s],
                             param2..4 = -1 (no time of day)
====  =====================  ====================================================================

x, y are degE7 (WGS84, pymap3d from local NED at the mission origin); z is the altitude
AMSL [m] in MAV_FRAME_GLOBAL_INT, or above the origin's ground in
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (home assumed at the origin's ground altitude).
Going back (:func:`items_to_schedule`) a hop's time is its length divided by its
speed. The speed is computed from the positions as quantized on the wire (degE7,
float32), so times come back to within float32 rounding; they are rounded to 1 ms.
Yaw is normalized to [-180, 180).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.units import deg_to_degE7, degE7_to_deg
from mission.geodesy import Origin, geodetic_to_ned, ned_to_geodetic
from mission.messages import MavCmd, MavFrame, MissionItemInt, f32
from mission.model import Hop, Mission, Pose

GLOBAL_FRAMES = (MavFrame.GLOBAL_INT, MavFrame.GLOBAL_RELATIVE_ALT_INT)
TIME_RESOLUTION_S = 1e-3


class ItemsError(ValueError):
    """An item list that does not encode a schedule; names the item."""


@dataclass(frozen=True)
class Schedule:
    """What a vehicle flies: its start pose and hops (times in mission time)."""

    start: Pose
    hops: tuple[Hop, ...]


def _norm_yaw(yaw_deg: float) -> float:
    y = math.fmod(yaw_deg + 180.0, 360.0)
    if y < 0:
        y += 360.0
    return y - 180.0


@dataclass(frozen=True)
class _Wire:
    x: int
    y: int
    z: float
    pos_ned_m: tuple[float, float, float]    # the position the wire values stand for


def _quantize(origin: Origin, pos_ned_m: tuple[float, float, float], frame: int) -> _Wire:
    lat, lon, alt = ned_to_geodetic(origin, pos_ned_m)
    x, y = deg_to_degE7(lat), deg_to_degE7(lon)
    z = f32(alt if frame == MavFrame.GLOBAL_INT else alt - origin.alt_m)
    return _Wire(x, y, z, _decode(origin, x, y, z, frame))


def _decode(origin: Origin, x: int, y: int, z: float, frame: int) -> tuple[float, float, float]:
    alt = z if frame == MavFrame.GLOBAL_INT else z + origin.alt_m
    return geodetic_to_ned(origin, degE7_to_deg(x), degE7_to_deg(y), alt)


def _item(seq: int, frame: int, cmd: int, p1: float = 0.0, p2: float = 0.0, p3: float = 0.0, p4: float = 0.0,
          x: int = 0, y: int = 0, z: float = 0.0) -> MissionItemInt:
    return MissionItemInt(seq=seq, frame=int(frame), command=int(cmd), current=1 if seq == 0 else 0,
                          autocontinue=1, param1=f32(p1), param2=f32(p2), param3=f32(p3), param4=f32(p4),
                          x=x, y=y, z=f32(z))


def schedule_to_items(origin: Origin, schedule: Schedule, ground_tolerance_m: float,
                      frame: int = MavFrame.GLOBAL_INT) -> list[MissionItemInt]:
    """The item list of one vehicle's schedule (see the module docstring for the encoding)."""
    if frame not in GLOBAL_FRAMES:
        raise ValueError(f"frame {frame} is not a global frame; PX4 missions need one of {list(GLOBAL_FRAMES)}")
    items: list[MissionItemInt] = []

    def add(cmd: int, item_frame: int = frame, **kw: float | int) -> None:
        items.append(_item(len(items), item_frame, cmd, **kw))  # type: ignore[arg-type]

    here = _quantize(origin, schedule.start.pos_ned_m, frame)
    first_hold = schedule.hops[0].depart_s if schedule.hops else 0.0
    add(MavCmd.NAV_WAYPOINT, p1=first_hold, p4=_norm_yaw(schedule.start.yaw_deg), x=here.x, y=here.y, z=here.z)
    for hop in schedule.hops:
        there = _quantize(origin, hop.target.pos_ned_m, frame)
        dist = math.dist(here.pos_ned_m, there.pos_ned_m)
        if dist <= 0.0:
            raise ItemsError(f"hop {hop.index} ({hop.source}) goes nowhere; a speed cannot encode its time")
        add(MavCmd.DO_CHANGE_SPEED, item_frame=MavFrame.MISSION, p1=1.0, p2=dist / hop.duration_s, p3=-1.0)
        yaw = _norm_yaw(hop.target.yaw_deg)
        from_ground = -hop.origin.pos_ned_m[2] <= ground_tolerance_m
        to_ground = -hop.target.pos_ned_m[2] <= ground_tolerance_m
        if to_ground:
            add(MavCmd.NAV_LAND, p4=yaw, x=there.x, y=there.y, z=there.z)
        elif from_ground:
            add(MavCmd.NAV_TAKEOFF, p4=yaw, x=there.x, y=there.y, z=there.z)
        else:
            add(MavCmd.NAV_WAYPOINT, p1=hop.hold_s, p4=yaw, x=there.x, y=there.y, z=there.z)
        if (to_ground or from_ground) and hop.hold_s > 0:
            add(MavCmd.NAV_DELAY, item_frame=MavFrame.MISSION, p1=hop.hold_s, p2=-1.0, p3=-1.0, p4=-1.0)
        here = there
    return items


def mission_items(mission: Mission, sysid: int, frame: int = MavFrame.GLOBAL_INT) -> list[MissionItemInt]:
    """The item list for vehicle ``sysid`` of ``mission``."""
    v = mission.vehicle(sysid)
    return schedule_to_items(mission.origin, Schedule(v.start, v.hops), mission.ground_tolerance_m, frame)


def _round_time(t_s: float) -> float:
    return round(t_s / TIME_RESOLUTION_S) * TIME_RESOLUTION_S


def items_to_schedule(items: list[MissionItemInt] | tuple[MissionItemInt, ...], origin: Origin) -> Schedule:
    """Decode an item list written by :func:`schedule_to_items` (e.g. downloaded by the companion).

    Raises :class:`ItemsError` naming the item when the list does not follow the encoding.
    """
    if not items:
        raise ItemsError("the vehicle holds no mission items")
    first = items[0]
    if first.command != MavCmd.NAV_WAYPOINT or first.frame not in GLOBAL_FRAMES:
        raise ItemsError(f"item 0: expected NAV_WAYPOINT ({int(MavCmd.NAV_WAYPOINT)}) in a global frame for the "
                         f"start pose, got command {first.command} frame {first.frame}")
    start = Pose(_decode(origin, first.x, first.y, first.z, first.frame), _norm_yaw(first.param4))
    t = _round_time(first.param1)
    here = start
    hops: list[Hop] = []
    speed: float | None = None
    for item in items[1:]:
        where = f"item {item.seq}"
        if item.command == MavCmd.DO_CHANGE_SPEED:
            if not item.param2 > 0:
                raise ItemsError(f"{where}: DO_CHANGE_SPEED with speed {item.param2} m/s; expected > 0")
            speed = item.param2
            continue
        if item.command == MavCmd.NAV_DELAY:
            if not hops:
                t = _round_time(t + item.param1)
                continue
            last = hops[-1]
            hops[-1] = Hop(last.index, last.depart_s, last.arrive_s, last.origin, last.target,
                           _round_time(last.hold_s + item.param1), last.source)
            t = _round_time(t + item.param1)
            continue
        if item.command not in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND):
            raise ItemsError(f"{where}: command {item.command} is not part of a schedule "
                             "(expected NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND, NAV_DELAY or DO_CHANGE_SPEED)")
        if item.frame not in GLOBAL_FRAMES:
            raise ItemsError(f"{where}: frame {item.frame} is not global; expected {int(MavFrame.GLOBAL_INT)} "
                             f"or {int(MavFrame.GLOBAL_RELATIVE_ALT_INT)}")
        if speed is None:
            raise ItemsError(f"{where}: navigation item without a DO_CHANGE_SPEED before it; expected the hop speed")
        target = Pose(_decode(origin, item.x, item.y, item.z, item.frame), _norm_yaw(item.param4))
        duration = _round_time(math.dist(here.pos_ned_m, target.pos_ned_m) / speed)
        hold = _round_time(item.param1) if item.command == MavCmd.NAV_WAYPOINT else 0.0
        hops.append(Hop(len(hops), t, _round_time(t + duration), here, target, hold, where))
        t = _round_time(t + duration + hold)
        here, speed = target, None
    return Schedule(start=start, hops=tuple(hops))

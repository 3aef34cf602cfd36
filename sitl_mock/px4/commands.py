"""The commander's COMMAND_LONG / COMMAND_INT table: what PX4's Commander does with each
command a client sends, and which commands it takes at all.

Every handler answers COMMAND_ACK to the sender and is idempotent (MAVSDK resends a
command up to 4 times). Parameters out of range, or infinite where a number is needed,
are DENIED and change nothing; NaN keeps its MAVLink meaning ("unset"). The commander
(``sitl_mock.px4.autopilot``) owns the state these handlers change: arming, modes, the
navigator, and the queues of message requests and intervals its vehicle shell answers.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as MAV

from companion.link.wire import MODE_LAND, MODE_LOITER, MODE_MISSION, MODE_RTL, MODE_TAKEOFF, Px4Mode

if TYPE_CHECKING:
    from sitl_mock.px4.autopilot import Autopilot

SEVERITY_CRITICAL = MAV.MAV_SEVERITY_CRITICAL

FORCE_MAGIC = 21196
"""COMPONENT_ARM_DISARM param2 that skips the checks (PX4 Commander)."""

ALT_MIN_AMSL_M = -1000.0
"""Lowest altitude a command may ask for [m AMSL]: below the Dead Sea shore (-430 m)."""
ALT_MAX_AMSL_M = 10000.0
"""Highest [m AMSL]: above Everest (8849 m); no multirotor flies there."""
MSGID_MAX = (1 << 24) - 1
"""Largest MAVLink 2 message id (24 bits)."""

COMMAND_TYPES = ("COMMAND_LONG", "COMMAND_INT")

BROADCAST_TARGET_COMMANDS = frozenset({MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                                       MAV.MAV_CMD_REQUEST_PROTOCOL_VERSION})
"""Commands PX4 takes with target_system 0 and any component (mavlink_receiver.cpp
evaluate_target_ok); every other command must name the vehicle's sysid exactly and its
compid or 0."""


def command_target_ok(msg: Any, sysid: int, compid: int) -> bool:
    """True when PX4 would execute this COMMAND_LONG / COMMAND_INT (evaluate_target_ok);
    otherwise it answers MAV_RESULT_FAILED to the sender (handle_message_command_both).
    So an arm command broadcast to target_system 0 is refused."""
    if msg.command in BROADCAST_TARGET_COMMANDS:
        return msg.target_system in (0, sysid)
    return msg.target_system == sysid and msg.target_component in (0, compid)


def _finite(x: float) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def _in(x: float, lo: float, hi: float) -> bool:
    """Finite and within [lo, hi]."""
    return _finite(x) and lo <= x <= hi


def ack(msg: Any, command: int, result: int) -> Any:
    """COMMAND_ACK of ``command`` to the sender of ``msg``."""
    src = msg.get_srcSystem(), msg.get_srcComponent()
    return MAV.MAVLink_command_ack_message(command, result, 0, 0, src[0], src[1])

def on_command(ap: Autopilot, msg: Any, command: int, p: tuple, t_s: float) -> list[Any]:
    """Run COMMAND_LONG / COMMAND_INT ``command`` (params ``p``, 7 floats) on ``ap``; its replies."""
    ok, rej = MAV.MAV_RESULT_ACCEPTED, MAV.MAV_RESULT_TEMPORARILY_REJECTED
    if command == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
        if not _finite(p[0]):
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        forced = _finite(p[1]) and round(p[1]) == FORCE_MAGIC
        if round(p[0]) == 1:
            # MAVLink is an external source: PX4 runs the preflight checks even when the
            # arming is forced (Commander.cpp: arm(reason, cmd.from_external || !forced)).
            result = ok if ap.arm(t_s) else rej
        elif round(p[0]) == 0:
            result = ok if ap.disarm(t_s, forced) else rej
        else:
            result = MAV.MAV_RESULT_DENIED
        return [ack(msg, command, result)]
    if command == MAV.MAV_CMD_DO_SET_MODE:
        if not (_in(p[0], 0, 255) and _in(p[1], 0, 255)) or not int(p[0]) & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        if not (math.isnan(p[2]) or _in(p[2], 0, 255)):
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        sub = int(p[2]) if _finite(p[2]) else 0
        try:
            mode = Px4Mode.from_custom_mode((int(p[1]) << 16) | (sub << 24))
        except ValueError:
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        accepted = ap._request_mode(mode, t_s, msg.get_srcComponent())
        return [ack(msg, command, ok if accepted else rej)]
    if command == MAV.MAV_CMD_NAV_TAKEOFF:
        if not (math.isnan(p[6]) or _in(p[6], ALT_MIN_AMSL_M, ALT_MAX_AMSL_M)):
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        alt_amsl = p[6] if _finite(p[6]) else None
        if ap.mode == MODE_TAKEOFF:
            return [ack(msg, command, ok)]
        if not ap.landed and not ap.armed:
            return [ack(msg, command, rej)]
        ap.nav.set_takeoff_altitude_amsl(alt_amsl)
        return [ack(msg, command, ok if ap._request_mode(MODE_TAKEOFF, t_s) else rej)]
    if command == MAV.MAV_CMD_NAV_LAND:
        return [ack(msg, command, ok if ap._request_mode(MODE_LAND, t_s) else rej)]
    if command == MAV.MAV_CMD_DO_REPOSITION:
        return [ack(msg, command, reposition(ap, msg, p, t_s))]
    if command == MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return [ack(msg, command, ok if ap._request_mode(MODE_RTL, t_s) else rej)]
    if command == MAV.MAV_CMD_MISSION_START:
        return [ack(msg, command, mission_start(ap, p[0], t_s))]
    if command == MAV.MAV_CMD_DO_SET_MISSION_CURRENT:
        if not _in(p[0], 0, 2**31) or not ap.nav.set_current(int(p[0])):
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        return [ack(msg, command, ok)]
    if command == MAV.MAV_CMD_REQUEST_MESSAGE:
        if not _in(p[0], 0, MSGID_MAX):
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        ap.requests.append((int(p[0]), msg))
        return []  # the shell acks once it knows whether it can send the message
    if command == MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        ap.requests.append((MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION, msg))
        return []
    if command == MAV.MAV_CMD_SET_MESSAGE_INTERVAL:
        if not (_in(p[0], 0, MSGID_MAX) and _finite(p[1]) and p[1] >= -1.0):
            return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
        ap.intervals.append((int(p[0]), float(p[1]), msg))
        return []  # the shell acks once it knows whether the link can send the message
    if command == MAV.MAV_CMD_DO_FLIGHTTERMINATION:
        if _finite(p[0]) and p[0] > 0.5:
            if not ap.armed:
                return [ack(msg, command, MAV.MAV_RESULT_DENIED)]
            ap._terminate(t_s, "flight termination command")
        return [ack(msg, command, ok)]
    return [ack(msg, command, MAV.MAV_RESULT_UNSUPPORTED)]

def mission_start(ap: Autopilot, first: float, t_s: float) -> int:
    """MISSION_START (Commander.cpp): DENIED without a mission ("Mission start denied! No
    valid mission") or with param1 (first item) not finite or outside [-1, items);
    otherwise switch to AUTO.MISSION and arm, running the preflight checks;
    TEMPORARILY_REJECTED with "Switching to Mission ..." when either fails. param1 -1
    keeps the current item."""
    if not ap.nav.has_mission():
        ap._say(SEVERITY_CRITICAL, "Mission start denied! No valid mission")
        return MAV.MAV_RESULT_DENIED
    if not _in(first, -1, ap.nav.mission_count() - 1):
        return MAV.MAV_RESULT_DENIED
    if round(first) >= 0 and ap.mode != MODE_MISSION:
        ap.nav.set_current(int(round(first)))
    if ap._request_mode(MODE_MISSION, t_s, quiet=True) and ap.arm(t_s):
        return MAV.MAV_RESULT_ACCEPTED
    ap._reject_mode(MODE_MISSION, t_s)
    return MAV.MAV_RESULT_TEMPORARILY_REJECTED

def reposition(ap: Autopilot, msg: Any, p: tuple, t_s: float) -> int:
    """DO_REPOSITION (QGC "fly here", MAVSDK goto_location): fly to the point and hold
    there in AUTO.LOITER (PX4). Needs to be armed and airborne; NaN keeps a coordinate."""
    scale = 1e-7 if msg.get_type() == "COMMAND_INT" else 1.0
    bad = [not (math.isnan(v) or _in(v * k, -lim, lim)) for v, k, lim in
           ((p[4], scale, 90.0), (p[5], scale, 180.0), (p[3], 1.0, 360.0))]
    if any(bad) or not (math.isnan(p[6]) or _in(p[6], ALT_MIN_AMSL_M, ALT_MAX_AMSL_M)):
        return MAV.MAV_RESULT_DENIED
    if not ap.armed or ap.landed or ap._view is None:
        return MAV.MAV_RESULT_TEMPORARILY_REJECTED
    lat = p[4] * scale if _finite(p[4]) and p[4] != 0 else None
    lon = p[5] * scale if _finite(p[5]) and p[5] != 0 else None
    alt = p[6] if _finite(p[6]) else None
    yaw = math.radians(p[3]) if _finite(p[3]) else None
    ap.mode = MODE_LOITER
    ap.nav.reposition(lat, lon, alt, yaw, ap._view.pos_ned, t_s)
    return MAV.MAV_RESULT_ACCEPTED

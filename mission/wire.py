"""pymavlink messages <-> :mod:`mission.messages` (the only module of the protocol that knows pymavlink).

``encode(msg, mav, target_system, target_component)`` builds the pymavlink message for a
protocol message; ``decode(m)`` turns a received pymavlink message into one (None for
anything else). The legacy MISSION_REQUEST is read as MISSION_REQUEST_INT: we always
answer with MISSION_ITEM_INT, as PX4 and MAVSDK expect.
"""

from __future__ import annotations

import os
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # mission_type is a MAVLink 2 extension field

from mission.messages import (  # noqa: E402
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemInt,
    MissionMessage,
    MissionRequestInt,
    MissionRequestList,
)

MISSION_MESSAGE_TYPES = ("MISSION_COUNT", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ITEM_INT",
                         "MISSION_ACK", "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL")


def encode(msg: MissionMessage, mav: Any, target_system: int, target_component: int) -> Any:
    """The pymavlink message (from ``mav``, a pymavlink MAVLink instance) for ``msg``."""
    ts, tc = target_system, target_component
    if isinstance(msg, MissionItemInt):
        return mav.mission_item_int_encode(ts, tc, msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
                                           msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z,
                                           msg.mission_type)
    if isinstance(msg, MissionCount):
        return mav.mission_count_encode(ts, tc, msg.count, msg.mission_type)
    if isinstance(msg, MissionRequestInt):
        return mav.mission_request_int_encode(ts, tc, msg.seq, msg.mission_type)
    if isinstance(msg, MissionAck):
        return mav.mission_ack_encode(ts, tc, msg.type, msg.mission_type)
    if isinstance(msg, MissionRequestList):
        return mav.mission_request_list_encode(ts, tc, msg.mission_type)
    if isinstance(msg, MissionClearAll):
        return mav.mission_clear_all_encode(ts, tc, msg.mission_type)
    raise TypeError(f"not a mission-protocol message: {msg!r}")


def decode(m: Any) -> MissionMessage | None:
    """The protocol message a received pymavlink message carries, else None."""
    kind = m.get_type()
    mt = int(getattr(m, "mission_type", 0))
    if kind == "MISSION_ITEM_INT":
        return MissionItemInt(seq=m.seq, frame=m.frame, command=m.command, current=m.current,
                              autocontinue=m.autocontinue, param1=m.param1, param2=m.param2, param3=m.param3,
                              param4=m.param4, x=m.x, y=m.y, z=m.z, mission_type=mt)
    if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
        return MissionRequestInt(m.seq, mt)
    if kind == "MISSION_COUNT":
        return MissionCount(m.count, mt)
    if kind == "MISSION_ACK":
        return MissionAck(m.type, mt)
    if kind == "MISSION_REQUEST_LIST":
        return MissionRequestList(mt)
    if kind == "MISSION_CLEAR_ALL":
        return MissionClearAll(mt)
    return None


def addressed_to(m: Any, sysid: int, compid: int) -> bool:
    """True if ``m`` targets (sysid, compid) or broadcasts (0)."""
    ts = getattr(m, "target_system", 0)
    tc = getattr(m, "target_component", 0)
    return ts in (0, sysid) and tc in (0, compid)

"""The MAVLink mission-protocol messages as plain frozen dataclasses (no pymavlink).

The protocol state machines in :mod:`mission.protocol` consume and produce these, so
they can be driven by tests, by pymavlink (:mod:`mission.wire` converts) or by anything
else. Field names and meanings are MAVLink's (common.xml): MISSION_COUNT (44),
MISSION_REQUEST_INT (51), MISSION_ITEM_INT (73), MISSION_REQUEST_LIST (43),
MISSION_CLEAR_ALL (45), MISSION_ACK (47). Addressing (target_system/component) is the
transport's business and is not carried here.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass


class MissionType(enum.IntEnum):
    """MAV_MISSION_TYPE."""

    MISSION = 0
    FENCE = 1
    RALLY = 2


class MissionResult(enum.IntEnum):
    """MAV_MISSION_RESULT, the type field of MISSION_ACK."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class MavFrame(enum.IntEnum):
    """The MAV_FRAME values a PX4 mission uses (PX4 accepts only global frames)."""

    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6


class MavCmd(enum.IntEnum):
    """The MAV_CMD values this package writes into missions."""

    NAV_WAYPOINT = 16
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_DELAY = 93
    DO_CHANGE_SPEED = 178


def f32(value: float) -> float:
    """``value`` rounded to IEEE single precision, as MAVLink float fields carry it."""
    return struct.unpack("<f", struct.pack("<f", float(value)))[0]


@dataclass(frozen=True)
class MissionItemInt:
    """One MISSION_ITEM_INT: params and z are float32 on the wire, x/y int32 (degE7 in global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MissionType.MISSION

    def wire_equal(self, other: "MissionItemInt") -> bool:
        """Equal as they would be on the wire (floats compared at float32, NaN equals NaN)."""

        def same(a: float, b: float) -> bool:
            fa, fb = f32(a), f32(b)
            return fa == fb or (fa != fa and fb != fb)

        return (
            (self.seq, self.frame, self.command, self.current, self.autocontinue, self.x, self.y,
             self.mission_type)
            == (other.seq, other.frame, other.command, other.current, other.autocontinue, other.x,
                other.y, other.mission_type)
            and all(same(a, b) for a, b in zip(
                (self.param1, self.param2, self.param3, self.param4, self.z),
                (other.param1, other.param2, other.param3, other.param4, other.z)))
        )


@dataclass(frozen=True)
class MissionCount:
    count: int
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True)
class MissionRequestInt:
    seq: int
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True)
class MissionRequestList:
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True)
class MissionClearAll:
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True)
class MissionAck:
    type: int
    mission_type: int = MissionType.MISSION


MissionMessage = (
    MissionItemInt | MissionCount | MissionRequestInt | MissionRequestList | MissionClearAll | MissionAck
)
"""Any message the mission protocol exchanges."""


def items_wire_equal(a: list[MissionItemInt] | tuple[MissionItemInt, ...],
                     b: list[MissionItemInt] | tuple[MissionItemInt, ...]) -> bool:
    """Two item lists identical on the wire (same length, each item :meth:`wire_equal`)."""
    return len(a) == len(b) and all(x.wire_equal(y) for x, y in zip(a, b))

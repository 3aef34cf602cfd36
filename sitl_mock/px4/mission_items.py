"""Mission items as PX4 takes and keeps them: the item record, frames, acceptance. No I/O.

:class:`MissionItem` mirrors MISSION_ITEM_INT (x, y in degE7 for global frames).
:func:`check_item` is PX4's acceptance of an uploaded item (``parse_mavlink_mission_item``
in PX4's ``src/modules/mavlink/mavlink_mission.cpp``): the frames and commands it knows
and the MISSION_ACK result it answers otherwise. :func:`stored_like_px4` is what PX4
hands back on download after storing an item (``format_mavlink_mission_item``).
Used by :mod:`sitl_mock.px4.mission_server`, which re-exports these names.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2


class MissionType(enum.IntEnum):
    """MAV_MISSION_TYPE."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


class MissionResult(enum.IntEnum):
    """MAV_MISSION_RESULT (MISSION_ACK.type)."""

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


# MAV_FRAME values PX4 takes in missions (parse_mavlink_mission_item).
FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT = 0, 2, 3
FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT = 5, 6
_FLOAT_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT})
_INT_FRAMES = frozenset({FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT})
GLOBAL_FRAMES = _FLOAT_FRAMES | _INT_FRAMES
_TO_INT_FRAME = {FRAME_GLOBAL: FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT: FRAME_GLOBAL_RELATIVE_ALT_INT}
_TO_FLOAT_FRAME = {v: k for k, v in _TO_INT_FRAME.items()}

# MAV_CMD ids PX4 accepts with a global frame (parse_mavlink_mission_item, position branch).
_FENCE_CMDS = frozenset({5000, 5001, 5002, 5003, 5004})  # NAV_FENCE_RETURN_POINT .. CIRCLE_EXCLUSION
_RALLY_CMDS = frozenset({5100})                          # NAV_RALLY_POINT
_ROI_CMDS = frozenset({80, 201})                         # NAV_ROI, DO_SET_ROI
_POSITION_CMDS = frozenset({
    16, 17, 19, 21, 22, 31,   # NAV_WAYPOINT, LOITER_UNLIM, LOITER_TIME, LAND, TAKEOFF, LOITER_TO_ALT
    84, 85, 195, 4501,        # NAV_VTOL_TAKEOFF, NAV_VTOL_LAND, DO_SET_ROI_LOCATION, CONDITION_GATE
    *_ROI_CMDS, *_FENCE_CMDS, *_RALLY_CMDS,
})
# MAV_CMD ids PX4 accepts with MAV_FRAME_MISSION (no coordinates; same function, mission branch).
_MISSION_FRAME_CMDS = frozenset({
    20, 93, 112, 114, 177,            # NAV_RETURN_TO_LAUNCH, NAV_DELAY, CONDITION_DELAY/DISTANCE, DO_JUMP
    178, 179, 187, 189, 196, 197,     # DO_CHANGE_SPEED, SET_HOME, SET_ACTUATOR, LAND_START, ROI_WPNEXT_OFFSET, ROI_NONE
    200, 203, 204, 205, 206, 211,     # CONTROL_VIDEO, DIGICAM_CONTROL, MOUNT_CONFIGURE/CONTROL, CAM_TRIGG_DIST, GRIPPER
    212, 214, 260, 400, 530, 532,     # AUTOTUNE_ENABLE, CAM_TRIGG_INTERVAL, OBLIQUE_SURVEY, ARM_DISARM, CAMERA mode/focus
    534, 1000, 1001, 2000, 2001,      # SET_CAMERA_SOURCE, GIMBAL_MANAGER_PITCHYAW/CONFIGURE, IMAGE_START/STOP_CAPTURE
    2003, 2500, 2501, 3000, 42600,    # DO_TRIGGER_CONTROL, VIDEO_START/STOP_CAPTURE, DO_VTOL_TRANSITION, DO_WINCH
    *_ROI_CMDS,
})
_ROI_NONE, _ROI_WPNEXT, _ROI_WPINDEX, _ROI_LOCATION = 0, 1, 2, 3  # MAV_ROI


@dataclass(frozen=True)
class MissionItem:
    """One stored item, exactly the fields of MISSION_ITEM_INT (x, y in degE7 for global frames)."""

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

    @property
    def lat_deg(self) -> float:
        """Latitude in degrees (global frames)."""
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        """Longitude in degrees (global frames)."""
        return self.y * 1e-7

    @classmethod
    def from_message(cls, msg: Any) -> "MissionItem":
        """From a decoded MISSION_ITEM_INT, or a legacy MISSION_ITEM (degrees -> degE7)."""
        if msg.get_type() == "MISSION_ITEM":
            scale = 1e7 if msg.frame in _FLOAT_FRAMES else 1.0
            x, y = _to_int32(msg.x * scale), _to_int32(msg.y * scale)
        else:
            x, y = int(msg.x), int(msg.y)
        return cls(int(msg.seq), int(msg.frame), int(msg.command), int(msg.current),
                   int(msg.autocontinue), float(msg.param1), float(msg.param2),
                   float(msg.param3), float(msg.param4), x, y, float(msg.z),
                   int(getattr(msg, "mission_type", 0)))

    def to_message(self, target_system: int, target_component: int, current: int,
                   legacy: bool = False) -> Any:
        """MISSION_ITEM_INT (or legacy MISSION_ITEM) for sending to a GCS.

        The global frame follows the message kind as in PX4's format_mavlink_mission_item:
        *_INT frames in MISSION_ITEM_INT, float frames in MISSION_ITEM.
        """
        frame = (_TO_FLOAT_FRAME if legacy else _TO_INT_FRAME).get(self.frame, self.frame)
        fields = (self.seq, frame, self.command, current, self.autocontinue,
                  self.param1, self.param2, self.param3, self.param4)
        if legacy:
            scale = 1e-7 if self.frame in GLOBAL_FRAMES else 1.0
            return mavlink2.MAVLink_mission_item_message(
                target_system, target_component, *fields, self.x * scale, self.y * scale,
                self.z, self.mission_type)
        return mavlink2.MAVLink_mission_item_int_message(
            target_system, target_component, *fields, self.x, self.y, self.z, self.mission_type)


def _px4_yaw_deg(yaw_deg: float) -> float:
    """math::degrees(wrap_2pi(math::radians(yaw))) in float32, as PX4 stores a mission yaw."""
    if not math.isfinite(yaw_deg):
        return yaw_deg
    f32 = np.float32
    rad = f32(yaw_deg) * f32(math.pi / 180.0)
    two_pi = f32(2.0 * math.pi)
    if not f32(0.0) <= rad < two_pi:
        rad = rad - two_pi * f32(math.floor(float(rad / two_pi)))
    return float(rad * f32(180.0 / math.pi))


def stored_like_px4(item: MissionItem) -> MissionItem:
    """``item`` after a round trip through PX4's mission storage (position items only).

    format_mavlink_mission_item zeroes the params PX4 does not keep: NAV_WAYPOINT keeps
    hold time, acceptance radius and yaw; TAKEOFF / VTOL items only yaw; LAND precision
    mode and yaw; LOITER_TIME / LOITER_TO_ALT turn their flags into 0/1; fence items
    keep the vertex count or radius. Items in MAV_FRAME_MISSION come back unchanged.
    """
    if item.frame not in GLOBAL_FRAMES:
        return item
    p1, p2, p3, p4, c = item.param1, item.param2, item.param3, item.param4, item.command
    yaw = _px4_yaw_deg(p4)
    params = {16: (p1, p2, 0.0, yaw), 17: (0.0, 0.0, p3, yaw),
              19: (p1, float(p2 > 0), p3, float(p4 > 0)), 21: (0.0, p2, 0.0, yaw),
              22: (0.0, 0.0, 0.0, yaw), 84: (0.0, 0.0, 0.0, yaw), 85: (0.0, 0.0, 0.0, yaw),
              31: (float(p1 > 0), p2, 0.0, float(p4 > 0)),
              5001: (float(int(p1 + 0.5)), 0.0, 0.0, 0.0), 5002: (float(int(p1 + 0.5)), 0.0, 0.0, 0.0),
              5003: (p1, 0.0, 0.0, 0.0), 5004: (p1, 0.0, 0.0, 0.0)}.get(c, (0.0, 0.0, 0.0, 0.0))
    return replace(item, frame=_TO_INT_FRAME.get(item.frame, item.frame),
                   param1=params[0], param2=params[1], param3=params[2], param4=params[3])


def _to_int32(value: float) -> int:
    if not math.isfinite(value):
        return 0
    return max(-(2**31), min(2**31 - 1, int(round(value))))


def check_item(item: MissionItem, mission_type: int, legacy: bool = False) -> MissionResult:
    """PX4's acceptance of one uploaded item: ACCEPTED or the error result to ACK."""
    int_frames_ok = not legacy
    if item.frame in _FLOAT_FRAMES or (int_frames_ok and item.frame in _INT_FRAMES):
        if item.command not in _POSITION_CMDS:
            return MissionResult.UNSUPPORTED
        if item.command in _ROI_CMDS and int(item.param1) not in (_ROI_NONE, _ROI_LOCATION):
            return MissionResult.INVALID_PARAM1
    elif item.frame == FRAME_MISSION:
        if item.command not in _MISSION_FRAME_CMDS:
            return MissionResult.UNSUPPORTED
        if item.command in _ROI_CMDS and int(item.param1) not in (_ROI_NONE, _ROI_WPNEXT, _ROI_WPINDEX):
            return MissionResult.INVALID_PARAM1
    else:
        return MissionResult.UNSUPPORTED_FRAME
    if mission_type == MissionType.MISSION and item.command in (_FENCE_CMDS | _RALLY_CMDS):
        return MissionResult.ERROR
    if mission_type == MissionType.FENCE:
        if item.command not in _FENCE_CMDS:
            return MissionResult.UNSUPPORTED
        if item.command in (5001, 5002) and int(item.param1 + 0.5) < 3:  # polygon vertex count
            return MissionResult.ERROR
    if mission_type == MissionType.RALLY and item.command not in _RALLY_CMDS:
        return MissionResult.UNSUPPORTED
    return MissionResult.ACCEPTED

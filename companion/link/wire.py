"""MAVLink wire conventions as PX4 uses them: modes, masks, component ids, ports.

Shared by the companion and the mock vehicle (DESIGN §1 allows the mock to import
wire-level conventions, never the companion's math). Sources: PX4_NOTES.md, PX4's
``px4_custom_mode.h`` and MAVLink's common.xml.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

# Component ids (MAV_COMPONENT).
COMPID_AUTOPILOT = 1
COMPID_MISSIONPLANNER = 190
COMPID_ONBOARD_COMPUTER = 191
SYSID_GCS = 255

# PX4 SITL multi-vehicle port conventions (instance i = sysid - 1).
API_PORT_BASE = 14540          # vehicle's API/offboard link sends here (+i)
API_LOCAL_PORT_BASE = 14580    # the vehicle's own end of that link (+i)
GCS_PORT = 14550               # every vehicle's GCS link sends here
GCS_LOCAL_PORT_BASE = 18570    # the vehicle's own end of the GCS link (+i)

# MAV_MODE_FLAG bits used in HEARTBEAT.base_mode.
MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MODE_FLAG_SAFETY_ARMED = 128


class Px4MainMode(enum.IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4AutoSubMode(enum.IntEnum):
    NONE = 0
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


@dataclass(frozen=True)
class Px4Mode:
    """A PX4 flight mode as (main, sub); ``custom_mode`` is its HEARTBEAT encoding."""

    main: Px4MainMode
    sub: Px4AutoSubMode = Px4AutoSubMode.NONE

    @property
    def custom_mode(self) -> int:
        return (int(self.main) << 16) | (int(self.sub) << 24)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> "Px4Mode":
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        try:
            main_mode = Px4MainMode(main)
        except ValueError as exc:
            raise ValueError(f"unknown PX4 main mode {main} in custom_mode {custom_mode}") from exc
        if main_mode is not Px4MainMode.AUTO:
            sub = 0
        try:
            sub_mode = Px4AutoSubMode(sub)
        except ValueError as exc:
            raise ValueError(f"unknown PX4 auto sub mode {sub} in custom_mode {custom_mode}") from exc
        return cls(main_mode, sub_mode)

    @property
    def name(self) -> str:
        if self.main is Px4MainMode.AUTO:
            return f"AUTO.{self.sub.name}"
        return self.main.name


MODE_OFFBOARD = Px4Mode(Px4MainMode.OFFBOARD)
MODE_POSCTL = Px4Mode(Px4MainMode.POSCTL)
MODE_ALTCTL = Px4Mode(Px4MainMode.ALTCTL)
MODE_STABILIZED = Px4Mode(Px4MainMode.STABILIZED)
MODE_MANUAL = Px4Mode(Px4MainMode.MANUAL)
MODE_TAKEOFF = Px4Mode(Px4MainMode.AUTO, Px4AutoSubMode.TAKEOFF)
MODE_LOITER = Px4Mode(Px4MainMode.AUTO, Px4AutoSubMode.LOITER)
MODE_MISSION = Px4Mode(Px4MainMode.AUTO, Px4AutoSubMode.MISSION)
MODE_RTL = Px4Mode(Px4MainMode.AUTO, Px4AutoSubMode.RTL)
MODE_LAND = Px4Mode(Px4MainMode.AUTO, Px4AutoSubMode.LAND)


class AttitudeTargetTypeMask(enum.IntFlag):
    """SET_ATTITUDE_TARGET.type_mask bits (ATTITUDE_TARGET_TYPEMASK)."""

    BODY_ROLL_RATE_IGNORE = 1
    BODY_PITCH_RATE_IGNORE = 2
    BODY_YAW_RATE_IGNORE = 4
    THRUST_BODY_SET = 32
    THROTTLE_IGNORE = 64
    ATTITUDE_IGNORE = 128


ATTITUDE_AND_THRUST = (
    AttitudeTargetTypeMask.BODY_ROLL_RATE_IGNORE
    | AttitudeTargetTypeMask.BODY_PITCH_RATE_IGNORE
    | AttitudeTargetTypeMask.BODY_YAW_RATE_IGNORE
)
"""type_mask 7: attitude quaternion + collective thrust, body rates ignored."""


class OffboardLossAction(enum.IntEnum):
    """COM_OBL_RC_ACT values (PX4 parameter reference)."""

    POSITION = 0
    ALTITUDE = 1
    MANUAL = 2
    RETURN = 3
    LAND = 4
    HOLD = 5
    TERMINATE = 6
    DISARM = 7

"""Offboard setpoints of one vehicle as PX4 takes them, and the setpoint stream's timing.

Pure (no I/O, no clock): decoded SET_ATTITUDE_TARGET / SET_POSITION_TARGET_LOCAL_NED and
the sim time go in; the stream's age and the setpoint to fly come out.

PX4 rules (PX4_NOTES "Offboard", "SET_ATTITUDE_TARGET"):
- accepted only when target_system/component are the vehicle's or 0;
- SET_ATTITUDE_TARGET: attitude + thrust (type_mask 7) or body rates + thrust (128);
  an attitude without thrust (THROTTLE_IGNORE) or thrust_body (absent from pymavlink's
  common dialect) is not proof of life (PX4 PR 27627) and is ignored; thrust is clipped
  to [0, 1]; a non-finite or non-unit quaternion is ignored;
- SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED: position and/or velocity (+ yaw);
- the stream restarts after a gap > STREAM_MAX_GAP_S (slower than 2 Hz); it is a valid
  offboard signal once it has lasted more than STREAM_MIN_AGE_S.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

from companion.link.wire import AttitudeTargetTypeMask
from sitl_mock.link import MAV

STREAM_MAX_GAP_S = 0.5
"""A setpoint stream slower than 2 Hz (gap > 0.5 s) restarts (PX4_NOTES: >= 2 Hz)."""
STREAM_MIN_AGE_S = 1.0
"""Offboard accepted only after setpoints streamed for more than this (PX4_NOTES)."""
ON_GROUND_MARGIN_M = 0.3
"""A position target less than this above a landed vehicle keeps it on the ground."""

# SET_POSITION_TARGET_LOCAL_NED.type_mask bits (POSITION_TARGET_TYPEMASK, common.xml)
_POS_IGNORE = 0x007
_VEL_IGNORE = 0x038
_YAW_IGNORE = 0x400


class ControlKind(enum.IntEnum):
    """What the flight controller tracks this tick."""

    OFF = 0        # disarmed: motors stopped
    IDLE = 1       # armed on the ground: motors at idle
    ATTITUDE = 2   # attitude quaternion + collective thrust
    RATES = 3      # body rates + collective thrust
    POSITION = 4   # position (+ velocity feed-forward) + yaw


@dataclass(frozen=True)
class ControlCommand:
    """Setpoint for the vectorized flight controller (NED / FRD, SI)."""

    kind: ControlKind
    q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rates_frd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thrust_norm: float = 0.0
    pos_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    pos_weight: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Per axis: 1 tracks pos_ned, 0 flies vel_ned only (velocity setpoints)."""


class OffboardInput:
    """The latest offboard setpoint of vehicle (sysid, compid) and its stream timing."""

    def __init__(self, sysid: int, compid: int = 1) -> None:
        self.sysid = sysid
        self.compid = compid
        self.first_s: float | None = None
        self.last_s: float | None = None
        self.kind = ControlKind.ATTITUDE
        self.q_wxyz = (1.0, 0.0, 0.0, 0.0)
        self.rates_frd = (0.0, 0.0, 0.0)
        self.thrust_norm = 0.0
        self.pos_ned = (0.0, 0.0, 0.0)
        self.vel_ned = (0.0, 0.0, 0.0)
        self.pos_weight = (1.0, 1.0, 1.0)
        self.yaw_rad = 0.0

    def signal(self, t_s: float) -> bool:
        """True when the stream would let PX4 enter (or arm in) offboard now."""
        if self.last_s is None or self.first_s is None:
            return False
        return (t_s - self.last_s) <= STREAM_MAX_GAP_S and (t_s - self.first_s) > STREAM_MIN_AGE_S

    def _for_us(self, msg: Any) -> bool:
        return msg.target_system in (0, self.sysid) and msg.target_component in (0, self.compid)

    def _alive(self, t_s: float) -> None:
        if self.last_s is None or t_s - self.last_s > STREAM_MAX_GAP_S:
            self.first_s = t_s
        self.last_s = t_s

    def on_attitude_target(self, msg: Any, t_s: float) -> bool:
        """SET_ATTITUDE_TARGET; True when taken (and counted as proof of life)."""
        if not self._for_us(msg):
            return False
        mask = AttitudeTargetTypeMask(msg.type_mask & 0xFF)
        if mask & AttitudeTargetTypeMask.THROTTLE_IGNORE or mask & AttitudeTargetTypeMask.THRUST_BODY_SET:
            return False
        rates_ignored = (mask & 7) == 7
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        if not (math.isfinite(msg.thrust) and all(math.isfinite(r) for r in rates)):
            return False
        if mask & AttitudeTargetTypeMask.ATTITUDE_IGNORE:
            if rates_ignored:
                return False
            kind = ControlKind.RATES
        else:
            q = tuple(float(v) for v in msg.q)
            norm = math.sqrt(sum(v * v for v in q))
            if not all(math.isfinite(v) for v in q) or not 0.5 < norm < 1.5:
                return False
            self.q_wxyz = tuple(v / norm for v in q)  # type: ignore[assignment]
            kind = ControlKind.ATTITUDE
        self.rates_frd = (0.0, 0.0, 0.0) if rates_ignored else tuple(float(r) for r in rates)  # type: ignore[assignment]
        self.thrust_norm = min(1.0, max(0.0, float(msg.thrust)))
        self.kind = kind
        self._alive(t_s)
        return True

    def on_position_target(self, msg: Any, t_s: float, current_yaw_rad: float) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED; True when taken (and counted as proof of life)."""
        if not self._for_us(msg) or msg.coordinate_frame != MAV.MAV_FRAME_LOCAL_NED:
            return False
        mask = int(msg.type_mask)
        pos_ignored = (mask & _POS_IGNORE) == _POS_IGNORE
        vel_ignored = (mask & _VEL_IGNORE) == _VEL_IGNORE
        if pos_ignored and vel_ignored:
            return False
        pos = (msg.x, msg.y, msg.z)
        vel = (msg.vx, msg.vy, msg.vz)
        if (not pos_ignored and not all(math.isfinite(v) for v in pos)) or \
                (not vel_ignored and not all(math.isfinite(v) for v in vel)):
            return False
        use_yaw = not mask & _YAW_IGNORE and math.isfinite(msg.yaw)
        self.kind = ControlKind.POSITION
        self.pos_ned = tuple(0.0 if pos_ignored else float(v) for v in pos)  # type: ignore[assignment]
        self.vel_ned = tuple(0.0 if vel_ignored else float(v) for v in vel)  # type: ignore[assignment]
        self.pos_weight = (0.0, 0.0, 0.0) if pos_ignored else (1.0, 1.0, 1.0)
        self.yaw_rad = float(msg.yaw) if use_yaw else current_yaw_rad
        self._alive(t_s)
        return True

    def command(self, landed: bool, z_ned_m: float) -> ControlCommand:
        """The setpoint to fly in OFFBOARD (a position target on the ground keeps a landed
        vehicle at idle instead of pressing it into the ground)."""
        if self.kind is ControlKind.POSITION:
            if landed and self.pos_weight[2] and self.pos_ned[2] > z_ned_m - ON_GROUND_MARGIN_M:
                return ControlCommand(ControlKind.IDLE)
            return ControlCommand(ControlKind.POSITION, pos_ned=self.pos_ned, vel_ned=self.vel_ned,
                                  yaw_rad=self.yaw_rad, pos_weight=self.pos_weight)
        return ControlCommand(self.kind, q_wxyz=self.q_wxyz, rates_frd=self.rates_frd,
                              thrust_norm=self.thrust_norm)

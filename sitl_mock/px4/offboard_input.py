"""Offboard setpoints of one vehicle as PX4 takes them, and the setpoint stream's timing.

Pure (no I/O, no clock): decoded SET_ATTITUDE_TARGET / SET_POSITION_TARGET_LOCAL_NED and
the sim time go in; the stream's age and the setpoint to fly come out.

PX4 rules (PX4_NOTES "Offboard", "SET_ATTITUDE_TARGET"):
- accepted only when target_system/component are the vehicle's or 0;
- SET_ATTITUDE_TARGET: attitude + thrust (type_mask 7) or body rates + thrust (128);
  an attitude without thrust (THROTTLE_IGNORE) or thrust_body (absent from pymavlink's
  common dialect) is not proof of life (PX4 PR 27627) and is ignored; thrust is clipped
  to [0, 1]; a non-finite or non-unit quaternion is ignored;
- SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (position, velocity per axis) and
  MAV_FRAME_BODY_NED (velocity in body axes), SET_POSITION_TARGET_GLOBAL_INT in the
  global frames, with yaw or yaw rate; what PX4 refuses is refused with its STATUSTEXT
  (other frames, the force flag, nothing set), and so is an acceleration-only target,
  which PX4 flies and the mock cannot;
- the offboard signal is present while the last setpoint taken is at most COM_OF_LOSS_T
  old (PX4 commander, HealthAndArmingChecks/checks/offboardCheck.cpp: ``data_is_recent``
  on the offboard_control_mode timestamp): one fresh setpoint is enough, there is no
  hysteresis on gaining the signal, only the timeout on losing it.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

from pymavlink.dialects.v20 import common as MAV

from companion.link.wire import AttitudeTargetTypeMask
from sitl_mock.base.rotation import yaw_of
from sitl_mock.fcu.setpoint import ControlCommand, ControlKind

ON_GROUND_MARGIN_M = 0.3
"""A position target less than this above a landed vehicle keeps it on the ground."""

# SET_POSITION_TARGET_*.type_mask bits (POSITION_TARGET_TYPEMASK, common.xml)
_POS_BITS = (0x001, 0x002, 0x004)
_VEL_BITS = (0x008, 0x010, 0x020)
_ACC_BITS = (0x040, 0x080, 0x100)
_POS_IGNORE = 0x007
_FORCE_SET = 0x200
_YAW_IGNORE = 0x400
_YAW_RATE_IGNORE = 0x800


def _axes(values: Sequence[float], mask: int, bits: Sequence[int]) -> tuple[float | None, ...]:
    """Each axis' value, or None where the mask ignores it or it is not finite."""
    return tuple(None if mask & bit or not math.isfinite(v) else float(v) for v, bit in zip(values, bits))


def _rotate_axes(q_wxyz: Sequence[float], values: Sequence[float], mask: int,
                 bits: Sequence[int]) -> tuple[float | None, ...]:
    """A body-axes vector rotated into NED by the attitude ``q_wxyz`` (PX4 BODY_NED: the
    ignored or non-finite axes count as 0); all None when every axis is ignored."""
    axes = _axes(values, mask, bits)
    if all(v is None for v in axes):
        return (None, None, None)
    x, y, z = (0.0 if v is None else v for v in axes)
    w, qx, qy, qz = (float(v) for v in q_wxyz)
    # v_ned = q v q*, expanded (Hamilton, body -> NED)
    tx, ty, tz = 2.0 * (qy * z - qz * y), 2.0 * (qz * x - qx * z), 2.0 * (qx * y - qy * x)
    return (x + w * tx + qy * tz - qz * ty, y + w * ty + qz * tx - qx * tz, z + w * tz + qx * ty - qy * tx)


_THROTTLE_OR_THRUST_BODY = int(AttitudeTargetTypeMask.THROTTLE_IGNORE | AttitudeTargetTypeMask.THRUST_BODY_SET)
_ATTITUDE_IGNORE = int(AttitudeTargetTypeMask.ATTITUDE_IGNORE)


class OffboardInput:
    """The latest offboard setpoint of vehicle (sysid, compid) and its stream timing."""

    def __init__(self, sysid: int, compid: int = 1,
                 origin_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """``origin_ned_m``: the vehicle's estimator origin in the frame it flies in [m]; a
        LOCAL_NED position target is about it (PX4's local frame)."""
        self.sysid = sysid
        self.compid = compid
        self.origin_ned_m = origin_ned_m
        self.last_s: float | None = None
        """Sim time of the last setpoint taken [s], None before the first."""
        self.kind = ControlKind.ATTITUDE
        self.q_wxyz = (1.0, 0.0, 0.0, 0.0)
        self.rates_frd = (0.0, 0.0, 0.0)
        self.thrust_norm = 0.0
        self.pos_ned = (0.0, 0.0, 0.0)
        self.vel_ned = (0.0, 0.0, 0.0)
        self.pos_weight = (1.0, 1.0, 1.0)
        self.yaw_rad = 0.0
        self.yaw_rate_rad_s = 0.0
        self._yaw_at_s = 0.0

    def signal(self, t_s: float, loss_timeout_s: float) -> bool:
        """True when a setpoint was taken within ``loss_timeout_s`` (COM_OF_LOSS_T) of
        ``t_s``: PX4 then lets the vehicle enter, arm in or stay in offboard."""
        if self.last_s is None:
            return False
        return t_s - self.last_s <= loss_timeout_s

    def _for_us(self, msg: Any) -> bool:
        return msg.target_system in (0, self.sysid) and msg.target_component in (0, self.compid)

    def _alive(self, t_s: float) -> None:
        self.last_s = t_s

    def on_attitude_target(self, msg: Any, t_s: float) -> bool:
        """SET_ATTITUDE_TARGET; True when taken (and counted as proof of life).

        Written out field by field (no generators): every vehicle's companion sends one
        each tick."""
        if not self._for_us(msg):
            return False
        mask = msg.type_mask & 0xFF  # plain int tests
        if mask & _THROTTLE_OR_THRUST_BODY:
            return False
        rates_ignored = (mask & 7) == 7
        isfinite = math.isfinite
        roll, pitch, yaw, thrust = (float(msg.body_roll_rate), float(msg.body_pitch_rate),
                                    float(msg.body_yaw_rate), float(msg.thrust))
        if not (isfinite(thrust) and isfinite(roll) and isfinite(pitch) and isfinite(yaw)):
            return False
        if mask & _ATTITUDE_IGNORE:
            if rates_ignored:
                return False
            kind = ControlKind.RATES
        else:
            q = msg.q
            if len(q) != 4:
                return False
            w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if not (isfinite(norm) and 0.5 < norm < 1.5):  # a NaN or inf component makes norm so
                return False
            self.q_wxyz = (w / norm, x / norm, y / norm, z / norm)
            kind = ControlKind.ATTITUDE
        self.rates_frd = (0.0, 0.0, 0.0) if rates_ignored else (roll, pitch, yaw)
        self.thrust_norm = min(1.0, max(0.0, thrust))
        self.kind = kind
        self._alive(t_s)
        return True

    def on_position_target(self, msg: Any, t_s: float, q_wxyz: Sequence[float]) -> str | None:
        """SET_POSITION_TARGET_LOCAL_NED as PX4's mavlink_receiver takes it; returns None when
        taken (and counted as proof of life), else PX4's STATUSTEXT saying why it was not.

        MAV_FRAME_LOCAL_NED: position, velocity per axis. MAV_FRAME_BODY_NED: velocity (and
        acceleration) in body axes, rotated by the vehicle's attitude ``q_wxyz`` into NED;
        position is not used. Any other frame is refused ("... coordinate frame N
        unsupported"). A field set to NaN counts as ignored (PX4 tests each with
        PX4_ISFINITE)."""
        if not self._for_us(msg):
            return None
        frame = int(msg.coordinate_frame)
        mask = int(msg.type_mask)
        if frame == MAV.MAV_FRAME_LOCAL_NED:
            pos = tuple(None if v is None else v + o for v, o in
                        zip(_axes((msg.x, msg.y, msg.z), mask, _POS_BITS), self.origin_ned_m))
            vel = _axes((msg.vx, msg.vy, msg.vz), mask, _VEL_BITS)
            acc = _axes((msg.afx, msg.afy, msg.afz), mask, _ACC_BITS)
        elif frame == MAV.MAV_FRAME_BODY_NED:
            pos = (None, None, None)
            vel = _rotate_axes(q_wxyz, (msg.vx, msg.vy, msg.vz), mask, _VEL_BITS)
            acc = _rotate_axes(q_wxyz, (msg.afx, msg.afy, msg.afz), mask, _ACC_BITS)
        else:
            return f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {frame} unsupported"
        return self._take_position_target("SET_POSITION_TARGET_LOCAL_NED", msg, mask, pos, vel, acc,
                                          t_s, q_wxyz)

    def on_position_target_global(self, msg: Any, t_s: float, q_wxyz: Sequence[float],
                                  to_ned: Callable[[float, float, float], tuple[float, float, float]],
                                  home_alt_amsl_m: float) -> str | None:
        """SET_POSITION_TARGET_GLOBAL_INT as PX4 takes it (mavlink_receiver.cpp): a position
        needs all three of x, y, z; lat/lon [degE7] and alt go through ``to_ned`` (geodetic
        AMSL -> the vehicle's local NED) in MAV_FRAME_GLOBAL_INT (alt AMSL) and
        GLOBAL_RELATIVE_ALT_INT (alt above home); velocity is NED. Other frames are refused
        ("... invalid coordinate frame N"); the mock has no terrain estimate, so
        GLOBAL_TERRAIN_ALT_INT is refused too, where PX4 would drop it without a word."""
        if not self._for_us(msg):
            return None
        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        pos: tuple[float | None, float | None, float | None] = (None, None, None)
        if not mask & _POS_IGNORE:
            if frame == MAV.MAV_FRAME_GLOBAL_INT:
                alt_amsl = float(msg.alt)
            elif frame == MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
                alt_amsl = home_alt_amsl_m + float(msg.alt)
            else:
                return f"SET_POSITION_TARGET_GLOBAL_INT invalid coordinate frame {frame}"
            lat, lon = msg.lat_int / 1e7, msg.lon_int / 1e7
            if not (math.isfinite(alt_amsl) and abs(lat) <= 90.0 and abs(lon) <= 180.0):
                return "SET_POSITION_TARGET_GLOBAL_INT invalid"
            pos = to_ned(lat, lon, alt_amsl)
        vel = _axes((msg.vx, msg.vy, msg.vz), mask, _VEL_BITS)
        acc = _axes((msg.afx, msg.afy, msg.afz), mask, _ACC_BITS)
        return self._take_position_target("SET_POSITION_TARGET_GLOBAL_INT", msg, mask, pos, vel, acc,
                                          t_s, q_wxyz)

    def _take_position_target(self, name: str, msg: Any, mask: int, pos: tuple, vel: tuple,
                              acc: tuple, t_s: float, q_wxyz: Sequence[float]) -> str | None:
        has_pos = any(v is not None for v in pos)
        has_vel = any(v is not None for v in vel)
        has_acc = any(v is not None for v in acc)
        if has_acc and mask & _FORCE_SET:
            return f"{name} force not supported"
        if not (has_pos or has_vel or has_acc):
            return f"{name} invalid"
        if not (has_pos or has_vel):
            # PX4 flies an acceleration-only target through its acceleration controller; the
            # mock's position loop has no acceleration input, so it says so and flies nothing.
            return f"{name} acceleration-only target not supported by sitl-mock"
        self.kind = ControlKind.POSITION
        self.pos_ned = tuple(0.0 if v is None else float(v) for v in pos)  # type: ignore[assignment]
        self.vel_ned = tuple(0.0 if v is None else float(v) for v in vel)  # type: ignore[assignment]
        self.pos_weight = tuple(0.0 if v is None else 1.0 for v in pos)  # type: ignore[assignment]
        current_yaw = yaw_of(q_wxyz)
        use_yaw = not mask & _YAW_IGNORE and math.isfinite(msg.yaw)
        self.yaw_rad = float(msg.yaw) if use_yaw else current_yaw
        use_rate = not use_yaw and not mask & _YAW_RATE_IGNORE and math.isfinite(msg.yaw_rate)
        self.yaw_rate_rad_s = float(msg.yaw_rate) if use_rate else 0.0
        self._yaw_at_s = t_s
        self._alive(t_s)
        return None

    def command(self, landed: bool, z_ned_m: float, t_s: float = 0.0) -> ControlCommand:
        """The setpoint to fly in OFFBOARD at ``t_s`` (a position target on the ground keeps
        a landed vehicle at idle instead of pressing it into the ground; a yaw rate turns
        the heading from the one held when the setpoint came)."""
        if self.kind is ControlKind.POSITION:
            if landed and self.pos_weight[2] and self.pos_ned[2] > z_ned_m - ON_GROUND_MARGIN_M:
                return ControlCommand(ControlKind.IDLE)
            yaw = self.yaw_rad + self.yaw_rate_rad_s * max(0.0, t_s - self._yaw_at_s)
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            return ControlCommand(ControlKind.POSITION, pos_ned=self.pos_ned, vel_ned=self.vel_ned,
                                  yaw_rad=yaw, pos_weight=self.pos_weight)
        return ControlCommand(self.kind, q_wxyz=self.q_wxyz, rates_frd=self.rates_frd,
                              thrust_norm=self.thrust_norm)

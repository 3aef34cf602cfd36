"""PX4-like commander for one vehicle: arming, modes, commands, offboard, failsafe.

A pure state machine (h11 style): decoded pymavlink messages and the sim time go in,
reply messages and a :class:`ControlCommand` for the flight controller come out. No
I/O, no wall clock: tests drive it with a fake clock.

Behaviour follows PX4 (PX4_NOTES.md, PX4 Commander):
- COMMAND_LONG / COMMAND_INT answered with COMMAND_ACK from compid 1 to the sender;
  every handler is idempotent (MAVSDK resends each command up to 4 times); NaN
  params mean "unset" and are never int()-cast blindly.
- Arming: refused with TEMPORARILY_REJECTED (PX4's result for a denied arming
  transition) unless landed, upright, not terminated, and the mode is armable
  (OFFBOARD needs a live setpoint stream, AUTO.MISSION a mission). param2 = 21196
  forces arming and disarming, as PX4.
- Offboard: accepted only after setpoints streamed for > 1 s at >= 2 Hz; attitude
  setpoints without thrust are not proof of life (PX4 PR 27627). SET_ATTITUDE_TARGET
  (attitude or body rates + thrust) and SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED
  position and/or velocity, yaw) are flown. In OFFBOARD, no
  setpoint for COM_OF_LOSS_T s triggers COM_OBL_RC_ACT at once (PX4's mode fallback has
  no COM_FAIL_ACT_T hold). The mock has no RC, so the stick modes 0 Position,
  1 Altitude, 2 Stabilized become the manual-control-loss action NAV_RCL_ACT (default
  Return), as PX4 does without manual control; 6 Terminate cuts the motors for good.
- Landed detection with hysteresis; auto-disarm COM_DISARM_LAND s after landing and
  COM_DISARM_PRFLT s after arming without takeoff.
- AUTO modes are flown by :class:`sitl_mock.navigator.Navigator`.
- Parameters out of their range, or infinite where a number is needed, are refused with
  MAV_RESULT_DENIED ("supported but invalid parameters; retrying will not work") and
  change nothing: mode numbers outside 0..255, altitudes outside
  [ALT_MIN_AMSL_M, ALT_MAX_AMSL_M], latitudes beyond ±90° or longitudes beyond ±180°,
  message ids outside MAVLink 2's 24 bits, intervals below -1 µs, mission items that
  do not exist. NaN keeps its MAVLink meaning ("unset") where the command has one.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from companion.link.wire import (
    MODE_ALTCTL,
    MODE_LAND,
    MODE_LOITER,
    MODE_MISSION,
    MODE_OFFBOARD,
    MODE_POSCTL,
    MODE_RTL,
    MODE_STABILIZED,
    MODE_TAKEOFF,
    OffboardLossAction,
    Px4MainMode,
    Px4Mode,
)
from sitl_mock.link import MAV
from sitl_mock.navigator import Navigator, NavSetpoint
from sitl_mock.offboard_input import ControlCommand, ControlKind, OffboardInput

__all__ = ["Autopilot", "ControlCommand", "ControlKind", "LandedState", "VehicleView"]

ParamGetter = Callable[[str, float], float]
"""``get(name, default)`` -> current parameter value (the param server's view)."""

FORCE_MAGIC = 21196
"""COMPONENT_ARM_DISARM param2 that skips the checks (PX4 Commander)."""

LANDED_CONFIRM_S = 0.5
"""Ground contact must persist this long before landed is reported (PX4 land detector ~ s)."""
IN_AIR_HEIGHT_M = 0.3
"""Height above ground that counts as airborne at once."""
GROUND_HEIGHT_M = 0.08
"""Height above ground that counts as contact (vehicle CG sits near z = 0 when landed)."""
GROUND_SPEED_M_S = 0.3
"""Speed below which a vehicle in ground contact may be landed."""
MAX_ARM_TILT_DEG = 60.0
"""Arming refused beyond this tilt (PX4 COM_ARM_IMU / attitude check, rounded)."""
ALT_MIN_AMSL_M = -1000.0
"""Lowest altitude a command may ask for [m AMSL]: below the Dead Sea shore (-430 m)."""
ALT_MAX_AMSL_M = 10000.0
"""Highest [m AMSL]: above Everest (8849 m); no multirotor flies there."""
MSGID_MAX = (1 << 24) - 1
"""Largest MAVLink 2 message id (24 bits)."""

_NEEDS_STICKS = (OffboardLossAction.POSITION, OffboardLossAction.ALTITUDE, OffboardLossAction.MANUAL)
"""COM_OBL_RC_ACT choices that are manual (stick) modes in PX4."""
_RCL_TO_OBL = {
    1: OffboardLossAction.HOLD,
    2: OffboardLossAction.RETURN,
    3: OffboardLossAction.LAND,
    5: OffboardLossAction.TERMINATE,
    6: OffboardLossAction.DISARM,
}
"""NAV_RCL_ACT (1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm; PX4 parameter reference)
as the equivalent loss action; any other value holds (no stick-free choice is left)."""


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True)
class VehicleView:
    """What the commander knows of its vehicle at a tick (truth-level estimate)."""

    pos_ned: np.ndarray
    vel_ned: np.ndarray
    q_wxyz: np.ndarray
    ground_z_m: float = 0.0


def _finite(x: float) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def _in(x: float, lo: float, hi: float) -> bool:
    """Finite and within [lo, hi]."""
    return _finite(x) and lo <= x <= hi


def _yaw_of(q: np.ndarray) -> float:
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _tilt_deg(q: np.ndarray) -> float:
    w, x, y, z = (float(v) for v in q)
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # R[2,2]: body z vs NED down
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))


class Autopilot:
    """Commander + offboard handling of one vehicle (sysid, compid 1)."""

    def __init__(self, sysid: int, params: ParamGetter, navigator: Navigator,
                 compid: int = 1) -> None:
        self.sysid = sysid
        self.compid = compid
        self._param = params
        self.nav = navigator
        self.armed = False
        self.terminated = False
        self.mode: Px4Mode = MODE_POSCTL
        self.landed = True
        self.landed_state = LandedState.ON_GROUND
        self._contact_since: float | None = 0.0
        self._armed_at = 0.0
        self._took_off = False
        self._landed_at: float | None = None
        self.offboard = OffboardInput(sysid, compid)
        self.failsafe_events: list[tuple[float, str]] = []
        self.requests: list[tuple[int, Any]] = []
        """(message id, requesting message) pairs from REQUEST_MESSAGE, drained by the shell."""
        self.intervals: list[tuple[int, float]] = []
        """(message id, interval_us) pairs from SET_MESSAGE_INTERVAL, drained by the shell."""
        self._view: VehicleView | None = None

    # ------------------------------------------------------------------ queries
    def offboard_signal(self, t_s: float) -> bool:
        """True when the setpoint stream would let PX4 enter (or stay in) offboard."""
        return self.offboard.signal(t_s)

    @property
    def base_mode(self) -> int:
        """HEARTBEAT.base_mode: custom mode enabled, + armed flag (PX4 also sets stabilize/guided)."""
        flags = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.mode.main is not Px4MainMode.MANUAL:
            flags |= MAV.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.mode.main in (Px4MainMode.AUTO, Px4MainMode.OFFBOARD, Px4MainMode.POSCTL):
            flags |= MAV.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.mode.main is Px4MainMode.AUTO:
            flags |= MAV.MAV_MODE_FLAG_AUTO_ENABLED
        if self.armed:
            flags |= MAV.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    @property
    def system_status(self) -> int:
        """HEARTBEAT.system_status (MAV_STATE)."""
        if self.terminated:
            return MAV.MAV_STATE_FLIGHT_TERMINATION
        return MAV.MAV_STATE_ACTIVE if self.armed else MAV.MAV_STATE_STANDBY

    def arming_check(self, t_s: float, mode: Px4Mode | None = None) -> str | None:
        """Reason arming is refused now, or None when the vehicle may arm."""
        mode = mode or self.mode
        if self.terminated:
            return "flight terminated"
        if not self.landed:
            return "not landed"
        if self._view is not None and _tilt_deg(self._view.q_wxyz) > MAX_ARM_TILT_DEG:
            return "attitude not level"
        if mode == MODE_OFFBOARD and not self.offboard_signal(t_s):
            return "no offboard signal"
        if mode == MODE_MISSION and not self.nav.has_mission():
            return "no valid mission"
        if mode in (MODE_LAND, MODE_RTL):
            return "mode not armable"
        return None

    # ------------------------------------------------------------------ input
    def handle(self, msg: Any, t_s: float) -> list[Any]:
        """Process one decoded message addressed to this vehicle; return replies."""
        mtype = msg.get_type()
        if mtype == "SET_ATTITUDE_TARGET":
            self.offboard.on_attitude_target(msg, t_s)
            return []
        if mtype == "SET_POSITION_TARGET_LOCAL_NED":
            yaw = _yaw_of(self._view.q_wxyz) if self._view is not None else 0.0
            self.offboard.on_position_target(msg, t_s, yaw)
            return []
        if mtype == "COMMAND_LONG":
            if msg.target_component not in (0, self.compid):
                return []
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            return self._on_command(msg, msg.command, params, t_s)
        if mtype == "COMMAND_INT":
            if msg.target_component not in (0, self.compid):
                return []
            params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
            return self._on_command(msg, msg.command, params, t_s)
        if mtype == "SET_MODE":
            if msg.base_mode & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                try:
                    self._request_mode(Px4Mode.from_custom_mode(msg.custom_mode), t_s)
                except ValueError:
                    pass
            return []
        return []

    def _ack(self, msg: Any, command: int, result: int) -> Any:
        src = msg.get_srcSystem(), msg.get_srcComponent()
        return MAV.MAVLink_command_ack_message(command, result, 0, 0, src[0], src[1])

    def _on_command(self, msg: Any, command: int, p: tuple, t_s: float) -> list[Any]:
        ok, rej = MAV.MAV_RESULT_ACCEPTED, MAV.MAV_RESULT_TEMPORARILY_REJECTED
        if command == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
            if not _finite(p[0]):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            forced = _finite(p[1]) and round(p[1]) == FORCE_MAGIC
            if round(p[0]) == 1:
                result = ok if self.arm(t_s, forced) else rej
            elif round(p[0]) == 0:
                result = ok if self.disarm(t_s, forced) else rej
            else:
                result = MAV.MAV_RESULT_DENIED
            return [self._ack(msg, command, result)]
        if command == MAV.MAV_CMD_DO_SET_MODE:
            if not (_in(p[0], 0, 255) and _in(p[1], 0, 255)) or not int(p[0]) & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            if not (math.isnan(p[2]) or _in(p[2], 0, 255)):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            sub = int(p[2]) if _finite(p[2]) else 0
            try:
                mode = Px4Mode.from_custom_mode((int(p[1]) << 16) | (sub << 24))
            except ValueError:
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            return [self._ack(msg, command, ok if self._request_mode(mode, t_s) else rej)]
        if command == MAV.MAV_CMD_NAV_TAKEOFF:
            if not (math.isnan(p[6]) or _in(p[6], ALT_MIN_AMSL_M, ALT_MAX_AMSL_M)):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            alt_amsl = p[6] if _finite(p[6]) else None
            if self.mode == MODE_TAKEOFF:
                return [self._ack(msg, command, ok)]
            if not self.landed and not self.armed:
                return [self._ack(msg, command, rej)]
            self.nav.set_takeoff_altitude_amsl(alt_amsl)
            return [self._ack(msg, command, ok if self._request_mode(MODE_TAKEOFF, t_s) else rej)]
        if command == MAV.MAV_CMD_NAV_LAND:
            return [self._ack(msg, command, ok if self._request_mode(MODE_LAND, t_s) else rej)]
        if command == MAV.MAV_CMD_DO_REPOSITION:
            return [self._ack(msg, command, self._reposition(msg, p, t_s))]
        if command == MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return [self._ack(msg, command, ok if self._request_mode(MODE_RTL, t_s) else rej)]
        if command == MAV.MAV_CMD_MISSION_START:
            if not self.nav.has_mission():
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            if not (math.isnan(p[0]) or _in(p[0], 0, 2**31)):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            if _finite(p[0]) and self.mode != MODE_MISSION and not self.nav.set_current(int(p[0])):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            return [self._ack(msg, command, ok if self._request_mode(MODE_MISSION, t_s) else rej)]
        if command == MAV.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not _in(p[0], 0, 2**31) or not self.nav.set_current(int(p[0])):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            return [self._ack(msg, command, ok)]
        if command == MAV.MAV_CMD_REQUEST_MESSAGE:
            if not _in(p[0], 0, MSGID_MAX):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            self.requests.append((int(p[0]), msg))
            return []  # the shell acks once it knows whether it can send the message
        if command == MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.requests.append((MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION, msg))
            return []
        if command == MAV.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not (_in(p[0], 0, MSGID_MAX) and _finite(p[1]) and p[1] >= -1.0):
                return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
            self.intervals.append((int(p[0]), float(p[1])))
            return [self._ack(msg, command, ok)]
        if command == MAV.MAV_CMD_DO_FLIGHTTERMINATION:
            if _finite(p[0]) and p[0] > 0.5:
                if not self.armed:
                    return [self._ack(msg, command, MAV.MAV_RESULT_DENIED)]
                self._terminate(t_s, "flight termination command")
            return [self._ack(msg, command, ok)]
        return [self._ack(msg, command, MAV.MAV_RESULT_UNSUPPORTED)]

    def _reposition(self, msg: Any, p: tuple, t_s: float) -> int:
        """DO_REPOSITION (QGC "fly here", MAVSDK goto_location): fly to the point and hold
        there in AUTO.LOITER (PX4). Needs to be armed and airborne; NaN keeps a coordinate."""
        scale = 1e-7 if msg.get_type() == "COMMAND_INT" else 1.0
        bad = [not (math.isnan(v) or _in(v * k, -lim, lim)) for v, k, lim in
               ((p[4], scale, 90.0), (p[5], scale, 180.0), (p[3], 1.0, 360.0))]
        if any(bad) or not (math.isnan(p[6]) or _in(p[6], ALT_MIN_AMSL_M, ALT_MAX_AMSL_M)):
            return MAV.MAV_RESULT_DENIED
        if not self.armed or self.landed or self._view is None:
            return MAV.MAV_RESULT_TEMPORARILY_REJECTED
        lat = p[4] * scale if _finite(p[4]) and p[4] != 0 else None
        lon = p[5] * scale if _finite(p[5]) and p[5] != 0 else None
        alt = p[6] if _finite(p[6]) else None
        yaw = math.radians(p[3]) if _finite(p[3]) else None
        self.mode = MODE_LOITER
        self.nav.reposition(lat, lon, alt, yaw, self._view.pos_ned, t_s)
        return MAV.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ transitions
    def arm(self, t_s: float, forced: bool = False) -> bool:
        """Arm if the checks pass (or ``forced``); True when armed afterwards."""
        if self.armed:
            return True
        if not forced and self.arming_check(t_s) is not None:
            return False
        self.armed = True
        self._armed_at = t_s
        self._took_off = False
        self._landed_at = None
        if self._view is not None:
            self.nav.set_home(self._view.pos_ned, _yaw_of(self._view.q_wxyz))
            self._enter(self.mode, t_s)  # start the mode's navigation from here
        return True

    def disarm(self, t_s: float, forced: bool = False) -> bool:
        """Disarm; refused in air unless ``forced`` (PX4). True when disarmed afterwards."""
        if not self.armed:
            return True
        if not self.landed and not forced:
            return False
        self.armed = False
        return True

    def _terminate(self, t_s: float, why: str) -> None:
        self.terminated = True
        self.armed = False
        self.failsafe_events.append((t_s, why))

    def _request_mode(self, mode: Px4Mode, t_s: float) -> bool:
        if mode == self.mode:
            return True
        if mode == MODE_OFFBOARD and not self.offboard_signal(t_s):
            return False
        if mode == MODE_MISSION and not self.nav.has_mission():
            return False
        if mode.main in (Px4MainMode.ACRO, Px4MainMode.MANUAL):
            return False  # need RC sticks, which the mock has not
        self._enter(mode, t_s)
        return True

    def _enter(self, mode: Px4Mode, t_s: float) -> None:
        self.mode = mode
        if self._view is not None:
            self.nav.enter(mode, self._view.pos_ned, _yaw_of(self._view.q_wxyz), t_s)

    # ------------------------------------------------------------------ tick
    def update(self, t_s: float, view: VehicleView) -> ControlCommand:
        """Advance timers, landed detection, failsafes, auto-disarm; return the setpoint."""
        first = self._view is None
        self._view = view
        if first:
            self.nav.set_home(view.pos_ned, _yaw_of(view.q_wxyz))
            self.nav.enter(self.mode, view.pos_ned, _yaw_of(view.q_wxyz), t_s)
        self._detect_landed(t_s, view)
        if self.mode == MODE_TAKEOFF and self.armed and self.nav.takeoff_done(t_s, view.pos_ned):
            self.mode = MODE_LOITER
            self.nav.hold_at_target(t_s)
        last_sp = self.offboard.last_s
        if self.mode == MODE_OFFBOARD and last_sp is not None:
            loss_s = self._param("COM_OF_LOSS_T", 1.0)
            if t_s - last_sp > loss_s:
                self._offboard_lost(t_s)
        self._auto_disarm(t_s)
        return self._setpoint(t_s, view)

    def _detect_landed(self, t_s: float, view: VehicleView) -> None:
        height = view.ground_z_m - float(view.pos_ned[2])
        speed = float(np.linalg.norm(view.vel_ned))
        if height > IN_AIR_HEIGHT_M:
            self._contact_since = None
            if self.landed:
                self.landed = False
                if self.armed:
                    self._took_off = True
        elif height < GROUND_HEIGHT_M and speed < GROUND_SPEED_M_S:
            if self._contact_since is None:
                self._contact_since = t_s
            if not self.landed and (t_s - self._contact_since >= LANDED_CONFIRM_S or not self.armed):
                self.landed = True
                self._landed_at = t_s
        else:
            self._contact_since = None
        if self.landed:
            self.landed_state = LandedState.ON_GROUND
        elif self.mode == MODE_LAND or (self.mode == MODE_RTL and self.nav.descending()):
            self.landed_state = LandedState.LANDING
        elif self.mode == MODE_TAKEOFF and height < self.nav.takeoff_height_m() - 0.5:
            self.landed_state = LandedState.TAKEOFF
        else:
            self.landed_state = LandedState.IN_AIR

    def _offboard_lost(self, t_s: float) -> None:
        action = int(self._param("COM_OBL_RC_ACT", 0.0))
        why = f"offboard lost (no setpoint for COM_OF_LOSS_T), COM_OBL_RC_ACT {action}"
        if action in _NEEDS_STICKS:
            # Position / Altitude / Stabilized need a manual control source, which the mock
            # never has: PX4 then takes the manual-control-loss action NAV_RCL_ACT instead
            # of entering a stick mode (failsafe.cpp checkModeFallback, PX4 PR 26289).
            rcl = int(self._param("NAV_RCL_ACT", 2.0))
            action = _RCL_TO_OBL.get(rcl, OffboardLossAction.HOLD)
            why += f", no manual control: NAV_RCL_ACT {rcl}"
        if action == OffboardLossAction.DISARM:
            self.failsafe_events.append((t_s, f"{why}: disarm"))
            self.armed = False
            self._enter(MODE_POSCTL, t_s)
            return
        if action == OffboardLossAction.TERMINATE:
            self._terminate(t_s, f"{why}: terminate")
            self._enter(MODE_POSCTL, t_s)
            return
        target = {
            OffboardLossAction.POSITION: MODE_POSCTL,
            OffboardLossAction.ALTITUDE: MODE_ALTCTL,
            OffboardLossAction.MANUAL: MODE_STABILIZED,
            OffboardLossAction.RETURN: MODE_RTL,
            OffboardLossAction.LAND: MODE_LAND,
            OffboardLossAction.HOLD: MODE_LOITER,
        }.get(action, MODE_POSCTL)
        if self.landed and target in (MODE_LAND, MODE_RTL):
            target = MODE_LOITER
        self.failsafe_events.append((t_s, f"{why}: {target.name}"))
        self._enter(target, t_s)

    def _auto_disarm(self, t_s: float) -> None:
        if not self.armed:
            return
        if self.landed and self._took_off and self._landed_at is not None:
            delay = self._param("COM_DISARM_LAND", 2.0)
            if delay > 0 and t_s - self._landed_at >= delay:
                self.armed = False
                self.failsafe_events.append((t_s, "auto-disarm after landing"))
        elif self.landed and not self._took_off:
            delay = self._param("COM_DISARM_PRFLT", 10.0)
            if delay > 0 and t_s - self._armed_at >= delay:
                self.armed = False
                self.failsafe_events.append((t_s, "auto-disarm: no takeoff"))
        if not self.armed and self.mode in (MODE_LAND, MODE_RTL, MODE_TAKEOFF, MODE_MISSION):
            self._enter(MODE_LOITER, t_s)

    def _setpoint(self, t_s: float, view: VehicleView) -> ControlCommand:
        if not self.armed:
            return ControlCommand(ControlKind.OFF)
        if self.mode == MODE_OFFBOARD:
            return self.offboard.command(self.landed, float(view.pos_ned[2]))
        sp: NavSetpoint | None = self.nav.setpoint(self.mode, t_s, view.pos_ned, view.vel_ned,
                                                   self.landed)
        if sp is None:
            return ControlCommand(ControlKind.IDLE)
        if self.mode == MODE_STABILIZED:
            # No RC: level attitude at the hover throttle; altitude is not held.
            yaw = sp.yaw_rad
            q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            return ControlCommand(ControlKind.ATTITUDE, q_wxyz=q,
                                  thrust_norm=self._param("MPC_THR_HOVER", 0.5))
        return ControlCommand(ControlKind.POSITION, pos_ned=sp.pos_ned, vel_ned=sp.vel_ned,
                              yaw_rad=sp.yaw_rad)

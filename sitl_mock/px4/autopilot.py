"""PX4-like commander for one vehicle: arming, modes, commands, offboard, failsafe.

A pure state machine (h11 style): decoded pymavlink messages and the sim time go in,
reply messages and a :class:`ControlCommand` for the flight controller come out. No
I/O, no wall clock: tests drive it with a fake clock.

Behaviour follows PX4 (PX4_NOTES.md, PX4 Commander):
- COMMAND_LONG / COMMAND_INT answered with COMMAND_ACK from compid 1 to the sender;
  every handler is idempotent (MAVSDK resends each command up to 4 times); NaN
  params mean "unset" and are never int()-cast blindly. A command for another system
  or component, or broadcast to system 0 (but AUTOPILOT_CAPABILITIES), is answered
  FAILED (mavlink_receiver.cpp evaluate_target_ok).
- Boot in Hold (AUTO.LOITER). Modes (UserModeIntention::change): any mode may be
  selected while disarmed; armed, only one that can run (OFFBOARD a setpoint within
  COM_OF_LOSS_T, AUTO.MISSION a mission, the stick modes manual control, which the mock
  never has); refusals are TEMPORARILY_REJECTED with "Switching to <mode> is currently
  not available".
- Arming: refused with TEMPORARILY_REJECTED (PX4's result for a denied arming
  transition) unless upright, not terminated, and the mode can run and is not
  Land or Return; the refusal says why in STATUSTEXT ("Preflight Fail: <why>", then
  "Arming denied: Resolve system health failures first"). param2 = 21196 forces only
  disarming: a MAVLink arm still runs the checks (Commander.cpp). MISSION_START
  selects AUTO.MISSION and arms.
- Offboard: accepted with one setpoint received within COM_OF_LOSS_T (PX4
  offboardCheck.cpp; no hysteresis on gaining the signal); attitude setpoints without
  thrust are not proof of life (PX4 PR 27627). SET_ATTITUDE_TARGET
  (attitude or body rates + thrust) and SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED
  position about the vehicle's own estimator origin and/or velocity, yaw) are flown. In OFFBOARD, no
  setpoint for COM_OF_LOSS_T s triggers COM_OBL_RC_ACT at once (PX4's mode fallback has
  no COM_FAIL_ACT_T hold). The mock has no RC, so the stick modes 0 Position,
  1 Altitude, 2 Stabilized become the manual-control-loss action NAV_RCL_ACT (default
  Return), as PX4 does without manual control; 6 Terminate cuts the motors for good.
- Landed state from PX4's multicopter land detector (sitl_mock.px4.land_detector: thrust,
  commanded descent, motion, staged hysteresis; disarmed counts as landed); with ground
  contact a position-controlled vehicle cuts its thrust, as PX4's position controller
  does; auto-disarm COM_DISARM_LAND s after landing and COM_DISARM_PRFLT s after arming
  without takeoff.
- AUTO modes are flown by :class:`sitl_mock.px4.navigator.Navigator`.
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
from pymavlink.dialects.v20 import common as MAV

from companion.link.wire import (
    COMPID_MISSIONPLANNER,
    MODE_ALTCTL,
    MODE_LAND,
    MODE_LOITER,
    MODE_MANUAL,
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
from sitl_mock.base.rotation import euler_zyx_rad
from sitl_mock.px4 import commands
from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
from sitl_mock.px4.land_detector import LandInput, MulticopterLandDetector
from sitl_mock.px4.navigator import Navigator, NavSetpoint
from sitl_mock.px4.offboard_input import OffboardInput, yaw_of

__all__ = ["Autopilot", "LandedState", "VehicleView"]

ParamGetter = Callable[[str, float], float]
"""``get(name, default)`` -> current parameter value (the param server's view)."""

UNKNOWN_THRUST_AIRBORNE_M = 0.3
"""Without the commanded thrust (a caller that does not know it), a vehicle this far above
the ground is taken to be held up by its rotors (hover thrust)."""
MAX_ARM_TILT_DEG = 60.0
"""Arming refused beyond this tilt (PX4 COM_ARM_IMU / attitude check, rounded)."""
MODE_ACRO = Px4Mode(Px4MainMode.ACRO)

MODE_NAMES = {
    MODE_MANUAL: "Manual", MODE_ALTCTL: "Altitude", MODE_POSCTL: "Position", MODE_MISSION: "Mission",
    MODE_LOITER: "Hold", MODE_RTL: "Return", MODE_ACRO: "Acro", MODE_OFFBOARD: "Offboard",
    MODE_STABILIZED: "Stabilized", MODE_TAKEOFF: "Takeoff", MODE_LAND: "Land",
}
"""PX4's display name of each mode (commander ModeUtil ``nav_state_names``), as it appears in
its STATUSTEXT ("Switching to Offboard is currently not available")."""

STICK_MODES = (MODE_MANUAL, MODE_ALTCTL, MODE_POSCTL, MODE_STABILIZED, MODE_ACRO)
"""Modes flown from the sticks: they need manual control input, which the mock never has
(PX4 mode requirements mode_req_manual_control; rcAndDataLinkCheck.cpp "No manual control
input")."""

BOOT_MODE = MODE_LOITER
"""PX4 boots in Hold (commander UserModeIntention: the initial user intention is
AUTO_LOITER)."""

PREVENTS_ARMING = (MODE_LAND, MODE_RTL)
"""Modes PX4 will not arm in ("Mode not suitable for arming", modeCheck.cpp
checkArmingRequirement; its mode requirements set prevent_arming for Land and Return)."""

MODE_REJECT_REPEAT_S = 1.0
"""PX4 prints "Switching to ... is currently not available" at most once a second
(Commander::printRejectMode)."""

STATUSTEXT_QUEUE_MAX = 64
"""STATUSTEXT lines kept for the shell at most (PX4's mavlink_log queue is bounded too)."""

SEVERITY_CRITICAL = MAV.MAV_SEVERITY_CRITICAL
SEVERITY_INFO = MAV.MAV_SEVERITY_INFO

ARM_DENIED_TEXT = "Arming denied: Resolve system health failures first"
"""The line PX4's commander sends after a failed preflight check (the check's own line,
"Preflight Fail: <why>", comes first)."""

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
    rates_frd: np.ndarray | None = None
    """Body rates [rad/s] (the land detector's rotation check); None counts as still."""
    thrust_norm: float | None = None
    """Collective thrust the flight controller commanded on the last tick (0..1); None
    when the caller does not know it (the commander then judges from its own setpoint)."""


def _roll_pitch_deg(q: np.ndarray) -> tuple[float, float]:
    """Roll and pitch [deg] of a body->NED quaternion (ZYX Euler angles)."""
    roll, pitch, _ = euler_zyx_rad([float(v) for v in q])
    return math.degrees(roll), math.degrees(pitch)


class Autopilot:
    """Commander + offboard handling of one vehicle (sysid, compid 1)."""

    def __init__(self, sysid: int, params: ParamGetter, navigator: Navigator,
                 compid: int = 1, origin_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """``origin_ned_m``: the vehicle's estimator origin in the world frame [m], which
        SET_POSITION_TARGET_LOCAL_NED's LOCAL_NED positions are measured from (PX4: the
        vehicle's own local frame, GPS_GLOBAL_ORIGIN)."""
        self.sysid = sysid
        self.compid = compid
        self._param = params
        self.nav = navigator
        self.armed = False
        self.terminated = False
        self.damaged = False
        """Damaged in a collision: motors stopped for good (see :meth:`collide`)."""
        self.mode: Px4Mode = BOOT_MODE
        self.landed = True
        self.landed_state = LandedState.ON_GROUND
        self.land_detector = MulticopterLandDetector(params)
        self._last_cmd = ControlCommand(ControlKind.OFF)
        self._armed_at = 0.0
        self._took_off = False
        self._landed_at: float | None = None
        self.offboard = OffboardInput(sysid, compid, origin_ned_m)
        self.failsafe_events: list[tuple[float, str]] = []
        self.statustexts: list[tuple[int, str]] = []
        """(MAV_SEVERITY, text) STATUSTEXT lines to send on every link, drained by the shell
        (PX4's mavlink_log goes to all links)."""
        self._last_mode_reject_s = -math.inf
        self._last_setpoint_refusal: tuple[str, float] = ("", -math.inf)
        self.requests: list[tuple[int, Any]] = []
        """(message id, requesting message) pairs from REQUEST_MESSAGE, drained by the shell."""
        self.intervals: list[tuple[int, float, Any]] = []
        """(message id, interval_us, requesting message) from SET_MESSAGE_INTERVAL, drained
        (and acked) by the shell."""
        self._view: VehicleView | None = None

    # ------------------------------------------------------------------ queries
    def offboard_signal(self, t_s: float) -> bool:
        """True when a setpoint arrived within COM_OF_LOSS_T: PX4 then lets the vehicle
        enter, arm in or stay in offboard (offboardCheck.cpp)."""
        return self.offboard.signal(t_s, self._param("COM_OF_LOSS_T", 1.0))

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

    def can_run(self, mode: Px4Mode, t_s: float) -> str | None:
        """Why ``mode`` cannot run now (PX4 modeCheck.cpp's wording), or None when it can."""
        if mode == MODE_OFFBOARD and not self.offboard_signal(t_s):
            return "No offboard signal"
        if mode == MODE_MISSION and not self.nav.has_mission():
            return "No mission available"
        if mode in STICK_MODES:
            return "No manual control input"
        return None

    def arming_check(self, t_s: float, mode: Px4Mode | None = None) -> str | None:
        """Why arming is refused now (PX4's preflight-check wording), or None when the
        vehicle may arm."""
        mode = mode or self.mode
        if self.damaged:
            return "Vehicle damaged in a collision"
        if self.terminated:
            return "Flight termination active"
        if self._view is not None:
            roll_deg, pitch_deg = _roll_pitch_deg(self._view.q_wxyz)
            if abs(roll_deg) > MAX_ARM_TILT_DEG:
                return "Attitude failure (roll)"
            if abs(pitch_deg) > MAX_ARM_TILT_DEG:
                return "Attitude failure (pitch)"
        if mode in PREVENTS_ARMING:
            return "Mode not suitable for arming"
        return self.can_run(mode, t_s)

    def prearm_ok(self, t_s: float) -> bool:
        """SYS_STATUS's PREARM_CHECK health bit: the arming checks pass in the current mode
        (PX4's SYS_STATUS stream sets it from the health report's can_arm)."""
        return self.armed or self.arming_check(t_s) is None

    def _say(self, severity: int, text: str) -> None:
        if len(self.statustexts) >= STATUSTEXT_QUEUE_MAX:  # nobody drains it: keep the newest
            del self.statustexts[0]
        self.statustexts.append((severity, text))

    # ------------------------------------------------------------------ input
    def handle(self, msg: Any, t_s: float) -> list[Any]:
        """Process one decoded message addressed to this vehicle; return replies."""
        mtype = msg.get_type()
        if mtype == "SET_ATTITUDE_TARGET":
            self.offboard.on_attitude_target(msg, t_s)
            return []
        if mtype == "SET_POSITION_TARGET_LOCAL_NED":
            self._refused_setpoint(self.offboard.on_position_target(msg, t_s, self._attitude()), t_s)
            return []
        if mtype == "SET_POSITION_TARGET_GLOBAL_INT":
            why = self.offboard.on_position_target_global(msg, t_s, self._attitude(), self.nav.lla_to_ned,
                                                         self.nav.home_lla()[2])
            self._refused_setpoint(why, t_s)
            return []
        if mtype in commands.COMMAND_TYPES:
            if not commands.command_target_ok(msg, self.sysid, self.compid):
                return [commands.ack(msg, msg.command, MAV.MAV_RESULT_FAILED)]
            if mtype == "COMMAND_LONG":
                params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            else:
                params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
            return commands.on_command(self, msg, msg.command, params, t_s)
        if mtype == "SET_MODE":
            if msg.base_mode & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                try:
                    self._request_mode(Px4Mode.from_custom_mode(msg.custom_mode), t_s,
                                       msg.get_srcComponent())
                except ValueError:
                    pass
            return []
        return []

    def _attitude(self) -> tuple[float, float, float, float]:
        if self._view is None:
            return (1.0, 0.0, 0.0, 0.0)
        return tuple(float(v) for v in self._view.q_wxyz)  # type: ignore[return-value]

    def _refused_setpoint(self, why: str | None, t_s: float) -> None:
        """A setpoint PX4 would refuse: its STATUSTEXT, at most once a second per reason (a
        client streams at 20 Hz or more)."""
        if why is None:
            return
        if why != self._last_setpoint_refusal[0] or t_s - self._last_setpoint_refusal[1] > MODE_REJECT_REPEAT_S:
            self._say(SEVERITY_CRITICAL, why)
            self._last_setpoint_refusal = (why, t_s)

    # ------------------------------------------------------------------ transitions
    def arm(self, t_s: float) -> bool:
        """Arm if the preflight checks pass; True when armed afterwards. A refusal says why
        in STATUSTEXT, as PX4's commander: the failing check, then "Arming denied: ..."."""
        if self.armed:
            return True
        why = self.arming_check(t_s)
        if why is not None:
            self._say(SEVERITY_CRITICAL, f"Preflight Fail: {why}")
            self._say(SEVERITY_CRITICAL, ARM_DENIED_TEXT)
            return False
        self.armed = True
        self._armed_at = t_s
        self._took_off = False
        self._landed_at = None
        self._say(SEVERITY_INFO, "Armed by external command")
        if self._view is not None:
            self.nav.set_home(self._view.pos_ned, yaw_of(self._view.q_wxyz))
            self._enter(self.mode, t_s)  # start the mode's navigation from here
        return True

    def disarm(self, t_s: float, forced: bool = False) -> bool:
        """Disarm; refused in air unless ``forced`` (PX4). True when disarmed afterwards."""
        if not self.armed:
            return True
        if not self.landed and not forced:
            self._say(SEVERITY_CRITICAL, "Disarming denied: not landed")
            return False
        self.armed = False
        self._say(SEVERITY_INFO, "Disarmed by external command")
        return True

    def _terminate(self, t_s: float, why: str) -> None:
        self.terminated = True
        self.armed = False
        self.failsafe_events.append((t_s, why))

    def collide(self, t_s: float, other_sysid: int) -> None:
        """A physical collision with vehicle ``other_sysid``: the vehicle is damaged as a crash
        leaves a multirotor, motors stopped for good (it falls), arming refused from then on,
        and it says so (STATUSTEXT EMERGENCY, HEARTBEAT MAV_STATE_FLIGHT_TERMINATION)."""
        self.damaged = True
        self._terminate(t_s, f"collision with sysid {other_sysid}: motors stopped")
        self._say(MAV.MAV_SEVERITY_EMERGENCY, f"Collision with vehicle {other_sysid}: motors stopped")

    def _reject_mode(self, mode: Px4Mode, t_s: float) -> None:
        """Commander::printRejectMode: one line a second at most."""
        if t_s - self._last_mode_reject_s > MODE_REJECT_REPEAT_S:
            name = MODE_NAMES.get(mode, mode.name)
            self._say(SEVERITY_CRITICAL, f"Switching to {name} is currently not available")
            self._last_mode_reject_s = t_s

    def _request_mode(self, mode: Px4Mode, t_s: float, source_compid: int | None = None,
                      quiet: bool = False) -> bool:
        """PX4's UserModeIntention::change: any mode while disarmed (arming then checks it);
        armed, only a mode that can run now. Never out of flight termination. A refused
        DO_SET_MODE / SET_MODE (``source_compid`` given) is reported only when it came from
        a GCS (compid 190), as Commander.cpp does; other commands always report."""
        if mode == self.mode:
            return True
        if self.terminated:
            return False
        if self.armed and self.can_run(mode, t_s) is not None:
            if not quiet and (source_compid is None or source_compid == COMPID_MISSIONPLANNER):
                self._reject_mode(mode, t_s)
            return False
        self._enter(mode, t_s)
        return True

    def _enter(self, mode: Px4Mode, t_s: float) -> None:
        self.mode = mode
        if self._view is not None:
            self.nav.enter(mode, self._view.pos_ned, yaw_of(self._view.q_wxyz), t_s)

    # ------------------------------------------------------------------ tick
    def update(self, t_s: float, view: VehicleView) -> ControlCommand:
        """Advance timers, landed detection, failsafes, auto-disarm; return the setpoint."""
        first = self._view is None
        self._view = view
        if first:
            self.nav.set_home(view.pos_ned, yaw_of(view.q_wxyz))
            self.nav.enter(self.mode, view.pos_ned, yaw_of(view.q_wxyz), t_s)
        self._detect_landed(t_s, view)
        if self.mode == MODE_TAKEOFF and self.armed and self.nav.takeoff_done(t_s, view.pos_ned):
            self.mode = MODE_LOITER
            self.nav.hold_at_target(t_s)
        last_sp = self.offboard.last_s
        # A disarmed vehicle takes no failsafe action (failsafe/framework.cpp
        # getSelectedAction: not armed -> Action::None); it stays in the mode it was given.
        if self.armed and self.mode == MODE_OFFBOARD and last_sp is not None:
            loss_s = self._param("COM_OF_LOSS_T", 1.0)
            if t_s - last_sp > loss_s:
                self._offboard_lost(t_s)
        self._auto_disarm(t_s)
        return self._setpoint(t_s, view)

    def _descent_commanded(self, cmd: ControlCommand) -> bool:
        """The flown setpoint asks to go down: an auto landing, or a downward velocity
        beyond LNDMC_Z_VEL_MAX (PX4 MulticopterLandDetector ``_in_descend``)."""
        if cmd.kind is not ControlKind.POSITION:
            return False
        if self.mode == MODE_LAND or self.nav.descending():
            return True
        return cmd.vel_ned[2] > self._param("LNDMC_Z_VEL_MAX", 0.25)

    def _detect_landed(self, t_s: float, view: VehicleView) -> None:
        cmd = self._last_cmd
        climb_controlled = cmd.kind is ControlKind.POSITION
        descent = self._descent_commanded(cmd)
        height = view.ground_z_m - float(view.pos_ned[2])
        if view.thrust_norm is not None:
            thrust = float(view.thrust_norm)
        elif height > UNKNOWN_THRUST_AIRBORNE_M:
            thrust = self._param("MPC_THR_HOVER", 0.5)  # clear of the ground: held up by its rotors
        elif cmd.kind in (ControlKind.ATTITUDE, ControlKind.RATES):
            thrust = cmd.thrust_norm
        elif climb_controlled:
            # Thrust unknown to the caller: a position loop asked to descend and not moving
            # has cut its thrust (which is what the land detector looks for); else hover.
            thrust = 0.0 if descent else self._param("MPC_THR_HOVER", 0.5)
        else:
            thrust = 0.0  # motors off or at idle
        rates = (0.0, 0.0, 0.0) if view.rates_frd is None else tuple(np.asarray(view.rates_frd, dtype=float).tolist())
        was_landed = self.landed
        self.landed = self.land_detector.update(t_s, LandInput(
            self.armed, thrust, climb_controlled, descent,
            tuple(np.asarray(view.vel_ned, dtype=float).tolist()), rates))  # type: ignore[arg-type]
        if was_landed and not self.landed and self.armed:
            self._took_off = True
        if self.landed and not was_landed:
            self._landed_at = t_s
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
        self._say(SEVERITY_CRITICAL, "Failsafe activated")  # failsafe/framework.cpp notifyUser
        if action == OffboardLossAction.DISARM:
            self.failsafe_events.append((t_s, f"{why}: disarm"))
            self.armed = False
            self._enter(MODE_LOITER, t_s)
            return
        if action == OffboardLossAction.TERMINATE:
            self._terminate(t_s, f"{why}: terminate")
            self._enter(MODE_LOITER, t_s)
            return
        target = {
            OffboardLossAction.RETURN: MODE_RTL,
            OffboardLossAction.LAND: MODE_LAND,
        }.get(action, MODE_LOITER)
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
                self._say(SEVERITY_INFO, "Disarmed by landing")
        elif self.landed and not self._took_off:
            delay = self._param("COM_DISARM_PRFLT", 10.0)
            if delay > 0 and t_s - self._armed_at >= delay:
                self.armed = False
                self.failsafe_events.append((t_s, "auto-disarm: no takeoff"))
                self._say(SEVERITY_INFO, "Disarmed by auto preflight disarming")
        if not self.armed and self.mode in (MODE_LAND, MODE_RTL, MODE_TAKEOFF, MODE_MISSION):
            self._enter(MODE_LOITER, t_s)

    def _setpoint(self, t_s: float, view: VehicleView) -> ControlCommand:
        cmd = self._flown_setpoint(t_s, view)
        self._last_cmd = cmd
        if (cmd.kind is ControlKind.POSITION and self.land_detector.ground_contact.state
                and self._descent_commanded(cmd)):
            # PX4 mc_pos_control limit_thrust_during_landing: landing with ground contact (or
            # maybe landed), the thrust goes to zero, which lets the detector confirm it.
            return ControlCommand(ControlKind.IDLE)
        return cmd

    def _flown_setpoint(self, t_s: float, view: VehicleView) -> ControlCommand:
        if not self.armed:
            return ControlCommand(ControlKind.OFF)
        if self.mode == MODE_OFFBOARD:
            return self.offboard.command(self.landed, float(view.pos_ned[2]), t_s)
        sp: NavSetpoint | None = self.nav.setpoint(self.mode, t_s, view.pos_ned, view.vel_ned,
                                                   self.landed)
        if sp is None:
            return ControlCommand(ControlKind.IDLE)
        return ControlCommand(ControlKind.POSITION, pos_ned=sp.pos_ned, vel_ned=sp.vel_ned,
                              yaw_rad=sp.yaw_rad)

"""One vehicle's autopilot side without MAVLink: the mock's commander, streams and decoder.

``EmulatedVehicle`` holds what ``sitl_mock.io.vehicle.VehicleNode`` holds for one vehicle,
minus the sockets: the mock's own commander (``sitl_mock.px4.autopilot.Autopilot`` with its
``Navigator`` and PX4 parameters), the onboard-link stream schedule
(``sitl_mock.px4.telemetry.Telemetry`` at ``ONBOARD_RATES_HZ``) and the message builders of the
mock's telemetry. Each tick it turns the world's sample into the ``Observations`` the
companion's pump would decode (``companion.app.decode_into`` on the same message objects the
mock would have packed), and it hands the agent's answer (COMMAND_LONGs, one
SET_ATTITUDE_TARGET) to the commander as decoded messages, exactly as the mock's
``VehicleNode`` routes them. Replies (COMMAND_ACK) reach the agent at its next tick.

Frames as the mock's: each vehicle publishes about its own estimator origin, its spawn
point (LOCAL_POSITION_NED and HOME_POSITION's x/y/z), and flies local position targets
about it.

What the wire would do and this does not: no bytes, no sequence numbers, no loss. With
``wire_float32`` (default) the float fields the MAVLink messages carry as ``float`` are
rounded to float32 both ways (HIGHRES_IMU, ATTITUDE_QUATERNION, LOCAL_POSITION_NED and
HOME_POSITION's local position to the companion; SET_ATTITUDE_TARGET's quaternion, body
rates and thrust to the vehicle), so the numbers are the ones a packed message holds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from companion.agent import AttitudeTarget, Observations
from companion.app import decode_into
from companion.link.offboard import SendCommand
from companion.link.wire import ATTITUDE_AND_THRUST, COMPID_AUTOPILOT, COMPID_ONBOARD_COMPUTER
from sitl_mock.px4.autopilot import Autopilot, VehicleView
from sitl_mock.fcu.setpoint import ControlCommand
from sitl_mock.io.link import MAV
from sitl_mock.px4.navigator import Navigator
from sitl_mock.px4.param_server import ParamServer
from sitl_mock.px4.telemetry import ONBOARD_RATES_HZ, STATUS_IDS, Telemetry, VehicleStatus
from sitl_mock.samples import EstimatorOrigin, TelemetrySample
from sitl_mock.io.vehicle import param_getter

DECODED_IDS = frozenset({
    MAV.MAVLINK_MSG_ID_HEARTBEAT, MAV.MAVLINK_MSG_ID_HIGHRES_IMU, MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    MAV.MAVLINK_MSG_ID_HOME_POSITION, MAV.MAVLINK_MSG_ID_SYSTEM_TIME, MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
})
"""The streams ``companion.app.decode_into`` reads; the others are scheduled but not built."""


def f32(x: float) -> float:
    """The value a MAVLink ``float`` field carries."""
    return float(np.float32(x))


def _round_obs_f32(o: Observations) -> None:
    o.imu = [(t, g.astype(np.float32).astype(float), a.astype(np.float32).astype(float)) for t, g, a in o.imu]
    o.attitude = [(t, q.astype(np.float32).astype(float)) for t, q in o.attitude]
    o.position = [(t, p.astype(np.float32).astype(float), v.astype(np.float32).astype(float))
                  for t, p, v in o.position]
    if o.home is not None:
        o.home = (o.home[0].astype(np.float32).astype(float), o.home[1])


class EmulatedVehicle:
    """The autopilot of vehicle ``index`` (sysid index + 1) as the companion sees it."""

    def __init__(self, index: int, hover_throttle: float, origin_lla: tuple[float, float, float],
                 params: dict[str, float | int] | None = None, wire_float32: bool = True,
                 estimator_origin: EstimatorOrigin | None = None) -> None:
        """``estimator_origin``: the vehicle's local frame (sitl_mock.world.WorldConfig.
        estimator_origins; default the world origin), as the mock's links publish it."""
        self.index = index
        self.sysid = index + 1
        # MPC_THR_HOVER starts at the airframe's own hover throttle, as in sitl_mock.io.runner.Sim
        self.params = ParamServer(sysid=self.sysid, compid=COMPID_AUTOPILOT,
                                  overrides={"MPC_THR_HOVER": hover_throttle, **(params or {})})
        get = param_getter(self.params)
        origin = estimator_origin or EstimatorOrigin()
        self.autopilot = Autopilot(self.sysid, get, Navigator(get, lambda: [], origin_lla),
                                   origin_ned_m=origin.ned_m)
        self.telemetry = Telemetry(ONBOARD_RATES_HZ, origin=origin)
        self.wire_float32 = wire_float32
        self._pending_acks: list[tuple[int, int]] = []

    def hover_param(self) -> float:
        """MPC_THR_HOVER as the companion reads it (PARAM_VALUE carries a float32)."""
        return f32(self.params.get_float("MPC_THR_HOVER"))

    # ------------------------------------------------------------------ vehicle -> companion
    def status(self) -> VehicleStatus:
        """The commander's state for HEARTBEAT / HOME_POSITION (sitl_mock.io.runner.Sim._status, no mission)."""
        ap = self.autopilot
        nav = ap.nav
        return VehicleStatus(base_mode=ap.base_mode, custom_mode=ap.mode.custom_mode,
                             system_status=ap.system_status, landed_state=int(ap.landed_state),
                             home_lla=nav.home_lla(), home_ned=tuple(float(v) for v in nav.home_ned))  # type: ignore[arg-type]

    def observations(self, sample: TelemetrySample, schedule_us: int | None = None) -> Observations | None:
        """What the companion decodes from this tick's datagram; None without ATTITUDE_QUATERNION
        (no agent step this tick). ``schedule_us`` as in ``VehicleNode.send_tick``."""
        ids = self.telemetry.due(sample.t_us if schedule_us is None else schedule_us)
        st = self.status() if not STATUS_IDS.isdisjoint(ids) else None
        obs = Observations()
        obs.acks, self._pending_acks = self._pending_acks, []
        ticked = False
        for mid in ids:
            if mid not in DECODED_IDS:
                continue
            decode_into(obs, self.telemetry.build(mid, sample, st))  # type: ignore[arg-type]
            ticked = ticked or mid == MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
        if self.wire_float32:
            _round_obs_f32(obs)
        return obs if ticked else None

    # ------------------------------------------------------------------ companion -> vehicle
    def _from_companion(self, msg: Any) -> Any:
        msg._header = MAV.MAVLink_header(msg.id, srcSystem=self.sysid, srcComponent=COMPID_ONBOARD_COMPUTER)
        return msg

    def command(self, cmd: SendCommand, t_s: float) -> None:
        """A COMMAND_LONG from the companion, handled at sim time ``t_s``; its ACK is queued."""
        p = [f32(v) for v in cmd.params] if self.wire_float32 else list(cmd.params)
        msg = self._from_companion(MAV.MAVLink_command_long_message(self.sysid, COMPID_AUTOPILOT, cmd.command, 0, *p))
        for reply in self.autopilot.handle(msg, t_s):
            if reply.get_type() == "COMMAND_ACK":
                self._pending_acks.append((reply.command, reply.result))

    def setpoint(self, target: AttitudeTarget, time_boot_ms: int, t_s: float) -> None:
        """The companion's SET_ATTITUDE_TARGET (companion.link.vehicle_link's encoding) at sim time ``t_s``."""
        cv = f32 if self.wire_float32 else float
        q = [cv(v) for v in target.quat_wxyz]
        if target.body_rates_frd_rad_s is None:
            mask, rates = int(ATTITUDE_AND_THRUST), [0.0, 0.0, 0.0]
        else:
            mask, rates = 0, [cv(r) for r in target.body_rates_frd_rad_s]
        msg = self._from_companion(MAV.MAVLink_set_attitude_target_message(
            time_boot_ms, self.sysid, COMPID_AUTOPILOT, mask, q, *rates, cv(target.thrust_norm)))
        self.autopilot.handle(msg, t_s)

    def update(self, t_s: float, view: VehicleView) -> ControlCommand:
        """The commander's tick (failsafes, landed state) and the setpoint for the flight controller."""
        return self.autopilot.update(t_s, view)

"""The per-UAV companion process: link → estimator → controller → setpoint, on vehicle time.

One control step per vehicle ATTITUDE_QUATERNION (the mock's lockstep tick; 50 Hz on
PX4's onboard link). Each step answers with exactly one SET_ATTITUDE_TARGET stamped with
that message's time_boot_ms, which is also how the mock's lockstep clock recognises us.
"""

from __future__ import annotations

import csv
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from companion.core.estimator import EstimatorConfig, TranslationEstimator
from companion.core.position_control import (
    PositionGains,
    Reference,
    min_jerk_segment,
    position_control_step,
)
from companion.core.quad_mapping import (
    attitude_from_force,
    matrix_from_quat_wxyz,
    thrust_to_normalized,
    yaw_from_quat_wxyz,
)
from companion.link.connection import LinkError, open_connection, parse_connection, wait_vehicle_heartbeat
from companion.link.offboard import FlightSequence, Phase, SequenceConfig, VehicleStatus
from companion.link.tlog import TlogWriter
from companion.link.vehicle_link import VehicleLink
from companion.link.wire import (
    COMPID_ONBOARD_COMPUTER,
    MODE_FLAG_SAFETY_ARMED,
    MODE_LAND,
    MODE_OFFBOARD,
    Px4Mode,
)
from companion.units import MS_PER_S

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_NO_VEHICLE = 3

MAX_CONTROL_DT_S = 0.1
"""Longest step the outer loop integrates over (a gap in ticks is not integrated whole)."""


@dataclass(frozen=True)
class CompanionConfig:
    connect: str = "udpin:0.0.0.0:14540"
    vehicle_sysid: int | None = None
    """Fly only this vehicle; None = the first autopilot heard."""
    altitude_m: float = 5.0
    """Target height above the start point (positive up)."""
    climb_rate_m_s: float = 1.0
    """Mean climb rate of the take-off profile."""
    hold_s: float | None = None
    """Hover this long (vehicle time) then land; None = until stopped."""
    heartbeat_timeout_s: float = 10.0
    link_timeout_s: float = 5.0
    """Wall time without any vehicle message before the link counts as lost."""
    hover_throttle: float | None = None
    """None = read MPC_THR_HOVER from the vehicle (the right thing on a real PX4)."""
    mass_kg: float = 1.3
    """Airframe mass (the paper's UAV)."""
    gains: PositionGains = field(default_factory=PositionGains)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    sequence: SequenceConfig = field(default_factory=SequenceConfig)
    log_csv: Path | None = None
    tlog: Path | None = None
    mission_file: Path | None = None
    """Mission YAML: origin and controller parameters; the schedule itself is downloaded
    from the vehicle (as on a real Pixhawk) and checked against this file."""


class Companion:
    """Wires the link, the estimator, the flight sequence and the position controller."""

    def __init__(self, config: CompanionConfig, report: Callable[[str], None]) -> None:
        self.cfg = config
        self.report = report
        self.stop_event = threading.Event()

    def run(self) -> int:
        cfg = self.cfg
        spec = parse_connection(cfg.connect)
        conn = open_connection(spec, source_system=cfg.vehicle_sysid or 1, source_component=COMPID_ONBOARD_COMPUTER)
        try:
            return self._run(conn)
        finally:
            conn.close()

    def _run(self, conn) -> int:  # type: ignore[no-untyped-def]
        cfg = self.cfg
        self.report(f"waiting for a vehicle heartbeat on {cfg.connect} ...")
        ident = wait_vehicle_heartbeat(conn, cfg.heartbeat_timeout_s, cfg.vehicle_sysid)
        conn.mav.srcSystem = ident.sysid
        tlog = TlogWriter(cfg.tlog) if cfg.tlog is not None else None
        try:
            return self._fly(conn, ident, VehicleLink(conn, ident.sysid, tlog))
        finally:
            if tlog is not None:
                tlog.close()

    def _fly(self, conn, ident, link: VehicleLink) -> int:  # type: ignore[no-untyped-def]
        cfg = self.cfg
        self.report(f"vehicle sysid {ident.sysid} found (autopilot {ident.autopilot})")
        hover = cfg.hover_throttle
        if hover is None:
            hover = link.read_param("MPC_THR_HOVER")
            self.report(f"MPC_THR_HOVER = {hover:.3f} (from vehicle)")
        if cfg.mission_file is not None:
            fetch_own_schedule(conn, ident.sysid, cfg.mission_file, self.report)
        loop = ControlLoop(cfg, hover, link, self.report)
        return loop.run(self.stop_event)


class MissionFetchError(Exception):
    """The vehicle's mission could not be read or does not fit the mission file."""


def fetch_own_schedule(conn, sysid: int, mission_file: Path, report: Callable[[str], None]):  # type: ignore[no-untyped-def]
    """Download this vehicle's mission over the onboard link and decode it to a schedule.

    The mission file gives the origin (to decode global items to local NED) and the
    controller's parameters; the items come from the vehicle. A schedule that differs
    from the file's entry for this sysid is reported, and the vehicle's copy wins (it is
    what the operator uploaded to this vehicle).
    """
    from mission.items import ItemsError, items_to_schedule
    from mission.model import load_mission
    from mission.protocol import ProtocolConfig
    from mission.source import MissionError
    from mission.transfer import TransferError, download

    try:
        mission = load_mission(mission_file)
    except MissionError as exc:
        raise MissionFetchError(str(exc).splitlines()[0]) from None
    try:
        items = download(conn, sysid, ProtocolConfig())
    except TransferError as exc:
        raise MissionFetchError(f"cannot read the mission of vehicle {sysid}: {exc}") from None
    if not items:
        raise MissionFetchError(
            f"vehicle {sysid} holds no mission; upload one first: mission upload {mission_file}")
    try:
        schedule = items_to_schedule(items, mission.origin)
    except ItemsError as exc:
        raise MissionFetchError(f"vehicle {sysid} holds a mission that is not a swarm schedule: {exc}") from None
    mine = next((v for v in mission.vehicles if v.sysid == sysid), None)
    same = mine is not None and _same_schedule(schedule.hops, mine.hops)
    report(
        f"mission: {len(schedule.hops)} hops downloaded from vehicle {sysid}, "
        f"{schedule.hops[0].depart_s:.1f}-{schedule.hops[-1].arrive_s:.1f} s; "
        + (f"matches {mission_file}" if same else f"DIFFERS from {mission_file} (flying the vehicle's copy)")
    )
    return schedule


def _same_schedule(a, b, tol_m: float = 0.05, tol_s: float = 0.01) -> bool:  # type: ignore[no-untyped-def]
    """Same hops within the item encoding's resolution (degE7 ≈ 1 cm, times in ms)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if abs(x.depart_s - y.depart_s) > tol_s or abs(x.arrive_s - y.arrive_s) > tol_s:
            return False
        if np.max(np.abs(np.subtract(x.target.pos_ned_m, y.target.pos_ned_m))) > tol_m:
            return False
    return True


class ControlLoop:
    """The message loop; one control step per ATTITUDE_QUATERNION."""

    def __init__(self, cfg: CompanionConfig, hover_throttle: float, link: VehicleLink,
                 report: Callable[[str], None]) -> None:
        self.cfg = cfg
        self.hover = hover_throttle
        self.link = link
        self.report = report
        self.seq = FlightSequence(cfg.sequence)
        self.est = TranslationEstimator(cfg.estimator)
        self.status = VehicleStatus(mode=None, armed=False)
        self.integral = np.zeros(3)
        self.takeoff_from: np.ndarray | None = None
        self.home_ned_m: np.ndarray | None = None
        """Home (HOME_POSITION x, y, z): the ground the take-off height is measured from."""
        self.yaw_hold: float | None = None
        self.last_phase = self.seq.phase
        self._last_report_s = -1e9
        self._writer = None
        self._log_file = None
        self._accel_frd: np.ndarray | None = None
        self._hold_ref: Reference | None = None
        self._R_ned_frd: np.ndarray | None = None
        self._last_tick_s: float | None = None

    def run(self, stop_event: threading.Event) -> int:
        cfg = self.cfg
        if cfg.log_csv is not None:
            self._log_file = cfg.log_csv.open("w", newline="")
            self._writer = csv.writer(self._log_file)
            self._writer.writerow(
                ["t_s", "phase", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
                 "ref_x_m", "ref_y_m", "ref_z_m", "thrust_norm", "qw", "qx", "qy", "qz"]
            )
        last_msg_wall = time.monotonic()
        last_hb_wall = 0.0
        stop_wall: float | None = None
        try:
            while True:
                now_wall = time.monotonic()
                if stop_event.is_set() and stop_wall is None:
                    stop_wall = now_wall
                    self.seq.request_stop()
                    self.report("stop requested: asking the vehicle to land")
                if stop_wall is not None and now_wall - stop_wall > 3.0:
                    self.report("vehicle did not confirm LAND within 3 s; leaving it to its failsafe")
                    return EXIT_OK
                if now_wall - last_hb_wall >= 1.0:
                    self.link.send_heartbeat()
                    last_hb_wall = now_wall
                msg = self.link.recv(0.2)
                if msg is None:
                    if time.monotonic() - last_msg_wall > cfg.link_timeout_s:
                        self.report(f"lost the vehicle: no message for {cfg.link_timeout_s:.0f} s")
                        return EXIT_NO_VEHICLE
                    continue
                last_msg_wall = time.monotonic()
                done = self._handle(msg)
                if done is not None:
                    return done
                if stop_wall is not None and self.status.mode == MODE_LAND:
                    self.report("vehicle is in AUTO.LAND; companion exiting")
                    return EXIT_OK
        finally:
            if self._log_file is not None:
                self._log_file.close()

    def _handle(self, msg) -> int | None:  # type: ignore[no-untyped-def]
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            try:
                mode = Px4Mode.from_custom_mode(msg.custom_mode)
            except ValueError:
                mode = None
            self.status = VehicleStatus(mode=mode, armed=bool(msg.base_mode & MODE_FLAG_SAFETY_ARMED))
        elif mtype == "HIGHRES_IMU":
            self._propagate(msg.time_usec / 1e6)
            self._accel_frd = np.array([msg.xacc, msg.yacc, msg.zacc])
        elif mtype == "LOCAL_POSITION_NED":
            self._propagate(msg.time_boot_ms / MS_PER_S)
            self.est.update_position_velocity(
                msg.time_boot_ms / MS_PER_S,
                np.array([msg.x, msg.y, msg.z]), np.array([msg.vx, msg.vy, msg.vz]),
            )
        elif mtype == "HOME_POSITION":
            self.home_ned_m = np.array([msg.x, msg.y, msg.z])
        elif mtype == "COMMAND_ACK":
            self.seq.on_command_ack(msg.command, msg.result)
        elif mtype == "ATTITUDE_QUATERNION":
            return self._tick(msg)
        return None

    def _tick(self, msg) -> int | None:  # type: ignore[no-untyped-def]
        t_s = msg.time_boot_ms / MS_PER_S
        q = np.array([msg.q1, msg.q2, msg.q3, msg.q4])
        self._propagate(t_s)
        self._R_ned_frd = matrix_from_quat_wxyz(q)
        for cmd in self.seq.step(t_s, self.status):
            self.link.send_command(cmd)
        if self.seq.phase is not self.last_phase:
            self.report(f"t={t_s:7.2f}s {self.seq.phase.value}" + (f": {self.seq.reason}" if self.seq.reason else ""))
            self.last_phase = self.seq.phase
        phase = self.seq.phase
        if phase is Phase.FAILED:
            return EXIT_FAILED
        if phase in (Phase.DONE, Phase.YIELDED):
            return EXIT_OK

        yaw_now = yaw_from_quat_wxyz(q)
        if self.seq.commanding and self.est.initialized:
            est = self.est.estimate()
            if self.takeoff_from is None:
                self.takeoff_from = est.pos_ned_m.copy()
                self.yaw_hold = yaw_now
                self.integral = np.zeros(3)
            ref = self._reference(t_s)
            # integrate over the vehicle-clock time since the last tick (bounded against gaps)
            dt = min(max(t_s - self._last_tick_s, 0.0), MAX_CONTROL_DT_S) if self._last_tick_s is not None else 0.0
            cmd, self.integral = position_control_step(
                est.pos_ned_m, est.vel_ned_m_s, ref, self.integral, dt, self.cfg.mass_kg, self.cfg.gains
            )
            quat, thrust = cmd.quat_wxyz, thrust_to_normalized(cmd.thrust_n, self.cfg.mass_kg, self.hover)
            self._log(t_s, est, ref, thrust, quat)
            self._maybe_status(t_s, est.pos_ned_m, ref)
            hold = self.cfg.hold_s
            if hold is not None and self.seq.flying_since_s is not None:
                if t_s - self.seq.flying_since_s > self._climb_time_s() + hold:
                    self.seq.request_stop()
        else:
            # Idle setpoint: level at the current heading, zero thrust (proof of life).
            quat, thrust = attitude_from_force(np.array([0.0, 0.0, -1.0]), yaw_now)[0], 0.0
        self._last_tick_s = t_s
        self.link.send_attitude_target(msg.time_boot_ms, quat, thrust)
        return None

    def _propagate(self, t_s: float) -> None:
        """Predict the estimate forward to ``t_s`` with the latest specific force and attitude."""
        if self._accel_frd is not None and self._R_ned_frd is not None:
            self.est.predict(t_s, self._accel_frd, self._R_ned_frd)

    def _climb_time_s(self) -> float:
        return max(self.cfg.altitude_m / self.cfg.climb_rate_m_s, 1.0)

    def _reference(self, t_s: float) -> Reference:
        assert self.takeoff_from is not None and self.seq.flying_since_s is not None
        if self.seq.phase is Phase.LANDING:
            if self._hold_ref is None:  # freeze where the reference is when the stop comes
                last = self._reference_flying(t_s)
                self._hold_ref = Reference(pos_ned_m=last.pos_ned_m, yaw_rad=last.yaw_rad)
            return self._hold_ref
        return self._reference_flying(t_s)

    def _reference_flying(self, t_s: float) -> Reference:
        assert self.takeoff_from is not None and self.seq.flying_since_s is not None
        start = self.takeoff_from
        goal = start.copy()
        # Height above home, as PX4 measures take-off altitude; before any HOME_POSITION,
        # above the estimated start (which carries the filter's start-up error).
        ground_z = self.home_ned_m[2] if self.home_ned_m is not None else start[2]
        goal[2] = ground_z - self.cfg.altitude_m
        p, v, a = min_jerk_segment(start, goal, self._climb_time_s(), t_s - self.seq.flying_since_s)
        return Reference(pos_ned_m=p, vel_ned_m_s=v, acc_ned_m_s2=a, yaw_rad=float(self.yaw_hold or 0.0))

    def _log(self, t_s, est, ref, thrust, quat) -> None:  # type: ignore[no-untyped-def]
        if self._writer is None:
            return
        self._writer.writerow(
            [f"{t_s:.3f}", self.seq.phase.name, *(f"{v:.4f}" for v in est.pos_ned_m),
             *(f"{v:.4f}" for v in est.vel_ned_m_s), *(f"{v:.4f}" for v in ref.pos_ned_m),
             f"{thrust:.4f}", *(f"{v:.5f}" for v in quat)]
        )

    def _maybe_status(self, t_s: float, pos_ned_m: np.ndarray, ref: Reference) -> None:
        if t_s - self._last_report_s >= 5.0:
            self._last_report_s = t_s
            ground_z = self.home_ned_m[2] if self.home_ned_m is not None else 0.0
            ours = self.status.mode == MODE_OFFBOARD
            target = f"ref {ground_z - ref.pos_ned_m[2]:5.2f} m" if ours else (
                self.status.mode.name if self.status.mode else "vehicle mode unknown")
            self.report(
                f"t={t_s:7.2f}s alt={ground_z - pos_ned_m[2]:5.2f} m ({target}) "
                f"pos N={pos_ned_m[0]:6.2f} E={pos_ned_m[1]:6.2f}"
            )


__all__ = ["Companion", "CompanionConfig", "LinkError", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_NO_VEHICLE"]

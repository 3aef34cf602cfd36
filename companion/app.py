"""The per-UAV companion process: the pump around the pure agent (companion.agent).

link decodes -> ``Agent.step`` -> link encodes, plus supervision (link loss, Ctrl-C, the
swarm bus, logs). A vehicle silent for ``link_timeout_s`` is reported lost once and the
pump keeps listening (each loop iteration waits at most 50 ms, so a stop request is still
heard); when the vehicle is heard again it says so, and the agent goes by the vehicle's
mode as ever: a vehicle whose offboard-loss failsafe took it out of OFFBOARD is yielded to
until an operator switches it back. ``exit_on_link_loss_s`` restores giving up (exit 3). One step per vehicle ATTITUDE_QUATERNION (the mock's lockstep tick; 50 Hz
on PX4's onboard link); each step answers with exactly one SET_ATTITUDE_TARGET stamped
with that message's time_boot_ms, which is also how the mock's lockstep clock recognises
us. The pump holds no flight logic: everything that decides is in the agent.
"""

from __future__ import annotations

import csv
import math
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from companion.agent import Agent, Observations, Status
from companion.config import FlightConfig, from_mission
from companion.link.connection import LinkError, open_connection, parse_connection, wait_vehicle_heartbeat
from companion.link.offboard import SequenceConfig, VehicleStatus
from companion.link.plausibility import InputGate
from companion.link.signing import SigningGuard, SigningKey, sign_mavfile
from companion.link.swarm_bus import DEFAULT_SWARM, SwarmBus, parse_swarm
from companion.link.tlog import TlogWriter
from companion.link.vehicle_link import VehicleLink
from companion.link.wire import COMPID_ONBOARD_COMPUTER, MODE_FLAG_SAFETY_ARMED, MODE_LAND, Px4Mode
from companion.units import MS_PER_S

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_NO_VEHICLE = 3

MAX_DRAIN = 500
"""Most messages handled before a step (a 1 s backlog of PX4's onboard streams is ~300)."""

UNUSED_STREAMS = (33, 331, 30, 141, 74, 83, 85)
"""Streams PX4 sends on the onboard link at 10 Hz or more (mavlink_main.cpp
streams_mode_onboard) that nothing here reads, switched off at connect with
SET_MESSAGE_INTERVAL -1 as real companions do: GLOBAL_POSITION_INT 50 Hz, ODOMETRY 30,
ATTITUDE 100, ALTITUDE 10, VFR_HUD 10, ATTITUDE_TARGET 10, POSITION_TARGET_LOCAL_NED 10.
The companion estimates from HIGHRES_IMU, ATTITUDE_QUATERNION and LOCAL_POSITION_NED; the
slow status streams (1-5 Hz) stay on."""


@dataclass(frozen=True)
class CompanionConfig:
    connect: str = "udpin:0.0.0.0:14540"
    vehicle_sysid: int | None = None
    """Fly only this vehicle; None = the first autopilot heard (a mission needs it known)."""
    mission_file: Path | None = None
    """Mission YAML: origin, controller, airframe; the schedule itself is downloaded from
    the vehicle (as on a real Pixhawk) and checked against this file. None: the hover job."""
    swarm: str = DEFAULT_SWARM
    gp_mode: str | None = None
    """'off', 'on', 'at=SECONDS'; None = the mission's gp.switch_on_s."""
    camera: bool = True
    model_mass_kg: float | None = None
    """Override the airframe mass the controller assumes (a deliberate model error)."""
    start_utc_s: float | None = None
    sync_refit: bool = False
    altitude_m: float = 5.0
    """Hover job: height above home [m]."""
    hold_s: float | None = None
    """Hover job: hold this long at the height, then land; None = until stopped."""
    heartbeat_timeout_s: float = 10.0
    link_timeout_s: float = 5.0
    """Wall time without any vehicle message before the link counts as lost (reported once)."""
    exit_on_link_loss_s: float | None = None
    """Exit (EXIT_NO_VEHICLE) after this much wall time without a vehicle message; None: never,
    keep listening (a field companion: the radio may come back, and the vehicle's own
    offboard-loss failsafe flies it meanwhile)."""
    hover_throttle: float | None = None
    """None = read MPC_THR_HOVER from the vehicle (the right thing on a real PX4)."""
    sequence: SequenceConfig = field(default_factory=SequenceConfig)
    log_csv: Path | None = None
    tlog: Path | None = None
    live: bool = False
    """Rich live status screen (a terminal); otherwise plain lines."""
    signing_key: SigningKey | None = None
    """MAVLink 2 signing of the vehicle link and the swarm bus (companion.link.signing)."""


class MissionFetchError(Exception):
    """The vehicle's mission could not be read or does not fit the mission file."""


def fetch_own_schedule(conn, sysid: int, mission, mission_file: Path, report: Callable[[str], None]):  # type: ignore[no-untyped-def]
    """Download this vehicle's mission over the onboard link and decode it to a schedule.

    The mission file gives the origin (to decode global items to local NED) and the
    controller's parameters; the items come from the vehicle. A schedule that differs
    from the file's entry for this sysid is reported, and the vehicle's copy wins (it is
    what the operator uploaded to this vehicle).
    """
    from mission.items import ItemsError, items_to_schedule
    from mission.protocol import ProtocolConfig
    from mission.transfer import TransferError, download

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


def hover_schedule(home_local_ned_m: np.ndarray, yaw_deg: float, altitude_m: float, hold_s: float | None):  # type: ignore[no-untyped-def]
    """The hover job as a one-hop schedule: hold ``altitude_m`` above home for ``hold_s``."""
    from mission.items import Schedule
    from mission.model import Hop, Pose

    p = (float(home_local_ned_m[0]), float(home_local_ned_m[1]), float(home_local_ned_m[2]) - altitude_m)
    pose = Pose(p, yaw_deg)
    hold = 1e9 if hold_s is None else hold_s
    return Schedule(start=pose, hops=(Hop(0, 0.0, hold, pose, pose, 0.0, "hover"),))


CSV_COLUMNS = (
    "t_s", "t_mission_s", "phase", "mode", "armed", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "yaw_deg",
    "pos_std_m", "ref_x_m", "ref_y_m", "ref_z_m", "goal_x_m", "goal_y_m", "goal_z_m", "hop", "psi", "G",
    "camera_cost", "gamma", "n_neighbours", "nearest_sysid", "nearest_m", "stale_neighbours", "thrust_norm",
    "qw_sp", "qx_sp", "qy_sp", "qz_sp", "qw_law", "qx_law", "qy_law", "qz_law", "yaw_sp_deg", "tilt_limited", "gp_on", "gp_points",
    *(f"gp_mu_{k}" for k in ("wx", "wy", "wz", "ax", "ay", "az")),
    *(f"gp_sigma_{k}" for k in ("wx", "wy", "wz", "ax", "ay", "az")), "gp_bound_cg",
    "rejected_input", "rejected_measurements", "step_cpu_ms",
)


def csv_row(s: Status, step_cpu_ms: float = math.nan) -> list[str]:
    """One internals row; ``step_cpu_ms`` the CPU time of the agent step that produced it (the pump's
    thread, so neither the GP refit thread nor time the process waited for a core counts)."""
    def f(v: float, n: int = 4) -> str:
        return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{n}f}"
    return [f(s.t_s, 3), f(s.t_mission_s, 3), s.phase, s.vehicle_mode, str(int(s.armed)),
            *(f(v) for v in s.pos_ned_m), *(f(v) for v in s.vel_ned_m_s), f(s.yaw_deg, 2), f(s.pos_std_m),
            *(f(v) for v in s.ref_ned_m), *(f(v) for v in s.goal_ned_m), str(s.hop), f(s.psi, 6), f(s.G, 6),
            f(s.camera_cost, 5), f(s.gamma, 6), str(s.n_neighbours), str(s.nearest_sysid),
            f(s.nearest_m if math.isfinite(s.nearest_m) else math.nan, 3), str(s.stale_neighbours),
            f(s.thrust_norm), *(f(v, 5) for v in s.quat_sp), *(f(v, 5) for v in s.quat_law), f(s.yaw_sp_deg, 2), str(int(s.tilt_limited)),
            str(int(s.gp_on)), str(s.gp_points), *(f(v, 5) for v in s.gp_mean), *(f(v, 5) for v in s.gp_std),
            f(s.gp_bound_cg, 4), str(s.rejected_input), str(s.rejected_measurements), f(step_cpu_ms, 3)]


def decode_into(o: Observations, msg, gate: InputGate | None = None) -> bool:  # type: ignore[no-untyped-def]
    """Add one vehicle message to the observations of the coming tick (the pump's decoding,
    also used by bench/bench_companion.py to replay a tlog). With ``gate``, a message it
    finds implausible (companion.link.plausibility) is counted there and left out: False."""
    if gate is not None and not gate.check(msg):
        return False
    mtype = msg.get_type()
    if mtype == "HEARTBEAT":
        try:
            mode = Px4Mode.from_custom_mode(msg.custom_mode)
        except ValueError:
            mode = None
        o.status = VehicleStatus(mode=mode, armed=bool(msg.base_mode & MODE_FLAG_SAFETY_ARMED))
    elif mtype == "HIGHRES_IMU":
        o.imu.append((msg.time_usec / 1e6, np.array([msg.xgyro, msg.ygyro, msg.zgyro]),
                      np.array([msg.xacc, msg.yacc, msg.zacc])))
    elif mtype == "LOCAL_POSITION_NED":
        o.position.append((msg.time_boot_ms / MS_PER_S, np.array([msg.x, msg.y, msg.z]),
                           np.array([msg.vx, msg.vy, msg.vz])))
    elif mtype == "HOME_POSITION":
        o.home = (np.array([msg.x, msg.y, msg.z]), (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3))
    elif mtype == "SYSTEM_TIME":
        if msg.time_unix_usec > 0:  # PX4 sends 0 until it has a UTC source
            o.system_time = (msg.time_boot_ms / MS_PER_S, msg.time_unix_usec / 1e6)
    elif mtype == "COMMAND_ACK":
        o.acks.append((msg.command, msg.result))
    elif mtype == "ATTITUDE_QUATERNION":
        o.attitude.append((msg.time_boot_ms / MS_PER_S, np.array([msg.q1, msg.q2, msg.q3, msg.q4])))
    return True


class Companion:
    """Wires the link, the swarm bus and the agent; supervises."""

    def __init__(self, config: CompanionConfig, report: Callable[[str], None],
                 on_status: Callable[[Status, dict], None] | None = None) -> None:
        self.cfg = config
        self.report = report
        self.on_status = on_status
        self.stop_event = threading.Event()

    def run(self) -> int:
        cfg = self.cfg
        spec = parse_connection(cfg.connect)
        mission = None
        if cfg.mission_file is not None:
            from mission.model import load_mission
            from mission.source import MissionError
            try:
                mission = load_mission(cfg.mission_file)
            except MissionError as exc:
                raise MissionFetchError(str(exc).splitlines()[0]) from None
        conn = open_connection(spec, source_system=cfg.vehicle_sysid or 1, source_component=COMPID_ONBOARD_COMPUTER)
        self.link_guard: SigningGuard | None = None
        if cfg.signing_key is not None:
            self.link_guard = sign_mavfile(conn, cfg.signing_key)
            self.report(f"MAVLink 2 signing on (key id {cfg.signing_key.fingerprint})")
        try:
            self.report(f"waiting for a vehicle heartbeat on {cfg.connect} ...")
            try:
                ident = wait_vehicle_heartbeat(conn, cfg.heartbeat_timeout_s, cfg.vehicle_sysid)
            except LinkError as exc:
                raise LinkError(f"{exc}{self.link_guard.hint() if self.link_guard else ''}") from None
            conn.mav.srcSystem = ident.sysid
            tlog = TlogWriter(cfg.tlog) if cfg.tlog is not None else None
            try:
                return self._fly(conn, ident, VehicleLink(conn, ident.sysid, tlog), mission)
            finally:
                if tlog is not None:
                    tlog.close()
        finally:
            conn.close()

    def _flight_config(self, mission, sysid: int) -> FlightConfig:  # type: ignore[no-untyped-def]
        from dataclasses import replace
        cfg = self.cfg
        if mission is None:
            fc = FlightConfig()
        else:
            fc = from_mission(mission, sysid, camera=cfg.camera, gp_mode=cfg.gp_mode, mass_kg=cfg.model_mass_kg)
        return replace(fc, mission=replace(fc.mission, start_utc_s=cfg.start_utc_s),
                       learner=replace(fc.learner, sync_refit=cfg.sync_refit))

    def _fly(self, conn, ident, link: VehicleLink, mission) -> int:  # type: ignore[no-untyped-def]
        cfg = self.cfg
        self.report(f"vehicle sysid {ident.sysid} found (autopilot {ident.autopilot})")
        if mission is not None and ident.sysid not in mission.sysids:
            raise MissionFetchError(f"vehicle sysid {ident.sysid} is not in {cfg.mission_file} (sysids {list(mission.sysids)})")
        hover = cfg.hover_throttle
        if hover is None:
            hover = link.read_param("MPC_THR_HOVER")
            self.report(f"MPC_THR_HOVER = {hover:.3f} (from vehicle)")
        for msgid in UNUSED_STREAMS:  # nothing reads them; decoding them cost a third of a tick
            link.set_message_interval(msgid, -1)
        fc = self._flight_config(mission, ident.sysid)
        schedule = None
        if mission is not None:
            schedule = fetch_own_schedule(conn, ident.sysid, mission, cfg.mission_file, self.report)
        bus = None
        if mission is not None and len(mission.sysids) > 1:
            bus = SwarmBus(parse_swarm(cfg.swarm), ident.sysid, mission.sysids, cfg.signing_key)
            self.report(f"swarm bus {cfg.swarm}: peers {list(bus.peers)}")
        gate = InputGate(autopilot=ident.autopilot, vehicle_type=ident.vehicle_type)
        try:
            return Pump(self, link, bus, mission, schedule, hover, fc, gate).run()
        finally:
            if bus is not None:
                bus.close()


class Pump:
    """The message loop: decode into Observations, one agent step per ATTITUDE_QUATERNION."""

    def __init__(self, comp: Companion, link: VehicleLink, bus: SwarmBus | None, mission, schedule,  # type: ignore[no-untyped-def]
                 hover: float, fc: FlightConfig, gate: InputGate | None = None) -> None:
        self.comp, self.link, self.bus = comp, link, bus
        self.gate = gate or InputGate()
        self.mission, self.schedule, self.hover, self.fc = mission, schedule, hover, fc
        self.agent: Agent | None = None
        self.obs = Observations()
        self.rates: dict[str, int] = {}
        self._last_phase = ""
        self._last_report = -1e9
        self.skipped_ticks = 0
        self.link_lost_at: float | None = None  # wall (monotonic) time of the last message before a loss
        self.link_losses = 0
        self.longest_loss_s = 0.0

    def _make_agent(self, home_local: np.ndarray) -> None:
        c = self.comp.cfg
        if self.mission is None:
            schedule = hover_schedule(home_local, 0.0, c.altitude_m, c.hold_s)
            origin, sysids = None, (self.link.sysid,)
        else:
            o = self.mission.origin
            schedule, origin, sysids = self.schedule, (o.lat_deg, o.lon_deg, o.alt_m), self.mission.sysids
        self.agent = Agent(self.link.sysid, schedule, sysids, origin, self.hover, self.fc, sequence=c.sequence)

    def run(self) -> int:
        c = self.comp.cfg
        log_file = c.log_csv.open("w", newline="") if c.log_csv is not None else None
        writer = csv.writer(log_file) if log_file is not None else None
        if writer is not None:
            writer.writerow(CSV_COLUMNS)
        last_msg_wall = time.monotonic()
        last_hb_wall = 0.0
        stop_wall: float | None = None
        try:
            while True:
                now = time.monotonic()
                if self.comp.stop_event.is_set() and stop_wall is None:
                    stop_wall = now
                    if self.agent is not None:
                        self.agent.request_stop()
                    self.comp.report("stop requested: asking the vehicle to land")
                if stop_wall is not None and (self.agent is None or now - stop_wall > 3.0):
                    if self.agent is not None:
                        self.comp.report("vehicle did not confirm LAND within 3 s; leaving it to its failsafe")
                    return EXIT_OK
                if now - last_hb_wall >= 1.0:
                    self.link.send_heartbeat()
                    last_hb_wall = now
                if self.bus is not None:
                    got = self.bus.poll()
                    self.obs.neighbours.extend(got.reports)
                    self.obs.proposals.update(got.proposals)
                msg = self.link.recv(0.05)
                if msg is None:
                    silent_s = time.monotonic() - last_msg_wall
                    if self.link_lost_at is None and silent_s > c.link_timeout_s:
                        self._link_lost(last_msg_wall)
                    if c.exit_on_link_loss_s is not None and silent_s > c.exit_on_link_loss_s:
                        self.comp.report(f"no vehicle message for {c.exit_on_link_loss_s:g} s; companion exiting")
                        return EXIT_NO_VEHICLE
                    continue
                # Drain what is already waiting, then step once on the newest tick: a
                # companion that fell behind (a loaded computer, real time) answers the
                # latest telemetry instead of working through a growing backlog of stale
                # ticks. In lockstep only one tick is ever waiting, so nothing changes there.
                # Only messages the input gate accepts count: as a tick, and as a sign of
                # life of the link (a stream of spoofed frames does not keep a lost link alive).
                tick = None
                for _ in range(MAX_DRAIN):
                    if self._handle(msg):
                        last_msg_wall = time.monotonic()
                        if self.link_lost_at is not None:
                            self._link_back(last_msg_wall)
                        if msg.get_type() == "ATTITUDE_QUATERNION":
                            if tick is not None:
                                self.skipped_ticks += 1
                            tick = msg
                    msg = self.link.recv(0.0)
                    if msg is None:
                        break
                code = self._tick(tick, writer) if tick is not None else None
                if code is not None:
                    return code
                if stop_wall is not None and self.agent is not None and self.agent.status.mode == MODE_LAND:
                    self.comp.report("vehicle is in AUTO.LAND; companion exiting")
                    return EXIT_OK
        finally:
            if log_file is not None:
                log_file.close()
            if self.link_losses:
                self.comp.report(f"vehicle link: lost {self.link_losses} time(s), longest {self.longest_loss_s:.1f} s"
                                 + (" (still lost)" if self.link_lost_at is not None else ""))
            self.comp.report(f"rejected input: {self.rejected_summary()}")
            if self.agent is not None:
                self.agent.close()

    def _link_lost(self, last_msg_wall: float) -> None:
        """Once per loss: say so, and keep listening (module docstring of companion.agent, Faults)."""
        c = self.comp.cfg
        self.link_lost_at = last_msg_wall
        self.link_losses += 1
        self.comp.report(f"vehicle link LOST: no message for {c.link_timeout_s:g} s; listening for it (the vehicle's "
                         "offboard-loss failsafe flies it; back in OFFBOARD only when told)"
                         + (f"; exiting after {c.exit_on_link_loss_s:g} s without one" if c.exit_on_link_loss_s is not None
                            else ""))

    def _link_back(self, now: float) -> None:
        assert self.link_lost_at is not None
        silent_s = now - self.link_lost_at
        self.longest_loss_s = max(self.longest_loss_s, silent_s)
        self.link_lost_at = None
        phase = self.agent.phase.value if self.agent is not None else "preflight"
        self.comp.report(f"vehicle link BACK after {silent_s:.1f} s without a message (the companion was in {phase}; "
                         "it goes by the vehicle's mode: out of OFFBOARD it yields)")

    def rejected_summary(self) -> str:
        """What was refused, by reason: link (unparsable, other source), input gate, EKF."""
        lc = self.link.counters
        parts = [f"bad_frames {lc.bad_frames}", f"other_source {lc.other_source}"]
        parts += [f"{k} {v}" for k, v in sorted(self.gate.counts.items())]
        guard = getattr(self.comp, "link_guard", None)
        if guard is not None:
            parts += [f"link_{k} {v}" for k, v in guard.rejected.items()]
        if guard is not None and self.bus is not None:
            parts += [f"bus_{k} {getattr(self.bus.counters, k)}" for k in guard.rejected]
        if self.agent is not None:
            ekf = self.agent.ekf.counters
            parts += [f"ekf_{k} {v}" for k, v in ekf.__dict__.items() if k.startswith(("rejected", "gate_", "restarts"))
                      or k.endswith("_gated")]
        return ", ".join(parts)

    def _handle(self, msg) -> bool:  # type: ignore[no-untyped-def]
        """Decode one message from the vehicle's sysid; False if the input gate refused it."""
        mtype = msg.get_type()
        if not decode_into(self.obs, msg, self.gate):
            return False
        self.rates[mtype] = self.rates.get(mtype, 0) + 1
        if mtype == "HOME_POSITION" and self.agent is None:
            self._make_agent(self.obs.home[0])
        if mtype == "HOME_POSITION" and self.mission is None:  # hover job: the mission frame is the vehicle's own
            self.obs.home = (self.obs.home[0], None)  # type: ignore[assignment]
        return True

    def _tick(self, msg, writer) -> int | None:  # type: ignore[no-untyped-def]
        time_boot_ms = msg.time_boot_ms
        t_s = time_boot_ms / MS_PER_S
        agent = self.agent
        if agent is None:  # no HOME_POSITION yet: idle setpoint, proof of life only
            self.link.send_attitude_target(time_boot_ms, np.array([1.0, 0.0, 0.0, 0.0]), 0.0)
            keep = self.obs
            self.obs = Observations(home=keep.home, system_time=keep.system_time, status=keep.status)
            return None
        t_step = time.thread_time()
        res = agent.step(self.obs, t_s)
        step_cpu_ms = (time.thread_time() - t_step) * 1e3
        self.obs = Observations()
        for cmd in res.commands:
            self.link.send_command(cmd)
        tgt = res.target
        self.link.send_attitude_target(time_boot_ms, tgt.quat_wxyz, tgt.thrust_norm, tgt.body_rates_frd_rad_s)
        if self.bus is not None:
            if res.bus.odometry:
                self.bus.publish(agent.own_state(t_s))
            if res.bus.proposal_utc_s is not None:
                self.bus.propose_start(res.bus.proposal_utc_s, time_boot_ms)
        s = replace(res.status, rejected_input=self.link.counters.bad_frames + self.gate.rejected)
        if writer is not None:
            writer.writerow(csv_row(s, step_cpu_ms))
        self._report(s)
        if res.done:
            self.comp.report(f"t={t_s:7.2f}s {s.phase}" + (f": {s.note}" if s.note else ""))
            return EXIT_FAILED if res.exit_failed else EXIT_OK
        return None

    def _report(self, s: Status) -> None:
        if self.comp.on_status is not None:
            bus = self.bus.counters.__dict__ if self.bus is not None else {}
            self.comp.on_status(s, {"link": dict(self.rates), "bus": dict(bus), "skipped_ticks": self.skipped_ticks,
                                    "bad_frames": self.link.counters.bad_frames,
                                    "rejected": dict(self.gate.counts)})
        if s.phase != self._last_phase:
            self._last_phase = s.phase
            tm = "" if s.t_mission_s is None else f" (mission t={s.t_mission_s:.2f}s)"
            self.comp.report(f"t={s.t_s:7.2f}s {s.phase}{tm}" + (f": {s.note}" if s.note else ""))
        if s.t_s - self._last_report >= 5.0 and self.comp.on_status is None:
            self._last_report = s.t_s
            nb = f" nearest {s.nearest_sysid} at {s.nearest_m:.2f} m" if s.n_neighbours else ""
            self.comp.report(
                f"t={s.t_s:7.2f}s {s.phase} {s.vehicle_mode} pos N={s.pos_ned_m[0]:.2f} E={s.pos_ned_m[1]:.2f} "
                f"alt={-s.pos_ned_m[2]:.2f} err={np.linalg.norm(s.pos_ned_m - s.ref_ned_m):.2f} m "
                f"psi={s.psi:.3g} G={s.G:.3g}{nb}")


__all__ = ["Companion", "CompanionConfig", "LinkError", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_NO_VEHICLE"]

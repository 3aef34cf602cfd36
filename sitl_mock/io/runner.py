"""The sitl-mock main loop: sockets, clocks and the world, wired together (thin shell).

Per control tick (20 ms of sim time):
1. wait: with lockstep clients, until each has answered the last tick (wall timeout
   --lockstep-timeout-s, late clients are dropped); otherwise until the tick's wall
   deadline at --speed. Incoming datagrams are handled meanwhile (select over every
   vehicle socket), stamped with the current sim time;
2. every commander updates (failsafes, landed state) and returns its setpoint;
3. the world advances one tick (physics substeps); both vehicles of a new contact are
   damaged (their commanders stop the motors for good);
4. truth rows are logged; each vehicle sends its due streams (ATTITUDE_QUATERNION last).
"""

from __future__ import annotations

import select
import time
from typing import Any, Callable

import numpy as np

from companion.link.wire import MODE_MISSION, Px4Mode
from sitl_mock.base.clock import TICK_US, Pacer, us_to_seconds_text
from sitl_mock.io.link import Codec, UdpLink
from sitl_mock.io.lockstep import LockstepTracker
from sitl_mock.io.streams import SwarmStreams
from sitl_mock.io.truthlog import TruthLog
from sitl_mock.io.vehicle import VehicleNode, param_getter
from sitl_mock.px4.autopilot import Autopilot, VehicleView
from sitl_mock.px4.mission_server import MissionServer
from sitl_mock.px4.navigator import Navigator
from sitl_mock.px4.param_server import ParamServer
from sitl_mock.px4.telemetry import (
    GCS_RATES_HZ,
    ONBOARD_RATES_HZ,
    Telemetry,
    VehicleStatus,
)
from sitl_mock.samples import SampleBlock
from sitl_mock.world import World

HOLD_MAX_WALL_S = 30.0
"""--lockstep-wait-clients gives up waiting after this much wall time (COMMON.md)."""

class SimIOError(OSError):
    """A socket or file the run needs could not be opened."""


def _warm_up(cfg: Any) -> None:
    """Compile or load every kernel the world calls, with the argument types it uses
    (a fresh checkout compiles for seconds; a served link must not stall mid-run)."""
    from sitl_mock.base import kernels
    from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
    from sitl_mock.world import WorldConfig

    kernels.warm_up()
    scratch = World(WorldConfig(1, physics_hz=cfg.physics_hz, physics=cfg.physics,
                                flight_control=cfg.flight_control, wind=cfg.wind), [0.5])
    for cmd in (ControlCommand(ControlKind.POSITION, pos_ned=(0.0, 0.0, -1.0)),
                ControlCommand(ControlKind.ATTITUDE, thrust_norm=0.5),
                ControlCommand(ControlKind.RATES, thrust_norm=0.5), ControlCommand(ControlKind.OFF)):
        scratch.tick([cmd], np.array([False]))
    scratch.samples()


class Sim:
    """A running world of N vehicles with their MAVLink links."""

    def __init__(self, cfg: Any) -> None:
        self.cfg = cfg
        w = cfg.world
        self.n = w.n_vehicles
        self.lockstep = LockstepTracker(self.n)
        self.nodes: list[VehicleNode] = []
        self._links: list[UdpLink] = []
        self.params: list[ParamServer] = []
        self.autopilots: list[Autopilot] = []
        airframes = w.vehicle_airframes()
        origins = w.estimator_origins()
        try:
            for i in range(self.n):
                sysid = i + 1
                # MPC_THR_HOVER starts at the vehicle's own hover throttle (its airframe's
                # truth); --param MPC_THR_HOVER=... sets a deliberately different belief.
                overrides = {"MPC_THR_HOVER": airframes[i].hover_throttle, **cfg.params}
                ps = ParamServer(sysid=sysid, compid=1, overrides=overrides)
                mission = MissionServer(sysid=sysid, compid=1)
                get = param_getter(ps)
                nav = Navigator(get, mission.items, w.origin_lla)
                ap = Autopilot(sysid, get, nav, origin_ned_m=origins[i].ned_m)
                api = self._open(sysid, cfg.api_port_base + i,
                                 cfg.api_local_port_base + i if cfg.api_local_port_base else 0)
                gcs = self._open(sysid, cfg.gcs_port,
                                 cfg.gcs_local_port_base + i if cfg.gcs_local_port_base else 0)
                nz = w.noise
                sigmas = ((nz.position_sigma_m, nz.attitude_sigma_rad, nz.velocity_sigma_m_s)
                          if nz.enabled else (0.0, 0.0, 0.0))
                node = VehicleNode(i, ap, ps, mission, api, gcs, Telemetry(ONBOARD_RATES_HZ, sigmas, origins[i]),
                                   Telemetry(GCS_RATES_HZ, sigmas, origins[i]), self.lockstep)
                self.nodes.append(node)
                self.params.append(ps)
                self.autopilots.append(ap)
            self.truth = TruthLog(cfg.truth_log) if cfg.truth_log else None
        except OSError as exc:
            self.close()
            raise SimIOError(str(exc)) from exc
        _warm_up(w)  # compile (or load) the physics kernels before serving MAVLink
        self.world = World(w, self._hover())
        self._fd_map = {}
        for node in self.nodes:
            for link_id, link in node.links.items():
                self._fd_map[link.fileno()] = (node, link_id)
        self._fds = list(self._fd_map)
        self._streams = SwarmStreams(self.nodes)
        self._status_fns = [lambda ap=ap, node=node: self._status(ap, node)
                            for ap, node in zip(self.autopilots, self.nodes)]
        self.wall_start = time.monotonic()
        self.wall_end: float | None = None
        self.ticks = 0
        self.lockstep_wait_s = 0.0
        """Wall time spent waiting for lockstep clients to answer, handling what arrives
        meanwhile included [s] (for benchmarks)."""
        self.blocked_s = 0.0
        """Wall time spent blocked in select [s] (for benchmarks)."""
        self._events_seen = [0] * self.n

    def _open(self, sysid: int, target: int, local: int) -> UdpLink:
        try:
            link = UdpLink(Codec(sysid, signing=self.cfg.signing), target, local)
        except OSError as exc:
            raise SimIOError(f"cannot bind UDP 127.0.0.1:{local} for vehicle {sysid}: {exc.strerror}") from exc
        self._links.append(link)
        return link

    def _hover(self) -> np.ndarray:
        return np.array([p.get_float("MPC_THR_HOVER") for p in self.params])

    # ------------------------------------------------------------------ text
    def describe(self) -> str:
        """One status line: vehicles, ports, clock, seed, simulated UTC, mission start.

        Machine-readable parts (exact seconds, six decimals): ``utc epoch E s`` (the
        simulated UTC at sim time 0) and, with --mission, ``mission t=0 at sim T s (utc U s)``
        (U = E + T)."""
        c = self.cfg
        clock = f"lockstep (timeout {c.lockstep_timeout_s:g} s" + (
            f", waiting for {c.lockstep_wait_clients} client(s))" if c.lockstep_wait_clients else ")") \
            if c.clock == "lockstep" else f"realtime x{c.speed:g}"
        first, last = self.nodes[0], self.nodes[-1]
        ports = (f"api {first.links['api'].local_port}->{c.api_port_base}"
                 + (f" .. {last.links['api'].local_port}->{c.api_port_base + self.n - 1}" if self.n > 1 else "")
                 + f", gcs ->{c.gcs_port}")
        return (f"sitl-mock: {self.n} vehicle(s) sysid 1..{self.n}, {ports}, clock {clock}, "
                f"physics {c.world.physics_hz} Hz, noise {'on' if c.world.noise.enabled else 'off'}"
                f"{self._position_noise_text()}, "
                f"seed {c.world.seed}, {self._time_text()}"
                + (f", truth log {c.truth_log}" if c.truth_log else ""))

    def _position_noise_text(self) -> str:
        nz = self.cfg.world.noise
        if not nz.enabled or nz.position_model == "white":
            return ""
        return f" (position error {nz.position_model}, tau {nz.position_tau_s:g} s)"

    def _time_text(self) -> str:
        c = self.cfg
        epoch = c.world.utc_epoch_us
        text = f"utc epoch {us_to_seconds_text(epoch)} s"
        start = getattr(c, "mission_start_us", None)
        if c.mission is not None and start is not None:
            text += (f", mission t=0 at sim {us_to_seconds_text(start)} s"
                     f" (utc {us_to_seconds_text(epoch + start)} s)")
        return text

    def summary(self) -> str:
        """One line at exit: sim and wall time, real-time factor, drops."""
        wall = (self.wall_end or time.monotonic()) - self.wall_start
        sim = self.world.t_us / 1e6
        drops: dict[str, int] = {}
        for link in self._links:
            for k, v in link.codec.stats.dropped.items():
                drops[k] = drops.get(k, 0) + v
        drop_txt = ", ".join(f"{k} {v}" for k, v in sorted(drops.items())) or "none"
        return (f"sitl-mock: stopped at t={sim:.2f} s sim after {wall:.2f} s wall "
                f"({sim / wall if wall > 0 else 0:.1f}x), contacts {len(self.world.contacts)}, "
                f"lockstep drops {self.lockstep.drops}, dropped input: {drop_txt}")

    # ------------------------------------------------------------------ loop
    def _poll(self, timeout_s: float) -> None:
        t0 = time.perf_counter()
        try:
            ready, _, _ = select.select(self._fds, [], [], max(0.0, timeout_s))
        except InterruptedError:
            return
        finally:
            self.blocked_s += time.perf_counter() - t0
        t_us = self.world.t_us
        for fd in ready:
            node, link_id = self._fd_map[fd]
            node.receive(link_id, t_us)

    def _wait_lockstep(self, stop: Callable[[], bool]) -> None:
        deadline = time.monotonic() + self.cfg.lockstep_timeout_s
        while not stop():
            if not self.lockstep.waiting():
                return
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.lockstep.drop_waiting()
                return
            self._poll(remaining)

    def _hold(self, stop: Callable[[], bool]) -> None:
        """Hold sim time at 0 until K lockstep clients registered (or HOLD_MAX_WALL_S)."""
        want = self.cfg.lockstep_wait_clients
        end = time.monotonic() + HOLD_MAX_WALL_S
        fake_us = 0
        next_send = time.monotonic()
        while not stop() and self.lockstep.registered_count() < want and time.monotonic() < end:
            now = time.monotonic()
            if now >= next_send:
                fake_us += TICK_US
                self._send(resend_at=fake_us)
                next_send = now + TICK_US / 1e6
            self._poll(max(0.0, next_send - time.monotonic()))
        for node in self.nodes:
            node.tel["api"].reset_schedule()
            node.tel["gcs"].reset_schedule()

    def _status(self, ap: Autopilot, node: VehicleNode) -> VehicleStatus:
        nav = ap.nav
        items = len(node.mission.items())
        if not items:
            state = 1  # MISSION_STATE NO_MISSION
        elif nav.mission_finished:
            state = 5  # COMPLETE
        elif ap.mode == MODE_MISSION:
            state = 3  # ACTIVE
        else:
            state = 2  # NOT_STARTED
        return VehicleStatus(
            base_mode=ap.base_mode, custom_mode=ap.mode.custom_mode, system_status=ap.system_status,
            landed_state=int(ap.landed_state), home_lla=nav.home_lla(),
            home_ned=tuple(float(v) for v in nav.home_ned),  # type: ignore[arg-type]
            mission_seq=node.mission.current_seq,
            mission_total=items if items else 0xFFFF, mission_state=state,
            mission_mode=int(ap.mode == MODE_MISSION), prearm_ok=ap.prearm_ok(self.world.t_us / 1e6))

    def _send(self, resend_at: int | None = None) -> None:
        self._send_block(self._sample_block(), resend_at)

    def _sample_block(self) -> SampleBlock:
        """What every vehicle publishes now (the world's samples with each home's altitude)."""
        return self.world.sample_block([ap.nav.home_lla()[2] for ap in self.autopilots])

    def _send_block(self, block: SampleBlock, resend_at: int | None = None) -> None:
        """Serve the protocols and send the streams due now from ``block``."""
        t_s = self.world.t_us / 1e6
        extras = []
        for node in self.nodes:
            node.poll_protocols(t_s)  # parameter/mission streaming first: ATTITUDE_QUATERNION ends the tick
            extras.append(node.mission_tick())
        self._streams.send(block, self._status_fns, extras, schedule_us=resend_at)

    def _update_autopilots(self) -> list:
        s = self.world.states
        t_s = self.world.t_us / 1e6
        hover = self._hover()
        self.world.hover_thrust = hover
        thrust = self.world.commanded_thrust_norm()
        cmds = []
        for i, ap in enumerate(self.autopilots):
            view = VehicleView(s.pos_ned_m[i], s.vel_ned_m_s[i], s.quat_wxyz[i],
                               float(self.world.ground_z[i]), s.omega_frd_rad_s[i], float(thrust[i]))
            cmds.append(ap.update(t_s, view))
        return cmds

    def _log_truth(self) -> None:
        if self.truth is not None:
            # landed: the commander's land detector while armed; disarmed, PX4's detector
            # reports landed whatever the height, so the truth log takes physical contact.
            on_ground = self.world.states.on_ground
            self.truth.write(self.world.truth_rows(
                [a.armed for a in self.autopilots],
                [a.landed if a.armed else bool(on_ground[i]) for i, a in enumerate(self.autopilots)]))

    def run(self, stop: Callable[[], bool], on_event: Callable[[str], None] | None = None) -> None:
        """Run until ``stop()`` or --duration-s of sim time.

        ``on_event(text)`` gets one line per notable event as it happens: truth contacts
        between vehicles, lockstep clients joining or dropped, commander failsafes.
        """
        cfg = self.cfg
        end_us = None if cfg.duration_s is None else int(round(cfg.duration_s * 1e6))
        lockstep = cfg.clock == "lockstep"
        pacer = Pacer(cfg.speed)
        self.wall_start = time.monotonic()
        self._update_autopilots()
        self._log_truth()
        self._send()
        if lockstep and cfg.lockstep_wait_clients:
            self._hold(stop)
        pacer.reanchor(self.world.t_us)
        held = False
        while not stop():
            if end_us is not None and self.world.t_us >= end_us:
                break
            if lockstep and self.lockstep.any_active():
                t_wait = time.perf_counter()
                self._wait_lockstep(stop)
                self.lockstep_wait_s += time.perf_counter() - t_wait
                held = True
            else:
                if held:
                    pacer.reanchor(self.world.t_us)
                    held = False
                deadline = pacer.deadline(self.world.t_us + TICK_US)
                while not stop():
                    remaining = deadline - time.monotonic()
                    self._poll(remaining)
                    if remaining <= 0:
                        break
                    if lockstep and self.lockstep.any_active():
                        break
            cmds = self._update_autopilots()
            n_contacts = len(self.world.contacts)
            self.world.tick(cmds, np.array([a.landed for a in self.autopilots]))
            self._damage(n_contacts)
            self.ticks += 1
            if on_event is not None:
                self._report(on_event, n_contacts)
            self._log_truth()
            self._send()
        self.wall_end = time.monotonic()

    def _damage(self, n_contacts: int) -> None:
        """Both vehicles of each new contact are damaged (motors stop, they fall, they say so)."""
        t_s = self.world.t_us / 1e6
        for ev in self.world.contacts[n_contacts:]:
            self.autopilots[ev.i].collide(t_s, ev.j + 1)
            self.autopilots[ev.j].collide(t_s, ev.i + 1)

    def _report(self, on_event: Callable[[str], None], n_contacts: int) -> None:
        t_s = self.world.t_us / 1e6
        for ev in self.world.contacts[n_contacts:]:
            on_event(f"contact at t={ev.t_s:.2f} s between sysid {ev.i + 1} and {ev.j + 1} "
                     f"({ev.distance_m:.2f} m)")
        for what, i in self.lockstep.events:
            on_event(f"t={t_s:.2f} s: lockstep client of sysid {i + 1} {what}")
        self.lockstep.events.clear()
        for i, ap in enumerate(self.autopilots):
            seen = self._events_seen[i]
            for t_ev, text in ap.failsafe_events[seen:]:
                on_event(f"t={t_ev:.2f} s: sysid {i + 1}: {text}")
            self._events_seen[i] = len(ap.failsafe_events)

    def close(self) -> None:
        """Flush the truth log and close every socket."""
        truth = getattr(self, "truth", None)
        if truth is not None:
            truth.close()
        for link in self._links:
            link.close()


def mode_name(custom_mode: int) -> str:
    """Human name of a PX4 custom_mode (for status output)."""
    try:
        return Px4Mode.from_custom_mode(custom_mode).name
    except ValueError:
        return f"custom {custom_mode}"

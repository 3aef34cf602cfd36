"""``run_mission``: a mission flown by our companions' agents on the mock's world, in one process.

The parts are the ones SITL runs, stepped directly:

- the world: ``sitl_mock.world.World`` built from the command line ``mission.fly.fly_sitl``
  gives ``sitl-mock`` (``sitl_mock.cli.parse_args``: same airframes, wind, gusts, wrenches,
  seeds, start poses parked on the ground, mission start), so physics, rotors, inner loop,
  wind and sensor models are the mock's own;
- each vehicle's autopilot: ``harness.vehicle.EmulatedVehicle`` (the mock's commander,
  onboard stream schedule and message builders; the companion's decoder);
- each companion: ``companion.agent.Agent`` configured as ``companion --mission FILE`` does
  (``companion.config.from_mission``, the schedule decoded from the vehicle's mission items
  by ``mission.items``, MPC_THR_HOVER read from the vehicle, GP refits synchronous as
  ``fly_sitl`` runs them), one step per ATTITUDE_QUATERNION;
- the swarm bus: each agent's ODOMETRY (``Agent.own_state``) and start proposal reach the
  others at their next step.

Per 20 ms tick, in ``sitl_mock.io.runner.Sim.run``'s order: the agents answer tick k's telemetry
(commands and the setpoint handled by the commander at t_k), the commanders update, the world
advances to t_{k+1}, truth is logged, tick k+1's telemetry is built.

Timing as in ``fly_sitl``: vehicles start parked below their start poses, mission t = 0 is
sim time ``ceil(START_MARGIN_S + highest start / TAKEOFF_SPEED_M_S)``, given to every agent
as ``start_utc_s`` (``start="operator"``, fly_sitl's default) or agreed over the emulated bus
(``start="agree"``); the run ends when every agent is done or at the schedule's end +
``LANDING_MARGIN_S``.

Differences from the SITL path (why the two agree within a tolerance, not bit for bit):

1. Start-up: the mock holds sim time at 0 until every companion answers, resending the t = 0
   tick; each resend draws new sensor noise (``World.samples``), so how many resends happen
   (wall-clock timing of process start-up) shifts SITL's noise sequence. Here t = 0 is sent
   once, then the stream schedule restarts as after the hold.
2. The swarm bus: in SITL a report reaches a neighbour one or two ticks later. A companion
   polls the bus before it waits for the next tick, so the report of the companion that
   answered a tick last is read by the other one tick after the next (which of the two is
   last varies from tick to tick with process scheduling). Here every report arrives
   ``bus_latency_ticks`` ticks after it was sent. The default, 2, is what SITL's truth
   agrees with longest: on headon_2 with noise off, two SITL runs of one seed and the
   harness at 2 ticks leave identical truth until the same tick (vehicles 7.1 m apart), the
   harness at 1 tick parts from them earlier (10.4 m apart). Reports are UTC-stamped and
   predicted by the neighbour table, so the state error this makes is small, but where
   vehicles negotiate a pass (a head-on saddle) the outcome is sensitive to it.
3. The wire: float fields are rounded to float32 as a packed message would be
   (``wire_float32``); ODOMETRY's body-frame velocity is carried in NED (rounding of the
   rotation there is below float32 resolution of the result).
4. The end: SITL stops the mock a few wall-clock polls after the last companion exits (extra
   truth rows of landed vehicles); here the run stops at that tick.

Contacts are physical as in ``sitl_mock.io.runner.Sim``: the world's truth collision detection
(``sitl_mock.plant.collision``: closest approach between ticks under the mission's
contact_distance_m) finds each pair entering contact, and after the tick both vehicles'
commanders are damaged (``Autopilot.collide``: motors stopped for good, they fall, arming is
refused, STATUSTEXT and HEARTBEAT say so), as ``Sim._damage`` does. ``damage=False`` only
counts contacts (the vehicles fly through each other), for a method's floor on its own.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from companion.agent import Agent, Observations, StepResult
from companion.config import from_mission
from companion.link.offboard import SequenceConfig
from companion.neighbours import NeighbourReport
from harness.runlog import RunDir
from harness.vehicle import EmulatedVehicle
from mission.fly import LANDING_MARGIN_S, START_MARGIN_S, TAKEOFF_SPEED_M_S
from mission.items import items_to_schedule, mission_items
from mission.model import Mission, load_mission
from sitl_mock.px4.autopilot import VehicleView
from sitl_mock.cli import CliError, RunConfig, parse_args
from sitl_mock.plant.collision import ContactEvent
from sitl_mock.world import World

DEFAULT_UTC_EPOCH_S = 1_800_000_000
"""Simulated UTC at sim time 0 [s since 1970] unless given (whole seconds, as fly_sitl uses)."""

START_MODES = ("operator", "agree")


class HarnessError(ValueError):
    """Options the harness cannot run."""


@dataclass(frozen=True)
class MissionTiming:
    """When a run starts and ends, as ``mission.fly.fly_sitl`` sets it."""

    mission_start_sim_s: int
    """Sim time of mission t = 0 [s] (whole seconds)."""
    duration_s: float
    """Sim-time limit of the run [s]."""


def mission_timing(mission: Mission, duration_s: float | None = None) -> MissionTiming:
    """fly_sitl's operator start (late enough to arm and climb to the highest start pose) and limit."""
    end = max((v.hops[-1].arrive_s + v.hops[-1].hold_s) for v in mission.vehicles if v.hops)
    highest = max(-v.start_ned[2] for v in mission.vehicles)
    t0 = math.ceil(START_MARGIN_S + highest / TAKEOFF_SPEED_M_S)
    return MissionTiming(t0, duration_s if duration_s is not None else t0 + end + LANDING_MARGIN_S)


def world_command_line(mission: Mission, seed: int, noise: bool, timing: MissionTiming, utc_epoch_s: int,
                       start: str) -> list[str]:
    """The ``sitl-mock`` arguments fly_sitl would give for this run (sockets aside)."""
    argv = ["--mission", str(mission.path), "--seed", str(seed), "--noise", "on" if noise else "off",
            "--duration-s", f"{timing.duration_s:g}", "--utc-epoch", str(utc_epoch_s)]
    if start == "operator":
        argv += ["--mission-start-s", str(timing.mission_start_sim_s)]
    for v in sorted(mission.vehicles, key=lambda v: v.sysid):
        x, y, _ = v.start_ned
        argv.append(f"--start-ned={x:.3f},{y:.3f},0,{v.start_yaw_deg:.2f}")
    return argv


@dataclass
class HarnessResult:
    """What a run did; the logs (if any) are in ``out_dir``."""

    out_dir: Path | None
    sysids: tuple[int, ...]
    mission_start_sim_s: float | None
    """Sim time of mission t = 0 the agents flew (None if no agent reached it)."""
    sim_time_s: float
    wall_time_s: float
    cpu_time_s: float
    """CPU time of this process over the run [s] (time.process_time; GP refits run in line)."""
    agent_wall_s: float
    """Wall time inside ``Agent.step`` (all agents) [s]."""
    world_wall_s: float
    """Wall time in the world, commanders and observation building [s]."""
    ticks: int
    contacts: int
    """Pair entries into contact the world's truth detection found (``len(contact_events)``)."""
    phases: dict[int, str]
    """Each agent's phase at the end ('done' after landing and disarming)."""
    t_s: np.ndarray
    """(T,) sim time of each truth sample [s]."""
    pos_ned_m: np.ndarray
    """(T, N, 3) truth positions, mission frame NED [m]."""
    exit_failed: dict[int, bool] = field(default_factory=dict)
    contact_events: tuple[ContactEvent, ...] = ()
    """The world's contacts (0-based vehicle indices into ``sysids``, sim time)."""
    damaged: tuple[int, ...] = ()
    """Sysids whose commander was damaged by a contact (empty with ``damage=False``)."""

    @property
    def wall_per_sim_s(self) -> float:
        """Wall time per simulated second."""
        return self.wall_time_s / self.sim_time_s if self.sim_time_s > 0 else math.nan

    @property
    def cpu_per_sim_s(self) -> float:
        """CPU time per simulated second."""
        return self.cpu_time_s / self.sim_time_s if self.sim_time_s > 0 else math.nan


def _bus_report(sysid: int, agent: Agent, t_s: float, wire_float32: bool) -> NeighbourReport:
    """The ODOMETRY a neighbour decodes (companion.link.swarm_bus): UTC in whole microseconds."""
    s = agent.own_state(t_s)
    cv = (lambda a: np.asarray(a, dtype=np.float32).astype(float)) if wire_float32 else (lambda a: np.asarray(a, float))
    return NeighbourReport(sysid, int(s.t_utc_s * 1e6) / 1e6, cv(s.pos_ned_m), cv(s.vel_ned_m_s), cv(s.pos_var_m2))


def damage_contacts(world: World, vehicles: list[EmulatedVehicle], seen: int) -> int:
    """Damage both vehicles of every contact after the first ``seen`` (``sitl_mock.io.runner.Sim._damage``);
    returns how many contacts the world holds now."""
    t_s = world.t_us / 1e6
    events = world.contacts
    for ev in events[seen:]:
        vehicles[ev.i].autopilot.collide(t_s, ev.j + 1)
        vehicles[ev.j].autopilot.collide(t_s, ev.i + 1)
    return len(events)


def run_mission(mission_path_or_model: str | Path | Mission, seed: int, gp_mode: str | None = None,
                camera: bool = True, duration_s: float | None = None, noise: bool = True, *,
                out_dir: str | Path | None = None, utc_epoch_s: int = DEFAULT_UTC_EPOCH_S,
                start: str = "operator", wire_float32: bool = True, bus_latency_ticks: int = 2,
                progress: Callable[[float], None] | None = None,
                agent_factory: Callable[..., Agent] = Agent, damage: bool = True,
                bus_range_m: float | None = None) -> HarnessResult:
    """Fly the mission in process (module docstring); write a SITL-shaped run directory to ``out_dir``.

    ``gp_mode``: 'off', 'on', 'at=SECONDS' or None (the mission's); ``camera`` False flies
    without the camera term; ``duration_s`` limits sim time (default: fly_sitl's);
    ``noise`` False publishes exact sensors; ``bus_latency_ticks`` (>= 1) is how many ticks a
    swarm-bus message takes; ``progress(sim_s)`` is called once per sim second.
    ``agent_factory`` builds each companion's agent with ``Agent``'s arguments (default
    ``Agent``, our law); ``harness.methods`` gives agents that fly other methods through the
    same estimator, reference and quadrotor mapping. ``damage`` False only counts contacts
    (module docstring). ``bus_range_m``: a vehicle's ODOMETRY reaches only the vehicles within
    this distance of it (truth, at the tick it is sent), as a radio of that range; None (the
    default, as SITL's swarm bus) reaches every vehicle. Start proposals reach every vehicle.
    A neighbour that leaves the range goes stale in the table (companion.neighbours: held, its
    radius widened) until it is heard again.
    """
    if start not in START_MODES:
        raise HarnessError(f"start {start!r}: expected one of {START_MODES}")
    if bus_range_m is not None and not bus_range_m > 0:
        raise HarnessError(f"bus_range_m {bus_range_m}: a radio range is positive (None: every vehicle hears)")
    if bus_latency_ticks < 1:
        raise HarnessError(f"bus_latency_ticks {bus_latency_ticks}: a message sent at a tick is read at a later one (>= 1)")
    mission = mission_path_or_model if isinstance(mission_path_or_model, Mission) else load_mission(mission_path_or_model)
    timing = mission_timing(mission, duration_s)
    try:  # the world sitl-mock would build from fly_sitl's command line (it reads the mission file)
        run_cfg: RunConfig = parse_args(world_command_line(mission, seed, noise, timing, utc_epoch_s, start))
    except CliError as exc:
        raise HarnessError(f"cannot build the world of {mission.path}: {exc}") from None
    wcfg = run_cfg.world
    sysids = tuple(sorted(mission.sysids))
    n = len(sysids)
    airframes = wcfg.vehicle_airframes()
    origins = wcfg.estimator_origins()  # each vehicle's local frame, as sitl_mock.io.runner.Sim gives it
    vehicles = [EmulatedVehicle(i, airframes[i].hover_throttle, wcfg.origin_lla, run_cfg.params, wire_float32,
                                origins[i]) for i in range(n)]
    world = World(wcfg, [float(v.params.get_float("MPC_THR_HOVER")) for v in vehicles])
    o = mission.origin
    start_utc = float(utc_epoch_s + timing.mission_start_sim_s) if start == "operator" else None
    agents: list[Agent] = []
    for i, sid in enumerate(sysids):
        fc = from_mission(mission, sid, camera=camera, gp_mode=gp_mode)
        fc = replace(fc, mission=replace(fc.mission, start_utc_s=start_utc), learner=replace(fc.learner, sync_refit=True))
        schedule = items_to_schedule(mission_items(mission, sid), mission.origin)  # what the companion downloads
        agents.append(agent_factory(sid, schedule, sysids, (o.lat_deg, o.lon_deg, o.alt_m), vehicles[i].hover_param(), fc,
                                    sequence=SequenceConfig()))
    logs = RunDir(Path(out_dir), sysids) if out_dir is not None else None
    end_us = int(round(timing.duration_s * 1e6))
    done = [False] * n
    failed: dict[int, bool] = {}
    last_status: dict[int, str] = {}
    # in flight on the bus: (tick index it is read at, recipient, report or None, (sysid, proposal) or None)
    in_flight: list[tuple[int, int, NeighbourReport | None, tuple[int, int] | None]] = []
    t_log: list[float] = []
    pos_log: list[np.ndarray] = []
    agent_wall = 0.0
    ticks = 0
    seen_contacts = 0
    wall0, cpu0 = time.perf_counter(), time.process_time()

    in_range: list = [None, None]  # (tick, (N, N) bool) of the truth positions the radio hears at

    def bus_hears(i: int) -> np.ndarray:
        """Which vehicles hear vehicle i's ODOMETRY sent this tick (all without a bus range)."""
        if bus_range_m is None:
            return np.ones(n, bool)
        if in_range[0] != ticks:
            p = world.states.pos_ned_m
            d2 = np.sum((p[:, None, :] - p[None, :, :]) ** 2, axis=2)
            in_range[0], in_range[1] = ticks, d2 <= bus_range_m**2
        return in_range[1][i]

    def update_commanders() -> list:
        s = world.states
        t_s = world.t_us / 1e6
        return [v.update(t_s, VehicleView(s.pos_ned_m[i], s.vel_ned_m_s[i], s.quat_wxyz[i], float(world.ground_z[i])))
                for i, v in enumerate(vehicles)]

    def log_truth() -> None:
        t_log.append(world.t_us / 1e6)
        pos_log.append(world.states.pos_ned_m.copy())
        if logs is not None:
            logs.truth.write(world.truth_rows([v.autopilot.armed for v in vehicles],
                                              [v.autopilot.landed for v in vehicles]))

    def observe() -> list[Observations | None]:
        samples = world.samples([v.autopilot.nav.home_lla()[2] for v in vehicles])
        return [v.observations(samples[i]) for i, v in enumerate(vehicles)]

    update_commanders()
    log_truth()
    obs = observe()
    for v in vehicles:  # the start-up hold ends: every stream is due at the next tick
        v.telemetry.reset_schedule()
    while True:
        t_us = world.t_us
        time_boot_ms = t_us // 1000
        t_s = time_boot_ms / 1000.0
        a0 = time.perf_counter()
        arrived = [m for m in in_flight if m[0] <= ticks]
        if arrived:
            in_flight = [m for m in in_flight if m[0] > ticks]
            for _, j, rep, prop in arrived:
                o_j = obs[j]
                if o_j is None:  # no step this tick: read at the next one
                    in_flight.append((ticks + 1, j, rep, prop))
                    continue
                if rep is not None:
                    o_j.neighbours.append(rep)
                if prop is not None:
                    o_j.proposals[prop[0]] = prop[1]
        for i, agent in enumerate(agents):
            o_i = obs[i]
            if done[i] or o_i is None:
                continue
            res: StepResult = agent.step(o_i, t_s)
            for cmd in res.commands:
                vehicles[i].command(cmd, t_s)
            vehicles[i].setpoint(res.target, time_boot_ms, t_s)
            if res.bus.odometry or res.bus.proposal_utc_s is not None:
                rep = _bus_report(agent.sysid, agent, t_s, wire_float32) if res.bus.odometry else None
                prop = None if res.bus.proposal_utc_s is None else (agent.sysid, res.bus.proposal_utc_s)
                hears = bus_hears(i)
                in_flight += [(ticks + bus_latency_ticks, j, rep if hears[j] else None, prop) for j in range(n)
                              if j != i and not done[j] and (prop is not None or hears[j])]
            if logs is not None:
                logs.status(agent.sysid, res.status)
            last_status[agent.sysid] = res.status.phase
            if res.done:
                done[i] = True
                failed[agent.sysid] = res.exit_failed
                agent.close()
        agent_wall += time.perf_counter() - a0
        if all(done) or t_us >= end_us:
            break
        cmds = update_commanders()
        world.tick(cmds, np.array([v.autopilot.landed for v in vehicles]))
        if damage:
            seen_contacts = damage_contacts(world, vehicles, seen_contacts)
        ticks += 1
        log_truth()
        obs = observe()
        if progress is not None and world.t_us % 1_000_000 == 0:
            progress(world.t_us / 1e6)
    for i, agent in enumerate(agents):
        if not done[i]:
            agent.close()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    sim_s = world.t_us / 1e6
    starts = [a.start_utc_s - utc_epoch_s for a in agents if a.start_utc_s is not None]
    if logs is not None:
        logs.mock_log(n=n, seed=seed, noise=noise, physics_hz=wcfg.physics_hz, utc_epoch_us=wcfg.utc_epoch_us,
                      mission_start_us=run_cfg.mission_start_us, sim_s=sim_s, wall_s=wall,
                      contacts=len(world.contacts))
        logs.close()
    return HarnessResult(
        out_dir=None if out_dir is None else Path(out_dir), sysids=sysids,
        mission_start_sim_s=float(np.median(starts)) if starts else None, sim_time_s=sim_s, wall_time_s=wall,
        cpu_time_s=cpu, agent_wall_s=agent_wall, world_wall_s=wall - agent_wall, ticks=ticks, contacts=len(world.contacts),
        phases=last_status, t_s=np.array(t_log), pos_ned_m=np.array(pos_log), exit_failed=failed,
        contact_events=tuple(world.contacts),
        damaged=tuple(v.sysid for v in vehicles if v.autopilot.damaged))

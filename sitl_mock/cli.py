"""``sitl-mock``: a world of N PX4-like vehicles speaking MAVLink over UDP.

The command line is the cross-team contract of COMMON.md. Bad arguments give one
``sitl-mock: error: ...`` line and exit 2; a port that cannot be bound exits 3;
SIGINT/SIGTERM or --duration-s of sim time end the run with exit 0 after the truth
log is flushed.

Time (DESIGN §2): every vehicle publishes SYSTEM_TIME with one simulated UTC,
``--utc-epoch`` + sim time. A mission's disturbances are written in mission time; mission
time t = 0 is sim time ``--mission-start-s`` (or the sim time at which the simulated UTC
reaches ``--mission-start-utc``), so the world schedules them at start_s + T. The
describe() line printed at start gives the epoch and T as exact seconds.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from companion.link.signing import (
    PX4_UNSIGNED_ALLOWLIST,
    SigningKeyError,
    parse_signing_key,
)
from companion.link.wire import (
    API_LOCAL_PORT_BASE,
    API_PORT_BASE,
    GCS_LOCAL_PORT_BASE,
    GCS_PORT,
)
from sitl_mock.base.clock import (
    UTC_EPOCH_MAX_S,
    ClockError,
    parse_seconds_us,
    parse_utc_epoch,
)
from sitl_mock.io.link import MAV, MockSigning
from sitl_mock.plant.sensors import POSITION_MODELS, SensorNoise
from sitl_mock.px4.param_server import ParamError, parse_param_overrides
from sitl_mock.world import WorldConfig, WorldError

EXIT_BAD_ARGS = 2
EXIT_IO = 3
MAX_VEHICLES = 250


class CliError(Exception):
    """A user error in the arguments: one line for the user."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError(message)


@dataclass(frozen=True)
class RunConfig:
    """Everything a run needs, validated."""

    world: WorldConfig
    clock: str = "realtime"
    speed: float = 1.0
    duration_s: float | None = None
    api_port_base: int = API_PORT_BASE
    api_local_port_base: int = API_LOCAL_PORT_BASE
    gcs_port: int = GCS_PORT
    gcs_local_port_base: int = GCS_LOCAL_PORT_BASE
    truth_log: Path | None = None
    lockstep_timeout_s: float = 0.5
    lockstep_wait_clients: int = 0
    params: dict[str, float | int] = field(default_factory=dict)
    mission_path: Path | None = None
    mission: object | None = None
    mission_start_us: int | None = None
    """Sim time of mission time t = 0 [us] (None without --mission)."""
    signing: MockSigning | None = None
    """--signing-key: every link signs and refuses what is not correctly signed."""


def _parser() -> _Parser:
    p = _Parser(
        prog="sitl-mock", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="A world of N PX4-like quadrotors speaking MAVLink over UDP (PX4 SITL ports).",
        epilog="""examples:
  sitl-mock                                   one vehicle, real time; MAVSDK: udpin://0.0.0.0:14540
  sitl-mock --vehicles 4 --speed 2            vehicle i sends its API link to 14540+i, GCS link to 14550
  sitl-mock --clock lockstep --truth-log truth.csv --duration-s 60
                                              companions (compid 191) answering each ATTITUDE_QUATERNION
                                              with a SET_ATTITUDE_TARGET of the same time_boot_ms hold the clock
  sitl-mock --mission missions/aerial_filming.yaml --clock lockstep --lockstep-wait-clients 7
  sitl-mock --mission missions/headon_2.yaml --utc-epoch 1700000000 --mission-start-s 5
                                              SYSTEM_TIME says 1700000000 s UTC at sim 0; the
                                              mission's t = 0 (its gusts, wrenches) is sim 5 s
""")
    p.add_argument("--vehicles", type=int, default=None, help="number of vehicles (default 1)")
    p.add_argument("--mission", type=Path, default=None,
                   help="mission YAML: vehicles, airframes, starts, wind, wrenches")
    p.add_argument("--mission-start-s", default=None, metavar="T",
                   help="sim time [s] of mission time t = 0: the mission's gusts and wrenches are "
                        "shifted by T (default 0)")
    p.add_argument("--mission-start-utc", default=None, metavar="UNIX_S",
                   help="mission time t = 0 as simulated UTC [s since 1970]: T = UNIX_S - utc epoch")
    p.add_argument("--utc-epoch", default="now", metavar="SECONDS|now",
                   help="simulated UTC at sim time 0 [s since 1970] for SYSTEM_TIME "
                        "(default now: wall-clock UTC at start; a number gives reproducible logs)")
    p.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                   help="lockstep: registered companions (compid 191) hold the clock")
    p.add_argument("--speed", type=float, default=1.0, help="sim speed x wall time without lockstep clients")
    p.add_argument("--seed", type=int, default=0, help="seeds sensor noise and turbulence")
    p.add_argument("--noise", choices=("on", "off"), default="on",
                   help="off: published sensors are exact truth")
    p.add_argument("--position-noise", choices=POSITION_MODELS, default=None,
                   help="published position error: white (the paper's, default) or gauss_markov "
                        "(smooth and correlated, as PX4's EKF output); default: the mission's "
                        "sensors.position_noise, else white")
    p.add_argument("--position-noise-tau-s", type=float, default=None, metavar="S",
                   help=f"correlation time of the gauss_markov error [s] (default: the mission's, "
                        f"else {SensorNoise().position_tau_s:g} s, PX4 SITL's GPS error)")
    p.add_argument("--physics-hz", type=int, default=500, help="physics rate, a multiple of 50 Hz")
    p.add_argument("--duration-s", type=float, default=None, help="stop after this much sim time")
    p.add_argument("--api-port-base", type=int, default=API_PORT_BASE)
    p.add_argument("--api-local-port-base", type=int, default=API_LOCAL_PORT_BASE, help="0 = ephemeral")
    p.add_argument("--gcs-port", type=int, default=GCS_PORT)
    p.add_argument("--gcs-local-port-base", type=int, default=GCS_LOCAL_PORT_BASE, help="0 = ephemeral")
    p.add_argument("--truth-log", type=Path, default=None, help="ground-truth CSV, one row per vehicle per 20 ms")
    p.add_argument("--lockstep-timeout-s", type=float, default=0.5,
                   help="wall time a lockstep client may take per tick before it is dropped")
    p.add_argument("--lockstep-wait-clients", type=int, default=0,
                   help="hold sim time at 0 until this many lockstep clients registered (30 s max)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="initial PX4 parameter, e.g. MPC_THR_HOVER=0.42 (repeatable)")
    p.add_argument("--start-ned", action="append", default=[], metavar="X,Y,Z[,YAW_DEG]",
                   help="start pose per vehicle, NED metres (default: a ground grid)")
    p.add_argument("--signing-key", default=None, metavar="FILE|HEX",
                   help="MAVLink 2 signing on every link: a file holding the 32-byte key (raw or 64 hex "
                        "digits; prefer a file: a HEX argument shows in process listings) or 64 hex digits")
    return p


def _port(name: str, value: int, n: int, allow_zero: bool) -> None:
    if allow_zero and value == 0:
        return
    if not 1 <= value or value + max(0, n - 1) > 65535:
        raise CliError(f"{name} {value} out of range for {n} vehicle(s)")


def _start_pose(text: str) -> tuple[tuple[float, float, float], float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise CliError(f"--start-ned {text!r}: expected X,Y,Z[,YAW_DEG] numbers") from None
    if len(vals) not in (3, 4) or not all(math.isfinite(v) for v in vals):
        raise CliError(f"--start-ned {text!r}: expected X,Y,Z[,YAW_DEG] finite numbers")
    if vals[2] > 0.0:
        raise CliError(f"--start-ned {text!r}: Z = {vals[2]} is below ground (NED z down, ground z = 0)")
    return (vals[0], vals[1], vals[2]), (vals[3] if len(vals) == 4 else 0.0)


def parse_args(argv: Sequence[str] | None) -> RunConfig:
    """Parse and validate the command line; CliError with one line on bad input."""
    a = _parser().parse_args(argv)
    mission = None
    if a.mission is not None:
        mission = _load_mission(a.mission)
    n = a.vehicles if a.vehicles is not None else (len(mission.vehicles) if mission else 1)  # type: ignore[attr-defined]
    if not 1 <= n <= MAX_VEHICLES:
        raise CliError(f"--vehicles must be 1..{MAX_VEHICLES}, got {n}")
    if not (math.isfinite(a.speed) and a.speed > 0):
        raise CliError(f"--speed must be > 0, got {a.speed}")
    if a.duration_s is not None and not (math.isfinite(a.duration_s) and a.duration_s > 0):
        raise CliError(f"--duration-s must be > 0, got {a.duration_s}")
    try:
        utc_epoch_us = parse_utc_epoch(a.utc_epoch)
        mission_start_us = _mission_start_us(a, mission, utc_epoch_us)
    except ClockError as exc:
        raise CliError(str(exc)) from None
    if not (math.isfinite(a.lockstep_timeout_s) and a.lockstep_timeout_s > 0):
        raise CliError(f"--lockstep-timeout-s must be > 0, got {a.lockstep_timeout_s}")
    if not 0 <= a.lockstep_wait_clients <= n:
        raise CliError(f"--lockstep-wait-clients must be 0..{n}, got {a.lockstep_wait_clients}")
    if a.lockstep_wait_clients and a.clock != "lockstep":
        raise CliError("--lockstep-wait-clients needs --clock lockstep")
    _port("--api-port-base", a.api_port_base, n, False)
    _port("--api-local-port-base", a.api_local_port_base, n, True)
    _port("--gcs-port", a.gcs_port, 1, False)
    _port("--gcs-local-port-base", a.gcs_local_port_base, n, True)
    starts, yaws = [], []
    for text in a.start_ned:
        pos, yaw = _start_pose(text)
        starts.append(pos)
        yaws.append(yaw)
    if starts and len(starts) != n:
        raise CliError(f"{len(starts)} --start-ned for {n} vehicle(s): give one per vehicle")
    try:
        params = parse_param_overrides(a.param)
    except ParamError as exc:
        raise CliError(str(exc)) from None
    try:
        signing = MockSigning(parse_signing_key(a.signing_key)) if a.signing_key is not None else None
    except SigningKeyError as exc:
        raise CliError(str(exc)) from None
    noise = _sensor_noise(a, mission)
    world_kwargs: dict = {}
    if mission is not None:
        m_starts, m_yaws, world_kwargs = _mission_world(mission, mission_start_us or 0)
        if len(m_starts) != n:
            raise CliError(f"--vehicles {n} but the mission has {len(m_starts)} vehicles")
        if not starts:
            starts, yaws = m_starts, m_yaws
    try:
        world = WorldConfig(
            n_vehicles=n, start_ned=tuple(starts), start_yaw_deg=tuple(yaws),
            physics_hz=a.physics_hz, seed=a.seed, noise=noise,
            utc_epoch_us=utc_epoch_us, **world_kwargs)
    except (WorldError, ClockError) as exc:
        raise CliError(str(exc)) from None
    return RunConfig(
        world=world, clock=a.clock, speed=a.speed, duration_s=a.duration_s,
        api_port_base=a.api_port_base, api_local_port_base=a.api_local_port_base,
        gcs_port=a.gcs_port, gcs_local_port_base=a.gcs_local_port_base,
        truth_log=a.truth_log, lockstep_timeout_s=a.lockstep_timeout_s,
        lockstep_wait_clients=a.lockstep_wait_clients, params=params,
        mission_path=a.mission, mission=mission, mission_start_us=mission_start_us, signing=signing)


def _sensor_noise(a: argparse.Namespace, mission: object | None) -> SensorNoise:
    """--noise, and the position error model: the command line's, else the mission's
    ``sensors:``, else the paper's white noise."""
    opts = getattr(mission, "sensors", None)
    model = a.position_noise or (opts.position_noise if opts is not None else "white")
    tau = a.position_noise_tau_s
    if tau is None and opts is not None:
        tau = opts.position_noise_tau_s
    if tau is not None and model != "gauss_markov":
        raise CliError("--position-noise-tau-s needs --position-noise gauss_markov")
    kwargs = {} if tau is None else {"position_tau_s": tau}
    try:
        return SensorNoise(enabled=a.noise == "on", position_model=model, **kwargs)
    except ValueError as exc:
        raise CliError(f"--position-noise-tau-s: {exc}") from None


def _mission_start_us(a: argparse.Namespace, mission: object | None, utc_epoch_us: int) -> int | None:
    """Sim time of mission t = 0 [us] from --mission-start-s / --mission-start-utc."""
    by_s, by_utc = a.mission_start_s is not None, a.mission_start_utc is not None
    if by_s and by_utc:
        raise CliError("give --mission-start-s or --mission-start-utc, not both")
    if mission is None:
        if by_s or by_utc:
            raise CliError(f"--mission-start-{'s' if by_s else 'utc'} needs --mission")
        return None
    if by_s:
        return parse_seconds_us(a.mission_start_s, "--mission-start-s")
    if by_utc:
        start_utc_us = parse_seconds_us(a.mission_start_utc, "--mission-start-utc")
        if not 0 < start_utc_us <= UTC_EPOCH_MAX_S * 1_000_000:
            raise CliError(f"--mission-start-utc {a.mission_start_utc!r}: expected seconds in "
                           f"(0, {UTC_EPOCH_MAX_S}] since 1970-01-01 UTC")
        return start_utc_us - utc_epoch_us
    return 0


def _load_mission(path: Path) -> object:
    try:
        from mission.model import load_mission  # type: ignore[import-not-found]
    except ImportError:
        raise CliError("--mission needs mission.model.load_mission, which is not available") from None
    try:
        return load_mission(path)
    except Exception as exc:  # noqa: BLE001 - the mission loader's errors name file/line/field
        raise CliError(f"--mission {path}: {exc}") from None


def _mission_world(mission: object, start_us: int = 0) -> tuple[list, list, dict]:
    """Start poses, airframes, origin, contact distance, wind and wrenches of a mission.Mission.

    Vehicle i of the world is the mission vehicle with sysid i + 1 (sysids must be 1..N).
    Each flies its mission airframe: mass, principal inertia and diagonal from the file;
    what the file does not give (thrust-to-weight, rotor size and lag, yaw moment) keeps
    the defaults of params.Airframe, so every airframe hovers at the same normalized
    thrust (1 / thrust_to_weight) with rotors sized for its own weight.
    Gusts and wrenches are in mission time: they start at sim time start_s + start_us.
    Turbulence: the mission's ``intensity_m_s`` is the vertical sigma (MIL-F-8785C:
    sigma_w = 0.1 W20, so W20 = 10 x intensity) and ``length_scale_m`` the height that
    sets the Dryden scales (L_w = h at low altitude); it is stationary, not scheduled.
    """
    from sitl_mock.plant.airframe import Airframe
    from sitl_mock.plant.disturbance import DisturbanceEvent
    from sitl_mock.plant.wind import DrydenTurbulence, Gust, WindConfig

    def sim_s(mission_s: float) -> float:
        """Sim time [s] of a mission time, via integer microseconds (tick times are exact)."""
        return (round(mission_s * 1e6) + start_us) / 1e6

    vehicles = sorted(getattr(mission, "vehicles"), key=lambda v: v.sysid)
    sysids = [v.sysid for v in vehicles]
    if sysids != list(range(1, len(vehicles) + 1)):
        raise CliError(f"mission sysids {sysids}: sitl-mock needs sysids 1..{len(vehicles)}")
    starts = [tuple(float(x) for x in v.start_ned) for v in vehicles]
    frames: dict[str, Airframe] = {}
    for v in vehicles:
        af = v.airframe
        if af.name not in frames:
            try:
                frames[af.name] = Airframe(mass_kg=float(af.mass_kg), diagonal_m=float(af.diagonal_m),
                                           inertia_diag_kg_m2=tuple(float(j) for j in af.inertia_kg_m2))
            except ValueError as exc:
                raise CliError(f"mission airframe {af.name!r}: {exc}") from None
    airframes = tuple(frames[v.airframe.name] for v in vehicles)
    yaws = [float(v.start_yaw_deg) for v in vehicles]
    for pos in starts:
        if pos[2] > 0.0:
            raise CliError(f"mission start {pos} is below ground (NED z > 0)")
    o = mission.origin  # type: ignore[attr-defined]
    dist = mission.disturbances  # type: ignore[attr-defined]
    w = dist.wind
    turb = None
    if w.turbulence is not None:
        turb = DrydenTurbulence(wind_speed_20ft_m_s=10.0 * w.turbulence.intensity_m_s,
                                altitude_m=w.turbulence.length_scale_m)
    gusts = tuple(Gust(start_s=sim_s(g.start_s), build_up_s=g.build_up_s, peak_m_s=g.peak_m_s,
                       direction_ned=tuple(g.direction_ned), hold_s=g.hold_s) for g in w.gusts)
    events = tuple(
        DisturbanceEvent(start_s=sim_s(r.start_s), force_ned_n=tuple(r.force_ned_n),
                         torque_frd_nm=tuple(r.torque_frd_nm),
                         end_s=math.inf if r.duration_s is None else sim_s(r.start_s + r.duration_s),
                         vehicles=tuple(s - 1 for s in r.sysids) if r.sysids else None)
        for r in dist.wrenches)
    kwargs = dict(origin_lla=(float(o.lat_deg), float(o.lon_deg), float(o.alt_m)),
                  contact_distance_m=float(mission.contact_distance_m),  # type: ignore[attr-defined]
                  wind=WindConfig(mean_ned_m_s=tuple(w.mean_ned_m_s), gusts=gusts, turbulence=turb),
                  disturbances=events, airframes=airframes)
    return starts, yaws, kwargs


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    try:
        cfg = parse_args(argv)
    except CliError as exc:
        print(f"sitl-mock: error: {exc}", file=sys.stderr)
        return EXIT_BAD_ARGS
    from sitl_mock.io.runner import Sim, SimIOError

    stop = {"flag": False}

    def _on_signal(signum: int, frame: object) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    try:
        sim = Sim(cfg)
    except SimIOError as exc:
        print(f"sitl-mock: error: {exc}", file=sys.stderr)
        return EXIT_IO
    print(sim.describe(), flush=True)
    if cfg.signing is not None:
        unsigned = ", ".join(sorted(MAV.mavlink_map[i].msgname for i in PX4_UNSIGNED_ALLOWLIST))
        print(f"sitl-mock: MAVLink 2 signing on (key id {cfg.signing.key.fingerprint}); unsigned frames "
              f"accepted: {unsigned} only; refusals counted as unsigned, bad_signature, replay", flush=True)
    def _event(text: str) -> None:
        print(f"sitl-mock: {text}", flush=True)

    try:
        sim.run(lambda: stop["flag"], on_event=_event)
    finally:
        sim.close()
    print(sim.summary(), flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

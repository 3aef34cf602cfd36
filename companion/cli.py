"""`companion`: the per-UAV flight process, field style.

    companion --connect URL --mission FILE [--sysid N] [--swarm mcast:GROUP:PORT|fanout:HOST:BASE]
              [--gp off|on|at=SECONDS] [--no-camera-term] [--start-utc UNIX_S] [--log-dir DIR]
    companion --connect udpin:0.0.0.0:14540 [--altitude-m 5] [--hold-s 30]      (hover job, no mission)

On a terminal it shows one live status screen (rich); otherwise plain lines. Ctrl-C hands
the vehicle to AUTO.LAND (unless the vehicle left OFFBOARD for its failsafe or a GCS: the
companion then leaves it in that mode, as it never takes a vehicle back by itself). Exit codes: 0 done/stopped, 1 flight sequence failed, 2 bad
arguments, 3 no vehicle at start (or, with --exit-on-link-loss-s, the link lost that long). Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from companion.app import EXIT_FAILED, EXIT_NO_VEHICLE, EXIT_USAGE, Companion, CompanionConfig, MissionFetchError
from companion.config import ConfigError, parse_gp_mode
from companion.link.connection import LinkError, parse_connection
from companion.link.signing import SigningKeyError, parse_signing_key
from companion.link.swarm_bus import DEFAULT_SWARM, SwarmBusError, parse_swarm


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="companion", description="swarmnav companion: fly one PX4 vehicle in offboard")
    p.add_argument("--connect", default="udpin:0.0.0.0:14540",
                   help="pymavlink connection string (default udpin:0.0.0.0:14540, PX4 SITL instance 0)")
    p.add_argument("--sysid", type=int, default=None, help="vehicle system id to fly (default: first autopilot heard)")
    p.add_argument("--mission", type=Path, default=None,
                   help="mission YAML (origin, controller, airframe); the schedule is downloaded from the vehicle")
    p.add_argument("--swarm", default=DEFAULT_SWARM,
                   help=f"swarm bus: mcast:GROUP:PORT or fanout:HOST:BASE_PORT (default {DEFAULT_SWARM})")
    p.add_argument("--gp", default=None, metavar="off|on|at=SECONDS",
                   help="GP compensation (default: the mission's gp.switch_on_s)")
    p.add_argument("--no-camera-term", action="store_true", help="fly without the camera term (an ablation)")
    p.add_argument("--start-utc", type=float, default=None,
                   help="mission t = 0 as UTC seconds since the Unix epoch (default: agreed over the swarm bus)")
    p.add_argument("--model-mass-kg", type=_positive, default=None,
                   help="mass the controller assumes (default: the mission's airframe); a model error for the GP")
    p.add_argument("--gp-sync-refit", action="store_true",
                   help="install GP refits at fixed vehicle times (reproducible lockstep runs)")
    p.add_argument("--log-dir", type=Path, default=None,
                   help="write companion_<sysid>.csv (internals) and companion_<sysid>.tlog here")
    p.add_argument("--altitude-m", type=_positive, default=5.0, help="hover job: height above home [m]")
    p.add_argument("--hold-s", type=_positive, default=None, help="hover job: hold this long then land")
    p.add_argument("--hover-throttle", type=float, default=None,
                   help="override MPC_THR_HOVER (default: read it from the vehicle)")
    p.add_argument("--heartbeat-timeout-s", type=_positive, default=10.0, help="wait this long for the vehicle")
    p.add_argument("--exit-on-link-loss-s", type=_positive, default=None, metavar="S",
                   help="exit (code 3) after S s without a vehicle message (default: never; the loss is "
                        "reported after 5 s and the companion keeps listening)")
    p.add_argument("--log-csv", type=Path, default=None, help="write controller internals to this CSV")
    p.add_argument("--tlog", type=Path, default=None, help="write the MAVLink traffic (both ways) to this .tlog")
    p.add_argument("--plain", action="store_true", help="plain status lines even on a terminal")
    p.add_argument("--signing-key", default=None, metavar="FILE|HEX",
                   help="MAVLink 2 signing of the vehicle link and the swarm bus: a file holding the 32-byte "
                        "key (raw or 64 hex digits; prefer a file: a HEX argument shows in process listings) "
                        "or 64 hex digits")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        parse_connection(args.connect)
        parse_swarm(args.swarm)
        if args.gp is not None:
            parse_gp_mode(args.gp)
        signing_key = parse_signing_key(args.signing_key) if args.signing_key is not None else None
    except (LinkError, SwarmBusError, ConfigError, SigningKeyError) as exc:
        print(f"companion: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.hover_throttle is not None and not 0.0 < args.hover_throttle < 1.0:
        print("companion: --hover-throttle must be in (0, 1)", file=sys.stderr)
        return EXIT_USAGE
    if args.gp is not None and args.mission is None:
        print("companion: --gp needs --mission", file=sys.stderr)
        return EXIT_USAGE
    log_csv, tlog = args.log_csv, args.tlog
    if args.log_dir is not None:
        if args.sysid is None:
            print("companion: --log-dir needs --sysid (the files are named after it)", file=sys.stderr)
            return EXIT_USAGE
        args.log_dir.mkdir(parents=True, exist_ok=True)
        log_csv = log_csv or args.log_dir / f"companion_{args.sysid}.csv"
        tlog = tlog or args.log_dir / f"companion_{args.sysid}.tlog"
    live = sys.stdout.isatty() and not args.plain
    cfg = CompanionConfig(
        connect=args.connect, vehicle_sysid=args.sysid, mission_file=args.mission, swarm=args.swarm,
        gp_mode=args.gp, camera=not args.no_camera_term, model_mass_kg=args.model_mass_kg,
        start_utc_s=args.start_utc, sync_refit=args.gp_sync_refit, altitude_m=args.altitude_m,
        hold_s=args.hold_s, hover_throttle=args.hover_throttle, heartbeat_timeout_s=args.heartbeat_timeout_s,
        log_csv=log_csv, tlog=tlog, live=live, signing_key=signing_key, exit_on_link_loss_s=args.exit_on_link_loss_s,
    )
    screen = None
    if live:
        from companion.status_screen import StatusScreen
        screen = StatusScreen()

    def say(line: str) -> None:
        if screen is not None:
            screen.event(line)
        else:
            print(f"companion: {line}", flush=True)

    comp = Companion(cfg, say, on_status=screen.update if screen is not None else None)
    interrupts = 0

    def on_signal(signum, frame):  # type: ignore[no-untyped-def]
        nonlocal interrupts
        interrupts += 1
        if interrupts > 1:
            raise KeyboardInterrupt
        comp.stop_event.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        if screen is not None:
            with screen:
                return comp.run()
        return comp.run()
    except LinkError as exc:
        print(f"companion: {exc}", file=sys.stderr)
        return EXIT_NO_VEHICLE
    except (MissionFetchError, ConfigError, SwarmBusError) as exc:
        print(f"companion: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("companion: interrupted twice; exiting without waiting for the vehicle", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

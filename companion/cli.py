"""`companion`: the per-UAV flight process, field style.

    companion --connect udpin:0.0.0.0:14540 [--sysid N] [--altitude-m 5] [--hold-s 30]

Exit codes: 0 done/stopped, 1 flight sequence failed, 2 bad arguments, 3 no vehicle or
link lost. Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from companion.app import EXIT_FAILED, EXIT_NO_VEHICLE, EXIT_USAGE, Companion, CompanionConfig, MissionFetchError
from companion.link.connection import LinkError, parse_connection


def _positive(text: str) -> float:
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="companion", description="swarmnav companion: fly one PX4 vehicle in offboard")
    p.add_argument("--connect", default="udpin:0.0.0.0:14540",
                   help="pymavlink connection string (default udpin:0.0.0.0:14540, PX4 SITL instance 0)")
    p.add_argument("--sysid", type=int, default=None, help="vehicle system id to fly (default: first autopilot heard)")
    p.add_argument("--altitude-m", type=_positive, default=5.0, help="hover height above the start point [m]")
    p.add_argument("--climb-rate-m-s", type=_positive, default=1.0, help="mean climb rate [m/s]")
    p.add_argument("--hold-s", type=_positive, default=None, help="hover this long then land (default: until Ctrl-C)")
    p.add_argument("--hover-throttle", type=float, default=None,
                   help="override MPC_THR_HOVER (default: read it from the vehicle)")
    p.add_argument("--heartbeat-timeout-s", type=_positive, default=10.0, help="wait this long for the vehicle")
    p.add_argument("--log-csv", type=Path, default=None, help="write controller internals to this CSV")
    p.add_argument("--tlog", type=Path, default=None, help="write received MAVLink traffic to this .tlog")
    p.add_argument("--mission", type=Path, default=None,
                   help="mission YAML (origin, controller parameters); the schedule is downloaded from the vehicle")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        parse_connection(args.connect)
    except LinkError as exc:
        print(f"companion: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.hover_throttle is not None and not 0.0 < args.hover_throttle < 1.0:
        print("companion: --hover-throttle must be in (0, 1)", file=sys.stderr)
        return EXIT_USAGE
    cfg = CompanionConfig(
        connect=args.connect, vehicle_sysid=args.sysid, altitude_m=args.altitude_m,
        climb_rate_m_s=args.climb_rate_m_s, hold_s=args.hold_s, hover_throttle=args.hover_throttle,
        heartbeat_timeout_s=args.heartbeat_timeout_s, log_csv=args.log_csv, tlog=args.tlog,
        mission_file=args.mission,
    )

    def say(line: str) -> None:
        print(f"companion: {line}", flush=True)

    comp = Companion(cfg, say)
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
        return comp.run()
    except LinkError as exc:
        print(f"companion: {exc}", file=sys.stderr)
        return EXIT_NO_VEHICLE
    except MissionFetchError as exc:
        print(f"companion: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("companion: interrupted twice; exiting without waiting for the vehicle", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

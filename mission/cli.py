"""`mission` command line: validate, upload and download swarm missions.

Exit codes: 0 success; 1 a link or transfer failed (vehicle not heard, connection
cannot be opened, timeout, vehicle refused, verification mismatch); 2 the mission file
or the command line is invalid (including a malformed --connect string).
Errors are one line each on stderr (``file:line:col: field: message; expected ...`` for
mission files), never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable, Sequence

import yaml

from mission.messages import MavFrame, MissionItemInt
from mission.model import Mission, MissionError, load_mission
from mission.protocol import ProtocolConfig, Progress

EXIT_OK, EXIT_TRANSFER, EXIT_INVALID = 0, 1, 2
DEFAULT_GCS_URL = "udpin:0.0.0.0:14550"   # every vehicle's GCS link sends here (PX4 SITL convention)
_FRAMES = {"global": MavFrame.GLOBAL_INT, "relative": MavFrame.GLOBAL_RELATIVE_ALT_INT}
_ITEM_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
                "x", "y", "z", "mission_type")


class UsageError(Exception):
    """Bad command-line input (exit 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def _out(text: str) -> None:
    print(text, flush=True)


def _err(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _load_valid(path: str, notes: bool = False):  # type: ignore[no-untyped-def]
    """(mission, validation report) of a valid mission file, else MissionError; ``notes``
    prints the validator's notes (validate and fly; upload and download stay one line)."""
    from mission.validate import validate
    mission = load_mission(path)
    report = validate(mission)
    for note in report.notes if notes else ():
        _out(f"{path}: note: {note}")  # information, like the close passes: stdout
    if report.issues:
        raise MissionError(report.issues)
    return mission, report


def cmd_validate(args: argparse.Namespace) -> int:
    mission, report = _load_valid(args.file, notes=True)
    hops = sum(len(v.hops) for v in mission.vehicles)
    _out(f"{args.file}: valid: mission '{mission.name}', {len(mission.vehicles)} vehicles, {hops} hops, "
         f"{mission.end_s:g} s")
    passes = report.close_passes
    if passes:
        p = passes[0]
        n, e, d = p.midpoint_ned_m
        _out(f"{args.file}: note: {len(passes)} encounter(s) where straight-line hops pass closer than the safety "
             f"distance {mission.controller.safety_distance_m:g} m, for the controller to resolve; first: sysid "
             f"{p.sysid_a} and {p.sysid_b} at t = {p.t_s:.1f} s, {p.distance_m:.2f} m apart near NED "
             f"({n:.1f}, {e:.1f}, {d:.1f})")
    return EXIT_OK


def _config(args: argparse.Namespace) -> ProtocolConfig:
    """The protocol timing of the command line; also refuses a malformed --connect (both exit 2)."""
    from mission.transfer import ConnectionStringError, check_connection_string
    try:
        check_connection_string(args.connect)
    except ConnectionStringError as exc:
        raise UsageError(f"mission: {exc}") from None
    try:
        return ProtocolConfig(retry_timeout_s=args.retry_timeout_s, max_retries=args.retries)
    except ValueError as exc:
        raise UsageError(f"mission: {exc}") from None


def _connect(args: argparse.Namespace, sysids: list[int]):  # type: ignore[no-untyped-def]
    from companion.link.signing import SigningKeyError, parse_signing_key
    from mission.transfer import LinkError, open_gcs, wait_vehicles
    try:
        key = parse_signing_key(args.signing_key) if args.signing_key is not None else None
    except SigningKeyError as exc:
        raise UsageError(f"mission: {exc}") from None
    conn = open_gcs(args.connect, signing_key=key)
    seen = wait_vehicles(conn, sysids, args.wait_s)
    missing = sorted(set(sysids) - seen)
    if missing:
        conn.close()
        guard = getattr(conn, "signing_guard", None)
        raise LinkError(f"vehicle {', '.join(map(str, missing))} not heard on {args.connect} within "
                        f"{args.wait_s:g} s; is sitl-mock (or the vehicle) running and sending there?"
                        + (guard.hint() if guard is not None else ""))
    return conn


def cmd_upload(args: argparse.Namespace) -> int:
    from mission.items import mission_items
    from mission.transfer import TransferError, upload_verified
    mission, _ = _load_valid(args.file)
    sysids = list(mission.sysids)
    if args.vehicle is not None:
        if args.vehicle not in sysids:
            raise UsageError(f"mission upload: vehicle {args.vehicle} is not in {args.file} "
                             f"(sysids {', '.join(map(str, sysids))})")
        sysids = [args.vehicle]
    config = _config(args)
    conn = _connect(args, sysids)
    failures = 0
    try:
        for sysid in sysids:
            items = mission_items(mission, sysid, frame=_FRAMES[args.frame])
            try:
                upload_verified(conn, sysid, items, config, on_event=_progress(args, sysid))
            except TransferError as exc:
                _err(f"mission upload: {exc}")
                failures += 1
                continue
            _out(f"vehicle {sysid}: uploaded {len(items)} items, verified by download")
    finally:
        conn.close()
    return EXIT_TRANSFER if failures else EXIT_OK


def _progress(args: argparse.Namespace, sysid: int) -> Callable[[object], None] | None:
    if not args.verbose:
        return None

    def show(ev: object) -> None:
        if isinstance(ev, Progress):
            _err(f"vehicle {sysid}: {ev.operation.value} {ev.done}/{ev.total}")
    return show


def items_to_yaml(sysid: int, items: Sequence[MissionItemInt]) -> str:
    """The saved form of a download: sysid and the items' fields, exactly as received."""
    rows = [{f: (int(getattr(i, f)) if f not in ("param1", "param2", "param3", "param4", "z")
                 else float(getattr(i, f))) for f in _ITEM_FIELDS} for i in items]
    return yaml.safe_dump({"sysid": sysid, "items": rows}, sort_keys=False, default_flow_style=None, width=200)


def compare_with_mission(mission: Mission, sysid: int, items: Sequence[MissionItemInt]) -> str:
    """One line saying whether ``items`` are what ``mission`` gives vehicle ``sysid``."""
    from mission.items import ItemsError, items_to_schedule, mission_items
    from mission.messages import items_wire_equal
    if sysid not in mission.sysids:
        return f"vehicle {sysid} is not in mission '{mission.name}'"
    if items_wire_equal(list(items), mission_items(mission, sysid)):
        return f"vehicle {sysid} holds its schedule of mission '{mission.name}' ({len(mission.vehicle(sysid).hops)} hops)"
    try:
        sched = items_to_schedule(items, mission.origin)
    except ItemsError as exc:
        return f"vehicle {sysid} holds a mission that is not a schedule: {exc}"
    return (f"vehicle {sysid} holds a different schedule than mission '{mission.name}' gives it "
            f"({len(sched.hops)} hops instead of {len(mission.vehicle(sysid).hops)}, or other poses or times)")


def cmd_download(args: argparse.Namespace) -> int:
    from mission.transfer import download
    config = _config(args)
    reference = load_mission(args.mission) if args.mission else None
    conn = _connect(args, [args.vehicle])
    try:
        items = download(conn, args.vehicle, config)
    finally:
        conn.close()
    text = items_to_yaml(args.vehicle, items)
    if args.out:
        try:
            Path(args.out).write_text(text, encoding="utf-8")
        except OSError as exc:
            raise UsageError(f"mission download: cannot write {args.out}: {exc.strerror or exc}") from None
        _out(f"vehicle {args.vehicle}: {len(items)} items saved to {args.out}")
    else:
        sys.stdout.write(text)
    if reference is not None:
        _out(compare_with_mission(reference, args.vehicle, items))
    return EXIT_OK


def _link_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", default=DEFAULT_GCS_URL,
                   help=f"pymavlink connection string (default {DEFAULT_GCS_URL})")
    p.add_argument("--wait-s", type=float, default=10.0, help="how long to wait for the vehicles' heartbeats")
    p.add_argument("--retry-timeout-s", type=float, default=1.5,
                   help="resend after this long without an answer (MAVLink default 1.5 s; PX4 uses 0.25 s)")
    p.add_argument("--retries", type=int, default=5, help="resends per step before giving up (MAVLink default 5)")
    p.add_argument("-v", "--verbose", action="store_true", help="show transfer progress")
    p.add_argument("--debug", action="store_true", help="log every mission message sent and received (stderr)")
    p.add_argument("--signing-key", default=None, metavar="FILE|HEX",
                   help="MAVLink 2 signing: a file holding the 32-byte key (raw or 64 hex digits; prefer a "
                        "file: a HEX argument shows in process listings) or 64 hex digits")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mission", description="Swarm missions: validate, upload, download, fly.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    v = sub.add_parser("validate", help="check a mission file (exit 0 valid, 2 invalid)")
    v.add_argument("file")
    v.set_defaults(func=cmd_validate)
    u = sub.add_parser("upload", help="upload each vehicle its items and verify by downloading back")
    u.add_argument("file")
    u.add_argument("--vehicle", type=int, help="only this sysid (default: every vehicle of the mission)")
    u.add_argument("--frame", choices=sorted(_FRAMES), default="global",
                   help="global: MAV_FRAME_GLOBAL_INT, altitude AMSL; relative: GLOBAL_RELATIVE_ALT_INT")
    _link_options(u)
    u.set_defaults(func=cmd_upload)
    d = sub.add_parser("download", help="print or save the mission a vehicle holds")
    d.add_argument("--vehicle", type=int, required=True, help="sysid of the vehicle")
    d.add_argument("--out", help="write the items to this YAML file instead of printing them")
    d.add_argument("--mission", help="also say whether the vehicle holds its schedule of this mission file")
    _link_options(d)
    d.set_defaults(func=cmd_download)
    from mission.fly_cli import add_fly_parser
    add_fly_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mission`` console script."""
    from mission.transfer import ConnectionStringError, LinkError, TransferError
    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "func", None):
            raise UsageError("mission: a command is required: validate, upload, download or fly (see mission --help)")
        if getattr(args, "debug", False):
            import logging
            logging.basicConfig(level=logging.DEBUG, format="%(name)s: %(message)s")
        return int(args.func(args))
    except MissionError as exc:
        for issue in exc.issues:
            _err(str(issue))
        return EXIT_INVALID
    except UsageError as exc:
        _err(str(exc))
        return EXIT_INVALID
    except ConnectionStringError as exc:
        _err(f"mission: {exc}")
        return EXIT_INVALID
    except (LinkError, TransferError) as exc:
        _err(f"mission: {exc}")
        return EXIT_TRANSFER
    except KeyboardInterrupt:
        _err("mission: interrupted")
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI promises one line, never a traceback
        _err(f"mission: internal error: {type(exc).__name__}: {exc}")
        return EXIT_TRANSFER


if __name__ == "__main__":
    sys.exit(main())

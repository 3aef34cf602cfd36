"""Connection strings and the vehicle handshake.

Connection strings are pymavlink's (``udpin:0.0.0.0:14540``, ``udpout:127.0.0.1:14580``,
``tcp:127.0.0.1:5760``, ``/dev/ttyACM0,921600``); MAVSDK's ``udpin://host:port`` spelling is
accepted too. A string is validated before anything is opened, so a typo gives one clear
error instead of pymavlink silently opening a log file of that name.
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")  # MAVLink 2 framing, as PX4 speaks on its links

from pymavlink import mavutil  # noqa: E402

from companion.link.wire import COMPID_AUTOPILOT  # noqa: E402

_NET_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
_NET_RE = re.compile(r"^(?P<scheme>[a-z]+):(?://)?(?P<host>[^:/\s]+):(?P<port>\d+)$")
_SERIAL_RE = re.compile(r"^(?P<dev>/dev/[^,\s]+|COM\d+)(?:,(?P<baud>\d+))?$")


class LinkError(Exception):
    """A connection could not be set up; the message is fit to show a user."""


@dataclass(frozen=True)
class ConnectionSpec:
    """A validated connection: pymavlink device string and serial baud (0 for networks)."""

    device: str
    baud: int = 0

    @property
    def is_serial(self) -> bool:
        return self.baud > 0


def parse_connection(text: str) -> ConnectionSpec:
    """Validate a connection string; raise LinkError saying what a valid one looks like."""
    s = text.strip()
    m = _NET_RE.match(s)
    if m:
        scheme, host, port = m.group("scheme"), m.group("host"), int(m.group("port"))
        if scheme not in _NET_SCHEMES:
            raise LinkError(f"unknown connection scheme '{scheme}' in '{text}'; use one of {', '.join(_NET_SCHEMES)}")
        if not 0 < port < 65536:
            raise LinkError(f"port {port} out of range in '{text}'")
        return ConnectionSpec(device=f"{scheme}:{host}:{port}")
    m = _SERIAL_RE.match(s)
    if m:
        baud = int(m.group("baud") or 57600)
        return ConnectionSpec(device=m.group("dev"), baud=baud)
    raise LinkError(
        f"invalid connection string '{text}'; expected e.g. udpin:0.0.0.0:14540, "
        "udpout:127.0.0.1:14580, tcp:127.0.0.1:5760 or /dev/ttyACM0,921600"
    )


def open_connection(spec: ConnectionSpec, source_system: int, source_component: int):  # type: ignore[no-untyped-def]
    """Open a pymavlink connection (robust parsing: bad bytes become BAD_DATA, not exceptions)."""
    try:
        if spec.is_serial:
            if not os.path.exists(spec.device):
                raise LinkError(f"serial device {spec.device} does not exist")
            return mavutil.mavlink_connection(
                spec.device, baud=spec.baud, source_system=source_system,
                source_component=source_component, robust_parsing=True,
            )
        return mavutil.mavlink_connection(
            spec.device, source_system=source_system, source_component=source_component,
            robust_parsing=True,
        )
    except LinkError:
        raise
    except OSError as exc:
        raise LinkError(f"cannot open {spec.device}: {exc.strerror or exc}") from exc


@dataclass(frozen=True)
class VehicleIdentity:
    sysid: int
    compid: int
    autopilot: int
    vehicle_type: int


def wait_vehicle_heartbeat(conn, timeout_s: float, sysid: int | None = None) -> VehicleIdentity:  # type: ignore[no-untyped-def]
    """Wait (wall time, bounded) for an autopilot's HEARTBEAT.

    Keys on autopilot ≠ MAV_AUTOPILOT_INVALID and compid 1, never on "any heartbeat" (a
    companion's or GCS's own heartbeat is not the vehicle's); ``sysid`` narrows it further.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            who = f"vehicle sysid {sysid}" if sysid else "a vehicle"
            raise LinkError(f"no heartbeat from {who} within {timeout_s:g} s; is it running and is the connection right?")
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=min(remaining, 0.5))
        if msg is None:
            continue
        if msg.autopilot == mavutil.mavlink.MAV_AUTOPILOT_INVALID:
            continue
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if src_comp != COMPID_AUTOPILOT:
            continue
        if sysid is not None and src_sys != sysid:
            continue
        return VehicleIdentity(sysid=src_sys, compid=src_comp, autopilot=msg.autopilot, vehicle_type=msg.type)

"""The swarm bus: each companion's estimate out as MAVLink ODOMETRY, its neighbours' in.

Standard messages only, so a mesh radio can carry the same bytes:

- ODOMETRY (#331) from (vehicle sysid, compid 191): time_usec = the UTC instant of the
  estimate in microseconds since the Unix epoch (the spec allows Unix time; vehicles' boot
  clocks differ, their SYSTEM_TIME UTC does not), frame_id MAV_FRAME_LOCAL_NED = the
  *mission origin's* NED (the frame every vehicle shares; never a vehicle's own local
  frame), child_frame_id MAV_FRAME_BODY_FRD with the velocity in body FRD (as PX4 sends
  it), q body -> NED, pose_covariance the upper triangle of the 6x6 position/attitude
  covariance (only the diagonal is filled), velocity_covariance likewise.
- NAMED_VALUE_INT "T0_UTC" from (sysid, 191): this vehicle's proposal for the mission start,
  whole seconds of UTC (companion.agent explains the agreement).

Transports (``--swarm URL``):
- ``mcast:GROUP:PORT`` (default ``mcast:239.255.76.67:14600``): one multicast group; every
  companion of a network hears every other with no configuration. On one machine the
  group is looped back (IP_MULTICAST_LOOP), so our own datagrams come back: they are
  recognised by sysid and ignored.
- ``fanout:HOST:BASE``: unicast where a network carries no multicast; vehicle s listens on
  HOST:BASE+s and sends to BASE+j for every other sysid j of the mission.
  ``fanout:HOST:BASE:SEND_BASE`` sends to SEND_BASE+j instead: a relay in between (a radio
  gateway, or a fault proxy in tests) forwards SEND_BASE+j to BASE+j.

Signing (``companion --signing-key``): every frame sent is MAVLink 2 signed and only
correctly signed frames are accepted; the others are counted by kind, ``unsigned``,
``bad_signature`` or ``replay`` (companion.link.signing), and dropped. Nothing is accepted
unsigned on the bus: it carries no HEARTBEAT or RADIO_STATUS.

Receiving never raises: undecodable datagrams are counted (``bad_frames``), frames from
another component or an unexpected message are counted and dropped (``other``), and so
are implausible ones (``implausible``): a UTC stamp or start proposal outside
2015..2100, a non-unit quaternion, a start proposal that differs from the one that
sysid made before (a proposal is fixed once made, companion.agent).
"""

from __future__ import annotations

import math
import socket
import struct
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from companion.link.signing import SigningGuard, SigningKey
from companion.link.wire import COMPID_ONBOARD_COMPUTER
from companion.neighbours import NeighbourReport

DEFAULT_SWARM = "mcast:239.255.76.67:14600"
START_NAME = "T0_UTC"
MAX_DATAGRAMS_PER_POLL = 256
UTC_RANGE_S = (1.4200704e9, 4.1024448e9)
"""Plausible UTC [s]: 2015-01-01 (MAVLink 2's signing epoch) to 2100-01-01 (companion.link.plausibility)."""
QUAT_NORM_TOLERANCE = 0.01
"""|norm - 1| of a float32 unit quaternion (companion.core.ekf)."""


class SwarmBusError(Exception):
    """A swarm bus URL that cannot be used."""


@dataclass(frozen=True)
class SwarmSpec:
    kind: str  # "mcast" or "fanout"
    host: str
    port: int
    send_port: int | None = None
    """fanout only: send to send_port + sysid instead of port + sysid (a relay in between)."""


def parse_swarm(text: str) -> SwarmSpec:
    parts = text.split(":")
    if not (len(parts) == 3 and parts[0] in ("mcast", "fanout")) and not (len(parts) == 4 and parts[0] == "fanout"):
        raise SwarmBusError(f"--swarm {text!r}: expected mcast:GROUP:PORT or fanout:HOST:BASE_PORT[:SEND_BASE_PORT]")
    try:
        ports = [int(v) for v in parts[2:]]
        socket.inet_aton(parts[1])
    except (ValueError, OSError):
        raise SwarmBusError(f"--swarm {text!r}: expected a dotted IPv4 address and a port number") from None
    for port in ports:
        if not 1 <= port <= 65535 - 255:
            raise SwarmBusError(f"--swarm {text!r}: port {port} out of range")
    if parts[0] == "mcast" and not 224 <= int(parts[1].split(".")[0]) <= 239:
        raise SwarmBusError(f"--swarm {text!r}: {parts[1]} is not a multicast group (224.0.0.0/4)")
    return SwarmSpec(parts[0], parts[1], ports[0], ports[1] if len(ports) > 1 else None)


@dataclass
class BusCounters:
    sent: int = 0
    received: int = 0
    neighbour_reports: int = 0
    start_proposals: int = 0
    bad_frames: int = 0
    other: int = 0
    implausible: int = 0
    send_errors: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replay: int = 0


@dataclass(frozen=True)
class OwnState:
    """What we publish: mission-frame NED estimate at UTC ``t_utc_s``."""

    t_utc_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    q_wxyz: np.ndarray
    pos_var_m2: np.ndarray
    vel_var_m2_s2: np.ndarray


def _triangle(diag6: np.ndarray) -> list[float]:
    out = []
    for i in range(6):
        for j in range(i, 6):
            out.append(float(diag6[i]) if i == j else 0.0)
    return out


_DIAG_INDEX = (0, 6, 11, 15, 18, 20)  # diagonal entries of a row-major upper triangle of 6x6


@dataclass
class Received:
    reports: list[NeighbourReport] = field(default_factory=list)
    proposals: dict[int, int] = field(default_factory=dict)


class SwarmBus:
    """UDP end of the swarm bus for vehicle ``sysid`` (peers: the mission's other sysids)."""

    def __init__(self, spec: SwarmSpec, sysid: int, peers: tuple[int, ...],
                 signing_key: SigningKey | None = None) -> None:
        self.spec, self.sysid = spec, sysid
        self.peers = tuple(p for p in peers if p != sysid)
        self.counters = BusCounters()
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=COMPID_ONBOARD_COMPUTER)
        self._mav.robust_parsing = True
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._guard: SigningGuard | None = None
        if signing_key is not None:
            SigningGuard.install(self._mav, signing_key, allow_unsigned=())
            self._guard = SigningGuard.install(self._parser, signing_key, allow_unsigned=())
        self._proposals: dict[int, int] = {}  # the first start proposal heard from each sysid
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        try:
            if spec.kind == "mcast":
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                if hasattr(socket, "SO_REUSEPORT"):
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
                s.bind(("", spec.port))
                iface = socket.inet_aton("127.0.0.1")
                s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, struct.pack("4s4s", socket.inet_aton(spec.host), iface))
                s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, iface)
                s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
                s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
                self._dests = [(spec.host, spec.port)]
            else:
                s.bind((spec.host, spec.port + sysid))
                send = spec.port if spec.send_port is None else spec.send_port
                self._dests = [(spec.host, send + p) for p in self.peers]
        except OSError as exc:
            s.close()
            raise SwarmBusError(f"swarm bus {spec.kind}:{spec.host}:{spec.port}: {exc}") from None
        s.setblocking(False)
        self.sock = s

    def close(self) -> None:
        self.sock.close()

    def _send(self, msg) -> None:  # type: ignore[no-untyped-def]
        self._send_bytes(_pack(self._mav, msg))

    def _send_bytes(self, buf: bytes) -> None:
        for d in self._dests:
            try:
                self.sock.sendto(buf, d)
                self.counters.sent += 1
            except OSError:
                self.counters.send_errors += 1

    @staticmethod
    def encode_odometry(mav: mavlink.MAVLink, s: OwnState) -> bytes:
        """The ODOMETRY frame of ``s`` (module docstring), packed by ``mav`` (its sysid/compid/seq)."""
        R = Rotation.from_quat([s.q_wxyz[1], s.q_wxyz[2], s.q_wxyz[3], s.q_wxyz[0]]).as_matrix()
        v_frd = R.T @ s.vel_ned_m_s
        pose_cov = _triangle(np.concatenate([s.pos_var_m2, [math.nan] * 3]))
        vel_cov = _triangle(np.concatenate([s.vel_var_m2_s2, [math.nan] * 3]))
        msg = mavlink.MAVLink_odometry_message(
            int(s.t_utc_s * 1e6), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
            *(float(v) for v in s.pos_ned_m), [float(v) for v in s.q_wxyz], *(float(v) for v in v_frd),
            math.nan, math.nan, math.nan, pose_cov, vel_cov, 0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)
        return _pack(mav, msg)

    def publish(self, s: OwnState) -> None:
        self._send_bytes(self.encode_odometry(self._mav, s))

    def propose_start(self, t0_utc_s: int, now_boot_ms: int) -> None:
        self._send(mavlink.MAVLink_named_value_int_message(now_boot_ms & 0xFFFFFFFF, START_NAME.encode(), int(t0_utc_s)))

    def poll(self) -> Received:
        """Everything waiting on the socket (bounded), decoded."""
        out = Received()
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data = self.sock.recv(2048)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.counters.bad_frames += 1
                break
            self.datagram(data, out)
        return out

    def datagram(self, data: bytes, out: Received) -> None:
        """Decode one datagram into ``out`` (what ``poll`` does with each; no I/O)."""
        self.counters.received += 1
        try:
            msgs = self._parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink raises many types on garbage; count and drop
            self.counters.bad_frames += 1
            return
        if not msgs:
            self.counters.bad_frames += 1
        for m in msgs:
            try:
                self._accept(m, out)
            except Exception:  # noqa: BLE001 - a decoded but hostile message must not kill the companion
                self.counters.bad_frames += 1

    def _accept(self, m, out: Received) -> None:  # type: ignore[no-untyped-def]
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            if self._guard is not None and m.reason == "Invalid signature":
                kind = self._guard.take_reject()
                setattr(self.counters, kind, getattr(self.counters, kind) + 1)
                return
            self.counters.bad_frames += 1
            return
        src = m.get_srcSystem()
        if m.get_srcComponent() != COMPID_ONBOARD_COMPUTER or src == self.sysid:
            self.counters.other += 1
            return
        if mtype == "ODOMETRY" and m.frame_id == mavlink.MAV_FRAME_LOCAL_NED:
            q = np.array(m.q, dtype=float)
            nq = float(np.linalg.norm(q))
            if (not math.isfinite(nq) or abs(nq - 1.0) > QUAT_NORM_TOLERANCE
                    or not UTC_RANGE_S[0] <= m.time_usec / 1e6 <= UTC_RANGE_S[1]):
                self.counters.implausible += 1
                return
            q = q / nq
            R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
            v = np.array([m.vx, m.vy, m.vz], dtype=float)
            vel = R @ v if m.child_frame_id == mavlink.MAV_FRAME_BODY_FRD else v
            cov = np.array(m.pose_covariance, dtype=float)
            var = np.array([cov[i] for i in _DIAG_INDEX[:3]])
            var = np.where(np.isfinite(var), var, 1.0)
            out.reports.append(NeighbourReport(src, m.time_usec / 1e6, np.array([m.x, m.y, m.z], dtype=float), vel, var))
            self.counters.neighbour_reports += 1
        elif mtype == "NAMED_VALUE_INT" and _name(m.name) == START_NAME:
            first = self._proposals.setdefault(src, int(m.value))
            if first != m.value or not UTC_RANGE_S[0] <= m.value <= UTC_RANGE_S[1]:
                if first == m.value:
                    del self._proposals[src]
                self.counters.implausible += 1
                return
            out.proposals[src] = int(m.value)
            self.counters.start_proposals += 1
        else:
            self.counters.other += 1


def _pack(mav: mavlink.MAVLink, msg) -> bytes:  # type: ignore[no-untyped-def]
    """Pack with ``mav``'s ids and sequence number, then advance the sequence (pack alone does not)."""
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf


def _name(raw) -> str:  # type: ignore[no-untyped-def]
    if isinstance(raw, bytes):
        raw = raw.decode(errors="replace")
    return raw.rstrip("\x00")

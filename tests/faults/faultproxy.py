"""A bad radio between MAVLink endpoints on 127.0.0.1: drops, delays and blackouts by schedule.

    python tests/faults/faultproxy.py --pipe LISTEN:FORWARD [--relay IN:OUT ...]
        [--clock wall|boot|utc] [--fault SPEC ...] [--seed N] [--stats FILE] [--max-wall-s S]

Routes (UDP ports on 127.0.0.1):
- ``--pipe LISTEN:FORWARD`` — a vehicle link cut in two. The proxy binds LISTEN (where the
  vehicle sends, e.g. its API port 14540+i) and sends what arrives there to FORWARD (where
  the companion listens with ``udpin:``) from a second socket; what the companion answers
  on that socket goes back to the vehicle's last source address. Direction ``down`` is
  vehicle -> companion, ``up`` the answers.
- ``--relay IN:OUT`` — one way: bind IN, send what arrives to OUT (direction ``relay``).
  The swarm bus's ``fanout:HOST:BASE:SEND_BASE`` sends vehicle p's traffic to SEND_BASE+p;
  one relay SEND_BASE+p:BASE+p per vehicle puts the proxy on every link of the bus.

Faults (``--fault``, repeatable, comma-separated keys; every key optional):
``drop=P`` probability of losing a frame (1 = all), ``delay=S`` seconds of the proxy's
clock before a datagram is delivered, ``from=T,to=T`` the window in that clock,
``sysid=N`` only frames from that MAVLink source system, ``msgid=N`` only that message,
``dir=down|up|relay`` only that direction. Frames are judged one by one (a datagram may
carry several); a datagram's surviving frames are delivered together, after the largest
delay that applies to any of them.

Clock (``--clock``): ``wall`` seconds since the proxy started; ``boot`` the vehicle's time
(the newest time_boot_ms of ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED or
GLOBAL_POSITION_INT passing through, in s); ``utc`` the swarm's (the newest ODOMETRY
time_usec or SYSTEM_TIME time_unix_usec, in s). In lockstep the vehicle's and the swarm's
clocks are sim time, so a schedule in them means the same flight on a fast or a slow
machine. The stamp clocks advance on arrival, before any fault applies.

Bounded: at most MAX_QUEUE datagrams held, ``--max-wall-s`` of life (default 900 s).
SIGINT/SIGTERM end it; the counts per fault go to ``--stats`` as JSON and to stdout.
"""

from __future__ import annotations

import argparse
import heapq
import json
import random
import select
import signal
import socket
import struct
import sys
import time
from dataclasses import dataclass, field

HOST = "127.0.0.1"
MAX_QUEUE = 20_000
"""Datagrams held for delayed delivery at most (a 200 ms delay of a 3-vehicle bus holds ~20)."""
MAX_DATAGRAM = 65_535
BOOT_MSGIDS = (30, 31, 32, 33)
"""ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, GLOBAL_POSITION_INT: time_boot_ms first."""
UTC_MSGIDS = (331, 2)
"""ODOMETRY (time_usec, UTC on the swarm bus), SYSTEM_TIME (time_unix_usec): a uint64 first."""
_V1, _V2 = 0xFE, 0xFD


@dataclass(frozen=True)
class Frame:
    raw: bytes
    sysid: int
    msgid: int
    payload: bytes


def split_frames(data: bytes) -> list[Frame] | None:
    """The MAVLink 1/2 frames of one datagram, or None if it is not a clean sequence of them
    (such a datagram is passed on or dropped whole, never cut)."""
    out, i = [], 0
    while i < len(data):
        magic = data[i]
        if magic == _V2 and i + 10 <= len(data):
            n, incompat = data[i + 1], data[i + 2]
            end = i + 10 + n + 2 + (13 if incompat & 0x01 else 0)
            msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            sysid, payload = data[i + 5], data[i + 10:i + 10 + n]
        elif magic == _V1 and i + 6 <= len(data):
            n = data[i + 1]
            end = i + 6 + n + 2
            sysid, msgid, payload = data[i + 3], data[i + 5], data[i + 6:i + 6 + n]
        else:
            return None
        if end > len(data):
            return None
        out.append(Frame(data[i:end], sysid, msgid, payload))
        i = end
    return out


def stamp_s(frame: Frame, clock: str) -> float | None:
    """The frame's time in ``clock`` (module docstring), or None if it carries none."""
    p = frame.payload + bytes(8)  # MAVLink 2 trims trailing zero bytes
    if clock == "boot" and frame.msgid in BOOT_MSGIDS:
        return struct.unpack_from("<I", p)[0] / 1e3
    if clock == "utc" and frame.msgid in UTC_MSGIDS:
        return struct.unpack_from("<Q", p)[0] / 1e6
    return None


@dataclass
class Fault:
    spec: str
    drop: float = 0.0
    delay_s: float = 0.0
    t_from: float = float("-inf")
    t_to: float = float("inf")
    sysid: int | None = None
    msgid: int | None = None
    direction: str | None = None
    seen: int = 0
    dropped: int = 0
    delayed: int = 0
    first_s: float | None = None
    last_s: float | None = None

    def applies(self, f: Frame, direction: str, now_s: float) -> bool:
        return (self.t_from <= now_s < self.t_to and (self.sysid is None or f.sysid == self.sysid)
                and (self.msgid is None or f.msgid == self.msgid)
                and (self.direction is None or direction == self.direction))


_KEYS = {"drop": ("drop", float), "delay": ("delay_s", float), "from": ("t_from", float), "to": ("t_to", float),
         "sysid": ("sysid", int), "msgid": ("msgid", int)}
"""--fault key: (Fault field, type); ``dir`` is checked on its own."""


def parse_fault(text: str) -> Fault:
    """``drop=0.3,delay=0.2,from=5,to=10,sysid=2,msgid=32,dir=down`` (module docstring)."""
    f = Fault(text)
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, _, val = part.partition("=")
        if key == "dir" and val in ("down", "up", "relay"):
            f.direction = val
            continue
        try:
            name, kind = _KEYS[key]
            setattr(f, name, kind(val))
        except (KeyError, ValueError):
            raise ValueError(f"--fault {text!r}: bad item {part!r}") from None
    if not (0.0 <= f.drop <= 1.0 and 0.0 <= f.delay_s <= 60.0 and f.t_from <= f.t_to):
        raise ValueError(f"--fault {text!r}: drop in [0, 1], delay in [0, 60] s, from <= to")
    return f


@dataclass
class Proxy:
    """The pure decision: which frames of a datagram go, and when (no I/O)."""

    faults: list[Fault]
    clock: str = "wall"
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    now_s: float = 0.0

    def judge(self, data: bytes, direction: str, wall_s: float) -> tuple[bytes, float]:
        """(bytes to deliver, delay in the proxy's clock); empty bytes: all dropped."""
        frames = split_frames(data)
        units = frames if frames is not None else [Frame(data, -1, -1, b"")]
        if self.clock == "wall":
            self.now_s = wall_s
        else:
            for fr in units:
                t = stamp_s(fr, self.clock)
                if t is not None and t > self.now_s:
                    self.now_s = t
        keep, delay = [], 0.0
        for fr in units:
            lost = False
            for f in self.faults:
                if not f.applies(fr, direction, self.now_s):
                    continue
                f.seen += 1
                f.first_s = self.now_s if f.first_s is None else f.first_s
                f.last_s = self.now_s
                if f.drop > 0.0 and (f.drop >= 1.0 or self.rng.random() < f.drop):
                    f.dropped += 1
                    lost = True
                    break
                if f.delay_s > 0.0:
                    f.delayed += 1
                    delay = max(delay, f.delay_s)
            if not lost:
                keep.append(fr.raw)
        return b"".join(keep), delay

    def stats(self) -> dict:
        return {"clock": self.clock, "now_s": self.now_s,
                "faults": [{"spec": f.spec, "seen": f.seen, "dropped": f.dropped, "delayed": f.delayed,
                            "first_s": f.first_s, "last_s": f.last_s} for f in self.faults]}


def _port_pair(text: str) -> tuple[int, int]:
    a, _, b = text.partition(":")
    pa, pb = int(a), int(b)
    if not (0 < pa < 65536 and 0 < pb < 65536):
        raise argparse.ArgumentTypeError(f"{text!r}: two UDP ports PORT:PORT")
    return pa, pb


def run(args: argparse.Namespace) -> int:
    proxy = Proxy([parse_fault(s) for s in args.fault], args.clock, random.Random(args.seed))
    socks: dict[int, tuple[socket.socket, str, object]] = {}  # fd -> (socket, direction, destination)
    peer: dict[str, tuple[str, int] | None] = {}

    def bind(port: int) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind((HOST, port))
        s.setblocking(False)
        return s

    for k, (listen, forward) in enumerate(args.pipe):
        a, b = bind(listen), bind(0)
        key = f"pipe{k}"
        peer[key] = None
        socks[a.fileno()] = (a, "down", (b, (HOST, forward), key))
        socks[b.fileno()] = (b, "up", (a, None, key))
    for port_in, port_out in args.relay:
        s = bind(port_in)
        socks[s.fileno()] = (s, "relay", (s, (HOST, port_out), None))
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__("now", True))
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__("now", True))
    queue: list[tuple[float, int, socket.socket, tuple[str, int], bytes]] = []
    seq, overflow = 0, 0
    t0 = time.monotonic()
    while not stop["now"] and time.monotonic() - t0 < args.max_wall_s:
        ready, _, _ = select.select(list(socks), [], [], 0.002)
        wall = time.monotonic() - t0
        for fd in ready:
            s, direction, (out_sock, dest, key) = socks[fd]
            try:
                data, addr = s.recvfrom(MAX_DATAGRAM)
            except OSError:
                continue
            if direction == "down":
                peer[key] = addr
            elif direction == "up":
                dest = peer[key]
                if dest is None:
                    continue
            data, delay = proxy.judge(data, direction, wall)
            if not data:
                continue
            if len(queue) >= MAX_QUEUE:
                overflow += 1
                continue
            seq += 1
            heapq.heappush(queue, (proxy.now_s + delay, seq, out_sock, dest, data))
        if proxy.clock == "wall":
            proxy.now_s = time.monotonic() - t0
        while queue and queue[0][0] <= proxy.now_s:
            _, _, out_sock, dest, data = heapq.heappop(queue)
            try:
                out_sock.sendto(data, dest)
            except OSError:
                pass  # nobody listening yet (ICMP port unreachable) or a full buffer: a lost packet
    stats = {**proxy.stats(), "wall_s": time.monotonic() - t0, "queue_overflow": overflow, "held_at_exit": len(queue)}
    text = json.dumps(stats)
    print(text, flush=True)
    if args.stats:
        with open(args.stats, "w") as fh:
            fh.write(text + "\n")
    for s, _, _ in socks.values():
        s.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="faultproxy", description=__doc__.split("\n\n")[0])
    p.add_argument("--pipe", type=_port_pair, action="append", default=[], metavar="LISTEN:FORWARD")
    p.add_argument("--relay", type=_port_pair, action="append", default=[], metavar="IN:OUT")
    p.add_argument("--clock", choices=("wall", "boot", "utc"), default="wall")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--stats", default=None, metavar="FILE")
    p.add_argument("--max-wall-s", type=float, default=900.0)
    args = p.parse_args(argv)
    if not args.pipe and not args.relay:
        p.error("give at least one --pipe or --relay")
    try:
        for s in args.fault:
            parse_fault(s)
    except ValueError as exc:
        p.error(str(exc))
    return run(args)


if __name__ == "__main__":
    sys.exit(main())

"""Fuzz the MAVLink receive paths of the mock, the companion and the swarm bus, in process.

Every frame of fuzz/frames.py's ``FrameSource`` (junk, mutated, random payloads,
implausible well-formed frames spoofing sysid 1 / compid 1 for the vehicle paths and
sysid 1 / compid 191 for the bus) goes through:

- mock: ``sitl_mock.io.link.Codec.parse_datagram`` -> ``ParamServer.handle`` /
  ``MissionServer.handle`` / ``timesync_reply`` / ``Autopilot.handle`` (as VehicleNode
  routes them);
- companion: pymavlink's robust parser -> ``VehicleLink.recv`` (source filter) ->
  ``decode_into`` with the ``InputGate`` -> ``Agent.step`` every ``STEP_EVERY`` frames,
  between a plausible 50 Hz hover stream (the vehicle at rest at 5 m);
- swarm bus: ``SwarmBus.datagram`` -> ``NeighbourTable.update``.

With ``--signed`` every path has a MAVLink 2 key set, as ``--signing-key`` sets it (the
mock's ``Codec`` with PX4's unsigned allowlist, the companion's link parser and the bus
with none), the plausible hover stream is signed with the key, and a quarter of the
hostile frames are signed ones: ``forged`` (a plausible or implausible frame signed with
another key), ``replayed`` (a correctly signed frame seen before, sent again),
``signed_mutated`` (a correctly signed frame with bytes changed and its CRC fixed: the
signature no longer matches) and ``signed_implausible`` (implausible content correctly
signed, on a link id of its own: what a stolen key allows, which the input gate, not the
signature, must stop). Each refusal is counted by kind (unsigned, bad_signature, replay).

Invariants checked at the end (a failure raises AssertionError): no exception escaped a
receive path; every mock parameter is finite and within its range; the companion's
estimate is finite and within ESTIMATE_TOL_M of the hover point; every neighbour in the
table is finite. Counters are printed with frames/s.

Run: python fuzz/fuzz_receive.py [--frames 100000] [--seed 1] [--signed]
"""

from __future__ import annotations

import argparse
import math
import socket
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from frames import FrameSource, refix_crc  # noqa: E402

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

STEP_EVERY = 50
"""Hostile frames between two companion agent steps (and plausible vehicle samples)."""
ESTIMATE_TOL_M = 1.0
"""The estimate of a vehicle at rest may not leave this radius [m]: 1 sigma of the
published position (EkfConfig.position_sigma_m), far above the filter's own drift here."""
HOVER_NED_M = (0.0, 0.0, -5.0)
KEY = bytes(range(7, 39))
"""The key of --signed (any 32 bytes but zeros)."""
OTHER_KEY = bytes(range(100, 132))
ATTACKER_LINK_ID = 7
"""Link id of the correctly signed hostile frames: a stream of its own, so that they do not
race the plausible stream's timestamps (a sender with the key chooses its link id)."""
REPLAY_POOL = 64
"""Correctly signed frames kept to replay (the latest ones)."""


class SignedSource:
    """Hostile frames for signed links (module docstring): ``FrameSource``'s unsigned kinds
    three times in four, else one of the signed kinds, drawn from the same generator."""

    KINDS = ("forged", "replayed", "signed_mutated", "signed_implausible")

    def __init__(self, rng: np.random.Generator, sysid: int, compid: int, pool: list[bytes]) -> None:
        from companion.link.signing import SigningGuard, SigningKey

        self.rng = rng
        self.plain = FrameSource(rng, sysid, compid)
        self.forger = FrameSource(rng, sysid, compid)
        SigningGuard.install(self.forger.mav, SigningKey(OTHER_KEY), link_id=ATTACKER_LINK_ID)
        self.insider = FrameSource(rng, sysid, compid)
        SigningGuard.install(self.insider.mav, SigningKey(KEY), link_id=ATTACKER_LINK_ID)
        self.pool = pool  # correctly signed frames seen on the wire (shared with the hover stream)

    def remember(self, data: bytes) -> None:
        self.pool.append(data)
        del self.pool[:-REPLAY_POOL]

    def next(self) -> tuple[str, bytes]:
        if self.rng.random() < 0.75:
            return self.plain.next()
        kind = self.KINDS[int(self.rng.integers(len(self.KINDS)))]
        if kind == "forged":
            src = self.forger
            data = src.implausible() if self.rng.random() < 0.5 else src.valid()
        elif kind == "replayed" and self.pool:
            data = self.pool[int(self.rng.integers(len(self.pool)))]
        elif kind == "signed_mutated":
            b = bytearray(self.insider.valid())
            for _ in range(int(self.rng.integers(1, 4))):
                i = int(self.rng.integers(10, max(11, len(b) - 15)))  # header or payload, not CRC or signature
                b[i] ^= 1 << int(self.rng.integers(8))
            data = refix_crc(bytes(b))
        else:
            kind = "signed_implausible"
            data = self.insider.implausible()
            self.remember(data)
        return kind, data


@dataclass
class Report:
    frames: int = 0
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    kinds: Counter = field(default_factory=Counter)
    mock: dict = field(default_factory=dict)
    companion: dict = field(default_factory=dict)
    bus: dict = field(default_factory=dict)
    crashes: list = field(default_factory=list)

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else math.nan

    def lines(self) -> list[str]:
        def fmt(d: dict) -> str:
            return ", ".join(f"{k} {v}" for k, v in sorted(d.items()) if v)
        cpu = self.frames / self.cpu_seconds if self.cpu_seconds > 0 else math.nan
        return [f"{self.frames} frames in {self.seconds:.1f} s wall, {self.cpu_seconds:.1f} s CPU: "
                f"{self.frames_per_s:.0f} frames/s wall, {cpu:.0f} per CPU second "
                f"({fmt(dict(self.kinds))}); crashes {len(self.crashes)}",
                f"mock: {fmt(self.mock)}", f"companion: {fmt(self.companion)}", f"bus: {fmt(self.bus)}"]


class _MockTarget:
    def __init__(self, key: bytes | None = None) -> None:
        from sitl_mock.px4.autopilot import Autopilot, VehicleView
        from sitl_mock.io.link import Codec
        from sitl_mock.px4.mission_server import MissionServer
        from sitl_mock.px4.navigator import Navigator
        from sitl_mock.px4.param_server import ParamServer
        from sitl_mock.io.vehicle import param_getter
        from sitl_mock.world import DEFAULT_ORIGIN_LLA

        self.codec = Codec(1, signing_key=key)
        self.params = ParamServer(sysid=1, compid=1)
        self.mission = MissionServer(sysid=1, compid=1)
        get = param_getter(self.params)
        self.ap = Autopilot(1, get, Navigator(get, lambda: self.mission.items(), DEFAULT_ORIGIN_LLA))
        self.view = VehicleView(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
        self.ap.update(0.0, self.view)
        self.handled = Counter()
        self.t_s = 0.0

    def feed(self, data: bytes) -> None:
        from sitl_mock.px4.mission_server import MissionServer
        from sitl_mock.px4.param_server import ParamServer
        from sitl_mock.px4.telemetry import timesync_reply

        for msg in self.codec.parse_datagram(data):
            mtype = msg.get_type()
            self.handled[mtype] += 1
            if mtype in ParamServer.HANDLED_TYPES:
                self.params.handle(msg, self.t_s, "api")
            elif mtype in MissionServer.HANDLED_TYPES:
                self.mission.handle(msg, self.t_s, "api")
            elif mtype == "TIMESYNC":
                timesync_reply(msg, int(self.t_s * 1e6))
            else:
                self.ap.handle(msg, self.t_s)

    def tick(self) -> None:
        self.t_s += 0.02
        self.ap.update(self.t_s, self.view)
        self.params.poll(self.t_s, "api")
        self.mission.poll(self.t_s, "api")

    def check(self) -> dict:
        for name in self.params.names():
            d, v = self.params.definition(name), self.params.get(name)
            assert math.isfinite(v), f"mock parameter {name} = {v}"
            if name not in ("MAV_SYS_ID", "MAV_COMP_ID"):
                assert (d.min is None or v >= d.min) and (d.max is None or v <= d.max), f"{name} = {v} out of range"
        st = self.codec.stats
        return {"accepted": st.received, **{f"dropped_{k}": v for k, v in st.dropped.items()},
                "armed": int(self.ap.armed), "failsafes": len(self.ap.failsafe_events)}


class _FakeConn:
    """What VehicleLink reads: pymavlink's robust parser over the datagrams fed."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
        self.mav.robust_parsing = True
        self.queue: list = []

    def recv_match(self, blocking: bool = False, timeout: float | None = None):  # type: ignore[no-untyped-def]
        return self.queue.pop(0) if self.queue else None


class _CompanionTarget:
    def __init__(self, key: bytes | None = None, pool: list[bytes] | None = None) -> None:
        from companion.agent import Agent, Observations
        from companion.app import hover_schedule
        from companion.config import FlightConfig
        from companion.link.plausibility import InputGate
        from companion.link.vehicle_link import VehicleLink

        self.conn = _FakeConn()
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.link = VehicleLink(self.conn, 1)
        self.gate = InputGate(autopilot=mavlink.MAV_AUTOPILOT_PX4, vehicle_type=mavlink.MAV_TYPE_QUADROTOR)
        self.agent = Agent(1, hover_schedule(np.zeros(3), 0.0, 5.0, None), (1,), None, 0.5, FlightConfig())
        self.Observations = Observations
        self.obs = Observations()
        self.parse_errors = 0
        self.t_ms = 1000
        self.vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.guard = None
        self.pool = pool if pool is not None else []
        if key is not None:  # as companion.link.signing.sign_mavfile: nothing unsigned accepted
            from companion.link.signing import SigningGuard, SigningKey
            self.guard = SigningGuard.install(self.parser, SigningKey(key), allow_unsigned=())
            SigningGuard.install(self.vehicle, SigningKey(key))

    def _decode(self, data: bytes) -> None:
        from companion.app import decode_into

        try:
            msgs = self.parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink's parser raising is itself a finding: counted
            self.parse_errors += 1
            msgs = []
        self.conn.queue.extend(msgs)
        while (m := self.link.recv(0.0)) is not None:
            decode_into(self.obs, m, self.gate)

    def feed(self, data: bytes) -> None:
        self._decode(data)

    def tick(self) -> None:
        """One plausible 20 ms tick of the vehicle at rest at HOVER_NED_M, then an agent step."""
        self.t_ms += 20
        t = self.t_ms
        v = self.vehicle
        for msg in (mavlink.MAVLink_highres_imu_message(t * 1000, 0.0, 0.0, -9.80665, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0,
                                                       20.0, 0xFFFF),
                    mavlink.MAVLink_local_position_ned_message(t, *HOVER_NED_M, 0.0, 0.0, 0.0),
                    mavlink.MAVLink_attitude_quaternion_message(t, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)):
            data = bytes(msg.pack(v))
            if self.guard is not None:
                self.pool.append(data)
                del self.pool[:-REPLAY_POOL]
            self._decode(data)
            v.seq = (v.seq + 1) & 0xFF
        if self.obs.home is None and self.agent.offset_ned_m is None:
            self.obs.home = (np.zeros(3), None)  # the hover job's own frame
        self.agent.step(self.obs, t / 1000.0)
        self.obs = self.Observations()

    def check(self) -> dict:
        est = self.agent.ekf.estimate()
        assert np.isfinite(est.pos_ned_m).all() and np.isfinite(est.P).all(), "companion estimate not finite"
        err = float(np.linalg.norm(est.pos_ned_m - np.array(HOVER_NED_M)))
        assert err <= ESTIMATE_TOL_M, f"companion estimate {err:.2f} m off the vehicle"
        lc = self.link.counters
        ekf = {f"ekf_{k}": v for k, v in self.agent.ekf.counters.__dict__.items() if k.startswith("rejected")}
        signed = {f"refused_{k}": v for k, v in self.guard.rejected.items()} if self.guard is not None else {}
        return {"bad_frames": lc.bad_frames, "other_source": lc.other_source, "accepted": lc.accepted,
                "parser_raised": self.parse_errors, **signed, **{f"gate_{k}": v for k, v in self.gate.counts.items()},
                **ekf, "estimate_error_mm": round(err * 1000)}


class _BusTarget:
    def __init__(self, key: bytes | None = None) -> None:
        from companion.link.signing import SigningKey
        from companion.link.swarm_bus import SwarmBus, parse_swarm
        from companion.neighbours import NeighbourTable

        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
        self.bus = SwarmBus(parse_swarm(f"fanout:127.0.0.1:{max(1, port - 2)}"), 2, (1, 2, 3),
                            SigningKey(key) if key is not None else None)
        self.table = NeighbourTable(2)

    def feed(self, data: bytes) -> None:
        from companion.link.swarm_bus import Received

        out = Received()
        self.bus.datagram(data, out)
        for rep in out.reports:
            self.table.update(rep)

    def check(self) -> dict:
        v = self.table.view(1.8e9)
        assert np.isfinite(v.pos_ned_m).all() and np.isfinite(v.vel_ned_m_s).all(), "neighbour table not finite"
        self.bus.close()
        return {**self.bus.counters.__dict__, "table_rejected": self.table.rejected,
                "table_out_of_order": self.table.out_of_order, "neighbours": len(self.table)}


def run(frames: int = 100_000, seed: int = 1, signed: bool = False) -> Report:
    """Drive ``frames`` hostile frames through all three paths (with ``signed``, keys set and
    signed hostile frames too); AssertionError on a broken invariant."""
    rng = np.random.default_rng(seed)
    key = KEY if signed else None
    pool: list[bytes] = []
    if signed:
        vehicle_src = SignedSource(rng, 1, 1, pool)
        bus_src = SignedSource(rng, 1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER, pool)
    else:
        vehicle_src = FrameSource(rng, sysid=1, compid=1)  # type: ignore[assignment]
        bus_src = FrameSource(rng, sysid=1, compid=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)  # type: ignore[assignment]
    mock, comp, bus = _MockTarget(key), _CompanionTarget(key, pool), _BusTarget(key)
    rep = Report()
    for _ in range(5):
        comp.tick()  # the estimator initialized on plausible samples first
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(frames):
        kind, data = (vehicle_src if k % 3 else bus_src).next()
        rep.kinds[kind] += 1
        for name, target in (("mock", mock), ("companion", comp), ("bus", bus)):
            try:
                target.feed(data)
            except Exception as exc:  # noqa: BLE001 - the finding: a receive path raised
                rep.crashes.append((name, kind, data.hex(), repr(exc)))
        if k % STEP_EVERY == STEP_EVERY - 1:
            mock.tick()
            comp.tick()
    rep.frames = frames
    rep.seconds = time.perf_counter() - t0
    rep.cpu_seconds = time.process_time() - c0
    rep.mock, rep.companion, rep.bus = mock.check(), comp.check(), bus.check()
    assert not rep.crashes, f"{len(rep.crashes)} receive paths raised; first: {rep.crashes[0]}"
    return rep


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--signed", action="store_true", help="every path with a key set, signed hostile frames too")
    a = p.parse_args(argv)
    rep = run(a.frames, a.seed, a.signed)
    for line in rep.lines():
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

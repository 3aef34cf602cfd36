"""The batched streams (sitl_mock.px4.stream_batch, sitl_mock.io.framing, sitl_mock.io.streams)
against pymavlink's packing of telemetry.py's messages.

References: pymavlink's generated ``MAVLink_*_message.pack`` (payload ``Struct``, MAVLink 2
trailing-zero cut, header and X.25 CRC) applied to the message telemetry.py's fillers build
from the same sample; and, end to end, the datagrams ``VehicleNode.send_tick`` sends for
the same ticks of an identical world. Equality is byte for byte: both sides compute the
same double-precision values and round them to the same wire types, so there is no
tolerance to give.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from sitl_mock.cli import parse_args
from sitl_mock.io.framing import frame_buffers, frame_rows
from sitl_mock.io.link import MAV, Codec
from sitl_mock.io.runner import Sim
from sitl_mock.px4.autopilot import VehicleView
from sitl_mock.px4.stream_batch import FIELDS, SEND_IF, BatchFiller, payload_of, wire_dtype
from sitl_mock.px4.telemetry import GCS_RATES_HZ, ONBOARD_RATES_HZ, Telemetry, VehicleStatus
from sitl_mock.samples import EstimatorOrigin, SampleBlock

STATUS = VehicleStatus(base_mode=129, custom_mode=393216, system_status=4, landed_state=2,
                       home_lla=(47.3977, 8.5456, 488.0), home_ned=(0.0, 0.0, 0.0))


def random_block(rng: np.random.Generator, n: int, t_us: int) -> SampleBlock:
    """A tick of n vehicles over the ranges a flight reaches and past them: positions to
    +-3 km, speeds to +-60 m/s (past int16 at 100 cm/s units: the clamp), any attitude
    (yaw of either sign, near the pitch singularity too), NaN position setpoints on some
    axes, the loops off on some vehicles."""
    q = rng.normal(size=(n, 4))
    q[: n // 3] = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]  # pitch +90 deg: asin's argument at 1
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pos_sp = rng.uniform(-300, 300, size=(n, 3))
    pos_sp[rng.random((n, 3)) < 0.3] = np.nan
    alt = rng.uniform(-50.0, 3000.0, size=n)
    return SampleBlock(
        t_us=t_us, time_unix_us=1_766_000_000_000_000 + t_us,
        pos_ned=rng.uniform(-3000, 3000, size=(n, 3)), vel_ned=rng.uniform(-60, 60, size=(n, 3)),
        q_wxyz=q, rates_frd=rng.normal(size=(n, 3)), accel_frd=rng.normal(size=(n, 3)) * 5,
        gyro_frd=rng.normal(size=(n, 3)), lat_deg=rng.uniform(-89, 89, size=n),
        lon_deg=rng.uniform(-179.9, 179.9, size=n), alt_amsl_m=alt, rel_alt_m=alt - 488.0,
        vel_frd=rng.uniform(-60, 60, size=(n, 3)), att_on=rng.random(n) < 0.7,
        att_q_wxyz=q[::-1].copy(), att_rates_frd=rng.normal(size=(n, 3)),
        att_thrust_norm=rng.uniform(0, 1, size=n), pos_on=rng.random(n) < 0.7, pos_sp_ned=pos_sp,
        vel_sp_ned=rng.normal(size=(n, 3)) * 5, yaw_sp_rad=rng.uniform(-np.pi, np.pi, size=n),
        estimator=rng.uniform(0, 2, size=(n, 5)))


def links(rng: np.random.Generator, n: int) -> list[Telemetry]:
    """One link per vehicle, each with its own estimator origin and covariances."""
    return [Telemetry(ONBOARD_RATES_HZ, sigmas=tuple(rng.uniform(0, 2, size=3)),
                      origin=EstimatorOrigin(tuple(rng.uniform(-100, 100, size=3)), (47.0, 8.0, 400.0)))
            for _ in range(n)]


def test_wire_layout_is_pymavlinks():
    """Each batched message's dtype is its payload: the size of pymavlink's Struct, and a
    message packed by pymavlink reads back field by field through the dtype."""
    for mid in FIELDS:
        cls = MAV.mavlink_map[mid]
        dt = wire_dtype(cls)
        assert dt.itemsize == cls.unpacker.size
        msg = Telemetry(ONBOARD_RATES_HZ).prebuilt(mid)
        row = np.frombuffer(payload_of(msg), dtype=dt)[0]
        for name in cls.fieldnames:
            got, want = row[name], getattr(msg, name)
            assert np.allclose(np.asarray(got, dtype=float), np.asarray(want, dtype=float), equal_nan=True,
                               rtol=1e-7, atol=0), (cls.msgname, name)  # float32 storage of doubles


@pytest.mark.parametrize("seed", range(4))
def test_batched_frames_are_pymavlinks_frames(seed: int):
    """For random ticks of 12 vehicles with their own origins, every batched stream's frame
    equals pymavlink's ``pack`` of the message telemetry.py builds from that vehicle's
    sample, at the same sequence number; the streams sent only while a loop runs are
    skipped exactly where telemetry.py has nothing to send."""
    rng = np.random.default_rng(seed)
    n = 12
    tels = links(rng, n)
    mids = list(FIELDS)
    filler = BatchFiller({mid: [payload_of(t.prebuilt(mid)) for t in tels] for mid in mids},
                         np.array([t.origin.ned_m for t in tels]))
    for tick in range(25):
        block = random_block(rng, n, t_us=int(rng.integers(0, 2**40)))
        filler.fill(np.ones(len(mids), dtype=bool), block)
        rows = np.arange(len(mids) * n)
        valid = np.ones(len(rows), dtype=bool)
        for k, mid in enumerate(mids):
            if mid in SEND_IF:
                valid[k * n:(k + 1) * n] = getattr(block, SEND_IF[mid])
        size = np.repeat(filler.sizes, n)
        msgid = np.repeat(mids, n)
        crc = np.repeat([MAV.mavlink_map[m].crc_extra for m in mids], n)
        seq0 = np.array([int(rng.integers(0, 256))])
        out, offsets = frame_buffers(len(rows))
        counts = np.zeros(1, dtype=np.int64)
        frame_rows(filler.payload, size, msgid, crc, valid, rows, np.array([0, len(rows)]),
                   seq0, np.array([7]), np.array([1]), out, offsets, counts)
        seq = int(seq0[0])
        for k, mid in enumerate(mids):
            for i in range(n):
                r = k * n + i
                msg = tels[i].build(mid, block.sample(i), STATUS)
                assert (msg is not None) == bool(valid[r]), (mid, i)
                got = out[offsets[r]:offsets[r + 1]].tobytes()
                if msg is None:
                    assert got == b""
                    continue
                ref = MAV.MAVLink(None, srcSystem=7, srcComponent=1)
                ref.seq = seq
                assert got == msg.pack(ref), (MAV.mavlink_map[mid].msgname, i, tick)
                seq = (seq + 1) & 0xFF
        assert counts[0] == int(valid.sum())


def _sims(n: int, tmp: Path) -> list[Sim]:
    # targets nobody listens on (sending is captured before any datagram leaves); local ports ephemeral
    args = ["--vehicles", str(n), "--api-port-base", "40100", "--api-local-port-base", "0",
            "--gcs-port", "40199", "--gcs-local-port-base", "0", "--speed", "1e9", "--seed", "5", "--utc-epoch", "1766000000",
            "--param", "MIS_TAKEOFF_ALT=5.0"]
    return [Sim(parse_args(args + ["--truth-log", str(tmp / f"t{k}.csv")])) for k in range(2)]


def test_swarm_streams_send_what_send_tick_sends():
    """Two identical worlds of three vehicles (same seed), one sending through
    SwarmStreams, one vehicle at a time through VehicleNode.send_tick: over 8 s of ticks
    through arming, take-off and hover, with a STATUSTEXT and rate changes on one link
    midway, every link sends the same datagrams, byte for byte."""
    from companion.link.wire import MODE_TAKEOFF

    with tempfile.TemporaryDirectory() as tmp:
        sims = _sims(3, Path(tmp))
        sent: list[list[tuple[int, str, bytes]]] = [[], []]
        for k, sim in enumerate(sims):
            for node in sim.nodes:
                for link_id, link in node.links.items():
                    link.send_bytes = (lambda data, k=k, i=node.index, lid=link_id:
                                       sent[k].append((i, lid, bytes(data))))
        for tick in range(400):
            for k, sim in enumerate(sims):
                if tick == 10:
                    for i, ap in enumerate(sim.autopilots):
                        s = sim.world.states
                        ap.update(sim.world.t_us / 1e6, VehicleView(s.pos_ned_m[i], s.vel_ned_m_s[i],
                                                                    s.quat_wxyz[i], 0.0))
                        assert ap.arm(sim.world.t_us / 1e6)
                        ap._request_mode(MODE_TAKEOFF, sim.world.t_us / 1e6)  # noqa: SLF001
                if tick == 200:
                    sim.autopilots[1].statustexts.append((6, "batched streams test"))
                    tel = sim.nodes[2].tel["api"]
                    t_us = sim.world.t_us
                    tel.set_interval(MAV.MAVLINK_MSG_ID_ATTITUDE, 100_000, t_us)
                    tel.set_interval(MAV.MAVLINK_MSG_ID_HIGHRES_IMU, -1, t_us)
                    tel.set_interval(MAV.MAVLINK_MSG_ID_VFR_HUD, 20_000, t_us)
                cmds = sim._update_autopilots()  # noqa: SLF001 - the tick's stages one by one
                sim.world.tick(cmds, np.array([a.landed for a in sim.autopilots]))
                block = sim._sample_block()  # noqa: SLF001
                if k == 0:
                    sim._send_block(block)  # noqa: SLF001
                else:
                    t_s = sim.world.t_us / 1e6
                    for i, node in enumerate(sim.nodes):
                        node.poll_protocols(t_s)
                        node.send_tick(block.sample(i), sim._status_fns[i], node.mission_tick())  # noqa: SLF001
        for sim in sims:
            assert all(ap.armed for ap in sim.autopilots)
            sim.close()
    a, b = (sorted(s, key=lambda e: (e[0], e[1])) for s in sent)  # per link, in sending order
    assert len(a) == len(b) > 2000
    assert a == b
    seen = {m.get_type() for _, _, data in a for m in Codec(255).parse_datagram(data)}
    assert {"STATUSTEXT", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "HEARTBEAT",
            "GPS_GLOBAL_ORIGIN"} <= seen  # queued text, setpoint and status streams all compared


def test_rows_follow_onboard_and_gcs_profiles():
    """Every stream of both of PX4's link profiles the mock fills from the sample alone is
    batched, so a swarm's high-rate streams take the batched path."""
    sample_driven = set(FIELDS)
    for rates in (ONBOARD_RATES_HZ, GCS_RATES_HZ):
        fast = {mid for mid, hz in rates.items() if hz >= 10}
        assert fast <= sample_driven, [MAV.mavlink_map[m].msgname for m in fast - sample_driven]

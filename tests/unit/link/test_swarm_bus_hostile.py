"""The swarm bus's receive path and the neighbour table against implausible input (no sockets
needed: ``SwarmBus.datagram`` decodes one datagram as ``poll`` does).

Frames are packed with pymavlink as a peer companion (sysid 1, compid 191) would send
them; the bus under test is sysid 2 of the mission (1, 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.link.swarm_bus import OwnState, Received, SwarmBus, parse_swarm
from companion.neighbours import NeighbourReport, NeighbourTable
from mission.fly import consecutive_free_ports

UTC = 1.8e9


@pytest.fixture
def bus():  # type: ignore[no-untyped-def]
    port = consecutive_free_ports(4)
    b = SwarmBus(parse_swarm(f"fanout:127.0.0.1:{port}"), 2, (1, 2))
    yield b
    b.close()


def _peer() -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=1, srcComponent=191)


def _odometry(t_utc_s: float = UTC, q=(1.0, 0.0, 0.0, 0.0), pos=(1.0, 2.0, -3.0)) -> bytes:  # type: ignore[no-untyped-def]
    st = OwnState(t_utc_s, np.array(pos), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.full(3, 0.04), np.full(3, 0.01))
    buf = bytearray(SwarmBus.encode_odometry(_peer(), st))
    if q != (1.0, 0.0, 0.0, 0.0):  # re-pack with the quaternion under test
        msg = mavlink.MAVLink_odometry_message(int(t_utc_s * 1e6), 1, 12, *pos, list(q), 0.0, 0.0, 0.0,
                                               math.nan, math.nan, math.nan, [0.04] * 21, [0.01] * 21, 0, 1, 100)
        buf = bytearray(msg.pack(_peer()))
    return bytes(buf)


def _proposal(value: int) -> bytes:
    return mavlink.MAVLink_named_value_int_message(0, b"T0_UTC", value).pack(_peer())


def test_plausible_odometry_and_proposal_pass(bus):
    out = Received()
    bus.datagram(_odometry(), out)
    bus.datagram(_proposal(1_800_000_017), out)
    bus.datagram(_proposal(1_800_000_017), out)  # repeated, as companions do
    assert len(out.reports) == 1 and out.proposals == {1: 1_800_000_017}
    assert bus.counters.implausible == 0


@pytest.mark.parametrize("frame", [
    _odometry(q=(0.0, 0.0, 0.0, 0.0)), _odometry(q=(math.nan, 0.0, 0.0, 1.0)), _odometry(q=(3.0, 0.0, 0.0, 0.0)),
    _odometry(t_utc_s=1.0), _odometry(t_utc_s=1.0e13), _proposal(-5), _proposal(12),
])
def test_implausible_frames_counted_and_dropped(bus, frame):
    out = Received()
    bus.datagram(frame, out)
    assert out.reports == [] and out.proposals == {}
    assert bus.counters.implausible == 1


def test_a_proposal_is_fixed_once_made(bus):
    out = Received()
    bus.datagram(_proposal(1_800_000_017), out)
    bus.datagram(_proposal(1_800_009_999), out)
    assert out.proposals == {1: 1_800_000_017} and bus.counters.implausible == 1


def _rep(t: float, pos=(0.0, 0.0, -5.0), vel=(0.0, 0.0, 0.0), var=(0.04, 0.04, 0.04)) -> NeighbourReport:  # type: ignore[no-untyped-def]
    return NeighbourReport(1, t, np.array(pos, float), np.array(vel, float), np.array(var, float))


@pytest.mark.parametrize("rep", [
    _rep(UTC, pos=(math.nan, 0, 0)), _rep(math.inf), _rep(UTC, pos=(3e38, 0, 0)), _rep(UTC, vel=(0, 500.0, 0)),
    _rep(UTC, var=(-1.0, 0.04, 0.04)),
])
def test_table_rejects_implausible_reports(rep):
    t = NeighbourTable(2)
    assert not t.update(rep)
    assert t.rejected == 1 and len(t) == 0


def test_table_recovers_from_a_report_stamped_in_the_future():
    """A spoofed report 1e6 s ahead would hide the genuine 20 Hz stream for good; after
    rejoin_reports consecutive increasing genuine reports the table follows them again."""
    t = NeighbourTable(2)
    assert t.update(_rep(UTC))
    assert t.update(_rep(UTC + 1e6, pos=(100.0, 0.0, -5.0)))
    n = t.cfg.rejoin_reports
    took = [t.update(_rep(UTC + 0.05 * (k + 1))) for k in range(n)]
    assert took == [False] * (n - 1) + [True]
    np.testing.assert_allclose(t.view(UTC + 0.05 * n).pos_ned_m[0], [0.0, 0.0, -5.0])
    assert not t.update(_rep(UTC))  # an old report is still out of order

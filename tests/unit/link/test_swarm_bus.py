"""The swarm bus over real UDP sockets on 127.0.0.1: ODOMETRY out and in, start proposals,
own echoes, garbage. Reference for the frames: scipy's Rotation (body FRD velocity on the
wire, NED velocity in the table) and the values published."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from companion.link.swarm_bus import OwnState, SwarmBus, SwarmBusError, parse_swarm
from mission.fly import consecutive_free_ports


def _poll_until(bus: SwarmBus, want, wall_s: float = 2.0):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + wall_s
    got = []
    props = {}
    while time.monotonic() < deadline:
        r = bus.poll()
        got += r.reports
        props.update(r.proposals)
        if want(got, props):
            break
        time.sleep(0.01)
    return got, props


@pytest.mark.parametrize("kind", ["mcast", "fanout"])
def test_odometry_round_trip_and_own_echo(kind):
    port = consecutive_free_ports(8)
    url = f"mcast:239.255.76.67:{port}" if kind == "mcast" else f"fanout:127.0.0.1:{port}"
    a, b = (SwarmBus(parse_swarm(url), s, (1, 2)) for s in (1, 2))
    try:
        q = Rotation.from_euler("zyx", [1.1, 0.1, -0.2])
        x, y, z, w = q.as_quat()
        st = OwnState(1.8e9 + 12.345678, np.array([1.0, -2.0, -3.5]), np.array([0.5, 1.5, -0.2]),
                      np.array([w, x, y, z]), np.array([0.04, 0.05, 0.06]), np.array([0.01, 0.01, 0.01]))
        a.publish(st)
        a.propose_start(1_800_000_017, 1234)
        got, props = _poll_until(b, lambda g, p: g and p)
        assert len(got) == 1 and got[0].sysid == 1
        r = got[0]
        np.testing.assert_allclose(r.pos_ned_m, st.pos_ned_m, atol=1e-6)  # float32 on the wire
        np.testing.assert_allclose(r.vel_ned_m_s, st.vel_ned_m_s, atol=1e-5)
        np.testing.assert_allclose(r.pos_var_m2, st.pos_var_m2, rtol=1e-6)
        assert r.t_utc_s == pytest.approx(st.t_utc_s, abs=1e-6)
        assert props == {1: 1_800_000_017}
        # our own datagrams (looped back on multicast) never become a neighbour
        own, _ = _poll_until(a, lambda g, p: False, wall_s=0.3)
        assert own == []
    finally:
        a.close()
        b.close()


def test_garbage_is_counted_and_dropped():
    port = consecutive_free_ports(4)
    b = SwarmBus(parse_swarm(f"fanout:127.0.0.1:{port}"), 2, (1, 2))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        rng = np.random.default_rng(0)
        for _ in range(50):
            s.sendto(rng.integers(0, 256, size=rng.integers(1, 300)).astype(np.uint8).tobytes(), ("127.0.0.1", port + 2))
        s.sendto(b"\xfd" + bytes(40), ("127.0.0.1", port + 2))
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and b.counters.received < 51:
            b.poll()
            time.sleep(0.01)
        assert b.counters.received == 51
        assert b.counters.bad_frames >= 1 and b.counters.neighbour_reports == 0
    finally:
        s.close()
        b.close()


@pytest.mark.parametrize("text", ["udp:1.2.3.4:5", "mcast:10.0.0.1:14600", "fanout:localhost:14600", "mcast:239.1.1.1:x",
                                  "fanout:127.0.0.1:70000"])
def test_bad_urls_are_one_clear_error(text):
    with pytest.raises(SwarmBusError, match="--swarm"):
        parse_swarm(text)

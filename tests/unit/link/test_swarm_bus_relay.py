"""The swarm bus's ``fanout:HOST:BASE:SEND_BASE``: vehicle s listens on BASE+s and sends to
SEND_BASE+j, so a relay (a radio gateway, the fault proxy of tests/faults) sits on every
link. Reference: the bytes a plain socket sees at SEND_BASE+j, and nothing at BASE+j
unless the relay forwards it."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from companion.link.swarm_bus import OwnState, SwarmBus, SwarmBusError, parse_swarm
from mission.fly import consecutive_free_ports


def test_send_base_is_parsed_and_optional():
    assert parse_swarm("fanout:127.0.0.1:30000").send_port is None
    spec = parse_swarm("fanout:127.0.0.1:30000:31000")
    assert (spec.kind, spec.port, spec.send_port) == ("fanout", 30000, 31000)


@pytest.mark.parametrize("text", ["mcast:239.1.1.1:30000:31000", "fanout:127.0.0.1:30000:x", "fanout:127.0.0.1:30000:65500",
                                  "fanout:127.0.0.1:1:2:3"])
def test_bad_send_base_is_one_clear_error(text):
    with pytest.raises(SwarmBusError, match="--swarm"):
        parse_swarm(text)


def _poll(bus: SwarmBus, wall_s: float) -> list:
    got, deadline = [], time.monotonic() + wall_s
    while time.monotonic() < deadline and not got:
        got += bus.poll().reports
        time.sleep(0.01)
    return got


def test_traffic_goes_through_the_relay_only():
    base = consecutive_free_ports(3)
    send = consecutive_free_ports(3)
    url = f"fanout:127.0.0.1:{base}:{send}"
    a, b = SwarmBus(parse_swarm(url), 1, (1, 2)), SwarmBus(parse_swarm(url), 2, (1, 2))
    relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    relay.bind(("127.0.0.1", send + 2))
    relay.settimeout(2.0)
    try:
        st = OwnState(1.8e9, np.array([1.0, 2.0, -3.0]), np.zeros(3), np.array([1.0, 0, 0, 0]), np.full(3, 0.01), np.full(3, 0.01))
        a.publish(st)
        data, _ = relay.recvfrom(4096)  # vehicle 1's ODOMETRY for vehicle 2 reached the relay's port
        assert _poll(b, 0.3) == []  # and not vehicle 2 directly
        relay.sendto(data, ("127.0.0.1", base + 2))  # the relay forwards it
        got = _poll(b, 2.0)
        assert len(got) == 1 and got[0].sysid == 1
        np.testing.assert_allclose(got[0].pos_ned_m, st.pos_ned_m, atol=1e-6)
    finally:
        relay.close()
        a.close()
        b.close()

"""Several vehicles on one GCS port (PX4 SITL multi-vehicle: every GCS link sends to 14550).

A pymavlink ``udpin:`` GCS sends each message to every vehicle socket it has heard, so
each vehicle sees requests meant for the others and must answer only its own (the rest
is counted ``other_system`` and dropped). Reference: PX4's parameter MAV_SYS_ID equals
each instance's sysid (PX4 multi-vehicle SITL), so exactly the addressed vehicle
answers a read of it, with its own id.
"""

from __future__ import annotations

import signal
import struct
import time

import pytest
from pymavlink import mavutil

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

N = 3


def test_one_gcs_port_each_vehicle_answers_only_its_own(procs, free_udp_ports):
    api, gcs = free_udp_ports(2)
    mock = procs.start("sitl-mock", "--vehicles", str(N), "--duration-s", "60",
                       "--api-port-base", str(api), "--api-local-port-base", "0",
                       "--gcs-port", str(gcs), "--gcs-local-port-base", "0")
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs}", source_system=255, source_component=190)
    try:
        heard: set[int] = set()
        end = time.monotonic() + 15
        while heard != set(range(1, N + 1)) and time.monotonic() < end:
            m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if m is not None:
                heard.add(m.get_srcSystem())
        assert heard == set(range(1, N + 1))
        for sysid in range(1, N + 1):
            conn.mav.param_request_read_send(sysid, 1, b"MAV_SYS_ID", -1)
            answers = []
            deadline = time.monotonic() + 1.5  # the answer comes within a tick; wait for strays
            while time.monotonic() < deadline:
                m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
                if m is not None and m.param_id == "MAV_SYS_ID":
                    answers.append(m)
            assert [a.get_srcSystem() for a in answers] == [sysid], \
                f"read for vehicle {sysid} answered by {[a.get_srcSystem() for a in answers]}"
            value = struct.unpack("<i", struct.pack("<f", answers[0].param_value))[0]  # INT32 bytewise
            assert value == sysid
    finally:
        conn.close()
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    out, _ = procs.output(mock)
    assert mock.returncode == 0
    assert "other_system" in out.strip().splitlines()[-1]  # the others saw the requests and dropped them

"""Forwarding between a vehicle's links, as PX4 SITL does it (both started with ``-f``).

Reference: PX4 mavlink_main.cpp Mavlink::forward_message — a message received on one link
is passed on, bytes unchanged, to the other links with forwarding on, unless it is
addressed to this system and component exactly; HEARTBEAT is forwarded too while
MAV_HB_FORW_EN is 1 (its default, mavlink_params.c). So a companion on the onboard (API)
link is seen by the GCS: its HEARTBEAT and STATUSTEXT arrive with the companion's own
sysid/compid (1/191), while its SET_ATTITUDE_TARGET for the autopilot (1/1) is not passed
on. Every wait is bounded in wall time and in messages read.
"""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

M = mavutil.mavlink
WAIT_S = 8.0


def test_companion_heartbeat_and_statustext_reach_the_gcs(procs, free_udp_ports):
    api, gcs_port = free_udp_ports(2)
    procs.start("sitl-mock", "--vehicles", "1", "--noise", "off", "--duration-s", "60",
                "--api-port-base", str(api), "--api-local-port-base", "0",
                "--gcs-port", str(gcs_port), "--gcs-local-port-base", "0")
    companion = mavutil.mavlink_connection(f"udpin:127.0.0.1:{api}", source_system=1, source_component=191)
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, source_component=190)
    try:
        assert companion.recv_match(type="HEARTBEAT", blocking=True, timeout=15) is not None
        assert gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=15) is not None
        seen: dict[str, object] = {}
        deadline = time.monotonic() + WAIT_S
        for _ in range(100_000):
            if time.monotonic() > deadline or {"HEARTBEAT", "STATUSTEXT"} <= seen.keys():
                break
            companion.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            companion.mav.statustext_send(M.MAV_SEVERITY_INFO, b"companion ready")
            companion.mav.set_attitude_target_send(0, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.0)
            end = time.monotonic() + 0.2
            while time.monotonic() < end:
                m = gcs.recv_match(blocking=True, timeout=0.05)
                if m is None or (m.get_srcSystem(), m.get_srcComponent()) != (1, 191):
                    continue
                seen[m.get_type()] = m
        assert "HEARTBEAT" in seen and seen["HEARTBEAT"].autopilot == M.MAV_AUTOPILOT_INVALID
        assert "STATUSTEXT" in seen and seen["STATUSTEXT"].text == "companion ready"
        assert "SET_ATTITUDE_TARGET" not in seen, "a setpoint for the autopilot was forwarded"
    finally:
        companion.close()
        gcs.close()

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


def test_truth_contact_between_vehicles_is_reported(procs, free_udp_ports):
    """Vehicle 2 is flown (offboard position setpoints, pymavlink) to 0.3 m above vehicle 1,
    which sits on the ground: closer than the 0.5 m contact distance (issue 3 default), so
    the world must report exactly one contact between sysid 1 and 2. The contact is a
    crash: both vehicles are damaged (motors stop for good, vehicle 2 falls), each says so
    (STATUSTEXT EMERGENCY, HEARTBEAT MAV_STATE_FLIGHT_TERMINATION, disarmed) and refuses to
    arm again; the mock's console reports it per vehicle. The setpoints are in vehicle 2's
    own local frame, whose origin is where it booted (PX4 SITL: each instance's EKF origin,
    GPS_GLOBAL_ORIGIN): vehicle 1, spawned 4 m south of it, sits at local (-4, 0, 0)."""
    api, gcs = free_udp_ports(2)
    mock = procs.start("sitl-mock", "--vehicles", "2", "--start-ned", "0,0,0", "--start-ned", "4,0,0",
                       "--noise", "off", "--speed", "4", "--duration-s", "120",
                       "--api-port-base", str(api - 1), "--api-local-port-base", "0",
                       "--gcs-port", str(gcs), "--gcs-local-port-base", "0")
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{api}", source_system=245, source_component=190)
    M = mavutil.mavlink
    try:
        assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=15) is not None

        def setpoint(n: float, d: float) -> None:
            conn.mav.set_position_target_local_ned_send(0, 2, 1, M.MAV_FRAME_LOCAL_NED, 0x9F8,
                                                        n, 0.0, d, 0, 0, 0, 0, 0, 0, 0.0, 0.0)

        def stream(n: float, d: float, seconds: float) -> None:
            """Setpoints at 20 Hz wall (5 Hz of sim time at --speed 4, above PX4's 2 Hz) for ``seconds``."""
            for _ in range(int(seconds * 20)):
                setpoint(n, d)
                slot_end = time.monotonic() + 0.05
                for _ in range(10_000):  # drain telemetry until the next slot
                    if time.monotonic() >= slot_end:
                        break
                    m = conn.recv_match(blocking=True, timeout=max(0.0, slot_end - time.monotonic()))
                    if m is not None and m.get_type() == "STATUSTEXT" and m.text.startswith("Collision"):
                        said.append(m)

        said: list = []
        stream(0.0, -2.0, 1.0)
        conn.mav.command_long_send(2, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        conn.mav.command_long_send(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        stream(0.0, -2.0, 2.0)   # climb to 2 m beside vehicle 1
        stream(-4.0, -2.0, 2.0)  # fly over it (local x -4: vehicle 1's spawn point)
        stream(-4.0, -0.3, 3.0)  # and down to 0.3 m above it
        # the crash, as vehicle 2 reports it: motors stopped for good, disarmed, terminated
        assert [(m.text, m.severity) for m in said] == \
            [("Collision with vehicle 1: motors stopped", M.MAV_SEVERITY_EMERGENCY)]
        hb = None
        for _ in range(20):  # HEARTBEAT at 1 Hz (sim), 4 Hz wall at --speed 4
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
            if hb is not None and hb.get_srcSystem() == 2 and hb.get_srcComponent() == 1:
                break
        assert hb is not None and hb.system_status == M.MAV_STATE_FLIGHT_TERMINATION
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        conn.mav.command_long_send(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED  # damaged
    finally:
        conn.close()
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    out, _ = procs.output(mock)
    assert "contact at t=" in out and "between sysid 1 and 2" in out, out
    assert "contacts 1," in out.strip().splitlines()[-1]
    assert "sysid 1: collision with sysid 2: motors stopped" in out, out
    assert "sysid 2: collision with sysid 1: motors stopped" in out, out

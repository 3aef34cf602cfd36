"""Uploads that fail part-way leave the real ``sitl-mock``'s old mission intact.

A pymavlink client (not our mission package: an independent implementation) on the
vehicle's GCS link uploads a good mission, then uploads that fail in the ways
QGroundControl's MockLink injects and PX4 answers (PX4_NOTES "Mission protocol"): an
item in a local frame (UNSUPPORTED_FRAME), a garbage command (UNSUPPORTED), a GCS that
cancels, a GCS that falls silent (the vehicle re-requests every 250 ms of its clock and
gives up after 5 s). After each, the mission downloaded from the vehicle is the old one,
field by field.
"""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil

pytestmark = pytest.mark.integration

M = mavutil.mavlink
LAT, LON = 473977420, 85455940


def item(seq, cmd=M.MAV_CMD_NAV_WAYPOINT, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, alt=10.0):
    return dict(seq=seq, frame=frame, command=cmd, current=int(seq == 0), autocontinue=1,
                param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=LAT + 500 * seq,
                y=LON + 300 * seq, z=alt + seq)


def send_item(gcs, it):
    gcs.mav.mission_item_int_send(1, 1, it["seq"], it["frame"], it["command"], it["current"],
                                  it["autocontinue"], it["param1"], it["param2"], it["param3"],
                                  it["param4"], it["x"], it["y"], it["z"], 0)


def recv(gcs, types, deadline):
    """Next message of ``types`` from the vehicle (sysid 1), or None at ``deadline``."""
    while time.monotonic() < deadline:
        msg = gcs.recv_match(type=types, blocking=True, timeout=0.1)
        if msg is not None and msg.get_srcSystem() == 1:
            return msg
    return None


def upload(gcs, items, *, cancel_at=None, silent_at=None, timeout_s=10.0):
    """Upload with pymavlink; returns (final MISSION_ACK or None, requests seen)."""
    deadline = time.monotonic() + timeout_s
    requests = []
    gcs.mav.mission_count_send(1, 1, len(items), 0)
    while time.monotonic() < deadline:
        msg = recv(gcs, ["MISSION_REQUEST_INT", "MISSION_ACK"], min(deadline, time.monotonic() + 0.5))
        if msg is None:
            if not requests:
                gcs.mav.mission_count_send(1, 1, len(items), 0)  # our COUNT was lost
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg, requests
        requests.append(msg.seq)
        if msg.seq == cancel_at:
            gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)
            return None, requests
        if msg.seq == silent_at:
            return None, requests
        send_item(gcs, items[msg.seq])
    raise AssertionError(f"upload did not finish within {timeout_s} s (requests {requests})")


def download(gcs, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    got = None
    while got is None and time.monotonic() < deadline:
        gcs.mav.mission_request_list_send(1, 1, 0)
        got = recv(gcs, ["MISSION_COUNT"], min(deadline, time.monotonic() + 0.5))
    assert got is not None, "no MISSION_COUNT"
    items = []
    for seq in range(got.count):
        msg = None
        while msg is None and time.monotonic() < deadline:
            gcs.mav.mission_request_int_send(1, 1, seq, 0)
            msg = recv(gcs, ["MISSION_ITEM_INT"], min(deadline, time.monotonic() + 0.5))
            if msg is not None and msg.seq != seq:
                msg = None
        assert msg is not None, f"no item {seq}"
        items.append({k: getattr(msg, k) for k in item(0)})
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, 0)
    return items


def start(procs, free_udp_ports, *extra):
    api_port, gcs_port = free_udp_ports(2)
    procs.start("sitl-mock", "--vehicles", "1", "--duration-s", "300",
                "--api-port-base", str(api_port), "--api-local-port-base", "0",
                "--gcs-port", str(gcs_port), "--gcs-local-port-base", "0", *extra)
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255,
                                     source_component=190)
    hb = recv(gcs, ["HEARTBEAT"], time.monotonic() + 15.0)
    assert hb is not None, "no HEARTBEAT from the mock on the GCS link"
    return gcs


def test_failed_uploads_keep_the_old_mission(procs, free_udp_ports):
    gcs = start(procs, free_udp_ports)
    try:
        old = [item(0, M.MAV_CMD_NAV_TAKEOFF), item(1), item(2), item(3, M.MAV_CMD_NAV_LAND)]
        ack, requests = upload(gcs, old)
        assert ack.type == M.MAV_MISSION_ACCEPTED and requests == [0, 1, 2, 3]
        assert download(gcs) == old

        local = [item(0, alt=50.0), item(1, frame=M.MAV_FRAME_LOCAL_NED), item(2, alt=50.0)]
        ack, requests = upload(gcs, local)
        assert ack.type == M.MAV_MISSION_UNSUPPORTED_FRAME and requests == [0, 1]
        assert download(gcs) == old

        garbage = [item(0, alt=60.0), item(1, alt=60.0), item(2, cmd=31999)]
        ack, requests = upload(gcs, garbage)
        assert ack.type == M.MAV_MISSION_UNSUPPORTED and requests == [0, 1, 2]
        assert download(gcs) == old

        ack, requests = upload(gcs, [item(0, alt=70.0), item(1), item(2)], cancel_at=1)
        assert ack is None and requests == [0, 1]
        send_item(gcs, item(1, alt=70.0))  # too late: the transfer was cancelled
        late = recv(gcs, ["MISSION_ACK"], time.monotonic() + 2.0)
        assert late is not None and late.type == M.MAV_MISSION_ERROR
        assert download(gcs) == old
    finally:
        gcs.close()


def test_silent_gcs_is_retried_then_dropped_on_the_vehicle_clock(procs, free_udp_ports):
    # --speed 10: the vehicle's 5 s protocol timeout passes in 0.5 s of wall time, so
    # this also shows the server runs on the vehicle's clock, not on wall time.
    gcs = start(procs, free_udp_ports, "--speed", "10")
    try:
        old = [item(0, M.MAV_CMD_NAV_TAKEOFF), item(1, M.MAV_CMD_NAV_LAND)]
        ack, _ = upload(gcs, old, timeout_s=10.0)
        assert ack.type == M.MAV_MISSION_ACCEPTED
        new = [item(0, alt=80.0), item(1, alt=80.0), item(2, alt=80.0)]
        ack, requests = upload(gcs, new, silent_at=1)
        assert ack is None and requests == [0, 1]
        repeats = 0
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            msg = recv(gcs, ["MISSION_REQUEST_INT", "STATUSTEXT"], deadline)
            if msg is None or (msg.get_type() == "STATUSTEXT" and "timeout" in msg.text):
                break
            if msg.get_type() == "MISSION_REQUEST_INT":
                assert msg.seq == 1
                repeats += 1
        assert msg is not None, "the vehicle never gave up"
        # PX4: one retry per 250 ms while the last input is <= 5 s old: 20 at most; the
        # mock checks once per 20 ms control tick, so each gap is 260 ms at worst: >= 19.
        assert 19 <= repeats <= 20
        send_item(gcs, new[1])
        late = recv(gcs, ["MISSION_ACK"], time.monotonic() + 2.0)
        assert late is not None and late.type == M.MAV_MISSION_ERROR
        assert download(gcs) == old
    finally:
        gcs.close()

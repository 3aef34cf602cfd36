"""AUTO.MISSION flown by the real ``sitl-mock``: items in order, MISSION_ITEM_REACHED, truth.

A pymavlink GCS uploads takeoff (5 m) -> waypoint 10 m north with a 1 s hold -> land
(MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, PX4's mission frames), arms and sends
MAV_CMD_MISSION_START. Reference: PX4's mission behaviour (each item reached in order,
MISSION_ITEM_REACHED per item, MISSION_CURRENT following, auto-disarm after the final
landing) and the geometry of the plan, converted independently with pymap3d. The
waypoint tolerance is the acceptance radius sent with the item (0.5 m); the truth must
pass within it at 5 +/- 0.3 m (the takeoff band of test_mock_mavsdk).
"""

from __future__ import annotations

import csv
import signal
import time

import numpy as np
import pymap3d
import pytest
from pymavlink import mavutil

from sitl_mock.world import DEFAULT_ORIGIN_LLA

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

M = mavutil.mavlink
REL_INT = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
NORTH_M = 10.0
ALT_M = 5.0
ACCEPT_M = 0.5


def plan() -> list:
    lat0, lon0, h0 = DEFAULT_ORIGIN_LLA
    lat_wp, lon_wp, _ = pymap3d.ned2geodetic(NORTH_M, 0.0, -ALT_M, lat0, lon0, h0)
    nan = float("nan")
    x0, y0 = round(lat0 * 1e7), round(lon0 * 1e7)
    x1, y1 = round(float(lat_wp) * 1e7), round(float(lon_wp) * 1e7)
    return [
        (M.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, nan), x0, y0, ALT_M),
        (M.MAV_CMD_NAV_WAYPOINT, (1.0, ACCEPT_M, 0.0, nan), x1, y1, ALT_M),
        (M.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan), x1, y1, 0.0),
    ]


def recv(conn, types, timeout_s):  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout_s
    for _ in range(100_000):
        left = end - time.monotonic()
        if left <= 0:
            return None
        msg = conn.recv_match(type=types, blocking=True, timeout=min(left, 0.2))
        if msg is not None and msg.get_srcSystem() == 1:
            return msg
    return None


def upload(conn, items) -> None:  # type: ignore[no-untyped-def]
    conn.mav.mission_count_send(1, 1, len(items), 0)
    for _ in range(50):
        msg = recv(conn, ["MISSION_REQUEST_INT", "MISSION_ACK"], 3.0)
        assert msg is not None, "no mission request / ack from the vehicle"
        if msg.get_type() == "MISSION_ACK":
            assert msg.type == M.MAV_MISSION_ACCEPTED, msg
            return
        cmd, p, x, y, z = items[msg.seq]
        conn.mav.mission_item_int_send(1, 1, msg.seq, REL_INT, cmd, int(msg.seq == 0), 1, *p, x, y, z, 0)
    raise AssertionError("upload did not finish")


def command(conn, cmd, *params) -> int:  # type: ignore[no-untyped-def]
    p = list(params) + [float("nan")] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    for _ in range(20):
        ack = recv(conn, "COMMAND_ACK", 3.0)
        assert ack is not None, f"no ack for {cmd}"
        if ack.command == cmd:
            return ack.result
    raise AssertionError(f"no ack for {cmd}")


def test_auto_mission_flies_items_in_order(procs, free_udp_ports, tmp_path):
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start("sitl-mock", "--vehicles", "1", "--speed", "4", "--noise", "off",
                       "--duration-s", "200", "--api-port-base", str(api), "--api-local-port-base", "0",
                       "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth))
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs}", source_system=255, source_component=190)
    reached: list[int] = []
    try:
        assert recv(conn, "HEARTBEAT", 15.0) is not None
        assert command(conn, M.MAV_CMD_MISSION_START, 0, 2) == M.MAV_RESULT_DENIED  # no mission yet
        upload(conn, plan())
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert command(conn, M.MAV_CMD_MISSION_START, 0, 2) == M.MAV_RESULT_ACCEPTED
        end = time.monotonic() + 30.0
        armed = True
        for _ in range(100_000):
            if time.monotonic() > end or (not armed and len(reached) == 3):
                break
            msg = recv(conn, ["MISSION_ITEM_REACHED", "HEARTBEAT"], 1.0)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ITEM_REACHED":
                if not reached or reached[-1] != msg.seq:
                    reached.append(msg.seq)
            else:
                armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        assert reached == [0, 1, 2], f"items reached {reached}"
        assert not armed, "not disarmed after the mission's landing"
    finally:
        conn.close()
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    with truth.open() as f:
        rows = list(csv.DictReader(f))
    pos = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in rows])
    dist_wp = np.linalg.norm(pos - [NORTH_M, 0.0, -ALT_M], axis=1)
    k = int(np.argmin(dist_wp))
    assert dist_wp[k] <= ACCEPT_M, f"closest approach to the waypoint {dist_wp[k]:.2f} m"
    assert abs(-pos[k, 2] - ALT_M) <= 0.3
    assert pos[-1, 2] == 0.0 and abs(pos[-1, 0] - NORTH_M) < 0.5, f"landed at {pos[-1]}"
    assert rows[-1]["armed"] == "0" and rows[-1]["landed"] == "1"

"""Mission protocol of the real ``sitl-mock`` process, driven by real clients.

MAVSDK's mission_raw (native ``mavsdk`` 4.x wheel) uploads, downloads and clears on the
API link; an independent pymavlink client on the GCS link downloads the same mission
from the vehicle, so "identical" is not MAVSDK agreeing with its own cache. Reference:
the items as uploaded, compared field by field exactly (ints are ints on the wire,
floats are float32 both ways; a NaN yaw stays NaN).
"""

from __future__ import annotations

import math
import time

import pytest
from mavsdk.plugins.mission import Mission, MissionPlan
from mavsdk.plugins.mission import MissionItem as PlanItem
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
from pymavlink import mavutil

pytestmark = pytest.mark.integration

DISCOVERY_TIMEOUT_S = 15.0
FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2",
          "param3", "param4", "x", "y", "z", "mission_type")
FRAME_REL_INT, FRAME_MISSION = 6, 2
TAKEOFF, WAYPOINT, LAND, CHANGE_SPEED = 22, 16, 21, 178


def plan() -> list[MissionItem]:
    """Takeoff, two waypoints with hold and yaw, a speed change, land (global relative frame)."""
    lat, lon = 473977420, 85455940
    return [
        MissionItem(0, FRAME_REL_INT, TAKEOFF, 1, 1, 0.0, 0.0, 0.0, float("nan"), lat, lon, 5.0, 0),
        MissionItem(1, FRAME_REL_INT, WAYPOINT, 0, 1, 2.0, 0.5, 0.0, 90.0, lat + 900, lon, 5.0, 0),
        MissionItem(2, FRAME_MISSION, CHANGE_SPEED, 0, 1, 1.0, 3.0, -1.0, 0.0, 0, 0, 0.0, 0),
        MissionItem(3, FRAME_REL_INT, WAYPOINT, 0, 1, 0.0, 0.5, 0.0, -45.5, lat + 900, lon + 1300, 7.5, 0),
        MissionItem(4, FRAME_REL_INT, LAND, 0, 1, 0.0, 0.0, 0.0, float("nan"), lat, lon + 1300, 0.0, 0),
    ]


def as_tuple(item) -> tuple:
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                 for v in (getattr(item, f) for f in FIELDS))


def gcs_download(gcs, timeout_s: float = 10.0) -> list:
    """Download the mission with pymavlink (MISSION_REQUEST_INT), bounded in time and retries."""
    deadline = time.monotonic() + timeout_s

    def ask(send, mtype, match):
        while time.monotonic() < deadline:
            send()
            end = min(deadline, time.monotonic() + 0.5)
            while time.monotonic() < end:
                msg = gcs.recv_match(type=mtype, blocking=True, timeout=0.1)
                if msg is not None and msg.get_srcSystem() == 1 and match(msg):
                    return msg
        raise AssertionError(f"no {mtype} within {timeout_s} s")

    count = ask(lambda: gcs.mav.mission_request_list_send(1, 1, 0), "MISSION_COUNT", lambda m: True)
    items = []
    for seq in range(count.count):
        items.append(ask(lambda: gcs.mav.mission_request_int_send(1, 1, seq, 0),
                         "MISSION_ITEM_INT", lambda m, s=seq: m.seq == s))
    gcs.mav.mission_ack_send(1, 1, 0, 0)
    return items


@pytest.fixture
def vehicle(procs, free_udp_ports, mavsdk_autopilot):
    """(MAVSDK System, pymavlink GCS connection) on a fresh one-vehicle mock."""
    api_port, gcs_port = free_udp_ports(2)
    procs.start("sitl-mock", "--vehicles", "1", "--duration-s", "120",
                "--api-port-base", str(api_port), "--api-local-port-base", "0",
                "--gcs-port", str(gcs_port), "--gcs-local-port-base", "0")
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255,
                                     source_component=190)
    try:
        with mavsdk_autopilot(api_port, DISCOVERY_TIMEOUT_S) as system:
            yield system, gcs
    finally:
        gcs.close()


def test_mavsdk_upload_download_identical_and_seen_by_another_client(vehicle):
    system, gcs = vehicle
    mission_raw = MissionRaw(system)
    items = plan()
    mission_raw.upload_mission(items)
    back = mission_raw.download_mission()
    assert [as_tuple(i) for i in back] == [as_tuple(i) for i in items]
    assert sum(i.current for i in back) == 1  # MAVSDK's own requirement
    other = gcs_download(gcs)
    assert [as_tuple(i) for i in other] == [as_tuple(i) for i in items]


def test_mavsdk_replace_then_clear(vehicle):
    system, gcs = vehicle
    mission_raw = MissionRaw(system)
    mission_raw.upload_mission(plan())
    shorter = plan()[:2]
    mission_raw.upload_mission(shorter)  # a new upload replaces the old mission whole
    assert [as_tuple(i) for i in mission_raw.download_mission()] == [as_tuple(i) for i in shorter]
    mission_raw.clear_mission()
    assert mission_raw.download_mission() == []
    assert gcs_download(gcs) == []


def test_mavsdk_mission_plugin_round_trip(vehicle):
    """MAVSDK's high-level Mission plugin expands each item into several MAVLink items
    (waypoint, DO_CHANGE_SPEED, gimbal and camera commands in MAV_FRAME_MISSION) and
    folds them back on download, which needs exactly one current item."""
    system, _ = vehicle
    mission = Mission(system)
    nan = float("nan")
    cam, act = PlanItem.CameraAction, PlanItem.VehicleAction
    plan_items = [
        PlanItem(47.3977420, 8.5455940, 10.0, 5.0, True, nan, nan, cam.NONE, nan, nan, 1.0, 90.0,
                 nan, act.NONE),
        PlanItem(47.3980000, 8.5460000, 15.0, 3.0, False, -30.0, 0.0, cam.TAKE_PHOTO, 2.0, nan,
                 1.5, 45.0, nan, act.NONE),
    ]
    mission.upload_mission(MissionPlan(plan_items))
    back = mission.download_mission().mission_items
    assert len(back) == 2
    for want, got in zip(plan_items, back):
        # degE7 on the wire: 1e-7 deg; the rest are float32-exact values
        assert abs(got.latitude_deg - want.latitude_deg) <= 1e-7
        assert abs(got.longitude_deg - want.longitude_deg) <= 1e-7
        for name in ("relative_altitude_m", "speed_m_s", "is_fly_through", "gimbal_pitch_deg",
                     "gimbal_yaw_deg", "camera_action", "loiter_time_s", "acceptance_radius_m",
                     "yaw_deg", "vehicle_action"):
            a, b = getattr(want, name), getattr(got, name)
            assert (isinstance(a, float) and math.isnan(a) and math.isnan(b)) or a == b, name

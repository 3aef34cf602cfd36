"""The real ``sitl-mock`` process flown by the real MAVSDK library (native ``mavsdk`` 4.x).

MAVSDK connects with ``udpin://`` to the vehicle's API port, discovers it, reads its
telemetry and health, arms, takes off to 5 m, flies offboard attitude + thrust, lands
and disarms; the heights are checked in the mock's truth log (DESIGN §7), not in
MAVSDK's view. The same flight is flown by vehicle 3 of a 4-vehicle world on its own
port, while the other three must stay on the ground; before that flight MAVSDK's param
and mission_raw plugins read, write, upload, download and clear on vehicle 3, and a
pymavlink GCS checks that vehicles 1, 2, 4 kept their parameters and missions.

References and tolerances:
- takeoff height MIS_TAKEOFF_ALT = 5 m set through MAVSDK (PX4: takeoff to
  MIS_TAKEOFF_ALT when param7 is NaN); noise is off, the mock's position loop holds
  its truth, and ±0.3 m is the walking-skeleton hover band (issue 2), tighter than
  PX4's NAV_MC_ALT_RAD = 0.8 m acceptance.
- offboard attitude + thrust: thrust above MPC_THR_HOVER (0.5, the airframe's true
  hover throttle, params.Airframe) must climb, below must sink; 2 m each way is far
  above anything but a thrust response (no noise).
- flight mode after takeoff is HOLD (PX4 switches AUTO.TAKEOFF -> AUTO.LOITER).
Wall time is bounded by the --speed 2 clock and explicit deadlines on every wait.
"""

from __future__ import annotations

import csv
import math
import signal
import struct
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pymap3d
import pytest
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
from mavsdk.plugins.offboard import Attitude, Offboard, PositionGlobalYaw, VelocityBodyYawspeed
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry
from pymavlink import mavutil

from sitl_mock.world import DEFAULT_ORIGIN_LLA, grid_start

pytestmark = [
    pytest.mark.integration,
    pytest.mark.filterwarnings("ignore::ResourceWarning"),  # Procs' log files (see test_mock_params)
]

SPEED = 2.0
DISCOVERY_TIMEOUT_S = 15.0
TAKEOFF_M = 5.0


def wait_for(pred, timeout_s: float, what: str, period_s: float = 0.05):
    """Poll ``pred`` until truthy (bounded by timeout_s and by iteration count)."""
    deadline = time.monotonic() + timeout_s
    for _ in range(int(timeout_s / period_s) + 2):
        value = pred()
        if value:
            return value
        if time.monotonic() > deadline:
            break
        time.sleep(period_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def read_truth(path: Path) -> dict[int, dict[str, np.ndarray]]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    out: dict[int, dict[str, np.ndarray]] = {}
    for sysid in sorted({int(r["sysid"]) for r in rows}):
        mine = [r for r in rows if int(r["sysid"]) == sysid]
        out[sysid] = {k: np.array([float(r[k]) for r in mine]) for k in ("t_s", "z_m", "armed", "landed")}
    return out


def fly(procs, free_udp_ports, mavsdk_autopilot, tmp_path: Path, n_vehicles: int, index: int,
        before_flight: Callable[[object, int], None] | None = None) -> dict:
    """Fly vehicle ``index`` with MAVSDK; ``before_flight(system, gcs_port)`` runs after
    discovery and health, before arming."""
    api_base = free_udp_ports(1)[0]
    (gcs,) = free_udp_ports(1)
    truth = tmp_path / "truth.csv"
    mock = procs.start(
        "sitl-mock", "--vehicles", str(n_vehicles), "--speed", str(SPEED), "--noise", "off",
        "--api-port-base", str(api_base), "--api-local-port-base", "0",
        "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth),
        "--duration-s", "200")
    with mavsdk_autopilot(api_base + index, DISCOVERY_TIMEOUT_S) as system:
        tel, action, offboard = Telemetry(system), Action(system), Offboard(system)

        # --- telemetry: health, position at the expected start, level attitude
        wait_for(tel.health_all_ok, 10.0, "health_all_ok")
        if before_flight is not None:
            before_flight(system, gcs)
        def known_position():
            p = tel.position()
            return None if math.isnan(p.latitude_deg) else p

        pos = wait_for(known_position, 10.0, "a global position")
        north, east, _ = grid_start(index, n_vehicles)
        lat0, lon0, alt0 = DEFAULT_ORIGIN_LLA
        assert pos.latitude_deg == pytest.approx(lat0 + north / 111_195.0, abs=2e-6)  # 0.2 m
        assert pos.longitude_deg == pytest.approx(lon0 + east / (111_195.0 * math.cos(math.radians(lat0))), abs=3e-6)
        assert pos.absolute_altitude_m == pytest.approx(alt0, abs=0.01)
        q = tel.attitude_quaternion()
        assert q.w == pytest.approx(1.0, abs=1e-6)
        assert tel.landed_state() == LandedState.ON_GROUND and not tel.armed()

        # --- arm and take off to 5 m
        action.set_takeoff_altitude(TAKEOFF_M)
        action.arm()
        wait_for(tel.armed, 5.0, "armed")
        action.takeoff()
        wait_for(lambda: tel.position().relative_altitude_m > TAKEOFF_M - 0.2, 20.0, "takeoff to 5 m")
        wait_for(lambda: tel.flight_mode() == FlightMode.HOLD, 10.0, "HOLD after takeoff")
        assert tel.in_air()
        time.sleep(3.0 / SPEED * 2)  # hold for a few seconds of sim time

        # --- offboard attitude + thrust: altitude follows thrust
        offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.5))
        offboard.start()  # at once, as MAVSDK's examples: one setpoint is enough (offboardCheck.cpp)
        wait_for(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 5.0, "OFFBOARD")
        start_alt = tel.position().relative_altitude_m
        offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.6))
        wait_for(lambda: tel.position().relative_altitude_m > start_alt + 2.0, 15.0, "climb with thrust 0.6")
        peak = tel.position().relative_altitude_m
        offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.4))
        wait_for(lambda: tel.position().relative_altitude_m < peak - 2.0, 15.0, "descent with thrust 0.4")
        offboard.stop()  # -> HOLD
        wait_for(lambda: tel.flight_mode() == FlightMode.HOLD, 5.0, "HOLD after offboard")

        # --- land, auto-disarm, disarm
        action.land()
        wait_for(lambda: tel.landed_state() == LandedState.ON_GROUND, 40.0, "landed")
        wait_for(lambda: not tel.armed(), 10.0, "auto-disarm after landing")
        action.disarm()  # already disarmed: idempotent, accepted
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    assert mock.returncode == 0, procs.output(mock)
    return read_truth(truth)


def check_takeoff(tr: dict[str, np.ndarray]) -> None:
    alt = -tr["z_m"]
    t = tr["t_s"]
    reached = np.nonzero(alt >= TAKEOFF_M - 0.3)[0]
    assert reached.size, f"never reached {TAKEOFF_M - 0.3} m (max {alt.max():.2f} m)"
    t0 = t[reached[0]]
    win = (t >= t0) & (t <= t0 + 3.0)  # the test held >= 3 s of sim time before offboard
    assert np.all(np.abs(alt[win] - TAKEOFF_M) <= 0.3), \
        f"takeoff height {alt[win].min():.2f}..{alt[win].max():.2f} m, expected 5 +/- 0.3 m"
    assert alt.max() > TAKEOFF_M + 1.5, "the offboard climb is missing from the truth log"
    assert tr["landed"][-1] == 1 and tr["armed"][-1] == 0


def test_mavsdk_flies_single_vehicle(procs, free_udp_ports, mavsdk_autopilot, tmp_path):
    truth = fly(procs, free_udp_ports, mavsdk_autopilot, tmp_path, n_vehicles=1, index=0)
    check_takeoff(truth[1])


class Gcs:
    """Independent pymavlink ground station (sysid 255) on the shared GCS port: it asks
    each vehicle over that vehicle's own GCS link, so it sees what the vehicle holds,
    not what MAVSDK cached. Every wait is bounded in time and in retries."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                               source_component=190)

    def close(self) -> None:
        self.conn.close()

    def wait_vehicles(self, sysids: set[int], timeout_s: float = 10.0) -> None:
        """Wait for a HEARTBEAT of each (pymavlink udpin sends only to peers it heard)."""
        heard: set[int] = set()
        deadline = time.monotonic() + timeout_s
        while not sysids <= heard and time.monotonic() < deadline:
            m = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if m is not None and m.get_srcComponent() == 1:
                heard.add(m.get_srcSystem())
        assert sysids <= heard, f"GCS heard only {sorted(heard)}"

    def ask(self, sysid: int, send: Callable[[], None], mtype: str, match=lambda m: True,
            timeout_s: float = 5.0, resend: bool = True):
        """send(), then the first ``mtype`` from ``sysid`` that matches; resent every 0.5 s."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            send()
            end = min(deadline, time.monotonic() + (0.5 if resend else timeout_s))
            while time.monotonic() < end:
                m = self.conn.recv_match(type=mtype, blocking=True, timeout=0.1)
                if m is not None and m.get_srcSystem() == sysid and match(m):
                    return m
        raise AssertionError(f"no {mtype} from vehicle {sysid} within {timeout_s} s")

    def param(self, sysid: int, name: str) -> float | int:
        m = self.ask(sysid, lambda: self.conn.mav.param_request_read_send(sysid, 1, name.encode(), -1),
                     "PARAM_VALUE", lambda m: m.param_id == name)
        if m.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32:  # bytewise in the float (PX4)
            return struct.unpack("<i", struct.pack("<f", m.param_value))[0]
        return m.param_value

    def upload(self, sysid: int, items: list[MissionItem]) -> int:
        """MISSION_COUNT -> (MISSION_REQUEST_INT -> MISSION_ITEM_INT)* -> MISSION_ACK type."""
        mav = self.conn.mav
        req = self.ask(sysid, lambda: mav.mission_count_send(sysid, 1, len(items), 0),
                       "MISSION_REQUEST_INT", lambda m: m.seq == 0)
        for it in items:
            assert req.seq == it.seq

            def send(it=it) -> None:
                mav.mission_item_int_send(sysid, 1, it.seq, it.frame, it.command, it.current,
                                          it.autocontinue, it.param1, it.param2, it.param3,
                                          it.param4, it.x, it.y, it.z, 0)

            if it.seq + 1 < len(items):
                req = self.ask(sysid, send, "MISSION_REQUEST_INT", lambda m, n=it.seq + 1: m.seq == n)
        ack = self.ask(sysid, send, "MISSION_ACK")
        return ack.type

    def download(self, sysid: int) -> list:
        mav = self.conn.mav
        count = self.ask(sysid, lambda: mav.mission_request_list_send(sysid, 1, 0), "MISSION_COUNT")
        items = [self.ask(sysid, lambda s=seq: mav.mission_request_int_send(sysid, 1, s, 0),
                          "MISSION_ITEM_INT", lambda m, s=seq: m.seq == s)
                 for seq in range(count.count)]
        mav.mission_ack_send(sysid, 1, 0, 0)
        return items


MISSION_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2",
                  "param3", "param4", "x", "y", "z", "mission_type")


def as_tuple(item) -> tuple:
    """Item fields for exact comparison (NaN, MAVSDK's "unset" yaw, compares equal to NaN)."""
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                 for v in (getattr(item, f) for f in MISSION_FIELDS))


def marker_mission(sysid: int) -> list[MissionItem]:
    """A one-waypoint mission that names its vehicle (latitude offset sysid x 100 degE7)."""
    lat0, lon0, _ = DEFAULT_ORIGIN_LLA
    return [MissionItem(0, 6, 16, 1, 1, 0.0, 1.0, 0.0, 0.0, round(lat0 * 1e7) + 100 * sysid,
                        round(lon0 * 1e7), 10.0 + sysid, 0)]


def vehicle_3_services(system, gcs_port: int) -> None:
    """MAVSDK's param and mission_raw plugins against sysid 3 on its own API port, with a
    pymavlink GCS checking vehicle 3 and that vehicles 1, 2, 4 kept their state.

    References: PX4 multi-vehicle SITL (MAV_SYS_ID = instance + 1, parameters and missions
    per instance); PX4 defaults COM_OBL_RC_ACT 0 and NAV_ACC_RAD 10 m (parameter reference);
    mission items compare exactly (ints on the wire, float32 floats, NaN stays NaN)."""
    gcs = Gcs(gcs_port)
    others = (1, 2, 4)
    try:
        gcs.wait_vehicles({1, 2, 3, 4})
        for sysid in others:  # give the others a mission of their own, to see it survive
            assert gcs.upload(sysid, marker_mission(sysid)) == mavutil.mavlink.MAV_MISSION_ACCEPTED

        param = Param(system)
        assert param.get_param_int("MAV_SYS_ID") == 3
        assert param.get_param_int("COM_OBL_RC_ACT") == 0 and param.get_param_float("NAV_ACC_RAD") == 10.0
        param.set_param_int("COM_OBL_RC_ACT", 4)
        param.set_param_float("NAV_ACC_RAD", 3.5)
        assert param.get_param_int("COM_OBL_RC_ACT") == 4 and param.get_param_float("NAV_ACC_RAD") == 3.5
        assert gcs.param(3, "COM_OBL_RC_ACT") == 4 and gcs.param(3, "NAV_ACC_RAD") == 3.5

        lat0, lon0, _ = DEFAULT_ORIGIN_LLA
        x0, y0, nan = round(lat0 * 1e7), round(lon0 * 1e7), float("nan")
        items = [MissionItem(0, 6, 22, 1, 1, 0.0, 0.0, 0.0, nan, x0, y0, 5.0, 0),
                 MissionItem(1, 6, 16, 0, 1, 2.0, 0.5, 0.0, 90.0, x0 + 900, y0 - 300, 7.5, 0),
                 MissionItem(2, 6, 21, 0, 1, 0.0, 0.0, 0.0, nan, x0 + 900, y0 - 300, 0.0, 0)]
        mission = MissionRaw(system)
        mission.upload_mission(items)
        assert [as_tuple(i) for i in mission.download_mission()] == [as_tuple(i) for i in items]
        assert [as_tuple(i) for i in gcs.download(3)] == [as_tuple(i) for i in items]
        mission.clear_mission()
        assert mission.download_mission() == [] and gcs.download(3) == []

        for sysid in others:
            assert gcs.param(sysid, "MAV_SYS_ID") == sysid
            assert gcs.param(sysid, "COM_OBL_RC_ACT") == 0, f"vehicle {sysid} param changed"
            assert gcs.param(sysid, "NAV_ACC_RAD") == 10.0, f"vehicle {sysid} param changed"
            assert [as_tuple(i) for i in gcs.download(sysid)] == \
                [as_tuple(i) for i in marker_mission(sysid)], f"vehicle {sysid} mission changed"
    finally:
        gcs.close()


def test_mavsdk_flies_vehicle_3_of_4(procs, free_udp_ports, mavsdk_autopilot, tmp_path):
    truth = fly(procs, free_udp_ports, mavsdk_autopilot, tmp_path, n_vehicles=4, index=2, before_flight=vehicle_3_services)
    assert sorted(truth) == [1, 2, 3, 4]
    check_takeoff(truth[3])
    for sysid in (1, 2, 4):
        assert np.all(truth[sysid]["z_m"] == 0.0) and np.all(truth[sysid]["armed"] == 0), \
            f"vehicle {sysid} moved though only vehicle 3 was commanded"


def test_mavsdk_mission_raw_flight(procs, free_udp_ports, mavsdk_autopilot, tmp_path):
    """MAVSDK mission_raw uploads takeoff (5 m) -> waypoint 15 m N, 5 m E (acceptance radius
    1 m) -> land there, arms and starts the mission; PX4 flies it in AUTO.MISSION and
    disarms after landing. Reference: the plan, converted with pymap3d; the truth must
    pass within the item's 1 m acceptance radius and land within 0.3 m of the waypoint
    (the position loop holds its truth with noise off)."""
    import pymap3d
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw

    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start("sitl-mock", "--speed", "4", "--noise", "off", "--duration-s", "300",
                       "--api-port-base", str(api), "--api-local-port-base", "0",
                       "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth))
    lat0, lon0, h0 = DEFAULT_ORIGIN_LLA
    wp_ned = (15.0, 5.0, -5.0)
    lat1, lon1, _ = pymap3d.ned2geodetic(*wp_ned, lat0, lon0, h0)
    x0, y0 = round(lat0 * 1e7), round(lon0 * 1e7)
    x1, y1 = round(float(lat1) * 1e7), round(float(lon1) * 1e7)
    nan = float("nan")
    items = [MissionItem(0, 6, 22, 1, 1, 0.0, 0.0, 0.0, nan, x0, y0, 5.0, 0),
             MissionItem(1, 6, 16, 0, 1, 0.0, 1.0, 0.0, nan, x1, y1, 5.0, 0),
             MissionItem(2, 6, 21, 0, 1, 0.0, 0.0, 0.0, nan, x1, y1, 0.0, 0)]
    with mavsdk_autopilot(api, DISCOVERY_TIMEOUT_S) as system:
        tel, action, mission = Telemetry(system), Action(system), MissionRaw(system)
        wait_for(tel.health_all_ok, 10.0, "health_all_ok")
        mission.upload_mission(items)
        action.arm()
        mission.start_mission()
        wait_for(lambda: tel.flight_mode() == FlightMode.MISSION, 5.0, "MISSION mode")
        wait_for(lambda: mission.mission_progress().current == 3, 40.0, "all items done")
        wait_for(lambda: not tel.armed(), 20.0, "disarm after the mission's landing")
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    with truth.open() as f:
        pos = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in csv.DictReader(f)])
    closest = np.min(np.linalg.norm(pos - wp_ned, axis=1))
    assert closest <= 1.0, f"passed the waypoint at {closest:.2f} m"
    assert np.hypot(*(pos[-1, :2] - wp_ned[:2])) <= 0.3 and pos[-1, 2] == 0.0, f"landed at {pos[-1]}"


def test_mavsdk_offboard_start_right_after_the_first_setpoint(procs, free_udp_ports, mavsdk_autopilot, tmp_path):
    """MAVSDK's offboard example, step for step: it arms on the ground, sets one attitude
    setpoint (level, thrust 0) and calls ``offboard.start()`` at once; PX4 accepts
    because a setpoint arrived within COM_OF_LOSS_T (commander
    HealthAndArmingChecks/checks/offboardCheck.cpp: the signal is ``data_is_recent``, no
    hysteresis on gaining it). Then thrust up and ``offboard.stop()`` (MAVSDK asks for Hold).

    Tolerances: HEARTBEAT must show OFFBOARD within 3 s of ``start()`` (MAVSDK stops its
    setpoint stream otherwise, PX4_NOTES "What MAVSDK needs"); thrust 0.7 is well above
    the airframe's hover throttle (0.5), so 1 m in the truth log within 5 s of sim time
    separates a climb from anything thrust 0 would give (noise off). Then the example's
    other setpoint kinds: ``set_velocity_body`` (BODY_NED velocity, rotated by the
    attitude, mavlink_receiver.cpp) must carry the vehicle 3 m north; ``set_position_global``
    (GLOBAL_INT, altitude above home) must bring it within 0.5 m of the pymap3d reference
    point (the position loop holds its truth within centimetres with noise off; 0.5 m
    leaves room for the hold not having settled)."""
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start("sitl-mock", "--speed", str(SPEED), "--noise", "off", "--duration-s", "120",
                       "--api-port-base", str(api), "--api-local-port-base", "0",
                       "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth))
    with mavsdk_autopilot(api, 15.0) as system:
        tel, action, offboard = Telemetry(system), Action(system), Offboard(system)
        wait_for(tel.health_all_ok, 10.0, "health_all_ok")
        action.arm()
        wait_for(tel.armed, 5.0, "armed")
        offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.0))  # the example's initial setpoint
        offboard.start()
        wait_for(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 3.0, "OFFBOARD after start()")
        offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.7))
        wait_for(lambda: tel.position().relative_altitude_m > 1.0, 5.0 / SPEED + 2.0, "climb with thrust 0.7")

        # set_velocity_body: SET_POSITION_TARGET_LOCAL_NED in BODY_NED; heading north, so
        # 2 m/s forward and 1 m/s up is north and up (PX4 rotates by the attitude)
        offboard.set_velocity_body(VelocityBodyYawspeed(2.0, 0.0, -1.0, 0.0))
        wait_for(lambda: tel.position_velocity_ned().position.north_m > 3.0, 6.0 / SPEED + 2.0,
                 "3 m north with set_velocity_body")
        # set_position_global: SET_POSITION_TARGET_GLOBAL_INT, altitude above home
        lat, lon, _ = pymap3d.ned2geodetic(10.0, -5.0, -4.0, *DEFAULT_ORIGIN_LLA)
        offboard.set_position_global(PositionGlobalYaw(float(lat), float(lon), 4.0, 0.0,
                                                       PositionGlobalYaw.AltitudeType.REL_HOME))

        def near_target():
            ned = tel.position_velocity_ned().position
            return math.dist((ned.north_m, ned.east_m, ned.down_m), (10.0, -5.0, -4.0)) < 0.5

        wait_for(near_target, 15.0 / SPEED + 3.0, "the set_position_global target")
        offboard.stop()
        wait_for(lambda: tel.flight_mode() == FlightMode.HOLD, 5.0, "HOLD after stop()")
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    assert mock.returncode == 0, procs.output(mock)
    with truth.open() as f:
        heights = [-float(r["z_m"]) for r in csv.DictReader(f)]
    assert max(heights) > 1.0, f"the truth log never shows the climb (max {max(heights):.2f} m)"

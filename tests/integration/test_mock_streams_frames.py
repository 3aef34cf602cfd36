"""PX4's link streams and per-vehicle local frames, through the real ``sitl-mock`` process.

pymavlink decodes everything over real UDP on 127.0.0.1. What is pinned, and where it was
read:
- Rates: PX4 src/modules/mavlink/mavlink_main.cpp (``streams_mode_onboard``,
  ``streams_mode_normal``) and SITL's ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink
  (``mavlink stream -r 50`` on the GCS link for POSITION_TARGET_LOCAL_NED,
  LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE, ATTITUDE_QUATERNION, ATTITUDE_TARGET).
  Rates are counted per control tick: every tick's datagram ends with ATTITUDE_QUATERNION
  (50 Hz on both links), so over K ticks a stream of f Hz appears f K / 50 times, +-1 for
  where the window cuts its schedule.
- Field meanings: the stream classes in PX4 src/modules/mavlink/streams/ (ATTITUDE,
  VFR_HUD.hpp, ALTITUDE.hpp, ESTIMATOR_STATUS.hpp, ATTITUDE_TARGET.hpp,
  POSITION_TARGET_LOCAL_NED.hpp, GPS_GLOBAL_ORIGIN.hpp) and MAVLink common.xml. Each is
  checked against other messages of the same tick (same datagram, so the same published
  sample), converted independently (scipy Rotation, pymap3d).
- When a stream sends: PX4's stream classes send only on new data: no ATTITUDE_TARGET or
  POSITION_TARGET_LOCAL_NED disarmed, GPS_GLOBAL_ORIGIN once (and on REQUEST_MESSAGE), no
  NAV_CONTROLLER_OUTPUT on a multicopter (position_controller_status comes from the
  fixed-wing and rover controllers only).
- Frames: PX4 SITL multi-vehicle, each instance's EKF origin is where it booted, announced
  as GPS_GLOBAL_ORIGIN; LOCAL_POSITION_NED, HOME_POSITION's x/y/z and LOCAL_NED position
  targets are about it (PX4_NOTES, "Frames").

Tolerances: float32 fields carry ~7 significant digits (1e-5 rad for angles near pi,
1e-5 m for a few metres); degE7 is 1.1 cm of latitude (0.75 cm of longitude here) and
altitudes are in mm; GLOBAL_POSITION_INT velocities are in cm/s and its heading in
centidegrees.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np
import pymap3d
import pytest
from pymavlink import mavutil
from scipy.spatial.transform import Rotation

from sitl_mock.io.truthlog import FLUSH_WALL_S
from sitl_mock.world import DEFAULT_ORIGIN_LLA

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

M = mavutil.mavlink
TICK_HZ = 50
POS_TARGET_IGNORE = (M.POSITION_TARGET_TYPEMASK_AX_IGNORE | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
                     | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
"""PX4 marks the setpoint fields it has no value for; the mock's position loop has no
acceleration or yaw-rate setpoint."""


class Link:
    """pymavlink on one of the vehicle's ports, grouping what it hears into ticks."""

    def __init__(self, port: int, sysid: int = 1) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245,
                                               source_component=190)
        self.sysid = sysid
        self.t_ms = 0
        self.armed = False

    def ticks(self, n: int, wall_s: float = 30.0) -> list[list]:
        """The next ``n`` whole ticks (messages up to and including ATTITUDE_QUATERNION),
        bounded in wall time and message count."""
        out: list[list] = []
        cur: list | None = None  # the first, partial tick is dropped
        end = time.monotonic() + wall_s
        for _ in range(200_000):
            if len(out) >= n or time.monotonic() > end:
                break
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != 1:
                continue
            self._track(msg)
            if cur is not None:
                cur.append(msg)
            if msg.get_type() == "ATTITUDE_QUATERNION":
                if cur is not None:
                    out.append(cur)
                cur = []
        assert len(out) == n, f"only {len(out)} of {n} ticks in {wall_s} s"
        return out

    def _track(self, msg) -> None:  # type: ignore[no-untyped-def]
        if hasattr(msg, "time_boot_ms"):
            self.t_ms = msg.time_boot_ms
        if msg.get_type() == "HEARTBEAT":
            self.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    def pump(self, wall_s: float, until) -> object | None:  # type: ignore[no-untyped-def]
        end = time.monotonic() + wall_s
        for _ in range(200_000):
            if time.monotonic() > end:
                return None
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != 1:
                continue
            self._track(msg)
            if until(msg):
                return msg
        return None

    def command(self, cmd: int, *params: float) -> int:
        p = list(params) + [float("nan")] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, 1, cmd, 0, *p)
        ack = self.pump(5.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
        assert ack is not None, f"no COMMAND_ACK for command {cmd}"
        return ack.result

    def close(self) -> None:
        self.conn.close()


def _counts(ticks: list[list]) -> Counter:
    return Counter(m.get_type() for tick in ticks for m in tick)


def _by_type(tick: list) -> dict:
    return {m.get_type(): m for m in tick}


def _start(procs, free_udp_ports, *extra: str):  # type: ignore[no-untyped-def]
    api, gcs = free_udp_ports(2)
    procs.start("sitl-mock", "--duration-s", "300", "--api-port-base", str(api), "--api-local-port-base", "0",
                "--gcs-port", str(gcs), "--gcs-local-port-base", "0", *extra)
    return api, gcs


def _expect_rate(counts: Counter, name: str, hz: float, k: int) -> None:
    want = hz * k / TICK_HZ
    assert abs(counts[name] - want) <= 1, f"{name}: {counts[name]} in {k} ticks, PX4 rate {hz} Hz gives {want:g}"


def _take_off(link: Link, height_m: float) -> None:
    assert link.pump(30.0, lambda m: m.get_type() == "HEARTBEAT") is not None, "no heartbeat"
    assert link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert link.command(M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_ACCEPTED  # NaN: MIS_TAKEOFF_ALT
    up = link.pump(30.0, lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < -(height_m - 0.2))
    assert up is not None, "takeoff did not reach its height"


def test_stream_rates_on_both_links_as_px4_sitl(procs, free_udp_ports):
    """Onboard (API) link at PX4's onboard defaults, GCS link at PX4's normal defaults with
    px4-rc.mavlink's 50 Hz raises; setpoint streams only while the controllers run."""
    api, gcs = _start(procs, free_udp_ports, "--noise", "off", "--speed", "4", "--param", "MIS_TAKEOFF_ALT=3")
    a, g = Link(api), None
    try:
        k = 250  # 5 s of vehicle time: every rate above 0.2 Hz is counted to +-1 of its value
        disarmed = _counts(a.ticks(k))
        for name, hz in (("ATTITUDE", 50), ("HIGHRES_IMU", 50), ("GLOBAL_POSITION_INT", 50),
                         ("LOCAL_POSITION_NED", 30), ("ODOMETRY", 30), ("ALTITUDE", 10), ("VFR_HUD", 10),
                         ("ESTIMATOR_STATUS", 1), ("SYS_STATUS", 5), ("EXTENDED_SYS_STATE", 5)):
            _expect_rate(disarmed, name, hz, k)
        for name in ("ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "NAV_CONTROLLER_OUTPUT"):
            assert disarmed[name] == 0, f"{name} sent disarmed: PX4's stream has no new setpoint to send"
        _take_off(a, 3.0)
        g = Link(gcs)  # bound now: what it reads is the armed vehicle's, not a backlog
        armed = _counts(a.ticks(k))
        for name, hz in (("ATTITUDE_TARGET", 10), ("POSITION_TARGET_LOCAL_NED", 10)):
            _expect_rate(armed, name, hz, k)
        gcs_counts = _counts(g.ticks(k))
        for name, hz in (("LOCAL_POSITION_NED", 50), ("GLOBAL_POSITION_INT", 50), ("ATTITUDE", 50),
                         ("ATTITUDE_QUATERNION", 50),  # each tick closes with one
                         ("ATTITUDE_TARGET", 50), ("POSITION_TARGET_LOCAL_NED", 50), ("VFR_HUD", 4),
                         ("ALTITUDE", 1), ("GPS_RAW_INT", 5), ("SYS_STATUS", 1), ("EXTENDED_SYS_STATE", 1)):
            _expect_rate(gcs_counts, name, hz, k)
        assert gcs_counts["ODOMETRY"] == 0 and gcs_counts["HIGHRES_IMU"] == 0  # not in PX4's normal list
        assert armed["NAV_CONTROLLER_OUTPUT"] == 0 and gcs_counts["NAV_CONTROLLER_OUTPUT"] == 0
        # SET_MESSAGE_INTERVAL: the rate asked for what the vehicle sends, FAILED for what it never sends
        assert a.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ALTITUDE, 40_000) == M.MAV_RESULT_ACCEPTED
        assert a.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD, -1) == M.MAV_RESULT_ACCEPTED
        assert a.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, 100_000) \
            == M.MAV_RESULT_FAILED
        changed = _counts(a.ticks(k))
        _expect_rate(changed, "ALTITUDE", 25, k)
        assert changed["VFR_HUD"] == 0 and changed["NAV_CONTROLLER_OUTPUT"] == 0
    finally:
        a.close()
        if g is not None:
            g.close()


def test_new_streams_mean_what_px4_and_common_xml_say(procs, free_udp_ports):
    """Every field of ATTITUDE, VFR_HUD, ALTITUDE, ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED
    and ESTIMATOR_STATUS against the other messages of its tick (GCS link: all of them every
    tick), hovering in Hold with the paper's noise; ESTIMATOR_STATUS's ratios against the
    noise model."""
    api, gcs = _start(procs, free_udp_ports, "--speed", "4", "--param", "MIS_TAKEOFF_ALT=3", "--seed", "3")
    a, g = Link(api), None
    try:
        _take_off(a, 3.0)
        a.pump(10.0, lambda m: m.get_type() == "POSITION_TARGET_LOCAL_NED" and m.z == pytest.approx(-3.0, abs=1e-4))
        g = Link(gcs)  # bound now: it reads the hovering vehicle, not a backlog
        checked = Counter()
        for tick in g.ticks(100):
            m = _by_type(tick)
            q, att = m["ATTITUDE_QUATERNION"], m.get("ATTITUDE")
            lpn, gpi = m["LOCAL_POSITION_NED"], m["GLOBAL_POSITION_INT"]
            # ATTITUDE: ZYX Euler angles of ATTITUDE_QUATERNION (scipy: scalar last), same rates
            yaw, pitch, roll = Rotation.from_quat([q.q2, q.q3, q.q4, q.q1]).as_euler("ZYX")
            assert (att.roll, att.pitch, att.yaw) == pytest.approx((roll, pitch, yaw), abs=1e-5)
            assert (att.rollspeed, att.pitchspeed, att.yawspeed) == (q.rollspeed, q.pitchspeed, q.yawspeed)
            assert att.time_boot_ms == q.time_boot_ms == lpn.time_boot_ms
            if "VFR_HUD" in m:
                hud = m["VFR_HUD"]
                assert math.isnan(hud.airspeed)  # no airspeed sensor: PX4 sends NaN
                assert hud.groundspeed == pytest.approx(math.hypot(lpn.vx, lpn.vy), abs=1e-5)
                assert hud.climb == pytest.approx(-lpn.vz, abs=1e-5)
                assert hud.alt == pytest.approx(gpi.alt / 1000, abs=1e-3)
                assert hud.heading == int((math.degrees(yaw) % 360.0)) or \
                    abs(hud.heading - gpi.hdg / 100) <= 1  # int16 degrees truncated; gpi in centidegrees
                assert hud.throttle == round(100 * m["ATTITUDE_TARGET"].thrust)
                checked["VFR_HUD"] += 1
            if "ALTITUDE" in m:
                alt = m["ALTITUDE"]
                assert alt.altitude_amsl == pytest.approx(gpi.alt / 1000, abs=1e-3)
                assert alt.altitude_monotonic == alt.altitude_amsl
                assert alt.altitude_local == pytest.approx(-lpn.z, abs=1e-4)
                assert alt.altitude_relative == pytest.approx(gpi.relative_alt / 1000, abs=1e-3)
                assert math.isnan(alt.altitude_terrain) and math.isnan(alt.bottom_clearance)  # no range finder
                checked["ALTITUDE"] += 1
            target = m["ATTITUDE_TARGET"]
            assert np.linalg.norm(target.q) == pytest.approx(1.0, abs=1e-5)
            assert 0.2 < target.thrust < 0.8  # hovering: near the hover throttle, not idle or full
            # the attitude loop tracks its target: within a few degrees while hovering
            tilt = Rotation.from_quat([target.q[1], target.q[2], target.q[3], target.q[0]]).inv() \
                * Rotation.from_quat([q.q2, q.q3, q.q4, q.q1])
            assert math.degrees(tilt.magnitude()) < 10.0
            pt = m["POSITION_TARGET_LOCAL_NED"]
            assert pt.coordinate_frame == M.MAV_FRAME_LOCAL_NED and pt.type_mask == POS_TARGET_IGNORE
            assert (pt.x, pt.y, pt.z) == pytest.approx((0.0, 0.0, -3.0), abs=1e-4)  # Hold at the takeoff point
            assert (pt.vx, pt.vy, pt.vz) == (0.0, 0.0, 0.0)
        assert checked["VFR_HUD"] >= 7 and checked["ALTITUDE"] >= 1
        # ESTIMATOR_STATUS at 50 Hz on the API link: healthy GPS-aided flags, accuracies from
        # the paper's sigma = 1 m (EKF2: sqrt(P_nn + P_ee), sqrt(P_dd)), test ratios e^2 /
        # (5^2 sigma^2) whose mean for white noise is E[chi2_1] / 25 = 0.04 (vertical); over
        # 250 samples its standard error is sqrt(2) / 25 / sqrt(250) = 0.0036: 5 of them.
        assert a.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ESTIMATOR_STATUS, 20_000) \
            == M.MAV_RESULT_ACCEPTED
        est = [x for tick in a.ticks(251) for x in tick if x.get_type() == "ESTIMATOR_STATUS"]
        assert len(est) >= 250
        flags = (M.ESTIMATOR_ATTITUDE | M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_VELOCITY_VERT
                 | M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_HORIZ_ABS | M.ESTIMATOR_POS_VERT_ABS)
        assert all(e.flags & flags == flags for e in est)
        assert all(e.pos_horiz_accuracy == pytest.approx(math.sqrt(2.0), abs=1e-6) for e in est)
        assert all(e.pos_vert_accuracy == pytest.approx(1.0, abs=1e-6) for e in est)
        assert np.mean([e.pos_vert_ratio for e in est]) == pytest.approx(0.04, abs=5 * 0.0036)
    finally:
        a.close()
        if g is not None:
            g.close()


def test_each_vehicle_publishes_about_its_own_spawn_point(procs, free_udp_ports, tmp_path):
    """Two vehicles spawned 6.7 m apart: each one's GPS_GLOBAL_ORIGIN is its own spawn point
    (pymap3d from the world origin), sent once and again on request; LOCAL_POSITION_NED and
    HOME_POSITION's x/y/z are about it; GLOBAL_POSITION_INT converted about that origin with
    pymap3d gives LOCAL_POSITION_NED; a LOCAL_NED position target is flown about it (the
    truth log, in the world frame, shows where it went)."""
    truth = tmp_path / "truth.csv"
    spawn2 = (6.0, -3.0, 0.0)
    api, gcs = _start(procs, free_udp_ports, "--vehicles", "2", "--noise", "off", "--speed", "4",
                      "--start-ned", "0,0,0", "--start-ned", ",".join(str(v) for v in spawn2),
                      "--truth-log", str(truth), "--param", "MIS_TAKEOFF_ALT=2")
    v2 = Link(api + 1, sysid=2)
    try:
        assert v2.pump(30.0, lambda m: m.get_type() == "HEARTBEAT") is not None, "no heartbeat"
        ticks = v2.ticks(100)  # 2 s: GPS_GLOBAL_ORIGIN is sent once, at the first tick
        origins = [x for t in ticks for x in t if x.get_type() == "GPS_GLOBAL_ORIGIN"]
        assert len(origins) <= 1, "PX4 sends GPS_GLOBAL_ORIGIN only when the origin changes"
        assert v2.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN) == M.MAV_RESULT_ACCEPTED
        o = v2.pump(3.0, lambda m: m.get_type() == "GPS_GLOBAL_ORIGIN")
        assert o is not None
        lat, lon, alt = (float(x) for x in pymap3d.ned2geodetic(*spawn2, *DEFAULT_ORIGIN_LLA))
        assert abs(o.latitude - round(lat * 1e7)) <= 1 and abs(o.longitude - round(lon * 1e7)) <= 1
        assert abs(o.altitude - round(alt * 1000)) <= 1
        origin = (o.latitude * 1e-7, o.longitude * 1e-7, o.altitude * 1e-3)
        m = _by_type([x for t in v2.ticks(2) for x in t])  # two consecutive ticks: LOCAL_POSITION_NED (30 Hz) in one
        lpn = m["LOCAL_POSITION_NED"]
        assert (lpn.x, lpn.y, lpn.z) == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)  # at rest where it booted
        assert v2.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
        home = v2.pump(3.0, lambda m: m.get_type() == "HOME_POSITION")
        assert home is not None and (home.x, home.y, home.z) == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
        assert (home.latitude, home.longitude) == (o.latitude, o.longitude)

        # a LOCAL_NED target about the vehicle's own origin, flown in offboard
        target = (1.5, 1.0, -2.0)
        mask = 0x0DF8  # position only (velocity, acceleration, yaw rate ignored; yaw used)

        def send_target() -> None:
            v2.conn.mav.set_position_target_local_ned_send(v2.t_ms, 2, 1, M.MAV_FRAME_LOCAL_NED, mask,
                                                           *target, 0, 0, 0, 0, 0, 0, 0.0, 0.0)
        send_target()
        assert v2.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_ACCEPTED  # OFFBOARD
        assert v2.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        end = time.monotonic() + 30.0
        last = None
        while time.monotonic() < end:
            send_target()
            last = v2.pump(0.1, lambda m: m.get_type() == "LOCAL_POSITION_NED")
            if last is not None and np.linalg.norm(np.subtract((last.x, last.y, last.z), target)) < 0.05 \
                    and math.hypot(last.vx, last.vy) < 0.05 and abs(last.vz) < 0.05:
                break
        assert last is not None
        assert (last.x, last.y, last.z) == pytest.approx(target, abs=0.05), "did not settle at the local target"
        m = _by_type([x for t in v2.ticks(2) for x in t])  # two consecutive ticks: LOCAL_POSITION_NED (30 Hz) in one
        gpi, lpn = m["GLOBAL_POSITION_INT"], m["LOCAL_POSITION_NED"]
        assert gpi.time_boot_ms == lpn.time_boot_ms or abs(gpi.time_boot_ms - lpn.time_boot_ms) <= 40
        n, e, d = pymap3d.geodetic2ned(gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.alt * 1e-3, *origin)
        # degE7 (1.1 cm, 0.75 cm) and mm rounding on both messages, plus <= 2 ticks at < 5 cm/s
        assert (n, e, d) == pytest.approx((lpn.x, lpn.y, lpn.z), abs=0.03)
        pt = m.get("POSITION_TARGET_LOCAL_NED")
        if pt is not None:
            assert (pt.x, pt.y, pt.z) == pytest.approx(target, abs=1e-5)
    finally:
        v2.close()
    # the truth log (world frame) at the tick of the settled LOCAL_POSITION_NED; it is
    # flushed at least every FLUSH_WALL_S of wall time
    t_settled = last.time_boot_ms / 1000
    end = time.monotonic() + 2 * FLUSH_WALL_S + 5.0
    row = None
    while row is None and time.monotonic() < end:
        rows = [r.split(",") for r in truth.read_text().splitlines()[1:]]
        row = next((r for r in rows if r[1] == "2" and abs(float(r[0]) - t_settled) < 1e-6), None)
        time.sleep(0.2)
    assert row is not None, f"no truth row of sysid 2 at t = {t_settled} s"
    world = tuple(float(v) for v in row[2:5])
    # noise off: the published position is the truth, moved by the spawn point (float32 on
    # the wire: 1e-6 m here; the truth log prints 1e-6 m)
    assert world == pytest.approx(tuple(s + x for s, x in zip(spawn2, (last.x, last.y, last.z))), abs=1e-5)

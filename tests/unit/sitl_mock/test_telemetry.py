"""Telemetry stream rates and per-tick order over a simulated minute.

Reference: PX4_NOTES "Streams PX4 sends on the onboard link" (HIGHRES_IMU and
ATTITUDE_QUATERNION 50 Hz, LOCAL_POSITION_NED and ODOMETRY 30 Hz, GLOBAL_POSITION_INT
50 Hz, SYS_STATUS / EXTENDED_SYS_STATE 5 Hz, HEARTBEAT 1 Hz, HOME_POSITION 0.5 Hz) and
the COMMON.md lockstep contract (sends only on 20 ms ticks, ATTITUDE_QUATERNION last).
Counts over 60 s are exact: every interval divides 60 s into whole sends.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import pytest

from sitl_mock.base.clock import TICK_US
from sitl_mock.io.link import MAV, Codec
from sitl_mock.px4.telemetry import ONBOARD_RATES_HZ, SENSORS_PRESENT, Telemetry, VehicleStatus, timesync_reply
from sitl_mock.samples import TelemetrySample

MINUTE_TICKS = 60_000_000 // TICK_US


def run_minute(tel: Telemetry) -> tuple[Counter, list[list[int]]]:
    counts: Counter = Counter()
    ticks = []
    for k in range(MINUTE_TICKS):
        ids = tel.due(k * TICK_US)
        counts.update(ids)
        ticks.append(ids)
    return counts, ticks


@pytest.mark.parametrize("msgid,hz", [
    (MAV.MAVLINK_MSG_ID_HIGHRES_IMU, 50), (MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 50),
    (MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 50), (MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 30),
    (MAV.MAVLINK_MSG_ID_ODOMETRY, 30), (MAV.MAVLINK_MSG_ID_SYS_STATUS, 5),
    (MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5), (MAV.MAVLINK_MSG_ID_HEARTBEAT, 1),
    (MAV.MAVLINK_MSG_ID_HOME_POSITION, 0.5), (MAV.MAVLINK_MSG_ID_BATTERY_STATUS, 0.5),
])
def test_onboard_rates_over_a_minute(msgid: int, hz: float):
    counts, _ = run_minute(Telemetry(ONBOARD_RATES_HZ))
    assert counts[msgid] == round(60 * hz)


def test_thirty_hz_spacing_is_one_or_two_ticks():
    _, ticks = run_minute(Telemetry(ONBOARD_RATES_HZ))
    when = [k for k, ids in enumerate(ticks) if MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED in ids]
    gaps = {b - a for a, b in zip(when, when[1:])}
    assert gaps == {1, 2}  # 33.3 ms on a 20 ms grid


def test_attitude_quaternion_is_last_in_every_tick():
    _, ticks = run_minute(Telemetry(ONBOARD_RATES_HZ))
    for ids in ticks:
        assert ids[-1] == MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
        assert ids.count(MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION) == 1


def test_set_message_interval_changes_and_disables():
    ok = MAV.MAV_RESULT_ACCEPTED
    tel = Telemetry(ONBOARD_RATES_HZ)
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 100_000, 0) == ok  # 10 Hz
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_ODOMETRY, -1, 0) == ok
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_ATTITUDE, -1, 0) == ok
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_ATTITUDE, 20_000, 0) == ok  # back on at 50 Hz
    counts, _ = run_minute(tel)
    assert counts[MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE] == 600
    assert counts[MAV.MAVLINK_MSG_ID_ODOMETRY] == 0
    assert counts[MAV.MAVLINK_MSG_ID_ATTITUDE] == 3000
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_ODOMETRY, 0, 0) == ok  # back to default
    assert tel.interval_us(MAV.MAVLINK_MSG_ID_ODOMETRY) == 33_333


@pytest.mark.parametrize("msgid", [999, MAV.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
                                   MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION])
def test_interval_for_a_message_never_sent_fails(msgid: int):
    """Acknowledged only for what the link sends: PX4's set_message_interval fails (ACK
    FAILED) for a stream it has not; a stream the mock lacks is no stream either.
    NAV_CONTROLLER_OUTPUT: a PX4 multicopter has the stream but never sends it (its data,
    position_controller_status, comes from the fixed-wing and rover controllers only:
    PX4 src/modules/mavlink/streams/NAV_CONTROLLER_OUTPUT.hpp), so it is refused here."""
    tel = Telemetry(ONBOARD_RATES_HZ)
    assert tel.set_interval(msgid, 100_000, 0) == MAV.MAV_RESULT_FAILED
    counts, _ = run_minute(tel)
    assert counts.get(msgid, 0) == 0


def test_interval_faster_than_the_tick_is_denied_not_shortchanged():
    """The mock publishes on 20 ms ticks: a 100 Hz ATTITUDE request would get 50 Hz, so it
    is DENIED and nothing changes, instead of ACCEPTED and sent at half the rate asked."""
    tel = Telemetry(ONBOARD_RATES_HZ)
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_ATTITUDE, -1, 0) == MAV.MAV_RESULT_ACCEPTED
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_ATTITUDE, 10_000, 0) == MAV.MAV_RESULT_DENIED
    assert tel.interval_us(MAV.MAVLINK_MSG_ID_ATTITUDE) == 0


@pytest.mark.parametrize("interval_us,per_minute", [(40_000, 1500), (33_333, 1800), (250_000, 240)])
def test_interval_is_the_rate_asked(interval_us: int, per_minute: int):
    """25, 30 and 4 Hz requests give 25, 30 and 4 messages a second over a minute of 20 ms
    ticks (a rate off the tick grid is kept on average, the gaps alternating)."""
    tel = Telemetry(ONBOARD_RATES_HZ)
    assert tel.set_interval(MAV.MAVLINK_MSG_ID_ATTITUDE, interval_us, 0) == MAV.MAV_RESULT_ACCEPTED
    counts, _ = run_minute(tel)
    assert abs(counts[MAV.MAVLINK_MSG_ID_ATTITUDE] - per_minute) <= 1


def sample() -> tuple[TelemetrySample, VehicleStatus]:
    s = TelemetrySample(
        t_us=12_340_000, pos_ned=(1.0, -2.0, -5.0), vel_ned=(0.1, 0.2, -0.3),
        q_wxyz=(0.7071067811865476, 0.0, 0.0, 0.7071067811865476), rates_frd=(0.01, 0.02, 0.03),
        accel_frd=(0.0, 0.0, -9.80665), gyro_frd=(0.01, 0.02, 0.03), lat_deg=47.3977,
        lon_deg=8.5456, alt_amsl_m=493.0, rel_alt_m=5.0)
    st = VehicleStatus(base_mode=129, custom_mode=393216, system_status=4, landed_state=2,
                       home_lla=(47.3977, 8.5456, 488.0), home_ned=(0.0, 0.0, 0.0))
    return s, st


def roundtrip(msgid: int):
    s, st = sample()
    msg = Telemetry(ONBOARD_RATES_HZ).build(msgid, s, st)
    sender = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    (decoded,) = Codec(245).parse_datagram(msg.pack(sender))
    return decoded


def test_messages_are_stamped_with_sim_time_and_units():
    q = roundtrip(MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION)
    assert q.time_boot_ms == 12340 and q.q4 == pytest.approx(0.70710678)
    g = roundtrip(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    assert g.time_boot_ms == 12340 and g.relative_alt == 5000 and g.alt == 493000
    assert g.lat == 473977000 and g.vz == -30 and g.hdg == 9000  # 90 deg yaw -> 9000 cdeg
    imu = roundtrip(MAV.MAVLINK_MSG_ID_HIGHRES_IMU)
    assert imu.time_usec == 12_340_000 and imu.zacc == pytest.approx(-9.80665)
    hb = roundtrip(MAV.MAVLINK_MSG_ID_HEARTBEAT)
    assert (hb.type, hb.autopilot, hb.custom_mode) == (MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_PX4, 393216)


def test_health_bits_mavsdk_needs():
    ss = roundtrip(MAV.MAVLINK_MSG_ID_SYS_STATUS)
    for bit in (0x20, 0x10000000):  # GPS, PREARM_CHECK (PX4_NOTES, MAVSDK health)
        assert ss.onboard_control_sensors_present & bit and ss.onboard_control_sensors_health & bit
    assert SENSORS_PRESENT & 0x20
    gps = roundtrip(MAV.MAVLINK_MSG_ID_GPS_RAW_INT)
    assert gps.fix_type == MAV.GPS_FIX_TYPE_3D_FIX
    av = roundtrip(MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert av.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_MISSION_INT


def test_prearm_bit_follows_the_commander_and_geofence_is_healthy():
    """PX4 SYS_STATUS.hpp: PREARM_CHECK healthy only while the vehicle could arm in its mode
    (can_arm_mode_flags). The geofence health bit is set with no fence present (PX4 leaves it
    clear; MAVProxy's fence module then announces a breach that is not there)."""
    s, st = sample()
    tel = Telemetry(ONBOARD_RATES_HZ)
    ok = tel.build(MAV.MAVLINK_MSG_ID_SYS_STATUS, s, replace(st, prearm_ok=True)).onboard_control_sensors_health
    assert ok & MAV.MAV_SYS_STATUS_PREARM_CHECK and ok & MAV.MAV_SYS_STATUS_GEOFENCE
    bad = tel.build(MAV.MAVLINK_MSG_ID_SYS_STATUS, s, replace(st, prearm_ok=False)).onboard_control_sensors_health
    assert not bad & MAV.MAV_SYS_STATUS_PREARM_CHECK and bad | MAV.MAV_SYS_STATUS_PREARM_CHECK == ok


def test_capabilities_say_what_the_mock_serves():
    """SET_POSITION_TARGET_GLOBAL_INT is flown, fence and rally plans are served; MAVLink FTP
    is only refused (NAK), so its bit stays clear."""
    caps = roundtrip(MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION).capabilities
    for bit in (MAV.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT, MAV.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE,
                MAV.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY):
        assert caps & bit
    assert not caps & MAV.MAV_PROTOCOL_CAPABILITY_FTP


def test_timesync_reply_mirrors_ts1():
    req = MAV.MAVLink_timesync_message(0, 123456789)
    reply = timesync_reply(req, 2_000_000)
    assert (reply.tc1, reply.ts1) == (2_000_000_000, 123456789)
    assert timesync_reply(MAV.MAVLink_timesync_message(5, 1), 0) is None  # a reply, not a request


def test_odometry_frames_and_covariance():
    """MAVLink ODOMETRY as PX4 sends it: pose in frame_id LOCAL_NED, twist in child_frame_id
    BODY_FRD, covariance = the published noise variances (upper-triangle diagonal
    indices 0, 6, 11, 15, 18, 20 of the 6x6 matrix, MAVLink common.xml)."""
    import math

    s, st = sample()
    body = TelemetrySample(**{**s.__dict__, "vel_frd": (0.2, -0.1, -0.3)})
    msg = Telemetry(ONBOARD_RATES_HZ, sigmas=(1.0, math.radians(0.5), 0.1)).build(
        MAV.MAVLINK_MSG_ID_ODOMETRY, body, st)
    sender = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    (od,) = Codec(245).parse_datagram(msg.pack(sender))
    assert (od.frame_id, od.child_frame_id) == (MAV.MAV_FRAME_LOCAL_NED, MAV.MAV_FRAME_BODY_FRD)
    assert (od.x, od.y, od.z) == pytest.approx((1.0, -2.0, -5.0))
    assert (od.vx, od.vy, od.vz) == pytest.approx((0.2, -0.1, -0.3))
    cov = od.pose_covariance
    assert [cov[i] for i in (0, 6, 11)] == pytest.approx([1.0] * 3)
    assert [cov[i] for i in (15, 18, 20)] == pytest.approx([math.radians(0.5) ** 2] * 3)
    assert [od.velocity_covariance[i] for i in (0, 6, 11)] == pytest.approx([0.01] * 3)


def test_world_publishes_body_velocity_from_its_attitude():
    """World.samples: v_frd = R(q)^T v_ned with the published attitude (DESIGN §3 frames);
    a 90 deg yaw turns a north velocity into body -y (left), checked against scipy."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from sitl_mock.plant.physics import BodyStates
    from sitl_mock.plant.sensors import SensorNoise
    from sitl_mock.world import World, WorldConfig

    w = World(WorldConfig(1, noise=SensorNoise(enabled=False)), [0.5])
    yaw = np.pi / 2
    st = BodyStates.at_rest(np.array([[0.0, 0.0, -5.0]]), np.array([yaw]))
    w.states = BodyStates(st.pos_ned_m, np.array([[1.0, 0.0, 0.0]]), st.quat_wxyz,
                          st.omega_frd_rad_s, st.rotor_thrust_n, np.array([False]))
    (s,) = w.samples()
    expected = Rotation.from_euler("z", yaw).inv().apply([1.0, 0.0, 0.0])
    assert s.vel_frd == pytest.approx(tuple(expected), abs=1e-12)
    assert s.vel_frd == pytest.approx((0.0, -1.0, 0.0), abs=1e-12)


def test_grouped_schedule_is_the_per_stream_rule():
    """Telemetry.due checks streams in groups that fall due together; the reference is the
    rule stream by stream (due when the tick reaches its next time, which moves on by its
    interval, or to the tick + interval after a miss), written out here, with rate changes,
    switch-offs, restores and a schedule reset at random ticks over 2 minutes."""
    import random

    rng = random.Random(11)
    tel = Telemetry(ONBOARD_RATES_HZ)
    ids = list(tel._interval_us)  # noqa: SLF001 - the reference starts from the same defaults
    default = dict(tel._interval_us)  # noqa: SLF001
    iv = dict(default)
    nxt = dict.fromkeys(ids, 0)
    order = list(tel._order)  # noqa: SLF001
    for k in range(6000):
        t = k * TICK_US
        if rng.random() < 0.01:
            mid = rng.choice(ids)
            req = rng.choice([-1, 0, 20_000, 33_333, 100_000, 250_000, 1_000_000])
            tel.set_interval(mid, req, t)
            iv[mid] = 0 if req < 0 else (default[mid] if req == 0 else req)
            nxt[mid] = t
            order = list(tel._order)  # noqa: SLF001 - the order itself is pinned by its own tests
        if rng.random() < 0.002:
            tel.reset_schedule()
            nxt = dict.fromkeys(ids, 0)
        want = []
        for mid in order:
            if iv[mid] > 0 and t >= nxt[mid]:
                n = nxt[mid] + iv[mid]
                nxt[mid] = n if n > t else t + iv[mid]
                want.append(mid)
        assert tel.due(t) == want, (k, t)

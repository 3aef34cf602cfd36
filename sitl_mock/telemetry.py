"""Telemetry streams of one vehicle link at PX4's rates, stamped with sim time.

Rates (PX4_NOTES "Streams PX4 sends on the onboard link"; DESIGN §5): the API link
uses PX4's onboard profile, the GCS link a reduced "normal" profile. Streams are sent
only on control ticks (every 20 ms, the lockstep contract): a stream of rate f is due
on the ticks where a multiple of 1/f s has passed since the previous tick (30 Hz ->
30 sends per second on 50 Hz ticks). Each tick's messages go out in one datagram,
ATTITUDE_QUATERNION last (PX4 also batches a loop's messages into one UDP datagram).

SYSTEM_TIME (1 Hz on both links, as PX4's onboard and normal profiles) pairs the
world's simulated UTC with the vehicle's time_boot_ms, so companions with different boot
clocks can agree on one mission time (DESIGN §2).

Message objects are built once and their fields overwritten each tick; each is packed
once per send. Clients may change rates with SET_MESSAGE_INTERVAL (interval_us: -1
off, 0 default) and ask for one message with REQUEST_MESSAGE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from sitl_mock.clock import TICK_US
from sitl_mock.link import MAV
from sitl_mock.rotation import euler_zyx_rad, yaw_of

# --- stream profiles [Hz] ---------------------------------------------------------
M = MAV
ONBOARD_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,  # PX4 sends GPS_RAW_INT on change; the GPS runs at 5 Hz
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    M.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
}
"""PX4 onboard-link defaults (PX4_NOTES); ATTITUDE (100 Hz in PX4) is off by default here
because MAVSDK and the companion read ATTITUDE_QUATERNION; a client may enable it."""

GCS_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,  # PX4's normal (GCS) profile sends it at 1 Hz too
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 5.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
}
"""Reduced rates for the GCS link (PX4's "normal" mode sends position at ~5 Hz)."""

STATUS_IDS = frozenset({
    M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, M.MAVLINK_MSG_ID_SYS_STATUS,
    M.MAVLINK_MSG_ID_HOME_POSITION, M.MAVLINK_MSG_ID_MISSION_CURRENT,
})
"""Messages filled from the commander's :class:`VehicleStatus` (the others need only the sample)."""

LAST_ID = M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
"""Sent last in every tick (the lockstep contract)."""

# SYS_STATUS sensor bits: what a healthy PX4 multicopter reports (MAV_SYS_STATUS_SENSOR).
SENSORS_PRESENT = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY | M.MAV_SYS_STATUS_PREARM_CHECK
)
"""Includes GPS (0x20, MAVSDK's global-position health) and PREARM_CHECK (0x10000000,
MAVSDK's is_armable) — PX4_NOTES "What MAVSDK needs from a vehicle"."""

CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
"""AUTOPILOT_VERSION.capabilities: what the mock serves (MISSION_INT is required by MAVSDK,
PX4_NOTES; fence and rally plans are stored and served by the mission server). Not FTP:
the mock answers MAVLink FTP with a NAK only (sitl_mock.ftp_server)."""

FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
"""PX4 v1.15.0 release, encoded major<<24 | minor<<16 | patch<<8 | type (255 = release)."""

BATTERY_CELL_MV = 4050
BATTERY_CELLS = 4
BATTERY_MV = BATTERY_CELL_MV * BATTERY_CELLS
"""Battery voltage reported [mV]: a charged 4S LiPo (4 x 4.05 V); the mock does not drain it."""

SEA_LEVEL_HPA = 1013.25
"""ISA sea-level pressure [hPa]; HIGHRES_IMU.abs_pressure from the ISA barometric formula."""


@dataclass(frozen=True)
class TelemetrySample:
    """Everything one vehicle publishes at one tick (what PX4's estimator would output).

    Frames: NED position/velocity [m, m/s], attitude q body->NED [w, x, y, z], rates and
    IMU in FRD [rad/s, m/s^2 specific force]. Geodetic from the world's NED origin.
    """

    t_us: int
    pos_ned: tuple[float, float, float]
    vel_ned: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    rates_frd: tuple[float, float, float]
    accel_frd: tuple[float, float, float]
    gyro_frd: tuple[float, float, float]
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    rel_alt_m: float
    vel_frd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Velocity in body FRD [m/s] (ODOMETRY's child frame), from the published attitude."""
    time_unix_us: int = 0
    """The world's simulated UTC [us since 1970] at ``t_us`` (SYSTEM_TIME.time_unix_usec):
    the same for every vehicle of the world (clock.py)."""


@dataclass(frozen=True)
class VehicleStatus:
    """Commander state published in HEARTBEAT / EXTENDED_SYS_STATE / HOME / MISSION_CURRENT."""

    base_mode: int
    custom_mode: int
    system_status: int
    landed_state: int
    home_lla: tuple[float, float, float]
    home_ned: tuple[float, float, float]
    mission_seq: int = 0
    mission_total: int = 0xFFFF
    mission_state: int = 1
    mission_mode: int = 0
    prearm_ok: bool = True
    """The arming checks pass in the current mode (SYS_STATUS health bit PREARM_CHECK)."""


class Telemetry:
    """Stream scheduler and message builder for one vehicle on one link."""

    def __init__(self, rates_hz: dict[int, float],
                 sigmas: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """``sigmas``: the published position [m], attitude [rad] and velocity [m/s] noise
        (1 sigma), reported as ODOMETRY's covariance diagonal (PX4 sends its EKF variances)."""
        self._default_us = {mid: _interval_us(hz) for mid, hz in rates_hz.items()}
        self._interval_us = dict(self._default_us)
        self._next_us: dict[int, int] = {mid: 0 for mid in self._interval_us}
        self._msgs = _prebuilt(sigmas)
        self._order: list[int] = []
        self._reorder()

    # ------------------------------------------------------------------ rates
    def _reorder(self) -> None:
        ids = [m for m, iv in self._interval_us.items() if iv > 0 and m != LAST_ID]
        ids.sort(key=lambda m: _ORDER.get(m, 50))
        if self._interval_us.get(LAST_ID, 0) > 0:
            ids.append(LAST_ID)
        self._order = ids

    def supports(self, msgid: int) -> bool:
        """True when this link can produce ``msgid``."""
        return msgid in _FILLERS

    def set_interval(self, msgid: int, interval_us: float, now_us: int) -> int:
        """SET_MESSAGE_INTERVAL: -1 disables, 0 restores the default, else the interval asked.

        Returns the MAV_RESULT to acknowledge: ACCEPTED only when the link will send the
        message at that rate. FAILED for a message this link never sends (PX4's
        set_message_interval fails for a stream it has not); DENIED, nothing changed, for an
        interval shorter than the 20 ms control tick the mock publishes on (it cannot send
        faster than 50 Hz, and would otherwise deliver less than it acknowledged)."""
        if msgid not in _FILLERS or msgid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return M.MAV_RESULT_FAILED
        if 0 < interval_us < TICK_US:
            return M.MAV_RESULT_DENIED
        if interval_us < 0:
            self._interval_us[msgid] = 0
        elif interval_us == 0:
            self._interval_us[msgid] = self._default_us.get(msgid, 0)
        else:
            self._interval_us[msgid] = int(round(interval_us))
        self._next_us[msgid] = now_us
        self._reorder()
        return M.MAV_RESULT_ACCEPTED

    def interval_us(self, msgid: int) -> int:
        """Current interval of ``msgid`` [us], 0 when off."""
        return self._interval_us.get(msgid, 0)

    def reset_schedule(self) -> None:
        """Make every stream due at the next tick (after the start-up hold)."""
        for mid in self._next_us:
            self._next_us[mid] = 0

    def due(self, t_us: int) -> list[int]:
        """Message ids due at tick ``t_us`` (advances their schedules); ATTITUDE_QUATERNION last."""
        out = []
        nxt = self._next_us
        for mid in self._order:
            if t_us >= nxt[mid]:
                iv = self._interval_us[mid]
                n = nxt[mid] + iv
                nxt[mid] = n if n > t_us else t_us + iv
                out.append(mid)
        return out

    # ------------------------------------------------------------------ messages
    def build(self, msgid: int, s: TelemetrySample, st: VehicleStatus) -> Any:
        """The (reused) message object for ``msgid`` filled from this tick's data."""
        msg = self._msgs[msgid]
        _FILLERS[msgid](msg, s, st)
        return msg


def _interval_us(hz: float) -> int:
    if hz <= 0:
        return 0
    return max(TICK_US, int(round(1e6 / hz)))


_ORDER = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 0, M.MAVLINK_MSG_ID_SYS_STATUS: 1,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2, M.MAVLINK_MSG_ID_HOME_POSITION: 3, M.MAVLINK_MSG_ID_SYSTEM_TIME: 3,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 4, M.MAVLINK_MSG_ID_BATTERY_STATUS: 4, M.MAVLINK_MSG_ID_GPS_RAW_INT: 5,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 6, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 7,
    M.MAVLINK_MSG_ID_ODOMETRY: 8, M.MAVLINK_MSG_ID_ATTITUDE: 9, M.MAVLINK_MSG_ID_HIGHRES_IMU: 10,
}


def _covariance(var_xyz: float, var_rpy: float) -> list[float]:
    """Upper triangle (21, row-major) of a diagonal 6x6 covariance (MAVLink ODOMETRY)."""
    out = [0.0] * 21
    for k, idx in enumerate((0, 6, 11, 15, 18, 20)):
        out[idx] = var_xyz if k < 3 else var_rpy
    return out


def _prebuilt(sigmas: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict[int, Any]:
    nan = float("nan")
    q0 = [1.0, 0.0, 0.0, 0.0]
    pos_s, att_s, vel_s = sigmas
    gyro_var = 0.0  # body-rate variance: the gyro noise is far below the other terms, not reported
    return {
        M.MAVLINK_MSG_ID_HEARTBEAT: M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, M.MAV_STATE_STANDBY, 3),
        M.MAVLINK_MSG_ID_SYSTEM_TIME: M.MAVLink_system_time_message(0, 0),
        M.MAVLINK_MSG_ID_SYS_STATUS: M.MAVLink_sys_status_message(
            SENSORS_PRESENT, SENSORS_PRESENT, SENSORS_PRESENT, 250, BATTERY_MV, -1, 100,
            0, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: M.MAVLink_extended_sys_state_message(
            M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_ON_GROUND),
        M.MAVLINK_MSG_ID_HOME_POSITION: M.MAVLink_home_position_message(
            0, 0, 0, 0.0, 0.0, 0.0, q0, nan, nan, nan, 0),
        M.MAVLINK_MSG_ID_MISSION_CURRENT: M.MAVLink_mission_current_message(0, 0, 0, 0),
        M.MAVLINK_MSG_ID_GPS_RAW_INT: M.MAVLink_gps_raw_int_message(
            0, M.GPS_FIX_TYPE_3D_FIX, 0, 0, 0, 70, 100, 0, 65535, 12, 0, 500, 800, 200, 0, 0),
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: M.MAVLink_global_position_int_message(
            0, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: M.MAVLink_local_position_ned_message(
            0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        M.MAVLINK_MSG_ID_ODOMETRY: M.MAVLink_odometry_message(
            0, M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_FRD, 0.0, 0.0, 0.0, q0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, _covariance(pos_s ** 2, att_s ** 2), _covariance(vel_s ** 2, gyro_var),
            0, M.MAV_ESTIMATOR_TYPE_GPS_INS, 100),
        M.MAVLINK_MSG_ID_ATTITUDE: M.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        M.MAVLINK_MSG_ID_HIGHRES_IMU: M.MAVLink_highres_imu_message(
            0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, SEA_LEVEL_HPA, 0.0, 0.0, 20.0, 0x1FFF, 0),
        M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: M.MAVLink_attitude_quaternion_message(
            0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0, 0.0]),
        M.MAVLINK_MSG_ID_BATTERY_STATUS: M.MAVLink_battery_status_message(
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 2500,
            [BATTERY_CELL_MV] * BATTERY_CELLS + [65535] * (10 - BATTERY_CELLS), -1, -1, -1, 100, 0,
            M.MAV_BATTERY_CHARGE_STATE_OK, [0] * 4, 0, 0),
        M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: M.MAVLink_autopilot_version_message(
            CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x0011, 0, [0] * 18),
    }


def _ms(s: TelemetrySample) -> int:
    return (s.t_us // 1000) & 0xFFFFFFFF


def _f_heartbeat(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.base_mode, m.custom_mode, m.system_status = st.base_mode, st.custom_mode, st.system_status


def _f_system_time(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_unix_usec = s.time_unix_us
    m.time_boot_ms = _ms(s)


def _f_sys_status(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    # Sensors present, enabled and healthy; PREARM_CHECK healthy only while the vehicle
    # could arm (PX4's SYS_STATUS stream sets it from the health report's can_arm).
    # The geofence bit is set healthy though no fence is present: PX4 leaves it clear, and
    # MAVProxy's fence module then announces a "fence breach" that is not there.
    health = SENSORS_PRESENT | M.MAV_SYS_STATUS_GEOFENCE
    if not st.prearm_ok:
        health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
    m.onboard_control_sensors_health = health


def _f_ext_state(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.landed_state = st.landed_state


def _f_home(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    lat, lon, alt = st.home_lla
    m.latitude, m.longitude, m.altitude = round(lat * 1e7), round(lon * 1e7), round(alt * 1000)
    m.x, m.y, m.z = st.home_ned
    m.time_usec = s.t_us


def _f_mission_current(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.seq, m.total = st.mission_seq, st.mission_total
    m.mission_state, m.mission_mode = st.mission_state, st.mission_mode


def _f_gps_raw(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_usec = s.t_us
    m.lat, m.lon, m.alt = round(s.lat_deg * 1e7), round(s.lon_deg * 1e7), round(s.alt_amsl_m * 1000)
    m.alt_ellipsoid = m.alt
    vn, ve, _ = s.vel_ned
    m.vel = min(65534, round(math.hypot(vn, ve) * 100))
    m.cog = round((math.degrees(math.atan2(ve, vn)) % 360.0) * 100) % 36000


def _f_global(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_boot_ms = _ms(s)
    m.lat, m.lon = round(s.lat_deg * 1e7), round(s.lon_deg * 1e7)
    m.alt, m.relative_alt = round(s.alt_amsl_m * 1000), round(s.rel_alt_m * 1000)
    vn, ve, vd = s.vel_ned
    m.vx, m.vy, m.vz = _i16(vn * 100), _i16(ve * 100), _i16(vd * 100)
    m.hdg = round(_yaw_deg(s.q_wxyz) % 360.0 * 100) % 36000


def _f_local(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_boot_ms = _ms(s)
    m.x, m.y, m.z = s.pos_ned
    m.vx, m.vy, m.vz = s.vel_ned


def _f_odometry(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_usec = s.t_us
    m.x, m.y, m.z = s.pos_ned
    m.q = list(s.q_wxyz)
    m.vx, m.vy, m.vz = s.vel_frd  # pose in frame_id LOCAL_NED, twist in child_frame_id BODY_FRD (PX4)
    m.rollspeed, m.pitchspeed, m.yawspeed = s.rates_frd


def _f_attitude(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_boot_ms = _ms(s)
    m.roll, m.pitch, m.yaw = euler_zyx_rad(s.q_wxyz)
    m.rollspeed, m.pitchspeed, m.yawspeed = s.rates_frd


def _f_imu(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_usec = s.t_us
    m.xacc, m.yacc, m.zacc = s.accel_frd
    m.xgyro, m.ygyro, m.zgyro = s.gyro_frd
    alt = s.alt_amsl_m
    m.pressure_alt = alt
    m.abs_pressure = SEA_LEVEL_HPA * (1.0 - 2.25577e-5 * alt) ** 5.25588  # ISA troposphere


def _f_att_q(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    m.time_boot_ms = _ms(s)
    m.q1, m.q2, m.q3, m.q4 = s.q_wxyz
    m.rollspeed, m.pitchspeed, m.yawspeed = s.rates_frd


def _f_none(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
    pass


_FILLERS: dict[int, Callable[[Any, TelemetrySample, VehicleStatus], None]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: _f_heartbeat,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: _f_system_time,
    M.MAVLINK_MSG_ID_SYS_STATUS: _f_sys_status,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _f_ext_state,
    M.MAVLINK_MSG_ID_HOME_POSITION: _f_home,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: _f_mission_current,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: _f_gps_raw,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _f_global,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _f_local,
    M.MAVLINK_MSG_ID_ODOMETRY: _f_odometry,
    M.MAVLINK_MSG_ID_ATTITUDE: _f_attitude,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: _f_imu,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _f_att_q,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _f_none,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: _f_none,  # constant: a full pack (BATTERY_MV)
}


def _i16(x: float) -> int:
    return max(-32768, min(32767, round(x)))


def _yaw_deg(q: tuple[float, float, float, float]) -> float:
    return math.degrees(yaw_of(q))


def timesync_reply(msg: Any, now_us: int) -> Any | None:
    """TIMESYNC: a request (tc1 = 0) is answered with tc1 = our time [ns], ts1 mirrored."""
    if msg.tc1 != 0:
        return None
    return MAV.MAVLink_timesync_message(now_us * 1000, msg.ts1)

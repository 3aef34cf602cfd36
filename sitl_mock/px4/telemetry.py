"""Telemetry streams of one vehicle link at PX4's rates, stamped with sim time.

Rates: the API link uses PX4's onboard profile, the GCS link PX4's "normal" profile with
the SITL start-up script's raises (PX4 src/modules/mavlink/mavlink_main.cpp
``streams_mode_onboard`` / ``streams_mode_normal``; ROMFS/px4fmu_common/init.d-posix/
px4-rc.mavlink raises POSITION_TARGET_LOCAL_NED, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
ATTITUDE, ATTITUDE_QUATERNION and ATTITUDE_TARGET to 50 Hz on the GCS link). Streams are
sent only on control ticks (every 20 ms, the lockstep contract): a stream of rate f is due
on the ticks where a multiple of 1/f s has passed since the previous tick (30 Hz -> 30
sends per second on 50 Hz ticks), so no stream runs faster than 50 Hz: PX4's 100 Hz
onboard ATTITUDE is sent at 50 Hz (``MAX_RATE_HZ``). Each tick's messages go out in one
datagram, ATTITUDE_QUATERNION last (PX4 also batches a loop's messages into one UDP
datagram).

Some streams send only when PX4 has something new, as its stream classes do (their
``send()`` returns false otherwise): POSITION_TARGET_LOCAL_NED while the position
controller runs (POSITION_TARGET_LOCAL_NED.hpp: on a vehicle_local_position_setpoint
update), ATTITUDE_TARGET while the flight controller runs (ATTITUDE_TARGET.hpp: on a
vehicle_attitude_setpoint update), GPS_GLOBAL_ORIGIN once and then only when the origin
moves, which it never does here (GPS_GLOBAL_ORIGIN.hpp; REQUEST_MESSAGE sends it again).
NAV_CONTROLLER_OUTPUT is not sent at all: PX4 fills it from position_controller_status,
which only the fixed-wing and rover position controllers publish
(NAV_CONTROLLER_OUTPUT.hpp), so a PX4 multicopter never sends it.

Frames: the world runs in the mission frame; each link publishes about its vehicle's
:class:`EstimatorOrigin` (PX4 SITL: every instance's EKF origin is where it booted),
which GPS_GLOBAL_ORIGIN announces. LOCAL_POSITION_NED, ODOMETRY, HOME_POSITION's x/y/z
and POSITION_TARGET_LOCAL_NED are local to it; the geodetic fields are absolute.

SYSTEM_TIME (1 Hz on both links) pairs the world's simulated UTC with the vehicle's
time_boot_ms, so companions with different boot clocks can agree on one mission time
(DESIGN §2).

Message objects are built once and their fields overwritten each tick; each is packed
once per send. Clients may change rates with SET_MESSAGE_INTERVAL (interval_us: -1
off, 0 default) and ask for one message with REQUEST_MESSAGE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from pymavlink.dialects.v20 import common as MAV

from sitl_mock.base.clock import TICK_US
from sitl_mock.base.rotation import euler_zyx_rad, yaw_of
from sitl_mock.samples import (
    EstimatorOrigin,
    TelemetrySample,
)

# --- stream profiles [Hz] ---------------------------------------------------------
M = MAV
MAX_RATE_HZ = 1e6 / TICK_US
"""The fastest a stream can run: once per 20 ms control tick (50 Hz)."""

ONBOARD_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,  # PX4 sends GPS_RAW_INT on change; the GPS runs at 5 Hz
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    M.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    M.MAVLINK_MSG_ID_ALTITUDE: 10.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    M.MAVLINK_MSG_ID_ATTITUDE: MAX_RATE_HZ,  # PX4 100 Hz; the mock publishes once a tick
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
}
"""PX4's onboard-link defaults (mavlink_main.cpp ``streams_mode_onboard``) for the messages
the mock produces. A companion switches off what it does not read (companion.app)."""

GCS_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,  # not in PX4's normal list; kept: one UTC for the GCS too
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 0.5,
    M.MAVLINK_MSG_ID_ALTITUDE: 1.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    # raised to 50 Hz by SITL's px4-rc.mavlink (normal profile: 5, 1, 15, 10, 2, 1.5 Hz)
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 50.0,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
}
"""PX4 SITL's GCS link: mavlink_main.cpp ``streams_mode_normal`` with px4-rc.mavlink's
``mavlink stream -r 50`` raises, for the messages the mock produces."""

_CONDITIONAL = frozenset({
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
})
"""Streams sent only when PX4 has something new (module docstring)."""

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
the mock answers MAVLink FTP with a NAK only (sitl_mock.px4.ftp_server)."""

ESTIMATOR_FLAGS = (
    M.ESTIMATOR_ATTITUDE | M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_VELOCITY_VERT
    | M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_HORIZ_ABS | M.ESTIMATOR_POS_VERT_ABS
    | M.ESTIMATOR_PRED_POS_HORIZ_REL | M.ESTIMATOR_PRED_POS_HORIZ_ABS
)
"""ESTIMATOR_STATUS.flags of a healthy GPS-aided EKF2 (attitude, velocity and absolute
position good; no terrain estimate without a range finder, so no POS_VERT_AGL)."""

FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
"""PX4 v1.15.0 release, encoded major<<24 | minor<<16 | patch<<8 | type (255 = release)."""

BATTERY_CELL_MV = 4050
BATTERY_CELLS = 4
BATTERY_MV = BATTERY_CELL_MV * BATTERY_CELLS
"""Battery voltage reported [mV]: a charged 4S LiPo (4 x 4.05 V); the mock does not drain it."""

SEA_LEVEL_HPA = 1013.25
"""ISA sea-level pressure [hPa]; HIGHRES_IMU.abs_pressure from the ISA barometric formula."""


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
                 sigmas: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 origin: EstimatorOrigin | None = None) -> None:
        """``sigmas``: the published position [m], attitude [rad] and velocity [m/s] noise
        (1 sigma), reported as ODOMETRY's covariance diagonal (PX4 sends its EKF variances).
        ``origin``: the vehicle's estimator origin (default: the world origin, and no
        GPS_GLOBAL_ORIGIN, which needs its geodetic position)."""
        self.origin = origin or EstimatorOrigin()
        self.sigmas = sigmas
        self._fillers = dict(_FILLERS)
        self._fillers.update(_local_fillers(self.origin.ned_m))
        if self.origin.lla is None:
            del self._fillers[M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN]
        self._default_us = {mid: _interval_us(hz) for mid, hz in rates_hz.items() if mid in self._fillers}
        self._interval_us = dict(self._default_us)
        self._next_us: dict[int, int] = {mid: 0 for mid in self._interval_us}
        self._msgs = _prebuilt(sigmas, self.origin)
        self._origin_sent = False
        self._order: list[int] = []
        self._reorder()

    # ------------------------------------------------------------------ rates
    def _reorder(self) -> None:
        """Rebuild the send order and the schedule groups: streams of one interval that
        fall due on the same ticks (the same next time) stay in step, so each group is
        checked once per tick."""
        ids = [m for m, iv in self._interval_us.items() if iv > 0 and m != LAST_ID]
        ids.sort(key=lambda m: _ORDER.get(m, 50))
        if self._interval_us.get(LAST_ID, 0) > 0:
            ids.append(LAST_ID)
        self._order = ids
        groups: dict[tuple[int, int], list[int]] = {}
        for mid in ids:
            groups.setdefault((self._interval_us[mid], self._next_us[mid]), []).append(mid)
        self._groups = [[nxt, iv, tuple(mids)] for (iv, nxt), mids in groups.items()]
        self._rank = {mid: k for k, mid in enumerate(ids)}
        self._due_cache: dict[tuple[int, ...], list[int]] = {}

    def _sync_schedule(self) -> None:
        """Write each group's next time back to its streams."""
        for nxt, _, mids in self._groups:
            for mid in mids:
                self._next_us[mid] = nxt

    def same_content(self, other: "Telemetry") -> bool:
        """True when ``other`` fills every message as this does (same origin and sigmas)."""
        return self.origin == other.origin and tuple(self.sigmas) == tuple(other.sigmas)

    def prebuilt(self, msgid: int) -> Any:
        """The message object this link fills for ``msgid`` (its constant fields are this
        link's: covariances, origin, NaN markers)."""
        return self._msgs[msgid]

    def supports(self, msgid: int) -> bool:
        """True when this link can produce ``msgid``."""
        return msgid in self._fillers

    def set_interval(self, msgid: int, interval_us: float, now_us: int) -> int:
        """SET_MESSAGE_INTERVAL: -1 disables, 0 restores the default, else the interval asked.

        Returns the MAV_RESULT to acknowledge: ACCEPTED only when the link will send the
        message at that rate. FAILED for a message this link never sends (PX4's
        set_message_interval fails for a stream it has not); DENIED, nothing changed, for an
        interval shorter than the 20 ms control tick the mock publishes on (it cannot send
        faster than 50 Hz, and would otherwise deliver less than it acknowledged)."""
        if msgid not in self._fillers or msgid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return M.MAV_RESULT_FAILED
        if 0 < interval_us < TICK_US:
            return M.MAV_RESULT_DENIED
        self._sync_schedule()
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
        self._reorder()

    def due(self, t_us: int) -> list[int]:
        """Message ids due at tick ``t_us`` (advances their schedules); ATTITUDE_QUATERNION last.

        A stream of interval T is due when ``t_us`` reaches its next time, which then moves
        on by T (or to ``t_us`` + T when a tick was missed), per schedule group."""
        key = []
        for k, g in enumerate(self._groups):
            nxt = g[0]
            if t_us >= nxt:
                iv = g[1]
                n = nxt + iv
                g[0] = n if n > t_us else t_us + iv
                key.append(k)
        kt = tuple(key)
        ids = self._due_cache.get(kt)
        if ids is None:
            groups = self._groups
            ids = sorted((mid for k in kt for mid in groups[k][2]), key=self._rank.__getitem__)
            self._due_cache[kt] = ids
        return list(ids)

    # ------------------------------------------------------------------ messages
    def build(self, msgid: int, s: TelemetrySample, st: VehicleStatus | None,
              requested: bool = False) -> Any | None:
        """The (reused) message object for ``msgid`` filled from this tick's data, or None
        when PX4 would have nothing new to send (module docstring); ``requested``: for
        REQUEST_MESSAGE, which sends GPS_GLOBAL_ORIGIN again."""
        if msgid in _CONDITIONAL:
            if msgid == M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
                if self._origin_sent and not requested:
                    return None
                self._origin_sent = True
            elif (s.pos_sp if msgid == M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED else s.att_sp) is None:
                return None
        msg = self._msgs[msgid]
        self._fillers[msgid](msg, s, st)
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


def _prebuilt(sigmas: tuple[float, float, float] = (0.0, 0.0, 0.0),
              origin: EstimatorOrigin | None = None) -> dict[int, Any]:
    nan = float("nan")
    lat0, lon0, alt0 = (origin.lla if origin is not None and origin.lla is not None else (0.0, 0.0, 0.0))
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
        M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: M.MAVLink_gps_global_origin_message(
            round(lat0 * 1e7), round(lon0 * 1e7), round(alt0 * 1000), 0),
        M.MAVLINK_MSG_ID_ALTITUDE: M.MAVLink_altitude_message(0, 0.0, 0.0, 0.0, 0.0, nan, nan),
        M.MAVLINK_MSG_ID_VFR_HUD: M.MAVLink_vfr_hud_message(nan, 0.0, 0, 0, 0.0, 0.0),
        M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: M.MAVLink_estimator_status_message(
            0, ESTIMATOR_FLAGS, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        M.MAVLINK_MSG_ID_ATTITUDE_TARGET: M.MAVLink_attitude_target_message(0, 0, q0, 0.0, 0.0, 0.0, 0.0),
        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: M.MAVLink_position_target_local_ned_message(
            0, M.MAV_FRAME_LOCAL_NED, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, nan, nan, nan, 0.0, nan),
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


def _local_fillers(origin_ned: tuple[float, float, float]) -> dict[int, Callable[[Any, TelemetrySample, Any], None]]:
    """Fillers of the messages in the vehicle's local frame: world NED minus ``origin_ned``."""
    on, oe, od = origin_ned

    def local(m: Any, s: TelemetrySample, st: Any) -> None:
        m.time_boot_ms = _ms(s)
        x, y, z = s.pos_ned
        m.x, m.y, m.z = x - on, y - oe, z - od
        m.vx, m.vy, m.vz = s.vel_ned

    def odometry(m: Any, s: TelemetrySample, st: Any) -> None:
        m.time_usec = s.t_us
        x, y, z = s.pos_ned
        m.x, m.y, m.z = x - on, y - oe, z - od
        m.q = list(s.q_wxyz)
        m.vx, m.vy, m.vz = s.vel_frd  # pose in frame_id LOCAL_NED, twist in child_frame_id BODY_FRD (PX4)
        m.rollspeed, m.pitchspeed, m.yawspeed = s.rates_frd

    def home(m: Any, s: TelemetrySample, st: VehicleStatus) -> None:
        lat, lon, alt = st.home_lla
        m.latitude, m.longitude, m.altitude = round(lat * 1e7), round(lon * 1e7), round(alt * 1000)
        x, y, z = st.home_ned
        m.x, m.y, m.z = x - on, y - oe, z - od
        m.time_usec = s.t_us

    def altitude(m: Any, s: TelemetrySample, st: Any) -> None:
        # ALTITUDE.hpp: monotonic = baro altitude (the mock's baro is its published
        # altitude), amsl = ref_alt - z, local = -z (about the estimator origin), relative =
        # above home; terrain and bottom clearance need a distance sensor: NaN
        m.time_usec = s.t_us
        m.altitude_monotonic = m.altitude_amsl = s.alt_amsl_m
        m.altitude_local = od - s.pos_ned[2]
        m.altitude_relative = s.rel_alt_m

    def position_target(m: Any, s: TelemetrySample, st: Any) -> None:
        sp = s.pos_sp
        assert sp is not None  # Telemetry.build sends it only while the position loop runs
        x, y, z = sp.pos_ned
        m.time_boot_ms = _ms(s)
        m.x, m.y, m.z = x - on, y - oe, z - od
        m.vx, m.vy, m.vz = sp.vel_ned
        m.yaw = sp.yaw_rad
        # PX4 marks each field it has no value for (NaN) as ignored; the mock has no
        # acceleration or yaw-rate setpoint
        mask = _PT_NO_ACC_YAW_RATE
        for value, bit in zip((x, y, z), _PT_POS_BITS):
            if not math.isfinite(value):
                mask |= bit
        m.type_mask = mask

    return {M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local, M.MAVLINK_MSG_ID_ODOMETRY: odometry,
            M.MAVLINK_MSG_ID_HOME_POSITION: home, M.MAVLINK_MSG_ID_ALTITUDE: altitude,
            M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target}


_PT_POS_BITS = (M.POSITION_TARGET_TYPEMASK_X_IGNORE, M.POSITION_TARGET_TYPEMASK_Y_IGNORE,
                M.POSITION_TARGET_TYPEMASK_Z_IGNORE)
_PT_NO_ACC_YAW_RATE = (M.POSITION_TARGET_TYPEMASK_AX_IGNORE | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
                       | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


def _f_vfr_hud(m: Any, s: TelemetrySample, st: Any) -> None:
    # VFR_HUD.hpp: no airspeed sensor -> NaN; groundspeed |v_xy|; heading deg [0, 360);
    # throttle 100 |thrust setpoint| while armed (0 with the motors off); alt AMSL; climb -vz
    vn, ve, vd = s.vel_ned
    m.groundspeed = math.hypot(vn, ve)
    m.heading = int(_yaw_deg(s.q_wxyz) % 360.0)
    m.throttle = 0 if s.att_sp is None else round(100.0 * s.att_sp.thrust_norm)
    m.alt = s.alt_amsl_m
    m.climb = -vd


def _f_estimator(m: Any, s: TelemetrySample, st: Any) -> None:
    e = s.estimator
    m.time_usec = s.t_us
    m.vel_ratio, m.pos_horiz_ratio, m.pos_vert_ratio = e.vel_ratio, e.pos_horiz_ratio, e.pos_vert_ratio
    m.pos_horiz_accuracy, m.pos_vert_accuracy = e.pos_horiz_accuracy_m, e.pos_vert_accuracy_m


def _f_attitude_target(m: Any, s: TelemetrySample, st: Any) -> None:
    sp = s.att_sp
    assert sp is not None  # Telemetry.build sends it only while the flight controller runs
    m.time_boot_ms = _ms(s)
    m.q = list(sp.q_wxyz)
    m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate = sp.rates_frd
    m.thrust = sp.thrust_norm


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
    # LOCAL_POSITION_NED, ODOMETRY, HOME_POSITION and POSITION_TARGET_LOCAL_NED: per link
    # (_local_fillers, about the vehicle's estimator origin)
    M.MAVLINK_MSG_ID_HEARTBEAT: _f_heartbeat,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: _f_system_time,
    M.MAVLINK_MSG_ID_SYS_STATUS: _f_sys_status,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _f_ext_state,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: _f_mission_current,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: _f_gps_raw,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _f_global,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: _f_none,  # constant: the origin never moves
    M.MAVLINK_MSG_ID_VFR_HUD: _f_vfr_hud,
    M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: _f_estimator,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: _f_attitude_target,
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

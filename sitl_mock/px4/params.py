"""The PX4 parameters the mock vehicle publishes: name, type, PX4 default, unit, meaning.

Only the parameters our stack, MAVSDK and the mock's own autopilot read or write are
listed (PX4 has ~1000). Every default is PX4's own, from the parameter definitions in
PX4-Autopilot (``src/modules/<module>/*_params.c`` / ``*_params.yaml``, the source of
the PX4 parameter reference), except where a comment says the value is what PX4 SITL's
startup scripts set for the iris quadrotor (``ROMFS/px4fmu_common/init.d-posix``),
which is the vehicle the mock stands in for.

``PX4_PARAMS`` maps name -> :class:`ParamDef`. Indices on the wire follow PX4: the
parameters sorted by name (PX4 generates its table sorted), index 0..count-1; see
:func:`sorted_names`.

Types are PX4's: ``INT32`` (also for PX4's enum/bitmask/boolean parameters, which are
int32 on the wire) and ``FLOAT`` (REAL32). INT32 values travel bytewise in
PARAM_VALUE.param_value (see :mod:`sitl_mock.px4.param_server`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Mapping


class ParamType(enum.IntEnum):
    """MAV_PARAM_TYPE values PX4 uses for its parameters."""

    INT32 = 6   # MAV_PARAM_TYPE_INT32
    FLOAT = 9   # MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True)
class ParamDef:
    """One PX4 parameter: wire name (<= 16 chars), type, default, unit and meaning.

    ``min``/``max`` are PX4's metadata (what QGroundControl shows); PX4 itself stores
    out-of-range values sent by PARAM_SET, the mock refuses them (sitl_mock.px4.param_server). ``reboot_required``
    marks parameters PX4 only applies at boot (the mock stores them and keeps running
    with the boot value).
    """

    name: str
    ptype: ParamType
    default: float | int
    unit: str
    meaning: str
    min: float | None = None
    max: float | None = None
    reboot_required: bool = False

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= 16 or not self.name.isascii():
            raise ValueError(f"PX4 parameter names are 1..16 ASCII chars: {self.name!r}")
        if self.ptype is ParamType.INT32 and not isinstance(self.default, int):
            raise ValueError(f"{self.name}: INT32 default must be an int, got {self.default!r}")
        if self.ptype is ParamType.FLOAT and not math.isfinite(float(self.default)):
            raise ValueError(f"{self.name}: FLOAT default must be finite")


def _f(name: str, default: float, unit: str, meaning: str, lo: float | None = None,
       hi: float | None = None, reboot: bool = False) -> ParamDef:
    return ParamDef(name, ParamType.FLOAT, float(default), unit, meaning, lo, hi, reboot)


def _i(name: str, default: int, unit: str, meaning: str, lo: float | None = None,
       hi: float | None = None, reboot: bool = False) -> ParamDef:
    return ParamDef(name, ParamType.INT32, int(default), unit, meaning, lo, hi, reboot)


_DEFS: tuple[ParamDef, ...] = (
    # --- commander (src/modules/commander/commander_params.yaml) ---
    _f("COM_OF_LOSS_T", 1.0, "s", "Offboard loss timeout before COM_OBL_RC_ACT", 0, 60),
    _i("COM_OBL_RC_ACT", 0, "", "Offboard loss action: 0 Position, 1 Altitude, 2 Stabilized, "
       "3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm", 0, 7),
    _i("COM_DL_LOSS_T", 10, "s", "GCS connection loss time threshold", 5, 300),
    _f("COM_RC_LOSS_T", 0.5, "s", "Manual control loss timeout", 0, 35),
    _i("COM_RC_IN_MODE", 3, "", "Manual control input source (3 = RC or MAVLink, keep first)", 0, 8),
    _f("COM_DISARM_LAND", 2.0, "s", "Auto-disarm delay after landing (<= 0 disables)"),
    _f("COM_DISARM_PRFLT", 10.0, "s", "Auto-disarm if no takeoff within this time of arming (< 0 disables)"),
    _i("COM_ARM_WO_GPS", 1, "", "Arming without GNSS: 0 deny, 1 allow with warning, 2 allow", 0, 2),
    _i("COM_RCL_EXCEPT", 0, "", "Modes exempt from manual-control loss failsafe (bitmask; 4 = Offboard)", 0, 31),
    _i("COM_DLL_EXCEPT", 0, "", "Modes exempt from GCS loss failsafe (bitmask)", 0, 31),
    _i("NAV_DLL_ACT", 0, "", "GCS loss action: 0 disabled, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm", 0, 6),
    _i("NAV_RCL_ACT", 2, "", "Manual control loss action: 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm", 1, 6),
    _f("COM_FAIL_ACT_T", 5.0, "s", "Hold delay before a failsafe action", 0, 25),
    _i("COM_LOW_BAT_ACT", 0, "", "Battery failsafe: 0 warning, 2 Land, 3 Return then Land", 0, 3),
    # --- navigator / mission (src/modules/navigator/*_params.c) ---
    _f("MIS_TAKEOFF_ALT", 2.5, "m", "Default takeoff altitude above home (takeoff param7 NaN)", 0, 80),
    _f("NAV_ACC_RAD", 10.0, "m", "Acceptance radius of a mission waypoint", 0.05, 200),
    _f("NAV_MC_ALT_RAD", 0.8, "m", "Multicopter altitude acceptance radius", 0.05, 200),
    _f("RTL_RETURN_ALT", 60.0, "m", "Return altitude above home", 0, 150),
    _f("RTL_DESCEND_ALT", 30.0, "m", "Return descend altitude above home", 2, 100),
    _i("RTL_CONE_ANG", 45, "deg", "Half-angle of the return cone over home; 0 always climbs to RTL_RETURN_ALT", 0, 90),
    _f("RTL_MIN_DIST", 10.0, "m", "Radius about home within which the cone sets the return height", 0.5, 100),
    # --- multicopter position control (src/modules/mc_pos_control/*_params.c) ---
    _f("MPC_THR_HOVER", 0.5, "norm", "Hover thrust (collective, 0..1); PX4 also estimates it online", 0.1, 0.8),
    _f("MPC_THR_MIN", 0.12, "norm", "Minimum collective thrust in auto modes", 0.05, 1.0),
    _f("MPC_THR_MAX", 1.0, "norm", "Maximum collective thrust", 0.0, 1.0),
    _f("MPC_XY_CRUISE", 5.0, "m/s", "Default horizontal speed in missions", 3.0, 20.0),
    _f("MPC_XY_VEL_MAX", 12.0, "m/s", "Maximum horizontal speed", 0.0, 20.0),
    _f("MPC_Z_VEL_MAX_UP", 3.0, "m/s", "Maximum ascent speed", 0.5, 8.0),
    _f("MPC_Z_VEL_MAX_DN", 1.5, "m/s", "Maximum descent speed", 0.5, 4.0),
    _f("MPC_LAND_SPEED", 0.7, "m/s", "Landing descent speed (below MPC_LAND_ALT2)", 0.6, None),
    _f("MPC_LAND_ALT1", 10.0, "m", "Height above which an auto landing descends at MPC_Z_VEL_MAX_DN", 0.0, 122.0),
    _f("MPC_LAND_ALT2", 5.0, "m", "Height below which an auto landing descends at MPC_LAND_SPEED", 0.0, 122.0),
    _f("MPC_Z_V_AUTO_DN", 1.5, "m/s", "Automatic descent speed (RTL's descent to RTL_DESCEND_ALT)", 0.5, 4.0),
    _f("MPC_TKO_SPEED", 1.5, "m/s", "Takeoff climb speed", 1.0, 5.0),
    _f("MPC_ACC_HOR", 3.0, "m/s^2", "Horizontal acceleration limit in auto modes", 2.0, 15.0),
    _f("MPC_TILTMAX_AIR", 45.0, "deg", "Maximum tilt in the air", 20.0, 89.0),
    _f("MPC_XY_P", 0.95, "1/s", "Horizontal position P gain", 0.0, 2.0),
    _f("MPC_Z_P", 1.0, "1/s", "Vertical position P gain", 0.1, 1.5),
    # --- multicopter attitude/rate control (src/modules/mc_att_control, mc_rate_control) ---
    _f("MC_ROLL_P", 6.5, "1/s", "Roll attitude P gain", 0.0, 12.0),
    _f("MC_PITCH_P", 6.5, "1/s", "Pitch attitude P gain", 0.0, 12.0),
    _f("MC_YAW_P", 2.8, "1/s", "Yaw attitude P gain", 0.0, 5.0),
    _f("MC_ROLLRATE_MAX", 220.0, "deg/s", "Maximum roll rate", 0.0, 1800.0),
    _f("MC_PITCHRATE_MAX", 220.0, "deg/s", "Maximum pitch rate", 0.0, 1800.0),
    _f("MC_YAWRATE_MAX", 200.0, "deg/s", "Maximum yaw rate", 0.0, 1800.0),
    # --- EKF2 tuning (src/modules/ekf2/params_*.yaml; PX4_NOTES "Sensor and estimator figures") ---
    _f("EKF2_GYR_NOISE", 0.015, "rad/s", "Rate gyro noise for covariance prediction", 0.0001, 0.1),
    _f("EKF2_ACC_NOISE", 0.35, "m/s^2", "Accelerometer noise for covariance prediction", 0.01, 1.0),
    _f("EKF2_GPS_P_NOISE", 0.5, "m", "GNSS position measurement noise", 0.01, 10.0),
    _f("EKF2_GPS_V_NOISE", 0.3, "m/s", "GNSS velocity measurement noise", 0.01, 5.0),
    _f("EKF2_BARO_NOISE", 3.5, "m", "Barometric altitude measurement noise", 0.01, 15.0),
    _f("EKF2_GPS_DELAY", 110.0, "ms", "GNSS measurement delay relative to IMU", 0.0, 300.0),
    _i("EKF2_PREDICT_US", 10000, "us", "EKF prediction period (100 Hz)", 1000, 20000),
    # --- MAVLink / system (src/modules/mavlink, src/lib/parameters, ROMFS) ---
    _i("MAV_SYS_ID", 1, "", "MAVLink system id (the mock sets sysid i+1 per vehicle)", 1, 250, reboot=True),
    _i("MAV_COMP_ID", 1, "", "MAVLink component id of the autopilot", 1, 250, reboot=True),
    _i("MAV_TYPE", 2, "", "MAV_TYPE sent in HEARTBEAT (2 = quadrotor; set by the iris airframe)", 0, 22),
    # SITL iris airframe id (ROMFS init.d-posix airframes 10015_gazebo-classic_iris); PX4 default 0.
    _i("SYS_AUTOSTART", 10015, "", "Airframe id the vehicle booted with", 0, 9999999, reboot=True),
    _i("SYS_HITL", 0, "", "Hardware-in-the-loop mode: 0 off", -1, 2, reboot=True),
    # Circuit breakers: PX4 defaults are 0 (checks on); PX4 SITL's rcS sets these magic values
    # (init.d-posix/rcS), which disable supply/USB checks a simulator cannot pass.
    _i("CBRK_SUPPLY_CHK", 894281, "", "Circuit breaker for power supply check (894281 = disabled)", 0, 894281),
    _i("CBRK_USB_CHK", 197848, "", "Circuit breaker for USB link check (197848 = disabled)", 0, 197848),
    _i("CBRK_IO_SAFETY", 22027, "", "Circuit breaker for IO safety switch (22027 = disabled)", 0, 22027),
)

PX4_PARAMS: Mapping[str, ParamDef] = {d.name: d for d in _DEFS}
"""Every parameter the mock publishes, by name."""

if len(PX4_PARAMS) != len(_DEFS):  # pragma: no cover - guards the table above
    raise RuntimeError("duplicate parameter name in px4_params table")


def sorted_names(table: Mapping[str, ParamDef] = PX4_PARAMS) -> tuple[str, ...]:
    """Parameter names in wire-index order (PX4 sorts its parameter table by name)."""
    return tuple(sorted(table))

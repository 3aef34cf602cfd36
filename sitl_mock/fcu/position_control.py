"""The mock vehicle's own flight control, PX4-shaped, vectorized over N vehicles.

Cascade (as PX4's mc_pos_control -> mc_att_control -> mc_rate_control -> allocation):

- ``position_control``: position P -> velocity setpoint (+ feed-forward, limits) ->
  velocity PID -> acceleration setpoint -> thrust vector through the hover throttle
  (``thrust_norm = MPC_THR_HOVER * |a - g| / g`` along the vertical, PX4's
  _accelerationControl) with tilt limit -> attitude setpoint (PX4 bodyzToAttitude) and
  normalized collective thrust.
- ``attitude_control``: PX4's quaternion attitude P controller (AttitudeControl::update):
  the thrust axis is corrected first, yaw with weight MC_YAW_P / MC_ROLL_P, rates
  limited, body-rate and world yaw-rate feed-forward added.
- ``rate_control``: rate PID (D on the measured rate derivative), output as torque
  J alpha [N m] (gains in angular-acceleration units, see RateGains).
- ``mix``: collective thrust + torque -> per-rotor commands in [0, 1], roll/pitch before
  collective thrust before yaw, the order of PX4's allocation with airmode disabled.
- ``thrust_norm_to_n``: normalized collective thrust -> newtons (linear thrust curve,
  see params).

These vectorized numpy functions are the reference; ``inner_loop.InnerLoop`` runs
attitude + rate + mixer + physics for a whole control tick in compiled kernels, and
``position_control`` uses its compiled kernel by default when numba is installed (both
tested equal to these to 1e-12). The kernels' constants are typed records built once
(``inner_constants``, ``position_constants``); ``rate_constants`` / ``mix_constants``
serve the numpy path the same way.

Gains come from config dataclasses whose defaults are PX4's parameters where the units
carry over (attitude P in 1/s, velocity/position gains in m/s^2 per m/s and 1/s).
Integrator state lives in frozen ``RateControlState`` / ``PositionControlState``; the
autopilot resets it (``reset_*``) while landed, as PX4 does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from companion.units import G0_M_S2, RAD_PER_DEG
from sitl_mock.base import kernels
from sitl_mock.base.arrays import as_c
from sitl_mock.base.jit import use_compiled
from sitl_mock.base.rotation import DCM_COEFFS, quat_mul, rotation_to_quat_wxyz
from sitl_mock.plant.airframe import Airframe

_P1 = np.array([1, 2, 0])
_P2 = np.array([2, 0, 1])
_ONES3 = np.ones(3)
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
_EZ_COEFFS = DCM_COEFFS[:, [2, 5, 8]]      # third column of R: body z in the outer frame
_EZ_ROW_COEFFS = DCM_COEFFS[:, [6, 7, 8]]  # third row of R: outer z in body axes


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a.take(_P1, axis=1) * b.take(_P2, axis=1) - a.take(_P2, axis=1) * b.take(_P1, axis=1)


# ---------------------------------------------------------------- config


@dataclass(frozen=True)
class AttitudeGains:
    """Attitude P controller (PX4 mc_att_control parameter defaults)."""

    roll_p_1_s: float = 6.5      # MC_ROLL_P
    pitch_p_1_s: float = 6.5     # MC_PITCH_P
    yaw_p_1_s: float = 2.8       # MC_YAW_P
    rollrate_max_rad_s: float = 220.0 * RAD_PER_DEG   # MC_ROLLRATE_MAX 220 deg/s
    pitchrate_max_rad_s: float = 220.0 * RAD_PER_DEG  # MC_PITCHRATE_MAX 220 deg/s
    yawrate_max_rad_s: float = 200.0 * RAD_PER_DEG    # MC_YAWRATE_MAX 200 deg/s


@dataclass(frozen=True)
class RateGains:
    """Rate PID in angular-acceleration units: alpha = P e + I int(e) - D d(omega)/dt + FF sp.

    PX4's MC_*RATE_* gains are in normalized-actuator units whose meaning depends on the
    allocation scaling of each airframe, so they do not carry over. These are chosen for
    the bandwidth PX4's defaults give a 450-class quad: roll/pitch rate loop crossover
    ~18 rad/s (below the motor-lag corner 1/tau_down = 40 rad/s), integral/P ratio
    ~1.1 (PX4 MC_ROLLRATE_I/P = 0.2/0.15 = 1.33), D/P ~0.017 s (PX4 0.003/0.15 = 0.02 s);
    yaw ~8 rad/s (the yaw torque authority of a quad is ~20x smaller)."""

    p_1_s: tuple[float, float, float] = (18.0, 18.0, 8.0)
    i_1_s2: tuple[float, float, float] = (20.0, 20.0, 4.0)
    d: tuple[float, float, float] = (0.3, 0.3, 0.0)
    ff: tuple[float, float, float] = (0.0, 0.0, 0.0)        # MC_*RATE_FF default 0
    integral_limit_rad_s2: tuple[float, float, float] = (30.0, 30.0, 2.0)
    """|I term| limit [rad/s^2]: PX4 MC_RR_INT_LIM = 0.3 of full normalized torque,
    here 0.3 x (roll authority ~100 rad/s^2); yaw 0.3 x ~6 rad/s^2."""


@dataclass(frozen=True)
class PositionGains:
    """Position/velocity controller (PX4 mc_pos_control parameter defaults)."""

    xy_p_1_s: float = 0.95              # MPC_XY_P
    z_p_1_s: float = 1.0                # MPC_Z_P
    xy_vel_p_1_s: float = 1.8           # MPC_XY_VEL_P_ACC
    xy_vel_i_1_s2: float = 0.4          # MPC_XY_VEL_I_ACC
    xy_vel_d: float = 0.2               # MPC_XY_VEL_D_ACC
    z_vel_p_1_s: float = 4.0            # MPC_Z_VEL_P_ACC
    z_vel_i_1_s2: float = 2.0           # MPC_Z_VEL_I_ACC
    z_vel_d: float = 0.0                # MPC_Z_VEL_D_ACC
    xy_vel_max_m_s: float = 12.0        # MPC_XY_VEL_MAX
    z_vel_max_up_m_s: float = 3.0       # MPC_Z_VEL_MAX_UP
    z_vel_max_dn_m_s: float = 1.5       # MPC_Z_VEL_MAX_DN
    tilt_max_rad: float = 45.0 * RAD_PER_DEG   # MPC_TILTMAX_AIR 45 deg
    thr_min: float = 0.12               # MPC_THR_MIN
    thr_max: float = 1.0                # MPC_THR_MAX
    xy_acc_max_m_s2: float = 5.0        # bound of the horizontal acceleration setpoint (MPC_ACC_HOR_MAX 5 m/s^2)
    xy_int_limit_m_s2: float = 3.0      # |velocity integral| limit, horizontal [m/s^2] (assumed)
    z_int_limit_m_s2: float = 6.0       # |velocity integral| limit, vertical [m/s^2] (assumed)


@dataclass(frozen=True)
class FlightControlConfig:
    """All inner-loop gains of the mock vehicle."""

    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    rate: RateGains = field(default_factory=RateGains)
    position: PositionGains = field(default_factory=PositionGains)


# ---------------------------------------------------------------- attitude


def attitude_control(
    quat_wxyz: np.ndarray,
    quat_sp_wxyz: np.ndarray,
    gains: AttitudeGains,
    rate_ff_frd_rad_s: np.ndarray | None = None,
    yawrate_ff_rad_s: np.ndarray | None = None,
) -> np.ndarray:
    """(N, 3) body-rate setpoint [rad/s] from current and desired attitude (body -> NED).

    PX4's AttitudeControl::update: the shortest arc q_red turns the current thrust axis
    onto the desired one; the remaining yaw is blended in with weight w = yaw_p / roll_p
    (q_mix = q_red^-1 q_d, q_yaw = (cos(w acos(q_mix.w)), 0, 0, sin(w asin(q_mix.z))));
    rate = 2 roll_p sign(qe_w) qe_xyz with qe = q^-1 q_red q_yaw; then the body-rate
    feed-forward ``rate_ff_frd_rad_s`` (SET_ATTITUDE_TARGET body rates) and a world
    yaw-rate feed-forward are added, and each axis is limited to MC_*RATE_MAX. When the
    thrust axes are opposite (no unique shortest arc) the full error q^-1 q_d is used,
    as PX4 does.

    Computed in the body frame: with q_full = q^-1 q_d and b = R(q_full) e_z the desired
    thrust axis in body axes, q^-1 q_red q = normalize(1 + b_z, -b_y, b_x, 0).
    """
    roll_p = gains.roll_p_1_s
    yaw_w = yaw_weight(gains)
    q_full = quat_mul(quat_wxyz * _CONJ, quat_sp_wxyz)
    b = (q_full[:, :, None] * q_full[:, None, :]).reshape(-1, 16) @ _EZ_COEFFS
    red_w2 = 1.0 + b[:, 2]
    red = np.empty_like(q_full)
    red[:, 0] = red_w2
    red[:, 1] = -b[:, 1]
    red[:, 2] = b[:, 0]
    red[:, 3] = 0.0
    norm = np.sqrt(red_w2 * red_w2 + b[:, 0] * b[:, 0] + b[:, 1] * b[:, 1])
    red /= np.maximum(norm, 1e-300)[:, None]
    q_mix = quat_mul(red * _CONJ, q_full)
    mix_sign = np.where(q_mix[:, 0] < 0.0, -1.0, 1.0)
    # PX4 takes acos(w) for the cosine part and asin(z) for the sine part
    yaw_c = np.cos(yaw_w * np.arccos(np.minimum(q_mix[:, 0] * mix_sign, 1.0)))
    yaw_s = np.sin(yaw_w * np.arcsin(np.minimum(np.maximum(q_mix[:, 3] * mix_sign, -1.0), 1.0)))
    # q_e = red (x) (yaw_c, 0, 0, yaw_s), red having no z part
    e_w = red[:, 0] * yaw_c
    rate_sp = np.empty((q_full.shape[0], 3))
    rate_sp[:, 0] = red[:, 1] * yaw_c + red[:, 2] * yaw_s
    rate_sp[:, 1] = red[:, 2] * yaw_c - red[:, 1] * yaw_s
    rate_sp[:, 2] = red[:, 0] * yaw_s
    flip = red_w2 < 2e-5  # thrust axes (nearly) opposite: PX4 falls back to the full error
    if flip.any():
        e_w = np.where(flip, q_full[:, 0], e_w)
        rate_sp[flip] = q_full[flip, 1:]
    rate_sp *= ((2.0 * roll_p) * np.where(e_w < 0.0, -1.0, 1.0))[:, None]
    if yawrate_ff_rad_s is not None:
        # world z in body axes = third row of R(q)
        ez_body = (quat_wxyz[:, :, None] * quat_wxyz[:, None, :]).reshape(-1, 16) @ _EZ_ROW_COEFFS
        rate_sp += ez_body * np.asarray(yawrate_ff_rad_s)[:, None]
    if rate_ff_frd_rad_s is not None:
        rate_sp += rate_ff_frd_rad_s
    lim = rate_limits(gains)
    return np.minimum(np.maximum(rate_sp, -lim), lim)


def rate_limits(gains: AttitudeGains) -> np.ndarray:
    """(3,) body-rate setpoint limits [rad/s] (MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX)."""
    return np.array([gains.rollrate_max_rad_s, gains.pitchrate_max_rad_s, gains.yawrate_max_rad_s])


def yaw_weight(gains: AttitudeGains) -> float:
    """PX4's yaw weight MC_YAW_P / MC_ROLL_P, in [0, 1]."""
    return min(max(gains.yaw_p_1_s / gains.roll_p_1_s, 0.0), 1.0)


# ---------------------------------------------------------------- rate


@dataclass(frozen=True)
class RateControlState:
    """Rate-loop memory: integral (N, 3) [rad/s^2] and previous rate (N, 3) [rad/s]."""

    integral_rad_s2: np.ndarray
    omega_prev_frd_rad_s: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> "RateControlState":
        """Fresh state for n vehicles."""
        return cls(np.zeros((n, 3)), np.zeros((n, 3)))


def reset_rate_integral(state: RateControlState, mask: np.ndarray) -> RateControlState:
    """Integral zeroed where ``mask`` (N,) is true (landed / disarmed vehicles)."""
    integral = np.where(np.asarray(mask)[:, None], 0.0, state.integral_rad_s2)
    return RateControlState(integral, state.omega_prev_frd_rad_s)


@dataclass(frozen=True)
class RateConstants:
    """The rate PID's gains at one step (rate_constants): P [1/s], I dt, D / dt, FF,
    integral limit [rad/s^2], diagonal inertia [kg m^2], each (3,)."""

    p: np.ndarray
    i_dt: np.ndarray
    d_dt: np.ndarray
    ff: np.ndarray
    lim: np.ndarray
    inertia: np.ndarray


def rate_constants(gains: RateGains, airframe: Airframe, dt_s: float) -> RateConstants:
    """``gains`` on ``airframe`` at step ``dt_s`` [s]; build once, use every step."""
    return RateConstants(
        p=np.asarray(gains.p_1_s, float), i_dt=np.asarray(gains.i_1_s2, float) * dt_s,
        d_dt=np.asarray(gains.d, float) / dt_s, ff=np.asarray(gains.ff, float),
        lim=np.asarray(gains.integral_limit_rad_s2, float),
        inertia=np.asarray(airframe.inertia_diag_kg_m2, float),
    )


def rate_control(
    state: RateControlState,
    omega_frd_rad_s: np.ndarray,
    rate_sp_frd_rad_s: np.ndarray,
    gains: RateGains,
    airframe: Airframe,
    dt_s: float,
    *,
    constants: RateConstants | None = None,
) -> tuple[np.ndarray, RateControlState]:
    """(torque (N, 3) FRD [N m], new state) of the rate PID for one step of ``dt_s``.

    The integral is clamped to +/- integral_limit (PX4's MC_*R_INT_LIM shape); the D term
    acts on the measured rate difference (PX4 differentiates the gyro, not the error).
    ``constants``: ``rate_constants(gains, airframe, dt_s)`` built once by the caller."""
    c = rate_constants(gains, airframe, dt_s) if constants is None else constants
    err = rate_sp_frd_rad_s - omega_frd_rad_s
    integral = np.minimum(np.maximum(state.integral_rad_s2 + err * c.i_dt, -c.lim), c.lim)
    alpha = err * c.p + integral - (omega_frd_rad_s - state.omega_prev_frd_rad_s) * c.d_dt
    alpha += rate_sp_frd_rad_s * c.ff
    return alpha * c.inertia, RateControlState(integral, omega_frd_rad_s)


# ---------------------------------------------------------------- allocation


@dataclass(frozen=True)
class MixConstants:
    """The mixer of one airframe (mix_constants)."""

    b_inv: np.ndarray        # (4, 4) inverse effectiveness
    thrust_row: np.ndarray   # (4,) rotor command per newton of collective thrust
    torque_t: np.ndarray     # (3, 4) rotor command per N m of torque
    t_max: float             # rotor max thrust [N]


def mix_constants(airframe: Airframe) -> MixConstants:
    """The mixer of ``airframe``; build once, use every step."""
    b_inv = np.ascontiguousarray(np.linalg.inv(airframe.allocation_matrix))
    t_max = airframe.rotor_max_thrust_n
    return MixConstants(b_inv, b_inv[:, 0] / t_max, b_inv[:, 1:].T / t_max, t_max)


def inner_constants(gains: FlightControlConfig, airframe: Airframe, dt_s: float) -> kernels.InnerConsts:
    """The record the compiled attitude, rate and mixer kernels take, for ``airframe`` at
    physics step ``dt_s`` [s]; built once per airframe (inner_loop.InnerLoop)."""
    att = gains.attitude
    rc = rate_constants(gains.rate, airframe, dt_s)
    mc = mix_constants(airframe)
    return kernels.InnerConsts(
        roll_p=float(att.roll_p_1_s), yaw_w=float(yaw_weight(att)), rate_lim=rate_limits(att),
        p=rc.p, i_dt=rc.i_dt, d_dt=rc.d_dt, ff=rc.ff, lim=rc.lim, inertia=rc.inertia,
        b_inv=mc.b_inv, t_max=float(mc.t_max))


def thrust_norm_to_n(thrust_norm: np.ndarray, airframe: Airframe) -> np.ndarray:
    """Collective thrust [N] of a normalized collective thrust in [0, 1] (clipped):
    thrust_norm * 4 * rotor_max_thrust_n (linear thrust curve, see params)."""
    return collective_thrust_n(thrust_norm, 4.0 * airframe.rotor_max_thrust_n)


def collective_thrust_n(thrust_norm: np.ndarray, max_thrust_n: np.ndarray | float) -> np.ndarray:
    """``thrust_norm_to_n`` with each vehicle's full-throttle collective thrust
    ``max_thrust_n`` (N,) [N] (4 x its airframe's rotor_max_thrust_n)."""
    clipped = np.minimum(np.maximum(thrust_norm, 0.0), 1.0)
    return clipped * max_thrust_n


def mix(thrust_n: np.ndarray, torque_frd_nm: np.ndarray, airframe: Airframe, *,
        constants: MixConstants | None = None) -> np.ndarray:
    """(N, 4) rotor commands in [0, 1] from collective thrust (N,) [N] and torque (N, 3).

    Unsaturated commands are the exact inverse of the effectiveness matrix. Otherwise
    (PX4 sequential desaturation, airmode disabled): the roll/pitch part is scaled down
    only if it cannot fit in the rotor range at the requested thrust, the collective is
    lowered to make room at the top, and yaw gets whatever room is left.
    ``constants``: ``mix_constants(airframe)`` built once by the caller.
    """
    c = mix_constants(airframe) if constants is None else constants
    out = thrust_n[:, None] * c.thrust_row + torque_frd_nm @ c.torque_t
    if out.min() >= 0.0 and out.max() <= 1.0:
        return out
    return _mix_saturated(thrust_n, torque_frd_nm, c)


def _mix_saturated(thrust_n: np.ndarray, torque_frd_nm: np.ndarray, c: MixConstants) -> np.ndarray:
    t_max = c.t_max
    base = thrust_n[:, None] * c.b_inv[:, 0]
    rp = torque_frd_nm[:, :2] @ c.b_inv[:, 1:3].T
    yaw = torque_frd_nm[:, 2:3] * c.b_inv[:, 3]
    rp_max = rp.max(axis=1)
    rp_min = rp.min(axis=1)
    # room below: base + k rp_min >= 0; room in total: k (rp_max - rp_min) <= t_max
    coll = base.min(axis=1)
    k = np.minimum(1.0, np.minimum(coll / np.maximum(-rp_min, 1e-12),
                                   t_max / np.maximum(rp_max - rp_min, 1e-12)))
    k = np.maximum(k, 0.0)
    shift = np.minimum(t_max - k * rp_max - base.max(axis=1), 0.0)  # lower the collective
    out = base + shift[:, None] + k[:, None] * rp
    head = np.where(yaw > 0.0, t_max - out, out)
    k_yaw = np.minimum(1.0, (np.maximum(head, 0.0) / np.maximum(np.abs(yaw), 1e-12)).min(axis=1))
    out += k_yaw[:, None] * yaw
    return np.minimum(np.maximum(out * (1.0 / t_max), 0.0), 1.0)


# ---------------------------------------------------------------- position


@dataclass(frozen=True)
class PositionControlState:
    """Velocity-loop memory: integral (N, 3) [m/s^2], previous velocity (N, 3) [m/s]."""

    integral_m_s2: np.ndarray
    vel_prev_ned_m_s: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> "PositionControlState":
        """Fresh state for n vehicles."""
        return cls(np.zeros((n, 3)), np.zeros((n, 3)))


def reset_position_integral(state: PositionControlState, mask: np.ndarray) -> PositionControlState:
    """Integral zeroed where ``mask`` (N,) is true."""
    integral = np.where(np.asarray(mask)[:, None], 0.0, state.integral_m_s2)
    return PositionControlState(integral, state.vel_prev_ned_m_s)


@dataclass(frozen=True)
class PositionSetpoint:
    """What the position controller tracks, per vehicle.

    pos_ned_m (N, 3); vel_ff_ned_m_s (N, 3) velocity feed-forward; yaw_rad (N,);
    pos_weight (N, 3) 1 to track the position on an axis, 0 to fly the feed-forward
    velocity only (e.g. AUTO.LAND: (1, 1, 0) with vel_ff z = MPC_LAND_SPEED).
    """

    pos_ned_m: np.ndarray
    vel_ff_ned_m_s: np.ndarray
    yaw_rad: np.ndarray
    pos_weight: np.ndarray

    @classmethod
    def hold(cls, pos_ned_m: np.ndarray, yaw_rad: np.ndarray) -> "PositionSetpoint":
        """Hold positions and headings."""
        pos = np.asarray(pos_ned_m, float).reshape(-1, 3)
        n = pos.shape[0]
        return cls(pos, np.zeros((n, 3)), np.asarray(yaw_rad, float).reshape(n), np.ones((n, 3)))


def body_z_to_quat(body_z_ned: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
    """(N, 4) attitude whose FRD z axis is ``body_z_ned`` (unit, (N, 3)) with heading yaw.

    PX4 bodyzToAttitude: x = y_C x z with y_C = (-sin yaw, cos yaw, 0), negated when
    upside down, y = z x x. For z_NED > 0 this x is perpendicular to y_C, i.e. the ZYX
    Euler attitude (yaw, pitch, roll) with pitch = atan2(b'_x, b'_z), roll = -asin(b'_y),
    b' = Rz(-yaw) b, and the quaternion is qz(yaw) qy(pitch) qx(roll) in closed form.
    Upside-down or horizontal thrust axes take the matrix construction (scipy)."""
    body_z_ned = np.asarray(body_z_ned, dtype=float)
    yaw_rad = np.asarray(yaw_rad, dtype=float).reshape(-1)
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    bx = cy * body_z_ned[:, 0] + sy * body_z_ned[:, 1]
    by = cy * body_z_ned[:, 1] - sy * body_z_ned[:, 0]
    bz = body_z_ned[:, 2]
    roll = -np.arcsin(np.minimum(np.maximum(by, -1.0), 1.0))
    pitch = np.arctan2(bx, bz)
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    ch, sh = np.cos(0.5 * yaw_rad), np.sin(0.5 * yaw_rad)
    q = np.empty((body_z_ned.shape[0], 4))
    q[:, 0] = cr * cp * ch + sr * sp * sh
    q[:, 1] = sr * cp * ch - cr * sp * sh
    q[:, 2] = cr * sp * ch + sr * cp * sh
    q[:, 3] = cr * cp * sh - sr * sp * ch
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    odd = bz < 1e-6
    if odd.any():
        q[odd] = _body_z_to_quat_matrix(body_z_ned[odd], yaw_rad[odd])
    return q


def _body_z_to_quat_matrix(body_z_ned: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
    y_c = np.zeros_like(body_z_ned)
    y_c[:, 0] = -np.sin(yaw_rad)
    y_c[:, 1] = np.cos(yaw_rad)
    body_x = _cross(y_c, body_z_ned)
    body_x *= np.where(body_z_ned[:, 2] < 0.0, -1.0, 1.0)[:, None]
    flat = np.abs(body_z_ned[:, 2]) < 1e-6
    body_x[flat] = (0.0, 0.0, 1.0)
    body_x /= np.sqrt((body_x * body_x) @ _ONES3)[:, None]
    body_y = _cross(body_z_ned, body_x)
    dcm = np.stack([body_x, body_y, body_z_ned], axis=2)
    return rotation_to_quat_wxyz(Rotation.from_matrix(dcm))


def position_control(
    state: PositionControlState,
    pos_ned_m: np.ndarray,
    vel_ned_m_s: np.ndarray,
    setpoint: PositionSetpoint,
    hover_throttle: np.ndarray | float,
    gains: PositionGains,
    dt_s: float,
    compiled: bool | None = None,
    constants: kernels.PositionConsts | None = None,
) -> tuple[np.ndarray, np.ndarray, PositionControlState]:
    """(attitude setpoint (N, 4), normalized collective thrust (N,), new state).

    ``hover_throttle`` is the vehicle's MPC_THR_HOVER (its belief, not the airframe's
    truth): thrust along the vertical is hover_throttle * (g - a_z) / g, so a wrong
    parameter gives a wrong hover thrust until the velocity integral absorbs it.
    ``compiled``: True ``kernels.position_kernel``, False the numpy reference below, None
    the default (sitl_mock.base.jit.use_compiled); both agree to 1e-12. ``constants``:
    ``position_constants(gains, dt_s)`` built once by the caller (kernel path).
    """
    if use_compiled(compiled):
        return _position_control_kernel(state, pos_ned_m, vel_ned_m_s, setpoint, hover_throttle,
                                        position_constants(gains, dt_s) if constants is None
                                        else constants)
    g = G0_M_S2
    err_pos = (setpoint.pos_ned_m - pos_ned_m) * setpoint.pos_weight
    vel_sp = err_pos * np.array([gains.xy_p_1_s, gains.xy_p_1_s, gains.z_p_1_s])
    vel_sp = vel_sp + setpoint.vel_ff_ned_m_s
    # horizontal speed limit keeps the direction; vertical limits are asymmetric (up = -z)
    vxy = np.sqrt(vel_sp[:, 0] ** 2 + vel_sp[:, 1] ** 2)
    vel_sp[:, :2] *= np.minimum(1.0, gains.xy_vel_max_m_s / np.maximum(vxy, 1e-9))[:, None]
    vel_sp[:, 2] = np.clip(vel_sp[:, 2], -gains.z_vel_max_up_m_s, gains.z_vel_max_dn_m_s)

    err_vel = vel_sp - vel_ned_m_s
    kp = np.array([gains.xy_vel_p_1_s, gains.xy_vel_p_1_s, gains.z_vel_p_1_s])
    ki = np.array([gains.xy_vel_i_1_s2, gains.xy_vel_i_1_s2, gains.z_vel_i_1_s2])
    kd = np.array([gains.xy_vel_d, gains.xy_vel_d, gains.z_vel_d])
    lim = np.array([gains.xy_int_limit_m_s2, gains.xy_int_limit_m_s2, gains.z_int_limit_m_s2])
    integral = np.clip(state.integral_m_s2 + err_vel * ki * dt_s, -lim, lim)
    vel_dot = (vel_ned_m_s - state.vel_prev_ned_m_s) / dt_s
    acc_sp = err_vel * kp + integral - vel_dot * kd
    axy = np.sqrt(acc_sp[:, 0] ** 2 + acc_sp[:, 1] ** 2)
    acc_sp[:, :2] *= np.minimum(1.0, gains.xy_acc_max_m_s2 / np.maximum(axy, 1e-9))[:, None]

    # thrust direction: body z along (-ax, -ay, g), tilt-limited
    body_z = np.stack([-acc_sp[:, 0], -acc_sp[:, 1], np.full(len(acc_sp), g)], axis=1)
    body_z /= np.sqrt((body_z * body_z) @ _ONES3)[:, None]
    cos_tilt = body_z[:, 2]
    cos_max = math.cos(gains.tilt_max_rad)
    over = cos_tilt < cos_max
    if over.any():
        horiz = body_z[over, :2]
        horiz /= np.sqrt((horiz * horiz).sum(axis=1))[:, None]
        body_z[over, :2] = horiz * math.sin(gains.tilt_max_rad)
        body_z[over, 2] = cos_max
    hover = np.broadcast_to(np.asarray(hover_throttle, float), (len(acc_sp),))
    thrust_ned_z = acc_sp[:, 2] * (hover / g) - hover  # negative = up
    thrust_norm = np.clip(-thrust_ned_z / body_z[:, 2], gains.thr_min, gains.thr_max)
    quat_sp = body_z_to_quat(body_z, setpoint.yaw_rad)
    return quat_sp, thrust_norm, PositionControlState(integral, vel_ned_m_s.copy())


def position_constants(gains: PositionGains, dt_s: float) -> kernels.PositionConsts:
    """The record ``kernels.position_kernel`` takes for ``gains`` at control step ``dt_s`` [s]."""
    return kernels.PositionConsts(
        pos_p=np.array([gains.xy_p_1_s, gains.xy_p_1_s, gains.z_p_1_s], dtype=float),
        vel_p=np.array([gains.xy_vel_p_1_s, gains.xy_vel_p_1_s, gains.z_vel_p_1_s], dtype=float),
        vel_i_dt=np.array([gains.xy_vel_i_1_s2, gains.xy_vel_i_1_s2, gains.z_vel_i_1_s2], dtype=float) * dt_s,
        vel_d_dt=np.array([gains.xy_vel_d, gains.xy_vel_d, gains.z_vel_d], dtype=float) / dt_s,
        int_lim=np.array([gains.xy_int_limit_m_s2, gains.xy_int_limit_m_s2, gains.z_int_limit_m_s2],
                         dtype=float),
        xy_vel_max=float(gains.xy_vel_max_m_s), z_up=float(gains.z_vel_max_up_m_s),
        z_dn=float(gains.z_vel_max_dn_m_s), xy_acc_max=float(gains.xy_acc_max_m_s2),
        cos_max=math.cos(gains.tilt_max_rad), sin_max=math.sin(gains.tilt_max_rad),
        thr_min=float(gains.thr_min), thr_max=float(gains.thr_max), grav=float(G0_M_S2))


class PositionController:
    """``position_control`` with its gains and step fixed and its constants built once
    (the world's per-tick position loop). ``compiled`` as in ``position_control``."""

    def __init__(self, gains: PositionGains, dt_s: float, compiled: bool | None = None) -> None:
        self.gains = gains
        self.dt_s = dt_s
        self.compiled = use_compiled(compiled)
        self.constants = position_constants(gains, dt_s)
        z3, z1 = np.zeros((1, 3)), np.zeros(1)
        self._kernel = kernels.specialize(
            kernels.position_kernel, z3, z3, z3, z3, z1, z3, z1, z3, z3, self.constants,
            np.zeros((1, 4)), z1, z3) if self.compiled else None

    def run(self, state: PositionControlState, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
            setpoint: PositionSetpoint, hover_throttle: np.ndarray | float,
            ) -> tuple[np.ndarray, np.ndarray, PositionControlState]:
        """(attitude setpoint (N, 4), normalized collective thrust (N,), new state)."""
        if self.compiled:
            return _position_control_kernel(state, pos_ned_m, vel_ned_m_s, setpoint, hover_throttle,
                                            self.constants, self._kernel)
        return position_control(state, pos_ned_m, vel_ned_m_s, setpoint, hover_throttle,
                                self.gains, self.dt_s, compiled=False)


def _position_control_kernel(state, pos, vel, sp, hover, c: kernels.PositionConsts,
                             kernel=kernels.position_kernel):
    n = pos.shape[0]
    quat = np.empty((n, 4))
    thrust = np.empty(n)
    integral = np.empty((n, 3))
    vel = as_c(vel, (n, 3))
    kernel(
        as_c(pos, (n, 3)), vel, as_c(sp.pos_ned_m, (n, 3)), as_c(sp.vel_ff_ned_m_s, (n, 3)),
        as_c(sp.yaw_rad, (n,)), as_c(sp.pos_weight, (n, 3)), as_c(hover, (n,)),
        as_c(state.integral_m_s2, (n, 3)), as_c(state.vel_prev_ned_m_s, (n, 3)), c,
        quat, thrust, integral)
    return quat, thrust, PositionControlState(integral, vel.copy())

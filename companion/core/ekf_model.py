"""The navigation EKF's model, pure: nominal state, IMU mechanization and its Jacobian,
process noise, the error-state algebra. No I/O, no clock, no state; ``companion.core.ekf``
is the filter built on it.

Nominal state: p_ned [m], v_ned [m/s], q body->NED [w, x, y, z] (Hamilton, v_ned = R(q) v_frd,
as MAVLink), gyro and accel biases b_g, b_a (FRD). Error state dx = [dp, dv, dtheta, db_g,
db_a] (15): p = p^ + dp, v = v^ + dv, R = R^ Exp(dtheta) (body-frame rotation vector),
b = b^ + db (``inject``; ``difference`` is its inverse).

Mechanization over dt (NED, z down, gravity +G0 e3; f = specific force):
  w = w_m - b_g,  f = f_m - b_a,  R_mid = R Exp(w dt / 2),  a = R_mid f + G0 e3,
  p+ = p + v dt + a dt^2 / 2,  v+ = v + a dt,  R+ = R Exp(w dt).
HIGHRES_IMU (PX4's and the mock's) carries instantaneous 50 Hz samples, not increments, so
the filter feeds (w_m, f_m) = the mean of the two samples bounding the interval
(trapezoid); rotating f at mid-interval removes its first-order lag in a turn. ``step``
also returns F, the exact first-order Jacobian (tested against central differences).
``process_noise`` maps the IMU noise densities onto dx; ``trapezoid_error_var`` adds the
trapezoid's own error where the samples curve (the autopilot's loops act between samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from filterpy.common import Q_discrete_white_noise

from companion.units import G0_M_S2

N_X = 15
P_, V_, TH_, BG_, BA_ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
GRAVITY_NED_M_S2 = np.array([0.0, 0.0, G0_M_S2])
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


class ImuNoise(Protocol):
    """The IMU noise densities the model needs (``EkfConfig`` has them)."""

    gyro_noise_density_rad_s_rt_hz: float
    gyro_bias_rw_rad_s2_rt_hz: float
    accel_noise_density_m_s2_rt_hz: float
    accel_bias_rw_m_s3_rt_hz: float


@dataclass(frozen=True)
class NominalState:
    """The EKF's nominal state (frames and units as in the module doc)."""

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    q_wxyz: np.ndarray
    gyro_bias_rad_s: np.ndarray
    accel_bias_m_s2: np.ndarray


# ---------------------------------------------------------------- SO(3) helpers (pure)


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x, so that skew(a) @ b = a x b."""
    a, b, c = v.tolist()
    return np.array([[0.0, -c, b], [c, 0.0, -a], [-b, a, 0.0]])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (x) b, [w, x, y, z] (scalar float fast path; se3.py holds the batched math)."""
    aw, ax, ay, az = a.tolist()
    bw, bx, by, bz = b.tolist()
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def quat_exp(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``rotvec`` [rad]."""
    x, y, z = rotvec.tolist()
    th = math.sqrt(x * x + y * y + z * z)
    s = 0.5 - th * th / 48.0 if th < 1e-6 else math.sin(0.5 * th) / th
    return np.array([math.cos(0.5 * th), s * x, s * y, s * z])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] of a unit quaternion, angle in [0, pi]."""
    w, x, y, z = q.tolist() if q[0] >= 0.0 else (-q).tolist()
    n = math.sqrt(x * x + y * y + z * z)
    k = 2.0 / w if n < 1e-9 else 2.0 * math.atan2(n, w) / n
    return np.array([k * x, k * y, k * z])


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """R(q) of a unit quaternion [w, x, y, z] (body -> NED)."""
    w, x, y, z = q.tolist()
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """SO(3) right Jacobian, Exp(phi + d) ~ Exp(phi) Exp(J_r(phi) d):
    J_r = I - B [phi]x + C [phi]x^2 = (1 - C t^2) I - B [phi]x + C phi phi^T,
    B = (1 - cos t)/t^2, C = (t - sin t)/t^3 (series below t = 1e-2, where they cancel)."""
    a, b, c = phi.tolist()
    t2 = a * a + b * b + c * c
    if t2 < 1e-4:
        B, C = 0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    else:
        t = math.sqrt(t2)
        B, C = 2.0 * math.sin(0.5 * t) ** 2 / t2, (t - math.sin(t)) / (t2 * t)
    d = 1.0 - C * t2
    return np.array([[d + C * a * a, B * c + C * a * b, -B * b + C * a * c],
                     [-B * c + C * a * b, d + C * b * b, B * a + C * b * c],
                     [B * b + C * a * c, -B * a + C * b * c, d + C * c * c]])


# ---------------------------------------------------------------- model (pure)


def step(x: NominalState, gyro_frd_rad_s: np.ndarray, accel_frd_m_s2: np.ndarray, dt_s: float,
         jacobian: bool = True) -> tuple[NominalState, np.ndarray | None]:
    """One mechanization step with the IMU input held over ``dt_s`` (module doc), and F
    (15x15: dx after = F dx before, to first order) when ``jacobian``."""
    w = gyro_frd_rad_s - x.gyro_bias_rad_s
    f = accel_frd_m_s2 - x.accel_bias_m_s2
    half = (0.5 * dt_s) * w
    q_half = quat_exp(half)
    q_mid = quat_mul(x.q_wxyz, q_half)
    R_mid = quat_to_dcm(q_mid)
    a = R_mid @ f + GRAVITY_NED_M_S2
    q = quat_mul(q_mid, q_half)
    x_next = NominalState(x.pos_ned_m + dt_s * x.vel_ned_m_s + (0.5 * dt_s * dt_s) * a,
                          x.vel_ned_m_s + dt_s * a, q / math.sqrt(q @ q), x.gyro_bias_rad_s, x.accel_bias_m_s2)
    if not jacobian:
        return x_next, None
    E_half = quat_to_dcm(q_half)
    A = np.empty((3, 9))  # d a / d [dtheta, db_g, db_a]
    A[:, 0:3] = -quat_to_dcm(x.q_wxyz) @ skew(E_half @ f)
    A[:, 3:6] = (0.5 * dt_s) * (R_mid @ skew(f) @ right_jacobian(half))
    A[:, 6:9] = -R_mid
    F = np.eye(N_X)
    F[P_, V_] = dt_s * np.eye(3)
    F[P_, 6:15] = (0.5 * dt_s * dt_s) * A
    F[V_, 6:15] = dt_s * A
    F[TH_, TH_] = (E_half @ E_half).T
    F[TH_, BG_] = -dt_s * right_jacobian(dt_s * w)
    return x_next, F


def process_noise(cfg: ImuNoise, dt_s: float) -> np.ndarray:
    """Q (15x15) of one step: accelerometer white noise (per-sample variance N^2/dt, as the
    mock draws it) on [dp, dv] through filterpy's discrete white-noise block, gyro noise
    N^2 dt on dtheta, and the bias random walks N_b^2 dt."""
    Q = np.zeros((N_X, N_X))
    Q[0:6, 0:6] = Q_discrete_white_noise(2, dt=dt_s, var=cfg.accel_noise_density_m_s2_rt_hz ** 2 / dt_s,
                                         block_size=3, order_by_dim=False)
    Q[TH_, TH_] = np.eye(3) * (cfg.gyro_noise_density_rad_s_rt_hz ** 2 * dt_s)
    Q[BG_, BG_] = np.eye(3) * (cfg.gyro_bias_rw_rad_s2_rt_hz ** 2 * dt_s)
    Q[BA_, BA_] = np.eye(3) * (cfg.accel_bias_rw_m_s3_rt_hz ** 2 * dt_s)
    return Q


def trapezoid_error_var(cfg: ImuNoise, t_s: tuple[float, float, float], gyro: tuple[np.ndarray, ...],
                        accel: tuple[np.ndarray, ...], dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis variance of the trapezoid's truncation error over ``dt_s`` for the gyro and
    the accelerometer: the rule's error term dt^3 u''/12, with u'' the second divided
    difference of three consecutive samples, less the part their white noise explains.
    Instantaneous 50 Hz samples miss what the autopilot's faster loops do between them; in
    a hover this is ~0, in a hard turn it exceeds the sensor noise tenfold (measured on the
    mock's flights: it matches the residual of the integrated IMU against truth)."""
    h0, h1 = t_s[1] - t_s[0], t_s[2] - t_s[1]
    k = 2.0 / (h0 + h1)
    noise_gain = k * k * (1.0 / h1 ** 2 + (1.0 / h1 + 1.0 / h0) ** 2 + 1.0 / h0 ** 2) * 2.0 / (h0 + h1)
    scale = (dt_s ** 3 / 12.0) ** 2
    out = []
    for u, nd in ((gyro, cfg.gyro_noise_density_rad_s_rt_hz), (accel, cfg.accel_noise_density_m_s2_rt_hz)):
        curv = k * ((u[2] - u[1]) / h1 - (u[1] - u[0]) / h0)
        out.append(np.maximum(curv * curv - noise_gain * nd * nd, 0.0) * scale)
    return out[0], out[1]


def inject(x: NominalState, dx: np.ndarray) -> NominalState:
    """x (+) dx."""
    q = quat_mul(x.q_wxyz, quat_exp(dx[TH_]))
    return NominalState(x.pos_ned_m + dx[P_], x.vel_ned_m_s + dx[V_], q / math.sqrt(q @ q),
                        x.gyro_bias_rad_s + dx[BG_], x.accel_bias_m_s2 + dx[BA_])


def difference(a: NominalState, b: NominalState) -> np.ndarray:
    """a (-) b: the dx with b (+) dx = a (attitude: Log(R_b^T R_a), in b's body frame)."""
    return np.concatenate([a.pos_ned_m - b.pos_ned_m, a.vel_ned_m_s - b.vel_ned_m_s,
                           quat_log(quat_mul(b.q_wxyz * _CONJ, a.q_wxyz)),
                           a.gyro_bias_rad_s - b.gyro_bias_rad_s, a.accel_bias_m_s2 - b.accel_bias_m_s2])


def attitude_residual(q_meas: np.ndarray, q_pred: np.ndarray) -> np.ndarray:
    """Log(R_pred^T R_meas): the body-frame rotation from prediction to measurement."""
    return quat_log(quat_mul(q_pred * _CONJ, q_meas))

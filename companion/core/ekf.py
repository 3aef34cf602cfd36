"""Navigation EKF of the companion: error-state (multiplicative) EKF on IMU mechanization.

Nominal state: p_ned [m], v_ned [m/s], q body->NED [w, x, y, z] (Hamilton, v_ned = R(q) v_frd,
as MAVLink), gyro and accel biases b_g, b_a (FRD). Error state dx = [dp, dv, dtheta, db_g,
db_a] (15): p = p^ + dp, v = v^ + dv, R = R^ Exp(dtheta) (body-frame rotation vector),
b = b^ + db; injected into the nominal state and reset to zero after each update.

Mechanization over dt (NED, z down, gravity +G0 e3; f = specific force):
  w = w_m - b_g,  f = f_m - b_a,  R_mid = R Exp(w dt / 2),  a = R_mid f + G0 e3,
  p+ = p + v dt + a dt^2 / 2,  v+ = v + a dt,  R+ = R Exp(w dt).
HIGHRES_IMU (PX4's and the mock's) carries instantaneous 50 Hz samples, not increments, so
(w_m, f_m) is the mean of the two samples bounding the interval (trapezoid); rotating f at
mid-interval removes its first-order lag in a turn. ``step`` also returns F, the exact
first-order Jacobian (tested against central differences); ``process_noise`` maps the IMU
noise densities onto dx.

Measurements, each gated by its Mahalanobis distance against chi2.ppf(gate_probability, 3):
attitude (ATTITUDE_QUATERNION), residual Log(R^T R_m); position and velocity
(LOCAL_POSITION_NED), residuals z - p and z - v, fused one after the other. The covariance
algebra is filterpy's ExtendedKalmanFilter (``predict`` with F and Q, ``update`` with the
error-state residual, Joseph form); the gate reads its Mahalanobis distance and undoes a
rejected update.

Time is the vehicle's (the t_s arguments); the filter time advances with IMU samples only.
A measurement stamped within ``max_measurement_offset_s`` of the filter time, before or
after (a tick's LOCAL_POSITION_NED arrives before its HIGHRES_IMU), is predicted from the
state by one held-IMU ``step`` over the offset and fused at the filter time
(H = H_sel F(offset)): its time is compensated to first order, not ignored; one further
off is rejected. An IMU gap over ``max_predict_dt_s`` restarts the filter, which
initializes again from the next position and attitude. A block gated without break for
``gate_reset_s`` is reset to its measurement (PX4's EKF2 also resets after rejected
fusion; a velocity reset widens the position variance by the drift it implies): the inputs
are the vehicle's own estimates, so a persistent jump (an estimator reset, or the mock's
inelastic touchdown, which its IMU does not show) is followed, not locked out. Non-finite
values, wrong shapes, zero-norm or non-unit quaternions, IMU readings beyond any Pixhawk
IMU's full scale and samples not newer than the last of their stream are rejected and
counted. No update or predict call raises; ``estimate`` raises ``EkfNotInitialized``
before the first position and attitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from companion.units import G0_M_S2, RAD_PER_DEG

N_X = 15
P_, V_, TH_, BG_, BA_ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
GRAVITY_NED_M_S2 = np.array([0.0, 0.0, G0_M_S2])
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


@dataclass(frozen=True)
class EkfConfig:
    """Noise, gates, limits and initial sigmas; defaults = what sitl_mock publishes."""

    # IMU noise densities: sitl_mock/sensors.py SensorNoise = PX4 SITL iris (PX4_NOTES)
    gyro_noise_density_rad_s_rt_hz: float = 1.8665e-4
    gyro_bias_rw_rad_s2_rt_hz: float = 3.8785e-5
    accel_noise_density_m_s2_rt_hz: float = 1.86e-3
    accel_bias_rw_m_s3_rt_hz: float = 0.006
    # published estimates, per axis (the paper's figures as the mock applies them; velocity: SensorNoise)
    attitude_sigma_rad: float = 0.5 * RAD_PER_DEG    # body-frame rotation vector
    position_sigma_m: float = 1.0
    velocity_sigma_m_s: float = 0.1
    # innovation gate (99.9 %: a consistent filter gates 1 sample in 1000)
    gate_probability: float = 0.999
    gate_reset_s: float = 0.5  # 15 gated samples in a row at 30 Hz: ~1e-45 for a consistent filter
    # initial sigmas (biases: PX4 EKF2_GBIAS_INIT 0.1 rad/s, EKF2_ABIAS_INIT 0.2 m/s^2)
    init_vel_sigma_m_s: float = 1.0  # when the first position comes without velocity
    init_gyro_bias_sigma_rad_s: float = 0.1
    init_accel_bias_sigma_m_s2: float = 0.2
    # plausibility and timing
    gyro_range_rad_s: float = 2000.0 * RAD_PER_DEG  # largest full scale of Pixhawk IMUs (ICM-2060x, BMI088)
    accel_range_m_s2: float = 24.0 * G0_M_S2        # BMI088's largest range
    quat_norm_tolerance: float = 0.01               # |norm - 1| allowed (MAVLink sends unit float32 q)
    max_measurement_offset_s: float = 0.1           # 5 IMU periods at 50 Hz
    max_predict_dt_s: float = 1.0                   # longer IMU gap: restart (PX4's COM_OF_LOSS_T default)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"EkfConfig.{f.name} must be finite and > 0, got {v!r}")
        if self.gate_probability >= 1.0:
            raise ValueError(f"EkfConfig.gate_probability must be < 1, got {self.gate_probability}")


@dataclass(frozen=True)
class NominalState:
    """The EKF's nominal state (frames and units as in the module doc)."""

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    q_wxyz: np.ndarray
    gyro_bias_rad_s: np.ndarray
    accel_bias_m_s2: np.ndarray


@dataclass(frozen=True)
class NavEstimate:
    """Filter output at vehicle time ``t_s``; P over [dp, dv, dtheta (body), db_g, db_a]."""

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    R_ned_frd: np.ndarray
    q_wxyz: np.ndarray
    omega_frd_rad_s: np.ndarray   # latest gyro sample minus the estimated bias (0 before any)
    accel_ned_m_s2: np.ndarray    # latest specific force, bias-corrected, in NED, + gravity (kinematic)
    gyro_bias_rad_s: np.ndarray
    accel_bias_m_s2: np.ndarray
    P: np.ndarray
    pos_std_m: np.ndarray
    vel_std_m_s: np.ndarray
    att_std_rad: np.ndarray       # body-frame attitude error sigma per axis


@dataclass(frozen=True)
class EkfCounters:
    """What became of the inputs so far."""

    imu: int = 0                      # IMU samples taken
    attitude_accepted: int = 0        # fused, or used to initialize
    position_accepted: int = 0
    velocity_accepted: int = 0
    attitude_gated: int = 0           # innovation outside the chi-square gate
    position_gated: int = 0
    velocity_gated: int = 0
    rejected_non_finite: int = 0      # NaN / inf / wrong shape, in a value or the time
    rejected_bad_quaternion: int = 0  # zero-norm, or not unit within quat_norm_tolerance
    rejected_time_backwards: int = 0  # not newer than its stream's last sample, or older than the offset allowed
    rejected_implausible: int = 0     # IMU beyond full scale; measurement further ahead than the offset allowed
    time_compensated: int = 0         # fused with its offset from the filter time compensated
    gate_resets: int = 0              # a block reset to its measurement after gate_reset_s of gating
    restarts: int = 0                 # IMU gap > max_predict_dt_s: back to uninitialized


class EkfNotInitialized(RuntimeError):
    """``estimate()`` before the filter has had a position and an attitude."""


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


def process_noise(cfg: EkfConfig, dt_s: float) -> np.ndarray:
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


# ---------------------------------------------------------------- the filter

_BLOCKS = {"attitude": TH_, "position": P_, "velocity": V_}
_FIELD = {"attitude": "q_wxyz", "position": "pos_ned_m", "velocity": "vel_ned_m_s"}


class NavEkf:
    """Stateful shell around the pure model: input checks, timing, gating, filterpy."""

    def __init__(self, config: EkfConfig) -> None:
        c = self._cfg = config
        self._gate_d2 = float(chi2.ppf(c.gate_probability, 3))
        self._H = {k: np.eye(N_X)[b] for k, b in _BLOCKS.items()}
        self._R = {k: sd ** 2 * np.eye(3) for k, sd in (("attitude", c.attitude_sigma_rad),
                   ("position", c.position_sigma_m), ("velocity", c.velocity_sigma_m_s))}
        self._n = {f.name: 0 for f in fields(EkfCounters)}
        self._last_t = {"imu": -math.inf, "attitude": -math.inf, "position": -math.inf}
        self._imu: tuple[float, np.ndarray, np.ndarray] | None = None
        self._Q = (math.nan, np.zeros((N_X, N_X)))
        self._restart()

    def _restart(self) -> None:
        self._kf = ExtendedKalmanFilter(dim_x=N_X, dim_z=3)
        self._kf.x = np.zeros(N_X)
        self._x: NominalState | None = None
        self._t_s = -math.inf
        self._first: dict[str, tuple[float, np.ndarray, np.ndarray | None]] = {}
        self._gated_since: dict[str, float] = {}

    @property
    def initialized(self) -> bool:
        """True once the filter has had a position and an attitude."""
        return self._x is not None

    @property
    def counters(self) -> EkfCounters:
        return EkfCounters(**self._n)

    # ------------------------------------------------------------ inputs
    def predict_imu(self, t_s: float, gyro_frd_rad_s: np.ndarray, accel_frd_m_s2: np.ndarray) -> None:
        """HIGHRES_IMU at vehicle time ``t_s`` (time_usec / 1e6): propagate to it."""
        g, a = _vec(gyro_frd_rad_s, 3), _vec(accel_frd_m_s2, 3)
        if g is None or a is None or not _finite(t_s):
            self._n["rejected_non_finite"] += 1
            return
        c, prev = self._cfg, self._imu
        if np.abs(g).max() > c.gyro_range_rad_s or np.abs(a).max() > c.accel_range_m_s2:
            self._n["rejected_implausible"] += 1
            return
        if not self._newer("imu", t_s):
            return
        self._imu = (t_s, g, a)
        self._n["imu"] += 1
        if self._x is None or t_s <= self._t_s:
            return  # nothing to propagate yet (or initialized from measurements stamped later)
        if t_s - self._t_s > c.max_predict_dt_s:
            self._n["restarts"] += 1
            self._restart()
            return
        if prev is None or t_s - prev[0] > c.max_predict_dt_s:
            self._propagate(t_s, g, a)
            return
        # trapezoid over [filter time, t_s]; the input at the filter time interpolated
        s = min(1.0, max(0.0, (self._t_s - prev[0]) / (t_s - prev[0])))
        self._propagate(t_s, 0.5 * ((1 + s) * g + (1 - s) * prev[1]), 0.5 * ((1 + s) * a + (1 - s) * prev[2]))

    def update_attitude(self, t_s: float, q_wxyz: np.ndarray) -> bool:
        """ATTITUDE_QUATERNION (time_boot_ms / 1e3). False if rejected or gated out."""
        q = _vec(q_wxyz, 4)
        if q is None or not _finite(t_s):
            self._n["rejected_non_finite"] += 1
            return False
        norm = math.sqrt(q @ q)
        if abs(norm - 1.0) > self._cfg.quat_norm_tolerance:
            self._n["rejected_bad_quaternion"] += 1
            return False
        return self._measure("attitude", t_s, q / norm, None)

    def update_position(self, t_s: float, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray | None = None) -> bool:
        """LOCAL_POSITION_NED (time_boot_ms / 1e3): position, then velocity if given, each
        gated on its own. True only if every part given was fused."""
        p = _vec(pos_ned_m, 3)
        v = None if vel_ned_m_s is None else _vec(vel_ned_m_s, 3)
        if p is None or (vel_ned_m_s is not None and v is None) or not _finite(t_s):
            self._n["rejected_non_finite"] += 1
            return False
        return self._measure("position", t_s, p, v)

    # ------------------------------------------------------------ output
    def estimate(self) -> NavEstimate:
        """The estimate at the filter time; raises EkfNotInitialized before the first
        position and attitude."""
        x = self._x
        if x is None:
            raise EkfNotInitialized("no position and attitude yet")
        R = quat_to_dcm(x.q_wxyz)
        omega, acc = np.zeros(3), np.zeros(3)
        if self._imu is not None:
            omega = self._imu[1] - x.gyro_bias_rad_s
            acc = R @ (self._imu[2] - x.accel_bias_m_s2) + GRAVITY_NED_M_S2
        P = self._kf.P.copy()
        sd = np.sqrt(np.diag(P))
        q = x.q_wxyz if x.q_wxyz[0] >= 0.0 else -x.q_wxyz
        return NavEstimate(self._t_s, x.pos_ned_m.copy(), x.vel_ned_m_s.copy(), R, q.copy(), omega, acc,
                           x.gyro_bias_rad_s.copy(), x.accel_bias_m_s2.copy(), P, sd[P_], sd[V_], sd[TH_])

    # ------------------------------------------------------------ internals
    def _newer(self, stream: str, t_s: float) -> bool:
        if t_s <= self._last_t[stream]:
            self._n["rejected_time_backwards"] += 1
            return False
        self._last_t[stream] = t_s
        return True

    def _measure(self, kind: str, t_s: float, z: np.ndarray, vel: np.ndarray | None) -> bool:
        if self._x is None:
            if not self._newer(kind, t_s):
                return False
            self._first[kind] = (t_s, z, vel)
            self._n[f"{kind}_accepted"] += 1
            self._n["velocity_accepted"] += int(vel is not None)
            self._try_init()
            return True
        offset = t_s - self._t_s
        limit = self._cfg.max_measurement_offset_s
        if offset < -limit or offset > limit:
            self._n["rejected_time_backwards" if offset < 0 else "rejected_implausible"] += 1
            return False
        if not self._newer(kind, t_s):
            return False
        self._n["time_compensated"] += int(offset != 0.0)
        ok = self._fuse(kind, t_s, z, offset)
        return self._fuse("velocity", t_s, vel, offset) and ok if vel is not None else ok

    def _try_init(self) -> None:
        if "position" not in self._first or "attitude" not in self._first:
            return
        c = self._cfg
        (tp, p, v), (ta, q, _) = self._first["position"], self._first["attitude"]
        if abs(tp - ta) > c.max_measurement_offset_s:
            return  # not one instant: wait for the other stream's next sample
        self._x = NominalState(p, np.zeros(3) if v is None else v, q, np.zeros(3), np.zeros(3))
        sig = np.repeat([c.position_sigma_m, c.init_vel_sigma_m_s if v is None else c.velocity_sigma_m_s,
                         c.attitude_sigma_rad, c.init_gyro_bias_sigma_rad_s, c.init_accel_bias_sigma_m_s2], 3)
        self._kf.P = np.diag(sig ** 2)
        self._t_s = max(tp, ta)

    def _held_input(self) -> tuple[np.ndarray, np.ndarray]:
        """The latest IMU sample; before any, zero rate and zero kinematic acceleration."""
        x = self._x
        assert x is not None
        if self._imu is not None:
            return self._imu[1], self._imu[2]
        return x.gyro_bias_rad_s, quat_to_dcm(x.q_wxyz).T @ -GRAVITY_NED_M_S2 + x.accel_bias_m_s2

    def _propagate(self, t_s: float, gyro: np.ndarray, accel: np.ndarray) -> None:
        x, dt, kf = self._x, t_s - self._t_s, self._kf
        assert x is not None
        self._x, kf.F = step(x, gyro, accel, dt)
        if self._Q[0] != dt:
            self._Q = (dt, process_noise(self._cfg, dt))
        kf.Q = self._Q[1]
        kf.predict()
        kf.P = 0.5 * (kf.P + kf.P.T)
        self._t_s = t_s

    def _fuse(self, kind: str, t_s: float, z: np.ndarray, offset: float) -> bool:
        x, kf = self._x, self._kf
        assert x is not None
        H = self._H[kind]
        x_at = x
        if offset != 0.0:  # the measurement predicted at its own time from the state at ours
            x_at, F_off = step(x, *self._held_input(), offset)
            H = H @ F_off
        hx = getattr(x_at, _FIELD[kind])
        P0 = kf.P.copy()
        kf.update(z, lambda _dx: H, lambda _dx: hx, R=self._R[kind],
                  residual=_attitude_residual if kind == "attitude" else np.subtract)
        dx, kf.x = kf.x, np.zeros(N_X)
        if not (kf.mahalanobis ** 2 <= self._gate_d2 and np.isfinite(dx).all() and np.isfinite(kf.P).all()):
            kf.P = P0
            self._n[f"{kind}_gated"] += 1
            gated_s = t_s - self._gated_since.setdefault(kind, t_s)
            if gated_s < self._cfg.gate_reset_s:
                return False
            self._reset_block(kind, z, gated_s)
            return True
        self._gated_since.pop(kind, None)
        self._x = inject(x, dx)
        G = np.eye(N_X)  # covariance reset for the injected attitude error: I - [dtheta / 2]x
        G[TH_, TH_] -= 0.5 * skew(dx[TH_])
        P = G @ kf.P @ G.T
        kf.P = 0.5 * (P + P.T)
        self._n[f"{kind}_accepted"] += 1
        return True

    def _reset_block(self, kind: str, z: np.ndarray, gated_s: float) -> None:
        """Nominal block := measurement (at the filter time), its covariance := R, uncorrelated.
        A velocity reset also widens the position variance by the drift the rejected
        velocities imply over the gated time, (dv gated_s)^2 per axis."""
        x, P, blk = self._x, self._kf.P, _BLOCKS[kind]
        assert x is not None
        P[blk, :] = 0.0
        P[:, blk] = 0.0
        P[blk, blk] = self._R[kind]
        if kind == "velocity":
            P[P_, P_] += np.diag(((z - x.vel_ned_m_s) * gated_s) ** 2)
        self._x = NominalState(**{**{f.name: getattr(x, f.name) for f in fields(NominalState)},
                                  _FIELD[kind]: z.copy()})
        self._gated_since.pop(kind, None)
        self._n["gate_resets"] += 1


def _attitude_residual(q_meas: np.ndarray, q_pred: np.ndarray) -> np.ndarray:
    """Log(R_pred^T R_meas): the body-frame rotation from prediction to measurement."""
    return quat_log(quat_mul(q_pred * _CONJ, q_meas))


def _finite(t: object) -> bool:
    return isinstance(t, (int, float, np.floating, np.integer)) and math.isfinite(t)


def _vec(v: object, n: int) -> np.ndarray | None:
    """A finite float (n,) copy of ``v``, else None."""
    try:
        a = np.array(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (n,) and np.isfinite(a).all() else None

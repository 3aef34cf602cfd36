"""Navigation EKF of the companion (15 error states: position, velocity, body attitude,
gyro and accel biases) on the pure model of ``companion.core.ekf_model``: error-state
(multiplicative) EKF, IMU-driven, fusing the vehicle's attitude, position and velocity.

Measurements, each gated by its Mahalanobis distance against chi2.ppf(gate_probability, 3):
attitude (ATTITUDE_QUATERNION), residual Log(R^T R_m); position and velocity
(LOCAL_POSITION_NED), residuals z - p and z - v, fused one after the other. The covariance
algebra is filterpy's ExtendedKalmanFilter (``predict`` with F and Q, ``update`` with the
error-state residual, Joseph form); the gate reads its Mahalanobis distance and undoes a
rejected update. After each update dx is injected into the nominal state and reset to zero.

Time is the vehicle's (the t_s arguments); the filter time advances with IMU samples only.
A measurement stamped within ``max_measurement_offset_s`` of the filter time, before or
after (a tick's LOCAL_POSITION_NED arrives before its HIGHRES_IMU), is predicted from the
state by one held-IMU ``step`` over the offset and fused at the filter time
(H = H_sel F(offset)): its time is compensated to first order, not ignored; one further
off is rejected. An IMU gap over ``max_predict_dt_s`` restarts the filter, which
initializes again from the next position and attitude of one instant. A block gated
without break for ``gate_reset_s`` is reset to its measurement (PX4's EKF2 also resets
after rejected fusion; a velocity reset widens the position variance by the drift it
implies): the inputs are the vehicle's own estimates, so a persistent jump (an estimator
reset, or the mock's inelastic touchdown, which its IMU does not show) is followed, not
locked out. Non-finite values, wrong shapes, zero-norm or non-unit quaternions, IMU
readings beyond any Pixhawk IMU's full scale, velocities beyond ``max_speed_m_s``, positions
further than ``max_position_jump_m`` from the estimate (a jump no airframe makes: rejected,
never gated, so it cannot trigger a gate reset) and samples not newer than the last of their
stream are rejected and counted. No update or predict call raises; ``estimate`` raises
``EkfNotInitialized`` before the first position and attitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from companion.core.ekf_model import (
    GRAVITY_NED_M_S2, N_X, P_, TH_, V_, NominalState, attitude_residual, inject, process_noise,
    quat_to_dcm, skew, step, trapezoid_error_var,
)
from companion.units import G0_M_S2, RAD_PER_DEG


@dataclass(frozen=True)
class EkfConfig:
    """Noise, gates, limits and initial sigmas; defaults = what sitl_mock publishes."""

    # IMU noise densities: sitl_mock/plant/sensors.py SensorNoise = PX4 SITL iris (PX4_NOTES)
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
    max_predict_dt_s: float = 1.0                   # longer IMU gap: restart (PX4 calls a 1 s silence a lost link)
    max_speed_m_s: float = 100.0                    # |velocity| beyond: no airframe (racing quads reach ~50 m/s)
    max_position_jump_m: float = 50.0               # |position - estimate| beyond: no estimator reset, not gated

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"EkfConfig.{f.name} must be finite and > 0, got {v!r}")
        if self.gate_probability >= 1.0:
            raise ValueError(f"EkfConfig.gate_probability must be < 1, got {self.gate_probability}")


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

    @property
    def rejected_total(self) -> int:
        """Inputs not used: rejected by a check or gated out."""
        return sum(v for k, v in self.__dict__.items() if k.startswith("rejected_") or k.endswith("_gated"))


class EkfNotInitialized(RuntimeError):
    """``estimate()`` before the filter has had a position and an attitude."""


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
        self._hist: tuple[float, np.ndarray, np.ndarray] | None = None  # the IMU sample before _imu
        self._Q = (-1.0, np.zeros((N_X, N_X)))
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
        c, prev, before = self._cfg, self._imu, self._hist
        if np.abs(g).max() > c.gyro_range_rad_s or np.abs(a).max() > c.accel_range_m_s2:
            self._n["rejected_implausible"] += 1
            return
        if not self._newer("imu", t_s):
            return
        self._hist, self._imu = prev, (t_s, g, a)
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
        h = before if before is not None and 0.0 < prev[0] - before[0] <= c.max_measurement_offset_s else None
        extra = None if h is None else trapezoid_error_var(
            c, (h[0], prev[0], t_s), (h[1], prev[1], g), (h[2], prev[2], a), t_s - self._t_s)
        self._propagate(t_s, 0.5 * ((1 + s) * g + (1 - s) * prev[1]), 0.5 * ((1 + s) * a + (1 - s) * prev[2]), extra)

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
        c, x = self._cfg, self._x
        if (v is not None and math.sqrt(v @ v) > c.max_speed_m_s) or (
                x is not None and float(np.linalg.norm(p - x.pos_ned_m)) > c.max_position_jump_m):
            self._n["rejected_implausible"] += 1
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

    def _propagate(self, t_s: float, gyro: np.ndarray, accel: np.ndarray,
                   extra: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        x, dt, kf = self._x, t_s - self._t_s, self._kf
        assert x is not None
        self._x, kf.F = step(x, gyro, accel, dt)
        if abs(self._Q[0] - dt) > 1e-9:  # Q for this dt (a ns apart: the same step, round-off in t_s)
            self._Q = (dt, process_noise(self._cfg, dt))
        kf.Q = self._Q[1]
        if extra is not None:  # the trapezoid's error: on dtheta (body), on dv (NED) and dp = dv dt / 2
            R = quat_to_dcm(x.q_wxyz)
            Qv = (R * extra[1]) @ R.T
            kf.Q = kf.Q.copy()
            kf.Q[TH_, TH_] += np.diag(extra[0])
            kf.Q[V_, V_] += Qv
            kf.Q[P_, V_] += 0.5 * dt * Qv
            kf.Q[V_, P_] += 0.5 * dt * Qv
            kf.Q[P_, P_] += 0.25 * dt * dt * Qv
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
                  residual=attitude_residual if kind == "attitude" else np.subtract)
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


def _finite(t: object) -> bool:
    return isinstance(t, (int, float, np.floating, np.integer)) and math.isfinite(t)


def _vec(v: object, n: int) -> np.ndarray | None:
    """A finite float (n,) copy of ``v``, else None."""
    try:
        a = np.array(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (n,) and np.isfinite(a).all() else None

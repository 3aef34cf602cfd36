"""Translational state estimator: IMU-driven Kalman filter on NED position, velocity and
accelerometer bias.

State x = [p_ned (m), v_ned (m/s), b_frd (m/s²)]. Prediction uses the IMU specific force
(HIGHRES_IMU xacc.., FRD) with the attitude as known inputs: a_ned = R (f_frd − b_frd) + g e3,
which is linear in the state for a given R, so a linear Kalman filter is exact here. The
process noise is the accelerometer's white noise acting as a random acceleration
(filterpy's Q_discrete_white_noise, block per axis) and a random walk of the bias. Updates
fuse the vehicle's published position and velocity (LOCAL_POSITION_NED) with their stated
noise. Without the bias state an accelerometer bias b shows up as a steady position
error of about b·(1 s²) with these noise figures (0.07 m at b = 0.07 m/s², which the
IMU's own bias random walk reaches within a minute).

Built on filterpy's KalmanFilter (predict/update) so the linear algebra is a library's;
the companion's full EKF with attitude and biases comes later, behind the same
``predict``/``update_*`` calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from companion.units import G0_M_S2


@dataclass(frozen=True)
class EstimatorConfig:
    """Noise figures; defaults from PX4 EKF2 tuning and the paper's sensor noise."""

    accel_noise_m_s2: float = 0.35
    """Random-acceleration σ driving the model (PX4 EKF2_ACC_NOISE default)."""
    pos_noise_m: float = 1.0
    """σ of published position per axis (the paper's 1 m)."""
    vel_noise_m_s: float = 0.3
    """σ of published velocity per axis (PX4 EKF2_GPS_V_NOISE default)."""
    accel_bias_noise_m_s3: float = 3.0e-3
    """Bias random-walk density (PX4 EKF2_ACC_B_NOISE default)."""
    initial_pos_sigma_m: float = 2.0
    initial_vel_sigma_m_s: float = 1.0
    initial_accel_bias_sigma_m_s2: float = 0.2


@dataclass(frozen=True)
class TranslationEstimate:
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    accel_bias_frd_m_s2: np.ndarray
    cov: np.ndarray
    """9×9 covariance of [p, v, b]."""


class TranslationEstimator:
    """Thin stateful wrapper over filterpy's KalmanFilter for [p, v, b] (NED, NED, FRD)."""

    def __init__(self, config: EstimatorConfig) -> None:
        self._cfg = config
        self._kf = KalmanFilter(dim_x=9, dim_z=3, dim_u=3)
        self._initialized = False
        self._t_s: float | None = None

    @property
    def initialized(self) -> bool:
        return self._initialized

    def _init(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray | None, t_s: float) -> None:
        kf = self._kf
        kf.x = np.concatenate([pos_ned_m, vel_ned_m_s if vel_ned_m_s is not None else np.zeros(3), np.zeros(3)])
        c = self._cfg
        kf.P = np.diag(
            [c.initial_pos_sigma_m**2] * 3 + [c.initial_vel_sigma_m_s**2] * 3
            + [c.initial_accel_bias_sigma_m_s2**2] * 3
        )
        self._initialized = True
        self._t_s = t_s

    def predict(self, t_s: float, accel_frd_m_s2: np.ndarray, R_ned_frd: np.ndarray) -> None:
        """Propagate to vehicle time ``t_s`` with the IMU specific force and attitude."""
        if not self._initialized or self._t_s is None:
            return
        dt = t_s - self._t_s
        if dt <= 0.0:
            return
        R = np.asarray(R_ned_frd, float)
        acc_ned = R @ np.asarray(accel_frd_m_s2, float) + np.array([0.0, 0.0, G0_M_S2])
        kf = self._kf
        F = np.eye(9)
        F[0:3, 3:6] = np.eye(3) * dt
        F[0:3, 6:9] = -0.5 * dt * dt * R
        F[3:6, 6:9] = -dt * R
        B = np.vstack([np.eye(3) * 0.5 * dt * dt, np.eye(3) * dt, np.zeros((3, 3))])
        q1 = Q_discrete_white_noise(dim=2, dt=dt, var=self._cfg.accel_noise_m_s2**2)
        Q = np.zeros((9, 9))
        for axis in range(3):
            idx = [axis, axis + 3]
            Q[np.ix_(idx, idx)] = q1
        Q[6:9, 6:9] = np.eye(3) * self._cfg.accel_bias_noise_m_s3**2 * dt
        kf.predict(u=acc_ned, B=B, F=F, Q=Q)
        self._t_s = t_s

    def update_position_velocity(
        self, t_s: float, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray | None
    ) -> None:
        """Fuse a published position (and velocity, if given) measured at ``t_s``."""
        pos = np.asarray(pos_ned_m, float)
        vel = None if vel_ned_m_s is None else np.asarray(vel_ned_m_s, float)
        if not self._initialized:
            self._init(pos, vel, t_s)
            return
        kf = self._kf
        if vel is None:
            H = np.hstack([np.eye(3), np.zeros((3, 6))])
            kf.update(pos, R=np.eye(3) * self._cfg.pos_noise_m**2, H=H)
        else:
            H = np.hstack([np.eye(6), np.zeros((6, 3))])
            R = np.diag([self._cfg.pos_noise_m**2] * 3 + [self._cfg.vel_noise_m_s**2] * 3)
            kf.update(np.concatenate([pos, vel]), R=R, H=H)

    def estimate(self) -> TranslationEstimate:
        if not self._initialized:
            raise RuntimeError("estimator has no measurement yet")
        x = self._kf.x
        return TranslationEstimate(
            pos_ned_m=x[0:3].copy(), vel_ned_m_s=x[3:6].copy(), accel_bias_frd_m_s2=x[6:9].copy(),
            cov=self._kf.P.copy(),
        )

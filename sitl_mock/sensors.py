"""Sensor models of the mock vehicle, seeded and vectorized over N vehicles.

What the vehicle publishes is truth plus noise (``SensorNoise.enabled = False`` returns
exact truth and draws no random numbers):

- IMU (HIGHRES_IMU): gyro = omega + b_g + n_g, accel = specific force + b_a + n_a, FRD.
  White noise per sample sigma = N_d / sqrt(dt) for a sample averaging the interval dt
  (N_d the noise density); bias random walk b += N_b sqrt(dt) n per sample (N_b the
  random-walk density). PX4 SITL iris figures (PX4_NOTES): gyro N_d 1.8665e-4
  rad/s/sqrt(Hz), N_b 3.8785e-5 rad/s^2/sqrt(Hz); accel N_d 1.86e-3 m/s^2/sqrt(Hz),
  N_b 0.006 m/s^3/sqrt(Hz). Biases start at zero unless turn-on sigmas are given.
- Attitude (ATTITUDE_QUATERNION): q (x) exp(delta) with delta ~ N(0, sigma^2 I_3) a body-frame
  rotation vector, sigma = 0.5 deg (the paper); its rates are omega + gyro white noise
  (the estimator's rates are bias-corrected).
- Position / velocity (LOCAL_POSITION_NED): truth + N(0, sigma^2) per axis, 1.0 m and
  0.1 m/s (the paper's figures, applied to what PX4 publishes after its estimator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.units import RAD_PER_DEG
from sitl_mock.physics import quat_exp, quat_mul


@dataclass(frozen=True)
class SensorNoise:
    """Noise figures; every field in SI with its source."""

    enabled: bool = True
    gyro_noise_density_rad_s_rt_hz: float = 1.8665e-4   # PX4 SITL iris (PX4_NOTES)
    gyro_bias_rw_rad_s2_rt_hz: float = 3.8785e-5        # PX4 SITL iris (PX4_NOTES)
    accel_noise_density_m_s2_rt_hz: float = 1.86e-3     # PX4 SITL iris (PX4_NOTES)
    accel_bias_rw_m_s3_rt_hz: float = 0.006             # PX4 SITL iris (PX4_NOTES)
    gyro_turn_on_bias_sigma_rad_s: float = 0.0          # assumed 0 (calibrated at boot)
    accel_turn_on_bias_sigma_m_s2: float = 0.0          # assumed 0 (calibrated at boot)
    attitude_sigma_rad: float = 0.5 * RAD_PER_DEG       # paper: 0.5 deg
    position_sigma_m: float = 1.0                       # paper: 1.0 m per axis
    velocity_sigma_m_s: float = 0.1                     # brief: 0.1 m/s per axis


@dataclass(frozen=True)
class ImuBias:
    """IMU biases of N vehicles: gyro (N, 3) [rad/s], accel (N, 3) [m/s^2]."""

    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray


@dataclass(frozen=True)
class ImuSample:
    """One IMU sample of N vehicles (FRD): gyro (N, 3) [rad/s], accel (N, 3) [m/s^2]."""

    gyro_frd_rad_s: np.ndarray
    accel_frd_m_s2: np.ndarray


def initial_bias(n: int, noise: SensorNoise, rng: np.random.Generator) -> ImuBias:
    """Turn-on biases (zero unless the turn-on sigmas are set, or noise is off)."""
    if not noise.enabled or (noise.gyro_turn_on_bias_sigma_rad_s == 0.0
                             and noise.accel_turn_on_bias_sigma_m_s2 == 0.0):
        return ImuBias(np.zeros((n, 3)), np.zeros((n, 3)))
    return ImuBias(rng.normal(0.0, noise.gyro_turn_on_bias_sigma_rad_s, (n, 3)),
                   rng.normal(0.0, noise.accel_turn_on_bias_sigma_m_s2, (n, 3)))


def imu_sample(
    bias: ImuBias,
    omega_frd_rad_s: np.ndarray,
    specific_force_frd_m_s2: np.ndarray,
    dt_s: float,
    noise: SensorNoise,
    rng: np.random.Generator,
) -> tuple[ImuSample, ImuBias]:
    """(sample, new bias) for one sample averaging the interval ``dt_s``."""
    if not noise.enabled:
        return ImuSample(omega_frd_rad_s.copy(), specific_force_frd_m_s2.copy()), bias
    n = omega_frd_rad_s.shape[0]
    draw = rng.standard_normal((4, n, 3))
    root_dt = math.sqrt(dt_s)
    gyro_b = bias.gyro_rad_s + draw[0] * (noise.gyro_bias_rw_rad_s2_rt_hz * root_dt)
    accel_b = bias.accel_m_s2 + draw[1] * (noise.accel_bias_rw_m_s3_rt_hz * root_dt)
    gyro = omega_frd_rad_s + gyro_b + draw[2] * (noise.gyro_noise_density_rad_s_rt_hz / root_dt)
    accel = specific_force_frd_m_s2 + accel_b + draw[3] * (noise.accel_noise_density_m_s2_rt_hz / root_dt)
    return ImuSample(gyro, accel), ImuBias(gyro_b, accel_b)


def noisy_attitude(quat_wxyz: np.ndarray, noise: SensorNoise, rng: np.random.Generator) -> np.ndarray:
    """(N, 4) q (x) exp(delta), delta ~ N(0, sigma^2 I) body rotation vector; w >= 0."""
    if not noise.enabled:
        return quat_wxyz.copy()
    delta = rng.normal(0.0, noise.attitude_sigma_rad, (quat_wxyz.shape[0], 3))
    q = quat_mul(quat_wxyz, quat_exp(delta))
    return q * np.where(q[:, :1] < 0.0, -1.0, 1.0)


def noisy_rates(omega_frd_rad_s: np.ndarray, dt_s: float, noise: SensorNoise,
                rng: np.random.Generator) -> np.ndarray:
    """(N, 3) published body rates: truth + gyro white noise for an interval dt_s."""
    if not noise.enabled:
        return omega_frd_rad_s.copy()
    sigma = noise.gyro_noise_density_rad_s_rt_hz / math.sqrt(dt_s)
    return omega_frd_rad_s + rng.normal(0.0, sigma, omega_frd_rad_s.shape)


def noisy_position(pos_ned_m: np.ndarray, noise: SensorNoise, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) published position: truth + N(0, position_sigma^2) per axis."""
    if not noise.enabled:
        return pos_ned_m.copy()
    return pos_ned_m + rng.normal(0.0, noise.position_sigma_m, pos_ned_m.shape)


def noisy_velocity(vel_ned_m_s: np.ndarray, noise: SensorNoise, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) published velocity: truth + N(0, velocity_sigma^2) per axis."""
    if not noise.enabled:
        return vel_ned_m_s.copy()
    return vel_ned_m_s + rng.normal(0.0, noise.velocity_sigma_m_s, vel_ned_m_s.shape)


class SensorSuite:
    """Thin stateful wrapper: holds the IMU biases and the Generator for N vehicles."""

    def __init__(self, n: int, noise: SensorNoise, rng: np.random.Generator) -> None:
        self.noise = noise
        self._rng = rng
        self.bias = initial_bias(n, noise, rng)

    def imu(self, omega_frd_rad_s: np.ndarray, specific_force_frd_m_s2: np.ndarray, dt_s: float) -> ImuSample:
        """IMU sample for an interval dt_s (advances the bias random walk)."""
        sample, self.bias = imu_sample(self.bias, omega_frd_rad_s, specific_force_frd_m_s2, dt_s,
                                       self.noise, self._rng)
        return sample

    def attitude(self, quat_wxyz: np.ndarray) -> np.ndarray:
        """Published attitude quaternions (N, 4)."""
        return noisy_attitude(quat_wxyz, self.noise, self._rng)

    def rates(self, omega_frd_rad_s: np.ndarray, dt_s: float) -> np.ndarray:
        """Published body rates (N, 3)."""
        return noisy_rates(omega_frd_rad_s, dt_s, self.noise, self._rng)

    def position(self, pos_ned_m: np.ndarray) -> np.ndarray:
        """Published position (N, 3)."""
        return noisy_position(pos_ned_m, self.noise, self._rng)

    def velocity(self, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """Published velocity (N, 3)."""
        return noisy_velocity(vel_ned_m_s, self.noise, self._rng)

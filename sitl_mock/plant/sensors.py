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
  ``position_model = "gauss_markov"`` (sitl-mock --position-noise, mission
  ``sensors.position_noise``) replaces the white position error by a smooth, correlated
  one, as an estimator that follows GPS gives: a first-order Gauss-Markov process per
  axis, e_k+1 = phi e_k + sqrt(1 - phi^2) sigma w_k with phi = exp(-dt / tau), started
  from its stationary law N(0, sigma^2). Same sigma (the paper's 1.0 m), so only the
  spectrum changes; tau = 60 s is the correlation time of PX4 SITL's simulated GPS error
  (PX4-SITL_gazebo-classic gazebo_gps_plugin.h ``gps_corellation_time_``), which PX4's
  EKF2 fuses and follows. The default stays the paper's white noise.
- ESTIMATOR_STATUS: test ratios of the published error as EKF2 forms them, innovation^2 /
  (gate^2 innovation variance), with the innovation variance sigma^2 and EKF2's default
  gates (EKF2_GPS_P_GATE, EKF2_GPS_V_GATE 5 sigma); accuracies sqrt(P_nn + P_ee) and
  sqrt(P_dd) of that sigma (EKF2 get_ekf_lpos_accuracy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.units import RAD_PER_DEG
from sitl_mock.base.clock import TICK_US
from sitl_mock.base import kernels
from sitl_mock.base.jit import use_compiled
from sitl_mock.plant.physics import quat_exp, quat_mul, quat_to_dcm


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
    position_model: str = "white"                       # paper: white; or "gauss_markov"
    position_tau_s: float = 60.0                        # PX4 SITL GPS correlation time (module doc)

    def __post_init__(self) -> None:
        if self.position_model not in POSITION_MODELS:
            raise ValueError(f"position noise model {self.position_model!r}: expected one of "
                             f"{', '.join(POSITION_MODELS)}")
        if not (math.isfinite(self.position_tau_s) and self.position_tau_s > 0.0):
            raise ValueError(f"position noise correlation time {self.position_tau_s!r}: expected seconds > 0")


POSITION_MODELS = ("white", "gauss_markov")
"""Published position error: the paper's white noise, or an estimator-like first-order
Gauss-Markov error (module docstring)."""

GPS_POS_GATE_SIGMA = 5.0
"""EKF2_GPS_P_GATE default: GPS position innovation gate [sigma] (PX4 ekf2 params)."""
GPS_VEL_GATE_SIGMA = 5.0
"""EKF2_GPS_V_GATE default: GPS velocity innovation gate [sigma] (PX4 ekf2 params)."""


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


def gauss_markov_step(err: np.ndarray, dt_s: float, sigma: float, tau_s: float,
                      rng: np.random.Generator) -> np.ndarray:
    """One exact step of a first-order Gauss-Markov process of stationary std ``sigma`` and
    correlation time ``tau_s``: phi e + sqrt(1 - phi^2) sigma w, phi = exp(-dt/tau)."""
    phi = math.exp(-dt_s / tau_s)
    return phi * err + math.sqrt(1.0 - phi * phi) * sigma * rng.standard_normal(err.shape)


def estimator_health(pos_err_ned_m: np.ndarray, vel_err_ned_m_s: np.ndarray,
                     noise: SensorNoise) -> np.ndarray:
    """(N, 5) ESTIMATOR_STATUS figures of the published error: velocity, horizontal and
    vertical position test ratios, horizontal and vertical accuracy [m] (module docstring)."""
    n = pos_err_ned_m.shape[0]
    out = np.zeros((n, 5))
    if not noise.enabled:
        return out
    sp, sv = noise.position_sigma_m, noise.velocity_sigma_m_s
    pos_r = pos_err_ned_m ** 2 / (GPS_POS_GATE_SIGMA ** 2 * sp ** 2)
    out[:, 0] = (vel_err_ned_m_s ** 2).max(axis=1) / (GPS_VEL_GATE_SIGMA ** 2 * sv ** 2)
    out[:, 1] = pos_r[:, :2].max(axis=1)
    out[:, 2] = pos_r[:, 2]
    out[:, 3] = math.sqrt(2.0) * sp
    out[:, 4] = sp
    return out


@dataclass(frozen=True)
class Published:
    """What N vehicles publish at one tick: position, velocity (NED), attitude q, rates and
    IMU (FRD), the velocity in the published body frame, the ESTIMATOR_STATUS figures (N, 5)."""

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    quat_wxyz: np.ndarray
    rates_frd_rad_s: np.ndarray
    gyro_frd_rad_s: np.ndarray
    accel_frd_m_s2: np.ndarray
    vel_frd_m_s: np.ndarray
    estimator: np.ndarray


class SensorSuite:
    """Thin stateful wrapper: holds the IMU biases and the Generator for N vehicles."""

    def __init__(self, n: int, noise: SensorNoise, rng: np.random.Generator) -> None:
        self.noise = noise
        self._rng = rng
        self.bias = initial_bias(n, noise, rng)
        self._gm = noise.enabled and noise.position_model == "gauss_markov"
        self.position_error_ned_m = (rng.normal(0.0, noise.position_sigma_m, (n, 3)) if self._gm
                                     else np.zeros((n, 3)))
        """Gauss-Markov position error (N, 3) [m], started from its stationary law (zero and
        unused with white noise, which draws no numbers here)."""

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

    def position(self, pos_ned_m: np.ndarray, dt_s: float = TICK_US / 1e6) -> np.ndarray:
        """Published position (N, 3) for a sample ``dt_s`` after the previous one (one
        control tick by default)."""
        if not self._gm:
            return noisy_position(pos_ned_m, self.noise, self._rng)
        nz = self.noise
        self.position_error_ned_m = gauss_markov_step(self.position_error_ned_m, dt_s, nz.position_sigma_m,
                                                      nz.position_tau_s, self._rng)
        return pos_ned_m + self.position_error_ned_m

    def velocity(self, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """Published velocity (N, 3)."""
        return noisy_velocity(vel_ned_m_s, self.noise, self._rng)

    def publish(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray, quat_wxyz: np.ndarray,
                omega_frd_rad_s: np.ndarray, specific_force_frd_m_s2: np.ndarray, dt_s: float, *,
                compiled: bool | None = None) -> Published:
        """Everything a tick publishes from the true state, drawing in the order
        :meth:`imu`, :meth:`position`, :meth:`velocity`, :meth:`attitude`, :meth:`rates`
        (the same draws either way). ``compiled``: with white noise, one draw of every
        normal and ``kernels.sensor_kernel``; else those methods in numpy (None: the
        default; the Gauss-Markov model and noise off always take numpy)."""
        nz = self.noise
        if nz.enabled and not self._gm and use_compiled(compiled):
            n = pos_ned_m.shape[0]
            root_dt = math.sqrt(dt_s)
            c = np.array([
                nz.gyro_bias_rw_rad_s2_rt_hz * root_dt, nz.accel_bias_rw_m_s3_rt_hz * root_dt,
                nz.gyro_noise_density_rad_s_rt_hz / root_dt, nz.accel_noise_density_m_s2_rt_hz / root_dt,
                nz.position_sigma_m, nz.velocity_sigma_m_s, nz.attitude_sigma_rad,
                nz.gyro_noise_density_rad_s_rt_hz / root_dt,
                1.0 / (GPS_VEL_GATE_SIGMA ** 2 * nz.velocity_sigma_m_s ** 2),
                1.0 / (GPS_POS_GATE_SIGMA ** 2 * nz.position_sigma_m ** 2),
                math.sqrt(2.0) * nz.position_sigma_m, nz.position_sigma_m])
            z = self._rng.standard_normal((8, n, 3))
            gyro_b, accel_b = self.bias.gyro_rad_s.copy(), self.bias.accel_m_s2.copy()
            out = [np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 3)),
                   np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 5))]
            kernels.sensor_kernel(z, pos_ned_m, vel_ned_m_s, quat_wxyz, omega_frd_rad_s,
                                  np.ascontiguousarray(specific_force_frd_m_s2), gyro_b, accel_b, c, *out)
            self.bias = ImuBias(gyro_b, accel_b)
            return Published(*out)
        imu = self.imu(omega_frd_rad_s, specific_force_frd_m_s2, dt_s)
        pos = self.position(pos_ned_m, dt_s)
        vel = self.velocity(vel_ned_m_s)
        q = self.attitude(quat_wxyz)
        rates = self.rates(omega_frd_rad_s, dt_s)
        vel_frd = (vel[:, None, :] @ quat_to_dcm(q))[:, 0, :]  # R^T v (body FRD)
        est = estimator_health(pos - pos_ned_m, vel - vel_ned_m_s, nz)
        return Published(pos, vel, q, rates, imu.gyro_frd_rad_s, imu.accel_frd_m_s2, vel_frd, est)

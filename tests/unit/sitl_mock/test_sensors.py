"""sitl_mock.plant.sensors: noise statistics against chi-square intervals, bias random walk,
noise-off truth, reproducibility."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats
from scipy.spatial.transform import Rotation

from companion.units import RAD_PER_DEG
from sitl_mock.plant import physics as ph, sensors

NOISE = sensors.SensorNoise()


def _sigma_in_chi2_interval(samples: np.ndarray, sigma: float, alpha: float = 1e-6) -> None:
    """Zero-mean samples: n s^2 / sigma^2 ~ chi2(n). Two-sided interval at alpha = 1e-6,
    so a correct model fails this with probability 1e-6 (seeds are fixed anyway)."""
    x = samples.reshape(-1)
    n = x.size
    stat = float((x * x).sum()) / sigma**2
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], n)
    assert lo < stat < hi, (stat / n, lo / n, hi / n)


def test_position_and_velocity_noise_sigma() -> None:
    """Paper's 1.0 m position and 0.1 m/s velocity noise per axis (7 vehicles x 2000 draws)."""
    rng = np.random.default_rng(1)
    truth = np.random.default_rng(2).normal(size=(7, 3)) * 10
    pos = np.array([sensors.noisy_position(truth, NOISE, rng) - truth for _ in range(2000)])
    vel = np.array([sensors.noisy_velocity(truth, NOISE, rng) - truth for _ in range(2000)])
    _sigma_in_chi2_interval(pos, 1.0)
    _sigma_in_chi2_interval(vel, 0.1)


def test_attitude_noise_is_a_rotation_vector_of_half_a_degree() -> None:
    """Error rotation vector log(q^-1 q_meas) (scipy) ~ N(0, (0.5 deg)^2 I) per axis; the
    published quaternion stays unit with w >= 0."""
    rng = np.random.default_rng(3)
    truth = ph.rotation_to_quat_wxyz(Rotation.random(7, random_state=4))
    errs = []
    for _ in range(2000):
        meas = sensors.noisy_attitude(truth, NOISE, rng)
        np.testing.assert_allclose(np.linalg.norm(meas, axis=1), 1.0, atol=1e-12)
        assert np.all(meas[:, 0] >= 0.0)
        errs.append((ph.quat_wxyz_to_rotation(truth).inv() * ph.quat_wxyz_to_rotation(meas)).as_rotvec())
    _sigma_in_chi2_interval(np.array(errs), 0.5 * RAD_PER_DEG)


def test_imu_white_noise_sigma_is_density_over_root_dt() -> None:
    """With zero bias random walk, the per-sample sigma is N_d / sqrt(dt) (dt = 20 ms:
    gyro 1.32e-3 rad/s, accel 1.32e-2 m/s^2)."""
    noise = sensors.SensorNoise(gyro_bias_rw_rad_s2_rt_hz=0.0, accel_bias_rw_m_s3_rt_hz=0.0)
    rng = np.random.default_rng(5)
    bias = sensors.initial_bias(7, noise, rng)
    omega = np.full((7, 3), 0.3)
    sf = np.tile([0.0, 0.0, -9.8], (7, 1))
    g, a = [], []
    for _ in range(2000):
        sample, bias = sensors.imu_sample(bias, omega, sf, 0.02, noise, rng)
        g.append(sample.gyro_frd_rad_s - omega)
        a.append(sample.accel_frd_m_s2 - sf)
    _sigma_in_chi2_interval(np.array(g), noise.gyro_noise_density_rad_s_rt_hz / math.sqrt(0.02))
    _sigma_in_chi2_interval(np.array(a), noise.accel_noise_density_m_s2_rt_hz / math.sqrt(0.02))


def test_imu_bias_is_a_random_walk_with_the_configured_density() -> None:
    """After K samples the bias is N(0, N_b^2 K dt) per axis (a Wiener process sampled at
    dt): check the spread across 7 vehicles x 3 axes x 40 seeds against chi-square."""
    k, dt = 500, 0.02
    finals_g, finals_a = [], []
    for seed in range(40):
        suite = sensors.SensorSuite(7, NOISE, np.random.default_rng(seed))
        for _ in range(k):
            suite.imu(np.zeros((7, 3)), np.zeros((7, 3)), dt)
        finals_g.append(suite.bias.gyro_rad_s)
        finals_a.append(suite.bias.accel_m_s2)
    _sigma_in_chi2_interval(np.array(finals_g), NOISE.gyro_bias_rw_rad_s2_rt_hz * math.sqrt(k * dt))
    _sigma_in_chi2_interval(np.array(finals_a), NOISE.accel_bias_rw_m_s3_rt_hz * math.sqrt(k * dt))


def test_noise_off_is_exact_truth_and_draws_nothing() -> None:
    off = sensors.SensorNoise(enabled=False)
    rng = np.random.default_rng(9)
    state_before = rng.bit_generator.state
    suite = sensors.SensorSuite(3, off, rng)
    q = ph.rotation_to_quat_wxyz(Rotation.random(3, random_state=1))
    x = np.arange(9.0).reshape(3, 3)
    np.testing.assert_array_equal(suite.attitude(q), q)
    np.testing.assert_array_equal(suite.position(x), x)
    np.testing.assert_array_equal(suite.velocity(x), x)
    np.testing.assert_array_equal(suite.rates(x, 0.02), x)
    imu = suite.imu(x, -x, 0.02)
    np.testing.assert_array_equal(imu.gyro_frd_rad_s, x)
    np.testing.assert_array_equal(imu.accel_frd_m_s2, -x)
    assert rng.bit_generator.state == state_before


def test_same_seed_same_measurements() -> None:
    def run(seed):
        suite = sensors.SensorSuite(7, NOISE, np.random.default_rng(seed))
        x = np.zeros((7, 3))
        q = ph.quat_from_yaw(np.zeros(7))
        return np.concatenate([np.concatenate([suite.position(x), suite.imu(x, x, 0.02).accel_frd_m_s2,
                                               suite.attitude(q)[:, 1:]]) for _ in range(20)])
    np.testing.assert_array_equal(run(11), run(11))
    assert not np.array_equal(run(11), run(12))


def test_compiled_publish_equals_the_numpy_sensor_models():
    """SensorSuite.publish through sensors' kernel against the numpy sensor models called
    one by one (imu, position, velocity, attitude, rates, then body velocity and the
    estimator figures), from identically seeded suites over 50 ticks of 9 vehicles in any
    attitude, with turn-on biases: the same draws, so the same numbers to rounding (1e-12;
    the two evaluate the same expressions in a different order, ~1e-16 relative, over
    magnitudes below 1e3), and the IMU biases walk the same way."""
    noise = sensors.SensorNoise(gyro_turn_on_bias_sigma_rad_s=0.01, accel_turn_on_bias_sigma_m_s2=0.1)
    suites = [sensors.SensorSuite(9, noise, np.random.default_rng(42)) for _ in range(2)]
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.normal(size=(9, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        args = (rng.uniform(-500, 500, (9, 3)), rng.uniform(-20, 20, (9, 3)), q, rng.normal(size=(9, 3)),
                rng.normal(size=(9, 3)) * 10, 0.02)
        a = suites[0].publish(*args, compiled=True)
        b = suites[1].publish(*args, compiled=False)
        for name in ("pos_ned_m", "vel_ned_m_s", "quat_wxyz", "rates_frd_rad_s", "gyro_frd_rad_s",
                     "accel_frd_m_s2", "vel_frd_m_s", "estimator"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(suites[0].bias.gyro_rad_s, suites[1].bias.gyro_rad_s, rtol=0, atol=1e-15)
        np.testing.assert_allclose(suites[0].bias.accel_m_s2, suites[1].bias.accel_m_s2, rtol=0, atol=1e-15)
    assert np.all(a.quat_wxyz[:, 0] >= 0.0)

"""Translational Kalman filter on simulated flight with known truth.

Reference: the filter's own claimed covariance. On data drawn from the model's noise
(1 m position, 0.3 m/s velocity, 0.35 m/s² accel, 3e-3 m/s³ bias walk), the normalized estimation error
squared (NEES) averaged over time must sit inside its chi-square band (6 dof), and the
RMS position error must be well below the raw 1 m measurement noise.
"""

import numpy as np
from scipy.stats import chi2

from companion.core.estimator import EstimatorConfig, TranslationEstimator
from companion.units import G0_M_S2


def simulate(seed, n_steps=3000, dt=0.02, accel_bias_frd=np.zeros(3), yaw_rate=0.0):
    rng = np.random.default_rng(seed)
    cfg = EstimatorConfig()
    est = TranslationEstimator(cfg)
    p, v = np.zeros(3), np.zeros(3)
    errs, nees, biases = [], [], []
    walk = np.zeros(3)  # the bias random walk the filter models
    for k in range(n_steps):
        t = k * dt
        c, s_ = np.cos(yaw_rate * t), np.sin(yaw_rate * t)
        R = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        a_true = np.array([np.sin(0.3 * t), np.cos(0.2 * t), 0.5 * np.sin(0.5 * t)])
        a_meas = a_true + rng.normal(0, cfg.accel_noise_m_s2, 3)
        # IMU reports specific force in FRD: f = R^T (a - g e3)
        walk = walk + rng.normal(0, cfg.accel_bias_noise_m_s3 * np.sqrt(dt), 3)
        f_frd = R.T @ (a_meas - np.array([0, 0, G0_M_S2])) + accel_bias_frd + walk
        est.predict(t, f_frd, R)
        v = v + a_true * dt
        p = p + v * dt - 0.5 * a_true * dt * dt + 0.5 * a_true * dt * dt
        if k % 2 == 0:
            est.update_position_velocity(
                t, p + rng.normal(0, cfg.pos_noise_m, 3), v + rng.normal(0, cfg.vel_noise_m_s, 3)
            )
        if k > 500 and est.initialized:
            e = est.estimate()
            d = np.concatenate([e.pos_ned_m - p, e.vel_ned_m_s - v])
            errs.append(d[:3])
            biases.append(e.accel_bias_frd_m_s2 - (accel_bias_frd + walk))  # bias estimate error
            nees.append(d @ np.linalg.solve(e.cov[:6, :6], d))
    return np.array(errs), np.array(nees), np.array(biases)


def test_rms_well_below_raw_noise_and_nees_consistent():
    errs, nees, _ = simulate(seed=3)
    rms = np.sqrt(np.mean(np.sum(errs**2, axis=1)))
    assert rms < 0.5  # raw measurement RMS is sqrt(3) ≈ 1.73 m
    # time-averaged NEES; samples are correlated, so use a generous effective sample size
    n_eff = len(nees) / 50
    lo, hi = chi2.ppf([0.005, 0.995], 6 * n_eff) / n_eff
    assert lo < nees.mean() < hi


def test_accelerometer_bias_is_estimated_and_does_not_bias_position():
    """A constant FRD accelerometer bias (0.1 m/s², beyond what the mock's bias random walk
    reaches in minutes) is learned while the body yaws (so FRD and NED differ), and the
    mean position error stays under half of the ≈ 0.1 m a filter without the bias state
    shows with this bias (steady error ≈ b·1 s² with these noise figures)."""
    bias = np.array([0.08, -0.05, 0.1])
    errs, _, bias_errs = simulate(seed=5, n_steps=6000, accel_bias_frd=bias, yaw_rate=0.2)
    tail = slice(len(errs) // 2, None)
    assert np.all(np.abs(bias_errs[tail].mean(axis=0)) < 0.02)
    assert np.all(np.abs(errs[tail].mean(axis=0)) < 0.05)

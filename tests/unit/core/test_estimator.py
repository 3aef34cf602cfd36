"""Translational Kalman filter on simulated flight with known truth.

Reference: the filter's own claimed covariance. On data drawn from the model's noise
(1 m position, 0.3 m/s velocity, 0.35 m/s² accel), the normalized estimation error
squared (NEES) averaged over time must sit inside its chi-square band (6 dof), and the
RMS position error must be well below the raw 1 m measurement noise.
"""

import numpy as np
from scipy.stats import chi2

from companion.core.estimator import EstimatorConfig, TranslationEstimator
from companion.units import G0_M_S2


def simulate(seed, n_steps=3000, dt=0.02):
    rng = np.random.default_rng(seed)
    cfg = EstimatorConfig()
    est = TranslationEstimator(cfg)
    p, v = np.zeros(3), np.zeros(3)
    errs, nees = [], []
    R = np.eye(3)
    for k in range(n_steps):
        t = k * dt
        a_true = np.array([np.sin(0.3 * t), np.cos(0.2 * t), 0.5 * np.sin(0.5 * t)])
        a_meas = a_true + rng.normal(0, cfg.accel_noise_m_s2, 3)
        # IMU reports specific force in FRD: f = R^T (a - g e3)
        f_frd = R.T @ (a_meas - np.array([0, 0, G0_M_S2]))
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
            nees.append(d @ np.linalg.solve(e.cov, d))
    return np.array(errs), np.array(nees)


def test_rms_well_below_raw_noise_and_nees_consistent():
    errs, nees = simulate(seed=3)
    rms = np.sqrt(np.mean(np.sum(errs**2, axis=1)))
    assert rms < 0.5  # raw measurement RMS is sqrt(3) ≈ 1.73 m
    # time-averaged NEES; samples are correlated, so use a generous effective sample size
    n_eff = len(nees) / 50
    lo, hi = chi2.ppf([0.005, 0.995], 6 * n_eff) / n_eff
    assert lo < nees.mean() < hi

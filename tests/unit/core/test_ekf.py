"""NavEkf and its model (companion.core.ekf_model) against independent references: scipy's Rotation, central differences, closed-form
trajectories, Monte Carlo statistics of its own noise model, and hostile input.

Tolerances, each derived where it is used:
- SO(3) helpers vs scipy: float64 round-off over a few dozen operations, 1e-12.
- F vs central differences (step h = 1e-6 on O(1..10) states): truncation ~h^2 |f'''|
  ~1e-11, round-off ~eps |x| / h ~1e-9; 1e-7 still catches any sign or factor error
  (those are >= dt * 1e-3 ~ 2e-5 for the smallest entries perturbed here).
- Statistics (Q, NEES, gate rate): the sampling distribution of the statistic, from
  scipy.stats at 95 % (or the chi-square band) with the sample count stated.
The simulated sensors follow sitl_mock/plant/sensors.py (what the mock publishes): instantaneous
IMU samples at 50 Hz with white noise N/sqrt(dt) and bias random walks N_b sqrt(dt) per
sample, attitude q (x) exp(delta) with delta ~ N(0, sigma^2 I), position and velocity
truth + N(0, sigma^2) at 30 Hz on the 50 Hz ticks, sent before that tick's HIGHRES_IMU
(the mock's datagram order), ATTITUDE_QUATERNION after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from companion.core import se3
from companion.core.ekf import EkfConfig, EkfCounters, EkfNotInitialized, NavEkf
from companion.core.ekf_model import (
    NominalState, difference, inject, process_noise, quat_exp, quat_log, quat_mul, quat_to_dcm, right_jacobian,
    step, trapezoid_error_var,
)
from companion.units import G0_M_S2

CFG = EkfConfig()
DT_S = 0.02     # the mock's tick (HIGHRES_IMU and ATTITUDE_QUATERNION at 50 Hz)
POS_US = 33_333  # LOCAL_POSITION_NED at 30 Hz, scheduled on the 50 Hz ticks as the mock does
E3 = np.array([0.0, 0.0, 1.0])
CONJ = np.array([1.0, -1.0, -1.0, -1.0])

finite = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)


def to_scipy(q_wxyz: np.ndarray) -> Rotation:
    return Rotation.from_quat([q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]])


# ---------------------------------------------------------------- helpers and model


@settings(max_examples=200, deadline=None)
@given(vec3, vec3)
def test_quaternion_helpers_match_scipy(a, b):
    """Reference: scipy's Rotation (Hamilton, active; [x, y, z, w] order converted)."""
    qa, qb = quat_exp(a), quat_exp(b)
    np.testing.assert_allclose(quat_to_dcm(qa), Rotation.from_rotvec(a).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(quat_to_dcm(quat_mul(qa, qb)),
                               (Rotation.from_rotvec(a) * Rotation.from_rotvec(b)).as_matrix(), atol=1e-12)
    r = Rotation.from_rotvec(a)
    np.testing.assert_allclose(quat_to_dcm(quat_exp(quat_log(qa))), r.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(quat_log(qa)), r.magnitude(), atol=1e-12)
    np.testing.assert_allclose(right_jacobian(a), se3.so3_right_jacobian(a), atol=1e-12)


def random_state(rng: np.random.Generator) -> NominalState:
    q = rng.normal(size=4)
    return NominalState(rng.normal(0, 10, 3), rng.normal(0, 3, 3), q / np.linalg.norm(q),
                        rng.normal(0, 0.05, 3), rng.normal(0, 0.2, 3))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("dt_s", [DT_S, 0.1])
def test_jacobian_matches_central_differences(seed, dt_s):
    """F of ``step`` against central differences of ``step`` itself, perturbing through
    ``inject`` and measuring through ``difference`` (the error-state definition); rates up
    to ~3 rad/s and a tilted, accelerating body so that every block is exercised."""
    rng = np.random.default_rng(seed)
    x = random_state(rng)
    gyro, accel = rng.normal(0, 2, 3), rng.normal(0, 5, 3) - 9.8 * E3
    x1, F = step(x, gyro, accel, dt_s)
    h = 1e-6
    F_fd = np.empty((15, 15))
    for j in range(15):
        e = np.zeros(15)
        e[j] = h
        plus = difference(step(inject(x, e), gyro, accel, dt_s)[0], x1)
        minus = difference(step(inject(x, -e), gyro, accel, dt_s)[0], x1)
        F_fd[:, j] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(F, F_fd, atol=1e-7)


def test_mechanization_exact_for_constant_acceleration_and_rate():
    """Closed forms: a constant NED acceleration with no rotation integrates exactly
    (p = v t + a t^2 / 2); a constant body rate gives R0 Exp(w t) exactly."""
    a_ned = np.array([0.3, -0.2, 0.5])
    x = NominalState(np.zeros(3), np.array([1.0, 2.0, -0.5]), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3))
    f_frd = a_ned - G0_M_S2 * E3
    for _ in range(250):
        x, _F = step(x, np.zeros(3), f_frd, DT_S, jacobian=False)
    t = 250 * DT_S
    np.testing.assert_allclose(x.pos_ned_m, np.array([1.0, 2.0, -0.5]) * t + 0.5 * a_ned * t * t, atol=1e-11)
    np.testing.assert_allclose(x.vel_ned_m_s, np.array([1.0, 2.0, -0.5]) + a_ned * t, atol=1e-12)
    w = np.array([0.4, -0.7, 1.1])
    q0 = quat_exp(np.array([0.1, 0.2, -0.3]))
    x = replace(x, q_wxyz=q0)
    for _ in range(250):
        x, _F = step(x, w, f_frd, DT_S, jacobian=False)
    expected = to_scipy(q0) * Rotation.from_rotvec(w * t)
    np.testing.assert_allclose(quat_to_dcm(x.q_wxyz), expected.as_matrix(), atol=1e-12)


def test_velocity_integration_is_second_order_in_a_turn():
    """A constant body rate and constant body specific force: the exact velocity is
    R0 (integral of Exp(w s) ds) f + g t, in closed form by Rodrigues. Halving dt must
    cut the error by ~4 (second order, the mid-interval rotation); a first-order (ZOH)
    rotation of f would only halve it. Bound: ratio > 3.5 (4 - O(dt) terms)."""
    w = np.array([0.0, 0.0, 1.5])  # yaw at 1.5 rad/s
    f = np.array([2.0, 0.0, -G0_M_S2])
    T = 2.0

    def v_exact(t: float) -> np.ndarray:
        th = abs(w[2]) * t  # integral of Rz(w s) f: planar rotation of f_xy
        fx, fy = f[0], f[1]
        ix = (math.sin(th) * fx - (1 - math.cos(th)) * fy) / w[2]
        iy = ((1 - math.cos(th)) * fx + math.sin(th) * fy) / w[2]
        return np.array([ix, iy, (f[2] + G0_M_S2) * t])

    errs = []
    for dt in (0.04, 0.02, 0.01):
        x = NominalState(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3))
        for _ in range(int(round(T / dt))):
            x, _F = step(x, w, f, dt, jacobian=False)
        errs.append(np.linalg.norm(x.vel_ned_m_s - v_exact(T)))
    assert errs[0] / errs[1] > 3.5 and errs[1] / errs[2] > 3.5, errs


def test_process_noise_matches_the_mocks_sample_noise():
    """Reference: 20000 one-step propagations with IMU noise drawn as the mock draws it
    (white, sigma = N / sqrt(dt) per sample, held over the step). The sample covariance
    of (dp, dv, dtheta) must match Q's blocks: each variance within 5 % (the standard
    error of a variance from n = 20000 draws is sqrt(2/n) = 1 %, so 5 % is 5 sigma)."""
    rng = np.random.default_rng(7)
    n = 20_000
    x = NominalState(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3))
    x_ref = step(x, np.zeros(3), -G0_M_S2 * E3, DT_S, jacobian=False)[0]
    dx = np.empty((n, 9))
    sg = CFG.gyro_noise_density_rad_s_rt_hz / math.sqrt(DT_S)
    sa = CFG.accel_noise_density_m_s2_rt_hz / math.sqrt(DT_S)
    for i in range(n):
        g, a = rng.normal(0, sg, 3), rng.normal(0, sa, 3) - G0_M_S2 * E3
        dx[i] = difference(step(x, g, a, DT_S, jacobian=False)[0], x_ref)[:9]
    Q = process_noise(CFG, DT_S)
    np.testing.assert_allclose(np.var(dx, axis=0), np.diag(Q)[:9], rtol=0.05)
    cov_pv = np.mean(dx[:, 0:3] * dx[:, 3:6], axis=0)
    np.testing.assert_allclose(cov_pv, np.diag(Q[0:3, 3:6]), rtol=0.05)


def test_trapezoid_error_term_is_exact_for_a_quadratic_and_silent_on_white_noise():
    """Reference: for u(t) = c t^2 the trapezoid's error over dt is exactly c dt^3 / 6
    (= dt^3 u'' / 12), which the variance must reproduce when the noise densities are
    negligible. On white noise at the mock's densities (no curvature) the term must stay a
    few per cent of the white-noise Q it sits beside (E max(0, X - E X) for X ~ sigma^2
    chi2(1) is ~0.4 sigma^2 here, scaled by dt^2/144 against dt: bound 5 %)."""
    quiet = replace(CFG, gyro_noise_density_rad_s_rt_hz=1e-12, accel_noise_density_m_s2_rt_hz=1e-12)
    c = np.array([3.0, -1.0, 0.5])
    t = (0.98, 1.0, 1.02)
    u = tuple(c * tk ** 2 for tk in t)
    exact = np.abs(c) * DT_S ** 3 / 6.0  # trapezoid minus integral of c t^2 over one step
    vg, va = trapezoid_error_var(quiet, t, u, u, DT_S)
    np.testing.assert_allclose(np.sqrt(vg), exact, rtol=1e-6)
    np.testing.assert_allclose(np.sqrt(va), exact, rtol=1e-6)
    rng = np.random.default_rng(5)
    sg = CFG.gyro_noise_density_rad_s_rt_hz / math.sqrt(DT_S)
    sa = CFG.accel_noise_density_m_s2_rt_hz / math.sqrt(DT_S)
    extra = np.array([np.concatenate(trapezoid_error_var(
        CFG, t, tuple(rng.normal(0, sg, (3, 3))), tuple(rng.normal(0, sa, (3, 3))), DT_S)) for _ in range(4000)])
    Q = np.diag(process_noise(CFG, DT_S))
    assert extra[:, :3].mean() < 0.05 * Q[6] and extra[:, 3:].mean() < 0.05 * Q[3]


def test_config_rejects_nonpositive_or_nonfinite_values():
    with pytest.raises(ValueError, match="position_sigma_m"):
        EkfConfig(position_sigma_m=0.0)
    with pytest.raises(ValueError, match="gyro_noise"):
        EkfConfig(gyro_noise_density_rad_s_rt_hz=float("nan"))
    with pytest.raises(ValueError, match="gate_probability"):
        EkfConfig(gate_probability=1.0)


# ---------------------------------------------------------------- simulation harness


@dataclass(frozen=True)
class Truth:
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    q_wxyz: np.ndarray
    omega_frd_rad_s: np.ndarray
    specific_force_frd_m_s2: np.ndarray


def static_level(t_s: float) -> Truth:
    return Truth(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), -G0_M_S2 * E3)


OMEGA_FRD = np.array([0.05, -0.03, 0.2])  # rad/s: a slow tumble, yaw dominant
ACC0_NED = np.array([0.2, -0.1, -0.05])   # m/s^2 constant part
AMP_NED = np.array([1.0, 0.5, 0.2])       # m, sinusoid on top, 0.5 rad/s
W_RAD_S = 0.5
Q0 = quat_exp(np.array([0.05, -0.1, 0.3]))


def accelerating_turn(t_s: float) -> Truth:
    """Closed form: R(t) = R0 Exp(w t) (constant body rate), p(t) = a0 t^2/2 + A sin(W t)."""
    q = quat_mul(Q0, quat_exp(OMEGA_FRD * t_s))
    p = 0.5 * ACC0_NED * t_s * t_s + AMP_NED * np.sin(W_RAD_S * t_s)
    v = ACC0_NED * t_s + AMP_NED * W_RAD_S * np.cos(W_RAD_S * t_s)
    a = ACC0_NED - AMP_NED * W_RAD_S ** 2 * np.sin(W_RAD_S * t_s)
    return Truth(p, v, q, OMEGA_FRD, quat_to_dcm(q).T @ (a - G0_M_S2 * E3))


def fly(truth: Callable[[float], Truth], seed: int, duration_s: float, cfg: EkfConfig = CFG,
        gyro_bias0: np.ndarray | None = None, accel_bias0: np.ndarray | None = None,
        ) -> tuple[NavEkf, np.ndarray, np.ndarray, np.ndarray]:
    """Feed a NavEkf the mock's sensor model along ``truth``; returns (filter, error at the
    end as truth (-) estimate over all 15 states, P at the end, the last truth biases)."""
    rng = np.random.default_rng(seed)
    bg = rng.normal(0, cfg.init_gyro_bias_sigma_rad_s, 3) if gyro_bias0 is None else gyro_bias0.copy()
    ba = rng.normal(0, cfg.init_accel_bias_sigma_m_s2, 3) if accel_bias0 is None else accel_bias0.copy()
    ekf = NavEkf(cfg)
    next_pos_us = 0
    sg = cfg.gyro_noise_density_rad_s_rt_hz / math.sqrt(DT_S)  # per-sample white noise, as the mock
    sa = cfg.accel_noise_density_m_s2_rt_hz / math.sqrt(DT_S)
    n = int(round(duration_s / DT_S))
    for k in range(n + 1):
        t, t_us = k * DT_S, k * 20_000
        tr = truth(t)
        bg = bg + rng.normal(0, cfg.gyro_bias_rw_rad_s2_rt_hz * math.sqrt(DT_S), 3)
        ba = ba + rng.normal(0, cfg.accel_bias_rw_m_s3_rt_hz * math.sqrt(DT_S), 3)
        if t_us >= next_pos_us:
            ekf.update_position(t, tr.pos_ned_m + rng.normal(0, cfg.position_sigma_m, 3),
                                tr.vel_ned_m_s + rng.normal(0, cfg.velocity_sigma_m_s, 3))
            nxt = next_pos_us + POS_US
            next_pos_us = nxt if nxt > t_us else t_us + POS_US
        ekf.predict_imu(t, tr.omega_frd_rad_s + bg + rng.normal(0, sg, 3),
                        tr.specific_force_frd_m_s2 + ba + rng.normal(0, sa, 3))
        ekf.update_attitude(t, quat_mul(tr.q_wxyz, quat_exp(rng.normal(0, cfg.attitude_sigma_rad, 3))))
    e = ekf.estimate()
    est = NominalState(e.pos_ned_m, e.vel_ned_m_s, e.q_wxyz, e.gyro_bias_rad_s, e.accel_bias_m_s2)
    tr = truth(n * DT_S)
    err = difference(NominalState(tr.pos_ned_m, tr.vel_ned_m_s, tr.q_wxyz, bg, ba), est)
    return ekf, err, e.P, np.concatenate([bg, ba])


def nees(err: np.ndarray, P: np.ndarray, blk: slice) -> float:
    return float(err[blk] @ np.linalg.solve(P[blk, blk], err[blk]))


# ---------------------------------------------------------------- behaviour in flight


def test_static_level_vehicle_converges_and_estimates_biases():
    """A level vehicle at rest for 60 s with turn-on biases well inside the prior
    (gyro 0.02 rad/s, accel 0.1 m/s^2 per axis) plus the mock's random walks.

    Reference: the truth biases. Pass: the 6-dof NEES of the bias error below
    chi2.ppf(0.999, 6) = 22.5, and the filter has converged: bias sigmas below bounds set
    from what the sensors can tell in 60 s. Gyro: 3000 attitude samples of 0.5 deg pin
    the attitude drift to ~sqrt(2) 0.5 deg / sqrt(1500) over 30 s (~2.5e-4 rad), i.e.
    ~1e-5 rad/s of bias, plus the random walk over the averaging time
    (3.9e-5 sqrt(30) ~ 2e-4 rad/s): bound 5e-4 rad/s. Accel: the velocity samples
    (0.1 m/s at 30 Hz) fix it to ~0.1 / sqrt(900) / 30 s ~ 1e-4 m/s^2 on z, tilt
    couples x/y to the attitude (~1e-4 rad * g); the random walk over ~10 s,
    0.006 sqrt(10) ~ 0.02, dominates: bound 0.03 m/s^2 (10x the prior's 0.2 m/s^2 down)."""
    bg0, ba0 = np.array([0.02, -0.02, 0.015]), np.array([0.1, -0.1, 0.08])
    ekf, err, P, _ = fly(static_level, seed=11, duration_s=60.0, gyro_bias0=bg0, accel_bias0=ba0)
    e = ekf.estimate()
    assert nees(err, P, slice(9, 15)) < chi2.ppf(0.999, 6)
    assert np.sqrt(np.diag(P)[9:12]).max() < 5e-4
    assert np.sqrt(np.diag(P)[12:15]).max() < 0.03
    # and the navigation states are consistent too (9 dof, same gate)
    assert nees(err, P, slice(0, 9)) < chi2.ppf(0.999, 9)
    np.testing.assert_allclose(e.accel_ned_m_s2, 0.0, atol=0.05)  # at rest: kinematic acceleration ~ 0
    c = ekf.counters
    assert c.rejected_non_finite == c.rejected_bad_quaternion == c.rejected_time_backwards == 0


N_RUNS = 24
RUN_S = 20.0


@pytest.fixture(scope="module")
def monte_carlo() -> list[tuple[NavEkf, np.ndarray, np.ndarray]]:
    return [fly(accelerating_turn, seed=1000 + i, duration_s=RUN_S)[:3] for i in range(N_RUNS)]


@pytest.mark.parametrize("name,blk", [("position", slice(0, 3)), ("velocity", slice(3, 6)),
                                      ("attitude", slice(6, 9))])
def test_accelerating_turn_nees_inside_chi_square_band(monte_carlo, name, blk):
    """Closed-form accelerating, rotating trajectory; the mock's noise figures; truth biases
    drawn from the filter's prior. Reference: Bar-Shalom's Monte Carlo NEES test: over
    N independent runs, the mean NEES of a 3-dof block at a fixed time is chi2(3N)/N if
    the filter is consistent; its two-sided 95 % band is asserted (N = 24, ~[2.2, 3.9])."""
    values = [nees(err, P, blk) for _, err, P in monte_carlo]
    lo, hi = chi2.ppf([0.025, 0.975], 3 * N_RUNS) / N_RUNS
    assert lo <= np.mean(values) <= hi, f"{name}: mean NEES {np.mean(values):.2f} outside [{lo:.2f}, {hi:.2f}]"


def test_accelerating_turn_rms_errors(monte_carlo):
    """RMS over the runs at the end time against the issue's figures (position 0.3 m,
    velocity 0.2 m/s, attitude 0.5 deg) and against the raw measurement noise the filter
    improves on (sqrt(3) x 1 m, sqrt(3) x 0.1 m/s, sqrt(3) x 0.5 deg): the filter must be
    at least 5x better than its raw inputs, which a filter that ignores the IMU or the
    measurements is not."""
    err = np.array([e for _, e, _ in monte_carlo])
    rms = np.sqrt(np.mean(np.sum(err.reshape(N_RUNS, 5, 3) ** 2, axis=2), axis=0))
    assert rms[0] <= 0.3 and rms[0] <= math.sqrt(3) * CFG.position_sigma_m / 5
    assert rms[1] <= 0.2 and rms[1] <= math.sqrt(3) * CFG.velocity_sigma_m_s / 5
    assert rms[2] <= math.radians(0.5) and rms[2] <= math.sqrt(3) * CFG.attitude_sigma_rad / 5


def test_gate_rate_matches_the_gate_probability(monte_carlo):
    """With consistent data a 99.9 % gate drops 0.1 % of the samples. Reference: the
    binomial distribution over all updates of the runs; pass below its 99.9 % quantile."""
    from scipy.stats import binom

    cs = [ekf.counters for ekf, _, _ in monte_carlo]
    gated = sum(c.attitude_gated + c.position_gated + c.velocity_gated for c in cs)
    total = gated + sum(c.attitude_accepted + c.position_accepted + c.velocity_accepted for c in cs)
    assert gated <= binom.ppf(0.999, total, 1.0 - CFG.gate_probability), (gated, total)
    assert sum(c.gate_resets + c.restarts for c in cs) == 0


def test_measurement_before_its_imu_sample_is_time_compensated():
    """LOCAL_POSITION_NED of a tick arrives before that tick's HIGHRES_IMU (the mock's
    order). Reference: the same data with the position sent after the IMU sample (no
    offset). The two estimates must agree to a small fraction of the filter's sigma
    (0.1 sigma): the offset is compensated through one held-IMU step, not ignored."""
    rng = np.random.default_rng(3)
    a, b = NavEkf(CFG), NavEkf(CFG)
    for k in range(300):
        t = k * DT_S
        tr = accelerating_turn(t)
        g, f = tr.omega_frd_rad_s + rng.normal(0, 1e-3, 3), tr.specific_force_frd_m_s2 + rng.normal(0, 1e-2, 3)
        p, v = tr.pos_ned_m + rng.normal(0, 1.0, 3), tr.vel_ned_m_s + rng.normal(0, 0.1, 3)
        q = quat_mul(tr.q_wxyz, quat_exp(rng.normal(0, CFG.attitude_sigma_rad, 3)))
        a.update_position(t, p, v)
        a.predict_imu(t, g, f)
        b.predict_imu(t, g, f)
        b.update_position(t, p, v)
        for ekf in (a, b):
            ekf.update_attitude(t, q)
    ea, eb = a.estimate(), b.estimate()
    assert a.counters.time_compensated > 250 and b.counters.time_compensated <= 1
    np.testing.assert_array_less(np.abs(ea.pos_ned_m - eb.pos_ned_m), 0.1 * ea.pos_std_m)
    np.testing.assert_array_less(np.abs(ea.vel_ned_m_s - eb.vel_ned_m_s), 0.1 * ea.vel_std_m_s)


# ---------------------------------------------------------------- life cycle and hostile input


def started(t_end_s: float = 1.0) -> NavEkf:
    """A filter fed a level hover at the origin up to ``t_end_s``."""
    ekf = NavEkf(CFG)
    for k in range(int(round(t_end_s / DT_S)) + 1):
        t = k * DT_S
        ekf.update_position(t, np.zeros(3), np.zeros(3))
        ekf.predict_imu(t, np.zeros(3), -G0_M_S2 * E3)
        ekf.update_attitude(t, np.array([1.0, 0, 0, 0]))
    return ekf


def test_initializes_from_first_position_and_attitude():
    """Reference: the measurements themselves and the configured initial sigmas."""
    ekf = NavEkf(CFG)
    assert not ekf.initialized
    with pytest.raises(EkfNotInitialized):
        ekf.estimate()
    ekf.predict_imu(0.98, np.zeros(3), -G0_M_S2 * E3)
    assert ekf.update_position(1.0, [1.0, 2.0, -3.0], [0.1, 0.0, 0.0])
    assert not ekf.initialized
    q = quat_exp(np.array([0.0, 0.0, 1.0]))
    assert ekf.update_attitude(1.0, q)
    e = ekf.estimate()
    assert ekf.initialized and e.t_s == 1.0
    np.testing.assert_array_equal(e.pos_ned_m, [1.0, 2.0, -3.0])
    np.testing.assert_allclose(e.R_ned_frd, Rotation.from_rotvec([0, 0, 1.0]).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(e.pos_std_m, CFG.position_sigma_m)
    np.testing.assert_allclose(e.vel_std_m_s, CFG.velocity_sigma_m_s)
    np.testing.assert_allclose(e.att_std_rad, CFG.attitude_sigma_rad)
    np.testing.assert_allclose(np.sqrt(np.diag(e.P)[9:12]), CFG.init_gyro_bias_sigma_rad_s)


def test_does_not_initialize_from_position_and_attitude_of_different_instants():
    """A position 4 s older than the first attitude is stale: wait for a fresh one."""
    ekf = NavEkf(CFG)
    ekf.update_position(1.0, [9.0, 9.0, 9.0])
    ekf.update_attitude(5.0, GOOD_Q)
    assert not ekf.initialized
    ekf.update_position(5.02, [1.0, 0.0, 0.0])
    assert ekf.initialized and ekf.estimate().t_s == 5.02
    np.testing.assert_array_equal(ekf.estimate().pos_ned_m, [1.0, 0.0, 0.0])


def snapshot(ekf: NavEkf) -> dict[str, object]:
    e = ekf.estimate()
    return {k: np.array(getattr(e, k), copy=True) for k in e.__dataclass_fields__}


NAN, INF = float("nan"), float("inf")
GOOD_G, GOOD_A, GOOD_Q = np.zeros(3), -G0_M_S2 * E3, np.array([1.0, 0, 0, 0])
HOSTILE = [
    ("imu gyro NaN", lambda f: f.predict_imu(1.02, [NAN, 0, 0], GOOD_A), "rejected_non_finite"),
    ("imu accel inf", lambda f: f.predict_imu(1.02, GOOD_G, [0, INF, 0]), "rejected_non_finite"),
    ("imu time NaN", lambda f: f.predict_imu(NAN, GOOD_G, GOOD_A), "rejected_non_finite"),
    ("imu wrong shape", lambda f: f.predict_imu(1.02, [0.0, 0.0], GOOD_A), "rejected_non_finite"),
    ("imu not numbers", lambda f: f.predict_imu(1.02, "abc", GOOD_A), "rejected_non_finite"),
    ("imu time backwards", lambda f: f.predict_imu(0.5, GOOD_G, GOOD_A), "rejected_time_backwards"),
    ("imu repeated time", lambda f: f.predict_imu(1.0, GOOD_G, GOOD_A), "rejected_time_backwards"),
    ("imu beyond full scale", lambda f: f.predict_imu(1.02, [50.0, 0, 0], GOOD_A), "rejected_implausible"),
    ("attitude zero quaternion", lambda f: f.update_attitude(1.02, [0, 0, 0, 0]), "rejected_bad_quaternion"),
    ("attitude non-unit", lambda f: f.update_attitude(1.02, [2.0, 0, 0, 0]), "rejected_bad_quaternion"),
    ("attitude NaN", lambda f: f.update_attitude(1.02, [NAN, 0, 0, 0]), "rejected_non_finite"),
    ("attitude time inf", lambda f: f.update_attitude(INF, GOOD_Q), "rejected_non_finite"),
    ("attitude time backwards", lambda f: f.update_attitude(0.98, GOOD_Q), "rejected_time_backwards"),
    ("position NaN", lambda f: f.update_position(1.02, [NAN, 0, 0]), "rejected_non_finite"),
    ("velocity inf", lambda f: f.update_position(1.02, np.zeros(3), [0, 0, -INF]), "rejected_non_finite"),
    ("position None", lambda f: f.update_position(1.02, None), "rejected_non_finite"),
    ("position time backwards", lambda f: f.update_position(0.5, np.zeros(3)), "rejected_time_backwards"),
    ("position far ahead of the IMU", lambda f: f.update_position(5.0, np.zeros(3)), "rejected_implausible"),
]


@pytest.mark.parametrize("what,call,counter", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_input_is_counted_and_changes_nothing(what, call, counter):
    """Reference: the estimate before the call, every field and P bit for bit."""
    ekf = started()
    before, counts = snapshot(ekf), ekf.counters
    result = call(ekf)
    assert result in (None, False)
    after = snapshot(ekf)
    for k, v in before.items():
        np.testing.assert_array_equal(after[k], v, err_msg=k)
    expected = replace(counts, **{counter: getattr(counts, counter) + 1})
    assert ekf.counters == expected


def test_position_jump_is_gated_then_followed_after_gate_reset_s():
    """A 20 m jump (20 sigma) is gated and leaves the state alone; if it persists for
    gate_reset_s (a vehicle-side estimator reset) the filter resets to it."""
    ekf = started(1.0)
    t, k = 1.0, 50
    jumped = np.array([20.0, 0.0, 0.0])
    assert not ekf.update_position(t + DT_S, jumped)
    assert ekf.counters.position_gated == 1 and abs(ekf.estimate().pos_ned_m[0]) < 0.5
    while ekf.counters.gate_resets == 0 and k < 200:
        k += 1
        t = k * DT_S
        ekf.predict_imu(t, GOOD_G, GOOD_A)
        ekf.update_attitude(t, GOOD_Q)
        ekf.update_position(t, jumped)
    assert ekf.counters.gate_resets == 1
    assert t - 1.02 == pytest.approx(CFG.gate_reset_s, abs=DT_S + 1e-9)
    np.testing.assert_allclose(ekf.estimate().pos_ned_m, jumped)


def test_imu_gap_restarts_then_reinitializes():
    """An IMU gap beyond max_predict_dt_s (1 s) cannot be dead-reckoned: the filter goes
    back to uninitialized and starts again from the next position and attitude."""
    ekf = started(1.0)
    ekf.predict_imu(3.0, GOOD_G, GOOD_A)
    assert not ekf.initialized and ekf.counters.restarts == 1
    ekf.update_position(3.02, [5.0, 0.0, 0.0])
    ekf.update_attitude(3.02, GOOD_Q)
    assert ekf.initialized
    np.testing.assert_array_equal(ekf.estimate().pos_ned_m, [5.0, 0.0, 0.0])


def test_counters_start_at_zero():
    assert NavEkf(CFG).counters == EkfCounters()

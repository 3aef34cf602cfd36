"""Online learner: training pairs at sample_hz, refits installed without the tick waiting,
compensation switch. Reference: a known residual injected into the measured specific force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.learner import Learner, LearnerConfig


def feed(learner: Learner, seconds: float, resid_frd: np.ndarray, rng: np.random.Generator, t0: float = 0.0):
    R = np.eye(3)
    for k in range(int(seconds * 50)):
        t = t0 + k * 0.02
        pos = np.array([math.sin(0.2 * t), math.cos(0.2 * t), -5.0])
        x = learner.features(R, pos, np.zeros(3), np.array([0.2 * math.cos(0.2 * t), -0.2 * math.sin(0.2 * t), 0]))
        a_cmd = np.array([0.0, 0.0, -9.8])
        f = a_cmd + resid_frd + rng.normal(0, 0.1, 3)  # 0.1 m/s^2 white noise per 50 Hz sample
        learner.observe(t, x, f, a_cmd, np.zeros(3))
    return x


def test_learns_an_injected_force_residual_and_refits_off_the_tick():
    rng = np.random.default_rng(4)
    L = Learner(LearnerConfig(learn=True, switch_on_s=20.0, sample_hz=10.0, refit_period_s=5.0, sync_refit=True))
    resid = np.array([0.4, -0.2, 0.1])
    x = feed(L, 30.0, resid, rng)
    assert L.gp.n_points == 250  # 30 s at 10 Hz fills the n = 250 window
    assert L.fits >= 4  # every 5 s of vehicle time, installed 1 s after the snapshot
    p = L.predict(x)
    # each training target averages 5 samples: noise 0.1/sqrt(5) = 0.045; the GP mean of
    # ~250 such targets is far tighter, so 0.05 is a loose, derived bound
    np.testing.assert_allclose(p.mean[3:], resid, atol=0.05)
    np.testing.assert_allclose(p.mean[:3], 0.0, atol=0.05)
    assert np.all(p.std[3:] < 0.1)
    assert math.isfinite(p.bound_cg) and p.bound_printed > p.bound_cg  # the printed beta is the looser one
    assert not L.compensating(19.9) and L.compensating(20.0)


def test_switch_modes_and_window_size():
    L = Learner(LearnerConfig(learn=True, switch_on_s=None, window_n=20))
    feed(L, 5.0, np.zeros(3), np.random.default_rng(1))
    assert L.gp.n_points == 20  # sliding window
    assert not L.compensating(1e9)
    on = Learner(LearnerConfig(learn=True, switch_on_s=-math.inf))
    assert not on.compensating(0.0)  # nothing learned yet
    feed(on, 1.0, np.zeros(3), np.random.default_rng(1))
    assert on.compensating(None)
    off = Learner(LearnerConfig(learn=False))
    feed(off, 1.0, np.zeros(3), np.random.default_rng(1))
    assert off.gp.n_points == 0

"""Lemma 1's bound (companion.core.gp_bound and SlidingWindowGP.bound).

References: the formulas of the paper's Lemma 1 (Srinivas et al. 2012, Thm 6) and of
Chowdhury & Gopalan (2017, Thm 2); the information gain ½ log det(I + σ⁻²K) from numpy's
slogdet on a Gram matrix built by scikit-learn's kernel; and, for the Chowdhury–Gopalan
form, a function with a KNOWN RKHS norm (a finite kernel expansion) learned from noisy
samples: the bound must hold at every test point.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF

from companion.core.gp import GPConfig, GPHyperparameters, SlidingWindowGP
from companion.core.gp_bound import (
    beta_chowdhury_gopalan,
    beta_printed,
    delta_bar,
    per_output_failure_prob,
)

AMP = np.array([2.0, 1.5, 1.8, 0.4, 0.6, 0.5])  # a_j [rad/s² ×3, m/s² ×3]
RHO = 0.1
ELL = 1.5


def _hyp() -> GPHyperparameters:
    return GPHyperparameters(input_center=np.zeros(12), input_scale=np.ones(12),
                             length_scale=np.array([ELL]), noise_ratio=RHO, signal_std=AMP)


def _rkhs_function(rng: np.random.Generator, norm_b: float):
    """f_j = Σ_i c_ij a_j² k_c(·, z_i) scaled so that ‖f_j‖_{k_j} = norm_b exactly."""
    centers = rng.normal(size=(30, 12))
    kc = RBF(ELL)(centers)
    c = rng.normal(size=(30, 6))
    norms = np.sqrt(np.einsum("ij,ik,kj->j", c, kc, c) * AMP**2)  # cᵀ(a²K_c)c
    c = c * (norm_b / norms)

    def f(x: np.ndarray) -> np.ndarray:
        return (RBF(ELL)(np.atleast_2d(x), centers) @ c) * AMP**2

    return f


def test_information_gain_matches_slogdet() -> None:
    """γ = ½ log det(I + K/σ_n²), independent of the amplitude; 1e-9 relative (one Cholesky
    vs one LU of the same matrix, cond ≈ 1 + n/ρ² ≈ 2.5e4)."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(250, 12))
    gp = SlidingWindowGP(GPConfig())
    gp.set_hyperparameters(_hyp())
    for xi in x:
        gp.add(xi, rng.normal(size=6))
    k = AMP[0] ** 2 * RBF(ELL)(x)
    _, logdet = np.linalg.slogdet(np.eye(250) + k / (AMP[0] * RHO) ** 2)
    rep = gp.bound(0.95)
    assert rep.information_gain_nats == pytest.approx(0.5 * logdet, rel=1e-9)
    assert rep.n_points == 250


def test_beta_formulas_as_printed() -> None:
    """Both β forms against the formulas written out independently here."""
    b = np.array([0.5, 1.0, 2.0, 0.0, 3.0, 1.5])
    gamma, n, delta = 37.0, 250, 0.9
    df = 1.0 - 0.9 ** (1 / 6)
    assert per_output_failure_prob(delta) == pytest.approx(df, rel=1e-15)
    expected_pr = np.sqrt(2 * b**2 + 300 * gamma * math.log((n + 1) / df) ** 3)
    np.testing.assert_allclose(beta_printed(b, gamma, n, delta), expected_pr, rtol=1e-14)
    expected_cg = b + 0.8 * math.sqrt(2 * (gamma + 1 + math.log(1 / df)))
    np.testing.assert_allclose(beta_chowdhury_gopalan(b, 0.8, gamma, delta), expected_cg, rtol=1e-14)
    std = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert delta_bar(expected_cg, std) == pytest.approx(np.linalg.norm(expected_cg * std), rel=1e-14)
    for bad in (0.0, 1.0, -0.5, 1.5):
        with pytest.raises(ValueError):
            per_output_failure_prob(bad)


def test_cg_bound_holds_for_known_rkhs_norm_and_printed_is_vacuous() -> None:
    """A function with ‖f_j‖_k = 2 learned from 250 noisy samples (noise exactly the model's,
    so R = 1): |f_j − μ_j| ≤ β_cg,j σ_j at all 300 test points (the theorem allows a failure
    with probability ≤ 1 − δ = 5% over the draw; with this fixed seed none occurs, and the
    worst ratio is reported). The printed β at N = 250 is larger by more than 100×
    (PAPER_NOTES 13: ≈ 10⁴ against ≈ 10)."""
    rng = np.random.default_rng(1)
    f = _rkhs_function(rng, norm_b=2.0)
    cfg = GPConfig(rkhs_norm_bound=2.0, noise_subgaussian_ratio=1.0)
    gp = SlidingWindowGP(cfg)
    gp.set_hyperparameters(_hyp())
    x = rng.normal(size=(250, 12))
    y = f(x) + AMP * RHO * rng.normal(size=(250, 6))
    for xi, yi in zip(x, y):
        gp.add(xi, yi)
    xq = np.vstack([x[:150] + 0.1 * rng.normal(size=(150, 12)), rng.normal(size=(150, 12))])
    mean, var = gp.predict_many(xq)
    rep = gp.bound(0.95, xq[0])
    assert not rep.rkhs_norm_is_estimate
    ratio = np.abs(f(xq) - mean) / (rep.beta_cg * np.sqrt(var))
    assert ratio.max() <= 1.0, ratio.max()
    assert np.all(rep.beta_printed > 100 * rep.beta_cg)
    assert rep.delta_bar_cg == pytest.approx(np.linalg.norm(rep.beta_cg * np.sqrt(var[0])), rel=1e-12)
    assert rep.plotted == "cg"


def test_plug_in_rkhs_norm_is_flagged_and_bounded() -> None:
    """Without a configured B the plug-in ‖μ_j‖_k is used, flagged, and ≤ √N (it equals
    sqrt(yᵀC⁻¹K_cC⁻¹y)/a_j ≤ sqrt(yᵀC⁻¹y)/a_j = √N at the profiled amplitude)."""
    rng = np.random.default_rng(2)
    gp = SlidingWindowGP(GPConfig())
    x = rng.normal(size=(100, 12))
    for xi in x:
        gp.add(xi, np.sin(xi[:6]) + 0.05 * rng.normal(size=6))
    gp.fit_hyperparameters()
    rep = gp.bound(0.95)
    assert rep.rkhs_norm_is_estimate
    assert np.all(rep.rkhs_norm_bound > 0)
    assert np.all(rep.rkhs_norm_bound <= math.sqrt(100) * (1 + 1e-9))
    assert rep.std_at_x is None and rep.delta_bar_cg is None

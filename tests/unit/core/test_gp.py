"""companion.core.gp against scikit-learn's GaussianProcessRegressor and against itself.

References: scikit-learn's GP (an independent implementation of the same model), the
closed form of the log marginal likelihood (Rasmussen & Williams 2006, eq. 2.30), central
finite differences for its gradient, and a full refactorization for the O(n²) window
updates.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as Const
from threadpoolctl import threadpool_limits

from companion.core.gp import (
    GPConfig,
    GPConfigError,
    GPHyperparameters,
    GPInputError,
    GPNotEnoughDataError,
    SlidingWindowGP,
    block_index,
    embed_state,
    input_dim,
    log_marginal_likelihood,
)

# Tolerance for agreement with scikit-learn: both sides factor the same matrix
# C = K + σ²I in double precision. With ρ = σ_n/σ_f = 0.2, cond(C) ≤ 1 + n/ρ² ≈ 6e3, so
# the forward error of a Cholesky solve is about cond·ε ≈ 1e-12 relative on O(1) outputs;
# 1e-8 leaves a wide margin for summation order while any modelling difference (a factor
# ½ in the exponent, noise in or out of the variance, a scale convention) shows at ≥ 1e-4.
SKLEARN_TOL = 1e-8


def _window(rng: np.random.Generator, n: int, d: int = 12, noise: float = 0.05):
    """Inputs on a smooth random walk (like a flown trajectory) and smooth outputs whose
    angular and linear parts differ in scale, plus Gaussian noise."""
    steps = rng.normal(scale=0.15, size=(n, d))
    x = np.cumsum(steps, axis=0) + rng.normal(scale=0.3, size=d)
    w = rng.normal(size=(d, 6))
    y = np.sin(x @ w / np.sqrt(d)) * np.array([2.0, 2.0, 2.0, 0.5, 0.5, 0.5])
    return x, y + noise * rng.normal(size=y.shape)


def _hyp(d: int, rng: np.random.Generator, ard: bool, shared_amp: bool = False,
         noise_ratio: float = 0.2) -> GPHyperparameters:
    amp = np.full(6, 1.3) if shared_amp else np.array([2.0, 1.5, 1.8, 0.4, 0.6, 0.5])
    return GPHyperparameters(
        input_center=rng.normal(scale=0.1, size=d),
        input_scale=np.repeat([1.1, 0.7, 0.9, 1.3], [3, d - 9, 3, 3]),
        length_scale=rng.uniform(1.5, 3.0, size=d if ard else 1),
        noise_ratio=noise_ratio,
        signal_std=amp,
    )


def _filled(cfg: GPConfig, hyp: GPHyperparameters, x: np.ndarray, y: np.ndarray) -> SlidingWindowGP:
    gp = SlidingWindowGP(cfg)
    gp.set_hyperparameters(hyp)
    for xi, yi in zip(x, y):
        gp.add(xi, yi)
    return gp


def _queries(rng: np.random.Generator, x: np.ndarray, k: int = 20) -> np.ndarray:
    """Half near training points (small variance), half farther away (near-prior variance)."""
    near = x[rng.integers(len(x), size=k // 2)] + rng.normal(scale=0.05, size=(k // 2, x.shape[1]))
    far = x[rng.integers(len(x), size=k - k // 2)] + rng.normal(scale=1.5, size=(k - k // 2, x.shape[1]))
    return np.vstack([near, far])


@pytest.mark.parametrize(("rotation", "ard"), [("log", False), ("log", True), ("vec", False)])
def test_matches_sklearn_per_output_fixed_hyperparameters(rotation: str, ard: bool) -> None:
    """Output j of our GP is scikit-learn's GPR with C(a_j²)·RBF(ℓ), alpha = (a_j ρ)²."""
    rng = np.random.default_rng(1)
    d = input_dim(rotation)
    x, y = _window(rng, 250, d)
    hyp = _hyp(d, rng, ard)
    gp = _filled(GPConfig(rotation_embedding=rotation, ard=ard), hyp, x, y)
    xq = _queries(rng, x)
    mean, var = gp.predict_many(xq)
    x_std = (x - hyp.input_center) / hyp.input_scale
    xq_std = (xq - hyp.input_center) / hyp.input_scale
    ls = hyp.length_scale if ard else float(hyp.length_scale[0])
    for j in range(6):
        a2 = hyp.signal_std[j] ** 2
        kernel = Const(a2, "fixed") * RBF(ls, "fixed")
        ref = GaussianProcessRegressor(kernel, alpha=a2 * hyp.noise_ratio**2, optimizer=None)
        ref.fit(x_std, y[:, j])
        mu_ref, sd_ref = ref.predict(xq_std, return_std=True)
        np.testing.assert_allclose(mean[:, j], mu_ref, rtol=0, atol=SKLEARN_TOL)
        np.testing.assert_allclose(var[:, j], sd_ref**2, rtol=0, atol=SKLEARN_TOL)
    # The queries really span small and near-prior variances (so the test is not one-sided).
    assert var[:10].max() < 0.2 * var[10:].max()


def test_matches_sklearn_shared_amplitude_multi_output_and_hot_path() -> None:
    """One sklearn GPR with a (n, 6) target = our shared-amplitude GP; predict == predict_many."""
    rng = np.random.default_rng(2)
    x, y = _window(rng, 250)
    hyp = _hyp(12, rng, ard=False, shared_amp=True)
    gp = _filled(GPConfig(per_output_amplitude=False), hyp, x, y)
    a2 = hyp.signal_std[0] ** 2
    kernel = Const(a2, "fixed") * RBF(float(hyp.length_scale[0]), "fixed")
    ref = GaussianProcessRegressor(kernel, alpha=a2 * hyp.noise_ratio**2, optimizer=None)
    ref.fit((x - hyp.input_center) / hyp.input_scale, y)
    xq = _queries(rng, x)
    mu_ref, sd_ref = ref.predict((xq - hyp.input_center) / hyp.input_scale, return_std=True)
    for i, xi in enumerate(xq):
        mean, var = gp.predict(xi)
        np.testing.assert_allclose(mean, mu_ref[i], rtol=0, atol=SKLEARN_TOL)
        np.testing.assert_allclose(var, sd_ref[i] ** 2, rtol=0, atol=SKLEARN_TOL)
    # LML: sklearn sums the per-output LMLs of a multi-output target, as we do.
    assert gp.log_marginal_likelihood() == pytest.approx(ref.log_marginal_likelihood_value_, rel=1e-10)


@pytest.mark.parametrize("ard", [False, True])
@pytest.mark.parametrize("per_output", [False, True])
def test_lml_gradient_matches_central_differences(ard: bool, per_output: bool) -> None:
    """Analytic gradient of the profiled LML vs central differences (step 1e-5 in log space:
    truncation O(h²) ≈ 1e-10 relative, round-off ε·|LML|/h ≈ 1e-9; tolerance 1e-6 relative)."""
    rng = np.random.default_rng(3)
    x, y = _window(rng, 80)
    x_std = (x - x.mean(0)) / x.std(0)
    theta = np.concatenate([rng.uniform(0.3, 1.2, size=12 if ard else 1), [np.log(0.15)]])
    lml, grad = log_marginal_likelihood(theta, x_std, y, ard=ard, per_output_amplitude=per_output)
    h = 1e-5
    fd = np.empty_like(theta)
    for k in range(theta.size):
        e = np.zeros_like(theta)
        e[k] = h
        lp, _ = log_marginal_likelihood(theta + e, x_std, y, ard=ard, per_output_amplitude=per_output)
        lm, _ = log_marginal_likelihood(theta - e, x_std, y, ard=ard, per_output_amplitude=per_output)
        fd[k] = (lp - lm) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6 * abs(lml) * 1e-3)


def test_lml_matches_sklearn_per_output_sum() -> None:
    """With per-output amplitudes the LML is the sum of six sklearn single-output LMLs."""
    rng = np.random.default_rng(4)
    x, y = _window(rng, 150)
    hyp = _hyp(12, rng, ard=True)
    gp = _filled(GPConfig(ard=True), hyp, x, y)
    total = 0.0
    for j in range(6):
        a2 = hyp.signal_std[j] ** 2
        kernel = Const(a2, "fixed") * RBF(hyp.length_scale, "fixed")
        ref = GaussianProcessRegressor(kernel, alpha=a2 * hyp.noise_ratio**2, optimizer=None)
        total += ref.fit((x - hyp.input_center) / hyp.input_scale, y[:, j]).log_marginal_likelihood_value_
    assert gp.log_marginal_likelihood() == pytest.approx(total, rel=1e-10)


@pytest.mark.parametrize("ard", [False, True])
def test_fitted_lml_at_least_sklearn_optimizer(ard: bool) -> None:
    """Our multi-start fit reaches at least the LML scikit-learn's optimizer finds for the same
    model (shared amplitude, SE kernel, white noise) on the same standardized data. Both LMLs
    are evaluated by scikit-learn. Tolerance 1e-6 nats: the L-BFGS-B stopping tests of both
    sides leave ~1e-7 of the optimum."""
    rng = np.random.default_rng(5)
    x, y = _window(rng, 250, noise=0.15)
    cfg = GPConfig(ard=ard, per_output_amplitude=False, n_restarts=3)
    gp = SlidingWindowGP(cfg)
    for xi, yi in zip(x, y):
        gp.add(xi, yi)
    fit = gp.fit_hyperparameters(rng=np.random.default_rng(0))
    hyp = fit.hyperparameters
    x_std = (x - hyp.input_center) / hyp.input_scale
    kernel = Const(1.0, (1e-4, 1e4)) * RBF(np.ones(12) if ard else 1.0, cfg.length_scale_bounds) \
        + WhiteKernel(0.01, (1e-6, 1e2))
    ref = GaussianProcessRegressor(kernel, n_restarts_optimizer=1 if ard else 3, random_state=0)
    with warnings.catch_warnings(), threadpool_limits(limits=1):
        # sklearn's own optimizer may stop at its iteration cap; that is its result. One BLAS
        # thread: numpy's and scipy's OpenBLAS copies oversubscribe two cores (PAPER_NOTES).
        warnings.simplefilter("ignore", ConvergenceWarning)
        ref.fit(x_std, y)
    a2 = hyp.signal_std[0] ** 2
    theta_ours = np.log(np.concatenate([[a2], hyp.length_scale, [a2 * hyp.noise_ratio**2]]))
    ours_by_sklearn = ref.log_marginal_likelihood(theta_ours)
    assert ours_by_sklearn == pytest.approx(fit.log_marginal_likelihood, rel=1e-9)
    assert ours_by_sklearn >= ref.log_marginal_likelihood_value_ - 1e-6
    # Sanity: the optimum is interior for the noise ratio, so the boxes did not decide it.
    lo, hi = cfg.noise_ratio_bounds
    assert lo * 1.01 < hyp.noise_ratio < hi / 1.01


def _sklearn_sum_objective(x_std: np.ndarray, y: np.ndarray, ard: bool):
    """-(sum of six scikit-learn LMLs) and its gradient in the UNprofiled parameters
    p = [log a_j² (6), log ℓ (1 or d), log ρ²]: output j is C(a_j²)·RBF(ℓ) + White(a_j² ρ²),
    one ℓ and one ρ shared by the six (the default model), amplitudes free (not profiled).
    sklearn's theta_j = [log a_j², log ℓ, log(a_j² ρ²)]; its analytic gradient is mapped by
    the chain rule."""
    d = x_std.shape[1]
    n_ls = d if ard else 1
    # optimizer=None: sklearn only stores the data; the wide boxes keep every theta admissible
    kernel = Const(1.0, (1e-300, 1e300)) * RBF(np.ones(d) if ard else 1.0, (1e-300, 1e300)) \
        + WhiteKernel(0.01, (1e-300, 1e300))
    refs = [GaussianProcessRegressor(kernel, optimizer=None).fit(x_std, y[:, j]) for j in range(6)]

    def obj(p: np.ndarray) -> tuple[float, np.ndarray]:
        s, L, r = p[:6], p[6:6 + n_ls], p[-1]
        total, grad = 0.0, np.zeros_like(p)
        for j, ref in enumerate(refs):
            lml, g = ref.log_marginal_likelihood(np.concatenate([[s[j]], L, [s[j] + r]]), eval_gradient=True)
            total += lml
            grad[j] += g[0] + g[-1]
            grad[6:6 + n_ls] += g[1:-1]
            grad[-1] += g[-1]
        return -total, -grad

    return obj


@pytest.mark.parametrize("ard", [False, True])
def test_fitted_lml_at_least_scipy_optimizer_default_per_output_amplitude(ard: bool) -> None:
    """Default model (per-output amplitudes a_j, shared ℓ and ρ): our fit, which profiles the
    a_j out in closed form, reaches at least the best LML that scipy.optimize.minimize
    (L-BFGS-B, scikit-learn's analytic LML gradients, chain rule) finds on the UNprofiled
    objective (the sum of six scikit-learn single-output LMLs over a_j², ℓ, ρ²) from 12 seeded
    random starts (4 with ARD) plus the config's initial point, within the same ℓ and ρ
    boxes. Both LMLs are evaluated by scikit-learn. Tolerance 1e-6 nats as above (stopping
    tests of both optimizers)."""
    rng = np.random.default_rng(6)
    x, y = _window(rng, 150, noise=0.15)
    cfg = GPConfig(ard=ard)
    assert cfg.per_output_amplitude  # the default
    gp = SlidingWindowGP(cfg)
    for xi, yi in zip(x, y):
        gp.add(xi, yi)
    fit = gp.fit_hyperparameters(rng=np.random.default_rng(0))
    hyp = fit.hyperparameters
    x_std = (x - hyp.input_center) / hyp.input_scale
    obj = _sklearn_sum_objective(x_std, y, ard)
    n_ls = x.shape[1] if ard else 1
    ls_lo, ls_hi = np.log(cfg.length_scale_bounds)
    r_lo, r_hi = 2 * np.log(cfg.noise_ratio_bounds)
    bounds = [(-20.0, 20.0)] * 6 + [(ls_lo, ls_hi)] * n_ls + [(r_lo, r_hi)]
    starts = [np.concatenate([2 * np.log(cfg.init_signal_std), np.full(n_ls, np.log(cfg.init_length_scale)),
                              [2 * np.log(cfg.init_noise_ratio)]])]
    srng = np.random.default_rng(1)
    for _ in range(4 if ard else 12):
        starts.append(np.concatenate([srng.uniform(-4, 4, 6), srng.uniform(np.log(0.2), np.log(20.0), n_ls),
                                      [srng.uniform(r_lo, 0.0)]]))
    with threadpool_limits(limits=1):
        best = max(-minimize(obj, p0, jac=True, method="L-BFGS-B", bounds=bounds,
                             options={"maxiter": 1000}).fun for p0 in starts)
        p_ours = np.concatenate([2 * np.log(hyp.signal_std), np.log(hyp.length_scale), [2 * np.log(hyp.noise_ratio)]])
        ours_by_sklearn = -obj(p_ours)[0]
    print(f"default GP (ard={ard}): our fitted LML {ours_by_sklearn:.6f}, scipy multi-start on the sklearn sum {best:.6f}")
    assert ours_by_sklearn == pytest.approx(fit.log_marginal_likelihood, rel=1e-9)
    assert ours_by_sklearn >= best - 1e-6
    lo, hi = cfg.noise_ratio_bounds
    assert lo * 1.01 < hyp.noise_ratio < hi / 1.01  # interior optimum: the boxes did not decide it


@pytest.mark.parametrize("n_extra", [1, 300])
def test_window_slide_equals_full_refit(n_extra: int) -> None:
    """Appending to a full window (drop oldest + append, O(n²)) equals a refit on the same 250
    points to 1e-10: the updates are orthogonal (Householder) or block-inverse steps, backward
    stable, and after 300 slides the observed difference is ~1e-15 on O(1) values."""
    rng = np.random.default_rng(6)
    x, y = _window(rng, 250 + n_extra)
    hyp = _hyp(12, rng, ard=False)
    cfg = GPConfig(refactor_every=10**9)
    slid = _filled(cfg, hyp, x, y)
    fresh = _filled(cfg, hyp, x[n_extra:], y[n_extra:])
    fresh.refactor()
    assert slid.n_points == 250
    np.testing.assert_array_equal(slid.x_embedded, x[n_extra:])
    xq = _queries(rng, x[n_extra:])
    m1, v1 = slid.predict_many(xq)
    m2, v2 = fresh.predict_many(xq)
    np.testing.assert_allclose(m1, m2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-10)
    assert slid.log_marginal_likelihood() == pytest.approx(fresh.log_marginal_likelihood(), abs=1e-10 * 250)
    b1, b2 = slid.bound(0.95), fresh.bound(0.95)
    assert b1.information_gain_nats == pytest.approx(b2.information_gain_nats, abs=1e-10 * 250)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), window=st.integers(2, 12), n=st.integers(1, 40),
       noise_ratio=st.sampled_from([1e-3, 0.05, 0.5]))
def test_property_slide_refit_and_variance_bounds(seed: int, window: int, n: int, noise_ratio: float) -> None:
    """Random windows: variance in [0, a_j²] (0 ≤ posterior ≤ prior), the hot-path predict equals
    the batch one, and any sequence of slides equals a refit (1e-9: ρ down to 1e-3 makes
    cond(C) up to ~1e7 here)."""
    rng = np.random.default_rng(seed)
    x, y = _window(rng, n)
    hyp = _hyp(12, rng, ard=bool(seed % 2), noise_ratio=noise_ratio)
    cfg = GPConfig(window_size=window, ard=bool(seed % 2), refactor_every=10**9)
    gp = _filled(cfg, hyp, x, y)
    assert gp.n_points == min(n, window)
    xq = _queries(rng, x, 6)
    mean, var = gp.predict_many(xq)
    assert np.all(var >= 0.0)
    assert np.all(var <= hyp.signal_std**2 * (1 + 1e-12))
    for i in range(len(xq)):
        m_i, v_i = gp.predict(xq[i])
        np.testing.assert_allclose(m_i, mean[i], rtol=0, atol=1e-12 * (1 + np.abs(mean[i]).max()))
        np.testing.assert_allclose(v_i, var[i], rtol=0, atol=1e-12)
    gp_ref = _filled(cfg, hyp, x[-window:], y[-window:])
    gp_ref.refactor()
    m_ref, v_ref = gp_ref.predict_many(xq)
    np.testing.assert_allclose(mean, m_ref, rtol=0, atol=1e-9 * (1 + np.abs(m_ref).max()))
    np.testing.assert_allclose(var, v_ref, rtol=0, atol=1e-9)


def test_empty_window_returns_prior_and_fit_needs_data() -> None:
    gp = SlidingWindowGP(GPConfig())
    mean, var = gp.predict(np.zeros(12))
    np.testing.assert_array_equal(mean, np.zeros(6))
    np.testing.assert_allclose(var, np.asarray(GPConfig().init_signal_std) ** 2, rtol=1e-15)
    with pytest.raises(GPNotEnoughDataError):
        gp.fit_hyperparameters()
    with pytest.raises(GPNotEnoughDataError):
        gp.bound(0.95)


def test_bad_inputs_raise_typed_errors() -> None:
    gp = SlidingWindowGP(GPConfig())
    with pytest.raises(GPInputError):
        gp.add(np.zeros(11), np.zeros(6))
    with pytest.raises(GPInputError):
        gp.add(np.zeros(12), np.array([0, 0, 0, 0, 0, np.nan]))
    with pytest.raises(GPInputError):
        gp.predict(np.zeros(18))
    with pytest.raises(GPConfigError):
        GPConfig(rotation_embedding="quat")
    with pytest.raises(GPConfigError):
        GPConfig(init_noise_ratio=100.0)
    hyp = _hyp(12, np.random.default_rng(0), ard=False)
    with pytest.raises(GPConfigError):
        gp.set_hyperparameters(GPHyperparameters(hyp.input_center, hyp.input_scale,
                                                 hyp.length_scale, 0.0, hyp.signal_std))


def test_fit_is_deterministic_without_rng_and_improves_lml() -> None:
    """Two fits without an rng give the same hyperparameters; the fit does not lower the LML
    of the re-standardized initial hyperparameters (it starts from them)."""
    rng = np.random.default_rng(7)
    x, y = _window(rng, 120, noise=0.1)
    results = []
    for _ in range(2):
        gp = SlidingWindowGP(GPConfig(n_restarts=2))
        for xi, yi in zip(x, y):
            gp.add(xi, yi)
        results.append(gp.fit_hyperparameters())
    h0, h1 = results[0].hyperparameters, results[1].hyperparameters
    np.testing.assert_array_equal(h0.length_scale, h1.length_scale)
    assert results[0].log_marginal_likelihood == results[1].log_marginal_likelihood
    assert gp.log_marginal_likelihood() == pytest.approx(results[1].log_marginal_likelihood, rel=1e-9)
    x_std = (x - h1.input_center) / h1.input_scale
    lml_init, _ = log_marginal_likelihood(np.log([1.0, 0.1]), x_std, y, ard=False, per_output_amplitude=True)
    assert results[1].log_marginal_likelihood >= lml_init


def test_embed_state_blocks_against_scipy() -> None:
    """Embedding layout [q | log R or vec R | Ω | v]; log R is scipy's rotation vector."""
    rot = Rotation.from_rotvec([0.1, -0.4, 1.2])
    R = rot.as_matrix()
    q, om, v = np.array([1.0, 2.0, -3.0]), np.array([0.1, 0.2, 0.3]), np.array([4.0, 5.0, 6.0])
    e = embed_state(R, q, om, v)
    np.testing.assert_allclose(e, np.concatenate([q, [0.1, -0.4, 1.2], om, v]), atol=1e-12)
    ev = embed_state(R, q, om, v, rotation="vec")
    np.testing.assert_allclose(ev[3:12], R.reshape(9), atol=0)
    assert e.shape == (input_dim("log"),) and ev.shape == (input_dim("vec"),)
    np.testing.assert_array_equal(np.bincount(block_index("vec")), [3, 9, 3, 3])
    with pytest.raises(GPInputError):
        embed_state(np.eye(2), q, om, v)


def test_periodic_refactor_changes_nothing_but_round_off() -> None:
    """refactor_every = 3 (a full refit every third add) vs never: same predictions to 1e-12
    (both are exact up to round-off on a window with cond(C) ≈ 6e3)."""
    rng = np.random.default_rng(8)
    x, y = _window(rng, 60)
    hyp = _hyp(12, rng, ard=False)
    often = _filled(GPConfig(window_size=40, refactor_every=3), hyp, x, y)
    never = _filled(GPConfig(window_size=40, refactor_every=10**9), hyp, x, y)
    xq = _queries(rng, x[-40:])
    for a, b in zip(often.predict_many(xq), never.predict_many(xq)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_fit_standardizes_per_block_with_floors() -> None:
    """After a fit each block has ONE scale: its RMS std over the window, or the configured
    floor when the block barely moves (here Ω is constant: hover-like)."""
    rng = np.random.default_rng(9)
    x, y = _window(rng, 100)
    x[:, 6:9] = 0.3  # Ω block constant
    cfg = GPConfig(n_restarts=1)
    gp = SlidingWindowGP(cfg)
    for xi, yi in zip(x, y):
        gp.add(xi, yi)
    hyp = gp.fit_hyperparameters().hyperparameters
    blocks = block_index("log")
    for b in range(4):
        expected = max(np.sqrt(x[:, blocks == b].var(axis=0).mean()), cfg.block_std_floor[b])
        np.testing.assert_allclose(hyp.input_scale[blocks == b], expected, rtol=1e-12)
    assert hyp.input_scale[6] == cfg.block_std_floor[2]
    np.testing.assert_allclose(hyp.input_center, x.mean(axis=0), rtol=1e-12)


def test_singular_append_raises_and_leaves_a_consistent_window() -> None:
    """With ρ = 1e-9 a duplicate input makes C numerically singular: add raises
    GPNumericalError; a full window has already forgotten its oldest point and must then
    hold exactly the others, equal to a refit on them."""
    from companion.core.gp import GPNumericalError

    rng = np.random.default_rng(10)
    hyp = _hyp(12, rng, ard=False, noise_ratio=1e-9)
    x = rng.normal(size=(3, 12))
    gp = _filled(GPConfig(window_size=3, refactor_every=10**9), hyp, x, rng.normal(size=(3, 6)))
    with pytest.raises(GPNumericalError):
        gp.add(x[2], np.zeros(6))
    assert gp.n_points == 2
    np.testing.assert_array_equal(gp.x_embedded, x[1:])
    ref = _filled(GPConfig(window_size=3), hyp, gp.x_embedded, gp.y)
    xq = rng.normal(size=(4, 12))
    for a, b in zip(gp.predict_many(xq), ref.predict_many(xq)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    gp.add(x[0], np.ones(6))  # the window keeps working
    assert gp.n_points == 3


def test_gp_modules_are_pure() -> None:
    """STYLE habit 1 (pure core): the GP modules import no I/O, network or MAVLink module and
    call neither print nor open (checked on their syntax trees; scipy itself imports socket)."""
    import ast
    import importlib.util

    banned_modules = {"socket", "asyncio", "subprocess", "pymavlink", "logging", "os", "io", "pathlib"}
    for name in ("companion.core.gp", "companion.core.gp_bound"):
        spec = importlib.util.find_spec(name)
        assert spec is not None and spec.origin is not None
        with open(spec.origin, encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert not {a.name.split(".")[0] for a in node.names} & banned_modules, name
            elif isinstance(node, ast.ImportFrom):
                assert (node.module or "").split(".")[0] not in banned_modules, name
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id not in {"print", "open", "input", "exit"}, name

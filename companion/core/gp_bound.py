"""Statistics of the GP window: the evidence that picks the hyperparameters, and the
model-error bound of Lemma 1 (paper §IV) in two forms. Pure functions, no state.

Log marginal likelihood (Rasmussen & Williams 2006, eq. 2.30), for output j ~ GP(0, a_j² c)
with noise a_j² ρ², C = K_c + ρ² I shared by the six outputs::

    LML = Σ_j [ −½ y_jᵀC⁻¹y_j / a_j² − ½ log det C − n log a_j − (n/2) log 2π ]

:func:`log_marginal_likelihood` profiles the amplitudes out (a_j² = y_jᵀC⁻¹y_j / n, or the
pooled value for one shared amplitude) and returns the analytic gradient in
theta = [log ℓ (1 or d), log ρ]; :func:`maximize_lml` runs L-BFGS-B from several starts.

Lemma 1 bounds the GP's model error per agent as

    ‖μ(p) − f_uk(p)‖ ≤ Δ̄(p) = ‖βᵀ Σ^{1/2}(p)‖ = sqrt(Σ_j β_j² σ_j²(p))

with probability at least δ, where σ_j(p) is the posterior standard deviation of output j
and β ∈ R⁶. Two choices of β are computed here:

* **printed** (the paper's, after Srinivas et al. 2012, Theorem 6)::

      β_j = sqrt(2 B_j² + 300 γ ln³((N + 1) / δ_f))

  It grows like ln³ and is vacuous: at N = 250, δ = 0.95 it is 2.3·10³ on a window flown
  along a circle (γ ≈ 16–20 nats) and 0.7–1.4·10⁴ on 12-D random windows (γ ≈ 140–560);
  PAPER_NOTES 13 quotes 1.4–2.4·10⁴.

* **Chowdhury–Gopalan** style::

      β_j = B_j + R √(2 (γ + 1 + ln(1/δ_f)))

  Chowdhury & Gopalan (2017, Theorem 2) state it for a kernel bounded by 1 and the
  posterior regularized by λ = 1 + η; rescaled so that the regularizer is the GP's own
  noise variance (as Abbasi-Yadkori's self-normalized bound allows; cf. Fiedler, Scherer &
  Trimpe 2021) it reads as above with R in units of σ_n and γ = ½ log det(I + σ_n⁻²K).
  "Style" because we apply it to the GP's own posterior and keep the +1. Values at
  N = 250, δ = 0.95: ≈ 8–12 on the flown window, 24–36 on the random ones (B plug-in).
  This is the one the report plots (``BoundReport.plotted == "cg"``).

Symbols and units:

* δ — the paper's δ: the probability with which the bound holds, jointly over the six
  outputs. Each output is given the failure probability δ_f = 1 − δ^{1/6} (the paper's
  ``1 − δ^{1/6}``), so the six events hold together with probability ≥ δ by
  independence, and with probability ≥ 1 − 6 δ_f by a union bound otherwise.
* N — the number of points in the window.
* γ — the information gain of the window, ½ log det(I + σ_n⁻² K) [nats]. The lemma asks
  for the *maximum* information gain over all data sets of size N; the gain of the data
  actually held is a lower bound of it, so the printed β computed here is, if anything,
  smaller than the lemma's. With one kernel shared by the six outputs (up to a per-output
  amplitude) and a shared noise-to-signal ratio, γ is the same for every output.
* B_j — a bound on the RKHS norm of the true f_uk,j in the GP's kernel for output j
  (dimensionless: the kernel carries the output's units squared). It is unknowable from
  data; ``GPConfig.rkhs_norm_bound`` sets it, and when that is ``None`` the plug-in
  value ‖μ_j‖_k (the RKHS norm of the posterior mean) is used and flagged as an
  estimate (``rkhs_norm_is_estimate``), not a guarantee.
* R — the sub-Gaussian level of the measurement noise in units of the GP's noise standard
  deviation σ_n,j (``GPConfig.noise_subgaussian_ratio``, default 1: the noise is as the
  fitted likelihood says). In these units the regularizer/noise ratio of the
  Chowdhury–Gopalan bound is 1 and the formula above holds as written.

Δ̄ adds rad/s² and m/s² in one norm, as printed; ``per_output_cg`` gives the
componentwise bound β_j σ_j in each output's own unit, which is the figure worth plotting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve, cholesky
from scipy.optimize import minimize
from scipy.spatial.distance import cdist

N_OUTPUTS = 6
"""Outputs of the learned residual: angular rad/s² (3), then linear m/s² (3), se(3) order."""

_LOG_2PI = math.log(2.0 * math.pi)
_AMPLITUDE2_FLOOR = 1e-24  # smallest a_j² [output unit²]: keeps the LML finite for y_j ≡ 0

SRINIVAS_CONSTANT = 300.0
"""The constant of Srinivas et al. (2012), Theorem 6, as the paper's Lemma 1 prints it."""


def log_marginal_likelihood(
    theta: np.ndarray,
    x_std: np.ndarray,
    y: np.ndarray,
    *,
    ard: bool,
    per_output_amplitude: bool,
    sq_diff: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """Profiled LML and its gradient w.r.t. theta = [log ℓ (1 or d), log ρ].

    ``x_std`` (n, d) standardized inputs, ``y`` (n, 6). Amplitudes are at their exact
    maximizer (a_j² = y_jᵀC⁻¹y_j/n, or the pooled value), so by the envelope theorem the
    gradient is ½ tr((Σ_j α_jα_jᵀ/a_j² − 6 C⁻¹) ∂C). ``sq_diff`` optionally passes the
    precomputed squared differences (d, n, n) (ARD) or (n, n) (isotropic).
    Raises numpy.linalg.LinAlgError if C is not positive definite.
    """
    n, d = x_std.shape
    m = y.shape[1]
    ell = np.exp(theta[:-1])
    rho2 = math.exp(2.0 * theta[-1])
    if sq_diff is None:
        sq_diff = _sq_diff(x_std, ard)
    scaled = np.tensordot(1.0 / ell**2, sq_diff, axes=1) if ard else sq_diff / ell[0] ** 2
    kc = np.exp(-0.5 * scaled)
    c = kc + rho2 * np.eye(n)
    lc = cholesky(c, lower=True)
    alpha = cho_solve((lc, True), y)
    q = np.einsum("ij,ij->j", y, alpha)
    logdet = 2.0 * float(np.sum(np.log(np.diag(lc))))
    a2 = profile_amplitude2(q, n, per_output_amplitude)
    lml = float(np.sum(-0.5 * q / a2 - 0.5 * logdet - 0.5 * n * np.log(a2) - 0.5 * n * _LOG_2PI))
    w = (alpha / a2) @ alpha.T - m * cho_solve((lc, True), np.eye(n))
    wk = w * kc
    if ard:
        g_ell = 0.5 * np.tensordot(sq_diff, wk, axes=([1, 2], [0, 1])) / ell**2
    else:
        g_ell = np.array([0.5 * float(np.sum(wk * scaled))])
    g_rho = rho2 * float(np.trace(w))
    return lml, np.concatenate([g_ell, [g_rho]])


def profile_amplitude2(q: np.ndarray, n: int, per_output: bool) -> np.ndarray:
    """Maximizing a_j² = q_j/n, q_j = y_jᵀC⁻¹y_j (or pooled), floored so that an all-zero
    output keeps the LML finite."""
    a2 = q / n if per_output else np.full(q.shape[0], q.sum() / (n * q.shape[0]))
    return np.maximum(a2, _AMPLITUDE2_FLOOR)


def _sq_diff(x_std: np.ndarray, ard: bool) -> np.ndarray:
    if ard:
        diff = x_std[:, None, :] - x_std[None, :, :]
        return np.ascontiguousarray(np.moveaxis(diff**2, 2, 0))
    return cdist(x_std, x_std, "sqeuclidean")


@dataclass(frozen=True)
class LmlFit:
    """Best start of :func:`maximize_lml`."""

    theta: np.ndarray  # [log ℓ (1 or d), log ρ]
    lml: float  # profiled LML at theta [nats]
    amplitude2: np.ndarray  # (6,) a_j² at theta [output unit²]
    n_evaluations: int
    converged: bool  # L-BFGS-B success flag of the best start


def maximize_lml(x_std: np.ndarray, y: np.ndarray, starts: list[np.ndarray], lo: np.ndarray,
                 hi: np.ndarray, *, ard: bool, per_output_amplitude: bool, max_iter: int) -> LmlFit:
    """Maximize the profiled LML over theta in the box [lo, hi] with L-BFGS-B from each start
    (analytic gradient); an evaluation whose C is not positive definite counts as −∞."""
    sq = _sq_diff(x_std, ard)
    count = [0]

    def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
        count[0] += 1
        try:
            lml, grad = log_marginal_likelihood(theta, x_std, y, ard=ard,
                                                per_output_amplitude=per_output_amplitude, sq_diff=sq)
        except np.linalg.LinAlgError:
            return 1e300, np.zeros_like(theta)
        return -lml, -grad

    best = None
    for th0 in starts:
        res = minimize(objective, np.clip(th0, lo, hi), jac=True, method="L-BFGS-B",
                       bounds=list(zip(lo, hi)), options={"maxiter": max_iter})
        if best is None or res.fun < best.fun:
            best = res
    if best is None:
        raise ValueError("maximize_lml needs at least one start")
    ell = np.exp(best.x[:-1])
    scaled = np.tensordot(1.0 / ell**2, sq, axes=1) if ard else sq / ell[0] ** 2
    c = np.exp(-0.5 * scaled) + math.exp(2.0 * best.x[-1]) * np.eye(len(y))
    q = np.einsum("ij,ij->j", y, cho_solve((cholesky(c, lower=True), True), y))
    return LmlFit(theta=best.x, lml=-float(best.fun), amplitude2=profile_amplitude2(q, len(y), per_output_amplitude),
                  n_evaluations=count[0], converged=bool(best.success))


def per_output_failure_prob(delta: float) -> float:
    """δ_f = 1 − δ^{1/6}: failure probability per output so that all six hold with prob δ."""
    if not 0.0 < delta < 1.0:
        raise ValueError(f"delta must lie in (0, 1), got {delta!r}")
    return 1.0 - delta ** (1.0 / N_OUTPUTS)


def information_gain_nats(logdet_c: float, n_points: int, noise_ratio: float) -> float:
    """γ = ½ log det(I + K_c/ρ²) from log det(K_c + ρ² I) of the unit-amplitude Gram matrix.

    ``noise_ratio`` ρ = σ_n/σ_f (dimensionless). log det(I + K_c/ρ²) = log det(K_c + ρ² I)
    − N log ρ²; the per-output amplitude cancels, so γ is the same for every output.
    """
    return 0.5 * (logdet_c - n_points * math.log(noise_ratio**2))


def beta_printed(rkhs_norm: np.ndarray, gamma: float, n_points: int, delta: float) -> np.ndarray:
    """The paper's β_j = sqrt(2 B_j² + 300 γ ln³((N + 1)/δ_f)) (dimensionless, shape (6,))."""
    b = np.asarray(rkhs_norm, dtype=float)
    log_term = math.log((n_points + 1) / per_output_failure_prob(delta))
    return np.sqrt(2.0 * b**2 + SRINIVAS_CONSTANT * gamma * log_term**3)


def beta_chowdhury_gopalan(
    rkhs_norm: np.ndarray, noise_ratio_r: float, gamma: float, delta: float
) -> np.ndarray:
    """β_j = B_j + R sqrt(2 (γ + 1 + ln(1/δ_f))) (dimensionless, shape (6,))."""
    b = np.asarray(rkhs_norm, dtype=float)
    log_term = math.log(1.0 / per_output_failure_prob(delta))
    return b + noise_ratio_r * math.sqrt(2.0 * (gamma + 1.0 + log_term))


def delta_bar(beta: np.ndarray, std: np.ndarray) -> float:
    """Δ̄ = ‖βᵀ Σ^{1/2}‖ = sqrt(Σ_j β_j² σ_j²) for a diagonal Σ = diag(σ_j²)."""
    return float(np.sqrt(np.sum((np.asarray(beta) * np.asarray(std)) ** 2)))


@dataclass(frozen=True)
class BoundReport:
    """Lemma 1's bound for the current window, both forms (see the module docstring).

    Arrays have shape (6,) in se(3) order (angular, then linear). The ``*_at_x`` fields
    and Δ̄ values are ``None`` when no query point was given.
    """

    n_points: int
    """N, the number of points in the window."""
    delta: float
    """Joint confidence δ of the six outputs (the paper's δ)."""
    failure_prob_per_output: float
    """δ_f = 1 − δ^{1/6}."""
    information_gain_nats: float
    """γ = ½ log det(I + σ_n⁻² K) of the window [nats]."""
    rkhs_norm_bound: np.ndarray
    """B_j, dimensionless (configured, or the plug-in ‖μ_j‖_k)."""
    rkhs_norm_is_estimate: bool
    """True when B_j is the plug-in estimate rather than a configured bound."""
    noise_ratio_r: float
    """R, sub-Gaussian noise level in units of the GP's noise std."""
    beta_printed: np.ndarray
    """Srinivas-style β of the paper's Lemma 1."""
    beta_cg: np.ndarray
    """Chowdhury–Gopalan-style β."""
    std_at_x: np.ndarray | None = None
    """Posterior std σ_j(x) [rad/s² ×3, m/s² ×3]."""
    per_output_cg: np.ndarray | None = None
    """β_cg,j σ_j(x), each in its own output unit."""
    delta_bar_printed: float | None = None
    """Δ̄(x) with the printed β (mixed units, as printed)."""
    delta_bar_cg: float | None = None
    """Δ̄(x) with the Chowdhury–Gopalan β (mixed units, as printed)."""
    plotted: str = "cg"
    """Which form the report plots: the Chowdhury–Gopalan one (the printed one is vacuous)."""


def make_bound_report(
    *,
    n_points: int,
    delta: float,
    logdet_c: float,
    noise_ratio: float,
    rkhs_norm: np.ndarray,
    rkhs_norm_is_estimate: bool,
    noise_ratio_r: float,
    std_at_x: np.ndarray | None,
) -> BoundReport:
    """Assemble a :class:`BoundReport` from the window's log-determinant and norms."""
    gamma = information_gain_nats(logdet_c, n_points, noise_ratio)
    b_pr = beta_printed(rkhs_norm, gamma, n_points, delta)
    b_cg = beta_chowdhury_gopalan(rkhs_norm, noise_ratio_r, gamma, delta)
    extra: dict = {}
    if std_at_x is not None:
        std = np.asarray(std_at_x, dtype=float)
        extra = {
            "std_at_x": std,
            "per_output_cg": b_cg * std,
            "delta_bar_printed": delta_bar(b_pr, std),
            "delta_bar_cg": delta_bar(b_cg, std),
        }
    return BoundReport(
        n_points=n_points,
        delta=delta,
        failure_prob_per_output=per_output_failure_prob(delta),
        information_gain_nats=gamma,
        rkhs_norm_bound=np.asarray(rkhs_norm, dtype=float),
        rkhs_norm_is_estimate=rkhs_norm_is_estimate,
        noise_ratio_r=noise_ratio_r,
        beta_printed=b_pr,
        beta_cg=b_cg,
        **extra,
    )

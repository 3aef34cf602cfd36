"""The model-error bound of Lemma 1 (paper §IV), in two forms.

Lemma 1 bounds the GP's model error per agent as

    ‖μ(p) − f_uk(p)‖ ≤ Δ̄(p) = ‖βᵀ Σ^{1/2}(p)‖ = sqrt(Σ_j β_j² σ_j²(p))

with probability at least δ, where σ_j(p) is the posterior standard deviation of output j
and β ∈ R⁶. Two choices of β are computed here:

* **printed** (the paper's, after Srinivas et al. 2012, Theorem 6)::

      β_j = sqrt(2 B_j² + 300 γ ln³((N + 1) / δ_f))

  It grows like ln³ and is vacuous on our window: about 10⁴ at N = 250 (PAPER_NOTES 13).

* **Chowdhury–Gopalan** style (Chowdhury & Gopalan 2017, Theorem 2, in the form of
  Abbasi-Yadkori's self-normalized bound with the regularizer equal to the GP's noise
  variance)::

      β_j = B_j + R √(2 (γ + 1 + ln(1/δ_f)))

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

N_OUTPUTS = 6
"""Outputs of the learned residual: angular rad/s² (3), then linear m/s² (3), se(3) order."""

SRINIVAS_CONSTANT = 300.0
"""The constant of Srinivas et al. (2012), Theorem 6, as the paper's Lemma 1 prints it."""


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

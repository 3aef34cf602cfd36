"""Sliding-window Gaussian-process model of the unknown dynamics (paper §IV).

What is learned
    An ACCELERATION residual in se(3) order, six outputs, body frame::

        y = ξ̇ − 𝕀♯ ad*_ξ(𝕀ξ) − u − g_body     (ξ = (Ω, v) body rates and velocity, u the
                                              applied body acceleration incl. gravity
                                              compensation; companion.core.control.gp_target)

    components 0–2 angular [rad/s²], 3–5 linear [m/s²]; gravity is known dynamics and is
    removed with the rest. companion.core.control.control_law subtracts the mean μ_GP(p)
    (its ``mu_gp`` argument) as an acceleration (PAPER_NOTES 10: one form everywhere; the
    wrench is 𝕀 μ_GP).

Inputs and embedding (PAPER_NOTES 15)
    p = (R, q, Ω, v) is embedded by :func:`embed_state` as the blocks
    [q (3, m) | rotation (3, rad, the rotation vector log R; or 9, vec R row-major,
    dimensionless) | Ω (3, rad/s) | v (3, m/s)]: 12-D with ``rotation="log"`` (default),
    18-D with ``"vec"``. log R jumps at 180° of rotation; ``"vec"`` is continuous
    everywhere and is the choice when headings sweep through ±180°. Each block is
    standardized by ONE scale (its RMS standard deviation over the window at the last
    hyperparameter fit, floored by ``GPConfig.block_std_floor``; before the first fit
    ``GPConfig.init_block_std``), so an isotropic length-scale is meaningful across metres,
    radians and m/s. Scales stay fixed between fits so window updates stay incremental.
    Wind is time-varying, not a function of the state: the GP learns a state-conditioned
    average of it over the window, and the forgetting window is what lets it track.

Model
    Squared-exponential correlation c(x, x') = exp(−½ Σ_d (x_d − x'_d)²/ℓ_d²) on the
    standardized inputs, isotropic (one ℓ, as in the paper) or ARD (one ℓ per input).
    Output j ~ GP(0, a_j² c) with noise N(0, a_j² ρ²): zero prior mean; one kernel shape
    and one noise-to-signal ratio ρ shared by the six outputs, so a single Cholesky factor
    serves all of them; per-output amplitudes a_j (``per_output_amplitude=True``, since
    rad/s² and m/s² differ in scale; the mean does not depend on a_j) or one shared
    amplitude (the paper's "identical kernels"). Variances returned are of the latent
    function (no observation noise).

Window and updates
    At most ``window_size`` = 250 points (paper §V); adding to a full window drops the
    oldest. Kept is a square factor F with FᵀF = C⁻¹, C = K_c + ρ² I (after a refit
    F = L⁻¹, the inverse Cholesky factor), in fixed buffers whose columns are window slots
    (a ring once full), updated in place. Appending a point is the block inverse:
    l = Fc, d² = 1 + ρ² − ‖l‖², F_new = [[F, 0], [−lᵀF/d, 1/d]]. Dropping the point of slot
    s uses C₋ₛ⁻¹ = Gᵀ(I − ffᵀ/‖f‖²)G for f = F[:, s] and G the other columns: the
    Householder reflection Q with Qf = ∓‖f‖e_s turns the projector into I − e_se_sᵀ, so
    F' = QF with row and column s zeroed (F stops being triangular, which the predictor
    does not need). Both are O(n²) (matrix-vector products and one rank-1 update),
    orthogonal or block-inverse steps, hence backward stable: after 3000 slides a refit
    differs by ~1e-13 even at ρ = 1e-3. Every ``refactor_every`` updates the factor is
    recomputed from scratch anyway. A new point whose Schur pivot d² falls below 1e-10
    (a near-duplicate at tiny ρ) raises GPNumericalError and leaves the other points.

Hot path
    ``predict`` keeps H = [αᵀ; F] (α = C⁻¹Y) and the inputs as [z | −½‖z‖² | −½], so one
    mean + variance of the six outputs is one n × (d + 2) product, one exponential of n
    values and one (6 + n) × n matrix-vector product (bench/bench_gp.py). ``predict``
    allocates its own buffers (re-entrant); ``add``/``fit_hyperparameters`` mutate the
    window and must not run concurrently with it. Pin BLAS to one thread in the control
    loop (threadpoolctl): two OpenBLAS copies on two cores turn a 0.2 ms window update
    into 10 ms.

Hyperparameters
    ``fit_hyperparameters`` (off the hot path: call it occasionally) re-standardizes the
    window and maximizes the log marginal likelihood over log ℓ and log ρ with L-BFGS-B,
    analytic gradient, several starts; the amplitudes a_j are profiled out in closed form
    (a_j² = y_jᵀC⁻¹y_j / n, the exact maximizer), so this is the full maximization.

Public API
    ``GPConfig`` (frozen), ``GPHyperparameters`` (frozen), ``FitResult`` (frozen),
    ``embed_state(R_ned_frd, pos_ned_m, omega_frd_rad_s, vel_frd_m_s, rotation="log")``,
    ``input_dim(rotation)``, ``block_index(rotation)``,
    ``log_marginal_likelihood(theta, x_std, y, ard=..., per_output_amplitude=...) ->
    (lml, grad)`` (defined in companion.core.gp_bound, with ``maximize_lml``),
    ``SlidingWindowGP(config)`` with ``.add(x, y6)``, ``.predict(x) -> (mean (6,),
    var (6,))``, ``.predict_many(X) -> (mean (k, 6), var (k, 6))``,
    ``.fit_hyperparameters(rng=None) -> FitResult``, ``.set_hyperparameters(h)``,
    ``.log_marginal_likelihood()``, ``.bound(delta, x=None) -> BoundReport``,
    ``.refactor()``, ``.clear()``, and properties ``n_points``, ``x_embedded``, ``y``,
    ``hyperparameters``, ``config``. x is always an embedded vector (see
    :func:`embed_state`). Errors: ``GPError`` and subclasses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cholesky
from scipy.linalg.blas import dger as _dger
from scipy.linalg.lapack import dtrtri as _dtrtri
from scipy.spatial.distance import cdist
from scipy.stats import qmc
from threadpoolctl import threadpool_limits

from companion.core.se3 import so3_log
from companion.core.gp_bound import N_OUTPUTS, BoundReport, make_bound_report, maximize_lml
from companion.core.gp_bound import log_marginal_likelihood as log_marginal_likelihood  # re-export

ROTATION_EMBEDDINGS = ("log", "vec")
_LOG_2PI = math.log(2.0 * math.pi)
# Smallest relative Schur pivot d² accepted on append: below it cond(C) ≳ 1e10 and the
# factor loses the digits the predictions need. Legitimate pivots are ≥ ρ² ≥ 1e-6 with the
# default noise_ratio_bounds.
_PIVOT_FLOOR = 1e-10


class GPError(Exception):
    """Base class of the GP's errors."""


class GPConfigError(GPError, ValueError):
    """A GPConfig or hyperparameter value is out of range."""


class GPInputError(GPError, ValueError):
    """An input or output array has the wrong shape or is not finite."""


class GPNotEnoughDataError(GPError):
    """Too few points in the window for the requested operation."""


class GPNumericalError(GPError):
    """The Gram matrix lost positive definiteness (ρ too small for the data)."""


@dataclass(frozen=True)
class GPConfig:
    """GP settings; units in brackets, sources in the comments."""

    window_size: int = 250  # n, points in the sliding window (paper §V: n = 250)
    rotation_embedding: str = "log"  # "log" (rotation vector, 12-D) or "vec" (vec R, 18-D); PAPER_NOTES 15
    ard: bool = False  # one length-scale per input instead of the paper's isotropic one
    per_output_amplitude: bool = True  # a_j per output, or one for all six (paper: identical kernels)
    init_length_scale: float = 1.0  # ℓ before the first fit [standardized units = block stds]
    # a_j before the first fit [rad/s² ×3, m/s² ×3]: order of a 0.02 N m / 0.65 N wrench on the
    # paper's airframe (J ≈ 0.02 kg m², m ≈ 1.3 kg, paper §V)
    init_signal_std: tuple[float, ...] = (1.0, 1.0, 1.0, 0.5, 0.5, 0.5)
    init_noise_ratio: float = 0.1  # ρ = σ_n/a_j before the first fit [-]
    # block scales before the first fit: position [m], rotation [rad], Ω [rad/s], v [m/s]
    init_block_std: tuple[float, float, float, float] = (2.0, 0.3, 0.5, 1.0)
    # smallest block scale when standardizing [m, rad, rad/s, m/s]: a block that barely varies
    # (hover) must not be blown up into noise; rotation ~ the 0.5° attitude noise (paper §V)
    block_std_floor: tuple[float, float, float, float] = (0.05, 0.01, 0.01, 0.02)
    length_scale_bounds: tuple[float, float] = (0.05, 100.0)  # search box for ℓ [standardized]
    noise_ratio_bounds: tuple[float, float] = (1e-3, 10.0)  # search box for ρ; cond(C) ≤ 1 + n/ρ²
    n_restarts: int = 4  # optimizer starts beyond the current and the initial hyperparameters
    max_optimizer_iter: int = 200  # L-BFGS-B iteration cap per start
    min_points_for_fit: int = 10  # fewer: fit_hyperparameters raises GPNotEnoughDataError
    # BLAS threads while fitting (threadpoolctl; None = leave the process setting). One: numpy's
    # and scipy's two OpenBLAS copies on two cores made a 0.7 ms fit 8 ms (PAPER_NOTES,
    # performance numbers); here an ARD evaluation took 53 ms instead of 4 ms
    fit_blas_threads: int | None = 1
    refactor_every: int = 1000  # incremental updates between full refactorizations (round-off)
    rkhs_norm_bound: float | None = None  # B of Lemma 1 [-]; None = plug-in ‖μ_j‖_k (an estimate)
    noise_subgaussian_ratio: float = 1.0  # R of the Chowdhury–Gopalan β, in units of σ_n [-]

    def __post_init__(self) -> None:
        if self.window_size < 2:
            raise GPConfigError(f"window_size must be >= 2, got {self.window_size}")
        if self.rotation_embedding not in ROTATION_EMBEDDINGS:
            raise GPConfigError(f"rotation_embedding must be one of {ROTATION_EMBEDDINGS}")
        if len(self.init_signal_std) != N_OUTPUTS or min(self.init_signal_std) <= 0:
            raise GPConfigError("init_signal_std needs 6 positive values")
        if len(self.init_block_std) != 4 or min(self.init_block_std) <= 0:
            raise GPConfigError("init_block_std needs 4 positive values")
        if len(self.block_std_floor) != 4 or min(self.block_std_floor) <= 0:
            raise GPConfigError("block_std_floor needs 4 positive values")
        for name in ("length_scale_bounds", "noise_ratio_bounds"):
            lo, hi = getattr(self, name)
            if not 0 < lo < hi:
                raise GPConfigError(f"{name} must satisfy 0 < low < high")
        if not self.length_scale_bounds[0] <= self.init_length_scale <= self.length_scale_bounds[1]:
            raise GPConfigError("init_length_scale outside length_scale_bounds")
        if not self.noise_ratio_bounds[0] <= self.init_noise_ratio <= self.noise_ratio_bounds[1]:
            raise GPConfigError("init_noise_ratio outside noise_ratio_bounds")
        if self.n_restarts < 0 or self.max_optimizer_iter < 1 or self.refactor_every < 1:
            raise GPConfigError("n_restarts >= 0, max_optimizer_iter >= 1, refactor_every >= 1")
        if self.fit_blas_threads is not None and self.fit_blas_threads < 1:
            raise GPConfigError("fit_blas_threads must be None or >= 1")
        if self.min_points_for_fit < 2:
            raise GPConfigError("min_points_for_fit must be >= 2")
        if self.rkhs_norm_bound is not None and self.rkhs_norm_bound < 0:
            raise GPConfigError("rkhs_norm_bound must be >= 0")
        if self.noise_subgaussian_ratio <= 0:
            raise GPConfigError("noise_subgaussian_ratio must be > 0")


def input_dim(rotation: str = "log") -> int:
    """Dimension of the embedded input: 12 for "log", 18 for "vec"."""
    if rotation not in ROTATION_EMBEDDINGS:
        raise GPConfigError(f"rotation must be one of {ROTATION_EMBEDDINGS}")
    return 12 if rotation == "log" else 18


def block_index(rotation: str = "log") -> np.ndarray:
    """Block (0 pos, 1 rotation, 2 Ω, 3 v) of each embedded column."""
    n_rot = 3 if rotation == "log" else 9
    return np.repeat(np.arange(4), [3, n_rot, 3, 3])


def embed_state(
    R_ned_frd: np.ndarray,
    pos_ned_m: np.ndarray,
    omega_frd_rad_s: np.ndarray,
    vel_frd_m_s: np.ndarray,
    rotation: str = "log",
) -> np.ndarray:
    """Embed p = (R, q, Ω, v) as [q | log R or vec R | Ω | v] (see the module docstring).

    ``R_ned_frd`` rotates body FRD to NED; Ω and v are body-frame (ξ = g⁻¹ġ). log R is
    companion.core.se3.so3_log (|log R| ≤ π).
    """
    R = np.asarray(R_ned_frd, dtype=float)
    if R.shape != (3, 3):
        raise GPInputError(f"R_ned_frd must be 3x3, got {R.shape}")
    if rotation == "log":
        rot = _log_rotation(R)
    elif rotation == "vec":
        rot = R.reshape(9)
    else:
        raise GPConfigError(f"rotation must be one of {ROTATION_EMBEDDINGS}")
    parts = [np.asarray(a, dtype=float).reshape(3) for a in (pos_ned_m, omega_frd_rad_s, vel_frd_m_s)]
    return np.concatenate([parts[0], rot, parts[1], parts[2]])


def _log_rotation(R: np.ndarray) -> np.ndarray:
    """so3_log for one matrix, scalar fast path away from π (the hot path embeds every tick)."""
    s0, s1, s2 = 0.5 * (R[2, 1] - R[1, 2]), 0.5 * (R[0, 2] - R[2, 0]), 0.5 * (R[1, 0] - R[0, 1])
    sin_t = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    cos_t = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    if cos_t < -0.99:  # near π the axis needs the symmetric part: leave it to se3
        return so3_log(R)
    theta = math.atan2(sin_t, cos_t)
    factor = 1.0 + theta * theta / 6.0 if theta < 1e-6 else theta / sin_t
    return np.array([factor * s0, factor * s1, factor * s2])


@dataclass(frozen=True)
class GPHyperparameters:
    """Standardization and kernel hyperparameters (fixed between fits)."""

    input_center: np.ndarray
    """(d,) subtracted from embedded inputs [embedded units]."""
    input_scale: np.ndarray
    """(d,) per-column scale, equal within a block [embedded units]."""
    length_scale: np.ndarray
    """(1,) isotropic or (d,) ARD [standardized units]."""
    noise_ratio: float
    """ρ = σ_n,j / a_j, shared by the outputs [dimensionless]."""
    signal_std: np.ndarray
    """(6,) amplitudes a_j [rad/s² ×3, m/s² ×3]."""

    @property
    def noise_std(self) -> np.ndarray:
        """(6,) observation-noise std σ_n,j = a_j ρ [rad/s² ×3, m/s² ×3]."""
        return self.signal_std * self.noise_ratio

    def column_inv_scale(self) -> np.ndarray:
        """(d,) 1/(input_scale · ℓ): multiplies centred inputs into kernel coordinates."""
        return 1.0 / (self.input_scale * self.length_scale)


@dataclass(frozen=True)
class FitResult:
    """Outcome of fit_hyperparameters."""

    log_marginal_likelihood: float
    """Best LML over the starts [nats], amplitudes at their profile optimum."""
    hyperparameters: GPHyperparameters
    n_starts: int
    n_evaluations: int
    converged: bool
    """Whether the best start's L-BFGS-B run reported success."""


class SlidingWindowGP:
    """The GP of §IV over a forgetting window (see the module docstring for the API)."""

    def __init__(self, config: GPConfig | None = None) -> None:
        self._cfg = config if config is not None else GPConfig()
        self._rot = self._cfg.rotation_embedding
        self._d = input_dim(self._rot)
        self._blocks = block_index(self._rot)
        self._hyp = self._initial_hyperparameters()
        self.clear()

    # ----------------------------------------------------------------- properties
    @property
    def config(self) -> GPConfig:
        return self._cfg

    @property
    def hyperparameters(self) -> GPHyperparameters:
        return self._hyp

    @property
    def n_points(self) -> int:
        return self._m

    @property
    def x_embedded(self) -> np.ndarray:
        """(m, d) copy of the window's embedded inputs, oldest first."""
        return self._x[self._order()]

    @property
    def y(self) -> np.ndarray:
        """(m, 6) copy of the window's outputs, oldest first."""
        return self._y[self._order()]

    # ----------------------------------------------------------------- window
    # Storage: fixed buffers of window_size slots. Columns of F (and of αᵀ), rows of x, y and
    # z_aug are slots; a window that is not full uses slots 0..m-1, a full one is a ring whose
    # oldest slot is _head. Rows of F (and of β = FY) are latent coordinates: any order
    # works since only FᵀF = C⁻¹ matters; unused rows and columns are zero.
    def clear(self) -> None:
        """Empty the window (hyperparameters are kept)."""
        n, d = self._cfg.window_size, self._d
        self._m = 0
        self._head = 0
        self._x = np.zeros((n, d))
        self._y = np.zeros((n, N_OUTPUTS))
        self._zaug = np.zeros((n, d + 2))  # [z | −½‖z‖² | −½] per used slot, see predict
        self._h = np.zeros((N_OUTPUTS + n, n))  # [αᵀ; F]
        self._beta = np.zeros((n, N_OUTPUTS))  # F Y
        self._updates = 0
        self._logdet = 0.0  # log det C
        self._cache_hyp()

    def _order(self) -> np.ndarray:
        n = self._cfg.window_size
        return np.arange(self._m) if self._m < n else (self._head + np.arange(n)) % n

    def add(self, x: np.ndarray, y6: np.ndarray) -> None:
        """Append one point (embedded input ``x`` (d,), output ``y6`` (6,)); O(n²), in place.

        A full window first forgets its oldest point.
        """
        x = self._check_x(x)
        y6 = np.asarray(y6, dtype=float)
        if y6.shape != (N_OUTPUTS,) or not np.all(np.isfinite(y6)):
            raise GPInputError(f"y6 must be 6 finite values, got shape {y6.shape}")
        n = self._cfg.window_size
        dropped = self._m == n
        slot = self._head if dropped else self._m
        if dropped:
            self._drop_slot(slot)
        try:
            self._append_slot(slot, x, y6)
        except GPNumericalError:
            if dropped:  # keep a consistent window of the n - 1 points still held
                self._compact((self._head + 1 + np.arange(n - 1)) % n)
            raise
        if dropped:
            self._head = (slot + 1) % n
        self._updates += 1
        if self._updates >= self._cfg.refactor_every:
            self.refactor()

    def _append_slot(self, s: int, x: np.ndarray, y6: np.ndarray) -> None:
        # C_new = [[C, c], [cᵀ, 1 + ρ²]]: with l = Fc and d² = 1 + ρ² − ‖l‖², the factor
        # F_new = [[F, 0], [−lᵀF/d, 1/d]] satisfies F_newᵀF_new = C_new⁻¹ (block inverse).
        # Row s and column s of F are zero here, so they play the new row and column.
        d = self._d
        z = (x - self._hyp.input_center) * self._inv
        h = self._h
        f = h[N_OUTPUTS:]
        c = np.exp(-0.5 * np.sum((self._zaug[:, :d] - z) ** 2, axis=1))
        l_vec = f @ c
        d2 = 1.0 + self._rho2 - float(l_vec @ l_vec)
        if not d2 > _PIVOT_FLOOR * (1.0 + self._rho2):
            raise GPNumericalError("new point makes the Gram matrix singular; refit with larger ρ")
        dd = math.sqrt(d2)
        row = f[s]
        np.multiply(l_vec @ f, -1.0 / dd, out=row)
        row[s] = 1.0 / dd
        beta_row = (y6 - l_vec @ self._beta) / dd
        self._beta[s] = beta_row
        h[:N_OUTPUTS] += np.outer(beta_row, row)  # αᵀ = βᵀF gains the new row's term
        self._x[s] = x
        self._y[s] = y6
        za = self._zaug[s]
        za[:d] = z
        za[d] = -0.5 * float(z @ z)
        za[d + 1] = -0.5
        self._logdet += math.log(d2)
        self._m += 1

    def _drop_slot(self, s: int) -> None:
        # C⁻¹ = FᵀF; with f = F[:, s] and G the other columns, C₋ₛ⁻¹ = Gᵀ(I − ffᵀ/‖f‖²)G. The
        # Householder Q with Qf = ∓‖f‖e_s turns the projector into I − e_se_sᵀ: F' = QF with
        # row s and column s zeroed. Orthogonal, hence backward stable; one gemv and one
        # rank-1 update in place, O(n²).
        h = self._h
        f_mat = h[N_OUTPUTS:]
        f = f_mat[:, s].copy()
        nf2 = float(f @ f)
        u = f.copy()
        u[s] += math.copysign(math.sqrt(nf2), f[s])
        scale = 2.0 / float(u @ u)
        coef = (u @ f_mat) * scale
        out = _dger(-1.0, coef, u, a=f_mat.T, overwrite_a=True)  # F −= u coefᵀ
        if not np.may_share_memory(out, f_mat):
            f_mat[...] = out.T
        f_mat[s, :] = 0.0
        f_mat[:, s] = 0.0
        b = self._beta
        b -= np.outer(f, self._y[s])  # β' = Q(β − f y_sᵀ) without row s
        b -= np.outer(u, (u @ b) * scale)
        b[s] = 0.0
        np.matmul(b.T, f_mat, out=h[:N_OUTPUTS])
        self._logdet += math.log(nf2)
        self._m -= 1

    def _compact(self, order: np.ndarray) -> None:
        """Re-pack the points of slots ``order`` (oldest first) into slots 0..m-1 and refit."""
        x, y = self._x[order], self._y[order]
        self.clear()
        self._x[: len(x)], self._y[: len(y)], self._m = x, y, len(x)
        self.refactor()

    def refactor(self) -> None:
        """Recompute the factor from scratch with the current hyperparameters (O(n³))."""
        self._cache_hyp()
        self._updates = 0
        m = self._m
        z = (self._x[:m] - self._hyp.input_center) * self._inv
        self._zaug[:m] = np.hstack([z, -0.5 * np.sum(z**2, axis=1)[:, None], np.full((m, 1), -0.5)])
        self._h[...] = 0.0
        self._beta[...] = 0.0
        self._logdet = 0.0
        if m == 0:
            return
        c = np.exp(-0.5 * cdist(z, z, "sqeuclidean")) + self._rho2 * np.eye(m)
        try:
            lc = cholesky(c, lower=True)
        except np.linalg.LinAlgError as exc:
            raise GPNumericalError("Gram matrix not positive definite") from exc
        linv, info = _dtrtri(lc, lower=1)
        if info != 0:
            raise GPNumericalError("triangular inverse failed")
        self._logdet = 2.0 * float(np.sum(np.log(np.diag(lc))))
        f = self._h[N_OUTPUTS:]
        f[:m, :m] = linv
        self._beta[:m] = linv @ self._y[:m]
        np.matmul(self._beta.T, f, out=self._h[:N_OUTPUTS])

    # ----------------------------------------------------------------- prediction
    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean (6,) and latent variance (6,) at embedded input ``x`` (hot path).

        Units: rad/s² / (rad/s²)² for 0–2, m/s² / (m/s²)² for 3–5. An empty window
        returns the prior (0, a_j²). Only the shape of ``x`` is checked here (hot path); a
        non-finite input gives non-finite output.
        """
        x = np.asarray(x, dtype=float)
        if x.shape != self._xshape:
            raise GPInputError(f"x must have shape {self._xshape}, got {x.shape}")
        d = self._d
        za = np.empty(d + 2)
        z = za[:d]
        np.multiply(x, self._inv, out=z)
        z -= self._shift
        za[d] = 1.0
        za[d + 1] = z @ z
        t = self._zaug @ za  # z_iᵀz − ½‖z_i‖² − ½‖z‖² = −½‖z_i − z‖²
        np.exp(t, out=t)
        r = self._h @ t
        v = r[N_OUTPUTS:]
        s = 1.0 - float(v @ v)
        return r[:N_OUTPUTS], self._amp2 * (s if s > 0.0 else 0.0)

    def predict_many(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means (k, 6) and latent variances (k, 6) at embedded inputs ``x`` (k, d)."""
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self._d or not np.all(np.isfinite(x)):
            raise GPInputError(f"x must be finite with shape (k, {self._d}), got {x.shape}")
        z = (x - self._hyp.input_center) * self._inv
        kc = np.exp(-0.5 * cdist(z, self._zaug[:, : self._d], "sqeuclidean"))
        r = kc @ self._h.T
        s = np.clip(1.0 - np.sum(r[:, N_OUTPUTS:] ** 2, axis=1), 0.0, None)
        return r[:, :N_OUTPUTS], s[:, None] * self._amp2

    # ----------------------------------------------------------------- hyperparameters
    def set_hyperparameters(self, hyp: GPHyperparameters) -> None:
        """Install hyperparameters (validated) and refactor the window."""
        d = self._d
        arrays = {
            "input_center": (hyp.input_center, (d,)),
            "input_scale": (hyp.input_scale, (d,)),
            "signal_std": (hyp.signal_std, (N_OUTPUTS,)),
        }
        for name, (arr, shape) in arrays.items():
            if np.shape(arr) != shape or not np.all(np.isfinite(arr)):
                raise GPConfigError(f"{name} must be finite with shape {shape}")
        if np.shape(hyp.length_scale) not in ((1,), (d,)):
            raise GPConfigError(f"length_scale must have shape (1,) or ({d},)")
        if min(np.min(hyp.input_scale), np.min(hyp.length_scale), np.min(hyp.signal_std)) <= 0:
            raise GPConfigError("scales, length-scales and amplitudes must be > 0")
        if not hyp.noise_ratio > 0:
            raise GPConfigError("noise_ratio must be > 0")
        self._hyp = hyp
        self.refactor()

    def fit_hyperparameters(self, rng: np.random.Generator | None = None) -> FitResult:
        """Re-standardize and maximize the LML (multi-start L-BFGS-B); O(n³) per evaluation.

        Starts: the current hyperparameters, the configured initial ones, and
        ``n_restarts`` points of the search box (uniform from ``rng``, or a fixed Halton
        sequence when ``rng`` is None, so the fit is deterministic). Installs the best.
        """
        cfg = self._cfg
        m = self.n_points
        if m < cfg.min_points_for_fit:
            raise GPNotEnoughDataError(f"{m} points < min_points_for_fit {cfg.min_points_for_fit}")
        x_win, y_win = self._x[: self._m], self._y[: self._m]
        center = x_win.mean(axis=0)
        var = x_win.var(axis=0)
        block_std = np.array(
            [max(math.sqrt(var[self._blocks == b].mean()), cfg.block_std_floor[b]) for b in range(4)]
        )
        scale = block_std[self._blocks]
        x_std = (x_win - center) / scale
        n_ell = self._d if cfg.ard else 1
        lo = np.log([cfg.length_scale_bounds[0]] * n_ell + [cfg.noise_ratio_bounds[0]])
        hi = np.log([cfg.length_scale_bounds[1]] * n_ell + [cfg.noise_ratio_bounds[1]])
        starts = self._starts(n_ell, lo, hi, rng)
        with threadpool_limits(limits=cfg.fit_blas_threads):
            res = maximize_lml(x_std, y_win, starts, lo, hi, ard=cfg.ard,
                               per_output_amplitude=cfg.per_output_amplitude,
                               max_iter=cfg.max_optimizer_iter)
        hyp = GPHyperparameters(input_center=center, input_scale=scale,
                                length_scale=np.exp(res.theta[:-1]), noise_ratio=math.exp(res.theta[-1]),
                                signal_std=np.sqrt(res.amplitude2))
        self.set_hyperparameters(hyp)
        return FitResult(log_marginal_likelihood=res.lml, hyperparameters=hyp, n_starts=len(starts),
                         n_evaluations=res.n_evaluations, converged=res.converged)

    def log_marginal_likelihood(self) -> float:
        """LML of the window under the installed hyperparameters [nats]."""
        m = self.n_points
        if m == 0:
            return 0.0
        logdet = self._logdet
        q = np.sum(self._beta**2, axis=0)
        a2 = self._amp2
        return float(np.sum(-0.5 * q / a2 - 0.5 * logdet - 0.5 * m * np.log(a2) - 0.5 * m * _LOG_2PI))

    def bound(self, delta: float, x: np.ndarray | None = None) -> BoundReport:
        """Lemma 1's β in both forms for the window, and Δ̄ at ``x`` if given (gp_bound)."""
        m = self.n_points
        if m == 0:
            raise GPNotEnoughDataError("bound needs at least one point in the window")
        logdet = self._logdet
        if self._cfg.rkhs_norm_bound is None:
            alpha = self._h[:N_OUTPUTS].T
            norm2 = np.sum(self._beta**2, axis=0) - self._rho2 * np.sum(alpha**2, axis=0)
            rkhs, estimate = np.sqrt(np.clip(norm2, 0.0, None) / self._amp2), True
        else:
            rkhs, estimate = np.full(N_OUTPUTS, self._cfg.rkhs_norm_bound), False
        std = None if x is None else np.sqrt(self.predict(x)[1])
        return make_bound_report(
            n_points=m, delta=delta, logdet_c=logdet, noise_ratio=self._hyp.noise_ratio,
            rkhs_norm=rkhs, rkhs_norm_is_estimate=estimate,
            noise_ratio_r=self._cfg.noise_subgaussian_ratio, std_at_x=std,
        )

    # ----------------------------------------------------------------- internals
    def _initial_hyperparameters(self) -> GPHyperparameters:
        cfg = self._cfg
        n_ell = self._d if cfg.ard else 1
        return GPHyperparameters(
            input_center=np.zeros(self._d),
            input_scale=np.asarray(cfg.init_block_std, dtype=float)[self._blocks],
            length_scale=np.full(n_ell, cfg.init_length_scale),
            noise_ratio=cfg.init_noise_ratio,
            signal_std=np.asarray(cfg.init_signal_std, dtype=float),
        )

    def _cache_hyp(self) -> None:
        h = self._hyp
        self._inv = h.column_inv_scale()
        self._shift = h.input_center * self._inv
        self._rho2 = h.noise_ratio**2
        self._amp2 = h.signal_std**2
        self._xshape = (self._d,)

    def _check_x(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self._d,) or not np.all(np.isfinite(x)):
            raise GPInputError(f"x must be {self._d} finite values, got shape {x.shape}")
        return x

    def _starts(self, n_ell: int, lo: np.ndarray, hi: np.ndarray,
                rng: np.random.Generator | None) -> list[np.ndarray]:
        cur = self._hyp.length_scale
        cur = np.full(n_ell, cur[0]) if cur.shape[0] != n_ell else cur
        init = np.full(n_ell, self._cfg.init_length_scale)
        starts = [np.log(np.append(cur, self._hyp.noise_ratio)),
                  np.log(np.append(init, self._cfg.init_noise_ratio))]
        k = self._cfg.n_restarts
        if k:
            if rng is None:
                u = qmc.Halton(d=n_ell + 1, scramble=False).random(k + 1)[1:]
            else:
                u = rng.uniform(size=(k, n_ell + 1))
            starts += list(lo + u * (hi - lo))
        return starts

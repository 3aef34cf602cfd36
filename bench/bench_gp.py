"""GP speed and bound figures, side by side in one run, single-threaded BLAS.

Prints, for n = 250 points, 12-D inputs, 6 outputs:
- one predict (mean + variance) of companion.core.gp against scikit-learn's
  ``predict(return_std=True)`` on the same data and kernel, and against two plain
  Cholesky predictors for context (one triangular solve per call; precomputed L⁻¹);
- a window update (drop oldest + append, O(n²)) against a full refit of the window
  (kernel + Cholesky + inverse factor, O(n³)) and scikit-learn's ``fit`` with optimizer=None;
- the hyperparameter fit (isotropic and ARD), ``embed_state``;
- Lemma 1's β and Δ̄ at N = 250, as printed (Srinivas) and Chowdhury–Gopalan, on a 12-D
  random-walk window and on a window flown along a circle (like the closed-loop test).

BLAS is pinned to one thread with threadpoolctl (numpy and scipy ship two OpenBLAS
copies; on two cores they oversubscribe, PAPER_NOTES "numbers for performance work").
Times are the fastest of ``--repeats`` timing blocks (the load average is printed: this
machine is shared, and slower blocks measure the neighbours).

Run: python bench/bench_gp.py [--repeats 7] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Callable

import numpy as np
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.linalg.blas import dtrsv
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF
from sklearn.gaussian_process.kernels import ConstantKernel as Const
from threadpoolctl import threadpool_info, threadpool_limits

from companion.core.gp import GPConfig, SlidingWindowGP, embed_state

N, D = 250, 12


def _time_us(fn: Callable[[], object], number: int, repeats: int) -> float:
    """Fastest of ``repeats`` blocks of the mean time per call [µs] (timeit's advice: the
    minimum is the code's cost; slower blocks measure the other load on the machine)."""
    blocks = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        blocks.append((time.perf_counter() - t0) / number * 1e6)
    return min(blocks)


def _window(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random walk through input space (like a flown trajectory), smooth outputs
    with angular/linear scales 2 and 0.5, noise 0.05."""
    x = np.cumsum(rng.normal(scale=0.15, size=(n, D)), axis=0)
    w = rng.normal(size=(D, 6))
    y = np.sin(x @ w / np.sqrt(D)) * np.array([2.0, 2.0, 2.0, 0.5, 0.5, 0.5])
    return x, y + 0.05 * rng.normal(size=y.shape)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    x_all, y_all = _window(rng, N + 400)
    x, y = x_all[:N], y_all[:N]
    xq = x[rng.integers(N)] + 0.1 * rng.normal(size=D)

    with threadpool_limits(limits=1):
        blas = ", ".join(f"{i['internal_api']} {i['version']} x{i['num_threads']}" for i in threadpool_info())
        print(f"BLAS (pinned): {blas}")
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"n = {N}, d = {D}, 6 outputs, fastest of {args.repeats} blocks, load average {load:.2f}\n")

        # Shared amplitude so that one scikit-learn model is exactly our model.
        gp = SlidingWindowGP(GPConfig(per_output_amplitude=False))
        for xi, yi in zip(x, y):
            gp.add(xi, yi)
        t0 = time.perf_counter()
        fit = gp.fit_hyperparameters()
        fit_iso_ms = (time.perf_counter() - t0) * 1e3
        h = gp.hyperparameters
        a2 = float(h.signal_std[0] ** 2)
        x_std = (x - h.input_center) / h.input_scale
        xq_std = ((xq - h.input_center) / h.input_scale)[None]
        kernel = Const(a2, "fixed") * RBF(float(h.length_scale[0]), "fixed")
        sk = GaussianProcessRegressor(kernel, alpha=a2 * h.noise_ratio**2, optimizer=None).fit(x_std, y)

        # Plain Cholesky predictor: kernel vector, precomputed α, one triangular solve (BLAS
        # dtrsv on the Fortran-ordered factor, no Python-level checks) per call; and the same
        # with a precomputed L⁻¹ (a matrix-vector product instead of the solve).
        zs = x_std / h.length_scale
        lc = cholesky(np.exp(-0.5 * ((zs[:, None] - zs[None]) ** 2).sum(-1)) + h.noise_ratio**2 * np.eye(N),
                      lower=True)
        lc_f = np.asfortranarray(lc)
        linv = solve_triangular(lc, np.eye(N), lower=True)
        alpha = cho_solve((lc, True), y)
        inv_scale = 1.0 / (h.input_scale * h.length_scale)

        def kvec() -> np.ndarray:
            z = (xq - h.input_center) * inv_scale
            return np.exp(-0.5 * np.sum((zs - z) ** 2, axis=1))

        def plain() -> tuple[np.ndarray, np.ndarray]:
            k = kvec()
            v = dtrsv(lc_f, k, lower=1)
            return k @ alpha, a2 * (1.0 - v @ v)

        def plain_linv() -> tuple[np.ndarray, np.ndarray]:
            k = kvec()
            v = linv @ k
            return k @ alpha, a2 * (1.0 - v @ v)

        m_ours, v_ours = gp.predict(xq)
        m_sk, s_sk = sk.predict(xq_std, return_std=True)
        err = max(np.abs(m_ours - m_sk[0]).max(), np.abs(v_ours - s_sk[0] ** 2).max())
        for m_pl, v_pl in (plain(), plain_linv()):
            err = max(err, np.abs(m_pl - m_sk[0]).max(), np.abs(v_pl - s_sk[0] ** 2).max())
        t_ours = _time_us(lambda: gp.predict(xq), 5000, args.repeats)
        t_sk = _time_us(lambda: sk.predict(xq_std, return_std=True), 300, args.repeats)
        t_plain = _time_us(plain, 2000, args.repeats)
        t_linv = _time_us(plain_linv, 2000, args.repeats)
        print("predict, one point, mean + variance of 6 outputs")
        print(f"  companion.core.gp.predict          {t_ours:9.1f} us")
        print(f"  plain Cholesky (dtrsv per call)    {t_plain:9.1f} us")
        print(f"  plain, precomputed L^-1            {t_linv:9.1f} us")
        print(f"  sklearn predict(return_std=True)   {t_sk:9.1f} us   ({t_sk / t_ours:.1f}x ours)")
        print(f"  max |any - sklearn| (mean, var)    {err:9.1e}")
        t_embed = _time_us(lambda: embed_state(np.eye(3), xq[:3], xq[6:9], xq[9:]), 5000, args.repeats)
        print(f"  embed_state (log R)                {t_embed:9.1f} us\n")

        # Window updates: every add drops the oldest and appends (window full).
        upd = SlidingWindowGP(GPConfig(per_output_amplitude=False, refactor_every=10**9))
        upd.set_hyperparameters(h)
        for xi, yi in zip(x, y):
            upd.add(xi, yi)
        stream = [(xi, yi) for xi, yi in zip(x_all[N:], y_all[N:])]
        k = [0]

        def one_add() -> None:
            upd.add(*stream[k[0] % len(stream)])
            k[0] += 1

        t_upd = _time_us(one_add, 50, args.repeats)
        t_refit = _time_us(upd.refactor, 20, args.repeats)
        t_skfit = _time_us(lambda: GaussianProcessRegressor(kernel, alpha=a2 * h.noise_ratio**2,
                                                            optimizer=None).fit(x_std, y), 10, args.repeats)
        print("window update (full window: drop oldest + append)")
        print(f"  incremental add (O(n^2))           {t_upd:9.1f} us")
        print(f"  full refit of the window (O(n^3))  {t_refit:9.1f} us   ({t_refit / t_upd:.1f}x)")
        print(f"  sklearn fit, optimizer=None        {t_skfit:9.1f} us\n")

        ard = SlidingWindowGP(GPConfig(ard=True))
        for xi, yi in zip(x, y):
            ard.add(xi, yi)
        t0 = time.perf_counter()
        fit_ard = ard.fit_hyperparameters()
        fit_ard_ms = (time.perf_counter() - t0) * 1e3
        print("hyperparameter fit (L-BFGS-B, analytic gradient, 2 + 4 starts)")
        print(f"  isotropic  {fit_iso_ms:8.1f} ms  ({fit.n_evaluations} LML evaluations, "
              f"{fit_iso_ms / fit.n_evaluations:.2f} ms each), LML {fit.log_marginal_likelihood:.3f}")
        print(f"  ARD        {fit_ard_ms:8.1f} ms  ({fit_ard.n_evaluations} LML evaluations, "
              f"{fit_ard_ms / fit_ard.n_evaluations:.2f} ms each), LML {fit_ard.log_marginal_likelihood:.3f}\n")

        for name, (xw, yw) in (("12-D random walk", (x, y)), ("flown circle, 10 Hz", _circle_window(rng))):
            per = SlidingWindowGP(GPConfig())
            for xi, yi in zip(xw, yw):
                per.add(xi, yi)
            per.fit_hyperparameters()
            for delta in (0.95, 0.99):
                rep = per.bound(delta, xw[-1])
                print(f"Lemma 1, {name} window: N = {rep.n_points}, delta = {delta} (per-output failure "
                      f"{rep.failure_prob_per_output:.4f}), gamma = {rep.information_gain_nats:.1f} nats, "
                      f"rho = {per.hyperparameters.noise_ratio:.3f}")
                print(f"  B (plug-in |mu|_k)   {np.array2string(rep.rkhs_norm_bound, precision=2)}")
                print(f"  beta printed         {np.array2string(rep.beta_printed, precision=0)}")
                print(f"  beta Chowdhury-Gop.  {np.array2string(rep.beta_cg, precision=2)}")
                print(f"  sigma(x_last)        {np.array2string(rep.std_at_x, precision=4)}")
                print(f"  Delta_bar printed {rep.delta_bar_printed:10.3f}   CG {rep.delta_bar_cg:8.3f}"
                      f"   (plotted: {rep.plotted})")


def _circle_window(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """250 states sampled at 10 Hz on a 3 m circle (20 s period) with small attitude and rate
    wobble, embedded as embed_state does; outputs: drag in a 3 m/s wind and a CG-offset
    torque as accelerations, plus IMU-like noise (the closed-loop test's disturbance)."""
    t = np.arange(250) * 0.1
    w = 2 * np.pi / 20.0
    pos = np.stack([3 * np.cos(w * t), 3 * np.sin(w * t), -5 + 0.5 * np.sin(2 * w * t)], axis=1)
    vel = np.stack([-3 * w * np.sin(w * t), 3 * w * np.cos(w * t), w * np.cos(2 * w * t)], axis=1)
    rot = 0.06 + 0.01 * rng.normal(size=(250, 3))
    om = 0.02 * rng.normal(size=(250, 3))
    x = np.hstack([pos, rot, om, vel])
    drag = 0.4 * (np.array([3.0, -1.5, 0.0]) - vel) / 1.3
    torque = np.stack([-0.04 * np.cos(rot[:, 1]), 0.05 * np.cos(rot[:, 0]), np.full(250, 0.5)], axis=1)
    y = np.hstack([torque * 3.0, drag])
    return x, y + np.array([0.3, 0.3, 0.3, 0.1, 0.1, 0.1]) * rng.normal(size=y.shape)


if __name__ == "__main__":
    main()

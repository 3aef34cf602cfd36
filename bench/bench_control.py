"""Time one full control step (potential, gradients, dpsi/dt, law) for one agent with six
neighbours, single-threaded BLAS; also a 7-agent batch and 100 x 7 agents (the swap test).

Run: python bench/bench_control.py [--repeat N]
Prints median and 10th/90th percentiles in microseconds and the relations enumerated.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from companion.core import control, navfn, se3


def _case(rng: np.random.Generator, n_agents: int, spread_m: float):
    R = se3.so3_exp(rng.normal(size=(n_agents, 3)) * 0.3)
    q = rng.normal(size=(n_agents, 3)) * 2.0
    ang = rng.uniform(0, 2 * np.pi, size=(n_agents, 6))
    r = rng.uniform(2.0, spread_m, size=(n_agents, 6))
    nbr = q[:, None, :] + np.stack([r * np.cos(ang), r * np.sin(ang), rng.normal(size=(n_agents, 6))], -1)
    nbr_vel = rng.normal(size=(n_agents, 6, 3))
    omega = rng.normal(size=(n_agents, 3)) * 0.2
    v = rng.normal(size=(n_agents, 3))
    R_d = np.broadcast_to(np.eye(3), (n_agents, 3, 3)).copy()
    q_d = q + rng.normal(size=(n_agents, 3)) * 3.0
    return R, q, omega, v, R_d, q_d, nbr, nbr_vel


def _time(fn, repeat: int) -> np.ndarray:
    fn()
    out = np.empty(repeat)
    for k in range(repeat):
        t0 = time.perf_counter()
        fn()
        out[k] = time.perf_counter() - t0
    return out * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=2000)
    args = ap.parse_args()
    nav, ctrl = navfn.NavParams(), control.ControlParams()
    rng = np.random.default_rng(0)
    with threadpool_limits(limits=1):
        print("control step (navfn.evaluate + dpsi_dt + control_law), single-threaded BLAS")
        for label, n_agents, spread, rep in (("1 agent, 6 neighbours all inside d_c", 1, 7.5, args.repeat),
                                              ("1 agent, 6 neighbours, 2-3 inside d_c", 1, 14.0, args.repeat),
                                              ("7 agents batched (per call)", 7, 7.5, args.repeat // 4),
                                              ("700 agents batched (per call)", 700, 7.5, max(args.repeat // 100, 5))):
            case = _case(rng, n_agents, spread)
            R, q, omega, v, R_d, q_d, nbr, nbr_vel = case
            out = control.control_law(R, q, omega, v, R_d, q_d, nbr, nbr_vel, nav, ctrl)
            t = _time(lambda: control.control_law(R, q, omega, v, R_d, q_d, nbr, nbr_vel, nav, ctrl), rep)
            rel = out.nav.n_relations
            print(f"  {label:40s} median {np.median(t):8.1f} us  p10 {np.percentile(t, 10):8.1f}  "
                  f"p90 {np.percentile(t, 90):8.1f}  | in range {out.nav.n_in_range.mean():.1f}, "
                  f"relations enumerated {rel.mean():.1f} (max {rel.max()})")


if __name__ == "__main__":
    main()

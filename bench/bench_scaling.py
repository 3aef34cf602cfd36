"""Compute per agent per control step against swarm size N, relations limited to the sensing radius.

N agents at random points of a square layer (altitudes within 2 m, at least 2 m apart) whose
side grows as sqrt(N), so the density stays at one UAV per 40 m^2: about five neighbours
inside d_c = 8 m (pi 8^2 / 40), the crowding of the swaps' centre, whatever N (fewer at the
layer's edges, so small N has fewer). Each
agent's step is timed (this thread's CPU clock, single-threaded BLAS) in three forms:

- ``all``: one call per agent with every other agent as a neighbour (the law selects the
  nearest ``max_neighbours`` inside d_c itself, so its cost still grows with N);
- ``local``: one call per agent with only its neighbours inside d_c (nearest m, from a
  k-d tree over the swarm bus's positions), which is what a decentralized agent holds;
- ``batched``: all N agents in one call (``local`` neighbour lists padded to the largest),
  the cost per agent.

And the exact all-relations form against m = max_neighbours (2^m - 1 relations), one
agent with m neighbours all inside d_c: where the 20 ms tick of the 50 Hz loop is spent.

    python bench/bench_scaling.py [--sizes 7 20 50 100] [--repeat 20]

``--flight``: instead, whole flights of N UAVs in the harness (harness.compare.fly, our law,
the mock's physics, commander and sensors, the companions' EKF and bus): the scenario
``pairs{N}`` (harness.scenarios.pair_swap: one UAV per 80 m^2, each flies to a near
neighbour's start in 10 s, then holds 4 s), from the parked start (take-off included, so
mission t = 0 is at sim 16 s: 30 s of sim time in all). The swarm bus has a range
(``--bus-range-m``, default 2 d_c = 16 m): a UAV hears only the ODOMETRY of UAVs that
close, so its neighbour table, and the law's input, hold its neighbourhood, not the swarm.
Printed per N: wall and CPU time per simulated second (this process: world, commanders,
every agent), CPU per agent per control step of the law (estimate to setpoint, this
thread's clock, mission phase) and of the whole run (process CPU / (N x control steps)),
neighbours inside d_c, contacts and minimum separation over the window, arrivals.

    python bench/bench_scaling.py --flight [--sizes 7 20 50 100] [--noise on] [--seed 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from threadpoolctl import threadpool_limits

from companion.core import control, navfn

DENSITY_PER_M2 = 1 / 40.0  # about five neighbours inside d_c = 8 m (module docstring)


def swarm(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (NED, at least 2 m apart), velocities and goals of n agents."""
    side = float(np.sqrt(n / DENSITY_PER_M2))
    pts: list[np.ndarray] = []
    while len(pts) < n:
        c = np.array([rng.uniform(0, side), rng.uniform(0, side), -6.0 - rng.uniform(0, 2)])
        if all(np.linalg.norm(c - p) >= 2.0 for p in pts):
            pts.append(c)
    q = np.array(pts)
    return q, rng.normal(size=(n, 3)), q + rng.normal(size=(n, 3)) * 3.0


def _cpu_us(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    fn()
    t0 = time.thread_time()
    for _ in range(repeat):
        fn()
    return (time.thread_time() - t0) / repeat * 1e6


def step_one(i: int, q: np.ndarray, v: np.ndarray, qd: np.ndarray, idx: np.ndarray, nav: navfn.NavParams,
             ctrl: control.ControlParams) -> None:
    """One agent's control step with neighbours ``idx``."""
    R = np.eye(3)[None]
    control.control_law(R, q[i][None], np.zeros((1, 3)), v[i][None], R, qd[i][None], q[idx][None], v[idx][None],
                        nav, ctrl)


def local_lists(q: np.ndarray, d_c: float, m: int) -> list[np.ndarray]:
    """Each agent's nearest m neighbours inside d_c (k-d tree)."""
    tree = cKDTree(q)
    out = []
    for i in range(len(q)):
        d, j = tree.query(q[i], k=min(m + 1, len(q)), distance_upper_bound=d_c)
        j = np.atleast_1d(j)[np.isfinite(np.atleast_1d(d))]
        out.append(j[j != i])
    return out


CONTROL_HZ = 50.0  # one agent step per ATTITUDE_QUATERNION, every 20 ms tick


def flights(sizes: list[int], seed: int, noise: bool, bus_range_m: float | None) -> None:
    """The --flight table (module docstring)."""
    from harness.compare import fly
    from harness.scenarios import pair_swap

    print("| N | sim s | wall s / sim s | CPU s / sim s | law: us/agent/step | law / law at N=7 | "
          "run: us/agent/step | in d_c (mean) | contacts | min sep m | arrived |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    base = None
    with tempfile.TemporaryDirectory(prefix="flight_scaling_") as work:
        for n in sizes:
            out = fly(pair_swap(n, seed=seed), "ours", noise, seed, Path(work) / f"pairs{n}", bus_range_m=bus_range_m)
            m = out.metrics
            base = base or m.compute_us
            run_us = out.cpu_s / (n * out.sim_s * CONTROL_HZ) * 1e6
            print(f"| {n} | {out.sim_s:.0f} | {out.wall_s / out.sim_s:.2f} | {out.cpu_s / out.sim_s:.2f} | "
                  f"{m.compute_us:.0f} | {m.compute_us / base:.2f} | {run_us:.0f} | {out.in_sensing_mean:.1f} | "
                  f"{out.world_contacts} | {m.min_sep_m:.2f} | {m.arrived}/{m.n} |", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", type=int, default=[7, 20, 50, 100])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--agents-timed", type=int, default=7, help="agents timed per N for the per-agent forms")
    ap.add_argument("--flight", action="store_true", help="whole harness flights of N UAVs (module docstring)")
    ap.add_argument("--seed", type=int, default=1, help="--flight: the layout's and the run's seed")
    ap.add_argument("--noise", choices=("on", "off"), default="on",
                    help="--flight: the paper's sensor noise and gusts (default on)")
    ap.add_argument("--bus-range-m", type=float, default=16.0,
                    help="--flight: the swarm bus's range [m] (default 2 d_c); 0 = every UAV hears every other")
    a = ap.parse_args(argv)
    if a.flight:
        with threadpool_limits(limits=1):
            flights(a.sizes, a.seed, a.noise == "on", a.bus_range_m if a.bus_range_m > 0 else None)
        return 0
    nav, ctrl = navfn.NavParams(), control.ControlParams()
    rng = np.random.default_rng(0)
    print("| N | in d_c (mean) | all: us/agent/step | local: us/agent/step | batched: us/agent/step | local / local at N=7 |")
    print("|---|---|---|---|---|---|")
    base = None
    with threadpool_limits(limits=1):
        for n in a.sizes:
            q, v, qd = swarm(n, rng)
            lists = local_lists(q, nav.sensing_radius_m, nav.max_neighbours)
            timed = range(min(a.agents_timed, n))
            t_all = np.mean([_cpu_us(lambda i=i: step_one(i, q, v, qd, np.delete(np.arange(n), i), nav, ctrl),
                                     a.repeat) for i in timed])
            t_loc = np.mean([_cpu_us(lambda i=i: step_one(i, q, v, qd, lists[i], nav, ctrl), a.repeat) for i in timed])
            k = max(max(len(x) for x in lists), 1)
            nbr_idx = np.zeros((n, k), int)
            valid = np.zeros((n, k), bool)
            for i, x in enumerate(lists):
                nbr_idx[i, :len(x)] = x
                valid[i, :len(x)] = True
            R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
            t_bat = _cpu_us(lambda: control.control_law(R, q, np.zeros((n, 3)), v, R, qd, q[nbr_idx], v[nbr_idx],
                                                        nav, ctrl, nbr_valid=valid), max(a.repeat // 4, 3)) / n
            base = base or t_loc
            print(f"| {n} | {np.mean([len(x) for x in lists]):.1f} | {t_all:.0f} | {t_loc:.0f} | {t_bat:.0f} | "
                  f"{t_loc / base:.2f} |", flush=True)
        print("\n| m = max_neighbours (all inside d_c) | relations | us/step, one agent | share of the 20 ms tick |")
        print("|---|---|---|---|")
        for m in range(1, 11):
            p = replace(nav, max_neighbours=m)
            ang = 2 * np.pi * np.arange(m) / m
            nb = np.column_stack([5 * np.cos(ang), 5 * np.sin(ang), 0.3 * np.sin(3 * ang)]) + np.array([0, 0, -6.0])
            q = np.vstack([[0, 0, -6.0], nb])
            v = np.zeros_like(q)
            qd = q + 1.0
            t = _cpu_us(lambda: step_one(0, q, v, qd, np.arange(1, m + 1), p, ctrl), max(a.repeat // (1 + m // 4), 3))
            print(f"| {m} | {2**m - 1} | {t:.0f} | {t / 20000:.1%} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

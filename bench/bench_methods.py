"""Our law against the methods a user would pick instead, side by side on the same plant.

Every run is the in-process harness (harness.run: the mock's physics, rotors, wind and
sensor models, the mock's commander, the companions' EKF and quadrotor mapping), one
method flying every UAV of one scenario (harness.scenarios), with the paper's sensor noise
and gusts on or off, over seeds. Metrics are harness.metrics' over the window from mission
t = 0 to the end of the hold. Prints a Markdown table (one row per scenario, disturbance
and method, aggregated over seeds), writes results.json (every run and the rows) and
methods.png to --out.

    python bench/bench_methods.py                        # every scenario and method, seed 1
    python bench/bench_methods.py --seeds 1 2 3 --jobs 2
    python bench/bench_methods.py --scenarios paper_hop swap7_plane --methods ours orca --noise on
    python bench/bench_methods.py --scenarios paper_hop --methods ours --noise on --controller X=0.5
    python bench/bench_methods.py --scenarios paper_mission --methods ours orca cbf --noise on   # the paper's 168 s
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml

from harness.compare import RunOutcome, fly
from harness.methods import METHODS
from harness.scenarios import all_scenarios, default_scenarios

DEFAULT_METHODS = ("ours", "tracking", "orca", "cbf")
COLUMNS = ("scenario", "dist", "method", "success", "contacts", "min sep m", "t<1.5m s", "t goal s", "deadlocks",
           "orbits", "path ratio", "effort m2/s3", "us/agent/step")


def _one(args: tuple[str, str, bool, int, str, dict]) -> dict:
    scenario, method, dist, seed, work, controller = args
    sc = all_scenarios(seed)[scenario]
    sc.doc["controller"].update(controller)
    out: RunOutcome = fly(sc, method, dist, seed, Path(work) / f"{scenario}_{method}_{int(dist)}_{seed}")
    return {**out.as_dict(), "controller": controller}


def controller_overrides(items: list[str]) -> dict:
    """``KEY=VALUE`` pairs for the mission files' controller section (VALUE read as YAML)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--controller {item!r}: expected KEY=VALUE, e.g. X=0.5")
        out[key] = yaml.safe_load(value)
    return out


def run_key(r: dict) -> tuple:
    """What identifies a run: scenario, method, disturbance, seed."""
    return (r["scenario"], r["method"], r["noise_gusts"], r["seed"])


def merge_runs(files: list[list[dict]]) -> list[dict]:
    """The runs of several results files; a run flown again (same ``run_key``) in a later file
    replaces the earlier one."""
    merged: dict[tuple, dict] = {}
    for runs in files:
        for r in runs:
            merged.pop(run_key(r), None)
            merged[run_key(r)] = r
    return list(merged.values())


def _mean(xs: list) -> float:
    v = [x for x in xs if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def _sum(xs: list) -> int | None:
    """Sum of a count over runs; None if no run has it (not applicable: harness.metrics)."""
    v = [x for x in xs if x is not None]
    return sum(v) if v else None


def aggregate(runs: list[dict]) -> list[dict]:
    """One row per (scenario, disturbance, method) over its seeds."""
    rows = []
    keys = sorted({(r["scenario"], r["noise_gusts"], r["method"]) for r in runs},
                  key=lambda k: (k[0], k[1], DEFAULT_METHODS.index(k[2]) if k[2] in DEFAULT_METHODS else 99))
    for sc, dist, meth in keys:
        rs = [r["metrics"] for r in runs if (r["scenario"], r["noise_gusts"], r["method"]) == (sc, dist, meth)]
        rows.append({
            "scenario": sc, "noise_gusts": dist, "method": meth, "runs": len(rs),
            "success": sum(m["success"] for m in rs), "contacts": sum(m["contacts"] for m in rs),
            "min_sep_m": min(m["min_sep_m"] for m in rs),
            "time_below_s": _mean([m["time_below_s"] for m in rs]),
            "time_to_goal_s": _mean([m["time_to_goal_s"] for m in rs]),
            "arrived": sum(m["arrived"] for m in rs), "uavs": sum(m["n"] for m in rs),
            "deadlocks": _sum([m["deadlocks"] for m in rs]), "orbiting": _sum([m["orbiting"] for m in rs]),
            "hops_reached": _sum([m.get("hops_reached") for m in rs]),
            "hops_total": _sum([m.get("hops_total") for m in rs]),
            "path_ratio": _mean([m["path_ratio"] for m in rs]), "effort_m2_s3": _mean([m["effort_m2_s3"] for m in rs]),
            "compute_us": _mean([m["compute_us"] for m in rs]),
            "solver_failures": sum(m["solver_failures"] for m in rs)})
    return rows


def _finite_or_none(obj):  # type: ignore[no-untyped-def]
    """JSON has no NaN: non-finite floats become null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite_or_none(v) for v in obj]
    return obj


def _f(x: float, fmt: str) -> str:
    return "—" if x is None or not math.isfinite(x) else format(x, fmt)


def _n(x: int | None) -> str:
    return "—" if x is None else str(x)


def markdown(rows: list[dict]) -> str:
    """The results table."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        ttg = _f(r["time_to_goal_s"], ".1f")
        if r.get("hops_total") is not None:  # a mission of several hops: per reached hop (harness.metrics)
            ttg += f" ({r['hops_reached']}/{r['hops_total']} hops)"
        elif r["arrived"] < r["uavs"]:
            ttg += f" ({r['arrived']}/{r['uavs']} UAVs)"
        lines.append("| " + " | ".join([
            r["scenario"], "noise+gusts" if r["noise_gusts"] else "none", r["method"], f"{r['success']}/{r['runs']}",
            str(r["contacts"]), _f(r["min_sep_m"], ".2f"), _f(r["time_below_s"], ".2f"), ttg, _n(r["deadlocks"]),
            _n(r["orbiting"]), _f(r["path_ratio"], ".2f"), _f(r["effort_m2_s3"], ".0f"), _f(r["compute_us"], ".0f")])
            + " |")
    return "\n".join(lines)


def plot(rows: list[dict], runs: list[dict], path: Path) -> None:
    """Minimum separation and time to goal per scenario and method, each seed a dot."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scen = sorted({r["scenario"] for r in rows})
    meths = [m for m in DEFAULT_METHODS + tuple(METHODS) if any(r["method"] == m for r in rows)]
    meths = list(dict.fromkeys(meths))
    dists = sorted({r["noise_gusts"] for r in rows})
    fig, axes = plt.subplots(2, len(dists), figsize=(6.5 * len(dists), 7.5), squeeze=False)
    colors = dict(zip(meths, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    width = 0.8 / max(len(meths), 1)
    for c, dist in enumerate(dists):
        labelled: set[tuple[int, str]] = set()

        def label(row: int, m: str) -> str | None:
            if (row, m) in labelled:
                return None
            labelled.add((row, m))
            return m

        for k, m in enumerate(meths):
            for s_i, sc in enumerate(scen):
                rs = [r["metrics"] for r in runs if (r["scenario"], r["noise_gusts"], r["method"]) == (sc, dist, m)]
                if not rs:
                    continue
                x = s_i + (k - (len(meths) - 1) / 2) * width
                seps = [q["min_sep_m"] for q in rs]
                ttg = [q["time_to_goal_s"] if q["time_to_goal_s"] is not None else math.nan for q in rs]
                axes[0, c].bar(x, min(seps), width, color=colors[m], label=label(0, m))
                axes[0, c].plot([x] * len(seps), seps, "k.", ms=3)
                ok = [t for t in ttg if math.isfinite(t)]
                if ok:
                    axes[1, c].bar(x, float(np.mean(ok)), width, color=colors[m], label=label(1, m))
                if len(ok) < len(ttg) or any(not q["success"] for q in rs):
                    axes[1, c].plot(x, 0.5, "rx", ms=8)
        axes[0, c].axhline(1.5, color="k", ls="--", lw=0.8)
        axes[0, c].axhline(0.5, color="r", ls=":", lw=0.8)
        axes[0, c].set_ylabel("min separation [m] (-- 1.5 m safety, : 0.5 m contact)")
        axes[1, c].set_ylabel("mean time to goal [s] (x: a run failed)")
        axes[0, c].set_title("noise + gusts" if dist else "no noise, no gusts")
        for ax in axes[:, c]:
            ax.set_xticks(range(len(scen)))
            ax.set_xticklabels(scen, rotation=20)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    names = list(default_scenarios().keys())
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=names, choices=list(all_scenarios().keys()),
                    help="default: every scenario but paper_mission (harness.scenarios)")
    ap.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS), choices=list(METHODS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[1])
    ap.add_argument("--noise", choices=("on", "off", "both"), default="both",
                    help="the paper's sensor noise and gusts: on, off or both (default)")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel (processes)")
    ap.add_argument("--controller", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override the scenarios' controller section (the mission file's keys, e.g. X=0.5) for every run")
    ap.add_argument("--out", type=Path, default=Path("out/bench_methods"))
    ap.add_argument("--render", type=Path, metavar="JSON", nargs="+",
                    help="fly nothing: the table and plot of the runs in these results(.partial).json files "
                         "(a run in a later file replaces the same scenario, method, disturbance and seed in an earlier one)")
    a = ap.parse_args(argv)
    if a.render:
        runs_in = merge_runs([json.loads(f.read_text())["runs"] for f in a.render])
        rows = aggregate(runs_in)
        a.out.mkdir(parents=True, exist_ok=True)
        plot(rows, runs_in, a.out / "methods.png")
        print(markdown(rows))
        print(f"\n{len(runs_in)} runs from {', '.join(map(str, a.render))}; {a.out / 'methods.png'}")
        return 0
    dists = {"on": [True], "off": [False], "both": [False, True]}[a.noise]
    a.out.mkdir(parents=True, exist_ok=True)
    work = tempfile.mkdtemp(prefix="scenarios_", dir=a.out)
    controller = controller_overrides(a.controller)
    jobs = [(sc, m, d, s, work, controller) for sc in a.scenarios for d in dists for s in a.seeds for m in a.methods]
    t0 = time.perf_counter()
    runs: list[dict] = []
    partial = a.out / "results.partial.json"

    def done(r: dict) -> None:  # each run is kept as it ends, so an interrupted sweep leaves its runs
        runs.append(r)
        partial.write_text(json.dumps(_finite_or_none({"runs": runs}), indent=1))
        print(f"  {r['scenario']} {r['method']} dist={r['noise_gusts']} seed {r['seed']}: "
              f"{r['wall_s']:.0f} s wall", file=sys.stderr, flush=True)

    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            for r in ex.map(_one, jobs):
                done(r)
    else:
        for j in jobs:
            done(_one(j))
    wall = time.perf_counter() - t0
    rows = aggregate(runs)
    table = markdown(rows)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}"
    meta = {"date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "machine": machine,
            "command": "python bench/bench_methods.py " + " ".join(sys.argv[1:] if argv is None else argv),
            "wall_s": wall, "seeds": a.seeds, "controller": controller}
    (a.out / "results.json").write_text(json.dumps(_finite_or_none({"meta": meta, "rows": rows, "runs": runs}), indent=1))
    plot(rows, runs, a.out / "methods.png")
    partial.unlink(missing_ok=True)
    print(table)
    if controller:
        print("\ncontroller section overridden: " + ", ".join(f"{k} = {v}" for k, v in controller.items()))
    print(f"\n{len(runs)} runs, {wall:.0f} s wall ({meta['date_utc']}, {machine}); "
          f"{a.out / 'results.json'}, {a.out / 'methods.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Soak: seven UAVs cycling the paper's mission in lockstep for a long sim time (prints figures).

    python bench/bench_soak.py [--sim-s 1800] [--mission missions/aerial_filming.yaml]
                               [--seed 1] [--out DIR] [--sample-s 2]
    python bench/bench_soak.py --analyze DIR      (the figures of a finished run again)

The mission is the paper's own file with one line changed: ``schedule.end_s``. Its routes
are ``repeat: true`` (the loader flies a route again and again until ``end_s``), so the
schedule itself cycles; ``end_s`` is set to the whole number of cycles nearest ``--sim-s``
(one cycle: the route's length times hop and hold, 56 s for the paper's mission), and the
copy is checked to load with that many hops per vehicle. It is flown exactly as
``mission fly FILE --sitl`` flies it (``mission.fly.fly_sitl``: sitl-mock, the upload, one
companion per vehicle, lockstep, the paper's noise and disturbances), with take-off before
and landing after the cycles.

Sampled every ``--sample-s`` of wall time from /proc (psutil is not a dependency): the
resident memory (VmRSS) and CPU time (utime + stime) of the mock, every companion and this
runner, each stamped with the sim time the truth log shows. Printed afterwards:

- memory per process: RSS when the cycles start, at half time and at the end, and the
  slope of RSS against sim time over the second half of the cycles (least squares), in MB
  per 10 min of sim time. FLAT when every slope is at most ``RSS_SLOPE_MAX_MB_PER_10MIN``:
  at that rate an eight-hour day adds under 100 MB to a process. The first half is left out
  because caches (numba, the GP's window, pymavlink's tables) fill there by design;
- CPU per process: CPU seconds per sim second over the first and the second half of the
  cycles; FLAT when the second half needs at most ``CPU_RATIO_MAX`` times the first (the
  machine is shared, so a few percent either way is other people's load);
- contacts: the mock's count (its stop line) and, from truth.csv, the minimum separation of
  any two vehicles in the air (neither ``landed``) and of any two at all;
- gaps in the logs: for truth.csv (per vehicle) and each companion's internals CSV, the
  largest step of sim time between consecutive rows against the log's period (the median
  step: 20 ms for both), and how many steps exceed 1.5 periods. NO GAPS when no step of
  the truth log exceeds 1.5 periods, nor a companion's after its first mission row (before
  that it logs only once it has its vehicle's home), except where the mock's log says it
  had dropped that companion's lockstep client: its wall timeout (``--lockstep-timeout-s``,
  0.5 s) expired because the companion was late on a loaded machine, so the sim went on and
  the companion answered a later tick; those are counted apart, with the drops.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_mission import _children, _cpu_s, _kind  # noqa: E402  (the same /proc readers)

from mission.fly import FlyOptions, fly_sitl  # noqa: E402
from mission.model import load_mission  # noqa: E402

RSS_SLOPE_MAX_MB_PER_10MIN = 2.0
"""Flat memory: at most this growth of a process's RSS per 10 min of sim time (second half)."""
CPU_RATIO_MAX = 1.25
"""Flat CPU: the second half's CPU per sim second at most this times the first half's."""
GAP_FACTOR = 1.5
"""A step between log rows longer than this many periods is a gap."""
PAGE_B = os.sysconf("SC_PAGE_SIZE")


def soak_mission(src: Path, sim_s: float, out: Path) -> tuple[Path, int, float]:
    """A copy of ``src`` whose only change is ``schedule.end_s`` = the whole number of cycles
    nearest ``sim_s`` (at least one): (path, cycles, cycle length [s])."""
    text = src.read_text()
    doc = yaml.safe_load(text)
    sched, vehicles = doc["schedule"], doc["vehicles"]
    if not all(v.get("repeat") for v in vehicles):
        raise SystemExit(f"{src}: every vehicle's route must have repeat: true to be cycled")
    lengths = {len(v["route"]) for v in vehicles}
    if len(lengths) != 1:
        raise SystemExit(f"{src}: routes of different lengths {sorted(lengths)}: no common cycle")
    hops_per_cycle = lengths.pop()
    cycle_s = hops_per_cycle * (float(sched["hop_time_s"]) + float(sched.get("hold_s", 0.0)))
    cycles = max(1, round(sim_s / cycle_s))
    end_s = float(sched.get("start_s", 0.0)) + cycles * cycle_s
    new, n = re.subn(r"(?m)^(\s+end_s:\s*)[0-9.]+", lambda m: f"{m.group(1)}{end_s:.1f}", text, count=1)
    if n != 1:
        raise SystemExit(f"{src}: no schedule end_s line to change")
    path = out / f"{src.stem}_soak_{cycles}x.yaml"
    path.write_text(new)
    m = load_mission(path)
    for v in m.vehicles:
        if len(v.hops) != cycles * hops_per_cycle:
            raise SystemExit(f"{path}: vehicle {v.sysid} has {len(v.hops)} hops, expected {cycles * hops_per_cycle}")
    return path, cycles, cycle_s


def _rss_mb(pid: int) -> float | None:
    try:
        return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE_B / 1e6
    except (OSError, IndexError, ValueError):
        return None


@dataclass
class Sample:
    wall_s: float
    sim_s: float
    name: str
    pid: int
    rss_mb: float
    cpu_s: float


class Sampler:
    """fly_sitl's progress callback: every ``period_s`` of wall time, RSS and CPU of each
    sitl-mock and companion below this process, and of this process, each sample a row
    written to ``csv_path`` at once (kept in memory, they would grow the runner's RSS)."""

    def __init__(self, period_s: float, csv_path: Path) -> None:
        self.period_s = period_s
        self.count = 0
        self._next = 0.0
        self._t0 = time.monotonic()
        self._file = csv_path.open("w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(("wall_s", "sim_s", "process", "pid", "rss_mb", "cpu_s"))

    def close(self) -> None:
        self._file.close()

    def __call__(self, p: dict) -> None:
        now = time.monotonic()
        if now < self._next or p.get("sim_t") is None:
            return
        self._next = now + self.period_s
        sim = float(p["sim_t"])
        me = os.getpid()
        todo, seen = [me], {me}
        procs = [(me, "runner")]
        while todo:
            for c in _children(todo.pop()):
                if c not in seen:
                    seen.add(c)
                    todo.append(c)
                    k = _kind(c)
                    if k is not None:
                        procs.append((c, k[0] if k[1] is None else f"{k[0]} {k[1]}"))
        for pid, name in procs:
            rss, cpu = _rss_mb(pid), _cpu_s(pid)
            if rss is not None and cpu is not None:
                self._csv.writerow((f"{now - self._t0:.2f}", f"{sim:.2f}", name, pid, f"{rss:.2f}", f"{cpu:.2f}"))
                self.count += 1
        self._file.flush()


def _process_order(name: str) -> tuple[str, int]:
    return name.split()[0], int(name.split()[-1]) if name[-1].isdigit() else 0


def _slope_per_10min(t: np.ndarray, y: np.ndarray) -> float:
    if len(t) < 3 or np.ptp(t) <= 0:
        return math.nan
    return float(np.polyfit(t, y, 1)[0] * 600.0)


def memory_cpu(samples: list[Sample], t_start: float, t_end: float) -> dict[str, dict]:
    """Per process: RSS at start, half time and end of the cycles, the second half's slope,
    CPU per sim second over each half."""
    half = 0.5 * (t_start + t_end)
    out: dict[str, dict] = {}
    for name in sorted({s.name for s in samples}, key=_process_order):
        ss = [s for s in samples if s.name == name and t_start <= s.sim_s <= t_end]
        if len(ss) < 4:
            continue
        t = np.array([s.sim_s for s in ss])
        rss = np.array([s.rss_mb for s in ss])
        cpu = np.array([s.cpu_s for s in ss])
        second = t >= half

        def at(x: float) -> float:
            return float(rss[int(np.argmin(np.abs(t - x)))])

        def cpu_rate(a: float, b: float) -> float:
            ia, ib = int(np.argmin(np.abs(t - a))), int(np.argmin(np.abs(t - b)))
            return float((cpu[ib] - cpu[ia]) / (t[ib] - t[ia])) if t[ib] > t[ia] else math.nan

        out[name] = {"rss_start_mb": at(t_start), "rss_half_mb": at(half), "rss_end_mb": at(t_end),
                     "rss_max_mb": float(rss.max()),
                     "rss_slope_mb_per_10min": _slope_per_10min(t[second], rss[second]),
                     "cpu_s_per_sim_s_first": cpu_rate(t_start, half), "cpu_s_per_sim_s_second": cpu_rate(half, t_end),
                     "cpu_s_total": float(cpu[-1])}
    return out


def truth_figures(truth_csv: Path) -> dict:
    """Separation and gaps from the mock's truth log (columns t_s, sysid, x_m, y_m, z_m, ..., landed)."""
    with truth_csv.open() as f:
        header = f.readline().strip().split(",")
    cols = [header.index(c) for c in ("t_s", "sysid", "x_m", "y_m", "z_m", "landed")]
    a = np.loadtxt(truth_csv, delimiter=",", skiprows=1, usecols=cols, ndmin=2)
    ids = sorted({int(s) for s in a[:, 1]})
    per = {i: a[a[:, 1] == i] for i in ids}
    n = min(len(v) for v in per.values())
    t = per[ids[0]][:n, 0]
    pos = np.stack([per[i][:n, 2:5] for i in ids], axis=1)  # (T, N, 3)
    landed = np.stack([per[i][:n, 5] > 0.5 for i in ids], axis=1)
    best_any, best_air, pair_any, pair_air, t_air = math.inf, math.inf, None, None, math.nan
    for j in range(len(ids)):
        for k in range(j + 1, len(ids)):
            d = np.linalg.norm(pos[:, j] - pos[:, k], axis=1)
            if d.min() < best_any:
                best_any, pair_any = float(d.min()), (ids[j], ids[k])
            air = ~landed[:, j] & ~landed[:, k]
            if air.any() and d[air].min() < best_air:
                i_min = int(np.argmin(np.where(air, d, np.inf)))
                best_air, pair_air, t_air = float(d[i_min]), (ids[j], ids[k]), float(t[i_min])
    gaps = {}
    for i in ids:
        gaps[i] = log_gaps(per[i][:, 0])
    return {"sim_end_s": float(t[-1]), "rows_per_vehicle": int(n), "min_sep_air_m": best_air, "min_sep_air_pair": pair_air,
            "min_sep_air_t_s": t_air, "min_sep_any_m": best_any, "min_sep_any_pair": pair_any, "gaps": gaps}


def log_gaps(t: np.ndarray) -> dict:
    """Largest step of a log's time column against its period (the median step)."""
    if len(t) < 3:
        return {"rows": int(len(t)), "period_s": math.nan, "max_step_s": math.nan, "at_s": math.nan, "gaps": 0}
    dt = np.diff(t)
    period = float(np.median(dt))
    k = int(np.argmax(dt))
    return {"rows": int(len(t)), "period_s": period, "max_step_s": float(dt[k]), "at_s": float(t[k]),
            "gaps": int(np.sum(dt > GAP_FACTOR * period)), "backwards": int(np.sum(dt <= 0))}


def lockstep_windows(mock_log: str, sysid: int) -> list[tuple[float, float]]:
    """Sim-time windows [dropped, joined] in which the mock did not wait for ``sysid``'s
    companion (its lockstep wall timeout expired: the companion was late, the sim went on)."""
    out, start = [], None
    for t, what in re.findall(rf"t=([0-9.]+) s: lockstep client of sysid {sysid} (dropped|joined)", mock_log):
        if what == "dropped":
            start = float(t)
        elif start is not None:
            out.append((start, float(t)))
            start = None
    if start is not None:
        out.append((start, math.inf))
    return out


def companion_gaps(csv_path: Path, windows: list[tuple[float, float]] = ()) -> dict:
    """Gaps of a companion's internals CSV from its first mission row on (module docstring);
    ``in_lockstep_drop``: how many lie within one of ``windows``, widened by two ticks and a half (the
    mock logs a drop at the tick after the one it waited for, and a join at the answered one)."""
    t: list[float] = []
    with csv_path.open() as f:
        started = False
        for r in csv.DictReader(f):
            started = started or r["phase"] == "mission"
            if started and r["t_s"]:
                t.append(float(r["t_s"]))
    ta = np.array(t)
    g = log_gaps(ta)
    if len(ta) >= 3:
        dt = np.diff(ta)
        gaps = np.where(dt > GAP_FACTOR * g["period_s"])[0]
        tick = g["period_s"]
        g["in_lockstep_drop"] = int(sum(any(a - 2.5 * tick <= ta[i] and ta[i + 1] <= b + 2.5 * tick for a, b in windows)
                                        for i in gaps))
    return g


def read_samples(path: Path) -> list[Sample]:
    with path.open() as f:
        return [Sample(float(r["wall_s"]), float(r["sim_s"]), r["process"], int(r["pid"]), float(r["rss_mb"]),
                       float(r["cpu_s"])) for r in csv.DictReader(f)]


def fly(a: argparse.Namespace, out: Path) -> Path:
    """Fly the soak into ``out``: the samples to soak_samples.csv, the run's facts to soak_run.json."""
    path, cycles, cycle_s = soak_mission(a.mission, a.sim_s, out)
    mission = load_mission(path)
    print(f"soak: {path.name}: {len(mission.vehicles)} UAVs, {cycles} cycles of {cycle_s:g} s = {mission.end_s:g} s of "
          f"schedule, seed {a.seed}; {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f} at start; run in {out}", flush=True)
    sampler = Sampler(a.sample_s, out / "soak_samples.csv")
    wall_limit = a.wall_limit_s if a.wall_limit_s is not None else 4.0 * mission.end_s + 600.0
    t_wall = time.monotonic()
    try:
        res = fly_sitl(FlyOptions(path, out, seed=a.seed, wall_limit_s=wall_limit), progress=sampler)
    finally:
        sampler.close()
    (out / "soak_run.json").write_text(json.dumps({"mission": str(path), "cycles": cycles, "cycle_s": cycle_s,
                                                   "seed": a.seed, "wall_s": time.monotonic() - t_wall,
                                                   "died": res.died, "load_at_end": os.getloadavg()[0]}))
    return out


def analyze(out: Path) -> int:
    """Print the figures of a soak run directory (module docstring); 0 if they pass."""
    run = json.loads((out / "soak_run.json").read_text())
    mission = load_mission(Path(run["mission"]))
    samples = read_samples(out / "soak_samples.csv")
    wall = run["wall_s"]
    log = (out / "sitl-mock.log").read_text(errors="replace")
    m0 = re.search(r"mission t=0 at sim ([0-9.]+) s", log)
    t0 = float(m0.group(1)) if m0 else math.nan
    stop = re.search(r"stopped at t=([0-9.]+) s sim after ([0-9.]+) s wall.*contacts (\d+)", log)
    if run["died"]:
        print(f"RUN DID NOT COMPLETE: {', '.join(run['died'])}")
    if stop:
        print(f"mock: {float(stop.group(1)):.1f} s sim in {float(stop.group(2)):.1f} s wall; runner wall {wall:.0f} s; "
              f"{run['cycles']} cycles; mission t=0 at sim {t0:.1f} s, cycles end at sim {t0 + mission.end_s:.1f} s")
    contacts = int(stop.group(3)) if stop else None
    print("\nRSS [MB] over the cycles, at 0, 1/4, 1/2, 3/4 and all of them:")
    span = mission.end_s
    for name in sorted({s.name for s in samples}, key=_process_order):
        ss = [s for s in samples if s.name == name and t0 <= s.sim_s <= t0 + span]
        if ss:
            t = np.array([s.sim_s for s in ss])
            pts = [ss[int(np.argmin(np.abs(t - (t0 + f * span))))].rss_mb for f in (0.0, 0.25, 0.5, 0.75, 1.0)]
            print(f"  {name:13s} " + "  ".join(f"{v:7.1f}" for v in pts))
    mc = memory_cpu(samples, t0, t0 + mission.end_s)
    print(f"\nmemory and CPU over the cycles (sim {t0:.0f}-{t0 + mission.end_s:.0f} s; {len(samples)} samples "
          f"in soak_samples.csv); flat: RSS slope over the second half <= {RSS_SLOPE_MAX_MB_PER_10MIN:g} MB per 10 min "
          f"of sim time, CPU per sim s second half / first half <= {CPU_RATIO_MAX:g}")
    print(f"  {'process':13s} {'RSS start':>9s} {'half':>7s} {'end':>7s} {'max':>7s} {'slope MB/10min':>14s} "
          f"{'CPU s/sim s 1st':>15s} {'2nd':>6s} {'ratio':>6s}")
    mem_flat = cpu_flat = True
    for name, r in mc.items():
        ratio = r["cpu_s_per_sim_s_second"] / r["cpu_s_per_sim_s_first"] if r["cpu_s_per_sim_s_first"] > 0 else math.nan
        r["cpu_ratio"] = ratio
        mem_ok = not r["rss_slope_mb_per_10min"] > RSS_SLOPE_MAX_MB_PER_10MIN
        cpu_ok = not ratio > CPU_RATIO_MAX
        mem_flat &= mem_ok
        cpu_flat &= cpu_ok
        print(f"  {name:13s} {r['rss_start_mb']:8.1f}M {r['rss_half_mb']:6.1f}M {r['rss_end_mb']:6.1f}M {r['rss_max_mb']:6.1f}M "
              f"{r['rss_slope_mb_per_10min']:+14.2f} {r['cpu_s_per_sim_s_first']:15.3f} {r['cpu_s_per_sim_s_second']:6.3f} "
              f"{ratio:6.2f}{'' if mem_ok and cpu_ok else '  <-- ' + ('RSS' if not mem_ok else '') + (' CPU' if not cpu_ok else '')}")
    print(f"  memory {'FLAT' if mem_flat else 'NOT FLAT'}, CPU {'FLAT' if cpu_flat else 'NOT FLAT'}")

    tf = truth_figures(out / "truth.csv")
    print(f"\ncontacts (mock) {contacts}; min separation from truth.csv: in the air {tf['min_sep_air_m']:.2f} m "
          f"(UAVs {tf['min_sep_air_pair']}, sim {tf['min_sep_air_t_s']:.1f} s), any two {tf['min_sep_any_m']:.2f} m "
          f"(UAVs {tf['min_sep_any_pair']})")
    print(f"\ngaps (largest step of sim time between rows vs the period; gap = step > {GAP_FACTOR:g} periods):")
    no_gaps = True
    for sysid, g in tf["gaps"].items():
        no_gaps &= g["gaps"] == 0 and g["backwards"] == 0
        print(f"  truth.csv UAV {sysid}: {g['rows']} rows, period {1e3 * g['period_s']:.0f} ms, largest step "
              f"{1e3 * g['max_step_s']:.0f} ms at sim {g['at_s']:.2f} s, gaps {g['gaps']}")
    comp_gaps = {}
    for v in sorted(mission.vehicles, key=lambda v: v.sysid):
        p = out / f"companion_{v.sysid}.csv"
        if not p.exists():
            print(f"  companion_{v.sysid}.csv: missing")
            no_gaps = False
            continue
        windows = lockstep_windows(log, v.sysid)
        g = comp_gaps[v.sysid] = companion_gaps(p, windows)
        unexplained = g["gaps"] - g.get("in_lockstep_drop", 0)
        no_gaps &= unexplained == 0 and g.get("backwards", 0) == 0
        print(f"  companion_{v.sysid}.csv from its first mission row: {g['rows']} rows, period {1e3 * g['period_s']:.0f} ms, "
              f"largest step {1e3 * g['max_step_s']:.0f} ms at vehicle t {g['at_s']:.2f} s, gaps {g['gaps']}, of them "
              f"{g.get('in_lockstep_drop', 0)} while the mock had dropped its lockstep client ({len(windows)} drops)")
    print(f"  {'NO GAPS' if no_gaps else 'GAPS'} (a companion's gap counts unless the mock had dropped its lockstep "
          "client then: its wall timeout expired under load and the sim went on without it, which the truth log shows "
          "is not a gap of the simulation)")
    ok = not run["died"] and contacts == 0 and mem_flat and cpu_flat and no_gaps
    (out / "soak.json").write_text(json.dumps({
        **run, "contacts": contacts, "processes": mc, "truth": tf, "companion_gaps": comp_gaps,
        "memory_flat": mem_flat, "cpu_flat": cpu_flat, "no_gaps": no_gaps}, indent=2, default=str))
    print(f"\nsoak {'PASS' if ok else 'FAIL'}: {out / 'soak.json'}")
    return 0 if ok else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", type=Path, default=Path("missions/aerial_filming.yaml"))
    ap.add_argument("--sim-s", type=float, default=1800.0, help="sim time of the cycles (default 30 min)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="run directory (default: a new temp dir)")
    ap.add_argument("--sample-s", type=float, default=2.0, help="wall time between /proc samples")
    ap.add_argument("--wall-limit-s", type=float, default=None, help="give up after this (default 4 x the sim time + 10 min)")
    ap.add_argument("--analyze", type=Path, default=None, metavar="DIR", help="only print the figures of a finished run")
    a = ap.parse_args()
    if a.analyze is not None:
        return analyze(a.analyze)
    out = a.out or Path(tempfile.mkdtemp(prefix="bench_soak_"))
    out.mkdir(parents=True, exist_ok=True)
    return analyze(fly(a, out))


if __name__ == "__main__":
    raise SystemExit(main())

"""Wall time per simulated second: the in-process harness against SITL (prints figures, asserts nothing).

    python bench/bench_harness.py [--mission missions/aerial_filming.yaml] [--duration-s 60] [--seed 1]
                                  [--sitl | --sitl-log RUN_DIR/sitl-mock.log] [--out DIR]

The harness (``harness.run_mission``) flies the mission for ``--duration-s`` of sim time
(from sim 0: the vehicles parked, take-off, the start of the mission) with its logs written,
as a report needs them. The SITL figure is either flown here with the same mission, seed and
sim-time limit (``--sitl``: ``mission.fly.fly_sitl``, lockstep, sitl-mock + one companion
process per vehicle), or read from the stop line of a SITL run's ``sitl-mock.log``
(``--sitl-log``; the mock's own sim and wall time, start-up of the processes excluded).
Both wall figures are the mock's or the harness's loop time, not the process start-up.
CPU time per sim second is printed beside wall time, since this machine is shared: the
harness's own (one process, GP refits in line), and with ``--sitl`` that of every SITL
process (sitl-mock, the companions, the upload; resource.getrusage of the waited children,
start-up included). On an idle machine the harness's wall time is its CPU time; SITL's wall
time is at best its CPU time spread over the cores.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import tempfile
import time
from pathlib import Path

from harness import mission_timing, run_mission
from mission.model import load_mission


def _sitl_figure_from_log(path: Path) -> tuple[float, float]:
    text = path.read_text(errors="replace")
    m = re.search(r"stopped at t=([0-9.]+) s sim after ([0-9.]+) s wall", text)
    if m is None:
        raise SystemExit(f"{path}: no stop line of sitl-mock")
    return float(m.group(1)), float(m.group(2))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", type=Path, default=Path("missions/aerial_filming.yaml"))
    ap.add_argument("--duration-s", type=float, default=60.0, help="sim time to fly [s] (default 60)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="keep the run directories here (default: a temp dir)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--sitl", action="store_true", help="also fly the same in SITL (one lockstep flight)")
    g.add_argument("--sitl-log", type=Path, default=None, help="take the SITL figure from this sitl-mock.log")
    a = ap.parse_args()
    mission = load_mission(a.mission)
    timing = mission_timing(mission, a.duration_s)
    base = a.out or Path(tempfile.mkdtemp(prefix="bench_harness_"))
    n = len(mission.vehicles)
    print(f"{mission.name}: {n} UAVs, seed {a.seed}, {timing.duration_s:g} s of sim time "
          f"(mission t = 0 at sim {timing.mission_start_sim_s} s); {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    res = run_mission(a.mission, a.seed, duration_s=a.duration_s, out_dir=base / "harness")
    steps = max(1, res.ticks) * n
    print(f"harness: {res.sim_time_s:.2f} s sim in {res.wall_time_s:.2f} s wall: "
          f"{res.wall_per_sim_s:.3f} s wall per sim s ({1 / res.wall_per_sim_s:.2f}x real time), "
          f"{res.cpu_per_sim_s:.3f} s CPU per sim s; "
          f"agents {res.agent_wall_s / res.wall_time_s:.0%} of it ({1e3 * res.agent_wall_s / steps:.2f} ms per agent "
          f"step), world + commanders + telemetry {1e3 * res.world_wall_s / max(1, res.ticks):.2f} ms per tick")
    sitl: tuple[float, float] | None = None
    if a.sitl:
        from mission.fly import FlyOptions, fly_sitl
        t = time.monotonic()
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        fly = fly_sitl(FlyOptions(a.mission, base / "sitl", seed=a.seed, duration_s=a.duration_s))
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        sitl = _sitl_figure_from_log(base / "sitl" / "sitl-mock.log")
        print(f"sitl run: {time.monotonic() - t:.1f} s wall with process start-up and upload, {cpu:.1f} s CPU of all "
              f"its processes ({cpu / sitl[0]:.3f} s CPU per sim s, {cpu / sitl[0] / res.cpu_per_sim_s:.1f}x the "
              f"harness's); died: {fly.died or 'none'}")
    elif a.sitl_log is not None:
        sitl = _sitl_figure_from_log(a.sitl_log)
    if sitl is not None:
        sim_s, wall_s = sitl
        per = wall_s / sim_s
        print(f"sitl:    {sim_s:.2f} s sim in {wall_s:.2f} s wall: {per:.3f} s wall per sim s ({1 / per:.2f}x real time)")
        print(f"harness / sitl: {per / res.wall_per_sim_s:.1f}x faster")
    print(f"logs in {base}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

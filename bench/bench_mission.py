"""Wall time of a whole mission in SITL (lockstep), and where the CPU goes (prints figures, asserts nothing).

    python bench/bench_mission.py [--mission missions/aerial_filming.yaml] [--seed 1] [--out DIR]
                                  [--duration-s S]

Flies ``mission.fly.fly_sitl`` exactly as ``mission fly FILE --sitl`` does (sitl-mock + one
companion process per vehicle, lockstep, the paper's noise) and prints:
- the mock's own sim and wall time of the simulation loop (its stop line) and the runner's
  wall time with process start-up, upload and shut-down;
- CPU time per process kind, sampled from /proc/<pid>/stat once per 0.5 s while the run
  lasts (the last sample of each process, so at most 0.5 s of its CPU is missed): the
  mock, the companions (all of them, and per vehicle), and the runner itself;
- inside the companions: the CPU time their agents spend in ``Agent.step`` (the law, EKF,
  GP, quadrotor mapping), from the companions' own per-tick timing in their CSV (the
  ``step_cpu_ms`` column: CPU time of the pump's thread); the rest of a companion's CPU is
  the pump (MAVLink decode and encode, the swarm bus, logs) and the GP refit thread.
On a 2-core machine the wall time is at best the total CPU time / 2.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import re
import tempfile
import threading
import time
from pathlib import Path

from mission.fly import FlyOptions, fly_sitl
from mission.model import load_mission

CLK_TCK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime (fields 14, 15 of proc(5))


def _kind(pid: int) -> tuple[str, int | None] | None:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    text = [c.decode(errors="replace") for c in cmd]
    joined = " ".join(text)
    if "sitl-mock" in joined:
        return "sitl-mock", None
    if "/companion" in joined or joined.startswith("companion"):
        sysid = next((int(text[i + 1]) for i, c in enumerate(text[:-1]) if c == "--sysid"), None)
        return "companion", sysid
    return None


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


class Sampler(threading.Thread):
    """Last CPU time seen of every sitl-mock and companion process below this one."""

    def __init__(self, period_s: float = 0.5) -> None:
        super().__init__(daemon=True)
        self.period_s = period_s
        self.last: dict[int, tuple[str, int | None, float]] = {}
        self.stop = threading.Event()

    def run(self) -> None:
        me = os.getpid()
        while not self.stop.is_set():
            todo, seen = [me], set()
            while todo:
                p = todo.pop()
                for c in _children(p):
                    if c not in seen:
                        seen.add(c)
                        todo.append(c)
                        k = _kind(c)
                        cpu = _cpu_s(c)
                        if k is not None and cpu is not None:
                            self.last[c] = (k[0], k[1], cpu)
            self.stop.wait(self.period_s)


def _step_cpu_ms(csv_path: Path) -> list[float]:
    with csv_path.open() as f:
        r = csv.DictReader(f)
        if "step_cpu_ms" not in (r.fieldnames or []):
            return []
        return [float(row["step_cpu_ms"]) for row in r if row["step_cpu_ms"] not in ("", "nan")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", type=Path, default=Path("missions/aerial_filming.yaml"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration-s", type=float, default=None, help="sim time limit (default: the whole mission)")
    ap.add_argument("--out", type=Path, default=None, help="keep the run directory here (default: a temp dir)")
    a = ap.parse_args()
    mission = load_mission(a.mission)
    out = a.out or Path(tempfile.mkdtemp(prefix="bench_mission_"))
    print(f"{mission.name}: {len(mission.vehicles)} UAVs, schedule end {mission.end_s:g} s, seed {a.seed}; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f} "
          f"at start; run in {out}")
    sampler = Sampler()
    sampler.start()
    t0, cpu0 = time.monotonic(), time.process_time()
    res = fly_sitl(FlyOptions(a.mission, out, seed=a.seed, duration_s=a.duration_s))
    wall = time.monotonic() - t0
    runner_cpu = time.process_time() - cpu0
    sampler.stop.set()
    sampler.join()
    m = re.search(r"stopped at t=([0-9.]+) s sim after ([0-9.]+) s wall", (out / "sitl-mock.log").read_text(errors="replace"))
    if res.died:
        print(f"run did not complete: {', '.join(res.died)}")
    if m:
        sim_s, loop_wall = float(m.group(1)), float(m.group(2))
        print(f"mock loop: {sim_s:.1f} s sim in {loop_wall:.1f} s wall ({sim_s / loop_wall:.2f}x real time); "
              f"runner wall with start-up, upload and shut-down {wall:.1f} s")
    else:
        sim_s = float("nan")
        print(f"runner wall {wall:.1f} s (no mock stop line)")
    mock = sum(c for k, _, c in sampler.last.values() if k == "sitl-mock")
    comps = {s: c for k, s, c in sampler.last.values() if k == "companion"}
    total = mock + sum(comps.values()) + runner_cpu
    print(f"CPU: total {total:.1f} s ({total / max(sim_s, 1e-9):.2f} s per sim s); sitl-mock {mock:.1f} s "
          f"({100 * mock / total:.0f} %); companions {sum(comps.values()):.1f} s ({100 * sum(comps.values()) / total:.0f} %, "
          f"per vehicle {', '.join(f'{s}: {c:.0f}' for s, c in sorted(comps.items(), key=lambda x: x[0] or 0))}); "
          f"runner {runner_cpu:.1f} s")
    steps = {s: _step_cpu_ms(out / f"companion_{s}.csv") for s in comps if s is not None}
    in_step = sum(sum(v) for v in steps.values()) / 1e3
    n_steps = sum(len(v) for v in steps.values())
    if n_steps:
        per = sorted(x for v in steps.values() for x in v)
        print(f"Agent.step (CPU): {in_step:.1f} s over {n_steps} ticks (median {per[len(per) // 2]:.2f} ms, "
              f"p99 {per[int(0.99 * (len(per) - 1))]:.2f} ms), {100 * in_step / max(sum(comps.values()), 1e-9):.0f} % of "
              f"the companions' CPU; the rest is the pump (decode, encode, swarm bus, logs) and the GP refit thread")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

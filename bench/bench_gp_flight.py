"""GP on against GP off on the quadrotor mock: missions/wrench_step.yaml flown twice, same seed.

    python bench/bench_gp_flight.py [--seed 3] [--out out/bench_gp]

Real processes (sitl-mock + companion, lockstep, the paper's noise). A 2.1 N force step
acts from mission t = 20 s; the GP's window is full of disturbed data by 45 s, when the
mission switches compensation on. Prints the RMS of truth position minus the companion's
reference over [50, 82] s with --gp off and with the mission's at=45 (mission.report.tracking_rms_m).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mission.fly import FlyOptions, fly_sitl
from mission.report import tracking_rms_m

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("out/bench_gp"))
    a = ap.parse_args()
    mission = REPO / "missions" / "wrench_step.yaml"
    rms = {}
    for label, gp in (("off", "off"), ("on at 45 s", None)):
        run = a.out / label.split()[0]
        res = fly_sitl(FlyOptions(mission, run, seed=a.seed, gp=gp))
        if res.died:
            print(f"run {label} did not complete: {res.died}", file=sys.stderr)
            return 1
        rms[label] = tracking_rms_m(run, 1, 50.0, 82.0)
    off, on = rms["off"], rms["on at 45 s"]
    print(f"wrench_step seed {a.seed}: RMS position error over mission [50, 82] s: "
          f"GP off {off:.3f} m, GP on {on:.3f} m ({100 * (on - off) / off:+.0f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

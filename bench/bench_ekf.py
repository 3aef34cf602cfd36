"""NavEkf per-call CPU time: predict_imu, update_attitude, update_position (with velocity).

Feeds a level hover at 50 Hz (IMU and attitude every tick, position + velocity every
tick too so that each call is timed the same number of times) with the mock's noise
figures, and prints the fastest of ``--repeats`` blocks of ``--calls`` calls per method,
in microseconds of process CPU time (time.process_time) and of wall time
(time.perf_counter). BLAS is pinned to one thread with threadpoolctl (2-core machine,
PAPER_NOTES "numbers for performance work"); the load average is printed because the
machine is shared. Nothing is asserted.

Run: python bench/bench_ekf.py [--calls 2000] [--repeats 5] [--seed 0]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
from threadpoolctl import threadpool_limits

from companion.core.ekf import EkfConfig, NavEkf
from companion.core.ekf_model import quat_exp, quat_mul
from companion.units import G0_M_S2

DT_S = 0.02  # the mock's and PX4's HIGHRES_IMU / ATTITUDE_QUATERNION period (50 Hz)


def run(calls: int, repeats: int, seed: int) -> dict[str, tuple[float, float]]:
    """{method: (best CPU us per call, best wall us per call)}."""
    cfg = EkfConfig()
    rng = np.random.default_rng(seed)
    ekf = NavEkf(cfg)
    n = calls * repeats + 1
    gyro = rng.normal(0.0, cfg.gyro_noise_density_rad_s_rt_hz / math.sqrt(DT_S), (n, 3))
    acc = rng.normal(0.0, cfg.accel_noise_density_m_s2_rt_hz / math.sqrt(DT_S), (n, 3)) + [0, 0, -G0_M_S2]
    att = [quat_mul(np.array([1.0, 0, 0, 0]), quat_exp(d)) for d in rng.normal(0, cfg.attitude_sigma_rad, (n, 3))]
    pos = rng.normal(0.0, cfg.position_sigma_m, (n, 3))
    vel = rng.normal(0.0, cfg.velocity_sigma_m_s, (n, 3))
    ekf.update_position(0.0, pos[0], vel[0])
    ekf.update_attitude(0.0, att[0])
    ekf.predict_imu(0.0, gyro[0], acc[0])
    names = ("predict_imu", "update_attitude", "update_position")
    best: dict[str, list[float]] = {k: [math.inf, math.inf] for k in names}
    k = 1
    for _ in range(repeats):
        spent = {name: [0.0, 0.0] for name in best}
        for _ in range(calls):
            t = k * DT_S
            for name, call in (("predict_imu", lambda: ekf.predict_imu(t, gyro[k], acc[k])),
                               ("update_attitude", lambda: ekf.update_attitude(t, att[k])),
                               ("update_position", lambda: ekf.update_position(t, pos[k], vel[k]))):
                c0, w0 = time.process_time(), time.perf_counter()
                call()
                spent[name][0] += time.process_time() - c0
                spent[name][1] += time.perf_counter() - w0
            k += 1
        for name, (c, w) in spent.items():
            best[name][0] = min(best[name][0], c / calls * 1e6)
            best[name][1] = min(best[name][1], w / calls * 1e6)
    print(f"counters after the run: {ekf.counters}")
    return {name: (c, w) for name, (c, w) in best.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (1 min); {a.repeats} blocks of {a.calls} calls, fastest block")
    with threadpool_limits(limits=1):
        res = run(a.calls, a.repeats, a.seed)
    for name, (cpu, wall) in res.items():
        print(f"  {name:16s} {cpu:7.1f} us CPU   {wall:7.1f} us wall per call")
    tick = sum(c for c, _ in res.values())
    print(f"  one 50 Hz tick with all three: {tick:.0f} us CPU = {tick / (DT_S * 1e6) * 100:.2f} % of a core")


if __name__ == "__main__":
    main()

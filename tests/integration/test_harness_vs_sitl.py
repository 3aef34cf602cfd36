"""The in-process harness agrees with SITL: headon_2, seed 1, flown both ways, judged from truth.

SITL: ``mission.fly.fly_sitl`` (sitl-mock + two companion processes, lockstep, MAVLink over
UDP); harness: ``harness.run_mission`` on the same mission, seed, UTC epoch and mission start.
What differs between the two paths, and so what each tolerance allows for (harness.run lists
them): the start-up hold of the mock (each resend of the t = 0 tick draws new sensor noise, a
number that depends on process start-up), the swarm bus's delivery (one or two ticks in SITL,
depending on which companion answered a tick last), float32 on the wire (emulated).

Tolerances, each from what was measured on this scenario:
- Noise off, before the two vehicles come within 1.5 d_c = 12 m of each other (parked, arming,
  take-off, hold at the start, the first seconds of the hop): same truth to 1e-4 m. Nothing
  there depends on the bus, so the plant, sensors, commander, stream schedule and start timing
  must be emulated exactly (measured: equal to the truth log's 1e-6 m print resolution).
  Closer, the bus timing enters: the first difference was measured at 10.4 m with one-tick
  delivery, at 7.1 m with two; two SITL runs of the same seed also part at 7.1 m.
- The head-on pass is a saddle: a tick of bus timing changes how wide and how long it is.
  Two SITL runs of seed 1 with noise off differ by up to 7 m in the middle of the pass and by
  0.3 m in minimum separation (3.56 m, 3.27 m); SITL against the harness, up to 1.0 m and
  by 0.06 m in one measured pair of runs, up to 8.6 m and by 0.35 m in another. So the pass
  is compared by its outcome: no
  contact, at least the 1.5 m safety distance in both, the same hops on time, minimum
  separations within 1.0 m of each other.
- At the end of each hold (at rest at the target, where the path no longer matters): within
  0.1 m with noise off (measured 0.02 m), within 0.5 m with the paper's noise (each run's EKF
  error, RMS 0.1-0.2 m per axis, and the noise realizations differ: 0.5 m is the at-target
  tolerance of tests/integration/test_swarm_flight.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness import mission_timing, run_mission
from mission.fly import FlyOptions, fly_sitl
from mission.model import load_mission
from mission.report import write_report
from mission.runlogs import read_truth

pytestmark = [pytest.mark.integration, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
MISSION = REPO / "missions" / "headon_2.yaml"
SEED = 1
UTC_EPOCH_S = 1_800_000_000
EXACT_M = 1e-4
EXACT_WINDOW_FACTOR = 1.5  # x sensing radius d_c
MIN_SEP_TOL_M = 1.0
SAFETY_M = 1.5


def _fly_both(tmp_path: Path, noise: bool) -> tuple[Path, Path]:
    sitl, harn = tmp_path / "sitl", tmp_path / "harness"
    res = fly_sitl(FlyOptions(MISSION, sitl, seed=SEED, noise="on" if noise else "off", utc_epoch_s=UTC_EPOCH_S,
                              wall_limit_s=600.0))
    assert not res.died, res.died
    h = run_mission(MISSION, SEED, noise=noise, out_dir=harn, utc_epoch_s=UTC_EPOCH_S)
    assert h.phases == {1: "done", 2: "done"}
    return sitl, harn


def _common(a_dir: Path, b_dir: Path):  # type: ignore[no-untyped-def]
    a, b = read_truth(a_dir / "truth.csv"), read_truth(b_dir / "truth.csv")
    ta, tb = np.round(a.t_s * 1000).astype(np.int64), np.round(b.t_s * 1000).astype(np.int64)
    t, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    return t / 1000.0, a.pos_ned_m[ia], b.pos_ned_m[ib]


def _hold_ends_s(mission) -> list[float]:  # type: ignore[no-untyped-def]
    t0 = mission_timing(mission).mission_start_sim_s
    return sorted({t0 + h.arrive_s + h.hold_s for v in mission.vehicles for h in v.hops})


def _outcome(sitl: Path, harn: Path) -> tuple[dict, dict]:
    ra = write_report(sitl, MISSION, figures=False)
    rb = write_report(harn, MISSION, figures=False)
    for r in (ra, rb):
        assert r["contacts"] == 0
        assert r["min_separation_m"] >= SAFETY_M
    assert ra["hops_on_time"] == rb["hops_on_time"] == ra["hops_total"]
    assert abs(ra["min_separation_m"] - rb["min_separation_m"]) <= MIN_SEP_TOL_M, (ra["min_separation_m"],
                                                                                  rb["min_separation_m"])
    assert ra["mission_start_sim_s"] == pytest.approx(rb["mission_start_sim_s"], abs=1e-6)
    return ra, rb


def _at_rest_agree(sitl: Path, harn: Path, tol_m: float) -> None:
    mission = load_mission(MISSION)
    t, pa, pb = _common(sitl, harn)
    for t_end in _hold_ends_s(mission):
        k = int(np.argmin(np.abs(t - (t_end - 0.02))))  # the last tick of the hold
        d = np.linalg.norm(pa[k] - pb[k], axis=1)
        assert d.max() <= tol_m, (t_end, d)


def test_noise_off_same_truth_until_the_bus_matters_then_same_outcome(tmp_path):
    sitl, harn = _fly_both(tmp_path, noise=False)
    mission = load_mission(MISSION)
    t, pa, pb = _common(sitl, harn)
    sep = np.linalg.norm(pa[:, 0] - pa[:, 1], axis=1)
    window = np.cumsum(sep <= EXACT_WINDOW_FACTOR * mission.controller.sensing_radius_m) == 0
    t0 = mission_timing(mission).mission_start_sim_s
    assert t[window][-1] > t0 + mission.vehicle(1).hops[0].depart_s  # the window covers take-off, the hold and the departure
    diff = np.linalg.norm(pa[window] - pb[window], axis=2)
    assert diff.max() <= EXACT_M, (t[window][np.argmax(diff.max(axis=1))], diff.max())
    _outcome(sitl, harn)
    _at_rest_agree(sitl, harn, 0.1)


def test_paper_noise_same_outcome(tmp_path):
    sitl, harn = _fly_both(tmp_path, noise=True)
    _outcome(sitl, harn)
    _at_rest_agree(sitl, harn, 0.5)

"""The paper's law flying real processes: sitl-mock + one companion per vehicle, lockstep,
the paper's noise (position sigma 1 m, attitude 0.5 deg), judged from the mock's truth log.

Reference for every check: the truth log (what really happened) against the mission file.
Tolerances:
- separation >= 1.5 m: the safety distance the potential keeps (r_i + r_j, PAPER_NOTES 6);
  physical contact is at 0.5 m;
- "at rest at the target" at the end of each hold: within 0.5 m and slower than 0.3 m/s.
  The companion's estimate carries the EKF's error (RMS about 0.1-0.2 m per axis with the
  1 m position noise, tests/integration/test_ekf_flight.py), so a vehicle exactly on its
  estimate's target sits a few tenths off in truth; 0.5 m is about 3 sigma of that.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from mission.fly import FlyOptions, fly_sitl
from mission.model import load_mission
from mission.report import tracking_rms_m

pytestmark = [pytest.mark.integration, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SAFETY_M = 1.5
AT_TARGET_M = 0.5
AT_REST_M_S = 0.3


def load_truth(path: Path) -> tuple[np.ndarray, dict[int, np.ndarray], dict[int, np.ndarray]]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    ids = sorted({int(r["sysid"]) for r in rows})
    pos = {i: [] for i in ids}
    vel = {i: [] for i in ids}
    times = []
    for r in rows:
        i = int(r["sysid"])
        if i == ids[0]:
            times.append(float(r["t_s"]))
        pos[i].append([float(r["x_m"]), float(r["y_m"]), float(r["z_m"])])
        vel[i].append([float(r["vx_m_s"]), float(r["vy_m_s"]), float(r["vz_m_s"])])
    n = min(len(v) for v in pos.values())
    return np.array(times[:n]), {i: np.array(p[:n]) for i, p in pos.items()}, {i: np.array(v[:n]) for i, v in vel.items()}


def min_separation(pos: dict[int, np.ndarray], exclude: set[int] = frozenset()) -> tuple[float, tuple[int, int]]:
    best, pair = np.inf, (0, 0)
    ids = sorted(pos)
    for a in ids:
        for b in ids:
            if a < b:
                d = np.linalg.norm(pos[a] - pos[b], axis=1).min()
                if d < best:
                    best, pair = float(d), (a, b)
    return best, pair


def mission_start_sim_s(run: Path, sysid: int) -> float:
    with (run / f"companion_{sysid}.csv").open() as f:
        for r in csv.DictReader(f):
            if r["t_mission_s"]:
                return float(r["t_s"]) - float(r["t_mission_s"])
    raise AssertionError(f"companion {sysid} never had a mission time")


def check_hops_at_rest(run: Path, mission_file: Path) -> list[str]:
    """Each vehicle within AT_TARGET_M of its target and slower than AT_REST_M_S at the end of every hold."""
    mission = load_mission(mission_file)
    t, pos, vel = load_truth(run / "truth.csv")
    t0 = mission_start_sim_s(run, mission.vehicles[0].sysid)
    bad = []
    for v in mission.vehicles:
        for h in v.hops:
            k = int(np.searchsorted(t, t0 + h.arrive_s + h.hold_s)) - 1
            err = float(np.linalg.norm(pos[v.sysid][k] - np.array(h.target.pos_ned_m)))
            speed = float(np.linalg.norm(vel[v.sysid][k]))
            if err > AT_TARGET_M or speed > AT_REST_M_S:
                bad.append(f"vehicle {v.sysid} hop {h.index}: {err:.2f} m from target, {speed:.2f} m/s at t={t[k]:.1f}")
    return bad


def fly(mission: str, tmp_path: Path, **kw) -> tuple[Path, object]:  # type: ignore[no-untyped-def]
    run = tmp_path / "run"
    res = fly_sitl(FlyOptions(REPO / "missions" / mission, run, wall_limit_s=900.0, **kw))
    assert not res.died, (res.died, res.mock_summary)
    return run, res


def law_columns_fly(run: Path, sysid: int) -> dict[str, np.ndarray]:
    with (run / f"companion_{sysid}.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] == "mission"]
    return {k: np.array([float(r[k]) for r in rows]) for k in ("psi", "G", "camera_cost", "nearest_m")}


@pytest.mark.parametrize("mission", ["headon_2.yaml", "blocked_3.yaml", "crossing_5.yaml"])
def test_swarm_swaps_safely_and_rests_at_targets(mission, tmp_path):
    run, _ = fly(mission, tmp_path, seed=1)
    t, pos, _ = load_truth(run / "truth.csv")
    sep, pair = min_separation(pos)
    assert sep >= SAFETY_M, f"min separation {sep:.2f} m between {pair}"
    bad = check_hops_at_rest(run, REPO / "missions" / mission)
    assert not bad, bad
    # the paper's law flew it: psi and G logged, neighbours felt (G < 1 when one is inside d_c)
    cols = law_columns_fly(run, 1)
    assert np.all(np.isfinite(cols["psi"])) and cols["G"].min() < 0.9
    if mission == "blocked_3.yaml":  # cameras on: the camera cost acted at some point
        assert max(law_columns_fly(run, s)["camera_cost"].max() for s in (1, 2, 3)) > 0.01


def test_killed_companion_fails_safe_and_stays_an_obstacle(tmp_path):
    """The hovering UAV of blocked_3 loses its companion mid-flight (SIGKILL): its vehicle's
    offboard-loss failsafe takes over (mock log), and the two swappers keep >= 1.5 m from it."""
    run, res = fly("blocked_3.yaml", tmp_path, seed=2, kill_at_sim_s=(3, 30.0))
    log = (run / "sitl-mock.log").read_text()
    dropped = re.search(r"t=([0-9.]+) s: lockstep client of sysid 3 dropped", log)
    lost = re.search(r"t=([0-9.]+) s: sysid 3: offboard lost", log)
    assert dropped and lost, log[-2000:]
    # PX4: the loss action after COM_OF_LOSS_T (1.0 s default) without a setpoint; the last
    # setpoint came at most one 20 ms tick before the mock dropped the silent client
    assert 0.0 <= float(lost.group(1)) - float(dropped.group(1)) <= 1.0 + 0.02
    t, pos, _ = load_truth(run / "truth.csv")
    for other in (1, 2):
        d = np.linalg.norm(pos[other] - pos[3], axis=1)
        airborne = pos[3][:, 2] < -0.3
        assert d[airborne].min() >= SAFETY_M, f"vehicle {other} came {d[airborne].min():.2f} m from the failed vehicle"


def test_gp_cuts_tracking_error_under_a_wrench_step(tmp_path):
    """wrench_step: a 2.1 N force step from mission t = 20 s; the GP's window (250 points at
    10 Hz, 25 s) is full of disturbed data by 45 s, when compensation starts. Same seed,
    --gp off against the mission's at=45: the RMS error over [50, 82] s must drop >= 50 %
    (the issue's figure)."""
    off, _ = fly("wrench_step.yaml", tmp_path / "off", seed=3, gp="off")
    on, _ = fly("wrench_step.yaml", tmp_path / "on", seed=3)
    e_off, e_on = tracking_rms_m(off, 1, 50.0, 82.0), tracking_rms_m(on, 1, 50.0, 82.0)
    assert e_on <= 0.5 * e_off, f"RMS {e_on:.3f} m with GP vs {e_off:.3f} m without"

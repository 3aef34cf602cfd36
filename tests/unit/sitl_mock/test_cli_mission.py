"""``sitl-mock --mission``: airframes, mission time and the truth log's disturbance columns.

References: the mission file read independently by ``mission.model.load_mission`` (its
airframes, its wrenches already in NED, its gusts), the contract that mission time t = 0
is sim time T (``--mission-start-s T``, or T = UNIX_S - epoch for ``--mission-start-utc``)
so every scheduled disturbance moves by exactly T, and Euler's equation for the torque
the truth log says was applied (p_{k+1} - p_k = tdist_k dt / Ixx: the row at t_k carries
the wrench held over [t_k, t_k + 20 ms)).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from mission.model import load_mission
from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
from sitl_mock.cli import CliError, parse_args
from sitl_mock.base.clock import TICK_US
from sitl_mock.io.truthlog import HEADER
from sitl_mock.world import World

MISSION = Path(__file__).parent / "data" / "two_airframes.yaml"
EPOCH = ["--utc-epoch", "1700000000"]
COLS = HEADER.split(",")


def mission():
    return load_mission(MISSION)


def by_sysid():
    return {v.sysid: v for v in mission().vehicles}


def test_each_vehicle_flies_its_mission_airframe():
    cfg = parse_args(["--mission", str(MISSION), *EPOCH])
    frames = cfg.world.vehicle_airframes()
    for i, af in enumerate(frames):
        want = by_sysid()[i + 1].airframe  # world vehicle i is sysid i + 1
        assert af.mass_kg == want.mass_kg
        assert af.inertia_diag_kg_m2 == want.inertia_kg_m2
        assert af.diagonal_m == want.diagonal_m
    assert frames[0] != frames[1]


@pytest.mark.parametrize("args,start_us", [
    ([], 0),
    (["--mission-start-s", "2.5"], 2_500_000),
    (["--mission-start-s", "-0.25"], -250_000),
    (["--mission-start-utc", "1700000003.02"], 3_020_000),
])
def test_disturbances_move_to_sim_time_by_the_mission_start(args, start_us):
    cfg = parse_args(["--mission", str(MISSION), *EPOCH, *args])
    assert cfg.mission_start_us == start_us
    t_s = start_us / 1e6
    m = mission()
    events = cfg.world.disturbances
    assert len(events) == len(m.disturbances.wrenches)
    for ev, w in zip(events, m.disturbances.wrenches):
        assert ev.start_s == pytest.approx(w.start_s + t_s, abs=1e-12)
        assert ev.end_s == (math.inf if w.duration_s is None
                            else pytest.approx(w.start_s + w.duration_s + t_s, abs=1e-12))
        assert ev.force_ned_n == w.force_ned_n and ev.torque_frd_nm == w.torque_frd_nm
        assert ev.vehicles == (tuple(s - 1 for s in w.sysids) if w.sysids else None)
    (gust,) = cfg.world.wind.gusts
    assert gust.start_s == pytest.approx(m.disturbances.wind.gusts[0].start_s + t_s, abs=1e-12)


def test_shifted_start_lands_on_the_tick_grid_exactly():
    """0.1 s + 0.2 s is 0.30000000000000004 in floats; the mock adds in microseconds, so the
    wrench starts exactly at the 15th tick and not one tick later."""
    cfg = parse_args(["--mission", str(MISSION), *EPOCH, "--mission-start-s", "0.2"])
    assert cfg.world.disturbances[0].start_s == 15 * TICK_US / 1e6


def test_utc_epoch_defaults_to_wall_clock_now():
    before = time.time_ns() // 1000
    cfg = parse_args(["--vehicles", "1"])
    after = time.time_ns() // 1000 + 1
    assert before <= cfg.world.utc_epoch_us <= after
    assert cfg.mission_start_us is None


@pytest.mark.parametrize("args,needle", [
    (["--mission-start-s", "1", "--mission-start-utc", "1700000001"], "not both"),
    (["--mission-start-s", "x"], "--mission-start-s 'x'"),
    (["--mission-start-s", "inf"], "--mission-start-s 'inf'"),
    (["--mission-start-utc", "-5"], "--mission-start-utc '-5'"),
    (["--utc-epoch", "later"], "--utc-epoch 'later'"),
])
def test_bad_time_options(args, needle):
    with pytest.raises(CliError) as err:
        parse_args(["--mission", str(MISSION), *args])
    assert needle in str(err.value)


@pytest.mark.parametrize("option", ["--mission-start-s", "--mission-start-utc"])
def test_mission_start_needs_a_mission(option):
    with pytest.raises(CliError, match=f"{option} needs --mission"):
        parse_args([option, "1700000001"])


def test_truth_log_records_the_shifted_wrench_the_physics_applied():
    """Rows of a disarmed fall: fdist/tdist are the mission's NED force and FRD torque exactly
    in [start + T, end + T), zero elsewhere; the roll rate integrates exactly the logged torque
    of the row before (1e-12: Heun is exact for a constant angular acceleration)."""
    t_start = 0.2
    cfg = parse_args(["--mission", str(MISSION), *EPOCH, "--mission-start-s", str(t_start),
                      "--noise", "off"])
    m = mission()
    w = World(cfg.world, [0.5, 0.5])
    off = [ControlCommand(ControlKind.OFF)] * 2
    rows = [w.truth_rows([False, False], [False, False])]
    for _ in range(100):
        w.tick(off, np.array([False, False]))
        rows.append(w.truth_rows([False, False], [False, False]))
    ixx = {s: v.airframe.inertia_kg_m2[0] for s, v in by_sysid().items()}
    both, east = m.disturbances.wrenches
    assert both.duration_s is not None

    def sim_us(mission_s: float) -> int:
        return round((mission_s + t_start) * 1e6)

    for k, tick in enumerate(rows):
        for row in tick:
            t_us, sysid = k * TICK_US, int(row[COLS.index("sysid")])
            assert row[COLS.index("t_s")] == t_us / 1e6
            force = np.zeros(3)
            torque = np.zeros(3)
            if sim_us(both.start_s) <= t_us < sim_us(both.start_s + both.duration_s):
                force += both.force_ned_n
                torque += both.torque_frd_nm
            if sysid == 2 and t_us >= sim_us(east.start_s):
                force += east.force_ned_n
            got_f = [row[COLS.index(c)] for c in ("fdist_x_n", "fdist_y_n", "fdist_z_n")]
            got_t = [row[COLS.index(c)] for c in ("tdist_x_nm", "tdist_y_nm", "tdist_z_nm")]
            assert got_f == pytest.approx(force, abs=1e-12), (t_us, sysid)
            assert got_t == pytest.approx(torque, abs=1e-12), (t_us, sysid)
            if k + 1 < len(rows):
                nxt = rows[k + 1][sysid - 1]
                dp = nxt[COLS.index("p_rad_s")] - row[COLS.index("p_rad_s")]
                assert dp == pytest.approx(got_t[0] * TICK_US / 1e6 / ixx[sysid], abs=1e-12)
    assert east.force_ned_n == (0.0, 1.0, 0.0)  # the file's [1, 0, 0] ENU is 1 N east

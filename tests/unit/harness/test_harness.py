"""The in-process harness on one vehicle: the mock's commander answers the agent, a hover
mission is flown end to end, and mission.report reads the run directory.

Reference: the mock's truth (its World state), never the agent's belief. Tolerances:
- hold within 0.5 m of the target: the hover job's own criterion with the paper's noise
  (mission.sitl.run_hover, position sigma 1 m; the EKF's error is RMS 0.1-0.2 m per axis);
- reproducible: one seed gives the same truth bit for bit (everything is seeded and no
  wall clock enters the loop).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from companion.agent import AttitudeTarget
from companion.link.offboard import MAV_RESULT_ACCEPTED, arm_command, set_mode_command
from companion.link.wire import MODE_OFFBOARD
from harness import HarnessError, mission_timing, run_mission
from harness.vehicle import EmulatedVehicle
from mission.model import load_mission
from mission.report import write_report
from sitl_mock.px4.autopilot import VehicleView
from sitl_mock.fcu.setpoint import ControlKind
from sitl_mock.world import DEFAULT_ORIGIN_LLA

HOVER_MISSION = """\
format_version: 1
name: hover_1
description: One UAV takes off to 5 m, moves 2 m north, holds, lands.
origin: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
airframes:
  paper_quad: {mass_kg: 1.3, diagonal_m: 0.45, inertia_kg_m2: [0.02, 0.02, 0.04], max_speed_m_s: 8.0, max_accel_m_s2: 4.0}
points:
  here: {enu_m: [0, 0, 5], yaw_deg: 0}
  there: {enu_m: [0, 2, 5], yaw_deg: 0}
schedule: {start_s: 1.0, hop_time_s: 4.0, hold_s: 6.0, end_s: 11.0}
vehicles:
  - {sysid: 1, airframe: paper_quad, start: here, route: [{point: there}]}
controller:
  k: 1
  X: 0.3
  a0: 1.0
  lambda: 0.1
  sigma: 2.0
  safety_distance_m: 1.5
  sensing_radius_m: 8.0
  max_neighbours: 1
  attitude_weight: 0.0075
  attitude_axis_weights: [1.0, 0.9, 0.8]
  position_scale_m: 6.0
  gain_K: 80.0
  gain_c: 100.0
  damping_linear_1_s: 2.5
  damping_angular_1_s: 15.0
  theta_floor: 0.05
  camera: {half_angle_deg: 45.0, range_m: 15.0, enabled: false}
  gp: {enabled: false, switch_on_s: null, window_n: 250, sample_hz: 10.0, kernel: se_iso,
       forgetting_factor: 1.0, confidence_delta: 0.95, refit_period_s: 5.0}
safety: {contact_distance_m: 0.5, ground_tolerance_m: 0.1}
"""


@pytest.fixture(scope="module")
def hover_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mission") / "hover_1.yaml"
    path.write_text(HOVER_MISSION)
    return path


@pytest.fixture(scope="module")
def hover_run(hover_file: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("run")
    return run_mission(hover_file, seed=3, out_dir=out), out


def test_commander_takes_offboard_and_arms_as_the_mock_does():
    """Setpoints stream > 1 s, then OFFBOARD and arm are accepted (PX4's recipe); ACKs reach the next tick."""
    veh = EmulatedVehicle(0, 0.5, DEFAULT_ORIGIN_LLA)
    view = VehicleView(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    idle = AttitudeTarget(np.array([1.0, 0.0, 0.0, 0.0]), 0.0, None)
    for k in range(60):  # 1.2 s of setpoints at 50 Hz
        t = 0.02 * k
        veh.update(t, view)
        veh.setpoint(idle, int(round(t * 1000)), t)
    veh.command(set_mode_command(MODE_OFFBOARD), 1.2)
    veh.command(arm_command(True), 1.2)
    assert veh.autopilot.mode == MODE_OFFBOARD and veh.autopilot.armed
    assert veh.update(1.2, view).kind is ControlKind.ATTITUDE
    assert veh._pending_acks == [(176, MAV_RESULT_ACCEPTED), (400, MAV_RESULT_ACCEPTED)]


def test_hover_mission_flies_lands_and_reports(hover_run, hover_file):  # type: ignore[no-untyped-def]
    res, out = hover_run
    mission = load_mission(hover_file)
    timing = mission_timing(mission)
    assert res.phases == {1: "done"} and res.exit_failed == {1: False}
    assert res.contacts == 0
    assert res.mission_start_sim_s == timing.mission_start_sim_s
    assert res.sim_time_s < timing.duration_s  # ended by the agent landing, not by the limit
    target = np.array(mission.vehicle(1).hops[0].target.pos_ned_m)
    hop = mission.vehicle(1).hops[0]
    hold = (res.t_s >= timing.mission_start_sim_s + hop.arrive_s + 1.0) & (
        res.t_s <= timing.mission_start_sim_s + hop.arrive_s + hop.hold_s)
    err = np.linalg.norm(res.pos_ned_m[hold, 0] - target, axis=1)
    assert hold.sum() > 200 and err.max() < 0.5
    assert res.pos_ned_m[-1, 0, 2] == pytest.approx(0.0, abs=0.05)  # on the ground at the end
    rep = write_report(out, hover_file, figures=False)
    assert rep["clock"] == "harness" and rep["seed"] == 3 and rep["noise"] == "on"
    assert rep["hops_on_time"] == rep["hops_total"] == 1
    assert rep["mission_start_sim_s"] == pytest.approx(timing.mission_start_sim_s, abs=1e-6)
    assert rep["sim_time_s"] == pytest.approx(res.sim_time_s, abs=0.01)
    assert math.isfinite(rep["rms_pos_err_m"]["undisturbed"])


def test_same_seed_same_truth(hover_run, hover_file):  # type: ignore[no-untyped-def]
    res, _ = hover_run
    again = run_mission(hover_file, seed=3, duration_s=20.0)
    k = again.t_s.size
    np.testing.assert_array_equal(again.pos_ned_m, res.pos_ned_m[:k])


def test_unknown_start_mode_is_refused(hover_file):  # type: ignore[no-untyped-def]
    with pytest.raises(HarnessError):
        run_mission(hover_file, seed=1, start="whenever")


def test_a_mission_without_its_file_is_refused():
    """The world is built from sitl-mock's command line, which reads the mission file."""
    from mission.model import parse_mission

    with pytest.raises(HarnessError, match="cannot build the world"):
        run_mission(parse_mission(HOVER_MISSION), seed=1)

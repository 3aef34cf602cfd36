"""mission.report_runs.ablation_effects: the cut of each feature, from reports as mission fly writes them.

Reference: the closed form cut = 1 - with/without on numbers written here, and which runs
each effect compares (the labels of mission.fly_cli.ABLATIONS)."""

from __future__ import annotations

import pytest

from mission.fly_cli import ABLATIONS
from mission.report_runs import ablation_effects


def _rep(pos: float, att: float, occ: dict[str, float]) -> dict:
    return {"rms_pos_err_m_compare": pos, "rms_att_err_deg_compare": att, "rms_compare_window_s": [80.0, 168.0],
            "camera_occupancy_max_cycle_s": occ, "median_pos_err_m_compare": pos / 2,
            "rms_pos_err_m_compare_by_hop": {"cruise": pos / 4, "takeoff": pos, "landing": 2 * pos},
            "rms_att_err_deg_compare_by_hop": {"cruise": att / 3, "takeoff": att, "landing": att}}


def test_cuts_compare_the_right_runs():
    runs = {"gp_off": _rep(0.8, 10.0, {"1": 3.0}), "gp_on": _rep(0.2, 6.0, {"1": 2.0}),
            "gp_mission": _rep(0.4, 8.0, {"1": 1.0, "2": 1.5}), "camera_off": _rep(0.4, 8.0, {"1": 20.0, "2": 9.0})}
    assert {name for name, _, _ in ABLATIONS} == set(runs)
    e = ablation_effects(runs)
    assert e["gp_position"]["cut"] == pytest.approx(1 - 0.2 / 0.8)
    assert e["gp_attitude"]["cut"] == pytest.approx(1 - 6.0 / 10.0)
    assert e["gp_position_median"]["cut"] == pytest.approx(1 - 0.1 / 0.4)
    assert e["gp_mission_position"]["cut"] == pytest.approx(1 - 0.4 / 0.8)
    assert (e["gp_position_cruise"]["without"], e["gp_position_cruise"]["with"]) == (0.2, 0.05)   # the cruise split
    assert e["gp_attitude_cruise"]["cut"] == pytest.approx(1 - 2.0 / (10.0 / 3))
    assert e["camera_term"]["without"] == 20.0 and e["camera_term"]["with"] == 1.5
    assert e["camera_term"]["cut"] == pytest.approx(1 - 1.5 / 20.0)
    assert "80-168 s" in e["gp_position"]["what"]


def test_missing_run_gives_no_cut():
    e = ablation_effects({"gp_off": _rep(0.8, 10.0, {})})
    assert e["gp_position"]["cut"] is None and e["gp_position"]["without"] == 0.8
    assert e["camera_term"]["cut"] is None
    assert e["gp_position_cruise"]["cut"] is None and e["gp_position_cruise"]["without"] == 0.2

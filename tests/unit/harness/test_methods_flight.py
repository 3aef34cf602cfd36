"""Each baseline flies through the harness seam: two UAVs swap head-on, noise off.

Reference: the mock's truth (harness.metrics on the run's truth), not the agents' belief.
What must hold and why:
- ``tracking`` (no avoidance) meets its neighbour: separation below the 0.5 m contact
  distance (the two straight paths pass the midpoint at the same time 0.2 m apart, the
  sideways offset below; the EKF and the plant keep it within a few cm of that). With the
  contact physical (harness.run's ``damage``, as sitl_mock.io.runner.Sim) both are damaged at
  that contact and fall: neither arrives, both lie on the ground (z within 0.1 m of 0, the
  mission's ground tolerance) at the window's end. With ``damage=False`` the contact is only
  counted: both fly on and arrive;
- ``cbf`` and ``orca`` keep the pair at least 1.4 m apart (their 1.5 m safety distance, less
  0.1 m for the vehicle's lag behind the commanded acceleration and the bus's 2-tick-old
  neighbour states) with no contact;
- every method recorded its control steps (compute time > 0).
Each is a whole flight with its take-off (24 s of sim time), 4-6 s of CPU.
The swap is offset 0.2 m sideways so that neither method sits on the exact symmetric saddle.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.compare import fly
from harness.methods import agent_factory
from harness.run import mission_timing, run_mission
from harness.scenarios import swap_circle, write_mission
from mission.model import load_mission


def _swap2():  # type: ignore[no-untyped-def]
    sc = swap_circle(2, radius_m=5.0, alt_m=2.0, hop_s=6.0, hold_s=4.0)
    sc.doc["points"]["g1"]["enu_m"][1] += 0.2
    sc.doc["points"]["s2"]["enu_m"][1] += 0.2
    return sc


@pytest.mark.parametrize("method,min_sep_floor_m", [("cbf", 1.4), ("orca", 1.4)])
def test_avoiding_baselines_keep_apart(method: str, min_sep_floor_m: float, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = fly(_swap2(), method, False, 1, tmp_path)
    m = out.metrics
    assert m.contacts == 0
    assert m.min_sep_m >= min_sep_floor_m
    assert m.compute_us > 0


def test_tracking_floor_collides_and_both_fall(tmp_path) -> None:  # type: ignore[no-untyped-def]
    sc = _swap2()
    factory = agent_factory("tracking")
    mission = load_mission(write_mission(sc, False, tmp_path))
    res = run_mission(mission, 1, gp_mode="off", noise=False, agent_factory=factory,
                      duration_s=mission_timing(mission).mission_start_sim_s + sc.window_s)
    assert len(res.contact_events) == 1 and res.contacts == 1
    ev = res.contact_events[0]
    assert ev.distance_m < 0.5
    assert res.damaged == (1, 2)
    assert res.t_s[-1] - ev.t_s > 1.0  # time to fall: from 2 m 0.64 s
    assert np.all(np.abs(res.pos_ned_m[-1, :, 2]) < 0.1)  # both on the ground


def test_tracking_floor_without_damage_flies_through(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = fly(_swap2(), "tracking", False, 1, tmp_path, damage=False)
    assert out.metrics.min_sep_m < 0.5 and out.world_contacts == 1 and out.damaged == 0
    assert out.metrics.arrived == 2


@pytest.mark.parametrize("range_m,hears", [(20.0, True), (5.0, False)])
def test_bus_range_limits_who_hears(range_m, hears: bool, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Two UAVs parked 10 m apart, the first 4 s of sim time (the agents report on the bus from
    their first estimate, before take-off): with a 20 m range each agent's table holds the
    other; with 5 m (less than the 10 m between them) neither ever heard the other."""
    sc = swap_circle(2, radius_m=5.0, alt_m=2.0, hop_s=6.0, hold_s=4.0)
    mission = load_mission(write_mission(sc, False, tmp_path))
    factory = agent_factory("ours")
    res = run_mission(mission, 1, gp_mode="off", noise=False, agent_factory=factory,
                      duration_s=4.0, bus_range_m=range_m)
    assert np.linalg.norm(res.pos_ned_m[-1, 0] - res.pos_ned_m[-1, 1]) == pytest.approx(10.0, abs=0.1)
    for a in factory.created:
        assert a.table.known == (() if not hears else (3 - a.sysid,))

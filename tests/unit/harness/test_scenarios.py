"""The comparison's scenarios are the missions they claim to be.

References: the geometry each scenario states (closed form: antipodal targets on the circle,
two streams through one point, a derangement of the starts), the paper's mission file for
the hop and the whole mission, and mission.validate for the paper's condition G_i > X at every target
configuration. Positions are written to the file in mm (3 decimals): tolerance 1e-3 m.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from harness.compare import hop_windows
from harness.scenarios import (PAPER_MISSION, ScenarioError, all_scenarios, crossing, default_scenarios, pair_swap,
                               paper_hop, paper_mission, swap_circle, write_mission)
from mission.model import load_mission
from mission.validate import validate


def _loaded(sc, tmp_path, dist=False):  # type: ignore[no-untyped-def]
    m = load_mission(write_mission(sc, dist, tmp_path))
    starts = np.array([v.start_ned for v in m.vehicles])
    goals = np.array([v.hops[-1].target.pos_ned_m for v in m.vehicles])
    return m, starts, goals


@pytest.mark.parametrize("name", list(default_scenarios().keys()))
def test_every_scenario_is_a_valid_one_hop_mission(name: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    sc = default_scenarios(3)[name]
    for dist in (False, True):
        m, _, _ = _loaded(sc, tmp_path, dist)
        assert validate(m).ok
        assert all(len(v.hops) == 1 and v.hops[0].depart_s == 0.0 for v in m.vehicles)
        assert m.end_s == pytest.approx(sc.window_s)
        gusts = m.disturbances.wind.gusts if m.disturbances.wind is not None else ()
        assert (len(gusts) > 0) == dist


def test_paper_hop_is_hop_zero_of_the_paper(tmp_path) -> None:  # type: ignore[no-untyped-def]
    full = load_mission(PAPER_MISSION)
    hop, _, _ = _loaded(paper_hop(), tmp_path)
    for a, b in zip(full.vehicles, hop.vehicles):
        np.testing.assert_allclose(a.hops[0].target.pos_ned_m, b.hops[0].target.pos_ned_m, atol=1e-3)
        assert a.hops[0].arrive_s == b.hops[0].arrive_s == 8.0


def test_swap_targets_are_antipodal_and_offsets_small(tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, s, g = _loaded(swap_circle(7, offset_m=0.5), tmp_path)
    np.testing.assert_allclose(g[:, :2], -s[:, :2], atol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(s[:, :2], axis=1), 10.0, atol=2e-3)
    assert np.ptp(s[:, 2]) == pytest.approx(1.0, abs=1e-3) and np.allclose(g[:, 2], s[:, 2])


def test_crossing_streams_pass_one_point(tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, s, g = _loaded(crossing(6), tmp_path)
    for a, b in zip(s, g):  # the segment from start to goal passes the origin (horizontally)
        d = b[:2] - a[:2]
        t = -a[:2] @ d / (d @ d)
        assert 0 < t < 1 and np.linalg.norm(a[:2] + t * d) < 1e-3
    with pytest.raises(ScenarioError):
        crossing(5)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_swap_is_a_derangement_inside_sensing_radius(seed: int, tmp_path) -> None:  # type: ignore[no-untyped-def]
    sc = default_scenarios(seed)["random6"]
    _, s, g = _loaded(sc, tmp_path)
    d = np.linalg.norm(s[:, None] - s[None], axis=2)
    assert d[np.triu_indices(len(s), 1)].min() >= 6.0 - 1e-3
    match = np.argmin(np.linalg.norm(g[:, None] - s[None], axis=2), axis=1)
    assert sorted(match) == list(range(len(s))) and np.all(match != np.arange(len(s)))
    assert (d[np.triu_indices(len(s), 1)] < 8.0).any()  # some targets within d_c of each other


@pytest.mark.parametrize("n", [7, 20, 100])
def test_pair_swap_holds_density_and_swaps_among_neighbours(n: int, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """pairs{N}: a valid mission (mission.validate: G_i > X at the targets); the layer's area
    per UAV is 80 m^2 for every N (side^2 / N, the points inside the side); every target is
    another UAV's start and none its own (a derangement); the starts at least 6 m apart. Which
    derangement: the least total distance, so its total is at most that of any other one,
    here the cyclic shift of the same points (a closed-form alternative)."""
    sc = pair_swap(n, seed=2)
    m, starts, goals = _loaded(sc, tmp_path)
    assert validate(m).ok
    side = np.sqrt(n * 80.0)
    assert np.all(np.abs(starts[:, :2]) <= side / 2 + 1e-3)
    d = np.linalg.norm(goals[:, None] - starts[None], axis=2)
    match = d < 1e-3
    assert np.all(match.sum(axis=1) == 1) and not np.any(np.diag(match))
    assert sorted(np.argmax(match, axis=1)) == list(range(n))
    gap = np.linalg.norm(starts[:, None] - starts[None], axis=2) + np.eye(n) * 1e9
    assert gap.min() >= 6.0 - 1e-3
    total = np.linalg.norm(goals - starts, axis=1).sum()
    assert total <= np.linalg.norm(np.roll(starts, 1, axis=0) - starts, axis=1).sum() + 1e-6


def test_paper_mission_is_the_paper_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """paper_mission against missions/aerial_filming.yaml itself (the reference): the same
    vehicles, hops (21 per UAV, 8 s, no hold), targets, schedule end (168 s, the window) and,
    with disturbances on, the same gust and wrench at their own times (50 s); the controller
    section is the file's but for the GP (off: the method switches it) with the camera on.
    The document is copied, not recomputed: positions and times compare exactly."""
    full = load_mission(PAPER_MISSION)
    sc = paper_mission()
    assert sc.window_s == full.end_s == 168.0 and sc.n == 7
    for dist in (False, True):
        m = load_mission(write_mission(sc, dist, tmp_path))
        assert validate(m).ok
        assert m.end_s == full.end_s
        for a, b in zip(full.vehicles, m.vehicles):
            assert a.sysid == b.sysid and len(b.hops) == 21
            assert [(h.depart_s, h.arrive_s, h.hold_s, h.target.pos_ned_m) for h in a.hops] == \
                [(h.depart_s, h.arrive_s, h.hold_s, h.target.pos_ned_m) for h in b.hops]
        if dist:
            assert m.disturbances == full.disturbances
            assert [g.start_s for g in m.disturbances.wind.gusts] == [50.0]
        else:
            assert m.disturbances.wind is None or not m.disturbances.wind.gusts
            assert not m.disturbances.wrenches
        assert m.controller.camera == full.controller.camera and m.controller.camera.enabled
        assert not m.controller.gp.enabled and full.controller.gp.enabled
        assert replace(m.controller, gp=full.controller.gp) == full.controller


def test_paper_mission_selectable_but_not_default() -> None:
    """Its 168 s window is about the default scenarios' windows together (module docstring)."""
    assert "paper_mission" not in default_scenarios()
    assert set(all_scenarios()) == set(default_scenarios()) | {"paper_mission"}
    assert sum(s.window_s for s in default_scenarios().values()) == pytest.approx(138.0)


def test_paper_mission_hop_windows_follow_its_schedule(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """harness.compare.hop_windows against the file's schedule (hop m departs at 8 m s, no hold):
    21 windows per UAV, each from its departure to the next one, the last to 168 s; each hop
    starts where the previous one ended (the route), the first at the UAV's start."""
    m = load_mission(write_mission(paper_mission(), True, tmp_path))
    for v in m.vehicles:
        w = hop_windows(v.hops)
        assert [(h.depart_s, h.end_s) for h in w] == [(8.0 * k, 8.0 * (k + 1)) for k in range(21)]
        assert w[0].origin_m == tuple(v.start_ned)
        assert all(p.target_m == q.origin_m for p, q in zip(w, w[1:]))

"""bench/bench_methods.py: --render's merge (a run flown again replaces the earlier one), --controller,
the rows of a multi-hop mission.

Reference: the definitions (the key is scenario, method, disturbance, seed, later files win;
the value of KEY=VALUE is YAML); exact, no tolerance (dictionaries compared as they are).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[3] / "bench" / "bench_methods.py"


def _bench():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("bench_methods", BENCH)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def _run(scenario: str, method: str, seed: int, tag: str) -> dict:
    return {"scenario": scenario, "method": method, "noise_gusts": True, "seed": seed, "tag": tag}


def test_later_file_replaces_the_same_run_and_keeps_the_others() -> None:
    b = _bench()
    old = [_run("paper_hop", "orca", 1, "old"), _run("paper_hop", "ours", 1, "old"), _run("swap7_plane", "orca", 1, "old")]
    new = [_run("paper_hop", "orca", 1, "new"), _run("paper_hop", "orca", 2, "new")]
    got = {b.run_key(r): r["tag"] for r in b.merge_runs([old, new])}
    assert got == {("paper_hop", "orca", True, 1): "new", ("paper_hop", "ours", True, 1): "old",
                   ("swap7_plane", "orca", True, 1): "old", ("paper_hop", "orca", True, 2): "new"}


def test_controller_overrides_are_typed_and_checked() -> None:
    """--controller KEY=VALUE: VALUE read as YAML (a number stays a number, as the mission file's
    would); a pair without '=' is refused."""
    b = _bench()
    assert b.controller_overrides(["X=0.5", "max_neighbours=4", "camera={enabled: false}"]) == {
        "X": 0.5, "max_neighbours": 4, "camera": {"enabled": False}}
    with pytest.raises(SystemExit):
        b.controller_overrides(["X0.5"])


def test_mission_rows_sum_hops_and_show_not_applicable_as_a_dash() -> None:
    """A multi-hop run (harness.metrics.mission_metrics: deadlocks and orbits None) aggregates to
    the hops summed over seeds and a dash where a count does not apply; a one-hop run keeps its
    counts. Hand-built runs, exact."""
    b = _bench()
    base = {"success": False, "contacts": 0, "min_sep_m": 2.5, "time_below_s": 0.0, "time_to_goal_s": 6.5,
            "arrived": 0, "n": 7, "path_ratio": None, "effort_m2_s3": 1.0, "compute_us": 1.0, "solver_failures": 0}
    mission = [{"scenario": "paper_mission", "method": "ours", "noise_gusts": True, "seed": s,
                "metrics": {**base, "deadlocks": None, "orbiting": None, "hops_reached": h, "hops_total": 147}}
               for s, h in ((1, 134), (2, 140))]
    hop = [{"scenario": "paper_hop", "method": "ours", "noise_gusts": True, "seed": 1,
            "metrics": {**base, "deadlocks": 1, "orbiting": 0}}]
    rows = {r["scenario"]: r for r in b.aggregate(mission + hop)}
    assert (rows["paper_mission"]["hops_reached"], rows["paper_mission"]["hops_total"]) == (274, 294)
    assert rows["paper_mission"]["deadlocks"] is None and rows["paper_hop"]["deadlocks"] == 1
    assert rows["paper_hop"]["hops_total"] is None
    lines = b.markdown([rows["paper_mission"], rows["paper_hop"]]).splitlines()
    assert "| 6.5 (274/294 hops) | — | — |" in lines[2]
    assert "| 6.5 (0/7 UAVs) | 1 | 0 |" in lines[3]

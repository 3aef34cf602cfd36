"""bench/bench_methods.py: --render's merge (a run flown again replaces the earlier one), --controller.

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

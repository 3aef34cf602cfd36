"""Each baseline flies through the harness seam: two UAVs swap head-on, noise off.

Reference: the mock's truth (harness.metrics on the run's truth), not the agents' belief.
What must hold and why:
- ``tracking`` (no avoidance) meets its neighbour: separation below the 0.5 m contact
  distance (the two straight paths pass the midpoint at the same time 0.2 m apart, the
  sideways offset below; the EKF and the plant keep it within a few cm of that);
- ``cbf`` and ``orca`` keep the pair at least 1.4 m apart (their 1.5 m safety distance, less
  0.1 m for the vehicle's lag behind the commanded acceleration and the bus's 2-tick-old
  neighbour states) with no contact;
- every method recorded its control steps (compute time > 0).
Each is a whole flight with its take-off (24 s of sim time), 4-6 s of CPU.
The swap is offset 0.2 m sideways so that neither method sits on the exact symmetric saddle.
"""

from __future__ import annotations

import pytest

from harness.compare import fly
from harness.scenarios import swap_circle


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


def test_tracking_floor_collides(tmp_path) -> None:  # type: ignore[no-untyped-def]
    m = fly(_swap2(), "tracking", False, 1, tmp_path).metrics
    assert m.min_sep_m < 0.5
    assert m.arrived == 2

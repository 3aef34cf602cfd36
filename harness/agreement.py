"""How closely two runs of one mission agree: truth trajectories and report numbers.

``truth_agreement(run_a, run_b)`` compares the two truth logs on their common sim-time grid
(both start at sim 0 with the vehicles parked, and fly_sitl and the harness put mission
t = 0 on the same sim second), per vehicle: the largest and the RMS distance between the
two positions, over the whole run and over the mission (t = 0 to the schedule's end).
``report_agreement(rep_a, rep_b)`` lists the report numbers that say whether a method
works (separation, contacts, hops on time, tracking error) side by side.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mission.runlogs import read_truth


@dataclass(frozen=True)
class TruthAgreement:
    """Position differences between two runs [m], per sysid."""

    t_from_s: float
    t_to_s: float
    max_m: dict[int, float]
    rms_m: dict[int, float]
    mission_max_m: dict[int, float]
    mission_rms_m: dict[int, float]

    @property
    def worst_max_m(self) -> float:
        return max(self.max_m.values())

    @property
    def worst_mission_max_m(self) -> float:
        return max(self.mission_max_m.values())


def truth_agreement(run_a: str | Path, run_b: str | Path, mission_start_sim_s: float, mission_end_s: float,
                    t_to_s: float | None = None) -> TruthAgreement:
    """Compare truth.csv of two run directories (module docstring) up to ``t_to_s`` (default: the shorter run)."""
    a, b = read_truth(Path(run_a) / "truth.csv"), read_truth(Path(run_b) / "truth.csv")
    ta, tb = np.round(a.t_s * 1000).astype(np.int64), np.round(b.t_s * 1000).astype(np.int64)
    common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    t = common / 1000.0
    keep = t <= (t_to_s if t_to_s is not None else min(a.t_s[-1], b.t_s[-1])) + 1e-9
    t, ia, ib = t[keep], ia[keep], ib[keep]
    mission = (t >= mission_start_sim_s) & (t <= mission_start_sim_s + mission_end_s)
    out: dict[str, dict[int, float]] = {"max": {}, "rms": {}, "mmax": {}, "mrms": {}}
    for s in a.sysids:
        d = np.linalg.norm(a.pos_ned_m[ia, a.column(s)] - b.pos_ned_m[ib, b.column(s)], axis=1)
        out["max"][s], out["rms"][s] = float(d.max()), float(np.sqrt(np.mean(d**2)))
        dm = d[mission]
        out["mmax"][s] = float(dm.max()) if dm.size else float("nan")
        out["mrms"][s] = float(np.sqrt(np.mean(dm**2))) if dm.size else float("nan")
    return TruthAgreement(float(t[0]), float(t[-1]), out["max"], out["rms"], out["mmax"], out["mrms"])


REPORT_KEYS = ("min_separation_m", "contacts", "safety_violations_s", "hops_on_time", "hops_total",
               "start_skew_truth_s")
"""Top-level report numbers compared; tracking RMS per phase is added from ``rms_pos_err_m``."""


def report_agreement(rep_a: dict[str, Any], rep_b: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """{name: (a, b)} of the numbers in REPORT_KEYS and the undisturbed RMS position error."""
    out = {k: (rep_a.get(k), rep_b.get(k)) for k in REPORT_KEYS}
    out["rms_pos_err_m.undisturbed"] = (rep_a["rms_pos_err_m"]["undisturbed"], rep_b["rms_pos_err_m"]["undisturbed"])
    return out

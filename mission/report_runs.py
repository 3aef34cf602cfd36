"""Figures across several runs of one mission: the min / median / max of every number over
seeds (:func:`summarize`, summary.json) and what each ablation changes
(:func:`ablation_effects`), from the reports :mod:`mission.report` writes per run."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from mission.report import json_safe


_NOT_SUMMARIZED = frozenset({"versions", "definitions", "seed", "mission", "figures", "mission_start_sim_s_per_uav",
                             "hop0_start_sim_s", "hop0_departure_truth_sim_s"})
"""Keys whose numbers are labels or instants of one run, not figures to compare across seeds."""


def _numbers(x: Any, prefix: str = "") -> dict[str, float]:
    """Flatten the numeric leaves of nested dicts (lists and booleans are not summarized)."""
    out: dict[str, float] = {}
    if isinstance(x, dict):
        for k, v in x.items():
            if k in _NOT_SUMMARIZED:
                continue
            out.update(_numbers(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x):
        out[prefix] = float(x)
    return out


def ablation_effects(runs: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """What each ablation changes, from the reports of ``mission fly --ablations`` (labels of
    ``mission.fly_cli.ABLATIONS``): GP on against GP off over the same window (position and
    attitude RMS), GP at the mission's switch-on against off, camera term off against on.
    ``cut`` = 1 - with/without (positive: the feature lowers the number)."""
    def eff(what: str, key: str, off: str, on: str, get: Any = None) -> dict[str, Any]:
        a, b = runs.get(off), runs.get(on)
        pick = get or (lambda r: r.get(key))
        x = None if a is None else pick(a)
        y = None if b is None else pick(b)
        cut = None if x in (None, 0) or y is None else 1.0 - y / x
        return {"what": what, "without": x, "with": y, "cut": cut, "runs": [off, on]}

    def occ(r: dict[str, Any]) -> float | None:
        m = r.get("camera_occupancy_max_cycle_s") or {}
        vals = [v for v in m.values() if v is not None]
        return max(vals) if vals else None

    window = next((r.get("rms_compare_window_s") for r in runs.values() if r.get("rms_compare_window_s")), None)
    span = f"mission time {window[0]:g}-{window[1]:g} s" if window else "the compare window"
    return {
        "gp_position": eff(f"RMS position error [m] over {span}, GP on vs off", "rms_pos_err_m_compare",
                           "gp_off", "gp_on"),
        "gp_attitude": eff(f"RMS attitude error [deg] over {span}, GP on vs off", "rms_att_err_deg_compare",
                           "gp_off", "gp_on"),
        "gp_position_median": eff(f"median position error [m] over {span}, GP on vs off", "median_pos_err_m_compare",
                                  "gp_off", "gp_on"),
        "gp_position_cruise": eff(f"RMS position error [m] on cruise hops (neither take-off nor landing) over {span}, "
                                  "GP on vs off", "", "gp_off", "gp_on",
                                  lambda r: (r.get("rms_pos_err_m_compare_by_hop") or {}).get("cruise")),
        "gp_attitude_cruise": eff(f"RMS attitude error [deg] on cruise hops over {span}, GP on vs off", "",
                                  "gp_off", "gp_on",
                                  lambda r: (r.get("rms_att_err_deg_compare_by_hop") or {}).get("cruise")),
        "gp_mission_position": eff(f"RMS position error [m] over {span}, GP from the mission's switch-on vs off",
                                   "rms_pos_err_m_compare", "gp_off", "gp_mission"),
        "gp_mission_attitude": eff(f"RMS attitude error [deg] over {span}, GP from the mission's switch-on vs off",
                                   "rms_att_err_deg_compare", "gp_off", "gp_mission"),
        "camera_term": eff("largest camera occupancy of a UAV in one cycle [s], camera term on vs off", "",
                           "camera_off", "gp_mission", occ),
    }


def summarize(reports: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """min, median, max (and how many runs have it) of every number over several runs' reports."""
    flat = [_numbers(json_safe(r)) for r in reports]
    keys = sorted({k for f in flat for k in f})
    metrics = {}
    for k in keys:
        vals = np.array([f[k] for f in flat if k in f])
        metrics[k] = {"min": float(vals.min()), "median": float(np.median(vals)), "max": float(vals.max()),
                      "n": int(vals.size)}
    return {"schema": "swarmnav.summary/1", "n_runs": len(reports), "seeds": [r.get("seed") for r in reports],
            "metrics": metrics}

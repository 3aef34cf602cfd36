"""One method flown on one scenario by the harness, measured (harness.metrics).

``fly(scenario, method, noise_gusts, seed, workdir) -> RunOutcome``: writes the scenario's
mission file (harness.scenarios), flies it with ``harness.run.run_mission`` and the method's
agents (harness.methods), sensor noise and the paper's disturbances both on or both off,
and measures the window from mission t = 0 to the end of the hold (no landing is flown:
the run stops at the window's end). A contact damages both UAVs as in the mock (they fall;
harness.run), so a UAV that collided does not arrive. Ours flies with the GP off, ``ours_gp`` with GP
compensation from the start. A mission of several hops per UAV (``paper_mission``) is measured
by ``harness.metrics.mission_metrics`` (per-hop arrival), one hop by ``run_metrics``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from harness.methods import agent_factory
from harness.metrics import HopWindow, MetricParams, RunMetrics, mission_metrics, run_metrics
from harness.run import HarnessError, mission_timing, run_mission
from harness.scenarios import Scenario, write_mission
from mission.model import load_mission


@dataclass(frozen=True)
class RunOutcome:
    """A flown (scenario, method, disturbance, seed) and its metrics."""

    scenario: str
    method: str
    noise_gusts: bool
    seed: int
    metrics: RunMetrics
    wall_s: float
    sim_s: float
    world_contacts: int
    """Contacts the mock's truth collision detection counted over the whole run (take-off included)."""
    damaged: int = 0
    """UAVs a contact damaged (motors stopped, fell: harness.run's ``damage``)."""
    cpu_s: float = math.nan
    """CPU time of the run (this process, harness.run's ``cpu_time_s``) [s]."""
    in_sensing_mean: float = math.nan
    """Others within the sensing radius of a UAV, mean over UAVs and the window's samples."""

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["metrics"] = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                        for k, v in asdict(self.metrics).items()}
        return d


def fly(scenario: Scenario, method: str, noise_gusts: bool, seed: int, workdir: str | Path,
        params: MetricParams | None = None, damage: bool = True, bus_range_m: float | None = None) -> RunOutcome:
    """Fly and measure one run (module docstring); ``damage`` and ``bus_range_m`` as in ``run_mission``."""
    path = write_mission(scenario, noise_gusts, workdir)
    mission = load_mission(path)
    timing = mission_timing(mission)
    factory = agent_factory(method)
    t0 = time.perf_counter()
    res = run_mission(mission, seed, gp_mode="on" if method == "ours_gp" else "off",
                      duration_s=timing.mission_start_sim_s + scenario.window_s, noise=noise_gusts,
                      agent_factory=factory, damage=damage, bus_range_m=bus_range_m)
    wall = time.perf_counter() - t0
    if res.mission_start_sim_s is None:
        raise HarnessError(f"{scenario.name}/{method}: no agent reached mission start")
    t_start = res.mission_start_sim_s
    win = (res.t_s >= t_start - 1e-9) & (res.t_s <= t_start + scenario.window_s + 1e-9)
    by_sysid = {v.sysid: v for v in mission.vehicles}
    sysids = res.sysids
    starts = np.array([by_sysid[s].start_ned for s in sysids], float)
    goals = np.array([by_sysid[s].hops[-1].target.pos_ned_m for s in sysids], float)
    depart = min(by_sysid[s].hops[0].depart_s for s in sysids)
    arrive = max(by_sysid[s].hops[-1].arrive_s for s in sysids)
    agents = {a.sysid: a for a in factory.created}
    records = [getattr(agents[s], "records", []) for s in sysids]
    p = params or MetricParams(contact_m=mission.contact_distance_m, safety_m=mission.controller.safety_distance_m)
    if any(len(v.hops) > 1 for v in mission.vehicles):
        m = mission_metrics(res.t_s[win] - t_start, res.pos_ned_m[win], [hop_windows(by_sysid[s].hops) for s in sysids],
                            records, p)
    else:
        m = run_metrics(res.t_s[win] - t_start, res.pos_ned_m[win], starts, goals, depart, arrive, records, p)
    return RunOutcome(scenario.name, method, noise_gusts, seed, m, wall, res.sim_time_s, res.contacts, len(res.damaged),
                      res.cpu_time_s, in_sensing_mean(res.pos_ned_m[win], mission.controller.sensing_radius_m))


def hop_windows(hops) -> list[HopWindow]:  # type: ignore[no-untyped-def]
    """A vehicle's hops (mission.model.Hop) as the windows they count as reached in: to the next
    hop's departure, the last one to its arrival plus hold (mission.report_flight.hop_metrics)."""
    out = []
    for k, h in enumerate(hops):
        end = hops[k + 1].depart_s if k + 1 < len(hops) else h.arrive_s + h.hold_s
        out.append(HopWindow(h.depart_s, end, tuple(h.origin.pos_ned_m), tuple(h.target.pos_ned_m)))
    return out


def in_sensing_mean(pos_m: np.ndarray, radius_m: float) -> float:
    """Mean over samples and UAVs of how many others are within ``radius_m`` ((T, N, 3) positions)."""
    if pos_m.shape[1] < 2 or len(pos_m) == 0:
        return 0.0
    total = 0
    for p in pos_m:
        d2 = np.sum((p[:, None, :] - p[None, :, :]) ** 2, axis=2)
        total += int(np.count_nonzero(d2 <= radius_m**2)) - len(p)
    return total / (len(pos_m) * pos_m.shape[1])



__all__ = ["RunOutcome", "fly", "hop_windows", "in_sensing_mean"]

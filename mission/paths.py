"""Where straight-line hops bring vehicles closer than the safety distance (informational).

Each vehicle's nominal path is its hops flown as straight lines at constant speed
(holding in between). Two vehicles whose nominal paths come closer than the safety
distance r_i + r_j need the controller to resolve the encounter in flight; the
paper's mission has one such encounter by construction (PAPER_NOTES 7: the UAV landing
at q7 and the one taking off to q1 fly head-on along one line and meet at (130, -32, 6)
4.8 s into the hop). When both hops share start time and duration, any common
time profile along the lines gives the same meeting point, so the location does not
depend on the reference's shape; the time does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mission.model import Mission, Vehicle


@dataclass(frozen=True)
class ClosePass:
    """Closest approach of two nominal paths inside one interval below the safety distance."""

    sysid_a: int
    sysid_b: int
    t_s: float
    distance_m: float
    midpoint_ned_m: tuple[float, float, float]


def nominal_positions_ned(vehicle: Vehicle, t_s: np.ndarray) -> np.ndarray:
    """(len(t), 3) positions on the straight-line, constant-speed path at times ``t_s``."""
    out = np.tile(np.array(vehicle.start.pos_ned_m), (len(t_s), 1))
    for hop in vehicle.hops:
        a, b = np.array(hop.origin.pos_ned_m), np.array(hop.target.pos_ned_m)
        frac = np.clip((t_s - hop.depart_s) / hop.duration_s, 0.0, 1.0)
        moving = t_s >= hop.depart_s
        out[moving] = a + (b - a) * frac[moving, None]
    return out


def close_passes(mission: Mission, dt_s: float = 0.02) -> list[ClosePass]:
    """Every interval in which two nominal paths are closer than the safety distance, by its minimum."""
    t = np.arange(0.0, mission.end_s + dt_s / 2, dt_s)
    pos = [nominal_positions_ned(v, t) for v in mission.vehicles]
    limit = mission.controller.safety_distance_m
    found: list[ClosePass] = []
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            d = np.linalg.norm(pos[i] - pos[j], axis=1)
            below = d < limit
            if not below.any():
                continue
            edges = np.flatnonzero(np.diff(np.concatenate(([0], below.astype(np.int8), [0]))))
            for start, stop in zip(edges[::2], edges[1::2]):
                k = start + int(np.argmin(d[start:stop]))
                mid = 0.5 * (pos[i][k] + pos[j][k])
                found.append(ClosePass(mission.vehicles[i].sysid, mission.vehicles[j].sysid, float(t[k]),
                                       float(d[k]), (float(mid[0]), float(mid[1]), float(mid[2]))))
    return sorted(found, key=lambda p: p.t_s)

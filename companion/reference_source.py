"""Reference sources: where the law's target is at a given time (pure).

``Leg``: one rest-to-rest minimum-jerk move between two poses on vehicle time (take-off
to the start pose, the final descent). ``ScheduleReference``: the route downloaded from
the vehicle (mission.items.Schedule), on mission time: before hop 0 the start pose;
during hop m the min-jerk path from its origin to its target over [depart, arrive]
(companion.core.reference.hop_fraction), with velocity and acceleration feed-forward;
after it the target, held until the next departure. The heading target of a hop is its
target's yaw from the departure on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.reference import hop_fraction


@dataclass(frozen=True)
class RefPoint:
    """The target at one instant: NED mission frame, heading [rad]."""

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    acc_ned_m_s2: np.ndarray
    yaw_rad: float
    hop: int  # index of the hop flown or last arrived (-1 before hop 0)
    next_depart_s: float | None  # mission time of the next departure, None when none is left
    goal_ned_m: np.ndarray  # the hop's end point


def _min_jerk(p0: np.ndarray, p1: np.ndarray, t0: float, t1: float, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    T = t1 - t0
    if T <= 0 or t >= t1:
        return p1.copy(), np.zeros(3), np.zeros(3)
    s, ds, dds = hop_fraction((t - t0) / T)
    d = p1 - p0
    return p0 + float(s) * d, d * (float(ds) / T), d * (float(dds) / T**2)


@dataclass(frozen=True)
class Leg:
    """A rest-to-rest move from ``p0`` at ``t0_s`` to ``p1`` at ``t1_s`` (vehicle time)."""

    p0: np.ndarray
    p1: np.ndarray
    t0_s: float
    t1_s: float
    yaw_rad: float

    @classmethod
    def between(cls, p0: np.ndarray, p1: np.ndarray, t0_s: float, speed_m_s: float, min_s: float, yaw_rad: float) -> "Leg":
        dist = float(np.linalg.norm(np.asarray(p1) - np.asarray(p0)))
        return cls(np.asarray(p0, float), np.asarray(p1, float), t0_s, t0_s + max(min_s, dist / speed_m_s), yaw_rad)

    def at(self, t_s: float) -> RefPoint:
        p, v, a = _min_jerk(self.p0, self.p1, self.t0_s, self.t1_s, t_s)
        return RefPoint(p, v, a, self.yaw_rad, -1, None, self.p1)

    def done(self, t_s: float) -> bool:
        return t_s >= self.t1_s


class ScheduleReference:
    """The vehicle's own schedule on mission time."""

    def __init__(self, schedule) -> None:  # type: ignore[no-untyped-def]
        self.start = np.array(schedule.start.pos_ned_m, float)
        self.start_yaw_rad = math.radians(schedule.start.yaw_deg)
        self.hops = tuple(schedule.hops)
        self._depart = np.array([h.depart_s for h in self.hops])

    @property
    def end_s(self) -> float:
        """Mission time when the last hop's hold ends."""
        if not self.hops:
            return 0.0
        h = self.hops[-1]
        return h.arrive_s + h.hold_s

    @property
    def final_pose(self) -> tuple[np.ndarray, float]:
        if not self.hops:
            return self.start.copy(), self.start_yaw_rad
        t = self.hops[-1].target
        return np.array(t.pos_ned_m, float), math.radians(t.yaw_deg)

    def at(self, t_s: float) -> RefPoint:
        k = int(np.searchsorted(self._depart, t_s, side="right")) - 1
        nxt = float(self._depart[k + 1]) if k + 1 < len(self.hops) else None
        if k < 0:
            z = np.zeros(3)
            first = float(self._depart[0]) if len(self.hops) else None
            return RefPoint(self.start.copy(), z, z.copy(), self.start_yaw_rad, -1, first, self.start.copy())
        h = self.hops[k]
        p0, p1 = np.array(h.origin.pos_ned_m, float), np.array(h.target.pos_ned_m, float)
        p, v, a = _min_jerk(p0, p1, h.depart_s, h.arrive_s, t_s)
        return RefPoint(p, v, a, math.radians(h.target.yaw_deg), k, nxt, p1)

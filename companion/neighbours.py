"""The neighbour table: the latest estimate of each other vehicle, predicted to now (pure).

Reports come off the swarm bus (companion.link.swarm_bus) as ``NeighbourReport``: a
vehicle's position and velocity in the mission frame (the mission origin's NED, shared by
every vehicle), the position variance it claims, and the UTC instant of the estimate.

Prediction to now (UTC of the current tick): constant velocity for at most
``predict_horizon_s``; beyond that the position is held where the prediction ended
(extrapolating a silent vehicle's velocity for seconds would push the obstacle anywhere)
and the vehicle counts as *stale*. A stale neighbour is never dropped: it stays an
obstacle, and its uncertainty grows as a vehicle that may accelerate at ``accel_bound_m_s2``
could have moved, 1/2 a dt^2, which widens its radius in the navigation function up to
``max_radius_growth_m``. A neighbour heard again is fresh at once.

Implausible reports are counted (``rejected``) and dropped: non-finite values, a negative
variance, a position beyond ``max_abs_position_m`` or a speed beyond ``max_speed_m_s``.
A report older than the latest of its sysid is out of order, except when
``rejoin_reports`` of them in a row, each newer than the one before, say that the latest
was the odd one (a spoofed report stamped in the future would otherwise hide the
neighbour's genuine ones for good): the run's newest is taken.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NeighbourReport:
    """One ODOMETRY from the bus, decoded (mission-frame NED, SI)."""

    sysid: int
    t_utc_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    pos_var_m2: np.ndarray  # (3,) diagonal


@dataclass(frozen=True)
class NeighbourConfig:
    predict_horizon_s: float = 0.5  # constant-velocity prediction at most this far
    stale_after_s: float = 0.5  # no report for this long: stale (PX4 ODOMETRY at 30 Hz; bus default 20 Hz)
    accel_bound_m_s2: float = 4.0  # how fast a silent vehicle may have changed course (airframe max_accel)
    max_radius_growth_m: float = 1.5  # cap on the widened radius of a stale neighbour
    max_abs_position_m: float = 1.0e5  # 100 km from the mission origin: no swarm member (companion.link.plausibility)
    max_speed_m_s: float = 100.0  # no airframe (racing quadrotors reach ~50 m/s)
    rejoin_reports: int = 10  # 0.5 s of the bus's 20 Hz


@dataclass(frozen=True)
class NeighbourView:
    """Every known neighbour at one instant, in sysid order."""

    sysids: tuple[int, ...]
    pos_ned_m: np.ndarray  # (n, 3)
    vel_ned_m_s: np.ndarray  # (n, 3)
    radius_growth_m: np.ndarray  # (n,) added to the neighbour's radius
    age_s: np.ndarray  # (n,) since the estimate
    stale: np.ndarray  # (n,) bool


class NeighbourTable:
    def __init__(self, own_sysid: int, config: NeighbourConfig | None = None) -> None:
        self.own = own_sysid
        self.cfg = config or NeighbourConfig()
        self._latest: dict[int, NeighbourReport] = {}
        self.own_echoes = 0
        self.out_of_order = 0
        self.rejected = 0
        self._run: dict[int, tuple[int, float]] = {}  # sysid -> (out-of-order reports in a row, newest of them)

    def update(self, report: NeighbourReport) -> bool:
        """Keep the newest report per sysid; own echoes, older reports and non-finite ones are counted."""
        if report.sysid == self.own:
            self.own_echoes += 1
            return False
        c = self.cfg
        try:
            vals = [float(v) for v in (report.t_utc_s, *report.pos_ned_m, *report.vel_ned_m_s, *report.pos_var_m2)]
        except (TypeError, ValueError):
            vals = [math.nan]
        if (len(vals) != 10 or not all(math.isfinite(v) for v in vals) or min(vals[7:]) < 0.0
                or math.hypot(*vals[1:4]) > c.max_abs_position_m or math.hypot(*vals[4:7]) > c.max_speed_m_s):
            self.rejected += 1
            return False
        prev = self._latest.get(report.sysid)
        if prev is not None and report.t_utc_s <= prev.t_utc_s:
            n, newest = self._run.get(report.sysid, (0, -math.inf))
            n = n + 1 if report.t_utc_s > newest else 1
            if n < c.rejoin_reports:
                self._run[report.sysid] = (n, report.t_utc_s)
                self.out_of_order += 1
                return False
        self._run.pop(report.sysid, None)
        self._latest[report.sysid] = report
        return True

    def __len__(self) -> int:
        return len(self._latest)

    @property
    def known(self) -> tuple[int, ...]:
        return tuple(sorted(self._latest))

    def view(self, t_utc_s: float) -> NeighbourView:
        c = self.cfg
        ids = self.known
        n = len(ids)
        pos, vel = np.zeros((n, 3)), np.zeros((n, 3))
        grow, age = np.zeros(n), np.zeros(n)
        for k, sid in enumerate(ids):
            r = self._latest[sid]
            a = max(0.0, t_utc_s - r.t_utc_s)
            h = min(a, c.predict_horizon_s)
            pos[k] = r.pos_ned_m + h * r.vel_ned_m_s
            vel[k] = r.vel_ned_m_s if a <= c.predict_horizon_s else 0.0
            silent = max(0.0, a - c.stale_after_s)
            grow[k] = min(0.5 * c.accel_bound_m_s2 * silent**2, c.max_radius_growth_m)
            age[k] = a
        return NeighbourView(ids, pos, vel, grow, age, age > c.stale_after_s)

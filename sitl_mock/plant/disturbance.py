"""Scheduled external force/torque disturbances (the paper injects one at ~50 s).

Each event has a time profile p(t) in [0, 1] and a wrench (force in NED [N], torque in
FRD [N m]) applied to the selected vehicles while active:

- STEP: p = 1 from start_s;
- RAMP: linear 0 -> 1 over rise_s;
- ONE_MINUS_COS: (1 - cos(pi (t - start)/rise_s)) / 2 over rise_s, then 1;
and p = 0 again from end_s on (``end_s = inf``: stays on). Events add up. What
``DisturbanceSchedule.at`` returns is exactly what the physics applies (and the truth
log records).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


class Profile(enum.Enum):
    """Time profile of a disturbance event."""

    STEP = "step"
    RAMP = "ramp"
    ONE_MINUS_COS = "one_minus_cos"


@dataclass(frozen=True)
class DisturbanceEvent:
    """One scheduled wrench disturbance."""

    start_s: float
    force_ned_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_frd_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    profile: Profile = Profile.STEP
    rise_s: float = 0.0           # ramp / 1-cos build-up time [s]
    end_s: float = math.inf       # switched off at this time [s]
    vehicles: tuple[int, ...] | None = None  # 0-based vehicle indices; None = all

    def __post_init__(self) -> None:
        if self.profile is not Profile.STEP and self.rise_s <= 0.0:
            raise ValueError(f"{self.profile.value} disturbance needs rise_s > 0")
        if self.end_s < self.start_s:
            raise ValueError("disturbance end_s before start_s")

    def level(self, t_s: float) -> float:
        """Profile value p(t) in [0, 1]."""
        if t_s < self.start_s or t_s >= self.end_s:
            return 0.0
        if self.profile is Profile.STEP:
            return 1.0
        x = min((t_s - self.start_s) / self.rise_s, 1.0)
        if self.profile is Profile.RAMP:
            return x
        return 0.5 * (1.0 - math.cos(math.pi * x))


class DisturbanceSchedule:
    """Evaluates a set of events for N vehicles; returns read-only (N, 3) arrays."""

    def __init__(self, events: tuple[DisturbanceEvent, ...] | list[DisturbanceEvent], n_vehicles: int) -> None:
        self.events = tuple(events)
        self.n = n_vehicles
        self._masks = []
        for ev in self.events:
            mask = np.zeros(n_vehicles)
            if ev.vehicles is None:
                mask[:] = 1.0
            else:
                for i in ev.vehicles:
                    if not 0 <= i < n_vehicles:
                        raise ValueError(f"disturbance vehicle index {i} outside 0..{n_vehicles - 1}")
                    mask[i] = 1.0
            self._masks.append(mask[:, None])
        self._zeros = np.zeros((n_vehicles, 3))
        self._zeros.flags.writeable = False

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(fdist_ned_n (N, 3), tdist_frd_nm (N, 3)) at sim time t_s."""
        force = torque = None
        for ev, mask in zip(self.events, self._masks):
            p = ev.level(t_s)
            if p == 0.0:
                continue
            f = mask * (p * np.asarray(ev.force_ned_n, dtype=float))
            tq = mask * (p * np.asarray(ev.torque_frd_nm, dtype=float))
            force = f if force is None else force + f
            torque = tq if torque is None else torque + tq
        if force is None:
            return self._zeros, self._zeros
        force.flags.writeable = False
        torque.flags.writeable = False
        return force, torque

"""Sim time and its pacing against wall time.

Sim time is integer microseconds since boot (the vehicle's clock, the only clock,
DESIGN §2). The control tick is 20 ms (50 Hz, the lockstep contract); physics runs at
``physics_hz`` (an integer multiple of 50 Hz) inside each tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

TICK_US = 20_000
"""Control/telemetry tick, 20 ms of sim time (COMMON.md lockstep contract)."""

MAX_LAG_S = 0.25
"""Pacing re-anchors when more than this behind wall time instead of bursting to catch up."""


class ClockError(ValueError):
    """Invalid clock configuration."""


@dataclass(frozen=True)
class TickPlan:
    """How one control tick is split into physics steps."""

    physics_hz: int
    tick_us: int = TICK_US

    def __post_init__(self) -> None:
        if self.physics_hz <= 0 or (self.physics_hz * self.tick_us) % 1_000_000:
            raise ClockError(
                f"--physics-hz {self.physics_hz} must be a positive multiple of "
                f"{1_000_000 // self.tick_us} Hz")

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return self.physics_hz * self.tick_us // 1_000_000

    @property
    def dt_s(self) -> float:
        """Physics step [s]."""
        return 1.0 / self.physics_hz


class Pacer:
    """Maps sim time to wall deadlines at ``speed`` x real time (realtime clock).

    ``reanchor`` restarts the mapping at the current instant, used when lockstep
    clients release the clock or when the world fell behind.
    """

    def __init__(self, speed: float, wall: Callable[[], float] = time.monotonic) -> None:
        if not speed > 0:
            raise ClockError(f"--speed must be > 0, got {speed}")
        self.speed = speed
        self._wall = wall
        self._anchor_wall = wall()
        self._anchor_sim_us = 0

    def reanchor(self, sim_us: int) -> None:
        """Make ``sim_us`` correspond to now."""
        self._anchor_wall = self._wall()
        self._anchor_sim_us = sim_us

    def deadline(self, sim_us: int) -> float:
        """Wall time (monotonic) at which ``sim_us`` is due; re-anchors if far behind."""
        due = self._anchor_wall + (sim_us - self._anchor_sim_us) / 1e6 / self.speed
        now = self._wall()
        if now - due > MAX_LAG_S:
            self.reanchor(sim_us)
            return now
        return due

"""Sim time, the world's simulated UTC, and pacing against wall time.

Sim time is integer microseconds since boot (the vehicle's clock, the only clock,
DESIGN §2). The control tick is 20 ms (50 Hz, the lockstep contract); physics runs at
``physics_hz`` (an integer multiple of 50 Hz) inside each tick.

Simulated UTC (what SYSTEM_TIME.time_unix_usec carries, DESIGN §2 "Mission time"): one
clock for every vehicle of the world, ``utc_us = utc_epoch_us + t_us``. It advances with
sim time, so in lockstep it runs as fast as the world does, not with the wall clock.
The epoch is an integer number of microseconds since 1970-01-01 UTC, written in
text as exact seconds with six decimals (:func:`us_to_seconds_text`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from typing import Callable

TICK_US = 20_000
"""Control/telemetry tick, 20 ms of sim time (COMMON.md lockstep contract)."""

MAX_LAG_S = 0.25
"""Pacing re-anchors when more than this behind wall time instead of bursting to catch up."""


UTC_EPOCH_MAX_S = 2**32
"""Largest accepted UTC epoch [s since 1970] (2106-02-07, the end of unsigned 32-bit
UNIX time); time_unix_usec itself is uint64."""


class ClockError(ValueError):
    """Invalid clock configuration."""


def parse_utc_epoch(text: str, wall_ns: Callable[[], int] = time.time_ns) -> int:
    """``--utc-epoch``: ``now`` (wall-clock UTC, rounded to the microsecond) or seconds
    since 1970-01-01 UTC (decimals allowed, read exactly, rounded to the microsecond);
    returns microseconds. ClockError unless 0 < seconds <= UTC_EPOCH_MAX_S."""
    if text.strip().lower() == "now":
        return (wall_ns() + 500) // 1000
    try:
        seconds = Decimal(text.strip())
    except InvalidOperation:
        raise ClockError(f"--utc-epoch {text!r}: expected 'now' or seconds since 1970-01-01 UTC") from None
    if not seconds.is_finite() or not 0 < seconds <= UTC_EPOCH_MAX_S:
        raise ClockError(f"--utc-epoch {text!r}: expected 'now' or seconds in (0, {UTC_EPOCH_MAX_S}]")
    return int((seconds * 1_000_000).to_integral_value())


def parse_seconds_us(text: str, option: str) -> int:
    """A time in seconds given on the command line (decimals read exactly), as integer
    microseconds; ClockError naming ``option`` if it is not a finite number."""
    try:
        seconds = Decimal(text.strip())
    except InvalidOperation:
        seconds = Decimal("nan")
    if not seconds.is_finite():
        raise ClockError(f"{option} {text!r}: expected a finite number of seconds")
    return int((seconds * 1_000_000).to_integral_value())


def us_to_seconds_text(us: int) -> str:
    """Exact decimal seconds of integer microseconds, six decimals (``-1.500000``)."""
    sign = "-" if us < 0 else ""
    whole, frac = divmod(abs(int(us)), 1_000_000)
    return f"{sign}{whole}.{frac:06d}"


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

"""Lockstep bookkeeping (DESIGN §2, COMMON.md contract), pure: no I/O, no clock.

A sender becomes the lockstep client of vehicle i when it (sysid i+1, compid 191)
sends SET_ATTITUDE_TARGET whose time_boot_ms equals the time_boot_ms of the latest
ATTITUDE_QUATERNION sent to vehicle i. After each tick the world waits until every
active client has answered that tick; a client that misses the wall timeout is
dropped (inactive) until it answers a tick again.
"""

from __future__ import annotations

from companion.link.wire import COMPID_ONBOARD_COMPUTER

LOCKSTEP_COMPID = COMPID_ONBOARD_COMPUTER
"""Only our companions (compid 191) take part in lockstep; MAVSDK (190) never does."""


class LockstepTracker:
    """Registration and per-tick answers of the lockstep clients of N vehicles."""

    def __init__(self, n_vehicles: int) -> None:
        self._latest_ms: list[int | None] = [None] * n_vehicles
        self._answered_ms: list[int | None] = [None] * n_vehicles
        self._active = [False] * n_vehicles
        self._ever = [False] * n_vehicles
        self.drops = 0
        self.events: list[tuple[str, int]] = []
        """("joined" | "dropped", vehicle index) transitions since the shell last drained them."""

    def tick_sent(self, vehicle: int, time_boot_ms: int) -> None:
        """Record the time_boot_ms of the ATTITUDE_QUATERNION just sent to ``vehicle``."""
        self._latest_ms[vehicle] = time_boot_ms

    def setpoint(self, vehicle: int, sysid: int, compid: int, time_boot_ms: int) -> bool:
        """A SET_ATTITUDE_TARGET arrived for ``vehicle``; True when it answers the tick."""
        if sysid != vehicle + 1 or compid != LOCKSTEP_COMPID:
            return False
        latest = self._latest_ms[vehicle]
        if latest is None or time_boot_ms != latest:
            return False
        self._answered_ms[vehicle] = latest
        if not self._active[vehicle]:
            self.events.append(("joined", vehicle))
        self._active[vehicle] = True
        self._ever[vehicle] = True
        return True

    def waiting(self) -> list[int]:
        """Vehicles whose active client has not answered the latest tick yet."""
        return [
            i for i, active in enumerate(self._active)
            if active and self._answered_ms[i] != self._latest_ms[i]
        ]

    def drop_waiting(self) -> list[int]:
        """Drop every client still waiting (the wall timeout expired); return them."""
        late = self.waiting()
        for i in late:
            self._active[i] = False
            self.events.append(("dropped", i))
        self.drops += len(late)
        return late

    def any_active(self) -> bool:
        """True when at least one client holds the clock."""
        return any(self._active)

    def is_active(self, vehicle: int) -> bool:
        """True when ``vehicle`` has an active lockstep client."""
        return self._active[vehicle]

    def registered_count(self) -> int:
        """Vehicles whose client registered at least once."""
        return sum(self._ever)

"""The companion's one-screen live status on a terminal (rich), refreshed a few times a second."""

from __future__ import annotations

import math
import time
from collections import deque

from rich.console import Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from companion.agent import Status


def _num(v: float | None, fmt: str = ".2f", unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:{fmt}}{unit}"


class StatusScreen:
    """Latest Status + recent events; ``update`` is cheap, drawing is rate-limited."""

    def __init__(self, refresh_hz: float = 4.0) -> None:
        self._live = Live(auto_refresh=False, transient=False)
        self._events: deque[str] = deque(maxlen=6)
        self._status: Status | None = None
        self._extra: dict = {}
        self._period = 1.0 / refresh_hz
        self._last = 0.0
        self._rate_base: tuple[float, dict] | None = None
        self._rates: dict[str, float] = {}

    def __enter__(self) -> "StatusScreen":
        self._live.__enter__()
        return self

    def __exit__(self, *exc) -> None:  # type: ignore[no-untyped-def]
        self._draw()
        self._live.__exit__(*exc)

    def event(self, line: str) -> None:
        self._events.append(line)
        self._draw()

    def update(self, status: Status, extra: dict) -> None:
        self._status, self._extra = status, extra
        now = time.monotonic()
        if now - self._last >= self._period:
            self._last = now
            self._rates_from(status.t_s, extra.get("link", {}))
            self._draw()

    def _rates_from(self, t_s: float, counts: dict) -> None:
        if self._rate_base is not None and t_s > self._rate_base[0] + 4.0:  # long enough for 0.5 Hz streams
            dt = t_s - self._rate_base[0]
            self._rates = {k: (v - self._rate_base[1].get(k, 0)) / dt for k, v in counts.items()}
            self._rate_base = (t_s, dict(counts))
        elif self._rate_base is None:
            self._rate_base = (t_s, dict(counts))

    def _draw(self) -> None:
        s = self._status
        t = Table.grid(padding=(0, 2))
        t.add_column(style="bold")
        t.add_column()
        if s is not None:
            t.add_row("vehicle", f"{s.vehicle_mode}  {'ARMED' if s.armed else 'disarmed'}  phase {s.phase}")
            t.add_row("time", f"vehicle {s.t_s:.2f} s   mission {_num(s.t_mission_s, '.2f', ' s')}")
            t.add_row("estimate", f"N {_num(s.pos_ned_m[0])}  E {_num(s.pos_ned_m[1])}  alt {_num(-s.pos_ned_m[2])} m"
                                  f"   yaw {_num(s.yaw_deg, '.1f')}°   σpos {_num(s.pos_std_m, '.2f', ' m')}")
            err = float(sum((a - b) ** 2 for a, b in zip(s.pos_ned_m, s.ref_ned_m)) ** 0.5)
            nxt = "-" if s.next_depart_s is None or s.t_mission_s is None else f"{s.next_depart_s - s.t_mission_s:.1f} s"
            t.add_row("hop", f"{s.hop}   next departure in {nxt}   target error {_num(err, '.2f', ' m')}")
            nb = "none" if not s.n_neighbours else (f"{s.nearest_sysid} at {_num(s.nearest_m, '.2f', ' m')}"
                                                  f"  ({s.n_neighbours} known, {s.stale_neighbours} stale)")
            t.add_row("nearest", nb)
            t.add_row("law", f"ψ {_num(s.psi, '.4f')}   G {_num(s.G, '.4f')}   camera cost {_num(s.camera_cost, '.3f')}"
                             f"   thrust {_num(s.thrust_norm, '.3f')}")
            sig = max((v for v in s.gp_std[3:] if math.isfinite(v)), default=math.nan)
            t.add_row("GP", f"{'ON' if s.gp_on else 'off'}   {s.gp_points} points   max σ(force) {_num(sig, '.3f', ' m/s²')}"
                            f"   Δ̄ {_num(s.gp_bound_cg, '.3f')}")
            rates = "  ".join(f"{k} {v:.0f}" for k, v in sorted(self._rates.items()) if v >= 0.5)
            t.add_row("link Hz", rates or "-")
            t.add_row("link", f"skipped stale ticks {self._extra.get('skipped_ticks', 0)}   "
                              f"bad frames {self._extra.get('bad_frames', 0)}")
            why = "  ".join(f"{k} {v}" for k, v in sorted(self._extra.get("rejected", {}).items()))
            t.add_row("rejected", f"input {s.rejected_input}   measurements {s.rejected_measurements}"
                                  + (f"   ({why})" if why else ""))
            bus = self._extra.get("bus", {})
            if bus:
                t.add_row("bus", f"sent {bus.get('sent', 0)}  heard {bus.get('neighbour_reports', 0)}  "
                                 f"bad {bus.get('bad_frames', 0)}")
        ev = Text("\n".join(self._events), style="dim")
        self._live.update(Group(t, ev), refresh=True)

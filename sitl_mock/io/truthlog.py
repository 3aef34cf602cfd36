"""Ground-truth CSV log of the world (DESIGN §7): one row per vehicle per 20 ms of sim time.

NED position [m], quaternion body FRD -> NED [w, x, y, z], NED velocity [m/s], FRD body
rates [rad/s], armed/landed flags, the disturbance force (NED, N) and torque (FRD,
N m) actually applied, and (after DESIGN §7's columns) the aerodynamic force on the
vehicle (NED, N: rotor and parasitic drag in the wind, ``World.aero_force_ned_n``), so
that what the wind does is in the truth too. The wrench: the row at t_s carries the scheduled wrench the physics holds over
[t_s, t_s + 20 ms) (the schedule evaluated at t_s; the state of the next row is its
result). t_s is sim time; a mission's wrenches, written in mission time, are scheduled at
start_s + the mission start (``sitl-mock --mission-start-s``). Rows are buffered and written in blocks, at least every
FLUSH_WALL_S of wall time so that a reader can follow a live run; ``close`` flushes.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterable, Sequence, TextIO

HEADER = (
    "t_s,sysid,x_m,y_m,z_m,qw,qx,qy,qz,vx_m_s,vy_m_s,vz_m_s,p_rad_s,q_rad_s,r_rad_s,"
    "armed,landed,fdist_x_n,fdist_y_n,fdist_z_n,tdist_x_nm,tdist_y_nm,tdist_z_nm,"
    "faero_x_n,faero_y_n,faero_z_n"
)
"""DESIGN §7's header (COMMON.md), then the three aerodynamic force columns."""

_ROW_FMT = (
    "%.3f,%d," + ",".join(["%.6f"] * 3) + "," + ",".join(["%.8f"] * 4) + ","
    + ",".join(["%.6f"] * 6) + ",%d,%d," + ",".join(["%.6f"] * 9) + "\n"
)
_FLUSH_ROWS = 4096
FLUSH_WALL_S = 0.5
"""Longest wall time rows stay in memory."""


class TruthLog:
    """Append-only writer of the truth CSV."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._f: TextIO | None = self.path.open("w", encoding="ascii", newline="")
        self._f.write(HEADER + "\n")
        self._buf: list[str] = []
        self.rows = 0
        self._flushed_at = time.monotonic()

    def write(self, rows: Iterable[Sequence[float]]) -> None:
        """Add rows (DESIGN §7 column order)."""
        for row in rows:
            self._buf.append(_ROW_FMT % tuple(row))
            self.rows += 1
        if len(self._buf) >= _FLUSH_ROWS or time.monotonic() - self._flushed_at > FLUSH_WALL_S:
            self.flush()

    def flush(self) -> None:
        """Write buffered rows to the file."""
        self._flushed_at = time.monotonic()
        if self._f is not None and self._buf:
            self._f.write("".join(self._buf))
            self._buf.clear()
            self._f.flush()

    def close(self) -> None:
        """Flush and close (idempotent)."""
        if self._f is not None:
            self.flush()
            self._f.close()
            self._f = None

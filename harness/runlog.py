"""A harness run's directory in the SITL run's layout, so ``mission.report`` reads it unchanged.

- ``truth.csv``: the mock's own writer (``sitl_mock.io.truthlog.TruthLog``, DESIGN §7), one row
  per vehicle per 20 ms tick from sim time 0, as ``sitl_mock.io.runner.Sim`` logs it;
- ``companion_<sysid>.csv``: the companion's internals, its own columns and row format
  (``companion.app.CSV_COLUMNS`` / ``csv_row``), one row per agent step;
- ``sitl-mock.log``: a first line and a stop line with the fields ``mission.runlogs.read_mock_log``
  parses (seed, noise, clock, physics rate, mission start; sim time, wall time, contacts).
  The clock is written as ``harness`` so a report says which path produced it.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import IO, Any

from companion.agent import Status
from companion.app import CSV_COLUMNS, csv_row
from sitl_mock.base.clock import us_to_seconds_text
from sitl_mock.io.truthlog import TruthLog

CLOCK_NAME = "harness"
"""What ``sitl-mock.log``'s first line gives as the clock (a SITL run says lockstep or realtime)."""


class RunDir:
    """Writers of one run directory (``close`` flushes everything; idempotent)."""

    def __init__(self, out_dir: Path, sysids: tuple[int, ...]) -> None:
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.truth = TruthLog(self.dir / "truth.csv")
        self._files: dict[int, IO[str]] = {}
        self._writers: dict[int, Any] = {}
        for s in sysids:
            f = (self.dir / f"companion_{s}.csv").open("w", newline="")
            w = csv.writer(f)
            w.writerow(CSV_COLUMNS)
            self._files[s], self._writers[s] = f, w

    def status(self, sysid: int, s: Status) -> None:
        """One internals row of companion ``sysid``."""
        self._writers[sysid].writerow(csv_row(s))

    def mock_log(self, *, n: int, seed: int, noise: bool, physics_hz: int, utc_epoch_us: int,
                 mission_start_us: int | None, sim_s: float, wall_s: float, contacts: int) -> None:
        """``sitl-mock.log``: describe() and summary() lines in the mock's words."""
        start = "" if mission_start_us is None else (
            f", mission t=0 at sim {us_to_seconds_text(mission_start_us)} s"
            f" (utc {us_to_seconds_text(utc_epoch_us + mission_start_us)} s)")
        first = (f"sitl-mock: {n} vehicle(s) sysid 1..{n}, in-process (no MAVLink), clock {CLOCK_NAME}, "
                 f"physics {physics_hz} Hz, noise {'on' if noise else 'off'}, seed {seed}, "
                 f"utc epoch {us_to_seconds_text(utc_epoch_us)} s{start}, truth log {self.truth.path}")
        stop = (f"sitl-mock: stopped at t={sim_s:.2f} s sim after {wall_s:.2f} s wall "
                f"({sim_s / wall_s if wall_s > 0 else 0:.1f}x), contacts {contacts}, lockstep drops 0, "
                f"dropped input: none")
        (self.dir / "sitl-mock.log").write_text(first + "\n" + stop + "\n", encoding="utf-8")

    def close(self) -> None:
        self.truth.close()
        for f in self._files.values():
            f.close()
        self._files.clear()

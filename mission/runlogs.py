"""A run directory's logs, read into arrays: ``load_run(run_dir, mission) -> RunLogs``.

``truth.csv`` (the mock's ground truth, DESIGN §7) becomes :class:`Truth` on one time grid,
indexed [tick, vehicle]; each ``companion_<sysid>.csv`` a :class:`CompanionLog` (numeric
columns as floats, empty cells NaN); ``sitl-mock.log`` a :class:`MockLog` (seed, noise, clock
and mission start from its first line, sim and wall time and contacts from its stop line).
A missing or malformed file raises :class:`ReportError` naming it. No metric is computed here
(:mod:`mission.report` does that).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mission.model import Mission

__all__ = ["CompanionLog", "MockLog", "ReportError", "RunLogs", "Truth", "load_run", "read_companion",
           "read_mock_log", "read_truth"]


class ReportError(Exception):
    """A run directory cannot be reported on (the message names the file)."""


_TRUTH_COLUMNS = (
    "t_s", "sysid", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "vx_m_s", "vy_m_s", "vz_m_s", "p_rad_s",
    "q_rad_s", "r_rad_s", "armed", "landed", "fdist_x_n", "fdist_y_n", "fdist_z_n", "tdist_x_nm", "tdist_y_nm",
    "tdist_z_nm")
_AERO_COLUMNS = ("faero_x_n", "faero_y_n", "faero_z_n")
"""Optional truth columns after DESIGN §7's: the aerodynamic force (sitl_mock.io.truthlog)."""
_COMPANION_TEXT = ("phase", "mode")
_COMPANION_REQUIRED = ("t_s", "t_mission_s", "phase", "x_m", "y_m", "z_m", "ref_x_m", "ref_y_m", "ref_z_m", "hop")


@dataclass(frozen=True)
class Truth:
    """truth.csv on one time grid: every array indexed [tick, vehicle], NaN where a vehicle has no row."""

    path: Path
    t_s: np.ndarray
    """(T,) sim time [s]."""
    sysids: tuple[int, ...]
    pos_ned_m: np.ndarray
    """(T, N, 3)."""
    quat: np.ndarray
    """(T, N, 4) [w, x, y, z] body FRD -> NED."""
    vel_ned_m_s: np.ndarray
    rates_frd_rad_s: np.ndarray
    armed: np.ndarray
    landed: np.ndarray
    fdist_ned_n: np.ndarray
    tdist_frd_nm: np.ndarray
    faero_ned_n: np.ndarray | None = None
    """(T, N, 3) aerodynamic force (rotor and parasitic drag in the wind) [N, NED]; None
    for a truth log without the faero_* columns (written before the mock logged them)."""

    @property
    def dt_s(self) -> np.ndarray:
        """(T,) interval each tick stands for: to the next tick; the last one gets the median."""
        if self.t_s.size < 2:
            return np.zeros_like(self.t_s)
        d = np.diff(self.t_s)
        return np.append(d, np.median(d))

    def column(self, sysid: int) -> int:
        try:
            return self.sysids.index(sysid)
        except ValueError:
            raise ReportError(f"{self.path}: no rows for sysid {sysid} (has {list(self.sysids)})") from None

    def index_of(self, t_s: np.ndarray) -> np.ndarray:
        """Index of the nearest tick for each time; -1 where none is within half a tick."""
        t_s = np.asarray(t_s, dtype=float)
        if self.t_s.size == 0:
            return np.full(t_s.shape, -1)
        i = np.clip(np.searchsorted(self.t_s, t_s), 1, self.t_s.size - 1) if self.t_s.size > 1 else np.zeros(
            t_s.shape, dtype=int)
        if self.t_s.size > 1:
            left_closer = np.abs(t_s - self.t_s[i - 1]) <= np.abs(t_s - self.t_s[i])
            i = np.where(left_closer, i - 1, i)
        half = 0.5 * float(np.median(np.diff(self.t_s))) if self.t_s.size > 1 else 0.0
        ok = np.abs(self.t_s[i] - t_s) <= half + 1e-6
        return np.where(ok & np.isfinite(t_s), i, -1)


@dataclass(frozen=True)
class CompanionLog:
    """One companion's internals CSV: numeric columns as float arrays (NaN = empty cell)."""

    path: Path
    sysid: int
    numeric: dict[str, np.ndarray]
    text: dict[str, np.ndarray]

    def has(self, name: str) -> bool:
        return name in self.numeric and bool(np.isfinite(self.numeric[name]).any())

    def col(self, name: str) -> np.ndarray:
        if name not in self.numeric:
            raise ReportError(f"{self.path}: no column {name!r}")
        return self.numeric[name]

    def phase(self) -> np.ndarray:
        return self.text["phase"]

    @property
    def t_s(self) -> np.ndarray:
        return self.numeric["t_s"]

    def quat(self, suffix: str) -> np.ndarray:
        return np.stack([self.col(f"q{c}_{suffix}") for c in "wxyz"], axis=-1)


@dataclass(frozen=True)
class MockLog:
    """What sitl-mock.log says about the run (None: the line is not there)."""

    path: Path
    first_line: str
    seed: int | None
    noise: str | None
    clock: str | None
    physics_hz: float | None
    mission_start_sim_s: float | None
    """The sim time the mock schedules the mission's disturbances from."""
    sim_time_s: float | None
    wall_time_s: float | None
    contacts: int | None


@dataclass(frozen=True)
class RunLogs:
    run_dir: Path
    mission: Mission
    truth: Truth
    companions: dict[int, CompanionLog]
    mock: MockLog


def _need(path: Path, what: str) -> Path:
    if not path.is_file():
        raise ReportError(f"{path}: missing ({what})")
    return path


def read_truth(path: Path) -> Truth:
    """truth.csv -> :class:`Truth` (header checked against DESIGN §7)."""
    _need(path, "the mock's truth log")
    with path.open(encoding="ascii", errors="replace") as f:
        header = f.readline().strip().split(",")
    missing = [c for c in _TRUTH_COLUMNS if c not in header]
    if missing:
        raise ReportError(f"{path}: header lacks {', '.join(missing)} (DESIGN §7 columns)")
    cols = [header.index(c) for c in _TRUTH_COLUMNS]
    aero = all(c in header for c in _AERO_COLUMNS)
    if aero:
        cols += [header.index(c) for c in _AERO_COLUMNS]
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, usecols=cols)
    except ValueError as exc:
        raise ReportError(f"{path}: unreadable row: {exc}") from None
    if data.shape[0] == 0:
        raise ReportError(f"{path}: no rows")
    t_ms = np.round(data[:, 0] * 1000.0).astype(np.int64)
    grid_ms = np.unique(t_ms)
    sysids = tuple(int(s) for s in np.unique(data[:, 1]))
    tick = np.searchsorted(grid_ms, t_ms)
    veh = np.searchsorted(np.asarray(sysids), data[:, 1].astype(int))

    def block(cols: slice) -> np.ndarray:
        width = cols.stop - cols.start
        out = np.full((grid_ms.size, len(sysids), width), np.nan)
        out[tick, veh] = data[:, cols]
        return out

    return Truth(path=path, t_s=grid_ms / 1000.0, sysids=sysids, pos_ned_m=block(slice(2, 5)),
                 quat=block(slice(5, 9)), vel_ned_m_s=block(slice(9, 12)), rates_frd_rad_s=block(slice(12, 15)),
                 armed=block(slice(15, 16))[..., 0], landed=block(slice(16, 17))[..., 0],
                 fdist_ned_n=block(slice(17, 20)), tdist_frd_nm=block(slice(20, 23)),
                 faero_ned_n=block(slice(23, 26)) if aero else None)


def read_companion(path: Path, sysid: int) -> CompanionLog:
    """companion_<sysid>.csv -> :class:`CompanionLog`."""
    _need(path, f"the internals log of companion {sysid}")
    with path.open(newline="", encoding="utf-8", errors="replace") as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise ReportError(f"{path}: empty file") from None
        rows = [r for r in reader if len(r) == len(header)]
    missing = [c for c in _COMPANION_REQUIRED if c not in header]
    if missing:
        raise ReportError(f"{path}: no column {', '.join(missing)}")
    cols = list(zip(*rows)) if rows else [() for _ in header]
    numeric: dict[str, np.ndarray] = {}
    text: dict[str, np.ndarray] = {}
    for name, values in zip(header, cols):
        if name in _COMPANION_TEXT:
            text[name] = np.asarray(values, dtype=str)
            continue
        try:
            numeric[name] = np.array([float(v) if v else np.nan for v in values], dtype=float)
        except ValueError:
            raise ReportError(f"{path}: column {name!r} has a non-numeric cell") from None
    text.setdefault("phase", np.full(len(rows), "", dtype=str))
    text.setdefault("mode", np.full(len(rows), "", dtype=str))
    return CompanionLog(path=path, sysid=sysid, numeric=numeric, text=text)


def _match(pattern: str, text: str, cast: type) -> Any:
    m = re.search(pattern, text)
    return cast(m.group(1)) if m else None


def read_mock_log(path: Path) -> MockLog:
    """The mock's first line (seed, noise, clock, mission start) and its stop line (sim, wall, contacts)."""
    _need(path, "the mock's log")
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    if not lines:
        raise ReportError(f"{path}: empty file")
    first = lines[0]
    stop = next((ln for ln in reversed(lines) if "stopped at t=" in ln), "")
    return MockLog(
        path=path, first_line=first, seed=_match(r"\bseed (\d+)", first, int),
        noise=_match(r"\bnoise (on|off)\b", first, str), clock=_match(r"\bclock (\w+)", first, str),
        physics_hz=_match(r"physics ([0-9.]+) Hz", first, float),
        mission_start_sim_s=_match(r"mission t=0 at sim ([0-9.]+) s", first, float),
        sim_time_s=_match(r"stopped at t=([0-9.]+) s sim", stop, float),
        wall_time_s=_match(r"after ([0-9.]+) s wall", stop, float),
        contacts=_match(r"contacts (\d+)", stop, int))


def load_run(run_dir: str | Path, mission: Mission) -> RunLogs:
    """Read the logs of ``run_dir`` for ``mission`` (raises :class:`ReportError` naming a missing file)."""
    d = Path(run_dir)
    if not d.is_dir():
        raise ReportError(f"{d}: not a directory (the run directory)")
    truth = read_truth(d / "truth.csv")
    for s in mission.sysids:
        truth.column(s)
    companions = {s: read_companion(d / f"companion_{s}.csv", s) for s in mission.sysids}
    return RunLogs(run_dir=d, mission=mission, truth=truth, companions=companions,
                   mock=read_mock_log(d / "sitl-mock.log"))

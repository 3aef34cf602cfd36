"""Walking skeleton: sitl-mock (lockstep) + companion as real processes over real UDP.

The verdict comes from the mock's own truth log (DESIGN §7), never from the companion's
belief. Pass: the UAV reaches 5 m and holds it for 20 s of sim time.

The 20 s hold window starts when the companion ends its take-off leg and starts holding
(its first "mission" row in the internals CSV), not when the vehicle first enters the
band under test, so the entry into the band is inside the window and is judged too.

Tolerances:
- noise off: ±0.3 m (the issue's figure); the controller's steady state is exact here,
  the band covers the take-off transient settling.
- noise on (position σ = 1 m, attitude σ = 0.5°, the paper's figures, white, at 30 Hz):
  the companion's filter (IMU-driven, with accelerometer bias) has a steady-state
  altitude σ ≈ 0.09 m by its own covariance, correlated over seconds, so a 20 s window
  mean of ±0.07 m is ordinary. ±0.5 m is ≈ 5σ, so the max over a 20 s window is not a
  coin toss, and RMS ≤ 0.2 m (≈ 2σ).
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.integration

ALT_M = 5.0
HOLD_S = 20.0


def read_truth(path: Path, sysid: int = 1) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if int(r["sysid"]) == sysid]
    assert rows, f"no truth rows for sysid {sysid} in {path}"
    return {k: np.array([float(r[k]) for r in rows]) for k in ("t_s", "z_m", "x_m", "y_m", "armed")}


def fly_hover(procs, free_udp_ports, tmp_path: Path, noise: str, mock_args: tuple[str, ...] = (),
              companion_args: tuple[str, ...] = (), watch=None) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    """Fly the hover; extra arguments for each process; ``watch(mock, companion)`` runs while they fly."""
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start(
        "sitl-mock", "--vehicles", "1", "--clock", "lockstep", "--noise", noise, "--seed", "7",
        "--api-port-base", str(api), "--api-local-port-base", "0",
        "--gcs-port", str(gcs), "--gcs-local-port-base", "0",
        "--truth-log", str(truth), "--duration-s", "45", *mock_args,
    )
    comp = procs.start(
        "companion", "--connect", f"udpin:127.0.0.1:{api}", "--altitude-m", str(ALT_M),
        "--heartbeat-timeout-s", "120",  # a fresh clone's first mock start compiles its numba kernels
        "--hold-s", str(HOLD_S + 8.0), "--log-csv", str(tmp_path / "companion.csv"),
        "--tlog", str(tmp_path / "companion.tlog"),
        "--exit-on-link-loss-s", "3",  # the mock's end (--duration-s) ends the run, as in mission.sitl hover
        *companion_args,
    )
    deadline = time.monotonic() + 240.0  # wall bound; lockstep runs faster than real time
    while time.monotonic() < deadline and mock.poll() is None:
        if watch is not None:
            watch(mock, comp)
        time.sleep(0.2)
    assert mock.poll() is not None, "sitl-mock did not finish its 45 s of sim time within 240 s wall"
    assert mock.returncode == 0, procs.output(mock)
    comp.wait(timeout=15)
    out, err = procs.output(comp)
    assert "mission" in out, out + err
    assert "Traceback" not in err and "Traceback" not in procs.output(mock)[1]
    return read_truth(truth)


def hold_start_s(companion_csv: Path) -> float:
    """Vehicle time of the companion's first hold tick (the take-off leg done)."""
    with companion_csv.open() as f:
        for r in csv.DictReader(f):
            if r["phase"] == "mission":
                return float(r["t_s"])
    raise AssertionError(f"{companion_csv}: the companion never reached its hold")


def hold_window(tr: dict[str, np.ndarray], t0: float) -> tuple[np.ndarray, float]:
    """Altitude errors over the 20 s of the hold, from its start ``t0`` (sim time)."""
    alt = -tr["z_m"]
    t = tr["t_s"]
    win = (t >= t0) & (t <= t0 + HOLD_S)
    assert t[win][-1] - t0 >= HOLD_S - 0.05, "truth log ends before the 20 s hold window"
    return alt[win] - ALT_M, t0


def tlog_counts(path: Path) -> dict[tuple[str, int, int], int]:
    """(type, source sysid, source compid) -> count, read back with pymavlink's log reader."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path))
    counts: dict[tuple[str, int, int], int] = {}
    for _ in range(1_000_000):  # bounded: a 45 s flight holds ~20k records
        m = log.recv_match()
        if m is None:
            break
        key = (m.get_type(), m.get_srcSystem(), m.get_srcComponent())
        counts[key] = counts.get(key, 0) + 1
    log.close()
    return counts


def test_hover_5m_noise_off(procs, free_udp_ports, tmp_path):
    tr = fly_hover(procs, free_udp_ports, tmp_path, "off")
    # the companion's .tlog holds both directions: the vehicle's ticks and our answers
    counts = tlog_counts(tmp_path / "companion.tlog")
    ticks = counts.get(("ATTITUDE_QUATERNION", 1, 1), 0)
    answers = counts.get(("SET_ATTITUDE_TARGET", 1, 191), 0)
    assert ticks > 1000 and abs(ticks - answers) <= 2, (ticks, answers)
    assert counts.get(("COMMAND_LONG", 1, 191), 0) >= 2  # OFFBOARD and arm
    err, t0 = hold_window(tr, hold_start_s(tmp_path / "companion.csv"))
    assert np.max(np.abs(err)) <= 0.3, f"max altitude error {np.max(np.abs(err)):.3f} m after t={t0:.1f} s"
    horiz = np.hypot(tr["x_m"] - tr["x_m"][0], tr["y_m"] - tr["y_m"][0])
    assert horiz.max() < 0.3, f"drifted {horiz.max():.2f} m horizontally"


def test_hover_5m_paper_noise(procs, free_udp_ports, tmp_path):
    tr = fly_hover(procs, free_udp_ports, tmp_path, "on")
    err, t0 = hold_window(tr, hold_start_s(tmp_path / "companion.csv"))
    assert np.max(np.abs(err)) <= 0.5, f"max altitude error {np.max(np.abs(err)):.3f} m after t={t0:.1f} s"
    assert np.sqrt(np.mean(err**2)) <= 0.2

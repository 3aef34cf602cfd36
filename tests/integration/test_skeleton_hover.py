"""Walking skeleton: sitl-mock (lockstep) + companion as real processes over real UDP.

The verdict comes from the mock's own truth log (DESIGN §7), never from the companion's
belief. Pass: the UAV reaches 5 m and holds it for 20 s of sim time.

The 20 s hold window starts when the vehicle first comes within 0.3 m of 5 m (the
issue's band), in both cases.

Tolerances:
- noise off: ±0.3 m (the issue's figure); the controller's steady state is exact here,
  the band covers the take-off transient settling.
- noise on (position σ = 1 m, attitude σ = 0.5°, the paper's figures, white, at 30 Hz):
  the companion's filter (IMU-driven, with accelerometer bias) has a steady-state
  altitude σ ≈ 0.09 m by its own covariance, correlated over seconds, so a 20 s window
  mean of ±0.07 m is ordinary (measured over seeds 1, 2, 7: window RMS 0.07–0.11 m, the
  max being the entry into the 0.3 m band). ±0.5 m is ≈ 5σ, so the max over a 20 s window is not a coin toss, and
  RMS ≤ 0.2 m (≈ 2σ).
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


def fly_hover(procs, free_udp_ports, tmp_path: Path, noise: str) -> dict[str, np.ndarray]:
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start(
        "sitl-mock", "--vehicles", "1", "--clock", "lockstep", "--noise", noise, "--seed", "7",
        "--api-port-base", str(api), "--api-local-port-base", "0",
        "--gcs-port", str(gcs), "--gcs-local-port-base", "0",
        "--truth-log", str(truth), "--duration-s", "45",
    )
    comp = procs.start(
        "companion", "--connect", f"udpin:127.0.0.1:{api}", "--altitude-m", str(ALT_M),
        "--hold-s", str(HOLD_S + 8.0), "--log-csv", str(tmp_path / "companion.csv"),
        "--tlog", str(tmp_path / "companion.tlog"),
    )
    deadline = time.monotonic() + 240.0  # wall bound; lockstep runs faster than real time
    while time.monotonic() < deadline and mock.poll() is None:
        time.sleep(0.2)
    assert mock.poll() is not None, "sitl-mock did not finish its 45 s of sim time within 240 s wall"
    assert mock.returncode == 0, procs.output(mock)
    comp.wait(timeout=15)
    out, err = procs.output(comp)
    assert "flying" in out, out + err
    assert "Traceback" not in err and "Traceback" not in procs.output(mock)[1]
    return read_truth(truth)


def hold_window(tr: dict[str, np.ndarray], band_m: float = 0.3) -> tuple[np.ndarray, float]:
    """Altitude errors over the 20 s after the vehicle first comes within ``band_m`` of 5 m."""
    alt = -tr["z_m"]
    t = tr["t_s"]
    near = np.nonzero(np.abs(alt - ALT_M) <= band_m)[0]
    assert near.size, f"never within {band_m} m of {ALT_M} m; max altitude {alt.max():.2f} m"
    t0 = t[near[0]]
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
    err, t0 = hold_window(tr)
    assert np.max(np.abs(err)) <= 0.3, f"max altitude error {np.max(np.abs(err)):.3f} m after t={t0:.1f} s"
    horiz = np.hypot(tr["x_m"] - tr["x_m"][0], tr["y_m"] - tr["y_m"][0])
    assert horiz.max() < 0.3, f"drifted {horiz.max():.2f} m horizontally"


def test_hover_5m_paper_noise(procs, free_udp_ports, tmp_path):
    tr = fly_hover(procs, free_udp_ports, tmp_path, "on")
    err, t0 = hold_window(tr)
    assert np.max(np.abs(err)) <= 0.5, f"max altitude error {np.max(np.abs(err)):.3f} m after t={t0:.1f} s"
    assert np.sqrt(np.mean(err**2)) <= 0.2

"""A hostile stream on the companion's vehicle port, mid-hover: real processes, real UDP.

sitl-mock (lockstep) and the companion fly the hover job as in test_skeleton_hover.py.
Once the companion holds its height, this test sends hostile datagrams from another
socket to the companion's UDP port on 127.0.0.1 (fuzz/frames.py, seeded): random bytes,
mutated frames (half with the CRC fixed), random payloads of known messages, and
well-formed frames spoofing the vehicle (sysid 1, compid 1) with NaN/inf fields, zero
quaternions, time 0 or far ahead, position jumps. Bounded: HOSTILE_FRAMES frames in at
most HOSTILE_WALL_S of wall time.

Pass, judged from the mock's truth log and both processes' output: no traceback, the
companion keeps flying (no offboard-loss failsafe in the mock, the companion lands on
its own at the end of the hold and exits 0), it held the height within ALT_TOL_M while
under attack, and it reports the bad input it gated.

Tolerance: ±0.5 m. With noise off the hold is within ±0.3 m (test_skeleton_hover); the
extra 0.2 m allows the bad samples that pass every plausibility check (a spoofed sample
inside the innovation gate, e.g. a LOCAL_POSITION_NED within 3.7 sigma = 3.7 m of the
estimate, moves the estimate by at most its Kalman gain times that).
"""

from __future__ import annotations

import importlib.util
import re
import socket
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
ALT_M = 5.0
ALT_TOL_M = 0.5
HOSTILE_FRAMES = 4000
HOSTILE_WALL_S = 12.0
SEED = 11


def read_truth(path: Path, sysid: int = 1) -> dict[str, np.ndarray]:
    import csv

    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if int(r["sysid"]) == sysid]
    assert rows, f"no truth rows for sysid {sysid} in {path}"
    return {k: np.array([float(r[k]) for r in rows]) for k in ("t_s", "z_m")}


def _frames_module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("fuzz_frames", REPO / "fuzz" / "frames.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _wait_for(path: Path, text: str, proc, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if text in path.read_text(errors="replace"):
            return True
        time.sleep(0.1)
    return False


def test_hostile_datagrams_mid_hover(procs, free_udp_ports, tmp_path):
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start(
        "sitl-mock", "--vehicles", "1", "--clock", "lockstep", "--noise", "off", "--seed", "7",
        "--api-port-base", str(api), "--api-local-port-base", "0",
        "--gcs-port", str(gcs), "--gcs-local-port-base", "0",
        "--truth-log", str(truth), "--duration-s", "60",
    )
    comp = procs.start(
        "companion", "--connect", f"udpin:127.0.0.1:{api}", "--altitude-m", str(ALT_M),
        "--heartbeat-timeout-s", "120",  # a fresh clone's first mock start compiles its numba kernels
        "--hold-s", "30", "--log-csv", str(tmp_path / "companion.csv"),
        "--exit-on-link-loss-s", "3",  # the mock's end (--duration-s) ends the run
    )
    comp_out = tmp_path / "1-companion.stdout"
    assert _wait_for(comp_out, "mission", comp, 120.0), procs.output(comp)

    frames = _frames_module().FrameSource(np.random.default_rng(SEED), sysid=1, compid=1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent, t_first = 0, time.monotonic()
    try:
        while sent < HOSTILE_FRAMES and time.monotonic() - t_first < HOSTILE_WALL_S and comp.poll() is None:
            _, buf = frames.next()
            try:
                sock.sendto(buf, ("127.0.0.1", api))
            except OSError:
                pass
            sent += 1
            if sent % 50 == 0:
                time.sleep(0.05)  # ~1000 frames/s: a flood, but one the loopback buffer holds
    finally:
        sock.close()
    t_last = time.monotonic()

    deadline = time.monotonic() + 240.0
    while time.monotonic() < deadline and mock.poll() is None:
        time.sleep(0.2)
    assert mock.poll() is not None, "sitl-mock did not finish within 240 s wall"
    comp.wait(timeout=15)
    out, err = procs.output(comp)
    mock_out, mock_err = procs.output(mock)
    assert "Traceback" not in err and "Traceback" not in mock_err, err[-3000:]
    assert sent >= 1000, f"only {sent} hostile frames sent before the companion stopped"
    assert "offboard lost" not in mock_out + mock_err, mock_out[-3000:]
    assert comp.returncode == 0, out[-3000:] + err[-3000:]
    # the companion says what it gated
    m = re.search(r"rejected input: (.*)", out)
    assert m is not None, out[-3000:]
    assert "bad_frames" in m.group(1) and "implausible" in m.group(1), m.group(1)
    print(f"{sent} hostile frames in {t_last - t_first:.1f} s wall; companion {m.group(0)}")

    tr = read_truth(truth)
    # the attack lasted (t_last - t_first) wall s; lockstep runs at least as fast as real
    # time here, so judge the whole hold after the attack began: from the companion's
    # hold start to the end of its hold
    import csv

    with (tmp_path / "companion.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] == "mission"]
    assert rows, "no hold rows"
    t0, t1 = float(rows[0]["t_s"]) + 3.0, float(rows[-1]["t_s"])
    win = (tr["t_s"] >= t0) & (tr["t_s"] <= t1)
    err_m = -tr["z_m"][win] - ALT_M
    assert np.max(np.abs(err_m)) <= ALT_TOL_M, f"max altitude error {np.max(np.abs(err_m)):.2f} m in the hold"
    assert t_last > t_first

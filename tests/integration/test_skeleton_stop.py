"""Ctrl-C on a hovering companion: it hands the vehicle to AUTO.LAND and exits cleanly.

Verdict from the mock's truth log: after the interrupt the vehicle descends to the
ground and disarms (PX4 auto-disarms after landing), with no fall: the descent rate stays
within a landing speed (PX4 MPC_LAND_SPEED default 0.7 m/s; 1.5 m/s bound allows the
controller's transient).
"""

from __future__ import annotations

import csv
import re
import signal
import time

import numpy as np
import pytest

pytestmark = pytest.mark.integration


def test_ctrl_c_lands_cleanly(procs, free_udp_ports, tmp_path):
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start(
        "sitl-mock", "--vehicles", "1", "--clock", "lockstep", "--noise", "off", "--speed", "4",
        "--api-port-base", str(api), "--api-local-port-base", "0", "--gcs-port", str(gcs),
        "--gcs-local-port-base", "0", "--truth-log", str(truth), "--duration-s", "45",
    )
    comp = procs.start("companion", "--connect", f"udpin:127.0.0.1:{api}", "--altitude-m", "5")
    deadline = time.monotonic() + 120.0
    t_sim = 0.0
    while time.monotonic() < deadline and comp.poll() is None:
        out, _ = procs.output(comp)
        stamps = [float(m) for m in re.findall(r"t=\s*([0-9.]+)s mission OFFBOARD", out)]
        t_sim = stamps[-1] if stamps else 0.0
        if t_sim >= 14.0:
            break
        time.sleep(0.2)
    assert t_sim >= 14.0, procs.output(comp)
    comp.send_signal(signal.SIGINT)
    rc = comp.wait(timeout=20)
    out, err = procs.output(comp)
    assert rc == 0, out + err
    assert "Traceback" not in err and "AUTO.LAND" in out
    mock.wait(timeout=120)
    assert mock.returncode == 0
    with truth.open() as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t_s"]) for r in rows])
    z = np.array([float(r["z_m"]) for r in rows])
    vz = np.array([float(r["vz_m_s"]) for r in rows])
    armed = np.array([int(float(r["armed"])) for r in rows])
    after = t > t_sim
    assert -z[after][0] > 4.0  # it was hovering when interrupted
    assert -z[-1] < 0.1 and armed[-1] == 0, "not landed and disarmed at the end"
    assert vz[after].max() < 1.5, f"descended at {vz[after].max():.2f} m/s"

"""``sitl-mock --mission``: per-vehicle airframes and the mission-time schedule, end to end.

The real process flies tests/unit/sitl_mock/data/two_airframes.yaml (a 1.0 kg and a 2.6 kg
vehicle, disarmed, falling from 200 m) with mission time t = 0 at sim time 0.2 s, given
either as ``--mission-start-s 0.2`` or as ``--mission-start-utc`` 0.2 s after a fixed
``--utc-epoch``. References, with the mission file read independently by
``mission.model.load_mission``:

- the truth log's fdist/tdist columns are the file's wrenches (NED force, FRD torque)
  exactly on the rows of [start_s + 0.2, start_s + duration_s + 0.2), zero elsewhere;
- the roll rate is Euler's equation for the logged torque, p = tau (t - t0) / Ixx with each
  vehicle's own Ixx (no gyroscopic term with only p non-zero); tolerance: the CSV's six
  decimals;
- the vertical acceleration jumps by the logged force over each vehicle's own mass where
  the wrench switches on and off (Newton); tolerance 1.5 %: air drag, the only other force,
  changes across one 20 ms row by 2 c |v| a dt / m < 1 % of that jump at these speeds;
- MPC_THR_HOVER read over the GCS link with pymavlink is each vehicle's hover throttle,
  m g / (4 T_max) = 1 / thrust_to_weight = 0.5 for airframes given by mass only
  (sitl_mock.plant.airframe.Airframe sizes the rotors for 2:1 thrust to weight).
"""

from __future__ import annotations

import csv
import re
import socket
import time
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav2

from mission.model import load_mission

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

MISSION = Path(__file__).resolve().parents[1] / "unit" / "sitl_mock" / "data" / "two_airframes.yaml"
T_START_US = 200_000
TICK_S = 0.02
PORT_ARGS = ("--api-local-port-base", "0", "--gcs-local-port-base", "0")
DESCRIBE_RE = re.compile(r"utc epoch (\d+\.\d{6}) s, mission t=0 at sim (-?\d+\.\d{6}) s \(utc (\d+\.\d{6}) s\)")


def read_hover_params(sock: socket.socket, sysids: set[int], wall_s: float) -> dict[int, float]:
    """MPC_THR_HOVER of each vehicle on the GCS link (PARAM_REQUEST_READ, re-asked every 0.5 s)."""
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    gcs.robust_parsing = True
    addr: dict[int, tuple] = {}
    got: dict[int, float] = {}
    asked = 0.0
    end = time.monotonic() + wall_s
    sock.settimeout(0.2)
    while time.monotonic() < end and set(got) != sysids:
        try:
            data, src = sock.recvfrom(65535)
        except socket.timeout:
            continue
        for msg in gcs.parse_buffer(data) or []:
            addr.setdefault(msg.get_srcSystem(), src)
            if msg.get_type() == "PARAM_VALUE" and msg.param_id == "MPC_THR_HOVER":
                got[msg.get_srcSystem()] = msg.param_value
        if time.monotonic() - asked > 0.5:
            asked = time.monotonic()
            for sysid, a in addr.items():
                if sysid in sysids and sysid not in got:
                    sock.sendto(mav2.MAVLink_param_request_read_message(
                        sysid, 1, b"MPC_THR_HOVER", -1).pack(gcs), a)
    return got


@pytest.mark.parametrize("start_args,fixed_epoch", [
    (["--mission-start-s", "0.2"], False),
    (["--utc-epoch", "1700000000", "--mission-start-utc", "1700000000.2"], True),
], ids=["start-s", "start-utc"])
def test_airframes_and_shifted_wrench_reach_the_truth(procs, free_udp_ports, tmp_path, start_args, fixed_epoch):
    m = load_mission(MISSION)
    vehicles = {v.sysid: v for v in m.vehicles}
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", gcs))
    before = time.time()
    try:
        mock = procs.start("sitl-mock", "--mission", str(MISSION), *start_args, "--duration-s", "2.0",
                           "--speed", "2", "--noise", "off", "--truth-log", str(truth),
                           "--api-port-base", str(api), "--gcs-port", str(gcs), *PORT_ARGS)
        hover = read_hover_params(sock, set(vehicles), wall_s=30.0)
        mock.wait(timeout=60)
    finally:
        sock.close()
    after = time.time()
    out, err = procs.output(mock)
    assert mock.returncode == 0, err
    assert hover == {1: 0.5, 2: 0.5}

    (epoch, start, start_utc), = DESCRIBE_RE.findall(out.splitlines()[0])
    epoch_us, start_us = int(Decimal(epoch) * 10**6), int(Decimal(start) * 10**6)
    assert start_us == T_START_US
    assert int(Decimal(start_utc) * 10**6) == epoch_us + start_us
    if fixed_epoch:
        assert epoch_us == 1_700_000_000_000_000
    else:
        assert before <= epoch_us / 1e6 <= after  # default: wall-clock UTC at start

    with truth.open() as f:
        rows = list(csv.DictReader(f))
    both, east = m.disturbances.wrenches
    assert both.duration_s is not None and east.duration_s is None
    k_on = round((both.start_s * 1e6 + T_START_US) / 20_000)
    k_off = round(((both.start_s + both.duration_s) * 1e6 + T_START_US) / 20_000)
    k_east = round((east.start_s * 1e6 + T_START_US) / 20_000)
    for sysid, v in vehicles.items():
        r = [row for row in rows if int(row["sysid"]) == sysid]
        t = np.array([float(row["t_s"]) for row in r])
        np.testing.assert_allclose(t, np.arange(len(r)) * TICK_S, atol=5e-4)  # one row per tick
        col = {c: np.array([float(row[c]) for row in r]) for c in r[0]}
        k = np.arange(len(r))
        on = (k >= k_on) & (k < k_off)
        force = np.outer(on, both.force_ned_n) + (np.outer(k >= k_east, east.force_ned_n) if sysid in east.sysids
                                                  else 0.0)
        torque = np.outer(on, both.torque_frd_nm)
        fd = np.column_stack([col["fdist_x_n"], col["fdist_y_n"], col["fdist_z_n"]])
        td = np.column_stack([col["tdist_x_nm"], col["tdist_y_nm"], col["tdist_z_nm"]])
        np.testing.assert_allclose(fd, force, atol=1e-6, err_msg=f"sysid {sysid}")
        np.testing.assert_allclose(td, torque, atol=1e-6, err_msg=f"sysid {sysid}")

        ixx = v.airframe.inertia_kg_m2[0]
        held_s = np.clip(k - k_on, 0, k_off - k_on) * TICK_S
        np.testing.assert_allclose(col["p_rad_s"], both.torque_frd_nm[0] * held_s / ixx, atol=2e-6,
                                   err_msg=f"sysid {sysid}")

        a_z = np.diff(col["vz_m_s"]) / TICK_S  # a_z[j]: over row j -> j + 1
        mass = v.airframe.mass_kg
        jump_on = a_z[k_on] - a_z[k_on - 1]
        jump_off = a_z[k_off] - a_z[k_off - 1]
        assert jump_on == pytest.approx(both.force_ned_n[2] / mass, rel=0.015), sysid
        assert jump_off == pytest.approx(-both.force_ned_n[2] / mass, rel=0.015), sysid

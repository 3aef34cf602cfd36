"""The sitl-mock command line (COMMON.md contract): bad input, clean exits, --mission.

References: the contract in COMMON.md (one clear error line and a non-zero exit on bad
arguments, exit 0 at --duration-s and on SIGINT/SIGTERM after flushing the truth log,
the truth-log header of DESIGN §7, one row per vehicle per 20 ms) and the shipped
mission file, whose start poses are loaded independently with mission.model.
"""

from __future__ import annotations

import csv
import signal
import time

import pytest

from mission.model import load_mission
from sitl_mock.io.truthlog import HEADER

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

PORT_ARGS = ("--api-local-port-base", "0", "--gcs-local-port-base", "0")


@pytest.mark.parametrize("args,needle", [
    (["--vehicles", "0"], "--vehicles must be 1..250"),
    (["--physics-hz", "333"], "--physics-hz 333 must be a positive multiple of 50 Hz"),
    (["--speed", "0"], "--speed must be > 0"),
    (["--start-ned", "1,2"], "--start-ned '1,2'"),
    (["--vehicles", "2", "--start-ned", "0,0,0"], "1 --start-ned for 2 vehicle(s)"),
    (["--param", "NOPE=1"], "unknown parameter 'NOPE'"),
    (["--param", "COM_OBL_RC_ACT=1.5"], "COM_OBL_RC_ACT needs an integer"),
    (["--lockstep-wait-clients", "1"], "--lockstep-wait-clients needs --clock lockstep"),
    (["--mission", "/nonexistent.yaml"], "/nonexistent.yaml"),
    (["--clock", "sometimes"], "invalid choice: 'sometimes'"),
    (["--utc-epoch", "yesterday"], "--utc-epoch 'yesterday'"),
    (["--mission", "missions/headon_2.yaml", "--mission-start-s", "1", "--mission-start-utc", "1700000001"],
     "give --mission-start-s or --mission-start-utc, not both"),
])
def test_bad_arguments_give_one_line(procs, args, needle):
    r = procs.run("sitl-mock", *args, *PORT_ARGS, timeout_s=30)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sitl-mock: error: "), r.stderr
    assert needle in lines[0]
    assert "Traceback" not in r.stderr


def test_port_in_use_is_one_line(procs, free_udp_ports):
    import socket

    (port,) = free_udp_ports(1)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    try:
        r = procs.run("sitl-mock", "--api-local-port-base", str(port), "--gcs-local-port-base", "0",
                      timeout_s=30)
    finally:
        s.close()
    assert r.returncode == 3
    assert len(r.stderr.strip().splitlines()) == 1 and f"127.0.0.1:{port}" in r.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_exits_cleanly_and_flushes(procs, free_udp_ports, tmp_path, sig):
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start("sitl-mock", "--vehicles", "2", "--api-port-base", str(api),
                       "--gcs-port", str(gcs), "--truth-log", str(truth), *PORT_ARGS)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not (truth.exists() and truth.stat().st_size > 500):
        time.sleep(0.1)
    mock.send_signal(sig)
    mock.wait(timeout=10)
    out, err = procs.output(mock)
    assert mock.returncode == 0 and "Traceback" not in err, err
    assert out.splitlines()[0].startswith("sitl-mock: 2 vehicle(s)")
    rows = truth.read_text().splitlines()
    assert rows[0] == HEADER
    last_t = float(rows[-1].split(",")[0])
    assert len(rows) - 1 == 2 * (round(last_t / 0.02) + 1)  # every tick, both vehicles, nothing lost


def test_mission_file_sets_vehicles_and_start_poses(procs, free_udp_ports, tmp_path):
    path = "missions/aerial_filming.yaml"
    mission = load_mission(path)
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    r = procs.run("sitl-mock", "--mission", path, "--duration-s", "0.2", "--speed", "50",
                  "--api-port-base", str(api), "--gcs-port", str(gcs), "--truth-log", str(truth),
                  *PORT_ARGS, timeout_s=60)
    assert r.returncode == 0, r.stderr
    assert f"{len(mission.vehicles)} vehicle(s)" in r.stdout
    with truth.open() as f:
        first = {int(row["sysid"]): row for row in csv.DictReader(f) if float(row["t_s"]) == 0.0}
    assert sorted(first) == sorted(v.sysid for v in mission.vehicles)
    for v in mission.vehicles:
        row = first[v.sysid]
        got = (float(row["x_m"]), float(row["y_m"]), float(row["z_m"]))
        assert got == pytest.approx(v.start_ned, abs=1e-6)  # CSV keeps 6 decimals


def test_hostile_input_is_counted_and_the_vehicle_still_answers(procs, free_udp_ports):
    """Garbage, truncated and corrupted datagrams at the API port (PX4 never dies of input):
    the mock keeps running, still answers a PARAM_REQUEST_READ, and reports its drops."""
    import random
    import socket

    from pymavlink.dialects.v20 import common as mav2

    api, gcs = free_udp_ports(2)
    mock = procs.start("sitl-mock", "--vehicles", "1", "--speed", "5", "--duration-s", "60",
                       "--api-port-base", str(api), "--gcs-port", str(gcs), *PORT_ARGS)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", api))
    sock.settimeout(20.0)
    try:
        _, vehicle = sock.recvfrom(65535)
        rng = random.Random(7)
        gcs_mav = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
        good = mav2.MAVLink_param_request_read_message(1, 1, b"MPC_THR_HOVER", -1).pack(gcs_mav)
        for _ in range(2000):
            b = bytearray(good)
            kind = rng.randrange(4)
            if kind == 0:
                b = bytearray(rng.randrange(256) for _ in range(rng.randrange(1, 200)))
            elif kind == 1:
                b = b[: rng.randrange(1, len(b))]
            elif kind == 2:
                b[rng.randrange(len(b))] ^= 1 + rng.randrange(255)
            else:
                b = b + bytes(rng.randrange(256) for _ in range(5))
            sock.sendto(bytes(b), vehicle)
        sock.sendto(good, vehicle)
        value = None
        for _ in range(5000):
            data, _ = sock.recvfrom(65535)
            for msg in gcs_mav.parse_buffer(data) or []:
                if msg.get_type() == "PARAM_VALUE" and msg.param_id == "MPC_THR_HOVER":
                    value = msg.param_value
            if value is not None:
                break
        assert value == pytest.approx(0.5)
    finally:
        sock.close()
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    out, err = procs.output(mock)
    assert mock.returncode == 0 and "Traceback" not in err, err
    summary = out.strip().splitlines()[-1]
    for reason in ("garbage", "bad_crc", "truncated"):
        assert reason in summary, summary

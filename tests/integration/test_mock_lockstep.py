"""Lockstep runs of the real ``sitl-mock`` are reproducible for a seed.

A scripted lockstep client (pymavlink, sysid 1 / compid 191, the COMMON.md contract)
answers every ATTITUDE_QUATERNION with one SET_ATTITUDE_TARGET stamped with its
time_boot_ms. Its thrust closes a loop on the published, noisy LOCAL_POSITION_NED, so
the truth depends on the sensor noise and therefore on the seed. Reference: byte
equality of the truth logs for the same seed (nothing else may differ: the clock is
lockstep and the start is held by --lockstep-wait-clients until the client registered);
a different seed must give a different log, which shows the comparison can fail.
"""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav2

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

SIM_S = 8.0
ALT_REF_M = 2.0


def lockstep_client(port: int, wall_limit_s: float) -> int:
    """Fly the scripted sequence until the mock stops sending; returns ticks answered."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(20.0)  # the mock process may still be starting
    mav = mav2.MAVLink(None, srcSystem=1, srcComponent=191)
    mav.robust_parsing = True
    z, vz = 0.0, 0.0
    sent_mode = sent_arm = False
    answered = 0
    end = time.monotonic() + wall_limit_s
    for _ in range(200_000):
        if time.monotonic() > end:
            break
        try:
            data, addr = sock.recvfrom(65535)
        except socket.timeout:
            break  # the mock finished its duration
        sock.settimeout(1.0)
        for msg in mav.parse_buffer(data) or []:
            mtype = msg.get_type()
            if mtype == "LOCAL_POSITION_NED":
                z, vz = msg.z, msg.vz
            elif mtype == "ATTITUDE_QUATERNION":
                t = msg.time_boot_ms / 1000.0
                out = []
                if t >= 1.2 and not sent_mode:
                    out.append(mav2.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
                    sent_mode = True
                elif t >= 1.4 and not sent_arm:
                    out.append(mav2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
                    sent_arm = True
                thrust = min(0.9, max(0.1, 0.5 + 0.08 * (z + ALT_REF_M) + 0.1 * vz)) if t > 1.4 else 0.0
                pitch = 0.05 * math.sin(0.5 * t)
                q = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
                out.append(mav2.MAVLink_set_attitude_target_message(
                    msg.time_boot_ms, 1, 1, 7, q, 0.0, 0.0, 0.0, thrust))
                for m in out:
                    sock.sendto(m.pack(mav), addr)
                answered += 1
    sock.close()
    return answered


def run(procs, free_udp_ports, tmp_path: Path, seed: int, tag: str) -> bytes:
    api, gcs = free_udp_ports(2)
    truth = tmp_path / f"truth-{tag}.csv"
    mock = procs.start(
        "sitl-mock", "--vehicles", "1", "--clock", "lockstep", "--lockstep-wait-clients", "1",
        "--lockstep-timeout-s", "5", "--seed", str(seed), "--noise", "on",
        "--duration-s", str(SIM_S), "--api-port-base", str(api), "--api-local-port-base", "0",
        "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth))
    answered = lockstep_client(api, wall_limit_s=120.0)
    mock.wait(timeout=30)
    assert mock.returncode == 0, procs.output(mock)
    out, _ = procs.output(mock)
    assert "lockstep drops 0" in out, out
    assert answered >= SIM_S * 50, f"client answered only {answered} ticks"
    return truth.read_bytes()


def test_same_seed_same_truth_log(procs, free_udp_ports, tmp_path):
    a = run(procs, free_udp_ports, tmp_path, seed=5, tag="a")
    b = run(procs, free_udp_ports, tmp_path, seed=5, tag="b")
    c = run(procs, free_udp_ports, tmp_path, seed=6, tag="c")
    lines = a.decode().splitlines()
    assert len(lines) == 1 + int(SIM_S * 50) + 1  # header + one row per 20 ms incl. t = 0
    alt_end = -float(lines[-1].split(",")[4])
    assert alt_end > 0.5, "the scripted flight never left the ground"
    assert a == b, "same seed, different truth log"
    assert a != c, "a different seed gave the same truth log: the seed reaches nothing"


def test_silent_client_is_dropped_and_the_world_goes_on(procs, free_udp_ports, tmp_path):
    """A lockstep client that stops answering holds the clock for one --lockstep-timeout-s,
    then is dropped (COMMON.md); the world then runs on at --speed to --duration-s."""
    api, gcs = free_udp_ports(2)
    mock = procs.start(
        "sitl-mock", "--vehicles", "1", "--clock", "lockstep", "--lockstep-timeout-s", "0.3",
        "--speed", "5", "--duration-s", "4", "--api-port-base", str(api),
        "--api-local-port-base", "0", "--gcs-port", str(gcs), "--gcs-local-port-base", "0")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", api))
    sock.settimeout(20.0)
    mav = mav2.MAVLink(None, srcSystem=1, srcComponent=191)
    answered_ms: list[int] = []
    try:
        for _ in range(10_000):
            data, addr = sock.recvfrom(65535)
            for msg in mav.parse_buffer(data) or []:
                if msg.get_type() == "ATTITUDE_QUATERNION":
                    sock.sendto(mav2.MAVLink_set_attitude_target_message(
                        msg.time_boot_ms, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.0).pack(mav), addr)
                    answered_ms.append(msg.time_boot_ms)
            if answered_ms and answered_ms[-1] >= 1000:
                break  # go silent after 1 s of sim time
    finally:
        sock.close()
    mock.wait(timeout=30)
    out, err = procs.output(mock)
    assert mock.returncode == 0, err
    assert "stopped at t=4.00 s sim" in out and "lockstep drops 1" in out, out
    assert answered_ms == sorted(answered_ms) and len(answered_ms) >= 40

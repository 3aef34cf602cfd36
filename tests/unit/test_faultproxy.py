"""The fault proxy's pure part (tests/faults/faultproxy.py): frames split as pymavlink packs
them, stamps read in the vehicle's and the swarm's clocks, faults by window, sysid, msgid
and direction; and one real process on loopback. Reference: pymavlink's own encoder (the
frames), the binomial law (a seeded drop rate)."""

from __future__ import annotations

import importlib.util
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from mission.fly import consecutive_free_ports  # noqa: E402

PATH = Path(__file__).resolve().parents[1] / "faults" / "faultproxy.py"
_spec = importlib.util.spec_from_file_location("faultproxy", PATH)
assert _spec is not None and _spec.loader is not None
fp = importlib.util.module_from_spec(_spec)
sys.modules["faultproxy"] = fp  # dataclasses resolve the module by name
_spec.loader.exec_module(fp)


def _mav(sysid: int) -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)


def _att_q(sysid: int, t_ms: int) -> bytes:
    return mavlink.MAVLink_attitude_quaternion_message(t_ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(_mav(sysid))


def _odometry(sysid: int, utc_s: float) -> bytes:
    nan = math.nan
    return mavlink.MAVLink_odometry_message(int(utc_s * 1e6), 1, 12, 1.0, 2.0, -3.0, [1.0, 0, 0, 0], 0.0, 0.0, 0.0,
                                            nan, nan, nan, [nan] * 21, [nan] * 21, 0, 0, 100).pack(_mav(sysid))


def test_frames_split_and_stamps_read_as_pymavlink_packs_them():
    a, b = _att_q(3, 12_345), _odometry(2, 1.8e9 + 0.25)
    frames = fp.split_frames(a + b)
    assert [f.raw for f in frames] == [a, b]
    assert [(f.sysid, f.msgid) for f in frames] == [(3, 31), (2, 331)]
    assert fp.stamp_s(frames[0], "boot") == pytest.approx(12.345)
    assert fp.stamp_s(frames[1], "utc") == pytest.approx(1.8e9 + 0.25, abs=1e-6)
    assert fp.stamp_s(frames[0], "utc") is None and fp.stamp_s(frames[1], "boot") is None
    assert fp.split_frames(a[:-1]) is None and fp.split_frames(b"\x00garbage") is None


def test_blackout_by_window_sysid_msgid_and_direction():
    px = fp.Proxy([fp.parse_fault("drop=1,from=10,to=12,sysid=3,msgid=31,dir=down")], clock="boot")
    # before, in and after the window, in the traffic's own clock
    assert px.judge(_att_q(3, 9_980), "down", 0.0)[0]
    assert px.judge(_att_q(3, 10_000), "down", 0.0)[0] == b""
    assert px.judge(_att_q(2, 10_020), "down", 0.0)[0]  # another sysid
    assert px.judge(_att_q(3, 10_040), "up", 0.0)[0]  # the other direction
    assert px.judge(_att_q(3, 12_000), "down", 0.0)[0]  # the window is [from, to)
    f = px.faults[0]
    assert (f.seen, f.dropped, f.first_s, f.last_s) == (1, 1, 10.0, 10.0)
    # a datagram of two frames: only the one the fault names is cut out
    kept, _ = px.judge(_att_q(2, 12_020) + _att_q(3, 12_020), "down", 0.0)
    assert fp.split_frames(kept)[0].sysid == 2


def test_seeded_drop_rate_and_delay():
    import random

    px = fp.Proxy([fp.parse_fault("drop=0.3,delay=0.2")], clock="utc", rng=random.Random(5))
    n, lost = 4000, 0
    for k in range(n):
        data, delay = px.judge(_odometry(1, 1.8e9 + 0.04 * k), "relay", 0.0)
        lost += data == b""
        assert data == b"" or delay == pytest.approx(0.2)
    assert abs(lost - 0.3 * n) <= 4 * math.sqrt(n * 0.3 * 0.7)  # binomial, 4 sigma
    assert px.now_s == pytest.approx(1.8e9 + 0.04 * (n - 1), abs=1e-6)


@pytest.mark.parametrize("spec", ["drop=2", "delay=-1", "from=5,to=1", "dir=sideways", "bogus=1", "drop=x"])
def test_bad_fault_specs_are_refused(spec):
    with pytest.raises(ValueError, match="--fault"):
        fp.parse_fault(spec)


def test_pipe_forwards_both_ways_and_blacks_out_in_vehicle_time(tmp_path):
    listen, forward = consecutive_free_ports(1), consecutive_free_ports(1)
    stats = tmp_path / "stats.json"
    proc = subprocess.Popen([sys.executable, str(PATH), "--pipe", f"{listen}:{forward}", "--clock", "boot",
                             "--fault", "drop=1,from=5,to=6", "--stats", str(stats), "--max-wall-s", "30"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    vehicle, companion = socket.socket(socket.AF_INET, socket.SOCK_DGRAM), socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        companion.bind(("127.0.0.1", forward))
        companion.settimeout(2.0)
        vehicle.settimeout(2.0)
        time.sleep(0.5)
        got = []
        for t_ms in (4_900, 5_000, 5_500, 6_000):
            vehicle.sendto(_att_q(1, t_ms), ("127.0.0.1", listen))
            try:
                data, proxy_addr = companion.recvfrom(4096)
                got.append(fp.split_frames(data)[0].payload[:4])
            except socket.timeout:
                got.append(None)
        assert [g is not None for g in got] == [True, False, False, True]
        companion.sendto(b"\xfd" + bytes(11), proxy_addr)  # the answer goes back to the vehicle's address
        assert vehicle.recvfrom(4096)[0] == b"\xfd" + bytes(11)
    finally:
        proc.send_signal(2)
        proc.wait(timeout=10)
        vehicle.close()
        companion.close()
    assert '"dropped": 2' in stats.read_text()

"""MAVLink 2 signing with real processes over UDP: ``sitl-mock --signing-key FILE`` and a
plain pymavlink GCS (``mavfile.setup_signing``; pymavlink both signs what the GCS sends and
checks what the mock sends, independently of our guard).

References: the MAVLink signing spec (a receiver with a key accepts only correctly signed
frames whose timestamp is newer than the last of their (link id, sysid, compid) stream)
and PX4's mavlink_sign_control.cpp (with a key set only HEARTBEAT and RADIO_STATUS pass
unsigned; COMMAND_LONG is not among them). The verdicts are the vehicle's own answers:
COMMAND_ACK or none, and the armed flag of its signed HEARTBEATs; the mock's stop summary
must count each refused frame by kind, exactly as many as the GCS sent of each.
"""

from __future__ import annotations

import os
import re
import stat
import signal
import time
from pathlib import Path

import numpy as np

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

KEY = bytes(range(101, 133))
OTHER_KEY = bytes(range(1, 33))
NAN = float("nan")


def arm_frame(mav, arm: bool) -> bytes:  # type: ignore[no-untyped-def]
    """COMMAND_LONG arm/disarm for vehicle 1 packed (and, with signing set up, signed) by ``mav``."""
    msg = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, float(arm), *[NAN] * 6)
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf


def wait_for(conn, pred, timeout_s: float):  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout_s
    for _ in range(100_000):
        left = end - time.monotonic()
        if left <= 0:
            return None
        m = conn.recv_match(blocking=True, timeout=min(left, 0.1))
        if m is not None and m.get_srcSystem() == 1 and m.get_srcComponent() == 1 and pred(m):
            return m
    return None


def ack_for(conn, timeout_s: float = 2.0):  # type: ignore[no-untyped-def]
    return wait_for(conn, lambda m: m.get_type() == "COMMAND_ACK"
                    and m.command == M.MAV_CMD_COMPONENT_ARM_DISARM, timeout_s)


def armed(conn) -> bool:  # type: ignore[no-untyped-def]
    hb = wait_for(conn, lambda m: m.get_type() == "HEARTBEAT", 3.0)
    assert hb is not None, "no signed heartbeat from the vehicle"
    return bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def test_unsigned_arm_refused_signed_accepted_replay_refused(procs, free_udp_ports, tmp_path: Path):
    api, gcs = free_udp_ports(2)
    key_file = tmp_path / "key.bin"
    key_file.write_bytes(KEY)
    truth = tmp_path / "truth.csv"
    mock = procs.start("sitl-mock", "--vehicles", "1", "--noise", "off", "--duration-s", "300",
                       "--api-port-base", str(api), "--api-local-port-base", "0",
                       "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth),
                       "--signing-key", str(key_file))
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs}", source_system=255, source_component=190)
    conn.auto_mavlink_version(b"\xfd")  # MAVLink 2 from the start (a later switch would drop the signing state)
    conn.setup_signing(KEY, sign_outgoing=True, link_id=3)  # before anything is sent: all GCS traffic signed
    unsigned = M.MAVLink(None, srcSystem=255, srcComponent=190)
    forger = M.MAVLink(None, srcSystem=255, srcComponent=190)
    forger.signing.secret_key, forger.signing.sign_outgoing = OTHER_KEY, True
    forger.signing.link_id, forger.signing.timestamp = 3, conn.mav.signing.timestamp + 10**7  # newer, wrong key
    try:
        assert wait_for(conn, lambda m: m.get_type() == "HEARTBEAT", 60.0) is not None, \
            "no heartbeat that pymavlink accepts as signed with the key"
        assert not armed(conn)

        conn.write(arm_frame(unsigned, True))
        assert ack_for(conn) is None, "an unsigned arm was answered"
        conn.write(arm_frame(forger, True))
        assert ack_for(conn) is None, "an arm signed with another key was answered"
        assert not armed(conn)

        accepted = None
        for _ in range(20):  # until the vehicle is ready to arm (pre-arm checks)
            frame = arm_frame(conn.mav, True)
            conn.write(frame)
            ack = ack_for(conn, 3.0)
            assert ack is not None, "a signed arm got no answer"
            if ack.result == M.MAV_RESULT_ACCEPTED:
                accepted = frame
                break
            time.sleep(0.5)
        assert accepted is not None, "the signed arm was never accepted"
        assert wait_for(conn, lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED,
                        3.0) is not None

        conn.write(arm_frame(conn.mav, False))
        ack = ack_for(conn, 3.0)
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED, ack
        assert wait_for(conn, lambda m: m.get_type() == "HEARTBEAT"
                        and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 3.0) is not None

        conn.write(accepted)  # the same signed bytes again: a replay
        assert ack_for(conn) is None, "a replayed signed arm was answered"
        assert not armed(conn)
    finally:
        conn.close()
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=20)
    out, err = procs.output(mock)
    assert mock.returncode == 0, out + err
    summary = next(line for line in out.splitlines() if "stopped at" in line)
    dropped = dict((k, int(v)) for k, v in re.findall(r"(\w+) (\d+)", summary.split("dropped input:")[1]))
    assert (dropped.get("unsigned"), dropped.get("bad_signature"), dropped.get("replay")) == (1, 1, 1), summary
    assert "signing on" in out
    for text in (out, err, truth.read_text()):
        assert KEY.hex() not in text and KEY.hex().upper() not in text


@pytest.mark.slow
def test_signed_companion_hovers_and_the_key_is_nowhere(procs, free_udp_ports, tmp_path: Path):
    """The walking skeleton's hover with both ends signed: the companion arms, takes off and
    holds 5 m (the truth log; test_skeleton_hover's band). The key, given as a file, is not
    in either process's /proc/<pid>/cmdline while they fly, nor in the truth log, the
    companion's tlog and CSV or either process's output; the companion refused nothing."""
    from tests.integration.test_skeleton_hover import ALT_M, fly_hover, hold_start_s, hold_window

    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.hex() + "\n")
    needles = (KEY.hex().encode(), KEY.hex().upper().encode(), KEY)
    cmdlines: list[bytes] = []

    def watch(*running) -> None:  # type: ignore[no-untyped-def]
        for p in running:
            try:
                line = Path(f"/proc/{p.pid}/cmdline").read_bytes()
            except OSError:
                continue
            if line:  # empty once the process has exited (a zombie until reaped)
                cmdlines.append(line)

    tr = fly_hover(procs, free_udp_ports, tmp_path, "off", mock_args=("--signing-key", str(key_file)),
                   companion_args=("--signing-key", str(key_file)), watch=watch)
    err, _ = hold_window(tr, hold_start_s(tmp_path / "companion.csv"))
    assert np.max(np.abs(err)) <= 0.3, f"max altitude error {np.max(np.abs(err)):.3f} m from {ALT_M} m"
    assert cmdlines and all(str(key_file).encode() in c for c in cmdlines)
    files = [tmp_path / "truth.csv", tmp_path / "companion.tlog", tmp_path / "companion.csv",
             *tmp_path.glob("*.stdout"), *tmp_path.glob("*.stderr")]
    for blob in [*cmdlines, *(f.read_bytes() for f in files)]:
        assert not any(n in blob for n in needles)
    comp_out = next(f for f in tmp_path.glob("*-companion.stdout")).read_text()
    assert "signing on" in comp_out
    rejected = next(ln for ln in comp_out.splitlines() if "rejected input:" in ln)
    assert "link_unsigned 0" in rejected and "link_bad_signature 0" in rejected and "link_replay 0" in rejected
    # the tlog's frames are signed: pymavlink reads them back and sees the signature flag
    from pymavlink.dialects.v20 import common as v2
    rx = v2.MAVLink(None)
    rx.signing.secret_key = KEY
    raw = (tmp_path / "companion.tlog").read_bytes()
    assert raw[8] == 0xFD and raw[10] & 0x01, "the first tlog record is not a signed MAVLink 2 frame"
    first = rx.decode(bytearray(raw[8:8 + 10 + raw[9] + 2 + 13]))  # header, payload, CRC, signature
    assert first.get_signed()


def _children(pid: int) -> list[int]:
    """Direct children of ``pid`` (every thread's), from /proc."""
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            continue
    return out


@pytest.mark.slow
def test_mission_fly_gives_its_processes_a_key_file_never_the_key(tmp_path: Path):
    """``mission fly --sitl --signing-key HEX`` on the two-vehicle head-on mission, cut short
    (16 s of sim time: long enough for the signed upload and both companions to find their
    signed vehicles, download their schedules and start on the bus). While it runs, every
    process it starts (sitl-mock, mission upload, the companions) carries ``--signing-key``
    with the path of one 0600 file and no process's /proc/<pid>/cmdline holds the key; after
    it, the file is gone and no log, tlog or CSV of the run holds the key."""
    import subprocess
    import sys

    key_hex = bytes(range(60, 92)).hex()
    out = tmp_path / "run"
    repo = Path(__file__).resolve().parents[2]
    mission_bin = Path(sys.executable).with_name("mission")
    fly = subprocess.Popen([str(mission_bin), "fly", str(repo / "missions" / "headon_2.yaml"), "--sitl",
                            "--out", str(out), "--duration-s", "16", "--signing-key", key_hex],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=repo)
    seen: dict[int, bytes] = {}
    modes: dict[str, int] = {}
    deadline = time.monotonic() + 400.0
    while fly.poll() is None and time.monotonic() < deadline:
        stack = _children(fly.pid)
        while stack:
            pid = stack.pop()
            stack += _children(pid)
            try:
                line = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            if line:
                seen[pid] = line
                args = line.split(b"\0")
                if b"--signing-key" in args:
                    path = args[args.index(b"--signing-key") + 1].decode()
                    try:
                        modes[path] = stat.S_IMODE(os.stat(path).st_mode)
                    except OSError:
                        pass
        time.sleep(0.2)
    if fly.poll() is None:
        fly.kill()
    stdout, stderr = fly.communicate(timeout=30)
    assert b"Traceback" not in stderr, stderr.decode()[-2000:]
    for script, module in ((b"sitl-mock", b"sitl_mock.cli"), (b"companion", b"companion.cli")):
        assert any(script in c or module in c for c in seen.values()), f"{script!r} was not seen running"
    for line in seen.values():
        assert key_hex.encode() not in line.lower()
    signed = [c for c in seen.values() if b"--signing-key" in c.split(b"\0")]
    assert len(signed) >= 3, "sitl-mock, the upload and two companions all take the key file"
    assert len(modes) == 1 and set(modes.values()) == {0o600}, modes
    (key_path,) = modes
    assert not Path(key_path).exists()
    upload = (out / "upload.log").read_text()
    assert upload.count("verified by download") == 2, upload  # signed mission traffic both ways
    for f in out.iterdir():
        if f.is_file():
            assert key_hex.encode() not in f.read_bytes().lower(), f
    for s in (1, 2):
        log = (out / f"companion_{s}.log").read_text()
        assert "signing on" in log and f"vehicle sysid {s} found" in log, log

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


KEY_HEX = bytes(range(60, 92)).hex()


class SignedFly:
    """``mission fly --sitl --signing-key HEX`` on the head-on mission as a real process, its
    temporary directory (TMPDIR) a private one, watched from /proc every 0.2 s: the command
    line of every process below it, where each one's ``--signing-key`` path leads
    (/proc/<pid>/fd/N for /dev/fd/N) and with what mode, and what the private TMPDIR holds."""

    def __init__(self, tmp_path: Path, duration_s: float) -> None:
        import subprocess
        import sys

        self.out = tmp_path / "run"
        self.tmp = tmp_path / "tmp"
        self.tmp.mkdir()
        repo = Path(__file__).resolve().parents[2]
        mission_bin = Path(sys.executable).with_name("mission")
        self.proc = subprocess.Popen([str(mission_bin), "fly", str(repo / "missions" / "headon_2.yaml"), "--sitl",
                                      "--out", str(self.out), "--duration-s", f"{duration_s:g}", "--signing-key", KEY_HEX],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=repo,
                                     env={**os.environ, "TMPDIR": str(self.tmp)})
        self.cmdlines: dict[int, bytes] = {}
        self.key_paths: dict[int, str] = {}  # pid -> its --signing-key argument
        self.targets: dict[int, tuple[str, int]] = {}  # pid -> (where the key path leads, its mode)
        self.tmp_seen: set[str] = set()

    def watch_once(self) -> None:
        stack = _children(self.proc.pid)
        while stack:
            pid = stack.pop()
            stack += _children(pid)
            try:
                line = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            if not line:
                continue
            self.cmdlines[pid] = line
            args = line.split(b"\0")
            if b"--signing-key" in args:
                path = args[args.index(b"--signing-key") + 1].decode()
                self.key_paths[pid] = path
                seen = f"/proc/{pid}/fd/{path.rsplit('/', 1)[1]}" if path.startswith("/dev/fd/") else path
                try:
                    self.targets[pid] = (os.readlink(seen) if seen.startswith("/proc/") else seen,
                                         stat.S_IMODE(os.stat(seen).st_mode))
                except OSError:
                    pass
        self.tmp_seen.update(p.name for p in self.tmp.iterdir())

    def companions_flying(self) -> bool:
        logs = [self.out / f"companion_{s}.log" for s in (1, 2)]
        return all(f.exists() and "vehicle sysid" in f.read_text(errors="replace") for f in logs)

    def descendants(self) -> list[int]:
        """The processes seen below the runner that still run (same pid, same command line)."""
        alive = []
        for pid, line in self.cmdlines.items():
            try:
                if Path(f"/proc/{pid}/cmdline").read_bytes() == line:
                    alive.append(pid)
            except OSError:
                pass
        return alive

    def check_no_key_anywhere(self) -> None:
        for line in self.cmdlines.values():
            assert KEY_HEX.encode() not in line.lower()
        for f in self.out.iterdir():
            if f.is_file():
                assert KEY_HEX.encode() not in f.read_bytes().lower(), f


@pytest.mark.slow
def test_mission_fly_gives_its_processes_the_key_by_descriptor_never_a_file(tmp_path: Path):
    """``mission fly --sitl --signing-key HEX``, cut short (16 s of sim time: long enough for
    the signed upload and both companions to find their signed vehicles, download their
    schedules and start on the bus). While it runs, every process it starts (sitl-mock,
    mission upload, the companions) carries ``--signing-key /dev/fd/N``, a descriptor that
    leads to the run's one in-memory file (``memfd:``, 0600), never a path on disk, and no
    process's /proc/<pid>/cmdline holds the key; the temporary directory stays empty, and
    no log, tlog or CSV of the run holds the key."""
    run = SignedFly(tmp_path, 16.0)
    deadline = time.monotonic() + 400.0
    while run.proc.poll() is None and time.monotonic() < deadline:
        run.watch_once()
        time.sleep(0.2)
    if run.proc.poll() is None:
        run.proc.kill()
    stdout, stderr = run.proc.communicate(timeout=30)
    assert b"Traceback" not in stderr, stderr.decode()[-2000:]
    for script, module in ((b"sitl-mock", b"sitl_mock.cli"), (b"companion", b"companion.cli")):
        assert any(script in c or module in c for c in run.cmdlines.values()), f"{script!r} was not seen running"
    assert len(run.key_paths) >= 3, "sitl-mock, the upload and two companions all take the key"
    assert all(p.startswith("/dev/fd/") for p in run.key_paths.values()), run.key_paths
    assert run.targets and {t for t, _ in run.targets.values()} == {"/memfd:swarmnav-key (deleted)"}, run.targets
    assert {m for _, m in run.targets.values()} == {0o600}
    assert run.tmp_seen == set() and list(run.tmp.iterdir()) == []
    run.check_no_key_anywhere()
    upload = (run.out / "upload.log").read_text()
    assert upload.count("verified by download") == 2, upload  # signed mission traffic both ways
    for s in (1, 2):
        log = (run.out / f"companion_{s}.log").read_text()
        assert "signing on" in log and f"vehicle sysid {s} found" in log, log


@pytest.mark.slow
def test_mission_fly_killed_leaves_no_key_behind(tmp_path: Path):
    """``mission fly --sitl --signing-key HEX`` SIGKILLed once both companions have found
    their vehicles: nothing of the key is on disk (the private TMPDIR empty while it ran,
    after the kill and after its orphaned children are stopped; before, the runner wrote a
    temporary key file there that a SIGKILL left behind). The orphans go on flying signed
    (they read the key at start and hold the descriptor) until they are stopped here, by
    their own ids; no file of the run holds the key."""
    run = SignedFly(tmp_path, 300.0)
    deadline = time.monotonic() + 300.0
    try:
        while run.proc.poll() is None and time.monotonic() < deadline and not run.companions_flying():
            run.watch_once()
            time.sleep(0.2)
        assert run.proc.poll() is None and run.companions_flying(), "the run never got its companions flying"
        run.watch_once()
        run.proc.send_signal(signal.SIGKILL)
        run.proc.wait(timeout=10)
        time.sleep(1.0)
        orphans = run.descendants()
        assert len(orphans) >= 3, f"sitl-mock and two companions should outlive the runner: {orphans}"
        assert list(run.tmp.iterdir()) == [] and run.tmp_seen == set()
        for pid in orphans:  # each still holds the in-memory key, nothing else does
            path = run.key_paths.get(pid)
            if path is not None:
                assert os.readlink(f"/proc/{pid}/fd/{path.rsplit('/', 1)[1]}") == "/memfd:swarmnav-key (deleted)"
    finally:
        for pid in run.descendants():  # each child leads its own process group (start_new_session)
            try:
                os.killpg(pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        end = time.monotonic() + 15.0
        while run.descendants() and time.monotonic() < end:
            time.sleep(0.2)
        for pid in run.descendants():
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if run.proc.poll() is None:
            run.proc.kill()
        run.proc.communicate(timeout=30)
    assert list(run.tmp.iterdir()) == []
    run.check_no_key_anywhere()

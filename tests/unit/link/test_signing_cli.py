"""``--signing-key FILE|HEX`` on every command line: a bad key is one clear line on stderr
and exit 2, before any socket opens, never a traceback and never the argument echoed; a
HEX key given to ``mission fly`` reaches the processes it starts as an inherited descriptor
of an in-memory file, never a file on disk (the children's command lines carry /dev/fd/N,
never the key; tests/integration/test_signed_link.py runs it for real, SIGKILL included).
Reference: the commands' documented exit codes (sitl_mock.cli, companion.cli, mission.cli)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
MISSION = str(REPO / "missions" / "headon_2.yaml")
KEY = bytes(range(50, 82))
BAD = "ab" * 31  # 62 hex digits: one byte short


def _one_line_exit_2(rc: int, err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert BAD not in err
    return lines[0]


def test_sitl_mock_bad_key(capsys):
    from sitl_mock.cli import main
    line = _one_line_exit_2(main(["--signing-key", BAD]), capsys.readouterr().err)
    assert line.startswith("sitl-mock: error: --signing-key")


def test_companion_bad_key(capsys, tmp_path):
    from companion.cli import main
    bad = tmp_path / "short.key"
    bad.write_bytes(KEY[:16])
    line = _one_line_exit_2(main(["--signing-key", str(bad)]), capsys.readouterr().err)
    assert str(bad) in line and "32 raw bytes" in line


@pytest.mark.parametrize("argv", [
    ["upload", MISSION, "--connect", "udpin:127.0.0.1:1", "--signing-key", BAD],
    ["download", "--vehicle", "1", "--connect", "udpin:127.0.0.1:1", "--signing-key", BAD],
    ["fly", MISSION, "--sitl", "--out", "OUT", "--signing-key", BAD],
])
def test_mission_bad_key(capsys, tmp_path, argv):
    from mission.cli import main
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    line = _one_line_exit_2(main(argv), capsys.readouterr().err)
    assert "--signing-key" in line


def test_mission_fly_hands_fly_sitl_the_key_and_writes_no_key_file(monkeypatch, tmp_path, capsys):
    """With HEX, ``mission fly`` passes the key itself to fly_sitl (which hands it on as a
    descriptor) and writes no file: the temporary directory stays empty."""
    import tempfile

    import mission.fly as fly
    from companion.link.signing import SigningKey
    from mission.cli import main
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    seen = {}

    def fake_fly_sitl(opt, progress=None):  # type: ignore[no-untyped-def]
        seen["key"], seen["file"] = opt.signing_key, opt.signing_key_file
        seen["tmp"] = sorted(p.name for p in tmp.iterdir())
        raise fly.FlyError("stopped here by the test")

    monkeypatch.setattr(fly, "fly_sitl", fake_fly_sitl)
    rc = main(["fly", MISSION, "--sitl", "--out", str(tmp_path / "out"), "--signing-key", KEY.hex()])
    err = capsys.readouterr().err
    assert rc == 1 and "stopped here by the test" in err
    assert isinstance(seen["key"], SigningKey) and seen["key"].secret == KEY and seen["file"] is None
    assert seen["tmp"] == [] and list(tmp.iterdir()) == []


def test_mission_fly_passes_a_given_key_file_as_is(monkeypatch, tmp_path):
    import mission.fly as fly
    from mission.cli import main
    key_file = tmp_path / "swarm.key"
    key_file.write_bytes(KEY)
    seen = {}

    def fake_fly_sitl(opt, progress=None):  # type: ignore[no-untyped-def]
        seen["path"] = opt.signing_key_file
        raise fly.FlyError("stopped here by the test")

    monkeypatch.setattr(fly, "fly_sitl", fake_fly_sitl)
    main(["fly", MISSION, "--sitl", "--out", str(tmp_path / "out"), "--signing-key", str(key_file)])
    assert seen["path"] == key_file.resolve() and key_file.exists()


def test_mission_not_heard_says_what_signing_refused(capsys):
    """A vehicle that sends unsigned HEARTBEATs to a signed `mission download` is not heard,
    and the one error line says how many frames were refused and why (exit 1: link)."""
    import socket
    import threading

    from pymavlink.dialects.v20 import common as M

    from mission.cli import main
    from mission.fly import consecutive_free_ports
    port = consecutive_free_ports(1)
    stop = threading.Event()

    def vehicle() -> None:
        mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        while not stop.wait(0.1):
            s.sendto(M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav), ("127.0.0.1", port))
        s.close()

    t = threading.Thread(target=vehicle, daemon=True)
    t.start()
    try:
        rc = main(["download", "--vehicle", "1", "--connect", f"udpin:127.0.0.1:{port}", "--wait-s", "1.5",
                   "--signing-key", KEY.hex()])
    finally:
        stop.set()
        t.join(timeout=2)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 1 and len(lines) == 1, err
    assert "not heard" in lines[0] and " unsigned" in lines[0] and "same key" in lines[0]
    assert KEY.hex() not in err

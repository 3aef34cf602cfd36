"""The `mission` CLI's contract without a vehicle: exit codes and one-line errors (never a traceback).

Reference: the exit codes documented in mission/cli.py (0 ok, 1 link/transfer, 2 invalid
file or usage) and the saved download format (YAML of the MISSION_ITEM_INT fields).
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest
import yaml

from mission.cli import items_to_yaml, main
from mission.items import mission_items
from mission.messages import MissionItemInt, items_wire_equal
from mission.model import load_mission

REPO = Path(__file__).resolve().parents[3]
HEADON = str(REPO / "missions" / "headon_2.yaml")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def test_no_command_is_usage_error(capsys):
    assert main([]) == 2
    assert "a command is required" in _one_line(capsys)


def test_unknown_command_is_usage_error(capsys):
    assert main(["fly-away"]) == 2
    assert "invalid choice" in _one_line(capsys)


def test_upload_of_a_sysid_not_in_the_file(capsys):
    assert main(["upload", HEADON, "--vehicle", "9"]) == 2
    assert _one_line(capsys) == f"mission upload: vehicle 9 is not in {HEADON} (sysids 1, 2)"


@pytest.mark.parametrize("url,message", [
    ("udpn:1.2.3.4", "invalid connection string 'udpn:1.2.3.4'"),
    ("udpn:127.0.0.1:14550", "unknown connection scheme 'udpn'"),
    ("udpin:127.0.0.1:70000", "port 70000 out of range"),
])
@pytest.mark.parametrize("command", ["download", "upload"])
def test_malformed_connection_string_is_a_command_line_error(capsys, command, url, message):
    """A malformed --connect is a mistake on the command line: exit 2, as `companion` does."""
    args = ["download", "--vehicle", "1"] if command == "download" else ["upload", HEADON]
    assert main([*args, "--connect", url, "--wait-s", "0.1"]) == 2
    line = _one_line(capsys)
    assert line.startswith("mission: ") and message in line


def test_well_formed_connection_that_cannot_open_is_a_link_failure(capsys):
    """A valid string for a device that is not there: the vehicle is unreachable, exit 1."""
    assert main(["download", "--vehicle", "1", "--connect", "/dev/swarmnav-no-such-tty,57600"]) == 1
    assert _one_line(capsys) == "mission: serial device /dev/swarmnav-no-such-tty does not exist"


def test_download_from_nobody_times_out_in_one_line(capsys):
    port = _free_port()
    assert main(["download", "--vehicle", "3", "--connect", f"udpin:127.0.0.1:{port}", "--wait-s", "0.3"]) == 1
    assert _one_line(capsys).startswith(f"mission: vehicle 3 not heard on udpin:127.0.0.1:{port} within 0.3 s")


def test_bad_retry_setting_is_refused_before_connecting(capsys):
    port = _free_port()
    assert main(["download", "--vehicle", "1", "--connect", f"udpin:127.0.0.1:{port}", "--retry-timeout-s", "0"]) == 2
    assert _one_line(capsys) == "mission: retry_timeout_s must be a positive number of seconds, got 0.0"


def test_saved_download_format_roundtrips():
    items = mission_items(load_mission(HEADON), 1)
    doc = yaml.safe_load(items_to_yaml(1, items))
    assert doc["sysid"] == 1
    assert items_wire_equal([MissionItemInt(**row) for row in doc["items"]], items)


def test_compare_with_mission_lines():
    from mission.cli import compare_with_mission
    from dataclasses import replace
    m = load_mission(HEADON)
    items = mission_items(m, 2)
    assert compare_with_mission(m, 2, items) == "vehicle 2 holds its schedule of mission 'headon_2' (2 hops)"
    assert compare_with_mission(m, 7, items) == "vehicle 7 is not in mission 'headon_2'"
    moved = [replace(items[0], x=items[0].x + 1000), *items[1:]]
    assert compare_with_mission(m, 2, moved).startswith("vehicle 2 holds a different schedule")
    assert "not a schedule: item 0" in compare_with_mission(m, 2, [replace(items[0], command=22)])

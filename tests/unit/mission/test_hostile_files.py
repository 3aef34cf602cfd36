"""The mission loader against arbitrary files: huge, deeply nested, alias bombs, wrong
encodings, binary junk, a directory, a FIFO. Each gives exactly one line on stderr and
exit 2 from ``mission validate|upload|fly``, in bounded time and memory, never an internal
error. The commands run in process (mission.cli.main); upload and fly stop at the file
(a mission that cannot be read is never sent or flown), so no vehicle is needed.

Bounds: 5 s of wall time per case (the shipped missions validate in well under 1 s; the
machine may be loaded) and 50 MB of Python allocations (tracemalloc, measured apart:
it slows pure-Python parsing several times), against a 60 MB file and a 9^9 = 387
million element alias bomb."""

from __future__ import annotations

import os
import time
import tracemalloc
from pathlib import Path

import pytest

from mission.cli import EXIT_INVALID, main
from mission.source import MAX_ALIASES, MAX_DEPTH, MAX_FILE_BYTES

VALID = Path(__file__).resolve().parents[3] / "missions" / "headon_2.yaml"


def _bomb(levels: int = 9) -> str:
    lines = ["format_version: 1", "name: bomb", 'l0: &l0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _big_alias_count() -> str:
    head = VALID.read_text()
    return head + "description: &d x\n" + "".join(f"k{i}: *d\n" for i in range(MAX_ALIASES + 5))


CASES = {
    "huge": lambda p: p.write_text("format_version: 1\nname: '" + "x" * (60 << 20) + "'\n"),
    "just_over_limit": lambda p: p.write_text("# " + "x" * MAX_FILE_BYTES + "\n"),
    "deep_lists": lambda p: p.write_text("a: " + "[" * 50_000 + "]" * 50_000 + "\n"),
    "deep_mappings": lambda p: p.write_text("".join("  " * i + f"k{i}:\n" for i in range(MAX_DEPTH + 10)) + "  " * (MAX_DEPTH + 10) + "v\n"),
    "alias_bomb": lambda p: p.write_text(_bomb()),
    "alias_bomb_where_read": lambda p: p.write_text(_bomb().replace("l8: &l8", "vehicles: &l8")),
    "many_aliases": lambda p: p.write_text(_big_alias_count()),
    "utf16": lambda p: p.write_bytes(VALID.read_text().encode("utf-16")),
    "utf32": lambda p: p.write_bytes(VALID.read_text().encode("utf-32")),
    "latin1": lambda p: p.write_bytes(VALID.read_text().replace("name:", "name: café #", 1).encode("latin-1")),
    "binary_junk": lambda p: p.write_bytes(os.urandom(4096)),
    "nul_in_text": lambda p: p.write_bytes(VALID.read_bytes()[:100] + b"\x00" + VALID.read_bytes()[100:]),
    "control_chars": lambda p: p.write_bytes(b"name: a\x07\x1bb\n"),
    "one_long_string": lambda p: p.write_text("y" * 500_000),
    "many_values": lambda p: p.write_text("format_version: 1\nname: many\ndescription: [" + ", ".join(["1"] * 100_000) + "]\n"),
    "directory": lambda p: p.mkdir(),
    "fifo": lambda p: os.mkfifo(p),
    "missing": lambda p: None,
    "empty": lambda p: p.write_text(""),
}


def _argv(cmd: str, path: Path, tmp: Path) -> list[str]:
    if cmd == "fly":
        return ["fly", str(path), "--sitl", "--out", str(tmp / "out")]
    return [cmd, str(path)]


@pytest.fixture(scope="module", autouse=True)
def _imports_done(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Each command's modules imported once, untimed: the bounds are the loader's, not import time."""
    tmp = tmp_path_factory.mktemp("warm")
    for cmd in ("validate", "upload", "fly"):
        main(_argv(cmd, tmp / "missing.yaml", tmp))


@pytest.mark.parametrize("cmd", ["validate", "upload", "fly"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_file_gives_one_line_and_exit_2(case, cmd, tmp_path, capsys):
    path = tmp_path / f"{case}.yaml"
    CASES[case](path)
    t0 = time.monotonic()
    code = main(_argv(cmd, path, tmp_path))
    wall = time.monotonic() - t0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == EXIT_INVALID, (code, out, err)
    assert len(lines) == 1, err
    assert lines[0].startswith(str(path)) and "internal error" not in lines[0] and "Traceback" not in err
    assert len(lines[0]) < 400, lines[0]
    assert wall < 5.0, f"{case}: {wall:.1f} s"
    assert not (tmp_path / "out").exists()  # nothing flown


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_file_memory_is_bounded(case, tmp_path, capsys):
    path = tmp_path / f"{case}.yaml"
    CASES[case](path)
    tracemalloc.start()
    try:
        assert main(["validate", str(path)]) == EXIT_INVALID
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    capsys.readouterr()
    assert peak < 50e6, f"{case}: {peak / 1e6:.0f} MB"


def test_messages_name_the_problem(tmp_path, capsys):
    expect = {"huge": "more than 1048576", "deep_lists": "nesting", "many_aliases": f"more than {MAX_ALIASES} aliases",
              "utf16": "UTF-16", "latin1": "not UTF-8", "binary_junk": "", "directory": "is a directory",
              "fifo": "FIFO", "missing": "no such file"}
    for case, text in expect.items():
        path = tmp_path / f"{case}.yaml"
        CASES[case](path)
        assert main(["validate", str(path)]) == EXIT_INVALID
        err = capsys.readouterr().err
        assert text in err, (case, err)


def test_shipped_mission_still_loads(capsys):
    assert main(["validate", str(VALID)]) == 0

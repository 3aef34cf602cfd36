"""A corpus of broken mission files through the real ``mission validate`` console script.

Each file in corpus/ starts with ``# expect: LINE:COL: FIELD: MESSAGE`` written for the
one mistake the file contains (a valid base mission with one edit); the CLI must exit 2
and print that issue: the same file position and field path, with the message text
(a substring: numbers in it are the closed-form values, e.g. a 20 m hop at 1 m/s and
4 m/s^2 needs 20/1 + 1/4 = 20.25 s). Every stderr line must have the
``file:line:col: field: message; expected ...`` shape, and nothing may be a traceback.
"""

from __future__ import annotations

import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
CORPUS = sorted((Path(__file__).parent / "corpus").glob("*.yaml"))
MISSION = [str(Path(sys.executable).parent / "mission")]
LINE_RE = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<col>\d+): (?P<field>[^:]+): (?P<msg>.+); expected (?P<exp>.+)$")


def run_validate(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*MISSION, "validate", str(path)], capture_output=True, text=True, cwd=REPO, timeout=60)


@pytest.fixture(scope="module")
def results() -> dict[Path, subprocess.CompletedProcess]:
    """Every corpus file through the CLI, a few processes at a time (each is a real run)."""
    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(zip(CORPUS, pool.map(run_validate, CORPUS)))


def test_corpus_is_large_enough():
    assert len(CORPUS) >= 30


@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_broken_mission_gets_its_specific_error(path: Path, results):
    header = path.read_text(encoding="utf-8").splitlines()[0]
    m = re.match(r"^# expect: (\d+):(\d+): ([^:]+): (.+)$", header)
    assert m, f"{path.name}: first line must be '# expect: LINE:COL: FIELD: MESSAGE'"
    line, col, field, message = m.groups()
    r = results[path]
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and r.stdout == ""
    lines = r.stderr.splitlines()
    assert lines, "no error printed"
    for text in lines:
        assert LINE_RE.match(text), f"malformed error line: {text!r}"
    hits = [t for t in lines if t.startswith(f"{path}:{line}:{col}: {field}: ") and message in t]
    assert hits, f"expected {line}:{col}: {field}: ...{message}... in:\n{r.stderr}"


@pytest.mark.parametrize("name", ["aerial_filming.yaml", "headon_2.yaml"])
def test_shipped_missions_are_valid(name: str):
    r = run_validate(REPO / "missions" / name)
    assert r.returncode == 0, r.stderr
    assert "valid" in r.stdout and r.stderr == ""

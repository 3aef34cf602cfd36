"""A corpus of broken mission files through the real ``mission validate`` console script.

Each file in corpus/ starts with ``# expect: LINE:COL: FIELD: MESSAGE`` written for the
one mistake the file contains (a valid base mission with one edit); the CLI must exit 2
and print that issue FIRST: the same file position and field path, with the message text
(a substring: numbers in it are the closed-form values, e.g. a 20 m hop at 1 m/s and
4 m/s^2 needs 20/1 + 1/4 = 20.25 s). Where the one edit genuinely breaks more than one
thing (the same airframe limit on every hop, both vehicles of a symmetric pair), the file
ends with one ``# also: LINE:COL: FIELD: MESSAGE`` per further error, in the order printed;
no other line may be printed, so a check that piles a derived error onto another (a
"G ≈ 0" beside "targets too close") fails here. Every stderr line must have the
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


EXPECT_RE = re.compile(r"^# (?:expect|also): (\d+):(\d+): ([^:]+): (.+)$")


def expected_errors(path: Path) -> list[tuple[str, str, str, str]]:
    """(line, col, field, message) of the file's '# expect:' header and its '# also:' lines."""
    lines = path.read_text(encoding="utf-8").splitlines()
    header = EXPECT_RE.match(lines[0]) if lines[0].startswith("# expect: ") else None
    assert header, f"{path.name}: first line must be '# expect: LINE:COL: FIELD: MESSAGE'"
    also = [ln for ln in lines[1:] if ln.startswith("# also:")]
    matches = [EXPECT_RE.match(ln) for ln in also]
    assert all(matches), f"{path.name}: malformed '# also:' line in {also}"
    return [header.groups(), *(m.groups() for m in matches)]


@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_broken_mission_gets_its_specific_error(path: Path, results):
    want = expected_errors(path)
    r = results[path]
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and r.stdout == ""
    lines = r.stderr.splitlines()
    assert lines, "no error printed"
    for text in lines:
        assert LINE_RE.match(text), f"malformed error line: {text!r}"
    assert len(lines) == len(want), f"expected {len(want)} error line(s), got:\n{r.stderr}"
    for k, ((line, col, field, message), text) in enumerate(zip(want, lines)):
        what = "first" if k == 0 else f"error {k + 1}"
        assert text.startswith(f"{path}:{line}:{col}: {field}: ") and message in text, (
            f"{what} line should be {line}:{col}: {field}: ...{message}..., got:\n{r.stderr}")


def test_g_messages_are_readable():
    """A G far below X reads "≈ 0" with its log10 (G = exp(log G) underflows to 1e-300 at
    the barrier's contact floor), never as a raw 1e-300; ordinary values keep 3 digits."""
    from mission.validate import g_text
    assert g_text(0.1700004) == "= 0.17"
    assert g_text(1.1e-300) == "≈ 0 (log10 G = -300.0)"
    assert g_text(2.0e-5) == "≈ 0 (log10 G = -4.7)"
    assert g_text(0.0) == "= 0"


@pytest.mark.parametrize("name", ["aerial_filming.yaml", "headon_2.yaml"])
def test_shipped_missions_are_valid(name: str):
    r = run_validate(REPO / "missions" / name)
    assert r.returncode == 0, r.stderr
    assert "valid" in r.stdout and r.stderr == ""

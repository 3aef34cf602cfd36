"""``mission fly --harness --seeds N --jobs J`` as a user runs it: the `mission` console script in
a subprocess, two seeds flown at once in worker processes, the summary over both.

References: each seed's truth.csv, read with the csv module (not the report's loader), for the
minimum separation over every pair and time stamp; the summary's min/median/max of a figure
against the two reports' own values (numpy's median of two numbers is their mean). Exact up to
float rounding: the same rows and the same arithmetic.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
MISSION_BIN = Path(sys.executable).with_name("mission")


def brute_min_separation(truth_csv: Path) -> float:
    by_t: dict[str, dict[int, tuple[float, float, float]]] = {}
    with truth_csv.open() as f:
        for row in csv.DictReader(f):
            by_t.setdefault(row["t_s"], {})[int(row["sysid"])] = (float(row["x_m"]), float(row["y_m"]),
                                                                  float(row["z_m"]))
    best = math.inf
    for pos in by_t.values():
        ids = sorted(pos)
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                best = min(best, math.dist(pos[a], pos[b]))
    return best


def test_harness_sweep_two_seeds_at_once(tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.run([str(MISSION_BIN), "fly", str(REPO / "missions" / "headon_2.yaml"), "--harness",
                           "--out", str(out), "--seeds", "2", "--jobs", "2", "--duration-s", "14"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_runs"] == 2 and summary["seeds"] == [1, 2]       # in the runs' order, whichever finished first
    seps = []
    for seed in (1, 2):
        rep = json.loads((out / f"seed_{seed}" / "report.json").read_text())
        assert rep["seed"] == seed
        assert rep["min_separation_m"] == pytest.approx(brute_min_separation(out / f"seed_{seed}" / "truth.csv"),
                                                        abs=1e-9)
        assert (out / f"seed_{seed}" / "report.html").is_file()
        seps.append(rep["min_separation_m"])
    m = summary["metrics"]["min_separation_m"]
    assert (m["min"], m["max"], m["n"]) == (min(seps), max(seps), 2)
    assert m["median"] == pytest.approx(sum(seps) / 2, abs=1e-12)
    assert seps[0] != seps[1]                                          # the seeds flew different noise
    for seed in (1, 2):
        assert f"seed {seed}: min separation" in proc.stdout


def test_harness_refuses_realtime_and_bad_jobs(tmp_path):
    for extra, msg in ((["--clock", "realtime"], "--clock realtime needs --sitl"), (["--jobs", "0"], "--jobs must be >= 1")):
        proc = subprocess.run([str(MISSION_BIN), "fly", str(REPO / "missions" / "headon_2.yaml"), "--harness",
                               "--out", str(tmp_path / "x"), *extra], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stdout + proc.stderr
        assert msg in proc.stderr and "Traceback" not in proc.stderr
        assert not (tmp_path / "x").exists()                           # refused before anything flew

"""Loading missions: frames, the paper's timeline, geodetic input, disturbances, layering.

References: the paper §V (q1..q7, z up, read as ENU) and PAPER_NOTES 18 (hop m departs
at 8 m s; a UAV starting at q1 is at q6 at 40 s, q7 at 48 s, q1 at 56 s); pymap3d's
enu2geodetic as an independent geodetic path (ENU instead of our NED route); the
1 - cos gust's closed form.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pymap3d
import pytest

from mission.model import load_mission, parse_mission
from mission.source import MissionError

REPO = Path(__file__).resolve().parents[3]
PAPER_ENU = {"q1": (130, -40, 10), "q2": (140, -40, 10), "q3": (140, -50, 10), "q4": (140, -60, 10),
             "q5": (130, -60, 15), "q6": (130, -50, 15), "q7": (130, -20, 0)}


@pytest.fixture(scope="module")
def paper():
    return load_mission(REPO / "missions" / "aerial_filming.yaml")


def ned(enu):
    e, n, u = enu
    return (float(n), float(e), float(-u))


def test_paper_positions_are_enu_converted_to_ned(paper):
    assert len(paper.vehicles) == 7 and paper.sysids == tuple(range(1, 8))
    for i, v in enumerate(paper.vehicles):
        assert v.start.pos_ned_m == pytest.approx(ned(PAPER_ENU[f"q{i + 1}"]), abs=0)
        assert v.start.yaw_deg == 90.0                   # cameras along the paper's +x = east
    assert paper.on_ground(paper.vehicles[6].start)      # q7 is landed
    assert paper.controller.k == 1 and paper.controller.safety_distance_m == 1.5
    assert paper.contact_distance_m == 0.5


def test_paper_timeline_matches_paper_notes_18(paper):
    v1 = paper.vehicle(1)
    arrivals = {h.arrive_s: h.target.pos_ned_m for h in v1.hops}
    assert arrivals[40.0] == ned(PAPER_ENU["q6"])
    assert arrivals[48.0] == ned(PAPER_ENU["q7"])
    assert arrivals[56.0] == ned(PAPER_ENU["q1"])
    assert [h.depart_s for h in v1.hops] == [8.0 * m for m in range(21)]
    assert paper.end_s == 168.0 and v1.hops[-1].arrive_s == 168.0 and paper.end_s > 125.0
    gp, gusts, wrenches = paper.controller.gp, paper.disturbances.wind.gusts, paper.disturbances.wrenches
    assert gp.switch_on_s == 80.0 and gusts[0].start_s == 50.0 and wrenches[0].start_s == 50.0


def test_paper_rotation_keeps_every_point_occupied(paper):
    points = {ned(p) for p in PAPER_ENU.values()}
    for t in paper.configuration_times_s():
        occupied = {pose.pos_ned_m for pose in paper.targets_at(t).values()}
        assert occupied == points, t
    for v in paper.vehicles:                             # the 56 s cycle
        for t in (3.0, 20.0, 50.0, 100.0):
            assert v.target_at(t) == v.target_at(t + 56.0)


def _doc(point_b: str) -> str:
    base = (REPO / "missions" / "headon_2.yaml").read_text()
    return base.replace("east: {enu_m: [20, 0, 10], yaw_deg: 270}", point_b)


def test_geodetic_and_ned_positions_equal_enu():
    o = (47.397742, 8.545594, 488.0)
    lat, lon, alt = (float(c) for c in pymap3d.enu2geodetic(20.0, 0.0, 10.0, *o))
    m_geo = parse_mission(_doc(f"east: {{geodetic: {{lat_deg: {lat!r}, lon_deg: {lon!r}, alt_m: {alt!r}}}, "
                               "yaw_deg: 270}"))
    m_ned = parse_mission(_doc("east: {ned_m: [0, 20, -10], yaw_deg: 270}"))
    m_enu = parse_mission(_doc("east: {enu_m: [20, 0, 10], yaw_deg: 270}"))
    want = (0.0, 20.0, -10.0)
    # pymap3d round trip through geodetic: sub-micrometre at 20 m (double precision)
    assert m_geo.vehicle(2).start.pos_ned_m == pytest.approx(want, abs=1e-6)
    assert m_ned.vehicle(2).start.pos_ned_m == want == m_enu.vehicle(2).start.pos_ned_m


def test_gust_and_wrench_as_the_file_states_them(paper):
    g = paper.disturbances.wind.gusts[0]
    assert g.direction_ned == pytest.approx((1.0, 0.0, 0.0))         # ENU north
    assert (g.start_s, g.build_up_s, g.hold_s, g.peak_m_s) == (50.0, 2.0, 120.0, 5.0)
    w = paper.disturbances.wrenches[0]
    assert w.force_ned_n == (1.0, 0.5, 0.0) and w.sysids == () and w.duration_s is None


def test_mock_reads_start_poses_through_the_model(paper):
    v = paper.vehicle(3)
    assert v.start_ned == v.start.pos_ned_m and v.start_yaw_deg == 90.0


def test_model_does_not_import_companion():
    code = ("import sys, mission.model as m; m.load_mission('missions/aerial_filming.yaml'); "
            "bad = [k for k in sys.modules if k.split('.')[0] == 'companion']; "
            "assert not bad, bad")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_error_carries_position_and_field():
    with pytest.raises(MissionError) as exc:
        parse_mission(_doc("east: {enu_m: [20, 0, 10], yaw_deg: east}"), "x.yaml")
    issue = exc.value.first
    assert (issue.file, issue.field) == ("x.yaml", "points.east.yaw_deg")
    text = (REPO / "missions" / "headon_2.yaml").read_text().splitlines()
    row = next(i for i, t in enumerate(text, 1) if t.strip().startswith("east:"))
    assert issue.line == row and str(issue).startswith(f"x.yaml:{row}:{issue.column}: points.east.yaw_deg: ")
    assert "expected a number" in str(issue)


def test_no_such_file():
    with pytest.raises(MissionError, match="no such file"):
        load_mission("/nonexistent/mission.yaml")


def test_hop_distance_property(paper):
    hop = paper.vehicle(6).hops[0]                       # q6 -> q7, the landing
    assert hop.distance_m == pytest.approx(math.sqrt(30**2 + 15**2), abs=1e-12)


def test_documented_example_is_a_valid_mission():
    """The full example in README.md's mission format section loads and validates (the docs stay true)."""
    from mission.validate import validate
    doc = (REPO / "README.md").read_text()
    block = doc.split("### Format (format_version 1)", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    m = parse_mission(block, "README example")
    assert m.name == "headon_2" and len(m.vehicles) == 2
    assert validate(m).ok

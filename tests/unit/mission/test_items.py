"""Schedules <-> MISSION_ITEM_INT lists.

References: MAVLink common.xml (NAV_WAYPOINT 16 param1 hold / param4 yaw, NAV_TAKEOFF 22,
NAV_LAND 21, NAV_DELAY 93, DO_CHANGE_SPEED 178; x/y degE7 in *_INT frames), PX4_NOTES
(global frames only; exactly one current = 1), pymap3d.enu2geodetic as an independent
route to lat/lon, and the PX4-like acceptance rules the mock implements
(``sitl_mock.px4.mission_server.check_item``). Tolerances: degE7 is 1.1 cm of latitude, so a
position comes back within 1 cm; times are encoded to come back exactly (1 ms grid).
"""

from __future__ import annotations

import math
from pathlib import Path

import pymap3d
import pytest

from mission.items import ItemsError, Schedule, items_to_schedule, mission_items, schedule_to_items
from mission.messages import MavCmd, MavFrame, MissionItemInt, f32
from mission.model import Hop, Pose, load_mission
from sitl_mock.px4.mission_server import MissionItem, MissionResult, check_item

REPO = Path(__file__).resolve().parents[3]
MISSIONS = [load_mission(REPO / "missions" / n) for n in ("aerial_filming.yaml", "headon_2.yaml")]


@pytest.mark.parametrize("m", MISSIONS, ids=lambda m: m.name)
def test_roundtrip_every_vehicle(m):
    for v in m.vehicles:
        items = mission_items(m, v.sysid)
        back = items_to_schedule(items, m.origin)
        assert math.dist(back.start.pos_ned_m, v.start.pos_ned_m) < 0.01
        assert len(back.hops) == len(v.hops)
        for a, b in zip(v.hops, back.hops):
            assert math.dist(a.target.pos_ned_m, b.target.pos_ned_m) < 0.01
            assert (b.depart_s, b.arrive_s, b.hold_s) == pytest.approx((a.depart_s, a.arrive_s, a.hold_s), abs=1e-9)
            assert b.target.yaw_deg == pytest.approx(((a.target.yaw_deg + 180) % 360) - 180, abs=1e-4)


@pytest.mark.parametrize("m", MISSIONS, ids=lambda m: m.name)
def test_item_list_shape_and_px4_acceptance(m):
    for v in m.vehicles:
        items = mission_items(m, v.sysid)
        assert [i.seq for i in items] == list(range(len(items)))
        assert [i.current for i in items].count(1) == 1 and items[0].current == 1
        assert all(i.autocontinue == 1 for i in items)
        for i in items:
            nav = i.command in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND)
            assert i.frame == (MavFrame.GLOBAL_INT if nav else MavFrame.MISSION)
            stored = MissionItem(**{f: getattr(i, f) for f in MissionItemInt.__dataclass_fields__})
            assert check_item(stored, 0) is MissionResult.ACCEPTED, i


def test_paper_takeoff_and_landing_commands():
    m = MISSIONS[0]
    assert mission_items(m, 7)[2].command == MavCmd.NAV_TAKEOFF      # q7 (ground) -> q1
    assert mission_items(m, 6)[2].command == MavCmd.NAV_LAND         # q6 -> q7 (ground)
    assert mission_items(m, 1)[2].command == MavCmd.NAV_WAYPOINT     # q1 -> q2


def test_lat_lon_alt_against_pymap3d_enu_route():
    m = MISSIONS[0]
    o = m.origin
    first = mission_items(m, 1)[0]                                   # q1 = ENU (130, -40, 10)
    lat, lon, alt = pymap3d.enu2geodetic(130.0, -40.0, 10.0, o.lat_deg, o.lon_deg, o.alt_m)
    assert (first.x, first.y) == (round(lat * 1e7), round(lon * 1e7))
    assert first.z == f32(alt)
    assert first.param4 == 90.0 and first.param1 == 0.0             # yaw east; departs at t = 0
    rel = mission_items(m, 1, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT)[0]
    assert rel.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT and rel.z == pytest.approx(10.0, abs=0.01)


def test_speed_item_encodes_hop_time():
    m = MISSIONS[0]
    items = mission_items(m, 6)
    speed = items[1]
    assert speed.command == MavCmd.DO_CHANGE_SPEED and speed.param1 == 1.0 and speed.param3 == -1.0
    # 33.5 m in 8 s; the speed is that of the positions as quantized on the wire (degE7, float32),
    # which differ from the exact ones by < 1 cm at each end
    assert speed.param2 == pytest.approx(math.hypot(30, 15) / 8.0, abs=0.02 / 8.0)
    sched = items_to_schedule(items, m.origin)
    assert speed.param2 == f32(sched.hops[0].distance_m / 8.0)


def test_holds_after_takeoff_and_landing_use_nav_delay():
    o = MISSIONS[0].origin
    ground, air = Pose((0.0, 0.0, 0.0), 0.0), Pose((0.0, 10.0, -5.0), 45.0)
    hops = (Hop(0, 1.0, 6.0, ground, air, 2.5, "h0"), Hop(1, 8.5, 14.5, air, Pose((0.0, 20.0, 0.0), 200.0), 3.0, "h1"))
    items = schedule_to_items(o, Schedule(ground, hops), 0.1)
    assert [i.command for i in items] == [16, 178, 22, 93, 178, 21, 93]
    back = items_to_schedule(items, o)
    assert [(h.depart_s, h.arrive_s, h.hold_s) for h in back.hops] == [(1.0, 6.0, 2.5), (8.5, 14.5, 3.0)]
    assert back.hops[1].target.yaw_deg == pytest.approx(-160.0)


def _wp(seq, cmd=16, frame=5):
    return MissionItemInt(seq, frame, cmd, int(seq == 0), 1, 0.0, 0.0, 0.0, 0.0, 473977420, 85455940, 500.0)


def test_decoding_errors_name_the_item():
    o = MISSIONS[0].origin
    with pytest.raises(ItemsError, match="no mission items"):
        items_to_schedule([], o)
    with pytest.raises(ItemsError, match="item 0: expected NAV_WAYPOINT"):
        items_to_schedule([_wp(0, cmd=22)], o)
    with pytest.raises(ItemsError, match="item 1: navigation item without a DO_CHANGE_SPEED"):
        items_to_schedule([_wp(0), _wp(1)], o)
    with pytest.raises(ItemsError, match="item 1: command 177"):
        items_to_schedule([_wp(0), _wp(1, cmd=177, frame=2)], o)


def test_non_global_frame_refused():
    with pytest.raises(ValueError, match="global"):
        mission_items(MISSIONS[1], 1, frame=1)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_coord = st.floats(min_value=-3000.0, max_value=3000.0, allow_nan=False)
_up = st.one_of(st.just(0.0), st.floats(min_value=0.5, max_value=120.0))
_pose = st.builds(lambda n, e, u, yaw: Pose((n, e, -u if u else 0.0), yaw), _coord, _coord, _up,
                  st.floats(min_value=-360.0, max_value=360.0))


@settings(max_examples=60, deadline=None)
@given(start=_pose, targets=st.lists(_pose, min_size=1, max_size=6),
       durations=st.lists(st.floats(min_value=0.5, max_value=300.0), min_size=6, max_size=6),
       holds=st.lists(st.one_of(st.just(0.0), st.floats(min_value=0.001, max_value=60.0)), min_size=6, max_size=6),
       frame=st.sampled_from([MavFrame.GLOBAL_INT, MavFrame.GLOBAL_RELATIVE_ALT_INT]))
def test_roundtrip_property(start, targets, durations, holds, frame):
    """Any schedule of distinct consecutive poses within a few km comes back: positions to
    1 cm (degE7), times given on the 1 ms grid exactly (float32 speed errors stay far below
    the 0.5 ms that rounding absorbs), yaw mod 360."""
    o = MISSIONS[0].origin
    hops, t, here = [], 2.0, start
    for k, target in enumerate(targets):
        if math.dist(here.pos_ned_m, target.pos_ned_m) < 1.0:
            continue
        d, h = round(durations[k], 3), round(holds[k], 3)
        hops.append(Hop(len(hops), t, t + d, here, target, h, f"h{k}"))
        t, here = t + d + h, target
    items = schedule_to_items(o, Schedule(start, tuple(hops)), 0.1, frame)
    assert [i.current for i in items].count(1) == 1
    back = items_to_schedule(items, o)
    assert len(back.hops) == len(hops)
    for a, b in zip(hops, back.hops):
        assert math.dist(a.target.pos_ned_m, b.target.pos_ned_m) < 0.01
        assert b.depart_s == pytest.approx(a.depart_s, abs=1e-6) and b.arrive_s == pytest.approx(a.arrive_s, abs=1e-6)
        assert b.hold_s == pytest.approx(a.hold_s, abs=1e-6)
        assert (b.target.yaw_deg - a.target.yaw_deg) % 360.0 == pytest.approx(0.0, abs=1e-4) or \
            (b.target.yaw_deg - a.target.yaw_deg) % 360.0 == pytest.approx(360.0, abs=1e-4)

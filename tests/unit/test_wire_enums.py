"""The mission client (mission.messages) and the mock's mission server
(sitl_mock.px4.mission_items) each keep their own copy of the MAVLink mission enums on
purpose: the mock is the client's test oracle, so they share no protocol code. Both
copies are pinned here to the reference, pymavlink's generated common.xml tables."""

import pytest
from pymavlink.dialects.v20 import common as mavlink2

import mission.messages as client
import sitl_mock.px4.mission_items as server


def reference(enum_name: str, prefix: str) -> dict[str, int]:
    table = mavlink2.enums[enum_name]
    return {e.name.removeprefix(prefix): v for v, e in table.items() if not e.name.endswith("_ENUM_END")}


@pytest.mark.parametrize("side", [client, server], ids=["mission client", "mock server"])
def test_mission_result_matches_common_xml(side):
    assert {m.name: m.value for m in side.MissionResult} == reference("MAV_MISSION_RESULT", "MAV_MISSION_")


@pytest.mark.parametrize("side", [client, server], ids=["mission client", "mock server"])
def test_mission_type_matches_common_xml(side):
    ref = reference("MAV_MISSION_TYPE", "MAV_MISSION_TYPE_")
    mine = {m.name: m.value for m in side.MissionType}
    assert mine.items() <= ref.items() and {"MISSION", "FENCE", "RALLY"} <= mine.keys()

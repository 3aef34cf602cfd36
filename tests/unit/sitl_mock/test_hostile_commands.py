"""Commands with out-of-range, NaN or infinite parameters: refused with MAV_RESULT_DENIED
and nothing changes (mode, arming, navigation, requested streams, current item).

Reference: MAVLink's MAV_RESULT_DENIED ("supported but has invalid parameters") and PX4's
use of it for invalid parameters (Commander); NaN keeps its MAVLink meaning where the
command has one (takeoff altitude, reposition coordinates), so those stay accepted."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_mock.px4.autopilot import Autopilot, VehicleView
from sitl_mock.io.link import MAV, Codec
from sitl_mock.px4.mission_server import MissionServer
from sitl_mock.px4.navigator import Navigator
from sitl_mock.world import DEFAULT_ORIGIN_LLA

NAN, INF = math.nan, math.inf
DENIED = MAV.MAV_RESULT_DENIED
GROUND = VehicleView(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
AIR = VehicleView(np.array([0.0, 0.0, -5.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


def _decode(msg):  # type: ignore[no-untyped-def]
    (decoded,) = Codec(1).parse_datagram(msg.pack(MAV.MAVLink(None, srcSystem=245, srcComponent=190)))
    return decoded


def _command(cmd: int, *params: float, cls: str = "long"):  # type: ignore[no-untyped-def]
    p = list(params) + [NAN] * (7 - len(params))
    if cls == "int":
        return _decode(MAV.MAVLink_command_int_message(1, 1, 0, cmd, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6]))
    return _decode(MAV.MAVLink_command_long_message(1, 1, cmd, 0, *p))


def _airborne() -> Autopilot:
    get = {"COM_OF_LOSS_T": 1.0, "MIS_TAKEOFF_ALT": 2.5, "MPC_THR_HOVER": 0.5}.get
    ap = Autopilot(1, lambda n, d: float(get(n, d)), Navigator(lambda n, d: float(get(n, d)), lambda: (),
                                                               DEFAULT_ORIGIN_LLA))
    ap.update(0.0, GROUND)
    assert ap.arm(0.0)  # on the ground, in Hold
    ap.update(0.02, AIR)
    ap.update(0.04, AIR)
    return ap


def _state(ap: Autopilot):  # type: ignore[no-untyped-def]
    return (ap.mode, ap.armed, ap.terminated, ap.nav.current_seq, list(ap.requests), list(ap.intervals))


C = MAV
BAD = [
    (C.MAV_CMD_COMPONENT_ARM_DISARM, (INF,)), (C.MAV_CMD_COMPONENT_ARM_DISARM, (-INF,)),
    (C.MAV_CMD_COMPONENT_ARM_DISARM, (NAN,)), (C.MAV_CMD_COMPONENT_ARM_DISARM, (1e30,)),
    (C.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 21196.0 + 1e9)),  # not the force magic: an ordinary disarm in air
    (C.MAV_CMD_DO_SET_MODE, (1.0, 1e30, 0.0)), (C.MAV_CMD_DO_SET_MODE, (1.0, INF, 0.0)),
    (C.MAV_CMD_DO_SET_MODE, (1e30, 4.0, 6.0)), (C.MAV_CMD_DO_SET_MODE, (1.0, 4.0, 1e9)),
    (C.MAV_CMD_DO_SET_MODE, (1.0, -2.0**40, 0.0)), (C.MAV_CMD_DO_SET_MODE, (1.0, 4.0, -INF)),
    (C.MAV_CMD_NAV_TAKEOFF, (NAN, NAN, NAN, NAN, NAN, NAN, INF)),
    (C.MAV_CMD_NAV_TAKEOFF, (NAN, NAN, NAN, NAN, NAN, NAN, 1e30)),
    (C.MAV_CMD_DO_REPOSITION, (-1.0, 1.0, 0.0, NAN, 91.0, 8.0, 500.0)),
    (C.MAV_CMD_DO_REPOSITION, (-1.0, 1.0, 0.0, NAN, 47.0, 1e9, 500.0)),
    (C.MAV_CMD_DO_REPOSITION, (-1.0, 1.0, 0.0, INF, NAN, NAN, NAN)),
    (C.MAV_CMD_DO_REPOSITION, (-1.0, 1.0, 0.0, NAN, NAN, NAN, 1e7)),
    (C.MAV_CMD_DO_SET_MISSION_CURRENT, (INF,)), (C.MAV_CMD_DO_SET_MISSION_CURRENT, (1e30,)),
    (C.MAV_CMD_REQUEST_MESSAGE, (INF,)), (C.MAV_CMD_REQUEST_MESSAGE, (-1.0,)), (C.MAV_CMD_REQUEST_MESSAGE, (2.0**30,)),
    (C.MAV_CMD_SET_MESSAGE_INTERVAL, (31.0, -5.0)), (C.MAV_CMD_SET_MESSAGE_INTERVAL, (31.0, INF)),
    (C.MAV_CMD_SET_MESSAGE_INTERVAL, (1e30, 1000.0)), (C.MAV_CMD_SET_MESSAGE_INTERVAL, (31.0, NAN)),
]


@pytest.mark.parametrize("cmd, params", BAD)
def test_invalid_parameters_are_denied_and_change_nothing(cmd, params):
    ap = _airborne()
    before = _state(ap)
    replies = ap.handle(_command(cmd, *params), 0.06)
    if cmd == C.MAV_CMD_COMPONENT_ARM_DISARM and params == (0.0, 21196.0 + 1e9):
        assert replies[0].result == C.MAV_RESULT_TEMPORARILY_REJECTED  # disarm in air refused (PX4)
    else:
        assert [r.result for r in replies] == [DENIED]
    assert _state(ap) == before


def test_reposition_out_of_range_as_command_int_is_denied():
    """COMMAND_INT carries lat/lon in degE7: 2e9 degE7 = 200 deg."""
    ap = _airborne()
    before = _state(ap)
    [ack] = ap.handle(_command(C.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, NAN, 2e9, 85e6, 500.0, cls="int"), 0.06)
    assert ack.result == DENIED and _state(ap) == before


def test_nan_where_mavlink_means_unset_stays_accepted():
    ap = _airborne()
    [ack] = ap.handle(_command(C.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, NAN, NAN, NAN, NAN), 0.06)
    assert ack.result == C.MAV_RESULT_ACCEPTED


def test_mission_set_current_infinite_is_denied():
    srv = MissionServer(sysid=1, compid=1)
    [ack] = srv.handle_set_current_command(_command(C.MAV_CMD_DO_SET_MISSION_CURRENT, INF))
    assert ack.result == DENIED and srv.current_seq == 0

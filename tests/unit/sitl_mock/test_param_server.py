"""PARAM protocol of the mock vehicle, driven through real pymavlink frames.

References: PX4's parameter definitions (defaults), PX4's mavlink_parameters.cpp
(behaviour), PX4_NOTES "What MAVSDK needs from a vehicle" (INT32 bytewise, echo),
pymavlink's mavparm (independent INT32 encoding). Values are compared exactly: the
wire carries float32, and the server stores float32, so nothing is rounded twice.
"""

from __future__ import annotations

import math
import struct

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from sitl_mock.px4.param_server import (
    ParamOverrideError,
    ParamServer,
    ParamServerConfig,
    ParamValueError,
    UnknownParamError,
    int32_to_wire_float,
    parse_param_overrides,
    raw_param_value,
    wire_float_to_int32,
)
from sitl_mock.px4.params import PX4_PARAMS, ParamType

INT32, REAL32 = 6, 9


class Gcs:
    """Encodes requests as a GCS (sysid 245, compid 190 like MAVSDK) and decodes replies."""

    def __init__(self, sysid: int = 245, compid: int = 190, v1: bool = False) -> None:
        dialect = mavlink1 if v1 else mavlink2
        self.tx = dialect.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.dialect = dialect

    def send(self, msg):
        """What the vehicle decodes from our packed ``msg``."""
        rx = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        return rx.parse_char(msg.pack(self.tx))

    @staticmethod
    def receive(msgs):
        """Vehicle replies as a GCS decodes them off the wire."""
        tx = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        out = []
        for m in msgs:
            rx = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
            out.append(rx.parse_char(m.pack(tx)))
        return out


def decode_value(pv):
    """A PARAM_VALUE's value as its type says (INT32 bytewise)."""
    return wire_float_to_int32(pv.param_value) if pv.param_type == INT32 else pv.param_value


# ----- golden values: the PX4 defaults the stack depends on -----
@pytest.mark.parametrize("name,ptype,default", [
    # PX4 parameter reference / src/modules/*/params; PX4_NOTES "Offboard" and "MAVSDK needs".
    ("COM_OF_LOSS_T", ParamType.FLOAT, 1.0),
    ("COM_OBL_RC_ACT", ParamType.INT32, 0),
    ("MPC_THR_HOVER", ParamType.FLOAT, 0.5),
    ("MIS_TAKEOFF_ALT", ParamType.FLOAT, 2.5),
    ("NAV_ACC_RAD", ParamType.FLOAT, 10.0),
    ("MPC_XY_CRUISE", ParamType.FLOAT, 5.0),
    ("MPC_Z_VEL_MAX_UP", ParamType.FLOAT, 3.0),
    ("MPC_LAND_SPEED", ParamType.FLOAT, 0.7),
    ("COM_DISARM_LAND", ParamType.FLOAT, 2.0),
    ("COM_DL_LOSS_T", ParamType.INT32, 10),
    # PX4_NOTES "Sensor and estimator figures" (EKF2 tuning defaults).
    ("EKF2_GYR_NOISE", ParamType.FLOAT, 0.015),
    ("EKF2_ACC_NOISE", ParamType.FLOAT, 0.35),
    ("EKF2_GPS_P_NOISE", ParamType.FLOAT, 0.5),
    ("EKF2_GPS_V_NOISE", ParamType.FLOAT, 0.3),
    ("EKF2_BARO_NOISE", ParamType.FLOAT, 3.5),
    ("EKF2_GPS_DELAY", ParamType.FLOAT, 110.0),
])
def test_px4_defaults(name, ptype, default):
    defn = PX4_PARAMS[name]
    assert defn.ptype is ptype
    assert defn.default == default  # exact: these are the literal values in PX4's tables


def test_defaults_served_as_float32_on_the_wire():
    server = ParamServer()
    for name, defn in PX4_PARAMS.items():
        if name in ("MAV_SYS_ID", "MAV_COMP_ID"):
            continue
        value = server.get(name)
        if defn.ptype is ParamType.FLOAT:
            # the stored value is the float32 nearest the default (the wire holds float32)
            assert value == struct.unpack("<f", struct.pack("<f", defn.default))[0]
        else:
            assert value == defn.default and isinstance(value, int)


# ----- INT32 bytewise encoding -----
@pytest.mark.parametrize("value", [0, 1, -1, 4, 10015, 197848, 894281, 22027, 2**31 - 1, -(2**31)])
def test_int32_bytewise_round_trip_matches_pymavlink_mavparm(value):
    wire = int32_to_wire_float(value)
    # mavparm.MAVParmDict.mavset packs INT32 as ">i" and reinterprets as ">f": same bits.
    expected = struct.unpack(">f", struct.pack(">i", value))[0]
    assert struct.pack("<f", wire) == struct.pack("<f", expected)
    assert wire_float_to_int32(wire) == value


def test_int32_on_the_wire_is_the_int_bytes_not_a_float_cast():
    server = ParamServer()
    [pv] = Gcs.receive([server.value_message("SYS_AUTOSTART")])
    raw = raw_param_value(pv)
    assert raw == struct.pack("<i", 10015)  # golden: 1f 27 00 00
    assert raw.hex() == "1f270000"
    assert pv.param_type == INT32
    assert pv.param_value != 10015.0  # a float cast would have sent 10015.0


def test_signalling_nan_int32_patterns_are_refused():
    # 0x7F800001 is a float32 signalling NaN: a Python float would quiet it to 0x7FC00001.
    with pytest.raises(ParamValueError):
        int32_to_wire_float(0x7F800001)
    with pytest.raises(ParamValueError):
        int32_to_wire_float(-5_000_000)  # 0xFFB3B4C0, also a signalling NaN pattern
    int32_to_wire_float(-1)  # 0xFFFFFFFF is a quiet NaN: representable


@pytest.mark.parametrize("v1", [False, True])
def test_raw_param_value_reads_the_frame_bytes(v1):
    gcs = Gcs(v1=v1)
    wire = int32_to_wire_float(123456789)
    msg = gcs.send(gcs.dialect.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", wire, INT32))
    assert raw_param_value(msg) == struct.pack("<i", 123456789)


# ----- PARAM_REQUEST_LIST -----
def test_request_list_streams_every_parameter_once_with_count_and_index():
    server = ParamServer(config=ParamServerConfig(stream_batch=8, stream_interval_s=0.005))
    gcs = Gcs()
    got = Gcs.receive(server.handle(gcs.send(mavlink2.MAVLink_param_request_list_message(1, 1)), 0.0))
    assert len(got) == 8
    t, polls = 0.0, 0
    while server.streaming() and polls < 1000:
        t += 0.001
        polls += 1
        got += Gcs.receive(server.poll(t))
    assert not server.streaming()
    assert [pv.param_index for pv in got] == list(range(server.count))
    assert {pv.param_count for pv in got} == {server.count}
    names = [pv.param_id for pv in got]
    assert names == sorted(PX4_PARAMS)  # PX4 indexes its name-sorted table
    for pv in got:
        assert pv.param_type == int(PX4_PARAMS[pv.param_id].ptype)
        assert decode_value(pv) == server.get(pv.param_id)
    # pacing: one batch per interval, so the stream takes ceil(count/8) - 1 intervals
    assert t == pytest.approx((math.ceil(server.count / 8) - 1) * 0.005, abs=0.0011)


def test_request_list_restart_begins_again():
    server = ParamServer(config=ParamServerConfig(stream_batch=5, stream_interval_s=0.0))
    gcs = Gcs()
    req = mavlink2.MAVLink_param_request_list_message(1, 1)
    server.handle(gcs.send(req), 0.0)
    server.poll(0.001)
    again = Gcs.receive(server.handle(gcs.send(req), 0.002))
    assert [pv.param_index for pv in again] == [0, 1, 2, 3, 4]


# ----- PARAM_REQUEST_READ -----
def test_read_by_name_and_by_index():
    server = ParamServer()
    gcs = Gcs()
    [pv] = Gcs.receive(server.handle(gcs.send(
        mavlink2.MAVLink_param_request_read_message(1, 1, b"MPC_THR_HOVER", -1)), 0.0))
    assert pv.param_id == "MPC_THR_HOVER" and pv.param_type == REAL32 and pv.param_value == 0.5
    idx = server.names().index("COM_OBL_RC_ACT")
    [pv] = Gcs.receive(server.handle(gcs.send(
        mavlink2.MAVLink_param_request_read_message(1, 1, b"", idx)), 0.0))
    assert pv.param_id == "COM_OBL_RC_ACT" and pv.param_index == idx and decode_value(pv) == 0


def test_read_unknown_name_or_index_gives_no_param_value():
    server = ParamServer()
    gcs = Gcs()
    out = Gcs.receive(server.handle(gcs.send(
        mavlink2.MAVLink_param_request_read_message(1, 1, b"NOPE_PARAM", -1)), 0.0))
    assert [m.get_type() for m in out] == ["STATUSTEXT"]
    assert "unknown param: NOPE_PARAM" in out[0].text
    assert server.handle(gcs.send(
        mavlink2.MAVLink_param_request_read_message(1, 1, b"", server.count)), 0.0) == []


# ----- PARAM_SET -----
def test_set_float_echoes_same_value_and_type():
    server = ParamServer()
    gcs = Gcs()
    [pv] = Gcs.receive(server.handle(gcs.send(
        mavlink2.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", 0.42, REAL32)), 0.0))
    f32 = struct.unpack("<f", struct.pack("<f", 0.42))[0]
    assert (pv.param_id, pv.param_type, pv.param_value) == ("MPC_THR_HOVER", REAL32, f32)
    assert server.get_float("MPC_THR_HOVER") == f32


def test_set_int32_bytewise_notifies_subscriber_once():
    server = ParamServer()
    seen = []
    server.subscribe(lambda n, v: seen.append((n, v)), names={"COM_OBL_RC_ACT"})
    server.subscribe(lambda n, v: seen.append(("any", n)))
    gcs = Gcs()
    msg = mavlink2.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", int32_to_wire_float(4), INT32)
    [pv] = Gcs.receive(server.handle(gcs.send(msg), 0.0))
    assert pv.param_type == INT32 and decode_value(pv) == 4
    assert server.get_int("COM_OBL_RC_ACT") == 4
    server.handle(gcs.send(msg), 0.1)  # same value again: echoed, no change reported
    assert seen == [("COM_OBL_RC_ACT", 4), ("any", "COM_OBL_RC_ACT")]


def test_set_unknown_name_changes_nothing():
    server = ParamServer()
    before = {n: server.get(n) for n in server.names()}
    out = server.handle(Gcs().send(
        mavlink2.MAVLink_param_set_message(1, 1, b"NOT_A_PARAM", 1.0, REAL32)), 0.0)
    assert [m.get_type() for m in out] == ["STATUSTEXT", "PARAM_ERROR"]
    assert out[1].error == mavlink2.MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert {n: server.get(n) for n in server.names()} == before


def test_set_with_wrong_type_is_refused_and_current_value_echoed():
    server = ParamServer()
    # a float-cast 4.0 sent as REAL32 to an INT32 parameter
    out = Gcs.receive(server.handle(Gcs().send(
        mavlink2.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", 4.0, REAL32)), 0.0))
    assert [m.get_type() for m in out] == ["STATUSTEXT", "PARAM_ERROR", "PARAM_VALUE"]
    assert out[1].error == mavlink2.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert out[2].param_type == INT32 and decode_value(out[2]) == 0
    assert server.get_int("COM_OBL_RC_ACT") == 0


def test_set_non_finite_float_is_refused():
    server = ParamServer()
    out = Gcs.receive(server.handle(Gcs().send(
        mavlink2.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", float("nan"), REAL32)), 0.0))
    assert out[-1].param_value == 1.0 and server.get_float("COM_OF_LOSS_T") == 1.0
    assert out[1].get_type() == "PARAM_ERROR" and out[1].error == mavlink2.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE


@pytest.mark.parametrize("name, value, ptype", [
    (b"COM_OF_LOSS_T", float("inf"), REAL32), (b"COM_OF_LOSS_T", float("-inf"), REAL32),
    (b"COM_OF_LOSS_T", -1.0, REAL32), (b"COM_OF_LOSS_T", 61.0, REAL32),       # PX4 range [0, 60] s
    (b"MPC_THR_HOVER", 5.0, REAL32), (b"MPC_THR_HOVER", 0.0, REAL32),          # [0.1, 0.8]
    (b"MPC_THR_HOVER", 3.0e38, REAL32),
    (b"COM_OBL_RC_ACT", int32_to_wire_float(8), INT32),                        # [0, 7]
    (b"COM_OBL_RC_ACT", int32_to_wire_float(-1), INT32),
    (b"NAV_RCL_ACT", int32_to_wire_float(2**31 - 1), INT32),
])
def test_set_out_of_range_or_non_finite_is_refused_and_changes_nothing(name, value, ptype):
    """Reference: PX4's parameter metadata ranges (sitl_mock.px4.params); MAVLink's
    PARAM_ERROR with MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE, then the unchanged value echoed."""
    server = ParamServer()
    seen = []
    server.subscribe(lambda n, v: seen.append(n))
    before = {n: server.get(n) for n in server.names()}
    gcs = Gcs()
    out = Gcs.receive(server.handle(gcs.send(mavlink2.MAVLink_param_set_message(1, 1, name, value, ptype)), 0.0))
    assert [m.get_type() for m in out] == ["STATUSTEXT", "PARAM_ERROR", "PARAM_VALUE"]
    err = out[1]
    assert err.error == mavlink2.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE and err.param_id == name.decode()
    assert (err.target_system, err.target_component) == (gcs.tx.srcSystem, gcs.tx.srcComponent)
    assert {n: server.get(n) for n in server.names()} == before and seen == []
    assert server.poll(0.1) == []  # nothing announced on any link

@pytest.mark.parametrize("target,answered", [
    ((1, 1), True), ((1, 0), True), ((0, 1), True), ((2, 1), False), ((1, 190), False)])
def test_addressing(target, answered):
    server = ParamServer(sysid=1, compid=1)
    out = server.handle(Gcs().send(
        mavlink2.MAVLink_param_request_read_message(*target, b"MPC_THR_HOVER", -1)), 0.0)
    assert bool(out) is answered


# ----- overrides and typed getters -----
def test_overrides_and_vehicle_ids():
    server = ParamServer(sysid=3, overrides=parse_param_overrides(
        ["MPC_THR_HOVER=0.42", "COM_OBL_RC_ACT=4"]))
    assert server.get_int("MAV_SYS_ID") == 3
    assert server.get_float("MPC_THR_HOVER") == struct.unpack("<f", struct.pack("<f", 0.42))[0]
    assert server.get_int("COM_OBL_RC_ACT") == 4


@pytest.mark.parametrize("item", [
    "MPC_THR_HOVER", "=0.4", "NOPE=1", "COM_OBL_RC_ACT=1.5", "MPC_THR_HOVER=abc",
    "MPC_THR_HOVER=nan", "MAV_SYS_ID=4"])
def test_bad_overrides_raise(item):
    with pytest.raises(ParamOverrideError):
        parse_param_overrides([item])


def test_typed_getters_reject_wrong_type_and_unknown_names():
    server = ParamServer()
    with pytest.raises(ParamValueError):
        server.get_int("MPC_THR_HOVER")
    with pytest.raises(ParamValueError):
        server.get_float("COM_OBL_RC_ACT")
    with pytest.raises(UnknownParamError):
        server.get("NOPE")


def test_changes_are_announced_on_the_other_links():
    # PX4's parameter manager sends a changed parameter on every MAVLink instance.
    server = ParamServer()
    for link in ("api", "gcs"):
        assert server.poll(0.0, link) == []
    msg = Gcs().send(mavlink2.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", 0.45, REAL32))
    [echo] = server.handle(msg, 0.1, "api")
    assert server.poll(0.2, "api") == []  # the echo was the answer there
    [pv] = Gcs.receive(server.poll(0.2, "gcs"))
    assert (pv.param_id, pv.param_value) == ("MPC_THR_HOVER", echo.param_value)
    assert server.poll(0.3, "gcs") == []  # once
    server.handle(msg, 0.4, "api")  # same value again: no change, nothing announced
    assert server.poll(0.5, "gcs") == []


def test_local_set_is_announced_on_every_link():
    server = ParamServer()
    server.poll(0.0, "api")
    server.poll(0.0, "gcs")
    server.set("MIS_TAKEOFF_ALT", 5.0)
    for link in ("api", "gcs"):
        [pv] = Gcs.receive(server.poll(0.1, link))
        assert (pv.param_id, pv.param_value, pv.param_type) == ("MIS_TAKEOFF_ALT", 5.0, REAL32)
    assert mavutil.mavlink.MAV_PARAM_TYPE_REAL32 == REAL32

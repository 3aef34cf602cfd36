"""PARAM protocol of the real ``sitl-mock`` process against the real MAVSDK library.

MAVSDK (native binding of the ``mavsdk`` 4.x wheel) reads and writes parameters on the
vehicle's API link; an independent pymavlink client on the vehicle's GCS link checks
that the vehicle itself holds what MAVSDK wrote (MAVSDK could answer from its cache).
Expected values: PX4's defaults (parameter reference), the ``--param`` override given
on the command line. Floats compare exactly against their float32 value: the wire and
the vehicle hold float32, nothing else rounds.
"""

from __future__ import annotations

import struct
import time

import pytest
from mavsdk.plugins.param import Param, ParamError, ParamResult
from pymavlink import mavutil

from sitl_mock.px4.params import PX4_PARAMS

pytestmark = pytest.mark.integration

DISCOVERY_TIMEOUT_S = 15.0
HOVER_OVERRIDE = 0.42


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def start_mock(procs, free_udp_ports, *extra: str):
    api_port, gcs_port = free_udp_ports(2)
    procs.start("sitl-mock", "--vehicles", "1", "--duration-s", "120",
                "--api-port-base", str(api_port), "--api-local-port-base", "0",
                "--gcs-port", str(gcs_port), "--gcs-local-port-base", "0", *extra)
    return api_port, gcs_port


def gcs_read(gcs, name: str, timeout_s: float = 5.0):
    """PARAM_VALUE of ``name`` read by pymavlink on the GCS link (bounded retries)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
        end = min(deadline, time.monotonic() + 0.5)
        while time.monotonic() < end:
            msg = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
            if msg is not None and msg.param_id == name and msg.get_srcSystem() == 1:
                return msg
    raise AssertionError(f"no PARAM_VALUE for {name} within {timeout_s} s")


def wire_value(msg):
    if msg.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32:
        return struct.unpack("<i", struct.pack("<f", msg.param_value))[0]
    return msg.param_value


@pytest.fixture
def vehicle(procs, free_udp_ports, mavsdk_autopilot):
    """(MAVSDK Param plugin, pymavlink GCS connection) on a fresh mock."""
    api_port, gcs_port = start_mock(procs, free_udp_ports, "--param", f"MPC_THR_HOVER={HOVER_OVERRIDE}")
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255,
                                     source_component=190)
    try:
        with mavsdk_autopilot(api_port, DISCOVERY_TIMEOUT_S) as system:
            yield Param(system), gcs
    finally:
        gcs.close()


def test_mavsdk_reads_px4_defaults_and_cli_override(vehicle):
    param, _ = vehicle
    assert param.get_param_float("MPC_THR_HOVER") == f32(HOVER_OVERRIDE)  # --param override
    assert param.get_param_float("COM_OF_LOSS_T") == 1.0   # PX4 default
    assert param.get_param_float("MIS_TAKEOFF_ALT") == 2.5  # PX4 default
    assert param.get_param_int("COM_OBL_RC_ACT") == 0       # PX4 default (Position)
    assert param.get_param_int("SYS_AUTOSTART") == 10015    # INT32 bytewise, not float-cast


def test_mavsdk_type_mismatch_is_reported(vehicle):
    param, _ = vehicle
    with pytest.raises(ParamError) as exc:
        param.get_param_float("COM_OBL_RC_ACT")  # an INT32 parameter
    assert exc.value.result == ParamResult.WRONG_TYPE


def test_mavsdk_set_then_vehicle_holds_it(vehicle):
    param, gcs = vehicle
    param.set_param_int("COM_OBL_RC_ACT", 4)
    param.set_param_float("MIS_TAKEOFF_ALT", 5.0)
    assert param.get_param_int("COM_OBL_RC_ACT") == 4
    assert param.get_param_float("MIS_TAKEOFF_ALT") == 5.0
    # the vehicle itself, asked by another client on another link
    act = gcs_read(gcs, "COM_OBL_RC_ACT")
    assert act.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32 and wire_value(act) == 4
    alt = gcs_read(gcs, "MIS_TAKEOFF_ALT")
    assert alt.param_type == mavutil.mavlink.MAV_PARAM_TYPE_REAL32 and wire_value(alt) == 5.0


def test_mavsdk_get_all_params_lists_the_px4_table(vehicle):
    param, _ = vehicle
    every = param.get_all_params()
    ints = {p.name: p.value for p in every.int_params}
    floats = {p.name: p.value for p in every.float_params}
    assert set(ints) | set(floats) == set(PX4_PARAMS)
    assert {n for n, d in PX4_PARAMS.items() if d.ptype.name == "INT32"} == set(ints)
    assert ints["MAV_SYS_ID"] == 1 and floats["MPC_THR_HOVER"] == f32(HOVER_OVERRIDE)

"""Property tests (hypothesis) of the three MAVLink receive paths: any bytes, and any
well-formed frame of a decoded message type with any field bytes (the CRC right), never
raise and never leave a non-finite value behind. Complements the seeded fuzz target
(fuzz/fuzz_receive.py), whose generator is ours; here hypothesis chooses and shrinks."""

from __future__ import annotations

import math
import socket

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from companion.agent import Observations
from companion.app import decode_into
from companion.link.plausibility import InputGate
from companion.link.swarm_bus import Received, SwarmBus, parse_swarm
from companion.neighbours import NeighbourTable
from sitl_mock.io.link import Codec, crc_mcrf4xx
from sitl_mock.px4.param_server import ParamServer

DECODED_IDS = (0, 2, 23, 31, 32, 76, 77, 82, 84, 105, 242, 252, 331)
"""HEARTBEAT, SYSTEM_TIME, PARAM_SET, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, COMMAND_LONG,
COMMAND_ACK, SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED, HIGHRES_IMU,
HOME_POSITION, NAMED_VALUE_INT, ODOMETRY."""


def _frame(msgid: int, payload: bytes, sysid: int, compid: int) -> bytes:
    cls = mavlink.mavlink_map[msgid]
    payload = payload[: cls.unpacker.size] or b"\0"
    hdr = bytes((0xFD, len(payload), 0, 0, 0, sysid, compid, msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16))
    crc = crc_mcrf4xx(hdr[1:] + payload + bytes((cls.crc_extra,)))
    return hdr + payload + crc.to_bytes(2, "little")


frames = st.one_of(
    st.binary(max_size=400),
    st.builds(_frame, st.sampled_from(DECODED_IDS), st.binary(min_size=1, max_size=255),
              st.sampled_from([1, 2, 245]), st.sampled_from([1, 191, 190])),
)

_S = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
_S.bind(("127.0.0.1", 0))
_PORT = _S.getsockname()[1]
_S.close()


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(frames, min_size=1, max_size=8))
def test_mock_codec_and_param_server_never_raise_or_store_nonsense(datagrams):
    codec, params = Codec(1), ParamServer()
    for d in datagrams:
        for msg in codec.parse_datagram(d):
            if msg.get_type() in ParamServer.HANDLED_TYPES:
                params.handle(msg, 0.0)
    for name in params.names():
        v, spec = params.get(name), params.definition(name)
        assert math.isfinite(v)
        if name not in ("MAV_SYS_ID", "MAV_COMP_ID"):
            assert (spec.min is None or v >= spec.min) and (spec.max is None or v <= spec.max)


@settings(max_examples=400, deadline=None)
@given(st.lists(frames, min_size=1, max_size=8))
def test_companion_decode_never_raises_and_keeps_only_finite(datagrams):
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    gate, o = InputGate(autopilot=12, vehicle_type=2), Observations()
    for d in datagrams:
        for msg in parser.parse_buffer(d) or []:
            if msg.get_type() != "BAD_DATA":
                decode_into(o, msg, gate)
    for _, *arrays in o.imu + o.attitude + o.position:
        assert all(np.isfinite(a).all() for a in arrays)
    if o.home is not None:
        assert np.isfinite(o.home[0]).all()


@settings(max_examples=400, deadline=None)
@given(st.lists(frames, min_size=1, max_size=8))
def test_swarm_bus_never_raises_and_table_stays_finite(datagrams):
    bus = SwarmBus(parse_swarm(f"fanout:127.0.0.1:{max(1, _PORT - 2)}"), 2, (1, 2))
    try:
        table, out = NeighbourTable(2), Received()
        for d in datagrams:
            bus.datagram(d, out)
        for r in out.reports:
            table.update(r)
        v = table.view(1.8e9)
        assert np.isfinite(v.pos_ned_m).all() and np.isfinite(v.vel_ned_m_s).all()
    finally:
        bus.close()

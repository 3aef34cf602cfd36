"""The mock's own MAVLink encoder puts the same bytes on the wire as pymavlink.

Reference: pymavlink's generated ``msg.pack(mav)`` (the MAVLink 2 reference encoder in
Python: payload struct, trailing-zero truncation, header, CRC-16/MCRF4XX with CRC_EXTRA)
and pymavlink's pure-Python X.25 accumulator for the checksum alone; the CRC catalogue
check value of CRC-16/MCRF4XX ("123456789" -> 0x6F91). Comparisons are exact (bytes
equal): an encoder is either byte-identical or wrong, there is no tolerance.
"""

from __future__ import annotations

import random

import pytest

from sitl_mock.io.link import MAV, Codec, crc_mcrf4xx, decode_frame, encode_frame, frame_parts
from sitl_mock.px4.telemetry import GCS_RATES_HZ, ONBOARD_RATES_HZ, Telemetry, VehicleStatus
from sitl_mock.samples import AttitudeSetpoint, EstimatorHealth, EstimatorOrigin, PositionSetpointSample, TelemetrySample

_INT_RANGES = {
    "uint8_t": (0, 0xFF), "int8_t": (-0x80, 0x7F), "uint16_t": (0, 0xFFFF),
    "int16_t": (-0x8000, 0x7FFF), "uint32_t": (0, 0xFFFFFFFF), "int32_t": (-0x80000000, 0x7FFFFFFF),
    "uint64_t": (0, 0xFFFFFFFFFFFFFFFF), "int64_t": (-0x8000000000000000, 0x7FFFFFFFFFFFFFFF),
}


def _value(ftype: str, rng: random.Random, zero: bool) -> float | int:
    if ftype in ("float", "double"):
        return 0.0 if zero else rng.uniform(-1e4, 1e4)
    lo, hi = _INT_RANGES[ftype]
    return 0 if zero else rng.randint(lo, hi)


def _random_message(cls: type, rng: random.Random, zero_tail: bool) -> object:
    """An instance of ``cls`` with random field values; with ``zero_tail`` the last wire
    fields are zero (exercises MAVLink 2 payload truncation)."""
    by_name = dict(zip(cls.fieldnames, cls.fieldtypes))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    n_wire = len(cls.ordered_fieldnames)
    zero_from = rng.randint(0, n_wire) if zero_tail else n_wire
    zero_names = set(cls.ordered_fieldnames[zero_from:])
    args = []
    for name in cls.fieldnames:
        ftype, n, zero = by_name[name], lengths[name], name in zero_names
        args.append([_value(ftype, rng, zero) for _ in range(n)] if n else _value(ftype, rng, zero))
    return cls(*args)


def _covered_types() -> list[type]:
    return sorted((c for c in MAV.mavlink_map.values() if "s" not in c.unpacker.format),
                  key=lambda c: c.id)


def test_crc_matches_catalogue_check_value_and_pymavlink():
    assert crc_mcrf4xx(b"123456789") == 0x6F91  # CRC RevEng catalogue, CRC-16/MCRF4XX "check"
    rng = random.Random(3)
    for _ in range(500):
        data = bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
        start = rng.randrange(0x10000)
        ref = MAV._x25crc_slow()
        ref.crc = start
        ref.accumulate(data)
        assert crc_mcrf4xx(data, start) == ref.crc


@pytest.mark.parametrize("zero_tail", [False, True])
def test_every_dialect_message_without_strings_packs_identically(zero_tail: bool):
    types = _covered_types()
    assert len(types) > 150  # the common dialect: most message types have no char fields
    rng = random.Random(11 + zero_tail)
    for cls in types:
        for _ in range(3):
            msg = _random_message(cls, rng, zero_tail)
            seq, sysid, compid = rng.randrange(256), rng.randint(1, 255), rng.randint(0, 255)
            mav = MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)
            mav.seq = seq
            ref = msg.pack(mav)
            assert encode_frame(msg, seq, sysid, compid) == ref, cls.msgname


def test_a_run_of_frames_equals_pymavlink_packing_each_in_turn():
    """Codec.encode_many_parts (one call per tick's messages) against pymavlink's pack of each
    message with its own sequence number, across the 255 -> 0 wrap."""
    types = _covered_types()
    rng = random.Random(5)
    msgs = [_random_message(rng.choice(types), rng, bool(rng.randrange(2))) for _ in range(300)]
    codec, ref = Codec(7, compid=1), MAV.MAVLink(None, srcSystem=7, srcComponent=1)
    codec.mav.seq = ref.seq = 200
    out = codec.encode_many_parts([frame_parts(m) for m in msgs])
    frames = []
    for m in msgs:  # pymavlink's pack leaves the sequence to its send(): advance it here
        frames.append(m.pack(ref))
        ref.seq = (ref.seq + 1) & 0xFF
    assert out == b"".join(frames)
    assert codec.mav.seq == ref.seq == (200 + 300) % 256
    assert codec.stats.sent == 300


def test_string_messages_fall_back_to_pymavlink():
    msg = MAV.MAVLink_param_value_message(b"MPC_THR_HOVER", 0.5, 9, 100, 3)
    assert encode_frame(msg, 0, 1, 1) is None
    codec, ref = Codec(4), MAV.MAVLink(None, srcSystem=4, srcComponent=1)
    assert codec.encode(msg) == msg.pack(ref)


def _sample(rng: random.Random, t_us: int) -> TelemetrySample:
    def v(k: int, s: float = 10.0) -> tuple:
        return tuple(rng.uniform(-s, s) for _ in range(k))
    return TelemetrySample(t_us, v(3), v(3), v(4, 1.0), v(3, 1.0), v(3), v(3, 1.0),
                           47.39 + rng.uniform(-1e-3, 1e-3), 8.54 + rng.uniform(-1e-3, 1e-3),
                           488.0 + rng.uniform(0, 20), rng.uniform(0, 20), v(3),
                           att_sp=AttitudeSetpoint(v(4, 1.0), v(3, 1.0), rng.uniform(0, 1)),
                           pos_sp=PositionSetpointSample(v(3), v(3), rng.uniform(-3, 3)),
                           estimator=EstimatorHealth(*(rng.uniform(0, 1) for _ in range(5))))


def test_telemetry_stream_bytes_equal_pymavlink_over_seq_wrap():
    """A minute of both links' streams: same frames as pymavlink, sequence numbers included."""
    rng = random.Random(5)
    status = VehicleStatus(157, 0x04030000, 4, 2, (47.39, 8.54, 488.0), (0.0, 0.0, 0.0), 2, 5, 3, 1)
    for rates in (ONBOARD_RATES_HZ, GCS_RATES_HZ):
        tel = Telemetry(rates, (1.0, 0.0087, 0.1), EstimatorOrigin((4.0, -2.0, 0.0), (47.39, 8.54, 488.0)))
        codec = Codec(3)
        ref = MAV.MAVLink(None, srcSystem=3, srcComponent=1)
        for k in range(3000):
            t_us = k * 20_000
            s = _sample(rng, t_us)
            for mid in tel.due(t_us):
                msg = tel.build(mid, s, status)
                if msg is None:  # GPS_GLOBAL_ORIGIN after its first send (PX4 sends it on change)
                    continue
                expected = msg.pack(ref)
                ref.seq = (ref.seq + 1) & 0xFF
                assert codec.encode(msg) == expected, (k, mid)
        assert codec.mav.seq == ref.seq


def test_signed_link_uses_pymavlink_signing():
    key = bytes(range(32))
    codec = Codec(2, signing_key=key)
    ref = MAV.MAVLink(None, srcSystem=2, srcComponent=1)
    ref.signing.secret_key, ref.signing.sign_outgoing = key, True
    msg = MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)
    out = codec.encode(msg)
    ref.signing.timestamp = int.from_bytes(out[-12:-6], "little")  # the codec stamps with the wall clock
    assert out == msg.pack(ref)


def _same_decoded(a: object, b: object) -> bool:
    return (type(a) is type(b) and a.to_dict() == b.to_dict() and a.get_msgbuf() == b.get_msgbuf()
            and a.get_header().__dict__ == b.get_header().__dict__ and a._payload == b._payload
            and a._crc == b._crc and a.get_signed() == b.get_signed())


@pytest.mark.parametrize("zero_tail", [False, True])
def test_every_dialect_message_without_strings_decodes_identically(zero_tail: bool):
    """decode_frame builds the object pymavlink's decode builds (fields, header, buffers)."""
    rng = random.Random(21 + zero_tail)
    parser = MAV.MAVLink(None)
    for cls in _covered_types():
        for _ in range(3):
            sender = MAV.MAVLink(None, srcSystem=rng.randint(1, 255), srcComponent=rng.randint(0, 255))
            sender.seq = rng.randrange(256)
            frame = _random_message(cls, rng, zero_tail).pack(sender)
            fast = decode_frame(bytearray(frame))
            assert fast is not None, cls.msgname
            assert _same_decoded(fast, parser.decode(bytearray(frame))), cls.msgname


def test_decode_leaves_bad_crc_signed_and_v1_frames_to_pymavlink():
    sender = MAV.MAVLink(None, srcSystem=7, srcComponent=191)
    frame = bytearray(MAV.MAVLink_set_attitude_target_message(
        1234, 7, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.1, 0.2, 0.3, 0.5).pack(sender))
    assert decode_frame(frame) is not None
    bad = bytearray(frame)
    bad[-1] ^= 0x01
    assert decode_frame(bad) is None
    signer = MAV.MAVLink(None, srcSystem=7, srcComponent=191)
    signer.signing.secret_key, signer.signing.sign_outgoing = bytes(32), True
    assert decode_frame(bytearray(MAV.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(signer))) is None
    v1 = bytearray(MAV.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(sender, force_mavlink1=True))
    assert decode_frame(v1) is None
    assert decode_frame(bytearray(MAV.MAVLink_param_value_message(b"X", 0.5, 9, 1, 0).pack(sender))) is None


def test_codec_drops_by_reason_as_before():
    """Bad CRC is still counted by pymavlink's verdict through the codec."""
    sender = MAV.MAVLink(None, srcSystem=9, srcComponent=191)
    good = MAV.MAVLink_set_attitude_target_message(1, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5).pack(sender)
    bad = bytearray(good)
    bad[-2] ^= 0xFF
    codec = Codec(1)
    msgs = codec.parse_datagram(bytes(good) + bytes(bad))
    assert [m.get_type() for m in msgs] == ["SET_ATTITUDE_TARGET"]
    assert codec.stats.dropped == {"bad_crc": 1}

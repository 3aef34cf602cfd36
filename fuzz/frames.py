"""Hostile MAVLink frames for the receive paths: random, mutated and well-formed-but-implausible.

Every generator takes an ``np.random.Generator`` (a run is reproducible from its seed) and
returns bytes ready to send as one UDP datagram or feed to a parser. Kinds:

- ``junk``: random bytes (sometimes starting with a MAVLink magic byte);
- ``mutated``: a valid frame with bits flipped, bytes overwritten, cut or extended;
  half of them with the CRC fixed afterwards, so they pass the checksum and reach the
  decoders with arbitrary field contents;
- ``random_payload``: a frame of a random known message id whose payload is random bytes
  (CRC right: NaN/inf/denormal floats and any integer arrive decoded);
- ``implausible``: well-formed frames of the messages the companion and the swarm bus
  decode (HIGHRES_IMU, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, HOME_POSITION,
  SYSTEM_TIME, HEARTBEAT, COMMAND_ACK, ODOMETRY, NAMED_VALUE_INT) and the mock handles
  (PARAM_SET, COMMAND_LONG, SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED), with
  NaN, inf, huge values, a zero quaternion, time 0 or far ahead, a position jump.

``sysids``/``compids`` choose the source of well-formed frames: pass the victim's own
(vehicle sysid, compid 1) to spoof its autopilot.
"""

from __future__ import annotations

import math
import struct
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sitl_mock.io.link import crc_mcrf4xx

SPECIALS = (math.nan, math.inf, -math.inf, 3.0e38, -3.0e38, 1.0e9, 0.0, -0.0, 1e-45)
"""Float values no sensor produces (float32 max, denormal min, NaN, infinities, a 1e9 jump)."""

_MSG_IDS = tuple(sorted(mavlink.mavlink_map))
_HDR = struct.Struct("<BBBBBBBHB")


def frame(msgid: int, payload: bytes, seq: int, sysid: int, compid: int, crc_ok: bool = True) -> bytes:
    """A MAVLink 2 frame (unsigned) of ``payload`` with the message's CRC extra."""
    cls = mavlink.mavlink_map.get(msgid)
    extra = cls.crc_extra if cls is not None else 0
    payload = payload[:255]
    hdr = _HDR.pack(0xFD, len(payload), 0, 0, seq & 0xFF, sysid & 0xFF, compid & 0xFF, msgid & 0xFFFF, msgid >> 16)
    body = hdr[1:] + payload
    crc = crc_mcrf4xx(body + bytes((extra,)))
    if not crc_ok:
        crc ^= 0x5A5A
    return hdr[:1] + body + struct.pack("<H", crc)


def refix_crc(buf: bytes) -> bytes:
    """``buf`` with the CRC of its first frame recomputed (a mutated frame that passes the check)."""
    if len(buf) < 12 or buf[0] != 0xFD:
        return buf
    end = 10 + buf[1]
    if len(buf) < end + 2:
        return buf
    msgid = buf[7] | (buf[8] << 8) | (buf[9] << 16)
    cls = mavlink.mavlink_map.get(msgid)
    extra = cls.crc_extra if cls is not None else 0
    crc = crc_mcrf4xx(bytes(buf[1:end]) + bytes((extra,)))
    return bytes(buf[:end]) + struct.pack("<H", crc) + bytes(buf[end + 2:])


class FrameSource:
    """Hostile frames from a seed, spoofing ``sysid``/``compid`` in the well-formed ones."""

    def __init__(self, rng: np.random.Generator, sysid: int = 1, compid: int = 1) -> None:
        self.rng = rng
        self.sysid, self.compid = sysid, compid
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.kinds: dict[str, Callable[[], bytes]] = {
            "junk": self.junk, "mutated": self.mutated, "random_payload": self.random_payload,
            "implausible": self.implausible,
        }

    # ------------------------------------------------------------ helpers
    def _f(self) -> float:
        return float(SPECIALS[int(self.rng.integers(len(SPECIALS)))])

    def _maybe(self, normal: float) -> float:
        return self._f() if self.rng.random() < 0.5 else normal

    def _src(self) -> tuple[int, int]:
        r = self.rng.random()
        if r < 0.7:
            return self.sysid, self.compid
        if r < 0.85:
            return self.sysid, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
        return int(self.rng.integers(0, 256)), int(self.rng.integers(0, 256))

    def _pack(self, msg) -> bytes:  # type: ignore[no-untyped-def]
        sysid, compid = self._src()
        self.mav.srcSystem, self.mav.srcComponent = sysid, compid
        buf = msg.pack(self.mav, force_mavlink1=False)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return bytes(buf)

    # ------------------------------------------------------------ kinds
    def junk(self) -> bytes:
        n = int(self.rng.integers(0, 300))
        b = bytearray(self.rng.integers(0, 256, n, dtype=np.uint8).tobytes())
        if b and self.rng.random() < 0.5:
            b[0] = 0xFD if self.rng.random() < 0.8 else 0xFE
        return bytes(b)

    def random_payload(self) -> bytes:
        msgid = int(_MSG_IDS[int(self.rng.integers(len(_MSG_IDS)))])
        if self.rng.random() < 0.3:  # the decoded types more often
            msgid = int(self.rng.choice([105, 31, 32, 242, 2, 0, 77, 331, 252, 23, 76, 82, 84]))
        cls = mavlink.mavlink_map[msgid]
        n = int(self.rng.integers(1, cls.unpacker.size + 1))
        payload = self.rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        sysid, compid = self._src()
        return frame(msgid, payload, int(self.rng.integers(256)), sysid, compid, crc_ok=self.rng.random() < 0.9)

    def mutated(self) -> bytes:
        b = bytearray(self.implausible() if self.rng.random() < 0.3 else self.valid())
        for _ in range(int(self.rng.integers(1, 6))):
            op = int(self.rng.integers(5))
            if op == 0 and b:  # bit flip
                i = int(self.rng.integers(len(b)))
                b[i] ^= 1 << int(self.rng.integers(8))
            elif op == 1 and b:  # byte overwrite
                b[int(self.rng.integers(len(b)))] = int(self.rng.integers(256))
            elif op == 2 and b:  # cut
                del b[int(self.rng.integers(len(b))):]
            elif op == 3:  # extend with junk
                b += self.rng.integers(0, 256, int(self.rng.integers(1, 40)), dtype=np.uint8).tobytes()
            else:  # two frames in one datagram
                b += self.valid()
        out = bytes(b)
        return refix_crc(out) if self.rng.random() < 0.5 else out

    def valid(self) -> bytes:
        """A plausible frame of one of the decoded types (the seed of a mutation)."""
        m = mavlink
        choice = int(self.rng.integers(6))
        t = int(self.rng.integers(1, 100_000))
        msg = [
            lambda: m.MAVLink_attitude_quaternion_message(t, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            lambda: m.MAVLink_highres_imu_message(t * 1000, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 20.0, 0xFFFF),
            lambda: m.MAVLink_local_position_ned_message(t, 0.0, 0.0, -5.0, 0.0, 0.0, 0.0),
            lambda: m.MAVLink_heartbeat_message(2, 12, 129, 6 << 16, 4, 3),
            lambda: m.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", 0.5, 9),
            lambda: m.MAVLink_command_long_message(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0),
        ][choice]()
        return self._pack(msg)

    def implausible(self) -> bytes:
        m, f, mb = mavlink, self._f, self._maybe
        t_ms = int(self.rng.choice([0, 1, 2**32 - 1, int(self.rng.integers(0, 2**32))]))
        q = [mb(1.0), mb(0.0), mb(0.0), mb(0.0)]
        if self.rng.random() < 0.3:
            q = [0.0, 0.0, 0.0, 0.0]
        build = [
            lambda: m.MAVLink_attitude_quaternion_message(t_ms, *q, mb(0.0), mb(0.0), mb(0.0)),
            lambda: m.MAVLink_highres_imu_message(t_ms * 1000, mb(0.0), mb(0.0), mb(-9.81), mb(0.0), mb(0.0),
                                                  mb(0.0), 0, 0, 0, 0, 0, 0, 20.0, 0xFFFF),
            lambda: m.MAVLink_local_position_ned_message(t_ms, mb(0.0), mb(0.0), mb(-5.0), mb(0.0), mb(0.0), mb(0.0)),
            lambda: m.MAVLink_home_position_message(int(self.rng.integers(-2**31, 2**31)),
                                                    int(self.rng.integers(-2**31, 2**31)),
                                                    int(self.rng.integers(-2**31, 2**31)), mb(0.0), mb(0.0), mb(0.0),
                                                    q, mb(0.0), mb(0.0), mb(0.0)),
            lambda: m.MAVLink_system_time_message(int(self.rng.integers(0, 2**63)), t_ms),
            lambda: m.MAVLink_heartbeat_message(int(self.rng.integers(256)), int(self.rng.integers(256)),
                                                int(self.rng.integers(256)), int(self.rng.integers(0, 2**32)),
                                                int(self.rng.integers(256)), 3),
            lambda: m.MAVLink_command_ack_message(int(self.rng.integers(0, 65536)), int(self.rng.integers(256)),
                                                  0, 0, 0, 0),
            lambda: m.MAVLink_odometry_message(int(self.rng.integers(0, 2**63)), int(self.rng.integers(256)),
                                               int(self.rng.integers(256)), mb(0.0), mb(0.0), mb(-5.0), q,
                                               mb(0.0), mb(0.0), mb(0.0), f(), f(), f(), [f()] * 21, [f()] * 21,
                                               0, 0, 100),
            lambda: m.MAVLink_named_value_int_message(t_ms, b"T0_UTC", int(self.rng.integers(-2**31, 2**31))),
            lambda: m.MAVLink_param_set_message(1, 1, self._param_name(), f(), int(self.rng.choice([6, 9, 1, 0]))),
            lambda: m.MAVLink_command_long_message(1, 1, int(self.rng.choice([400, 176, 22, 21, 192, 300, 511, 512,
                                                                               224, 185, 20])),
                                                   0, f(), f(), f(), f(), f(), f(), f()),
            lambda: m.MAVLink_set_attitude_target_message(t_ms, 1, 1, int(self.rng.integers(256)), q, f(), f(), f(),
                                                          mb(0.5)),
            lambda: m.MAVLink_set_position_target_local_ned_message(t_ms, 1, 1, 1, int(self.rng.integers(65536)),
                                                                    f(), f(), f(), f(), f(), f(), f(), f(), f(),
                                                                    f(), f()),
        ]
        return self._pack(build[int(self.rng.integers(len(build)))]())

    def _param_name(self) -> bytes:
        names = (b"MPC_THR_HOVER", b"COM_OF_LOSS_T", b"COM_OBL_RC_ACT", b"MIS_TAKEOFF_ALT", b"NAV_RCL_ACT",
                 b"COM_DISARM_LAND", b"MAV_SYS_ID")
        return names[int(self.rng.integers(len(names)))]

    def next(self) -> tuple[str, bytes]:
        """One frame of a random kind: (kind, bytes)."""
        kind = ("junk", "mutated", "random_payload", "implausible")[int(self.rng.integers(4))]
        return kind, self.kinds[kind]()

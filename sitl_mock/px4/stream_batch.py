"""The sample-driven streams of every vehicle filled at once, as MAVLink 2 payload rows.

``sitl_mock.px4.telemetry`` fills one message object per vehicle and link and packs it; at
PX4's rates that is about 13 frames per vehicle per 20 ms tick, and that per-message Python
set how many vehicles the mock could run. Here one compiled pass (:func:`fill_kernel`)
writes, for every vehicle, the varying fields of each due message straight into its
payload row: the field offsets and wire types come from pymavlink's generated class
(:func:`wire_dtype`, :func:`field_layout`), the values are computed as telemetry.py's
fillers compute them (the same formulas in double precision, ``round`` half to even), and
the tests hold every row to pymavlink's packing of those fillers' messages, byte for byte
(tests/unit/sitl_mock/test_stream_batch.py).

Constant fields (ODOMETRY's covariances, HIGHRES_IMU's magnetometer, NaN markers) come
from a template row per vehicle: the payload of that vehicle's prebuilt message
(:meth:`Telemetry.prebuilt`), written once. Messages filled from the commander's state, the
per-link GPS_GLOBAL_ORIGIN and anything a client requests stay on telemetry.py's path.

Pure: numpy, pymavlink's dialect and the kernels' ``njit``; the framing (header, sequence,
CRC) is ``sitl_mock.io.framing``'s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as MAV

from sitl_mock.base.kernels import njit
from sitl_mock.px4.telemetry import _PT_NO_ACC_YAW_RATE, _PT_POS_BITS, SEA_LEVEL_HPA
from sitl_mock.samples import SampleBlock

M = MAV

_NUMPY_TYPES = {
    "float": "<f4", "double": "<f8", "int8_t": "i1", "uint8_t": "u1", "uint8_t_mavlink_version": "u1",
    "int16_t": "<i2", "uint16_t": "<u2", "int32_t": "<i4", "uint32_t": "<u4", "int64_t": "<i8",
    "uint64_t": "<u8",
}


def wire_dtype(cls: type) -> np.dtype:
    """numpy dtype of ``cls``'s MAVLink 2 payload (extensions included): its fields in wire
    order, little-endian, packed; arrays as sub-arrays. Raises ValueError for char fields."""
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    fields = []
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
        t = types[name]
        if t not in _NUMPY_TYPES:
            raise ValueError(f"{cls.msgname}.{name}: {t} fields are not batched")
        fields.append((name, _NUMPY_TYPES[t], (n,)) if n else (name, _NUMPY_TYPES[t]))
    dt = np.dtype(fields)
    if dt.itemsize != cls.unpacker.size:
        raise ValueError(f"{cls.msgname}: dtype of {dt.itemsize} bytes, payload of {cls.unpacker.size}")
    return dt


K_GLOBAL, K_LOCAL, K_ODOM, K_ATT, K_IMU, K_ATTQ, K_ATT_TGT, K_POS_TGT, K_ALT, K_VFR, K_GPS, K_TIME, K_EST = range(13)

FIELDS: dict[int, tuple[int, tuple[str, ...]]] = {
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (K_GLOBAL, (
        "time_boot_ms", "lat", "lon", "alt", "relative_alt", "vx", "vy", "vz", "hdg")),
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (K_LOCAL, ("time_boot_ms", "x", "y", "z", "vx", "vy", "vz")),
    M.MAVLINK_MSG_ID_ODOMETRY: (K_ODOM, (
        "time_usec", "x", "y", "z", "q[0]", "q[1]", "q[2]", "q[3]", "vx", "vy", "vz", "rollspeed",
        "pitchspeed", "yawspeed")),
    M.MAVLINK_MSG_ID_ATTITUDE: (K_ATT, (
        "time_boot_ms", "roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed")),
    M.MAVLINK_MSG_ID_HIGHRES_IMU: (K_IMU, (
        "time_usec", "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro", "pressure_alt", "abs_pressure")),
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (K_ATTQ, (
        "time_boot_ms", "q1", "q2", "q3", "q4", "rollspeed", "pitchspeed", "yawspeed")),
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: (K_ATT_TGT, (
        "time_boot_ms", "q[0]", "q[1]", "q[2]", "q[3]", "body_roll_rate", "body_pitch_rate",
        "body_yaw_rate", "thrust")),
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: (K_POS_TGT, (
        "time_boot_ms", "x", "y", "z", "vx", "vy", "vz", "yaw", "type_mask")),
    M.MAVLINK_MSG_ID_ALTITUDE: (K_ALT, (
        "time_usec", "altitude_monotonic", "altitude_amsl", "altitude_local", "altitude_relative")),
    M.MAVLINK_MSG_ID_VFR_HUD: (K_VFR, ("groundspeed", "heading", "throttle", "alt", "climb")),
    M.MAVLINK_MSG_ID_GPS_RAW_INT: (K_GPS, ("time_usec", "lat", "lon", "alt", "alt_ellipsoid", "vel", "cog")),
    M.MAVLINK_MSG_ID_SYSTEM_TIME: (K_TIME, ("time_unix_usec", "time_boot_ms")),
    M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: (K_EST, (
        "time_usec", "vel_ratio", "pos_horiz_ratio", "pos_vert_ratio", "pos_horiz_accuracy",
        "pos_vert_accuracy")),
}
"""The streams filled from the sample alone, batched across vehicles: each one's kind (the
branch of :func:`fill_kernel` that computes it) and the fields it writes, in the order
the kernel computes them (``name[k]``: element k of an array field). The other fields
keep the template's bytes."""

SEND_IF: dict[int, str] = {
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: "att_on",
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: "pos_on",
}
"""Streams sent only while their loop runs (telemetry.Telemetry.build): the block's mask."""

_CODES = {"u1": 0, "i1": 1, "u2": 2, "i2": 3, "u4": 4, "i4": 5, "u8": 6, "i8": 7, "f4": 8, "f8": 9}
"""Wire type codes of the kernel: bytes = 1 << (code >> 1) for the integers."""
MAX_FIELDS = max(len(f) for _, f in FIELDS.values())
_POS_BITS = np.array(_PT_POS_BITS, dtype=np.int64)


def field_layout(mid: int) -> tuple[np.ndarray, np.ndarray]:
    """(offsets, type codes) in ``mid``'s payload of the fields FIELDS lists, padded to
    MAX_FIELDS (code -1: unused)."""
    dt = wire_dtype(M.mavlink_map[mid])
    offs = np.zeros(MAX_FIELDS, dtype=np.int64)
    codes = np.full(MAX_FIELDS, -1, dtype=np.int64)
    for k, name in enumerate(FIELDS[mid][1]):
        base, _, idx = name.partition("[")
        fdt, off = dt.fields[base][:2]
        elem = fdt.base if fdt.subdtype is not None else fdt
        offs[k] = off + (int(idx[:-1]) * elem.itemsize if idx else 0)
        codes[k] = _CODES[elem.str[1:]]
    return offs, codes


@njit(cache=True)
def fill_kernel(kinds, due, offs, codes, payload, n, t_us, unix_us, pos, vel, q, rates, acc, gyro,
                lat, lon, alt, rel, vel_frd, att_on, att_q, att_rates, att_thrust, pos_sp, vel_sp,
                yaw_sp, est, origin, pos_bits):  # pragma: no cover - compiled
    """Write the varying fields of every due slot's payload rows: slot s (kind ``kinds[s]``,
    due when ``due[s]``) holds vehicle i's payload in row s * n + i of ``payload``; the
    fields go at ``offs[s]`` with types ``codes[s]`` (:func:`field_layout`). Each value is
    computed as telemetry.py's filler computes it (double precision, ``round`` half to
    even, Python's float modulo), then stored as the wire type (float32 rounded to nearest,
    integers as two's complement, little-endian)."""
    v = np.zeros(offs.shape[1])
    f4 = np.zeros(1, dtype=np.float32)
    u4 = f4.view(np.uint32)
    f8 = np.zeros(1, dtype=np.float64)
    u8 = f8.view(np.uint64)
    ms = float((t_us // 1000) & 0xFFFFFFFF)
    tu = float(t_us)
    for s in range(kinds.shape[0]):
        if not due[s]:
            continue
        k = kinds[s]
        for i in range(n):
            w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
            yaw_rad = 0.0
            if k == K_GLOBAL or k == K_VFR or k == K_ATT:  # ZYX yaw, as rotation.yaw_of
                yaw_rad = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            yaw = math.degrees(yaw_rad)
            if k == K_GLOBAL:
                v[0] = ms
                v[1] = np.rint(lat[i] * 1e7)
                v[2] = np.rint(lon[i] * 1e7)
                v[3] = np.rint(alt[i] * 1000)
                v[4] = np.rint(rel[i] * 1000)
                for j in range(3):
                    v[5 + j] = min(32767.0, max(-32768.0, np.rint(vel[i, j] * 100)))
                v[8] = np.rint(yaw % 360.0 * 100) % 36000
            elif k == K_LOCAL:
                v[0] = ms
                for j in range(3):
                    v[1 + j] = pos[i, j] - origin[i, j]
                    v[4 + j] = vel[i, j]
            elif k == K_ODOM:
                v[0] = tu
                for j in range(3):
                    v[1 + j] = pos[i, j] - origin[i, j]
                    v[8 + j] = vel_frd[i, j]
                    v[11 + j] = rates[i, j]
                for j in range(4):
                    v[4 + j] = q[i, j]
            elif k == K_ATT:
                v[0] = ms
                v[1] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
                v[2] = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
                v[3] = yaw_rad
                for j in range(3):
                    v[4 + j] = rates[i, j]
            elif k == K_IMU:
                v[0] = tu
                for j in range(3):
                    v[1 + j] = acc[i, j]
                    v[4 + j] = gyro[i, j]
                v[7] = alt[i]
                v[8] = SEA_LEVEL_HPA * (1.0 - 2.25577e-5 * alt[i]) ** 5.25588  # ISA troposphere
            elif k == K_ATTQ:
                v[0] = ms
                for j in range(4):
                    v[1 + j] = q[i, j]
                for j in range(3):
                    v[5 + j] = rates[i, j]
            elif k == K_ATT_TGT:
                v[0] = ms
                for j in range(4):
                    v[1 + j] = att_q[i, j]
                for j in range(3):
                    v[5 + j] = att_rates[i, j]
                v[8] = att_thrust[i]
            elif k == K_POS_TGT:
                v[0] = ms
                mask = _PT_NO_ACC_YAW_RATE
                for j in range(3):
                    v[1 + j] = pos_sp[i, j] - origin[i, j]
                    v[4 + j] = vel_sp[i, j]
                    if not math.isfinite(pos_sp[i, j]):  # flown by velocity: marked ignored
                        mask |= pos_bits[j]
                v[7] = yaw_sp[i]
                v[8] = mask
            elif k == K_ALT:
                v[0] = tu
                v[1] = alt[i]
                v[2] = alt[i]
                v[3] = origin[i, 2] - pos[i, 2]
                v[4] = rel[i]
            elif k == K_VFR:
                v[0] = math.hypot(vel[i, 0], vel[i, 1])
                v[1] = math.floor(yaw % 360.0)  # int() of a value in [0, 360)
                v[2] = np.rint(100.0 * att_thrust[i]) if att_on[i] else 0.0
                v[3] = alt[i]
                v[4] = -vel[i, 2]
            elif k == K_GPS:
                v[0] = tu
                v[1] = np.rint(lat[i] * 1e7)
                v[2] = np.rint(lon[i] * 1e7)
                v[3] = np.rint(alt[i] * 1000)
                v[4] = v[3]
                v[5] = min(65534.0, np.rint(math.hypot(vel[i, 0], vel[i, 1]) * 100))
                v[6] = np.rint(math.degrees(math.atan2(vel[i, 1], vel[i, 0])) % 360.0 * 100) % 36000
            elif k == K_TIME:
                v[0] = float(unix_us)
                v[1] = ms
            else:  # K_EST
                v[0] = tu
                for j in range(5):
                    v[1 + j] = est[i, j]
            r = s * n + i
            for f in range(offs.shape[1]):
                c = codes[s, f]
                if c < 0:
                    break
                o = offs[s, f]
                if c == 8:
                    f4[0] = v[f]
                    bits = np.int64(u4[0])
                    nb = 4
                elif c == 9:
                    f8[0] = v[f]
                    bits = np.int64(u8[0])
                    nb = 8
                else:
                    bits = np.int64(v[f])
                    nb = 1 << (c >> 1)
                for b in range(nb):
                    payload[r, o + b] = (bits >> (8 * b)) & 0xFF


class BatchFiller:
    """The payload rows of the batched streams of a fixed swarm of N vehicles, in slots of
    N rows (slot k: ``mids[k]``) of a matrix whose later rows the caller may use.

    ``templates[mid]``: per vehicle, the full payload of its prebuilt message (bytes):
    the constant fields; ``origin_ned`` (N, 3): each vehicle's estimator origin;
    ``extra_rows``: rows after the slots."""

    def __init__(self, templates: dict[int, list[bytes]], origin_ned: np.ndarray, extra_rows: int = 0) -> None:
        self.mids = list(templates)
        self.origin_ned = np.ascontiguousarray(np.asarray(origin_ned, dtype=float).reshape(-1, 3))
        self.n = n = len(self.origin_ned)
        self.kinds = np.array([FIELDS[mid][0] for mid in self.mids], dtype=np.int64)
        layouts = [field_layout(mid) for mid in self.mids]
        self.offs = np.array([o for o, _ in layouts], dtype=np.int64).reshape(-1, MAX_FIELDS)
        self.codes = np.array([c for _, c in layouts], dtype=np.int64).reshape(-1, MAX_FIELDS)
        self.sizes = [M.mavlink_map[mid].unpacker.size for mid in self.mids]
        self.payload = np.zeros((len(self.mids) * n + extra_rows, 255), dtype=np.uint8)
        for k, mid in enumerate(self.mids):
            for i, row in enumerate(templates[mid]):
                self.payload[k * n + i, :len(row)] = np.frombuffer(row, dtype=np.uint8)

    def grow(self, rows: int) -> None:
        """Make room for at least ``rows`` rows in all (the slots kept)."""
        if rows > self.payload.shape[0]:
            bigger = np.zeros((2 * rows, self.payload.shape[1]), dtype=np.uint8)
            bigger[:self.payload.shape[0]] = self.payload
            self.payload = bigger

    def fill(self, due: np.ndarray, b: SampleBlock) -> None:
        """Write slot k's rows where ``due[k]``, from ``b``'s tick."""
        fill_kernel(self.kinds, due, self.offs, self.codes, self.payload, self.n, b.t_us,
                    b.time_unix_us, b.pos_ned, b.vel_ned, b.q_wxyz, b.rates_frd, b.accel_frd,
                    b.gyro_frd, b.lat_deg, b.lon_deg, b.alt_amsl_m, b.rel_alt_m, b.vel_frd, b.att_on,
                    b.att_q_wxyz, b.att_rates_frd, b.att_thrust_norm, b.pos_sp_ned, b.vel_sp_ned,
                    b.yaw_sp_rad, b.estimator, self.origin_ned, _POS_BITS)


def payload_of(msg: Any) -> bytes:
    """The full payload of ``msg`` (no trailing-zero cut) as pymavlink's ``Struct`` packs it."""
    cls = type(msg)
    values = []
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
        v = getattr(msg, name)
        values.extend(list(v)[:n] if n else [v])
    return cls.unpacker.pack(*values)

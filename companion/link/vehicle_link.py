"""Typed access to one vehicle over a pymavlink connection: receive, filter, send.

Only messages from the vehicle's autopilot (its sysid, compid 1) are passed on; others
(a GCS, another vehicle on a shared port, our own echoes) are counted and ignored, as are
frames pymavlink could not parse (BAD_DATA: garbage, truncated, bad CRC, unknown id).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from companion.link.connection import LinkError
from companion.link.wire import ATTITUDE_AND_THRUST, COMPID_AUTOPILOT
from companion.link.offboard import SendCommand
from companion.link.tlog import TlogWriter


@dataclass
class LinkCounters:
    received: int = 0
    accepted: int = 0
    bad_frames: int = 0
    other_source: int = 0
    by_type: Counter = field(default_factory=Counter)


class VehicleLink:
    """The companion's end of the onboard link to one autopilot."""

    def __init__(self, conn, vehicle_sysid: int, tlog: TlogWriter | None = None) -> None:  # type: ignore[no-untyped-def]
        self.conn = conn
        self.sysid = vehicle_sysid
        self.counters = LinkCounters()
        self.tlog = tlog

    def _send(self, msg) -> None:  # type: ignore[no-untyped-def]
        self.conn.mav.send(msg)
        if self.tlog is not None:
            self.tlog.write(msg)

    def recv(self, timeout_s: float):  # type: ignore[no-untyped-def]
        """Next message from our autopilot, or None after ``timeout_s`` of wall time
        (``timeout_s`` <= 0: only what is already waiting, without blocking)."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining > 0:
                msg = self.conn.recv_match(blocking=True, timeout=remaining)
            else:
                msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return None
            self.counters.received += 1
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                self.counters.bad_frames += 1
                continue
            if self.tlog is not None:
                self.tlog.write(msg)
            if msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != COMPID_AUTOPILOT:
                self.counters.other_source += 1
                continue
            self.counters.accepted += 1
            self.counters.by_type[mtype] += 1
            return msg

    def send_command(self, cmd: SendCommand) -> None:
        p = cmd.params
        self._send(self.conn.mav.command_long_encode(self.sysid, COMPID_AUTOPILOT, cmd.command, 0, *p))

    def send_attitude_target(
        self, time_boot_ms: int, quat_wxyz: np.ndarray, thrust_norm: float,
        body_rates_frd_rad_s: np.ndarray | None = None,
    ) -> None:
        """SET_ATTITUDE_TARGET, type_mask 7 (attitude + thrust) unless rates are given."""
        q = [float(v) for v in quat_wxyz]
        if body_rates_frd_rad_s is None:
            mask, rates = int(ATTITUDE_AND_THRUST), (0.0, 0.0, 0.0)
        else:
            mask, rates = 0, tuple(float(r) for r in body_rates_frd_rad_s)
        self._send(self.conn.mav.set_attitude_target_encode(
            time_boot_ms, self.sysid, COMPID_AUTOPILOT, mask, q, rates[0], rates[1], rates[2],
            float(thrust_norm),
        ))

    def set_message_interval(self, msgid: int, interval_us: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL on this link (-1 stops the stream, 0 restores the default)."""
        nan = float("nan")
        self._send(self.conn.mav.command_long_encode(self.sysid, COMPID_AUTOPILOT, 511, 0, float(msgid),
                                                     float(interval_us), nan, nan, nan, nan, 0.0))

    def read_param(self, name: str, timeout_s: float = 1.0, attempts: int = 3) -> float:
        """PARAM_REQUEST_READ by name, bounded retries (wall time: before control starts)."""
        for _ in range(attempts):
            self._send(self.conn.mav.param_request_read_encode(self.sysid, COMPID_AUTOPILOT, name.encode(), -1))
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                msg = self.recv(deadline - time.monotonic())
                if msg is None:
                    break
                if msg.get_type() == "PARAM_VALUE" and _param_id(msg) == name:
                    return _param_float(msg)
        raise LinkError(f"vehicle sysid {self.sysid} did not answer a read of parameter {name}")

    def send_heartbeat(self) -> None:
        from pymavlink import mavutil

        self._send(self.conn.mav.heartbeat_encode(
            mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
            mavutil.mavlink.MAV_STATE_ACTIVE,
        ))


def _param_id(msg) -> str:  # type: ignore[no-untyped-def]
    pid = msg.param_id
    if isinstance(pid, bytes):
        pid = pid.decode(errors="replace")
    return pid.rstrip("\x00")


def _param_float(msg) -> float:  # type: ignore[no-untyped-def]
    """PARAM_VALUE -> float; INT32 values travel bytewise in the float field (PX4)."""
    import struct

    from pymavlink import mavutil

    if msg.param_type in (mavutil.mavlink.MAV_PARAM_TYPE_INT32, mavutil.mavlink.MAV_PARAM_TYPE_UINT32):
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
    value = float(msg.param_value)
    if math.isnan(value):
        raise LinkError(f"parameter {_param_id(msg)} is NaN")
    return value

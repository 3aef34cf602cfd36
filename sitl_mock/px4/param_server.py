"""The vehicle side of MAVLink's parameter protocol, as PX4 answers it. No I/O.

A state machine in the h11 style: feed it a decoded pymavlink message and the current
time, it returns the pymavlink messages to send back; call :meth:`ParamServer.poll`
regularly (every tick) to stream the rest of a PARAM_REQUEST_LIST. The caller packs
and sends what it gets on the link the request came from.

API (all times are the vehicle's clock, seconds)::

    server = ParamServer(sysid=1, compid=1, overrides={"MPC_THR_HOVER": 0.42})
    if msg.get_type() in ParamServer.HANDLED_TYPES:
        link.send(server.handle(msg, now_s, link_id="api"))
    link.send(server.poll(now_s, link_id="api"))      # every tick, per link
    server.get_float("MPC_THR_HOVER"); server.get_int("COM_OBL_RC_ACT")
    unsubscribe = server.subscribe(lambda name, value: ..., names={"COM_OF_LOSS_T"})
    server.set("MPC_THR_HOVER", 0.45)                 # local change, announced by poll()

    overrides = parse_param_overrides(["MPC_THR_HOVER=0.42"])   # for ``--param``

Behaviour (PX4 ``src/modules/mavlink/mavlink_parameters.cpp``; PX4_NOTES "What MAVSDK
needs from a vehicle"):

- PARAM_REQUEST_LIST: every parameter as PARAM_VALUE with ``param_count`` and
  ``param_index`` (index = position in the name-sorted table), streamed in batches of
  ``config.stream_batch`` every ``config.stream_interval_s``; a new request restarts
  the stream for that link.
- PARAM_REQUEST_READ: by index when ``param_index >= 0`` (out of range: no answer), else
  by name (unknown: STATUSTEXT ``[pm] unknown param: NAME``, no PARAM_VALUE).
- PARAM_SET: accepted when the name exists, ``param_type`` is the parameter's type and
  the value is finite and within the parameter's ``min``/``max`` (PX4's metadata); then
  stored and echoed as PARAM_VALUE with the same value and type. Refusals change nothing
  and say why with PARAM_ERROR (MAVLink's parameter protocol, to the sender) beside
  PX4's STATUSTEXT: an unknown name gets MAV_PARAM_ERROR_DOES_NOT_EXIST; a type
  mismatch, a non-finite value or one out of range get
  MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE, followed by the current value echoed with its true
  type, so a client without PARAM_ERROR (MAVSDK) still reads what the vehicle holds.
  PX4 copies the 4 bytes regardless and leaves ranges to the ground station; the mock
  refuses, so hostile or corrupted input cannot set a parameter no vehicle would fly
  with (a float written to an INT32 parameter, a NaN timeout, a hover thrust of 5).
- INT32 values travel bytewise in the float ``param_value`` field, never float-cast
  (:func:`int32_to_wire_float` / :func:`wire_float_to_int32`; the same encoding as
  pymavlink's ``mavparm.MAVParmDict.mavset``). On receipt the 4 bytes are read from
  the raw frame when pymavlink kept it (:func:`raw_param_value`), because converting
  a float32 bit pattern through a Python float quiets signalling NaNs. INT32 values
  whose pattern is a signalling NaN cannot be sent through pymavlink's float packing
  and are refused (:class:`ParamValueError`); no PX4 parameter uses such values.
- Requests are accepted when ``target_system`` is ours or 0 and ``target_component``
  is ours or 0 (MAV_COMP_ID_ALL); others are ignored.
- A change is announced on every link, as PX4's parameter manager does: a PARAM_SET
  is echoed on the link it came from and its PARAM_VALUE queued for the next poll() of
  every other link seen so far; a local :meth:`ParamServer.set` is queued for all.
- MAV_SYS_ID / MAV_COMP_ID are set from the vehicle's ids; they cannot be overridden
  (they are per vehicle, and PX4 applies them only at boot).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any, Callable, Hashable, Iterable, Mapping

from pymavlink.dialects.v20 import common as mavlink2

from sitl_mock.px4.params import PX4_PARAMS, ParamDef, ParamType, sorted_names

ParamValue = float | int
ParamCallback = Callable[[str, ParamValue], None]

_MAV_SEVERITY_INFO = 6
_MAV_SEVERITY_WARNING = 4
_COMP_ALL = 0
_PER_VEHICLE = ("MAV_SYS_ID", "MAV_COMP_ID")
_F32_EXPONENT = 0x7F800000   # float32 exponent bits
_F32_MANTISSA = 0x007FFFFF
_F32_QUIET_BIT = 0x00400000  # a NaN with this bit clear is signalling


class ParamError(Exception):
    """Base of the parameter server's errors."""


class UnknownParamError(ParamError, KeyError):
    """A parameter name the vehicle does not have."""


class ParamValueError(ParamError, ValueError):
    """A value the parameter cannot take (wrong type, not finite, not encodable)."""


class ParamOverrideError(ParamError, ValueError):
    """A ``NAME=VALUE`` override that cannot be applied; the message says why."""


@dataclass(frozen=True)
class ParamServerConfig:
    """Streaming pace of PARAM_REQUEST_LIST.

    PX4 streams parameters from its MAVLink send loop limited by link bandwidth. At
    most 8 PARAM_VALUE (~300 bytes) per poll and one batch per 5 ms keep a UDP link far
    from its socket buffer; polled once per 20 ms control tick that is 400 PARAM_VALUE/s,
    so the ~55 parameters take ~140 ms (MAVSDK's get_all_params measured 0.12 s).
    """

    stream_batch: int = 8            # PARAM_VALUE messages per poll
    stream_interval_s: float = 0.005  # s between batches (vehicle clock)


def _is_signalling_nan_bits(bits: int) -> bool:
    return ((bits & _F32_EXPONENT) == _F32_EXPONENT and (bits & _F32_MANTISSA) != 0
            and (bits & _F32_QUIET_BIT) == 0)


def int32_to_wire_float(value: int) -> float:
    """The float whose IEEE-754 bytes are the int32 ``value`` (PX4's bytewise encoding)."""
    if not -(2**31) <= int(value) < 2**31:
        raise ParamValueError(f"{value} does not fit in int32")
    bits = struct.unpack("<I", struct.pack("<i", int(value)))[0]
    if _is_signalling_nan_bits(bits):
        raise ParamValueError(f"int32 {value} is a signalling-NaN bit pattern; not encodable")
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def wire_float_to_int32(value: float) -> int:
    """The int32 whose bytes are the float32 ``value`` (inverse of int32_to_wire_float)."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


def raw_param_value(msg: Any) -> bytes | None:
    """The 4 raw bytes of ``param_value`` of a decoded PARAM_SET/PARAM_VALUE, if kept.

    ``param_value`` is the first field of both payloads (wire order), so it sits right
    after the MAVLink 1 (6 bytes) or 2 (10 bytes) header. MAVLink 2 trims trailing zero
    bytes of a payload; missing bytes are zeros. ``None`` when the frame is not kept.
    """
    try:
        buf = msg.get_msgbuf()
    except (AttributeError, TypeError):
        return None
    if not buf:
        return None
    buf = bytes(buf)
    if buf[0] == 0xFD and len(buf) >= 12:
        header, payload_len = 10, buf[1]
    elif buf[0] == 0xFE and len(buf) >= 8:
        header, payload_len = 6, buf[1]
    else:
        return None
    payload = buf[header:header + payload_len]
    return (payload[:4] + b"\x00" * 4)[:4]


def _msg_param_id(msg: Any) -> str:
    raw = msg.param_id
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


def _coerce(defn: ParamDef, value: ParamValue) -> ParamValue:
    """``value`` as the parameter's Python type, or ParamValueError."""
    if defn.ptype is ParamType.INT32:
        if isinstance(value, bool) or not float(value).is_integer():
            raise ParamValueError(f"{defn.name} is INT32; {value!r} is not an integer")
        ivalue = int(value)
        int32_to_wire_float(ivalue)  # range and encodability
        return ivalue
    fvalue = float(value)
    if not math.isfinite(fvalue):
        raise ParamValueError(f"{defn.name} is FLOAT; {value!r} is not finite")
    # Store what float32 on the wire can hold, so an echo reads back equal.
    return struct.unpack("<f", struct.pack("<f", fvalue))[0]


def parse_param_overrides(items: Iterable[str],
                          table: Mapping[str, ParamDef] = PX4_PARAMS) -> dict[str, ParamValue]:
    """Parse ``--param NAME=VALUE`` strings into typed values; ParamOverrideError if bad."""
    out: dict[str, ParamValue] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not sep or not name or not text:
            raise ParamOverrideError(f"--param {item!r}: expected NAME=VALUE, e.g. MPC_THR_HOVER=0.42")
        defn = table.get(name)
        if defn is None:
            raise ParamOverrideError(f"--param {item!r}: unknown parameter {name!r}")
        if name in _PER_VEHICLE:
            raise ParamOverrideError(f"--param {item!r}: {name} is set per vehicle by sitl-mock")
        try:
            number: ParamValue = int(text) if defn.ptype is ParamType.INT32 else float(text)
            out[name] = _coerce(defn, number)
        except (ValueError, ParamValueError) as exc:
            kind = "an integer" if defn.ptype is ParamType.INT32 else "a finite number"
            raise ParamOverrideError(f"--param {item!r}: {name} needs {kind}") from exc
    return out


class ParamServer:
    """PX4-like parameter store and PARAM protocol responder for one vehicle."""

    HANDLED_TYPES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})
    """Message types :meth:`handle` answers; route exactly these to it."""

    def __init__(self, *, sysid: int = 1, compid: int = 1,
                 overrides: Mapping[str, ParamValue] | None = None,
                 table: Mapping[str, ParamDef] = PX4_PARAMS,
                 config: ParamServerConfig = ParamServerConfig()) -> None:
        self.sysid = sysid
        self.compid = compid
        self.config = config
        self._table = dict(table)
        self._names = sorted_names(self._table)
        self._index = {name: i for i, name in enumerate(self._names)}
        self._values: dict[str, ParamValue] = {n: _coerce(d, d.default) for n, d in self._table.items()}
        if "MAV_SYS_ID" in self._values:
            self._values["MAV_SYS_ID"] = int(sysid)
        if "MAV_COMP_ID" in self._values:
            self._values["MAV_COMP_ID"] = int(compid)
        for name, value in (overrides or {}).items():
            if name not in self._table:
                raise ParamOverrideError(f"unknown parameter {name!r}")
            if name in _PER_VEHICLE:
                raise ParamOverrideError(f"{name} is set per vehicle by sitl-mock")
            try:
                self._values[name] = _coerce(self._table[name], value)
            except ParamValueError as exc:
                raise ParamOverrideError(str(exc)) from exc
        self._subscribers: list[tuple[ParamCallback, frozenset[str] | None]] = []
        # link_id -> (next index to stream, earliest time of the next batch)
        self._streams: dict[Hashable, tuple[int, float]] = {}
        # link_id -> names whose change is still to be announced there (ordered, unique)
        self._announce: dict[Hashable, dict[str, None]] = {}

    # ----- typed access for the autopilot -----
    @property
    def count(self) -> int:
        """Number of parameters (PARAM_VALUE.param_count)."""
        return len(self._names)

    def names(self) -> tuple[str, ...]:
        """Parameter names in wire-index order."""
        return self._names

    def definition(self, name: str) -> ParamDef:
        """The :class:`ParamDef` of ``name``; UnknownParamError if absent."""
        try:
            return self._table[name]
        except KeyError:
            raise UnknownParamError(name) from None

    def get(self, name: str) -> ParamValue:
        """Current value (int for INT32, float for FLOAT)."""
        self.definition(name)
        return self._values[name]

    def value_or(self, name: str, default: float) -> float:
        """Current value of ``name`` as a float, ``default`` when the table lacks it (the
        commander's lookups, several per vehicle per tick: one dict read)."""
        value = self._values.get(name)
        return default if value is None else float(value)

    def get_float(self, name: str) -> float:
        """Current value of a FLOAT parameter; ParamValueError if it is INT32."""
        if self.definition(name).ptype is not ParamType.FLOAT:
            raise ParamValueError(f"{name} is INT32; use get_int")
        return float(self._values[name])

    def get_int(self, name: str) -> int:
        """Current value of an INT32 parameter; ParamValueError if it is FLOAT."""
        if self.definition(name).ptype is not ParamType.INT32:
            raise ParamValueError(f"{name} is FLOAT; use get_float")
        return int(self._values[name])

    def set(self, name: str, value: ParamValue) -> None:
        """Change a parameter locally (autopilot side); poll() announces it on every link.

        Raises UnknownParamError / ParamValueError; subscribers are told of a change.
        """
        defn = self.definition(name)
        if self._store(name, _coerce(defn, value)):
            self._queue_announce(name, skip_link=None)

    def subscribe(self, callback: ParamCallback,
                  names: Iterable[str] | None = None) -> Callable[[], None]:
        """Call ``callback(name, new_value)`` after a change (of ``names``, or any).

        Returns a function that removes the subscription.
        """
        wanted = None if names is None else frozenset(names)
        if wanted is not None:
            for name in wanted:
                self.definition(name)
        entry = (callback, wanted)
        self._subscribers.append(entry)

        def unsubscribe() -> None:
            if entry in self._subscribers:
                self._subscribers.remove(entry)
        return unsubscribe

    def value_message(self, name: str) -> Any:
        """PARAM_VALUE for ``name`` with its current value, type, count and index."""
        defn = self.definition(name)
        value = self._values[name]
        wire = int32_to_wire_float(int(value)) if defn.ptype is ParamType.INT32 else float(value)
        return mavlink2.MAVLink_param_value_message(
            name.encode("ascii"), wire, int(defn.ptype), self.count, self._index[name])

    # ----- protocol -----
    def handle(self, msg: Any, now_s: float, link_id: Hashable = 0) -> list[Any]:
        """Answer one PARAM_* message; returns the messages to send on ``link_id``."""
        mtype = msg.get_type()
        self._announce.setdefault(link_id, {})
        if mtype not in self.HANDLED_TYPES or not self._addressed_to_us(msg):
            return []
        if mtype == "PARAM_REQUEST_LIST":
            self._streams[link_id] = (0, now_s)
            return self._stream_batch(now_s, link_id)
        if mtype == "PARAM_REQUEST_READ":
            return self._handle_read(msg)
        return self._handle_set(msg, link_id)

    def poll(self, now_s: float, link_id: Hashable = 0) -> list[Any]:
        """Changes to announce on ``link_id``, then the next due batch of a list stream."""
        pending = self._announce.setdefault(link_id, {})
        out = [self.value_message(name) for name in pending]
        pending.clear()
        return out + self._stream_batch(now_s, link_id)

    def _stream_batch(self, now_s: float, link_id: Hashable) -> list[Any]:
        state = self._streams.get(link_id)
        if state is None:
            return []
        next_index, due_s = state
        if now_s < due_s:
            return []
        stop = min(next_index + max(1, self.config.stream_batch), self.count)
        out = [self.value_message(self._names[i]) for i in range(next_index, stop)]
        if stop >= self.count:
            del self._streams[link_id]
        else:
            self._streams[link_id] = (stop, now_s + self.config.stream_interval_s)
        return out

    def streaming(self, link_id: Hashable = 0) -> bool:
        """Whether a PARAM_REQUEST_LIST stream is still running on ``link_id``."""
        return link_id in self._streams

    def _addressed_to_us(self, msg: Any) -> bool:
        return msg.target_system in (self.sysid, 0) and msg.target_component in (self.compid, _COMP_ALL)

    def _handle_read(self, msg: Any) -> list[Any]:
        if msg.param_index >= 0:
            if msg.param_index < self.count:
                return [self.value_message(self._names[msg.param_index])]
            return []
        name = _msg_param_id(msg)
        if name not in self._table:
            return [_statustext(_MAV_SEVERITY_INFO, f"[pm] unknown param: {name}")]
        return [self.value_message(name)]

    def _param_error(self, msg: Any, name: str, error: int) -> Any:
        index = self._index.get(name, -1)
        return mavlink2.MAVLink_param_error_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                    name.encode("ascii", "replace")[:16], index, error)

    def _handle_set(self, msg: Any, link_id: Hashable) -> list[Any]:
        name = _msg_param_id(msg)
        defn = self._table.get(name)
        if defn is None:
            return [_statustext(_MAV_SEVERITY_INFO, f"[pm] unknown param: {name}"),
                    self._param_error(msg, name, mavlink2.MAV_PARAM_ERROR_DOES_NOT_EXIST)]
        out_of_range = mavlink2.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
        if msg.param_type != int(defn.ptype):
            return [_statustext(_MAV_SEVERITY_WARNING,
                                f"[pm] {name}: type {msg.param_type} != {int(defn.ptype)}"),
                    self._param_error(msg, name, out_of_range), self.value_message(name)]
        raw = raw_param_value(msg)
        try:
            if defn.ptype is ParamType.INT32:
                value: ParamValue = (struct.unpack("<i", raw)[0] if raw is not None
                                     else wire_float_to_int32(msg.param_value))
            else:
                value = struct.unpack("<f", raw)[0] if raw is not None else float(msg.param_value)
            value = _coerce(defn, value)
        except ParamValueError:
            return [_statustext(_MAV_SEVERITY_WARNING, f"[pm] {name}: invalid value"),
                    self._param_error(msg, name, out_of_range), self.value_message(name)]
        if (defn.min is not None and value < defn.min) or (defn.max is not None and value > defn.max):
            lo = "-inf" if defn.min is None else f"{defn.min:g}"
            hi = "inf" if defn.max is None else f"{defn.max:g}"
            return [_statustext(_MAV_SEVERITY_WARNING, f"[pm] {name}: {value:g} out of [{lo}, {hi}]"),
                    self._param_error(msg, name, out_of_range), self.value_message(name)]
        if self._store(name, value):
            self._queue_announce(name, skip_link=link_id)
        return [self.value_message(name)]

    def _queue_announce(self, name: str, skip_link: Hashable | None) -> None:
        for link, pending in self._announce.items():
            if link != skip_link:
                pending[name] = None

    def _store(self, name: str, value: ParamValue) -> bool:
        """Store ``value``; True (and subscribers told) when it changed."""
        changed = self._values[name] != value
        self._values[name] = value
        if changed:
            for callback, wanted in list(self._subscribers):
                if wanted is None or name in wanted:
                    callback(name, value)
        return changed


def _statustext(severity: int, text: str) -> Any:
    return mavlink2.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50])

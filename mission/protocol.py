"""The MAVLink mission protocol, GCS side, as state machines that do no I/O.

In the style of h11: a transfer object is fed the messages it receives and the current
time, and returns the messages to send and the events that happened. It never touches a
socket or a clock, so tests drive it with a fake clock and scripted (lossy, reordering,
lying) vehicles, and any transport can run it (:mod:`mission.transfer` runs it over
pymavlink; the companion runs a :class:`Download` to read its own vehicle's mission).

API (one object per operation)::

    t = Upload(items, config=ProtocolConfig())     # or Download(), Clear()
    out = t.start(now_s)            # Output(send=(...messages...), events=(...))
    out = t.receive(msg, now_s)     # every mission message from the vehicle
    out = t.poll(now_s)             # call when now_s >= t.deadline_s (timeouts, retries)
    t.done, t.result                # TransferResult once finished (Finished event too)
    out = t.cancel(now_s)           # stop early; tells the vehicle (MISSION_ACK CANCELLED)

Messages are :mod:`mission.messages` dataclasses. The caller filters by source and
destination (vehicle sysid/compid 1, messages addressed to us or to 0); the machine
ignores messages of another mission_type and messages that do not belong to the
current step. Protocol as in the MAVLink mission-protocol docs and PX4_NOTES.md:

- Upload: COUNT -> the vehicle requests each seq (MISSION_REQUEST_INT) -> we answer
  with that MISSION_ITEM_INT -> MISSION_ACK from the vehicle. Requests are served in
  any order already reached (duplicates are re-served; a late request for an earlier
  item does not change what a timeout resends, the current step's item); a request beyond the next
  unsent item or past the end is InvalidSequence. An ACCEPTED ack before the last item
  was requested is a protocol error. On failure we send MISSION_ACK(OPERATION_CANCELLED)
  so the vehicle drops the partial transfer and keeps its old mission. PX4 answers a
  repeated COUNT that reaches it after the transfer has moved on with MISSION_ACK ERROR
  ("Busy") and carries on with the transfer (mavlink_mission.cpp, handle_mission_count),
  and a late copy of an item that reaches it after it took the whole mission with
  MISSION_ACK ERROR ("IGN MISSION_ITEM: No transfer", handle_mission_item) while the
  new mission stays. So once items are flowing, one ERROR ack per COUNT or item we sent
  more than once (resent or served again) is taken as such an echo and ignored: the
  transfer goes on (a resend of the last item draws the vehicle's ACCEPTED again).
- Download: REQUEST_LIST -> COUNT -> we request each seq in order -> items -> our
  MISSION_ACK(ACCEPTED). Duplicate items are ignored; an item with a later seq than
  requested makes us request the expected one again (a retry).
- Clear: CLEAR_ALL -> MISSION_ACK.
- Timing: when no useful answer arrives within ``retry_timeout_s`` the last message is
  sent again, at most ``max_retries`` times per step (the counter resets on progress);
  then the transfer fails with Outcome.TIMEOUT. ``protocol_timeout_s`` (optional)
  bounds the time without any progress. After a finished download the final ACK is
  repeated if the vehicle repeats the last item (our ACK was lost).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from mission.messages import (
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemInt,
    MissionMessage,
    MissionRequestInt,
    MissionRequestList,
    MissionResult,
    MissionType,
)


@dataclass(frozen=True)
class ProtocolConfig:
    """Timeouts and retries of one transfer."""

    retry_timeout_s: float = 1.5
    """Wait for an answer before resending [s] (MAVLink mission-protocol default 1500 ms)."""
    max_retries: int = 5
    """Resends per step before Outcome.TIMEOUT (MAVLink mission-protocol default 5)."""
    protocol_timeout_s: float | None = None
    """Give up after this long without progress [s]; None: only retries bound it."""
    max_items: int = 65535
    """Largest item count accepted from a vehicle (MISSION_COUNT.count is uint16)."""

    def __post_init__(self) -> None:
        if not (self.retry_timeout_s > 0 and math.isfinite(self.retry_timeout_s)):
            raise ValueError(f"retry_timeout_s must be a positive number of seconds, got {self.retry_timeout_s}")
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")
        if self.protocol_timeout_s is not None and not self.protocol_timeout_s > 0:
            raise ValueError(f"protocol_timeout_s must be > 0 or None, got {self.protocol_timeout_s}")


SPEC_TIMING = ProtocolConfig(retry_timeout_s=1.5, max_retries=5)
"""The MAVLink mission-protocol defaults: 1500 ms, 5 retries."""

PX4_TIMING = ProtocolConfig(retry_timeout_s=0.25, max_retries=20, protocol_timeout_s=5.0)
"""PX4's own mission transfers: resend every 250 ms, give up after 5 s without progress."""


class Operation(enum.Enum):
    UPLOAD = "upload"
    DOWNLOAD = "download"
    CLEAR = "clear"


class Outcome(enum.Enum):
    """Named result of a transfer."""

    SUCCESS = "Success"
    TIMEOUT = "Timeout"
    INVALID_SEQUENCE = "InvalidSequence"
    REJECTED = "Rejected"            # the vehicle answered with an error MISSION_ACK (see .ack)
    PROTOCOL_ERROR = "ProtocolError"
    TOO_MANY_ITEMS = "TooManyItems"
    CANCELLED = "Cancelled"


@dataclass(frozen=True)
class TransferResult:
    """How a transfer ended; ``items`` holds a download's mission."""

    operation: Operation
    outcome: Outcome
    detail: str
    seq: int | None = None
    total: int | None = None
    ack: MissionResult | None = None
    retries: int = 0
    items: tuple[MissionItemInt, ...] = ()

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.SUCCESS

    def __str__(self) -> str:
        return f"{self.operation.value} {self.outcome.value}: {self.detail}"


@dataclass(frozen=True)
class Progress:
    """``done`` of ``total`` items transferred."""

    operation: Operation
    done: int
    total: int


@dataclass(frozen=True)
class Finished:
    result: TransferResult


Event = Progress | Finished


@dataclass(frozen=True)
class Output:
    """What one call produced: messages to send (in order) and events."""

    send: tuple[MissionMessage, ...] = ()
    events: tuple[Event, ...] = ()


_NOTHING = Output()


def _ack_name(value: int) -> str:
    try:
        return MissionResult(value).name
    except ValueError:
        return f"unknown MAV_MISSION_RESULT {value}"


@dataclass
class _Timer:
    last_sent: MissionMessage | None = None
    retries: int = 0
    retry_at_s: float = math.inf
    progress_s: float = 0.0


class _Transfer:
    """Shared timing, retry and finishing logic."""

    operation: Operation

    def __init__(self, config: ProtocolConfig, mission_type: int) -> None:
        self.config = config
        self.mission_type = int(mission_type)
        self._timer = _Timer()
        self._result: TransferResult | None = None
        self._started = False

    # -- public ---------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self._result is not None

    @property
    def result(self) -> TransferResult | None:
        return self._result

    @property
    def deadline_s(self) -> float:
        """When :meth:`poll` must next be called (inf when finished)."""
        if self.done or not self._started:
            return math.inf
        t = self._timer.retry_at_s
        if self.config.protocol_timeout_s is not None:
            t = min(t, self._timer.progress_s + self.config.protocol_timeout_s)
        return t

    def start(self, now_s: float) -> Output:
        if self._started:
            raise RuntimeError(f"{self.operation.value} already started")
        self._started = True
        self._timer.progress_s = now_s
        return self._begin(now_s)

    def receive(self, msg: MissionMessage, now_s: float) -> Output:
        if not self._started:
            return _NOTHING
        if getattr(msg, "mission_type", self.mission_type) != self.mission_type:
            return _NOTHING
        if self.done:
            return self._after_done(msg)
        return self._on_message(msg, now_s)

    def poll(self, now_s: float) -> Output:
        if self.done or not self._started:
            return _NOTHING
        cfg = self.config
        if cfg.protocol_timeout_s is not None and now_s >= self._timer.progress_s + cfg.protocol_timeout_s:
            return self._fail_timeout(f"nothing for {cfg.protocol_timeout_s:g} s")
        if now_s < self._timer.retry_at_s:
            return _NOTHING
        if self._timer.retries >= cfg.max_retries:
            return self._fail_timeout(f"after {self._timer.retries} retries")
        self._timer.retries += 1
        msg = self._timer.last_sent
        assert msg is not None
        self._timer.retry_at_s = now_s + cfg.retry_timeout_s
        self._on_resend(msg)
        return Output(send=(msg,))

    def cancel(self, now_s: float) -> Output:
        """Abandon the transfer; the vehicle is told so it keeps its previous mission."""
        if self.done:
            return _NOTHING
        return self._finish(Outcome.CANCELLED, "cancelled by the caller", notify_vehicle=True)

    # -- for subclasses -------------------------------------------------------------------
    def _begin(self, now_s: float) -> Output:
        raise NotImplementedError

    def _on_resend(self, msg: MissionMessage) -> None:
        """Called when ``msg`` is sent again after a timeout."""

    def _on_message(self, msg: MissionMessage, now_s: float) -> Output:
        raise NotImplementedError

    def _after_done(self, msg: MissionMessage) -> Output:
        return _NOTHING

    def _waiting_for(self) -> str:
        raise NotImplementedError

    def _position(self) -> tuple[int | None, int | None]:
        return None, None

    def _send(self, msg: MissionMessage, now_s: float, progress: bool, events: tuple[Event, ...] = ()) -> Output:
        """Send ``msg`` and arm its retry; ``progress`` resets the retry budget."""
        if progress:
            self._timer.retries = 0
            self._timer.progress_s = now_s
        self._timer.last_sent = msg
        self._timer.retry_at_s = now_s + self.config.retry_timeout_s
        return Output(send=(msg,), events=events)

    def _finish(self, outcome: Outcome, detail: str, *, ack: MissionResult | None = None,
                items: tuple[MissionItemInt, ...] = (), notify_vehicle: bool = False,
                final: tuple[MissionMessage, ...] = ()) -> Output:
        seq, total = self._position()
        self._result = TransferResult(
            operation=self.operation, outcome=outcome, detail=detail, seq=seq, total=total,
            ack=ack, retries=self._timer.retries, items=items,
        )
        send = final
        if notify_vehicle:
            send = send + (MissionAck(MissionResult.OPERATION_CANCELLED, self.mission_type),)
        return Output(send=send, events=(Finished(self._result),))

    def _fail_timeout(self, why: str) -> Output:
        return self._finish(Outcome.TIMEOUT, f"no {self._waiting_for()} {why}", notify_vehicle=True)

    def _rejected(self, msg: MissionAck) -> Output:
        ack = MissionResult(msg.type) if msg.type in MissionResult._value2member_map_ else None
        return self._finish(Outcome.REJECTED, f"vehicle answered MISSION_ACK {_ack_name(msg.type)}"
                            f"{self._where()}", ack=ack)

    def _where(self) -> str:
        seq, total = self._position()
        if seq is None or total is None:
            return ""
        return f" at item {seq} of {total}"


class Upload(_Transfer):
    """Write ``items`` to the vehicle (an empty list clears it, as PX4 does for COUNT 0)."""

    operation = Operation.UPLOAD

    def __init__(self, items: list[MissionItemInt] | tuple[MissionItemInt, ...],
                 config: ProtocolConfig = SPEC_TIMING, mission_type: int = MissionType.MISSION) -> None:
        super().__init__(config, mission_type)
        self.items = tuple(items)
        for i, item in enumerate(self.items):
            if item.seq != i:
                raise ValueError(f"item {i} has seq {item.seq}; items must be numbered 0..n-1 in order")
        if len(self.items) > config.max_items:
            raise ValueError(f"{len(self.items)} items exceed the {config.max_items} a mission may hold")
        self._highest = -1          # highest seq sent so far
        self._last_seq: int | None = None
        self._echo_credits = 0      # COUNTs/items sent more than once: each may draw one stale ERROR ack

    def _position(self) -> tuple[int | None, int | None]:
        return self._last_seq, len(self.items)

    def _waiting_for(self) -> str:
        n = len(self.items)
        if self._highest < 0:
            return "MISSION_REQUEST_INT after MISSION_COUNT" if n else "MISSION_ACK after MISSION_COUNT 0"
        if self._highest == n - 1:
            return "final MISSION_ACK after the last item"
        return f"MISSION_REQUEST_INT for item {self._highest + 1} after item {self._highest}"

    def _begin(self, now_s: float) -> Output:
        return self._send(MissionCount(len(self.items), self.mission_type), now_s, progress=True)

    def _on_resend(self, msg: MissionMessage) -> None:
        if isinstance(msg, (MissionCount, MissionItemInt)):
            self._echo_credits += 1

    def _on_message(self, msg: MissionMessage, now_s: float) -> Output:
        n = len(self.items)
        if isinstance(msg, MissionRequestInt):
            seq = msg.seq
            if seq >= n or seq > self._highest + 1:
                self._last_seq = seq
                return self._finish(
                    Outcome.INVALID_SEQUENCE,
                    f"vehicle requested item {seq} but the next is {self._highest + 1} of {n}",
                    notify_vehicle=True)
            new = seq > self._highest
            if not new:
                self._echo_credits += 1         # an item served again: its late copy may draw an ERROR
            if seq < self._highest:             # a late request: serve it, keep retrying the current step
                return Output(send=(self.items[seq],))
            self._highest = seq
            self._last_seq = seq
            events: tuple[Event, ...] = (Progress(self.operation, seq + 1, n),) if new else ()
            return self._send(self.items[seq], now_s, progress=new, events=events)
        if isinstance(msg, MissionAck):
            if msg.type == MissionResult.ERROR and self._echo_credits > 0 and self._highest >= 0:
                self._echo_credits -= 1         # "Busy" / "No transfer" for a COUNT or item we repeated
                return _NOTHING
            if msg.type != MissionResult.ACCEPTED:
                return self._rejected(msg)
            if self._highest == n - 1:
                return self._finish(Outcome.SUCCESS, f"{n} items accepted")
            return self._finish(
                Outcome.PROTOCOL_ERROR,
                f"MISSION_ACK ACCEPTED after {self._highest + 1} of {n} items", notify_vehicle=True)
        return _NOTHING


class Download(_Transfer):
    """Read the vehicle's mission; the result's ``items`` hold it."""

    operation = Operation.DOWNLOAD

    def __init__(self, config: ProtocolConfig = SPEC_TIMING, mission_type: int = MissionType.MISSION) -> None:
        super().__init__(config, mission_type)
        self._count: int | None = None
        self._items: list[MissionItemInt] = []

    def _position(self) -> tuple[int | None, int | None]:
        if self._count is None:
            return None, None
        return min(len(self._items), self._count - 1) if self._count else None, self._count

    def _waiting_for(self) -> str:
        if self._count is None:
            return "MISSION_COUNT after MISSION_REQUEST_LIST"
        return f"MISSION_ITEM_INT {len(self._items)} of {self._count}"

    def _begin(self, now_s: float) -> Output:
        return self._send(MissionRequestList(self.mission_type), now_s, progress=True)

    def _accept(self) -> MissionAck:
        return MissionAck(MissionResult.ACCEPTED, self.mission_type)

    def _on_message(self, msg: MissionMessage, now_s: float) -> Output:
        if isinstance(msg, MissionCount):
            if self._count is None:
                if msg.count > self.config.max_items:
                    return self._finish(Outcome.TOO_MANY_ITEMS,
                                        f"vehicle announced {msg.count} items, more than {self.config.max_items}",
                                        notify_vehicle=True)
                self._count = msg.count
                if msg.count == 0:
                    return self._finish(Outcome.SUCCESS, "vehicle holds no mission", final=(self._accept(),))
                return self._send(MissionRequestInt(0, self.mission_type), now_s, progress=True)
            if msg.count != self._count:
                return self._finish(Outcome.PROTOCOL_ERROR,
                                    f"vehicle changed MISSION_COUNT from {self._count} to {msg.count} mid-transfer",
                                    notify_vehicle=True)
            return _NOTHING
        if isinstance(msg, MissionItemInt) and self._count is not None:
            expected = len(self._items)
            if msg.seq < expected:
                return _NOTHING                      # duplicate of an item we hold
            if msg.seq > expected:
                if self._timer.retries >= self.config.max_retries:
                    return self._finish(Outcome.INVALID_SEQUENCE,
                                        f"vehicle sent item {msg.seq} while item {expected} was requested",
                                        notify_vehicle=True)
                self._timer.retries += 1
                return self._send(MissionRequestInt(expected, self.mission_type), now_s, progress=False)
            self._items.append(msg)
            progress = Progress(self.operation, len(self._items), self._count)
            if len(self._items) == self._count:
                done = self._finish(Outcome.SUCCESS, f"{self._count} items received",
                                    items=tuple(self._items), final=(self._accept(),))
                return Output(send=done.send, events=(progress, *done.events))
            return self._send(MissionRequestInt(len(self._items), self.mission_type), now_s,
                              progress=True, events=(progress,))
        if isinstance(msg, MissionAck) and msg.type != MissionResult.ACCEPTED:
            return self._rejected(msg)
        return _NOTHING

    def _after_done(self, msg: MissionMessage) -> Output:
        ok = self._result is not None and self._result.ok
        if ok and isinstance(msg, MissionItemInt) and self._count and msg.seq == self._count - 1:
            return Output(send=(self._accept(),))   # our final ACK was lost; repeat it
        return _NOTHING


class Clear(_Transfer):
    """Delete the vehicle's mission (MISSION_CLEAR_ALL)."""

    operation = Operation.CLEAR

    def __init__(self, config: ProtocolConfig = SPEC_TIMING, mission_type: int = MissionType.MISSION) -> None:
        super().__init__(config, mission_type)

    def _waiting_for(self) -> str:
        return "MISSION_ACK after MISSION_CLEAR_ALL"

    def _begin(self, now_s: float) -> Output:
        return self._send(MissionClearAll(self.mission_type), now_s, progress=True)

    def _on_message(self, msg: MissionMessage, now_s: float) -> Output:
        if isinstance(msg, MissionAck):
            if msg.type == MissionResult.ACCEPTED:
                return self._finish(Outcome.SUCCESS, "mission cleared")
            return self._rejected(msg)
        return _NOTHING


Transfer = _Transfer
"""The common interface of Upload, Download and Clear (for type hints)."""

__all__ = [
    "Transfer", "Clear", "Download", "Event", "Finished", "Operation", "Outcome", "Output", "Progress",
    "ProtocolConfig", "PX4_TIMING", "SPEC_TIMING", "TransferResult", "Upload",
]

"""The vehicle side of MAVLink's mission protocol, as PX4 answers it. No I/O.

A state machine in the h11 style: feed it a decoded pymavlink message and the current
time, it returns the pymavlink messages to send back on the link it came from; call
:meth:`MissionServer.poll` every tick per link for retries and timeouts.

API (times are the vehicle's clock, seconds; ``link_id`` is any hashable naming the
link a message came in on, so that retries go back out on that link)::

    server = MissionServer(sysid=1, compid=1)
    if msg.get_type() in MissionServer.HANDLED_TYPES:
        link.send(server.handle(msg, now_s, link_id="gcs"))
    link.send(server.poll(now_s, link_id="gcs"))            # every tick, per link
    # COMMAND_LONG / COMMAND_INT with command 224 (MAV_CMD_DO_SET_MISSION_CURRENT):
    link.send(server.handle_set_current_command(cmd_msg))   # COMMAND_ACK + MISSION_CURRENT
    server.items()                       # tuple[MissionItem, ...] of the active mission
    server.current_seq; server.set_current(seq) -> [MISSION_CURRENT]
    server.item_reached(seq) -> [MISSION_ITEM_REACHED, MISSION_CURRENT(seq + 1)]
    server.mission_current_message(state, in_mission_mode)  # for the 1 Hz stream
    server.subscribe(lambda mission_type: ...)              # after an accepted change
    server.outcomes                      # recent TransferOutcome records (tests, logs)

The item record, PX4's acceptance rules and its storage normalization live in
:mod:`sitl_mock.px4.mission_items` (MissionItem, MissionType, MissionResult, check_item,
stored_like_px4), re-exported here.

Behaviour (PX4 ``src/modules/mavlink/mavlink_mission.cpp``; PX4_NOTES "Mission
protocol"):

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT(seq) per item, in order -> MISSION_ACK
  ACCEPTED after the last item only. An item with an unexpected seq is ignored and
  the expected one re-requested every ``retry_s`` (250 ms); an item with seq >= count
  ends the transfer with INVALID_SEQUENCE; ``timeout_s`` (5 s) without
  input cancels the transfer (STATUSTEXT "Operation timeout", no ACK). A repeated COUNT
  before item 0 re-sends the request. Items are kept aside and replace the active
  mission only when all arrived (atomic replace): an error ACK (UNSUPPORTED_FRAME for
  non-global frames, UNSUPPORTED for commands PX4 does not know, INVALID_PARAM1 for a
  bad ROI mode, ERROR for a fence/rally command in a mission), a cancel from the GCS
  or a timeout keeps the old mission. COUNT > capacity -> NO_SPACE; COUNT = 0 clears.
  A duplicate of the last item after completion is answered with ACCEPTED again (the
  GCS lost the ACK). A GCS ACK UNSUPPORTED switches to legacy MISSION_REQUEST.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) ->
  MISSION_ITEM_INT ... -> MISSION_ACK from the GCS. A request for the previous seq is
  answered again; any other unexpected seq ends the transfer with ERROR. Exactly one
  item of a non-empty mission has ``current = 1`` (the current item). A legacy
  MISSION_REQUEST gets a legacy MISSION_ITEM (float degrees) as PX4 does, or
  MISSION_ITEM_INT with ``config.legacy_request_reply_int``. No ACK within
  ``timeout_s`` ends the transfer (outcome "timeout").
- Items are stored verbatim (a download equals the upload), except that a global
  frame follows the message kind as PX4 does (*_INT frames in MISSION_ITEM_INT);
  ``config.store_like_px4`` also drops the params PX4 does not keep and wraps yaw to
  [0, 360) (:func:`stored_like_px4`), to test clients against a real Pixhawk's answers.
- Clear: MISSION_CLEAR_ALL(mission_type, 255 = all) -> MISSION_ACK ACCEPTED.
- Transfer state is per peer (link, sysid, compid): one peer's transfer never breaks
  another's. One upload per mission type at a time: a COUNT from a second peer is
  answered ERROR ("busy", as PX4), and so is a clear of that type; downloads read
  the active mission and may run beside an upload.
- Accepted only when ``target_system`` is ours and ``target_component`` is ours,
  MAV_COMP_ID_MISSIONPLANNER (190) or 0; anything else is ignored.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Mapping

from pymavlink.dialects.v20 import common as mavlink2

from sitl_mock.px4.mission_items import (
    GLOBAL_FRAMES,
    MissionItem,
    MissionResult,
    MissionType,
    check_item,
    stored_like_px4,
)

_COMP_MISSIONPLANNER = 190
_SEVERITY_CRITICAL = 2
_CMD_DO_SET_MISSION_CURRENT = 224
_RESULT_ACCEPTED, _RESULT_DENIED, _RESULT_FAILED = 0, 2, 4  # MAV_RESULT
_UINT16_MAX = 65535
_MISSION_MODE_ACTIVE, _MISSION_MODE_SUSPENDED = 1, 2  # MISSION_CURRENT.mission_mode


class MissionState(enum.IntEnum):
    """MISSION_STATE (MISSION_CURRENT.mission_state)."""

    UNKNOWN = 0
    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


@dataclass(frozen=True)
class MissionServerConfig:
    """Timing and capacity, PX4's defaults.

    retry_s / timeout_s: MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT (250 ms) and
    MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT (5 s) in PX4's mavlink_mission.h.
    Capacity: NUM_MISSIONS_SUPPORTED on a Pixhawk (2000, navigator/navigation.h); fence
    and rally: PX4's dataman slots (64 and 8) less the one holding the counts.
    """

    retry_s: float = 0.25
    timeout_s: float = 5.0
    capacity: Mapping[MissionType, int] = field(default_factory=lambda: {
        MissionType.MISSION: 2000, MissionType.FENCE: 63, MissionType.RALLY: 7})
    legacy_request_reply_int: bool = False
    # Store position items as PX4 does (its mission_item_s keeps only some params, yaw
    # wrapped to [0, 360) in float32), so a download differs from the upload as on a
    # real Pixhawk; off by default: items are kept verbatim.
    store_like_px4: bool = False


@dataclass(frozen=True)
class TransferOutcome:
    """How one transfer ended: direction 'upload' | 'download' | 'clear'.

    result: 'accepted', 'timeout', 'cancelled', 'busy', 'incomplete', 'gcs_error',
    'unexpected_seq', or the lower-case MISSION_ACK result name sent (e.g. 'unsupported_frame').
    """

    peer: tuple[Hashable, int, int]
    direction: str
    mission_type: int
    result: str
    count: int


Peer = tuple[Hashable, int, int]  # (link_id, sysid, compid)


@dataclass
class _Upload:
    mission_type: int
    count: int
    next_seq: int = 0
    items: list[MissionItem] = field(default_factory=list)
    current_seq: int = -1
    legacy_requests: bool = False
    last_sent_s: float = 0.0
    last_recv_s: float = 0.0


@dataclass
class _Download:
    mission_type: int
    count: int
    next_seq: int = 0
    last_recv_s: float = 0.0


class MissionServer:
    """PX4-like mission store and mission-protocol responder for one vehicle."""

    HANDLED_TYPES = frozenset({
        "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_INT",
        "MISSION_REQUEST", "MISSION_REQUEST_LIST", "MISSION_ACK", "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT"})
    """Message types :meth:`handle` answers; route exactly these to it."""

    def __init__(self, *, sysid: int = 1, compid: int = 1,
                 config: MissionServerConfig = MissionServerConfig()) -> None:
        self.sysid = sysid
        self.compid = compid
        self.config = config
        self._stored: dict[int, tuple[MissionItem, ...]] = {t: () for t in (0, 1, 2)}
        self._current_seq = 0
        self._uploads: dict[Peer, _Upload] = {}
        self._downloads: dict[Peer, _Download] = {}
        self._completed: dict[Peer, tuple[int, int]] = {}  # peer -> (mission_type, count)
        self._subscribers: list[Callable[[int], None]] = []
        self.outcomes: deque[TransferOutcome] = deque(maxlen=64)

    # ----- state for the autopilot -----
    def items(self, mission_type: int = MissionType.MISSION) -> tuple[MissionItem, ...]:
        """The active items of ``mission_type`` (``current`` as uploaded)."""
        return self._stored[int(mission_type)]

    @property
    def current_seq(self) -> int:
        """Sequence number of the current mission item (0 when empty)."""
        return self._current_seq

    def set_current(self, seq: int) -> list[Any]:
        """Make ``seq`` the current item; returns [MISSION_CURRENT]. IndexError if out of range."""
        if not 0 <= seq < len(self._stored[MissionType.MISSION]):
            raise IndexError(f"mission item {seq} not in a mission of "
                             f"{len(self._stored[MissionType.MISSION])}")
        self._current_seq = seq
        return [self.mission_current_message()]

    def item_reached(self, seq: int) -> list[Any]:
        """MISSION_ITEM_REACHED(seq), and the current item moved to seq + 1 if there is one."""
        out = [mavlink2.MAVLink_mission_item_reached_message(seq)]
        if seq + 1 < len(self._stored[MissionType.MISSION]):
            out += self.set_current(seq + 1)
        return out

    def mission_current_message(self, state: MissionState | None = None,
                                in_mission_mode: bool = False) -> Any:
        """MISSION_CURRENT (stream it at 1 Hz); state defaults to NO_MISSION/NOT_STARTED.

        ``in_mission_mode``: the vehicle is in AUTO.MISSION (PX4 also counts AUTO.TAKEOFF
        and AUTO.LAND) -> mission_mode 1, else 2 (suspended).
        """
        count = len(self._stored[MissionType.MISSION])
        if state is None:
            state = MissionState.NOT_STARTED if count else MissionState.NO_MISSION
        mode = _MISSION_MODE_ACTIVE if in_mission_mode else _MISSION_MODE_SUSPENDED
        return mavlink2.MAVLink_mission_current_message(
            self._current_seq, count if count else _UINT16_MAX, int(state), mode)

    def subscribe(self, callback: Callable[[int], None]) -> Callable[[], None]:
        """Call ``callback(mission_type)`` after an accepted upload or clear; returns unsubscribe."""
        self._subscribers.append(callback)
        return lambda: self._subscribers.remove(callback) if callback in self._subscribers else None

    def busy(self, mission_type: int = MissionType.MISSION) -> bool:
        """Whether an upload of ``mission_type`` is in progress."""
        return any(u.mission_type == mission_type for u in self._uploads.values())

    def handle_set_current_command(self, cmd: Any) -> list[Any]:
        """COMMAND_LONG/INT 224: param1 seq (-1 keeps), param2 1 = reset. -> COMMAND_ACK (+ MISSION_CURRENT)."""
        seq_f = float(cmd.param1)
        ack_to = (cmd.get_srcSystem(), cmd.get_srcComponent())
        if math.isinf(seq_f):
            return [_command_ack(_RESULT_DENIED, *ack_to)]
        if not (math.isnan(seq_f) or int(seq_f) == -1):  # -1 / NaN: keep the current item
            if not 0 <= int(seq_f) < len(self._stored[MissionType.MISSION]):
                return [_command_ack(_RESULT_FAILED, *ack_to)]
            self._current_seq = int(seq_f)
        return [_command_ack(_RESULT_ACCEPTED, *ack_to), self.mission_current_message()]

    # ----- protocol -----
    def handle(self, msg: Any, now_s: float, link_id: Hashable = 0) -> list[Any]:
        """Answer one MISSION_* message from a GCS; returns the messages to send on ``link_id``."""
        mtype = msg.get_type()
        if mtype not in self.HANDLED_TYPES or not self._addressed_to_us(msg):
            return []
        peer: Peer = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        handler = {
            "MISSION_COUNT": self._on_count, "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item, "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request, "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_ACK": self._on_ack, "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_SET_CURRENT": self._on_set_current,
        }[mtype]
        return handler(msg, peer, now_s)

    def poll(self, now_s: float, link_id: Hashable = 0) -> list[Any]:
        """Retries and timeouts of transfers on ``link_id``."""
        if not self._uploads and not self._downloads:
            return []
        out: list[Any] = []
        for peer, up in list(self._uploads.items()):
            if peer[0] != link_id:
                continue
            if now_s - up.last_recv_s > self.config.timeout_s:
                del self._uploads[peer]
                self._record(peer, "upload", up.mission_type, "timeout", up.count)
                out.append(_statustext(_SEVERITY_CRITICAL, "Operation timeout"))
            elif now_s - up.last_sent_s >= self.config.retry_s:
                out.append(self._request(peer, up, now_s))
        for peer, down in list(self._downloads.items()):
            if peer[0] == link_id and now_s - down.last_recv_s > self.config.timeout_s:
                del self._downloads[peer]
                self._record(peer, "download", down.mission_type, "timeout", down.count)
        return out

    def _addressed_to_us(self, msg: Any) -> bool:
        return (msg.target_system == self.sysid
                and msg.target_component in (self.compid, _COMP_MISSIONPLANNER, 0))

    def _record(self, peer: Peer, direction: str, mission_type: int, result: str, count: int) -> None:
        self.outcomes.append(TransferOutcome(peer, direction, int(mission_type), result.lower(), count))

    def _ack(self, peer: Peer, result: MissionResult, mission_type: int) -> Any:
        return mavlink2.MAVLink_mission_ack_message(peer[1], peer[2], int(result), int(mission_type))

    def _request(self, peer: Peer, up: _Upload, now_s: float) -> Any:
        up.last_sent_s = now_s
        cls = (mavlink2.MAVLink_mission_request_message if up.legacy_requests
               else mavlink2.MAVLink_mission_request_int_message)
        return cls(peer[1], peer[2], up.next_seq, up.mission_type)

    def _fail_upload(self, peer: Peer, up: _Upload, result: MissionResult, text: str) -> list[Any]:
        del self._uploads[peer]
        self._record(peer, "upload", up.mission_type, result.name, up.count)
        return [self._ack(peer, result, up.mission_type), _statustext(_SEVERITY_CRITICAL, text)]

    def _commit(self, mission_type: int, items: tuple[MissionItem, ...], current_seq: int) -> None:
        self._stored[mission_type] = items
        if mission_type == MissionType.MISSION:
            self._current_seq = current_seq if 0 <= current_seq < len(items) else 0
        for callback in list(self._subscribers):
            callback(mission_type)

    def _on_count(self, msg: Any, peer: Peer, now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", 0))
        own = self._uploads.get(peer)
        if own is not None:
            own.last_recv_s = now_s
            if own.next_seq == 0 and own.mission_type == mission_type:
                own.count = int(msg.count)  # our first request was lost: ask again
                return [self._request(peer, own, now_s)]
            return [self._ack(peer, MissionResult.ERROR, mission_type),
                    _statustext(_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")]
        if mission_type not in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
            self._record(peer, "upload", mission_type, MissionResult.INVALID.name, int(msg.count))
            return [self._ack(peer, MissionResult.INVALID, mission_type)]
        if self.busy(mission_type):
            self._record(peer, "upload", mission_type, "busy", int(msg.count))
            return [self._ack(peer, MissionResult.ERROR, mission_type),
                    _statustext(_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy")]
        self._completed.pop(peer, None)
        if msg.count > self.config.capacity[MissionType(mission_type)]:
            self._record(peer, "upload", mission_type, MissionResult.NO_SPACE.name, int(msg.count))
            return [self._ack(peer, MissionResult.NO_SPACE, mission_type)]
        if msg.count == 0:
            self._commit(mission_type, (), 0)
            self._record(peer, "upload", mission_type, MissionResult.ACCEPTED.name, 0)
            return [self._ack(peer, MissionResult.ACCEPTED, mission_type)]
        up = _Upload(mission_type, int(msg.count), last_recv_s=now_s)
        self._uploads[peer] = up
        return [self._request(peer, up, now_s)]

    def _on_item(self, msg: Any, peer: Peer, now_s: float) -> list[Any]:
        item = MissionItem.from_message(msg)
        up = self._uploads.get(peer)
        if up is None:
            done = self._completed.get(peer)
            if done is not None and done == (item.mission_type, item.seq + 1):
                return [self._ack(peer, MissionResult.ACCEPTED, item.mission_type)]
            return [self._ack(peer, MissionResult.ERROR, item.mission_type),
                    _statustext(_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")]
        if item.mission_type != up.mission_type:
            return [self._ack(peer, MissionResult.ERROR, up.mission_type)]
        up.last_recv_s = now_s
        if item.seq >= up.count:  # cannot belong to this transfer (MAVLink: INVALID_SEQUENCE)
            return self._fail_upload(peer, up, MissionResult.INVALID_SEQUENCE,
                                     "IGN MISSION_ITEM: seq beyond count")
        if item.seq != up.next_seq:
            return []  # ignored as PX4 does; the retry in poll() asks for the expected one
        result = check_item(item, up.mission_type, legacy=msg.get_type() == "MISSION_ITEM")
        if result is not MissionResult.ACCEPTED:
            return self._fail_upload(peer, up, result, "IGN MISSION_ITEM: Invalid item")
        if item.current and up.mission_type == MissionType.MISSION:
            up.current_seq = item.seq
        up.items.append(stored_like_px4(item) if self.config.store_like_px4 else item)
        up.next_seq += 1
        if up.next_seq < up.count:
            return [self._request(peer, up, now_s)]
        del self._uploads[peer]
        self._commit(up.mission_type, tuple(up.items), up.current_seq)
        self._completed[peer] = (up.mission_type, up.count)
        self._record(peer, "upload", up.mission_type, MissionResult.ACCEPTED.name, up.count)
        return [self._ack(peer, MissionResult.ACCEPTED, up.mission_type)]

    def _on_request_list(self, msg: Any, peer: Peer, now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", 0))
        if mission_type not in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
            return [self._ack(peer, MissionResult.INVALID, mission_type)]
        count = len(self._stored[mission_type])
        if count:
            self._downloads[peer] = _Download(mission_type, count, last_recv_s=now_s)
        else:
            self._downloads.pop(peer, None)
            self._record(peer, "download", mission_type, MissionResult.ACCEPTED.name, 0)
        return [mavlink2.MAVLink_mission_count_message(peer[1], peer[2], count, mission_type)]

    def _on_request(self, msg: Any, peer: Peer, now_s: float) -> list[Any]:
        down = self._downloads.get(peer)
        mission_type = int(getattr(msg, "mission_type", 0))
        if down is None or down.mission_type != mission_type:
            return []  # PX4 ignores requests outside a download silently
        down.last_recv_s = now_s
        seq = int(msg.seq)
        if seq == down.next_seq and seq < down.count:
            down.next_seq += 1
        elif seq != down.next_seq - 1 or seq >= len(self._stored[mission_type]):
            del self._downloads[peer]
            self._record(peer, "download", mission_type, "unexpected_seq", down.count)
            return [self._ack(peer, MissionResult.ERROR, mission_type),
                    _statustext(_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")]
        item = self._stored[mission_type][seq]
        current = int(mission_type == MissionType.MISSION and seq == self._current_seq)
        legacy = msg.get_type() == "MISSION_REQUEST" and not self.config.legacy_request_reply_int
        return [item.to_message(peer[1], peer[2], current, legacy=legacy)]

    def _on_ack(self, msg: Any, peer: Peer, now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", 0))
        down = self._downloads.get(peer)
        if down is not None and down.mission_type == mission_type:
            del self._downloads[peer]
            if msg.type == MissionResult.ACCEPTED:
                result = "accepted" if down.next_seq == down.count else "incomplete"
            else:
                result = "gcs_error"
            self._record(peer, "download", mission_type, result, down.count)
            return []
        up = self._uploads.get(peer)
        if up is not None:
            up.last_recv_s = now_s
            if msg.type == MissionResult.UNSUPPORTED:  # the GCS wants the other request kind
                up.legacy_requests = not up.legacy_requests
                return [self._request(peer, up, now_s)]
            if msg.type == MissionResult.OPERATION_CANCELLED:
                del self._uploads[peer]
                self._record(peer, "upload", up.mission_type, "cancelled", up.count)
        return []

    def _on_clear(self, msg: Any, peer: Peer, now_s: float) -> list[Any]:
        mission_type = int(getattr(msg, "mission_type", 0))
        types = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY) \
            if mission_type == MissionType.ALL else (mission_type,)
        if any(t not in self._stored for t in types):
            return [self._ack(peer, MissionResult.INVALID, mission_type)]
        if any(self.busy(t) and (peer not in self._uploads or self._uploads[peer].mission_type != t)
               for t in types):
            self._record(peer, "clear", mission_type, "busy", 0)
            return [_statustext(_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")]
        own = self._uploads.pop(peer, None)
        if own is not None:
            self._record(peer, "upload", own.mission_type, "cancelled", own.count)
        for t in types:
            self._commit(int(t), (), 0)
        self._record(peer, "clear", mission_type, MissionResult.ACCEPTED.name, 0)
        return [self._ack(peer, MissionResult.ACCEPTED, mission_type)]

    def _on_set_current(self, msg: Any, peer: Peer, now_s: float) -> list[Any]:
        if self.busy(MissionType.MISSION):
            return [_statustext(_SEVERITY_CRITICAL, "WPM: IGN WP CURR CMD: Busy")]
        try:
            return self.set_current(int(msg.seq))
        except IndexError:
            return [_statustext(_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")]


def _command_ack(result: int, target_system: int, target_component: int) -> Any:
    return mavlink2.MAVLink_command_ack_message(
        _CMD_DO_SET_MISSION_CURRENT, result, 0, 0, target_system, target_component)


def _statustext(severity: int, text: str) -> Any:
    return mavlink2.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50])


__all__ = [
    "MissionServer", "MissionServerConfig", "MissionItem", "MissionType", "MissionResult",
    "MissionState", "TransferOutcome", "check_item", "stored_like_px4", "GLOBAL_FRAMES",
]

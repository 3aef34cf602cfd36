"""MAVLink over UDP for one vehicle link (API or GCS), as PX4 SITL does it.

One UDP socket bound to 127.0.0.1:local_port (0 = ephemeral) that sends to
127.0.0.1:target_port and receives replies on the same socket (MAVSDK and pymavlink
``udpin:`` answer to the source address). The peer address is remembered from the
last valid packet, as PX4's mavlink module does, so a client on another port that
talks first is answered.

Parsing is per datagram and never raises: garbage bytes, truncated frames, bad CRCs,
bad signatures, unknown message ids and messages addressed to another system (but
commands, which the commander answers FAILED) are counted per reason in
:class:`LinkStats` and dropped.

Signing (``sitl-mock --signing-key``): with :class:`MockSigning` (or ``signing_key``) a
:class:`Codec` signs every frame it sends and refuses, as PX4 does with a key set, every
frame that is not correctly signed but the unsigned allowlist (HEARTBEAT, RADIO_STATUS;
companion.link.signing): counted as ``unsigned``, ``bad_signature`` or ``replay``. The
links of one vehicle share its table of stream timestamps, as PX4's links do, so a frame
heard on the GCS link cannot be replayed on the API link. On a signed link only a
correctly signed frame changes the remembered peer address: an allowlisted unsigned
HEARTBEAT from elsewhere cannot redirect the vehicle's streams.

Encoding: :func:`encode_frame` builds the same bytes as pymavlink's ``msg.pack`` (same
payload ``Struct``, MAVLink 2 trailing-zero truncation, header, CRC-16/MCRF4XX with the
message's CRC extra) at C speed: the CRC is the reflected form of CRC-16/CCITT, so it is
``binascii.crc_hqx`` over bit-reversed bytes, bit-reversed back. Messages with char
fields and signed links go through pymavlink itself. A message sent on both links of a
vehicle is packed once (:func:`frame_parts`), each link adding its header and CRC.
"""

from __future__ import annotations

import binascii
import socket
import struct
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

from pymavlink.dialects.v20 import common as mavlink2

from companion.link.signing import SigningGuard, SigningKey

MAV = mavlink2
"""The generated MAVLink 2 common dialect every sitl_mock module encodes with."""

_MAGIC_V1 = 0xFE
_MAGIC_V2 = 0xFD
_HEADER_LEN_V1 = 6
_HEADER_LEN_V2 = 10
_CRC_LEN = 2
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = 0x01
_RECV_BYTES = 65535


_ANSWERED_FOR_OTHERS = frozenset({mavlink2.MAVLINK_MSG_ID_COMMAND_LONG, mavlink2.MAVLINK_MSG_ID_COMMAND_INT})
"""Messages for another system that still reach the vehicle: PX4 answers a command it will
not execute with COMMAND_ACK FAILED (mavlink_receiver.cpp handle_message_command_both)."""

_REV8 = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))
"""Each byte with its bit order reversed."""
_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


def crc_mcrf4xx(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/MCRF4XX (MAVLink's X.25 checksum) of ``data`` from register ``crc``.

    MCRF4XX is CRC-16/CCITT (poly 0x1021) with reflected input and output; reflecting the
    input bytes and the register turns it into the unreflected CRC that
    ``binascii.crc_hqx`` computes."""
    r = binascii.crc_hqx(data.translate(_REV8), (_REV8[crc & 0xFF] << 8) | _REV8[crc >> 8])
    return (_REV8[r & 0xFF] << 8) | _REV8[r >> 8]


def _field_getter(cls: type) -> Callable[[Any], tuple] | None:
    """Payload values of a message of ``cls`` in wire order (arrays flattened), or None
    when the type has char fields (pymavlink encodes those).

    The getter is generated from the dialect's field names (identifiers by construction),
    e.g. ``lambda m: (m.time_usec, m.x, *m.q[:4], ...)``: one expression, no loop."""
    if "s" in cls.unpacker.format:
        return None
    terms = []
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
        if not name.isidentifier():
            return None
        terms.append(f"*m.{name}[:{n}]" if n else f"m.{name}")
    return eval(f"lambda m: ({', '.join(terms)},)")  # noqa: S307 - source built from identifiers


_GETTERS: dict[type, tuple[Callable[[Any], tuple], int, bytes, struct.Struct] | None] = {}


FrameParts = tuple[int, bytes, bytes]
"""(message id, CRC extra byte, MAVLink 2 payload): a frame without its header and CRC,
which depend on the link (sequence number); one message sent on two links is packed once."""


def frame_parts(msg: Any) -> FrameParts | None:
    """The header-free parts of ``msg``'s frame (payload with MAVLink 2's trailing zeros
    cut), or None for types this path does not cover (char fields)."""
    cls = type(msg)
    spec = _GETTERS.get(cls, False)
    if spec is False:
        getter = _field_getter(cls)
        spec = None if getter is None else (getter, cls.id, bytes((cls.crc_extra,)), cls.unpacker)
        _GETTERS[cls] = spec
    if spec is None:
        return None
    getter, msgid, crc_extra, packer = spec
    return msgid, crc_extra, packer.pack(*getter(msg)).rstrip(b"\0") or b"\0"  # >= 1 byte


def frames_from_parts(parts: Iterable[FrameParts], seq: int, sysid: int, compid: int) -> bytes:
    """The unsigned MAVLink 2 frames of ``parts``, concatenated, from (sysid, compid) with
    sequence numbers ``seq``, ``seq + 1``, ... (mod 256).

    One loop over a tick's messages: the header and the CRC (``crc_mcrf4xx`` written out,
    register 0xFFFF reflected is 0xFFFF) are built inline, since this runs for every frame
    every vehicle sends."""
    header_pack, crc_pack, rev, crc_hqx = _HEADER_V2.pack, _CRC.pack, _REV8, binascii.crc_hqx
    out = []
    for msgid, crc_extra, payload in parts:
        body = header_pack(_MAGIC_V2, len(payload), 0, 0, seq, sysid, compid, msgid & 0xFFFF,
                           msgid >> 16)[1:] + payload
        r = crc_hqx((body + crc_extra).translate(rev), 0xFFFF)
        out.append(b"\xfd" + body + crc_pack((rev[r & 0xFF] << 8) | rev[r >> 8]))
        seq = (seq + 1) & 0xFF
    return b"".join(out)


def encode_frame(msg: Any, seq: int, sysid: int, compid: int) -> bytes | None:
    """MAVLink 2 frame of ``msg`` (unsigned), byte-identical to pymavlink's ``pack``;
    None for types this path does not cover (char fields)."""
    parts = frame_parts(msg)
    return None if parts is None else frames_from_parts((parts,), seq, sysid, compid)


def _decoder(cls: type) -> tuple | None:
    """(unpacker, size, tuple-builder) to decode ``cls`` payloads as pymavlink does, or None
    for types with char fields (pymavlink decodes those)."""
    if "s" in cls.unpacker.format:
        return None
    orders, lengths = list(cls.orders), list(cls.lengths)
    if sum(lengths) == len(lengths):
        def build(t: tuple) -> list:
            return [t[o] for o in orders]
    else:
        spans = []
        for order in orders:
            n = lengths[order]
            tip = sum(lengths[:order])
            spans.append((tip, n))

        def build(t: tuple) -> list:
            return [t[tip] if n == 1 else list(t[tip : tip + n]) for tip, n in spans]
    return cls.unpacker, cls.unpacker.size, build


_DECODERS: dict[int, tuple | None] = {}


def decode_frame(frame: bytearray) -> Any | None:
    """Decode one unsigned MAVLink 2 frame whose CRC is valid, as pymavlink's ``decode`` does
    (same message object, header, _msgbuf, _payload, _crc); None when this path does not
    apply (MAVLink 1, signed or flagged frames, unknown ids, char fields, bad CRC, bad length),
    and pymavlink decides."""
    if len(frame) < _HEADER_LEN_V2 + _CRC_LEN or frame[0] != _MAGIC_V2 or frame[2] != 0:
        return None
    mlen = frame[1]
    if mlen != len(frame) - (_HEADER_LEN_V2 + _CRC_LEN):
        return None
    msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
    spec = _DECODERS.get(msgid, False)
    if spec is False:
        cls = MAV.mavlink_map.get(msgid)
        dec = None if cls is None else _decoder(cls)
        spec = None if dec is None else (cls, *dec)
        _DECODERS[msgid] = spec
    if spec is None:
        return None
    cls, unpacker, size, build = spec
    crc = frame[-2] | (frame[-1] << 8)
    if crc != crc_mcrf4xx(bytes(frame[1:-2]) + bytes((cls.crc_extra,))):
        return None
    payload = bytes(frame[_HEADER_LEN_V2:-2])
    if len(payload) < size:
        payload += bytes(size - len(payload))
    m = cls(*build(unpacker.unpack(payload[:size])))
    m._signed = False
    m._msgbuf = frame
    m._payload = frame[6:-2]
    m._crc = crc
    m._header = MAV.MAVLink_header(msgid, 0, frame[3], mlen, frame[4], frame[5], frame[6])
    return m


@dataclass
class LinkStats:
    """Counters of one link: messages accepted and drops per reason."""

    received: int = 0
    sent: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    def drop(self, reason: str, count: int = 1) -> None:
        """Count ``count`` drops for ``reason``."""
        self.dropped[reason] = self.dropped.get(reason, 0) + count

    def total_dropped(self) -> int:
        """All drops, every reason."""
        return sum(self.dropped.values())


class MockSigning:
    """The run's key and, per vehicle, the stream table its links share and their link ids
    (0 for the first link opened, 1 for the next: PX4 signs with its instance number)."""

    def __init__(self, key: SigningKey) -> None:
        self.key = key
        self._streams: dict[int, dict] = {}
        self._links: dict[int, int] = {}

    def __repr__(self) -> str:
        return f"MockSigning(key id {self.key.fingerprint})"

    def attach(self, mav: Any, sysid: int) -> SigningGuard:
        """Sign ``mav`` (a link of vehicle ``sysid``) and guard what it accepts."""
        link_id = self._links.get(sysid, 0)
        self._links[sysid] = link_id + 1
        return SigningGuard.install(mav, self.key, link_id=link_id, streams=self._streams.setdefault(sysid, {}))


class Codec:
    """Encoder and per-datagram parser for one vehicle's end of a link (no I/O).

    ``sysid``/``compid`` are the vehicle's; messages with a ``target_system`` other
    than 0 or ``sysid`` are dropped as ``other_system``. ``signing`` (or a bare
    ``signing_key``) signs the link (module docstring).
    """

    def __init__(self, sysid: int, compid: int = 1, signing_key: bytes | None = None,
                 signing: MockSigning | None = None) -> None:
        self.sysid = sysid
        self.compid = compid
        self.mav = MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.stats = LinkStats()
        if signing is None and signing_key is not None:
            signing = MockSigning(SigningKey(signing_key))
        self.signed = signing is not None
        """Signing on: only correctly signed frames (and PX4's unsigned allowlist) pass."""
        self.guard = signing.attach(self.mav, sysid) if signing is not None else None

    def encode(self, msg: Any) -> bytes:
        """Pack ``msg`` as a MAVLink 2 frame from this vehicle (advances the sequence)."""
        mav = self.mav
        buf = None if self.signed else encode_frame(msg, mav.seq, mav.srcSystem, mav.srcComponent)
        if buf is None:
            buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        self.stats.sent += 1
        return buf

    def encode_many_parts(self, parts: list[FrameParts] | tuple[FrameParts, ...]) -> bytes:
        """Frames of every item of ``parts`` (:func:`frame_parts`), concatenated in order,
        unsigned (advances the sequence once per frame); a signed link packs each message
        itself (:meth:`encode`)."""
        assert not self.signed, "a signed frame signs its header: encode the message"
        mav = self.mav
        buf = frames_from_parts(parts, mav.seq, mav.srcSystem, mav.srcComponent)
        mav.seq = (mav.seq + len(parts)) & 0xFF
        self.stats.sent += len(parts)
        return buf

    def parse_datagram(self, data: bytes) -> list[Any]:
        """Decode every valid frame in one datagram; count and drop the rest."""
        out: list[Any] = []
        n = len(data)
        i = 0
        stats = self.stats
        while i < n:
            magic = data[i]
            if magic != _MAGIC_V2 and magic != _MAGIC_V1:
                j = i + 1
                while j < n and data[j] != _MAGIC_V2 and data[j] != _MAGIC_V1:
                    j += 1
                stats.drop("garbage")
                i = j
                continue
            if magic == _MAGIC_V2:
                if n - i < 3:
                    stats.drop("truncated")
                    break
                length = _HEADER_LEN_V2 + data[i + 1] + _CRC_LEN
                if data[i + 2] & _IFLAG_SIGNED:
                    length += _SIGNATURE_LEN
                if data[i + 2] & ~_IFLAG_SIGNED:
                    stats.drop("bad_flags")
                    i += 1
                    continue
            else:
                if n - i < 2:
                    stats.drop("truncated")
                    break
                length = _HEADER_LEN_V1 + data[i + 1] + _CRC_LEN
            if n - i < length:
                stats.drop("truncated")
                break
            frame = bytearray(data[i : i + length])
            try:
                msg = None if self.signed else decode_frame(frame)
                if msg is None:
                    msg = self.mav.decode(frame)
            except MAV.MAVError as exc:
                reason = str(exc.message if hasattr(exc, "message") else exc)
                if "CRC" in reason:
                    stats.drop("bad_crc")
                elif "signature" in reason.lower() and self.guard is not None:
                    stats.drop(self.guard.take_reject())
                else:
                    stats.drop("bad_frame")
                i += length  # the frame is consumed, as the MAVLink C parser does
                continue
            except Exception:  # noqa: BLE001 - hostile input must never kill the link
                stats.drop("bad_frame")
                i += length
                continue
            i += length
            if isinstance(msg, MAV.MAVLink_unknown):
                stats.drop("unknown_id")
                continue
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.sysid) and msg.id not in _ANSWERED_FOR_OTHERS:
                stats.drop("other_system")
                continue
            stats.received += 1
            out.append(msg)
        return out


class UdpLink:
    """A vehicle's UDP endpoint: bound locally, sending to a target, replying to peers."""

    def __init__(self, codec: Codec, target_port: int, local_port: int = 0,
                 host: str = "127.0.0.1") -> None:
        self.codec = codec
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self.peer: tuple[str, int] = (host, target_port)

    @property
    def local_port(self) -> int:
        """The bound local port (resolved when bound ephemeral)."""
        return int(self.sock.getsockname()[1])

    def fileno(self) -> int:
        """Socket descriptor, for select/poll."""
        return self.sock.fileno()

    def send_bytes(self, buf: bytes) -> None:
        """Send an encoded frame (or several concatenated) to the peer; drop on a full buffer."""
        try:
            self.sock.sendto(buf, self.peer)
        except (BlockingIOError, ConnectionRefusedError, OSError):
            self.codec.stats.drop("send_failed")

    def send(self, msgs: Iterable[Any]) -> None:
        """Encode and send messages, one datagram each (as PX4 does over UDP)."""
        for msg in msgs:
            self.send_bytes(self.codec.encode(msg))

    def receive(self, max_datagrams: int = 256) -> list[Any]:
        """Read every pending datagram (bounded) and return the valid messages."""
        out: list[Any] = []
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(_RECV_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                # ICMP port unreachable from a previous send surfaces here on Linux.
                continue
            msgs = self.codec.parse_datagram(data)
            if msgs and (not self.codec.signed or any(m.get_signed() for m in msgs)):
                self.peer = (addr[0], addr[1])  # signed: only a correctly signed frame moves it
            out.extend(msgs)
        return out

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

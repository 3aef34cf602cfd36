"""MAVLink 2 signing: the key, and pymavlink's signing with each refusal sorted by kind.

A signed frame carries link id, a 48-bit timestamp (10 µs units since 2015-01-01 UTC)
and the first 6 bytes of SHA-256(key ‖ frame); pymavlink computes and checks them
(``MAVLink.signing``, ``mavfile.setup_signing``, ``allow_unsigned_callback``,
``signing.stream_timestamps``). What this module adds:

- :class:`SigningKey`: 32 bytes from a file (raw 32 bytes or 64 hex digits) or from 64
  hex digits; its repr and str never show the key, and no error message quotes it.
- :class:`SigningGuard`: wraps one pymavlink ``MAVLink`` object's check so that every
  refused frame is counted as ``unsigned``, ``bad_signature`` or ``replay`` (timestamp
  not newer than the last one of its (link id, sysid, compid) stream, or a new stream
  more than one minute behind our clock: the MAVLink signing spec's rules, checked by
  pymavlink before the signature). pymavlink records a stream's timestamp before it
  compares the signature; the guard puts it back when the signature is wrong, so only
  correctly signed frames advance a stream (the spec; the C library's
  ``mavlink_signature_check`` does the same).
- Outgoing timestamps follow the wall clock: pymavlink adds 1 per frame sent from the
  time signing was set up, so a long-running sender falls behind real time and, once
  more than a minute behind, a peer that starts later refuses it as a stale new stream.
  The spec asks a system that knows the time to stamp with it; :class:`WallClockSigning`
  keeps pymavlink's state but reads its timestamp as max(last + 1, now).
- :data:`PX4_UNSIGNED_ALLOWLIST`: the messages PX4 accepts unsigned on every link with a
  key set, which the mock accepts too (our companion and ``mission`` accept none) (``unsigned_messages`` in PX4-Autopilot src/modules/mavlink/mavlink_sign_control.cpp:
  HEARTBEAT for link discovery, RADIO_STATUS from radios that cannot sign; ADSB_VEHICLE
  and COLLISION only on a traffic-receiver link, which we do not have).
"""

from __future__ import annotations

import hashlib
import os
import re
import struct
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from pymavlink.dialects.v20 import common as _mav

KEY_LEN = 32
"""A MAVLink 2 secret key is 32 bytes (SETUP_SIGNING.secret_key)."""
SIGNING_EPOCH_UNIX_S = 1420070400
"""2015-01-01 00:00:00 UTC, time zero of signing timestamps (MAVLink signing spec)."""
TIMESTAMP_UNITS_PER_S = 100_000
"""Signing timestamps count 10 µs units."""
NEW_STREAM_MAX_BEHIND = 6000 * 1000
"""A new stream may start at most one minute (in 10 µs units) behind our timestamp
(MAVLink signing spec; pymavlink check_signature uses this bound)."""
SIGNATURE_BLOCK_LEN = 13
"""link id (1) + timestamp (6) + signature (6), appended when incompat flag 0x01 is set."""

PX4_UNSIGNED_ALLOWLIST = frozenset({_mav.MAVLINK_MSG_ID_HEARTBEAT, _mav.MAVLINK_MSG_ID_RADIO_STATUS})
"""Message ids accepted unsigned on every link (PX4 mavlink_sign_control.cpp unsigned_messages)."""

REJECT_KINDS = ("unsigned", "bad_signature", "replay")
_HEX_RE = re.compile(r"^[0-9a-fA-F]{64}$")
_MAX_KEY_FILE_BYTES = 4096


class SigningKeyError(ValueError):
    """A --signing-key that is not a usable key; the message never quotes key material."""


@dataclass(frozen=True, repr=False)
class SigningKey:
    """A 32-byte MAVLink 2 secret key; never shown by repr/str."""

    secret: bytes = field(repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.secret, bytes) or len(self.secret) != KEY_LEN:
            raise SigningKeyError(f"a MAVLink 2 signing key is {KEY_LEN} bytes")
        if self.secret == bytes(KEY_LEN):
            raise SigningKeyError("an all-zero signing key means 'signing off' to PX4 (SETUP_SIGNING); use another key")

    def __repr__(self) -> str:
        return "SigningKey(<redacted>)"

    __str__ = __repr__

    @property
    def fingerprint(self) -> str:
        """8 hex digits of SHA-256 of the key: tells two keys apart without revealing either."""
        return hashlib.sha256(b"swarmnav key id:" + self.secret).hexdigest()[:8]


def _from_text(text: str) -> bytes | None:
    t = text.strip()
    return bytes.fromhex(t) if _HEX_RE.match(t) else None


def parse_signing_key(arg: str) -> SigningKey:
    """The key of ``--signing-key FILE|HEX``: a readable file holding 32 raw bytes or 64 hex
    digits, else the argument itself as 64 hex digits. SigningKeyError otherwise."""
    path = Path(arg)
    if path.is_dir():
        raise SigningKeyError(f"--signing-key {arg}: is a directory; give a key file or 64 hex digits")
    if path.exists():
        try:
            with path.open("rb") as f:
                data = f.read(_MAX_KEY_FILE_BYTES + 1)
        except OSError as exc:
            raise SigningKeyError(f"--signing-key {arg}: cannot read: {exc.strerror or exc}") from None
        if len(data) == KEY_LEN:
            return SigningKey(data)
        secret = None
        if len(data) <= _MAX_KEY_FILE_BYTES:
            try:
                secret = _from_text(data.decode("ascii"))
            except UnicodeDecodeError:
                secret = None
        if secret is None:
            raise SigningKeyError(f"--signing-key {arg}: the file must hold {KEY_LEN} raw bytes or "
                                  f"{2 * KEY_LEN} hex digits (it holds {len(data)} bytes)")
        return SigningKey(secret)
    secret = _from_text(arg)
    if secret is None:
        # the argument may be a mistyped key: say what it is not, never echo it
        raise SigningKeyError(f"--signing-key: not an existing file and not {2 * KEY_LEN} hex digits "
                              f"(a {KEY_LEN}-byte key); got {len(arg)} characters")
    return SigningKey(secret)


def signing_timestamp(unix_s: float) -> int:
    """Signing timestamp [10 µs since 2015-01-01] of a UTC instant, as pymavlink's setup_signing computes it."""
    return int(max(unix_s - SIGNING_EPOCH_UNIX_S, 0.0) * TIMESTAMP_UNITS_PER_S)


def write_key_file(key: SigningKey, directory: str | None = None) -> Path:
    """Write ``key`` (64 hex digits) to a new file readable by its owner only (0600); the caller deletes it."""
    fd, name = tempfile.mkstemp(prefix="swarmnav-key-", suffix=".hex", dir=directory)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, key.secret.hex().encode("ascii") + b"\n")
    finally:
        os.close(fd)
    return Path(name)


class InheritedKey:
    """A key handed to child processes as an inherited file descriptor, never as a file.

    The key (64 hex digits) is written to an anonymous memory file (Linux ``memfd_create``,
    0600, then sealed against any change) that has no name in any filesystem. A child
    started with ``pass_fds=handle.pass_fds`` and ``--signing-key handle.path``
    (``/dev/fd/N``) reads it as it reads a key file. The memory is freed when the last
    process holding the descriptor ends, whichever way it ends: a SIGKILLed parent leaves
    nothing behind (a temporary file, by contrast, stays on disk until someone deletes it,
    and unlinking it "once every child has opened it" needs the children to say so; a pipe
    would need one per child, read once). Without ``memfd_create`` (not Linux) it falls
    back to a 0600 temporary file deleted by ``close`` — and left behind by a SIGKILL.
    Use as a context manager, or call ``close``.
    """

    def __init__(self, key: SigningKey) -> None:
        self._file: Path | None = None
        self.fd: int | None = None
        if hasattr(os, "memfd_create"):
            import fcntl

            fd = os.memfd_create("swarmnav-key", os.MFD_CLOEXEC | os.MFD_ALLOW_SEALING)
            try:
                os.fchmod(fd, 0o600)
                os.write(fd, key.secret.hex().encode("ascii") + b"\n")
                fcntl.fcntl(fd, fcntl.F_ADD_SEALS,
                            fcntl.F_SEAL_WRITE | fcntl.F_SEAL_GROW | fcntl.F_SEAL_SHRINK | fcntl.F_SEAL_SEAL)
            except BaseException:
                os.close(fd)
                raise
            self.fd = fd
        else:  # pragma: no cover - not Linux
            self._file = write_key_file(key)

    @property
    def path(self) -> Path:
        """What the children take as ``--signing-key``: /dev/fd/N (or the fallback file)."""
        return Path(f"/dev/fd/{self.fd}") if self.fd is not None else self._file  # type: ignore[return-value]

    @property
    def pass_fds(self) -> tuple[int, ...]:
        """For ``subprocess.Popen(pass_fds=...)``: the descriptor the children inherit."""
        return (self.fd,) if self.fd is not None else ()

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if self._file is not None:
            self._file.unlink(missing_ok=True)
            self._file = None

    def __enter__(self) -> "InheritedKey":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_TS = struct.Struct("<IH")


class WallClockSigning(_mav.MAVLinkSigning):
    """pymavlink's signing state whose ``timestamp`` never lags the wall clock (module docstring)."""

    def __init__(self, state: Any, clock: Callable[[], float] = time.time) -> None:
        self._clock = clock
        self.__dict__.update({k: v for k, v in vars(state).items() if k != "timestamp"})
        self._timestamp = int(state.timestamp)

    @property  # type: ignore[override]
    def timestamp(self) -> int:
        return max(self._timestamp, signing_timestamp(self._clock()))

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = int(value)


@dataclass
class SigningGuard:
    """Counts, by kind, the frames one pymavlink ``MAVLink`` object refuses for signing.

    ``install`` hooks the object (its ``check_signature`` and ``allow_unsigned_callback``);
    pymavlink still does every check and raises its ``MAVError("Invalid signature")``,
    which a parser turns into a drop; ``last_reject`` names the kind of the latest.
    """

    allow_unsigned: frozenset[int] = PX4_UNSIGNED_ALLOWLIST
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_KINDS, 0))
    accepted_unsigned: int = 0
    last_reject: str | None = None
    _pending: str | None = None

    @classmethod
    def install(cls, mav: Any, key: SigningKey | None = None, *, link_id: int = 0,
                allow_unsigned: Iterable[int] = PX4_UNSIGNED_ALLOWLIST,
                streams: dict | None = None, clock: Callable[[], float] = time.time) -> "SigningGuard":
        """Guard ``mav``; with ``key``, also set its signing state as ``mavfile.setup_signing``
        does (sign outgoing, ``link_id``, timestamp from ``clock``). ``streams`` shares one
        table of stream timestamps between several objects (PX4 keeps one for every link,
        so a frame heard on one link cannot be replayed on another)."""
        guard = cls(frozenset(allow_unsigned))
        sig = mav.signing = WallClockSigning(mav.signing, clock)
        if key is not None:
            sig.secret_key = key.secret
            sig.sign_outgoing = True
            sig.link_id = link_id
        if sig.secret_key is None:
            raise SigningKeyError("signing guard installed on a link without a key")
        if streams is not None:
            sig.stream_timestamps = streams
        original = mav.check_signature

        def check_signature(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
            return guard._check(original, sig, msgbuf, src_system, src_component)

        mav.check_signature = check_signature
        sig.allow_unsigned_callback = guard._allow
        return guard

    def _check(self, original: Callable[..., bool], sig: Any, msgbuf: bytearray, src_system: int,
               src_component: int) -> bool:
        stream = (msgbuf[-SIGNATURE_BLOCK_LEN], src_system, src_component)
        before = sig.stream_timestamps.get(stream)
        clock_before = sig.timestamp
        ok = bool(original(msgbuf, src_system, src_component))
        if ok:
            self._pending = None
            return True
        lo, hi = _TS.unpack(bytes(msgbuf[-12:-6]))
        ts = lo | (hi << 32)
        stale = ts <= before if before is not None else ts + NEW_STREAM_MAX_BEHIND < clock_before
        if stale:
            self._pending = "replay"
        else:
            self._pending = "bad_signature"
            if before is None:
                sig.stream_timestamps.pop(stream, None)
            else:
                sig.stream_timestamps[stream] = before
        return False

    def _allow(self, mav: Any, msg_id: int) -> bool:
        kind, self._pending = self._pending or "unsigned", None
        if msg_id in self.allow_unsigned:
            self.accepted_unsigned += 1
            return True
        self.rejected[kind] += 1
        self.last_reject = kind
        return False

    def take_reject(self) -> str:
        """The kind of the frame just refused (``unsigned`` if none recorded), and forget it."""
        kind, self.last_reject = self.last_reject or "unsigned", None
        return kind

    def total_rejected(self) -> int:
        return sum(self.rejected.values())

    def hint(self) -> str:
        """A clause for an error message when frames were refused ('' if none was)."""
        if not self.total_rejected():
            return ""
        counts = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in self.rejected.items() if v)
        return f"; refused frames ({counts}): does the other end sign with the same key?"


def sign_mavfile(conn: Any, key: SigningKey, link_id: int = 0, allow_unsigned: Iterable[int] = ()) -> SigningGuard:
    """Sign a pymavlink ``mavfile`` connection (``setup_signing``) and guard what it accepts:
    by default nothing unsigned (our clients need no HEARTBEAT or RADIO_STATUS from an
    unsigned source; a spoofed vehicle HEARTBEAT would otherwise change the mode and armed
    state the companion believes). The vehicle side keeps PX4's allowlist (sitl_mock.io.link).

    A mavfile opened in MAVLink 1 replaces its ``mav`` object (and so drops the signing
    state) when the first MAVLink 2 byte arrives (``auto_mavlink_version``); it is switched
    to MAVLink 2 first, so signing cannot silently fall away."""
    conn.auto_mavlink_version(b"\xfd")
    if getattr(conn, "WIRE_PROTOCOL_VERSION", "2.0") != "2.0":
        raise SigningKeyError("MAVLink 2 signing needs a MAVLink 2 connection")
    conn.setup_signing(key.secret, sign_outgoing=True, link_id=link_id)
    return SigningGuard.install(conn.mav, allow_unsigned=allow_unsigned)

"""MAVLink 2 framing of many payloads in one compiled pass.

:func:`frame_rows` turns payload rows (``sitl_mock.px4.stream_batch``) into unsigned
MAVLink 2 frames: the trailing-zero cut (at least one byte stays), the 10-byte header with
each frame's sequence number, system and component, and the CRC-16/MCRF4XX over header
and payload followed by the message's CRC extra, the bytes pymavlink's ``pack`` writes
(tests/unit/sitl_mock/test_stream_batch.py holds them to it). The CRC is the X.25
byte-wise update MAVLink's own C library uses (``crc_accumulate`` in checksum.h).
Compiled by numba as the mock's other kernels are; without numba the same code runs as
Python.
"""

from __future__ import annotations

import numpy as np

from sitl_mock.base.kernels import njit

MAX_PAYLOAD = 255
FRAME_OVERHEAD = 12
"""Header (10 bytes) and CRC (2) of an unsigned MAVLink 2 frame."""


@njit(cache=True)
def frame_rows(payload, size, msgid, crc_extra, valid, rows, bounds, seq0, sysid, compid, out, offsets,
               counts):  # pragma: no cover - compiled
    """Frame ``rows[f]`` of ``payload`` (R, >= size) uint8, f = 0..F-1, into ``out`` (at
    least F * 267 bytes), skipping rows where ``valid`` is False (a zero-length entry).

    Per row (R,): ``size`` (its full payload length, before the cut), ``msgid``,
    ``crc_extra``, ``valid``. Link ln (of L) sends frames ``bounds[ln]`` to
    ``bounds[ln + 1]`` (``bounds``: (L + 1,), from 0 to F); per link (L,): ``seq0`` its next
    sequence number, ``sysid``, ``compid``; ``counts`` (zeros in) gets how many frames it
    sends, numbered ``seq0``, ``seq0 + 1``, ... mod 256. ``offsets`` (F + 1,) gets each
    frame's start in ``out`` and the end, so one link's frames are one slice. Returns the
    end."""
    pos = 0
    for ln in range(bounds.shape[0] - 1):
        for f in range(bounds[ln], bounds[ln + 1]):
            pos = _frame(payload, size, msgid, crc_extra, valid, rows[f], seq0, sysid, compid, ln, out,
                         pos, counts)
            offsets[f + 1] = pos
    offsets[0] = 0
    return pos


@njit(cache=True, inline="always")
def _frame(payload, size, msgid, crc_extra, valid, r, seq0, sysid, compid, ln, out, pos,
           counts):  # pragma: no cover - compiled
    """Frame row ``r`` at ``out[pos:]`` for link ``ln``; returns the end (``pos`` if skipped)."""
    if not valid[r]:
        return pos
    n = size[r]
    while n > 1 and payload[r, n - 1] == 0:
        n -= 1
    m = msgid[r]
    out[pos] = 0xFD
    out[pos + 1] = n
    out[pos + 2] = 0
    out[pos + 3] = 0
    out[pos + 4] = (seq0[ln] + counts[ln]) & 0xFF
    out[pos + 5] = sysid[ln]
    out[pos + 6] = compid[ln]
    out[pos + 7] = m & 0xFF
    out[pos + 8] = (m >> 8) & 0xFF
    out[pos + 9] = (m >> 16) & 0xFF
    counts[ln] += 1
    for k in range(n):
        out[pos + 10 + k] = payload[r, k]
    crc = 0xFFFF
    for k in range(1, 10 + n + 1):
        b = out[pos + k] if k < 10 + n else crc_extra[r]
        t = (b ^ (crc & 0xFF)) & 0xFF
        t = (t ^ (t << 4)) & 0xFF
        crc = ((crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4)) & 0xFFFF
    out[pos + 10 + n] = crc & 0xFF
    out[pos + 11 + n] = crc >> 8
    return pos + FRAME_OVERHEAD + n


def frame_buffers(n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """An output buffer and offsets array large enough for ``n_frames`` frames."""
    return (np.empty(max(1, n_frames) * (FRAME_OVERHEAD + MAX_PAYLOAD), dtype=np.uint8),
            np.empty(n_frames + 1, dtype=np.int64))

"""Telemetry log (.tlog) of a MAVLink link, both directions, as QGroundControl writes it.

Each record is an 8-byte big-endian timestamp (µs since the Unix epoch, wall clock) and
the message's raw MAVLink frame. pymavlink reads it back (``mavutil.mavlink_connection(
"x.tlog")``, mavlogdump.py) and so do QGroundControl and MAVExplorer. pymavlink's own
``setup_logfile`` does not record UDP traffic (its UDP receive path bypasses it), and it
records no sent messages, hence this writer.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import Any


class TlogWriter:
    """Appends MAVLink messages (received or sent) to a .tlog file."""

    def __init__(self, path: Path) -> None:
        self._f = Path(path).open("wb")

    def write(self, msg: Any) -> None:
        """Record a pymavlink message that has been packed or parsed (it has its frame)."""
        buf = msg.get_msgbuf()
        if not buf:
            return
        usec = int(time.time() * 1e6) & ~3
        self._f.write(struct.pack(">Q", usec) + bytes(buf))

    def close(self) -> None:
        self._f.close()

"""MAVLink FTP (FILE_TRANSFER_PROTOCOL, #110) answered as a vehicle without files answers it.

PX4 runs a MAVLink FTP server (src/modules/mavlink/mavlink_ftp.cpp); MAVProxy and QGC try
it first, e.g. for ``@PARAM/param.pck``, and only after a NAK fall back to the parameter
protocol, or after a timeout of ten retries when nobody answers. The mock has no file
system behind FTP, so every request is refused at once with a proper NAK, in the
protocol's form (mavlink.io "File Transfer Protocol"): the reply's ``seq`` is the
request's + 1, ``session`` and ``req_opcode`` echo the request, ``opcode`` is NAK (129),
``size`` 1 and ``data[0]`` the error: FileNotFound for what names a path (there is none),
UnknownCommand for anything else; TerminateSession and ResetSessions are ACKed (there is
no session to end, which is what the client asked for).

Pure: a decoded message in, reply messages out.
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import common as MAV

OP_TERMINATE_SESSION = 1
OP_RESET_SESSIONS = 2
OP_ACK = 128
OP_NAK = 129
PATH_OPCODES = frozenset({3, 4, 6, 8, 9, 10, 11, 12, 13, 14, 16})
"""ListDirectory, OpenFileRO, CreateFile, RemoveFile, CreateDirectory, RemoveDirectory,
OpenFileWO, TruncateFile, Rename, CalcFileCRC32, ListDirectoryWithTime: they name a path."""
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10

_HEADER = struct.Struct("<HBBBBBBI")
"""seq, session, opcode, size, req_opcode, burst_complete, padding, offset."""
PAYLOAD_LEN = 251


def ftp_reply(msg: Any, sysid: int, compid: int) -> list[Any]:
    """The reply to one FILE_TRANSFER_PROTOCOL request addressed to (sysid, compid) or 0;
    nothing for requests addressed elsewhere or too short to carry a header."""
    if msg.target_system not in (0, sysid) or msg.target_component not in (0, compid):
        return []
    payload = bytes(msg.payload)
    if len(payload) < _HEADER.size:
        return []
    seq, session, opcode, _, _, _, _, _ = _HEADER.unpack_from(payload)
    if opcode in (OP_ACK, OP_NAK):
        return []  # a reply, not a request
    if opcode in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
        body = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_ACK, 0, opcode, 0, 0, 0)
    else:
        error = ERR_FILE_NOT_FOUND if opcode in PATH_OPCODES else ERR_UNKNOWN_COMMAND
        body = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_NAK, 1, opcode, 0, 0, 0) + bytes((error,))
    data = list(body.ljust(PAYLOAD_LEN, b"\0"))
    return [MAV.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), data)]

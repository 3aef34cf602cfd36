"""MAVLink FTP refused as a vehicle without files refuses it (sitl_mock.px4.ftp_server).

Reference: the MAVLink FTP spec (mavlink.io "File Transfer Protocol": header seq u16,
session, opcode, size, req_opcode, burst_complete, padding, offset u32; a response's seq is
the request's + 1; NAK = 129 with the error in data[0]: FileNotFound 10, UnknownCommand 7)
and MAVProxy's own decoder (MAVProxy.modules.mavproxy_ftp op_parse), which must read the
reply as a NAK for the request it sent.
"""

from __future__ import annotations

import struct

import pytest

from sitl_mock.px4.ftp_server import ftp_reply
from sitl_mock.io.link import MAV, Codec

HEADER = struct.Struct("<HBBBBBBI")


def request(opcode: int, seq: int = 41, session: int = 3, target=(1, 1), path: bytes = b"@PARAM/param.pck"):
    body = HEADER.pack(seq, session, opcode, len(path), 0, 0, 0, 0) + path
    msg = MAV.MAVLink_file_transfer_protocol_message(0, target[0], target[1], list(body.ljust(251, b"\0")))
    (decoded,) = Codec(target[0] or 1).parse_datagram(msg.pack(MAV.MAVLink(None, srcSystem=255, srcComponent=230)))
    return decoded


def reply_header(reply) -> tuple:  # type: ignore[no-untyped-def]
    return HEADER.unpack_from(bytes(reply.payload))


@pytest.mark.parametrize("opcode,error", [(4, 10), (3, 10), (16, 10), (5, 7), (15, 7), (200, 7)])
def test_requests_get_a_nak_for_that_request(opcode: int, error: int):
    """OpenFileRO / ListDirectory(WithTime) name a path that does not exist (FileNotFound);
    ReadFile / BurstReadFile / unknown opcodes have no session to act on (UnknownCommand)."""
    (reply,) = ftp_reply(request(opcode), 1, 1)
    assert (reply.target_system, reply.target_component) == (255, 230)
    seq, session, op, size, req_opcode, _, _, _ = reply_header(reply)
    assert (seq, session, op, size, req_opcode) == (42, 3, 129, 1, opcode)
    assert bytes(reply.payload)[HEADER.size] == error


def test_terminate_and_reset_are_acked():
    for opcode in (1, 2):
        (reply,) = ftp_reply(request(opcode, seq=65535), 1, 1)
        seq, _, op, size, req_opcode, _, _, _ = reply_header(reply)
        assert (seq, op, size, req_opcode) == (0, 128, 0, opcode)  # seq wraps at 16 bits


def test_other_targets_and_replies_get_nothing():
    assert ftp_reply(request(4, target=(2, 1)), 1, 1) == []
    assert ftp_reply(request(4, target=(1, 100)), 1, 1) == []
    assert ftp_reply(request(129), 1, 1) == []  # a NAK is a reply, not a request


def test_mavproxy_reads_it_as_the_nak_of_its_open():
    from MAVProxy.modules.mavproxy_ftp import ERR_FileNotFound, OP_Nack, OP_OpenFileRO, FTPWorker

    (reply,) = ftp_reply(request(OP_OpenFileRO), 1, 1)
    op = FTPWorker.op_parse(None, reply)  # type: ignore[arg-type]
    assert (op.opcode, op.req_opcode, list(op.payload)) == (OP_Nack, OP_OpenFileRO, [ERR_FileNotFound])

"""MAVLink 2 signing: key parsing, each kind of refusal, the swarm bus, timestamps.

References:
- MAVLink signing spec (mavlink.io "Message signing"): a frame is accepted only if its
  signature is SHA-256(key ‖ frame)[:6] and its timestamp is newer than the last one of its
  (link id, sysid, compid) stream; a new stream may be at most one minute behind; only
  correctly signed frames update a stream (the C library's mavlink_signature_check).
- pymavlink: every signed frame here is packed by a plain ``MAVLink`` object with
  ``signing.secret_key``/``sign_outgoing`` set, as pymavlink's own senders do; nothing is
  hand-signed.
- PX4 src/modules/mavlink/mavlink_sign_control.cpp: with a key set, HEARTBEAT and
  RADIO_STATUS are accepted unsigned on every link; ADSB_VEHICLE and COLLISION only on a
  traffic-receiver link; everything else must be signed.
"""

from __future__ import annotations

import os
import stat
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from companion.link.signing import (
    KEY_LEN,
    NEW_STREAM_MAX_BEHIND,
    SIGNING_EPOCH_UNIX_S,
    SigningGuard,
    SigningKey,
    SigningKeyError,
    parse_signing_key,
    signing_timestamp,
    write_key_file,
)
from companion.link.swarm_bus import OwnState, Received, SwarmBus, parse_swarm
from mission.fly import consecutive_free_ports
from sitl_mock.io.link import Codec, MockSigning

KEY = bytes(range(200, 232))
OTHER = bytes(range(7, 39))
NAN = float("nan")


def sender(key: bytes | None, ts: int | None = None, sysid: int = 245, compid: int = 190,
           link_id: int = 0) -> M.MAVLink:
    """A pymavlink sender; with ``key`` it signs (timestamp ``ts``, default now)."""
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.link_id = link_id
        mav.signing.timestamp = signing_timestamp(time.time()) if ts is None else ts
    return mav


def arm(mav: M.MAVLink) -> bytes:
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, *[NAN] * 6).pack(mav)


def types(msgs: list) -> list[str]:
    return [m.get_type() for m in msgs]


# ---------------------------------------------------------------- keys

def test_key_from_raw_file_hex_file_and_hex_argument(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    text = tmp_path / "hex.key"
    text.write_text(KEY.hex().upper() + "\n")
    assert parse_signing_key(str(raw)).secret == KEY
    assert parse_signing_key(str(text)).secret == KEY
    assert parse_signing_key(KEY.hex()).secret == KEY


@pytest.mark.parametrize("arg", [KEY.hex()[:-2], KEY.hex() + "00", "zz" * 32, "", "not-a-file-or-key"])
def test_bad_argument_is_one_error_that_never_echoes_it(arg):
    with pytest.raises(SigningKeyError) as exc:
        parse_signing_key(arg)
    msg = str(exc.value)
    assert "\n" not in msg and (not arg or arg not in msg)


@pytest.mark.parametrize("content", [KEY[:31], KEY + b"\0", b"\xff" * 64, KEY.hex()[:63].encode(), b""])
def test_bad_key_file_names_the_file_not_the_content(tmp_path, content):
    f = tmp_path / "bad.key"
    f.write_bytes(content)
    with pytest.raises(SigningKeyError) as exc:
        parse_signing_key(str(f))
    assert str(f) in str(exc.value) and (not content or content.hex() not in str(exc.value))


def test_all_zero_key_and_directory_are_refused(tmp_path):
    """PX4 SETUP_SIGNING: an all-zero key (and timestamp) turns signing off, so it is no key."""
    with pytest.raises(SigningKeyError, match="all-zero"):
        parse_signing_key("00" * KEY_LEN)
    with pytest.raises(SigningKeyError, match="directory"):
        parse_signing_key(str(tmp_path))


def test_key_never_shown_by_repr_str_or_configs():
    from companion.app import CompanionConfig
    key = SigningKey(KEY)
    cfg = CompanionConfig(signing_key=key)
    for text in (repr(key), str(key), repr(cfg), repr(MockSigning(key)), f"{key}"):
        assert KEY.hex() not in text.lower() and str(KEY) not in text


def test_key_file_is_owner_only_and_reads_back(tmp_path):
    path = write_key_file(SigningKey(KEY), str(tmp_path))
    try:
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        assert parse_signing_key(str(path)).secret == KEY
    finally:
        path.unlink()


def test_inherited_key_reaches_a_child_by_descriptor_and_leaves_nothing(tmp_path):
    """InheritedKey: a child given ``pass_fds`` reads the key from /dev/fd/N as from a key
    file; the memory file is 0600, has no name in any filesystem (its /proc link says
    ``memfd:``, deleted), refuses writes (sealed), and is gone once closed."""
    import subprocess
    import sys

    from companion.link.signing import InheritedKey

    key = SigningKey(KEY)
    child = ("import os, sys\nfrom companion.link.signing import parse_signing_key\n"
             "print(parse_signing_key(sys.argv[1]).fingerprint)\n"
             "fd = os.open(sys.argv[1], os.O_RDWR)\n"
             "try:\n    os.write(fd, b'0')\n    print('written')\nexcept PermissionError:\n    print('sealed')\n")
    with InheritedKey(key) as h:
        assert str(h.path) == f"/dev/fd/{h.fd}" and h.pass_fds == (h.fd,)
        assert os.readlink(f"/proc/self/fd/{h.fd}").startswith("/memfd:swarmnav-key")
        assert stat.S_IMODE(os.fstat(h.fd).st_mode) == 0o600
        r = subprocess.run([sys.executable, "-c", child, str(h.path)], pass_fds=h.pass_fds, capture_output=True,
                           text=True, timeout=60, cwd=tmp_path)
        assert r.stdout.split() == [key.fingerprint, "sealed"], r.stderr
        denied = subprocess.run([sys.executable, "-c", child, str(h.path)], capture_output=True, text=True,
                                timeout=60, cwd=tmp_path)  # not passed: the child has no such descriptor
        assert denied.returncode != 0 and KEY.hex() not in denied.stderr
        fd = h.fd
    assert h.fd is None
    with pytest.raises(OSError):
        os.fstat(fd)
    assert list(tmp_path.iterdir()) == []


def test_timestamp_units_are_10_us_since_2015():
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S) == 0
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S + 1.5) == 150_000


# ---------------------------------------------------------------- the mock's links

def test_unsigned_command_refused_allowlisted_unsigned_accepted():
    codec = Codec(1, signing_key=KEY)
    plain = sender(None)
    assert codec.parse_datagram(arm(plain)) == []
    hb = M.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(plain)
    radio = M.MAVLink_radio_status_message(200, 190, 90, 50, 40, 0, 0).pack(plain)
    adsb = M.MAVLink_adsb_vehicle_message(1, 0, 0, 0, 0, 0, 0, 0, b"X", 0, 0, 0, 0).pack(plain)
    assert types(codec.parse_datagram(hb) + codec.parse_datagram(radio)) == ["HEARTBEAT", "RADIO_STATUS"]
    assert codec.parse_datagram(adsb) == []  # PX4: traffic messages unsigned only on a traffic link
    assert codec.stats.dropped == {"unsigned": 2}


_TRAFFIC = {
    "command": lambda: M.MAVLink_command_int_message(1, 1, 0, M.MAV_CMD_DO_SET_MODE, 0, 0, 1, 6, 0, 0, 0, 0, 0),
    "attitude setpoint": lambda: M.MAVLink_set_attitude_target_message(10, 1, 1, 7, [1.0, 0, 0, 0], 0, 0, 0, 0.5),
    "position setpoint": lambda: M.MAVLink_set_position_target_local_ned_message(
        10, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0FF8, 0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0),
    "parameter set": lambda: M.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", 0.3, M.MAV_PARAM_TYPE_REAL32),
    "parameter read": lambda: M.MAVLink_param_request_list_message(1, 1),
    "mission count": lambda: M.MAVLink_mission_count_message(1, 1, 3, 0),
    "mission item": lambda: M.MAVLink_mission_item_int_message(1, 1, 0, 3, 16, 1, 1, 0, 0, 0, 0, 1, 2, 5.0, 0),
    "mission clear": lambda: M.MAVLink_mission_clear_all_message(1, 1, 0),
}


@pytest.mark.parametrize("kind", sorted(_TRAFFIC))
def test_every_kind_of_traffic_needs_the_key(kind):
    """PX4 mavlink_sign_control.cpp: none of these is on the unsigned allowlist."""
    codec = Codec(1, signing_key=KEY)
    make = _TRAFFIC[kind]
    assert codec.parse_datagram(make().pack(sender(None))) == []
    assert codec.parse_datagram(make().pack(sender(OTHER))) == []
    mav = sender(KEY)
    signed = make().pack(mav)
    assert len(codec.parse_datagram(signed)) == 1
    assert codec.parse_datagram(signed) == []
    assert codec.stats.dropped == {"unsigned": 1, "bad_signature": 1, "replay": 1}


def test_signed_command_accepted_wrong_key_is_bad_signature():
    codec = Codec(1, signing_key=KEY)
    assert types(codec.parse_datagram(arm(sender(KEY)))) == ["COMMAND_LONG"]
    assert codec.parse_datagram(arm(sender(OTHER))) == []
    tampered = bytearray(arm(sender(KEY)))
    tampered[-1] ^= 0x01  # the signature's last byte
    assert codec.parse_datagram(bytes(tampered)) == []
    assert codec.stats.dropped == {"bad_signature": 2}


def test_replay_and_stale_timestamps_are_replays():
    codec = Codec(1, signing_key=KEY)
    mav = sender(KEY)
    frame = arm(mav)
    assert types(codec.parse_datagram(frame)) == ["COMMAND_LONG"]
    assert codec.parse_datagram(frame) == []                       # the same bytes again
    mav.signing.timestamp -= 100
    assert codec.parse_datagram(arm(mav)) == []                    # older than the stream's last
    now = signing_timestamp(time.time())
    old_stream = sender(KEY, ts=now - NEW_STREAM_MAX_BEHIND - 10**5, sysid=200)
    assert codec.parse_datagram(arm(old_stream)) == []             # a new stream > 1 min behind
    recent_stream = sender(KEY, ts=now - NEW_STREAM_MAX_BEHIND // 2, sysid=201)
    assert types(codec.parse_datagram(arm(recent_stream))) == ["COMMAND_LONG"]  # 30 s behind: accepted
    assert codec.stats.dropped == {"replay": 3}


def test_a_bad_signature_does_not_advance_its_stream():
    """Spec / C library: only a correctly signed frame updates the stream's timestamp (pymavlink
    alone records it before comparing the signature, so a forged frame stamped far ahead would
    lock the real sender out)."""
    codec = Codec(1, signing_key=KEY)
    now = signing_timestamp(time.time())
    assert codec.parse_datagram(arm(sender(OTHER, ts=now + 10**8))) == []
    assert types(codec.parse_datagram(arm(sender(KEY, ts=now)))) == ["COMMAND_LONG"]
    assert codec.stats.dropped == {"bad_signature": 1}


def test_links_of_one_vehicle_share_streams():
    """PX4 keeps one stream table for all its links: a frame heard on one link is a replay on another."""
    signing = MockSigning(SigningKey(KEY))
    api, gcs = Codec(1, signing=signing), Codec(1, signing=signing)
    other_vehicle = Codec(2, signing=signing)
    frame = arm(sender(KEY))
    assert types(api.parse_datagram(frame)) == ["COMMAND_LONG"]
    assert gcs.parse_datagram(frame) == [] and gcs.stats.dropped == {"replay": 1}
    assert types(other_vehicle.parse_datagram(frame)) == ["COMMAND_LONG"]  # another vehicle, another table
    assert (api.mav.signing.link_id, gcs.mav.signing.link_id, other_vehicle.mav.signing.link_id) == (0, 1, 0)


def test_mock_frames_verify_with_pymavlink_alone():
    codec = Codec(1, signing_key=KEY)
    frames = [codec.encode(M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)) for _ in range(3)]
    rx = M.MAVLink(None)
    rx.signing.secret_key = KEY
    got = [rx.decode(bytearray(f)) for f in frames]
    assert [m.get_signed() for m in got] == [True] * 3 and rx.signing.goodsig_count == 3
    wrong = M.MAVLink(None)
    wrong.signing.secret_key = OTHER
    with pytest.raises(M.MAVError):
        wrong.decode(bytearray(frames[0]))


def test_outgoing_timestamps_follow_the_wall_clock():
    """Spec: a system that knows the time stamps with it, at least 1 more than its last frame."""
    t = [SIGNING_EPOCH_UNIX_S + 1000.0]
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    SigningGuard.install(mav, SigningKey(KEY), clock=lambda: t[0])

    def stamp() -> int:
        buf = M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav)
        return int.from_bytes(buf[-12:-6], "little")

    first, second = stamp(), stamp()
    assert first == 1000 * 100_000 and second == first + 1  # same instant: +1 per frame
    t[0] += 90.0
    assert stamp() == 1090 * 100_000  # never left behind real time


# ---------------------------------------------------------------- the swarm bus

def _state() -> OwnState:
    return OwnState(1.8e9, np.array([1.0, 2.0, -3.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]),
                    np.full(3, 0.04), np.full(3, 0.01))


def test_swarm_bus_accepts_signed_odometry_and_counts_each_refusal():
    port = consecutive_free_ports(4)
    key = SigningKey(KEY)
    bus = SwarmBus(parse_swarm(f"fanout:127.0.0.1:{port}"), 2, (1, 2), signing_key=key)
    try:
        peer = sender(KEY, sysid=1, compid=191)
        good = SwarmBus.encode_odometry(peer, _state())
        out = Received()
        bus.datagram(good, out)
        assert [r.sysid for r in out.reports] == [1]
        bus.datagram(good, out)                                                   # replayed
        bus.datagram(SwarmBus.encode_odometry(sender(None, sysid=1, compid=191), _state()), out)   # unsigned
        bus.datagram(SwarmBus.encode_odometry(sender(OTHER, sysid=1, compid=191), _state()), out)  # wrong key
        assert len(out.reports) == 1
        c = bus.counters
        assert (c.replay, c.unsigned, c.bad_signature, c.neighbour_reports, c.bad_frames) == (1, 1, 1, 1, 0)
        # what the bus sends is signed with the key (pymavlink alone checks it)
        rx = M.MAVLink(None)
        rx.signing.secret_key = KEY
        assert rx.decode(bytearray(SwarmBus.encode_odometry(bus._mav, _state()))).get_signed()
    finally:
        bus.close()


def test_unsigned_bus_still_takes_unsigned_odometry():
    port = consecutive_free_ports(4)
    bus = SwarmBus(parse_swarm(f"fanout:127.0.0.1:{port}"), 2, (1, 2))
    try:
        out = Received()
        bus.datagram(SwarmBus.encode_odometry(sender(None, sysid=1, compid=191), _state()), out)
        assert [r.sysid for r in out.reports] == [1]
    finally:
        bus.close()


# ---------------------------------------------------------------- our clients, the mock's peer

def test_clients_accept_nothing_unsigned_and_say_why():
    """companion and mission (sign_mavfile) refuse even HEARTBEAT unsigned: the companion takes
    its vehicle's mode and armed state from HEARTBEATs. pymavlink's own mavfile is used."""
    import socket as _socket

    from pymavlink import mavutil

    from companion.link.signing import sign_mavfile
    port = consecutive_free_ports(1)
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    tx = _socket.socket(_socket.AF_INET, _socket.SOCK_DGRAM)
    try:
        guard = sign_mavfile(conn, SigningKey(KEY))
        assert conn.WIRE_PROTOCOL_VERSION == "2.0" and conn.mav.signing.sign_outgoing
        for frame in (M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(sender(None, sysid=1, compid=1)),
                      M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(sender(KEY, sysid=1, compid=1))):
            tx.sendto(frame, ("127.0.0.1", port))
        got = [conn.recv_match(blocking=True, timeout=2.0) for _ in range(2)]
        assert [m.get_type() for m in got] == ["BAD_DATA", "HEARTBEAT"] and got[1].get_signed()
        assert guard.rejected == {"unsigned": 1, "bad_signature": 0, "replay": 0}
        assert "1 unsigned" in guard.hint() and "same key" in guard.hint()
    finally:
        tx.close()
        conn.close()


def test_an_unsigned_heartbeat_does_not_redirect_the_mock():
    """The mock answers the last peer that sent a valid frame; on a signed link an allowlisted
    unsigned HEARTBEAT passes (PX4) but must not move where the vehicle's streams go."""
    import socket as _socket

    from sitl_mock.io.link import UdpLink
    gcs, stranger = (_socket.socket(_socket.AF_INET, _socket.SOCK_DGRAM) for _ in range(2))
    for s in (gcs, stranger):
        s.bind(("127.0.0.1", 0))
    link = UdpLink(Codec(1, signing_key=KEY), target_port=1, local_port=0)
    try:
        def deliver(sock, frame: bytes) -> list:  # type: ignore[no-untyped-def]
            sock.sendto(frame, ("127.0.0.1", link.local_port))
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                got = link.receive()
                if got:
                    return got
                time.sleep(0.01)
            return []

        assert types(deliver(gcs, arm(sender(KEY)))) == ["COMMAND_LONG"]
        assert link.peer == gcs.getsockname()
        hb = M.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(sender(None, sysid=9))
        assert types(deliver(stranger, hb)) == ["HEARTBEAT"]
        assert link.peer == gcs.getsockname()
    finally:
        link.close()
        gcs.close()
        stranger.close()

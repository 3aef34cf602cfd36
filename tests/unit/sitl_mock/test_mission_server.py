"""Mission protocol of the mock vehicle with a fake clock and injected failures.

Every exchange goes through real pymavlink frames (packed by the GCS, decoded by the
vehicle and back), so field types and addressing are what a real client sees.
References: MAVLink mission protocol (mavlink.io/en/services/mission.html), PX4's
mavlink_mission.cpp (250 ms retry, 5 s timeout, error ACKs, duplicate-item re-ACK),
PX4_NOTES "Mission protocol" and "What MAVSDK needs" (one current item). The fake
clock makes the timing assertions exact (no wall time).
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl_mock.px4.mission_server import (
    MissionItem,
    MissionResult,
    MissionServer,
    MissionServerConfig,
    MissionState,
    MissionType,
)

SYSID = 1
FRAME_REL_INT, FRAME_LOCAL_NED, FRAME_MISSION = 6, 1, 2
NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND, DO_CHANGE_SPEED = 16, 22, 21, 178


class Gcs:
    """A scripted GCS peer: packs its messages, decodes the vehicle's replies."""

    def __init__(self, server: MissionServer, sysid: int = 245, compid: int = 190,
                 link="gcs") -> None:
        self.server = server
        self.tx = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.link = link
        self.sysid, self.compid = sysid, compid

    def _decode(self, msgs):
        vtx = mavlink2.MAVLink(None, srcSystem=SYSID, srcComponent=1)
        out = []
        for m in msgs:
            out.append(mavlink2.MAVLink(None, srcSystem=self.sysid).parse_char(m.pack(vtx)))
        return out

    def send(self, msg, now_s: float):
        rx = mavlink2.MAVLink(None, srcSystem=SYSID, srcComponent=1)
        return self._decode(self.server.handle(rx.parse_char(msg.pack(self.tx)), now_s, self.link))

    def poll(self, now_s: float):
        return self._decode(self.server.poll(now_s, self.link))

    # protocol helpers
    def count(self, n, now_s, mission_type=0, target_comp=1):
        return self.send(mavlink2.MAVLink_mission_count_message(SYSID, target_comp, n, mission_type), now_s)

    def item(self, it: MissionItem, now_s, target_comp=1):
        return self.send(mavlink2.MAVLink_mission_item_int_message(
            SYSID, target_comp, it.seq, it.frame, it.command, it.current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, it.mission_type), now_s)

    def request_list(self, now_s, mission_type=0):
        return self.send(mavlink2.MAVLink_mission_request_list_message(SYSID, 1, mission_type), now_s)

    def request(self, seq, now_s, mission_type=0):
        return self.send(mavlink2.MAVLink_mission_request_int_message(SYSID, 1, seq, mission_type), now_s)

    def ack(self, result, now_s, mission_type=0):
        return self.send(mavlink2.MAVLink_mission_ack_message(SYSID, 1, int(result), mission_type), now_s)

    def upload(self, items, now_s=0.0):
        """Answer every request in order; returns the final replies."""
        out = self.count(len(items), now_s)
        for _ in range(len(items) + 1):
            reqs = [m for m in out if m.get_type() == "MISSION_REQUEST_INT"]
            if not reqs:
                return out
            out = self.item(items[reqs[0].seq], now_s)
        return out

    def download(self, now_s=0.0, mission_type=0):
        [count] = self.request_list(now_s, mission_type)
        got = []
        for seq in range(count.count):
            [it] = self.request(seq, now_s, mission_type)
            got.append(it)
        if count.count:
            assert self.ack(MissionResult.ACCEPTED, now_s, mission_type) == []
        return got


def wp(seq, lat_e7=473977420, lon_e7=85455940, alt_m=10.0, current=0, cmd=NAV_WAYPOINT,
       frame=FRAME_REL_INT, mission_type=0, param1=0.0):
    return MissionItem(seq, frame, cmd, current, 1, param1, 0.0, 0.0, float("nan"),
                       lat_e7 + 1000 * seq, lon_e7 - 700 * seq, alt_m + seq, mission_type)


def mission(n):
    items = [wp(0, cmd=NAV_TAKEOFF, current=1)] + [wp(i) for i in range(1, n - 1)]
    return items + [wp(n - 1, cmd=NAV_LAND)]


def same_item(msg, it: MissionItem) -> bool:
    fields = ("seq", "frame", "command", "autocontinue", "x", "y", "mission_type")
    floats = ("param1", "param2", "param3", "param4", "z")
    return all(getattr(msg, f) == getattr(it, f) for f in fields) and all(
        (math.isnan(getattr(msg, f)) and math.isnan(getattr(it, f))) or getattr(msg, f) == getattr(it, f)
        for f in floats)


def norm(items):
    """Items as comparable tuples (NaN params, e.g. yaw 'unchanged', compare equal)."""
    return [tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                  for v in (it.seq, it.frame, it.command, it.current, it.autocontinue, it.param1,
                            it.param2, it.param3, it.param4, it.x, it.y, it.z, it.mission_type))
            for it in items]


def kinds(msgs):
    return [m.get_type() for m in msgs]


# ----- happy paths -----
def test_upload_acks_only_after_last_item_then_downloads_identical():
    server = MissionServer()
    gcs = Gcs(server)
    items = mission(5)
    out = gcs.count(5, 0.0)
    for it in items:
        assert kinds(out) == ["MISSION_REQUEST_INT"] and out[0].seq == it.seq
        assert (out[0].target_system, out[0].target_component) == (245, 190)
        out = gcs.item(it, 0.0)
    assert kinds(out) == ["MISSION_ACK"] and out[0].type == MissionResult.ACCEPTED
    assert norm(server.items()) == norm(items)
    got = gcs.download(1.0)
    assert len(got) == 5 and all(same_item(m, it) for m, it in zip(got, items))
    assert [m.current for m in got] == [1, 0, 0, 0, 0]  # exactly one current item (MAVSDK)
    assert [(o.direction, o.result) for o in server.outcomes] == [
        ("upload", "accepted"), ("download", "accepted")]


def test_current_item_follows_the_uploaded_current_flag_and_set_current():
    server = MissionServer()
    gcs = Gcs(server)
    items = [wp(0), wp(1), wp(2, current=1)]
    gcs.upload(items)
    assert server.current_seq == 2
    assert [m.current for m in gcs.download()] == [0, 0, 1]
    [mc] = server.set_current(1)
    assert (mc.seq, mc.total) == (1, 3)
    assert [m.current for m in gcs.download()] == [0, 1, 0]
    with pytest.raises(IndexError):
        server.set_current(3)


def test_item_reached_moves_current_and_mission_current_fields():
    server = MissionServer()
    Gcs(server).upload(mission(3))
    out = server.item_reached(0)
    assert kinds(out) == ["MISSION_ITEM_REACHED", "MISSION_CURRENT"]
    assert out[0].seq == 0 and out[1].seq == 1
    assert kinds(server.item_reached(2)) == ["MISSION_ITEM_REACHED"]  # last item: no next
    mc = server.mission_current_message(MissionState.ACTIVE, in_mission_mode=True)
    assert (mc.seq, mc.total, mc.mission_state, mc.mission_mode) == (1, 3, 3, 1)
    assert server.mission_current_message().mission_mode == 2  # MAVLink: 2 = suspended
    empty = MissionServer().mission_current_message()
    assert (empty.total, empty.mission_state) == (65535, MissionState.NO_MISSION)  # PX4: UINT16_MAX


def test_do_set_mission_current_command():
    server = MissionServer()
    Gcs(server).upload(mission(3))
    tx = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
    rx = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def cmd(p1):
        return rx.parse_char(mavlink2.MAVLink_command_long_message(
            1, 1, 224, 0, p1, 0, float("nan"), float("nan"), float("nan"), float("nan"),
            float("nan")).pack(tx))
    ack, mc = server.handle_set_current_command(cmd(2))
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (224, 0, 245, 190)
    assert mc.seq == 2 and server.current_seq == 2
    [ack] = server.handle_set_current_command(cmd(7))
    assert ack.result == 4 and server.current_seq == 2  # MAV_RESULT_FAILED when out of range
    ack, mc = server.handle_set_current_command(cmd(-1))
    assert ack.result == 0 and mc.seq == 2


def test_count_zero_and_clear_all_clear():
    server = MissionServer()
    gcs = Gcs(server)
    gcs.upload(mission(3))
    [ack] = gcs.count(0, 1.0)
    assert ack.type == MissionResult.ACCEPTED and server.items() == ()
    gcs.upload(mission(3), 2.0)
    [ack] = gcs.send(mavlink2.MAVLink_mission_clear_all_message(SYSID, 1, 0), 3.0)
    assert (ack.type, ack.mission_type) == (MissionResult.ACCEPTED, 0) and server.items() == ()
    [count] = gcs.request_list(4.0)
    assert count.count == 0


def test_subscribers_hear_accepted_changes_only():
    server = MissionServer()
    heard = []
    server.subscribe(heard.append)
    gcs = Gcs(server)
    gcs.upload(mission(3))
    bad = [wp(0), wp(1, frame=FRAME_LOCAL_NED)]
    gcs.upload(bad, 1.0)
    gcs.count(0, 2.0)
    assert heard == [0, 0]


# ----- injected failures: upload -----
def test_no_item_retries_every_250ms_then_times_out_at_5s_keeping_old_mission():
    server = MissionServer()
    gcs = Gcs(server)
    old = mission(3)
    gcs.upload(old)
    assert kinds(gcs.count(4, 10.0)) == ["MISSION_REQUEST_INT"]
    retries = []
    for k in range(1, 30):  # fake clock, 0.25 s steps up to 17.25 s
        t = 10.0 + 0.25 * k
        for m in gcs.poll(t):
            retries.append((t, m.get_type(), getattr(m, "seq", None)))
    requests = [r for r in retries if r[1] == "MISSION_REQUEST_INT"]
    # PX4: re-request every 250 ms while time since the last input <= 5 s, then give up.
    assert [r[0] for r in requests] == [10.0 + 0.25 * k for k in range(1, 21)]
    assert {r[2] for r in requests} == {0}
    assert [r[:2] for r in retries if r[1] == "STATUSTEXT"] == [(15.25, "STATUSTEXT")]
    assert norm(server.items()) == norm(old)
    assert server.outcomes[-1].result == "timeout"
    out = gcs.item(wp(0), 18.0)  # too late: no transfer any more
    assert kinds(out) == ["MISSION_ACK", "STATUSTEXT"] and out[0].type == MissionResult.ERROR


def test_wrong_sequence_item_ignored_and_expected_one_re_requested():
    server = MissionServer()
    gcs = Gcs(server)
    items = mission(3)
    gcs.count(3, 0.0)
    assert gcs.item(items[1], 0.05) == []  # out of order: ignored (PX4)
    [req] = gcs.poll(0.25)
    assert req.seq == 0
    assert gcs.item(items[0], 0.3)[0].seq == 1
    gcs.item(items[1], 0.35)
    [ack] = gcs.item(items[2], 0.4)
    assert ack.type == MissionResult.ACCEPTED and norm(server.items()) == norm(items)


def test_duplicate_items_are_not_stored_twice():
    server = MissionServer()
    gcs = Gcs(server)
    items = mission(3)
    gcs.count(3, 0.0)
    gcs.item(items[0], 0.0)
    assert gcs.item(items[0], 0.01) == []  # duplicate of seq 0 while 1 is expected
    gcs.item(items[1], 0.02)
    [ack] = gcs.item(items[2], 0.03)
    assert ack.type == MissionResult.ACCEPTED and norm(server.items()) == norm(items)


def test_lost_final_ack_is_answered_again_on_repeated_last_item():
    server = MissionServer()
    gcs = Gcs(server)
    items = mission(3)
    gcs.upload(items)
    [ack] = gcs.item(items[2], 0.5)
    assert ack.type == MissionResult.ACCEPTED and norm(server.items()) == norm(items)


def test_seq_beyond_count_is_invalid_sequence():
    server = MissionServer()
    gcs = Gcs(server)
    old = mission(3)
    gcs.upload(old)
    gcs.count(2, 1.0)
    out = gcs.item(wp(5), 1.1)
    assert out[0].type == MissionResult.INVALID_SEQUENCE and norm(server.items()) == norm(old)


@pytest.mark.parametrize("bad,result", [
    (wp(1, frame=FRAME_LOCAL_NED), MissionResult.UNSUPPORTED_FRAME),
    (wp(1, cmd=12345), MissionResult.UNSUPPORTED),
    (wp(1, cmd=DO_CHANGE_SPEED), MissionResult.UNSUPPORTED),  # DO_ item in a global frame
    (wp(1, cmd=201, param1=7.0), MissionResult.INVALID_PARAM1),  # DO_SET_ROI, bad ROI mode
    (wp(1, cmd=201, param1=1.0), MissionResult.INVALID_PARAM1),  # WPNEXT needs MAV_FRAME_MISSION
    (wp(1, cmd=18), MissionResult.UNSUPPORTED),  # NAV_LOITER_TURNS: PX4 has no such item
    (wp(1, cmd=5100), MissionResult.ERROR),  # rally point in a mission
])
def test_error_ack_mid_upload_keeps_old_mission(bad, result):
    server = MissionServer()
    gcs = Gcs(server)
    old = mission(3)
    gcs.upload(old)
    new = [wp(0, alt_m=50.0), bad, wp(2)]
    out = gcs.upload(new, 1.0)
    assert out[0].get_type() == "MISSION_ACK" and out[0].type == result
    assert norm(server.items()) == norm(old)
    assert all(same_item(m, it) for m, it in zip(gcs.download(2.0), old))
    assert gcs.poll(10.0) == []  # the failed transfer is gone: no retries


def test_mission_frame_items_are_accepted():
    server = MissionServer()
    speed = MissionItem(1, FRAME_MISSION, DO_CHANGE_SPEED, 0, 1, 1.0, 3.0, -1.0, 0.0, 0, 0, 0.0)
    items = [wp(0, current=1), speed, wp(2)]
    [ack] = Gcs(server).upload(items)
    assert ack.type == MissionResult.ACCEPTED and server.items()[1] == speed


def test_no_space():
    server = MissionServer(config=MissionServerConfig())
    [ack] = Gcs(server).count(2001, 0.0)
    assert ack.type == MissionResult.NO_SPACE


def test_gcs_cancel_mid_upload_keeps_old_mission():
    server = MissionServer()
    gcs = Gcs(server)
    old = mission(3)
    gcs.upload(old)
    gcs.count(3, 1.0)
    gcs.item(wp(0), 1.1)
    assert gcs.ack(MissionResult.OPERATION_CANCELLED, 1.2) == []
    assert norm(server.items()) == norm(old) and gcs.poll(1.5) == []
    assert server.outcomes[-1].result == "cancelled"


def test_repeated_count_before_first_item_re_requests():
    server = MissionServer()
    gcs = Gcs(server)
    gcs.count(3, 0.0)
    [req] = gcs.count(3, 0.1)
    assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == 0


def test_gcs_unsupported_ack_switches_to_legacy_request():
    server = MissionServer()
    gcs = Gcs(server)
    gcs.count(1, 0.0)
    [req] = gcs.ack(MissionResult.UNSUPPORTED, 0.1)
    assert req.get_type() == "MISSION_REQUEST" and req.seq == 0


def test_legacy_mission_item_upload_converts_degrees():
    server = MissionServer()
    gcs = Gcs(server)
    gcs.count(1, 0.0)
    [ack] = gcs.send(mavlink2.MAVLink_mission_item_message(
        SYSID, 1, 0, 3, NAV_WAYPOINT, 1, 1, 0, 0, 0, 0, 47.397742, 8.545594, 10.0, 0), 0.1)
    assert ack.type == MissionResult.ACCEPTED
    [it] = server.items()
    # float32 degrees carry ~1e-6 deg at 47 deg; degE7 rounding of that float
    assert abs(it.x - 473977420) <= 20 and abs(it.y - 85455940) <= 20


# ----- injected failures: download -----
def test_missing_final_ack_on_download_times_out_and_next_download_works():
    server = MissionServer()
    gcs = Gcs(server)
    items = mission(3)
    gcs.upload(items)
    gcs.request_list(1.0)
    for seq in range(3):
        gcs.request(seq, 1.1)
    assert gcs.poll(6.0) == [] and server.outcomes[-1].direction == "upload"
    gcs.poll(6.2)
    assert (server.outcomes[-1].direction, server.outcomes[-1].result) == ("download", "timeout")
    assert len(gcs.download(7.0)) == 3


def test_download_repeated_request_answered_unexpected_seq_aborts():
    server = MissionServer()
    gcs = Gcs(server)
    gcs.upload(mission(4))
    gcs.request_list(1.0)
    [a] = gcs.request(0, 1.0)
    [b] = gcs.request(0, 1.1)  # our item was lost: asked again
    assert a.seq == b.seq == 0
    out = gcs.request(3, 1.2)
    assert kinds(out) == ["MISSION_ACK", "STATUSTEXT"] and out[0].type == MissionResult.ERROR
    assert gcs.request(1, 1.3) == []  # no transfer any more: ignored as PX4 does


def test_legacy_request_gets_legacy_item_or_int_by_config():
    for flag, kind in ((False, "MISSION_ITEM"), (True, "MISSION_ITEM_INT")):
        server = MissionServer(config=MissionServerConfig(legacy_request_reply_int=flag))
        gcs = Gcs(server)
        gcs.upload(mission(2))
        gcs.request_list(1.0)
        [it] = gcs.send(mavlink2.MAVLink_mission_request_message(SYSID, 1, 0, 0), 1.1)
        assert it.get_type() == kind
        if kind == "MISSION_ITEM":
            assert it.x == pytest.approx(47.397742, abs=1e-5)  # float32 degrees


# ----- peers and addressing -----
def test_busy_second_uploader_refused_first_unaffected_downloads_see_old():
    server = MissionServer()
    a, b = Gcs(server, 245, 190), Gcs(server, 255, 190)
    old, new = mission(3), mission(4)
    a.upload(old)
    a.count(4, 1.0)
    a.item(new[0], 1.0)
    out = b.count(2, 1.1)
    assert out[0].get_type() == "MISSION_ACK" and out[0].type == MissionResult.ERROR
    assert (out[0].target_system, out[0].target_component) == (255, 190)
    assert all(same_item(m, it) for m, it in zip(b.download(1.2), old))  # b reads the old one
    assert kinds(b.send(mavlink2.MAVLink_mission_clear_all_message(SYSID, 1, 0), 1.3)) == ["STATUSTEXT"]
    out = a.item(new[1], 1.4)
    assert out[0].seq == 2
    a.item(new[2], 1.5)
    [ack] = a.item(new[3], 1.6)
    assert ack.type == MissionResult.ACCEPTED and norm(server.items()) == norm(new)


def test_interleaved_downloads_of_two_peers_on_two_links():
    server = MissionServer()
    items = mission(4)
    Gcs(server).upload(items)
    a, b = Gcs(server, 245, 190, link="api"), Gcs(server, 255, 190, link="gcs")
    a.request_list(1.0)
    b.request_list(1.0)
    got_a, got_b = [], []
    for seq in range(4):
        got_a += a.request(seq, 1.1)
        got_b += b.request(seq, 1.1)
    assert all(same_item(m, it) for m, it in zip(got_a, items)) and len(got_a) == 4
    assert all(same_item(m, it) for m, it in zip(got_b, items)) and len(got_b) == 4


def test_retries_go_out_on_the_link_of_the_transfer():
    server = MissionServer()
    a = Gcs(server, 245, 190, link="api")
    a.count(2, 0.0)
    assert Gcs(server, 245, 190, link="gcs").poll(0.3) == []
    assert kinds(a.poll(0.3)) == ["MISSION_REQUEST_INT"]


@pytest.mark.parametrize("target_comp,answered", [(1, True), (190, True), (0, True), (191, False)])
def test_accepted_target_components(target_comp, answered):
    server = MissionServer()
    out = Gcs(server).count(1, 0.0, target_comp=target_comp)
    assert bool(out) is answered


def test_other_system_ignored():
    server = MissionServer(sysid=1)
    gcs = Gcs(server)
    assert gcs.send(mavlink2.MAVLink_mission_count_message(2, 1, 1, 0), 0.0) == []


# ----- fence and rally -----
def test_fence_and_rally_store_and_download_with_type():
    server = MissionServer()
    gcs = Gcs(server)
    fence = [MissionItem(i, 5, 5001, 0, 1, 4.0, 0, 0, 0, 473977420 + 100 * i, 85455940, 0.0, 1)
             for i in range(4)]
    out = gcs.count(4, 0.0, mission_type=1)
    for it in fence:
        out = gcs.item(it, 0.0)
    assert out[0].type == MissionResult.ACCEPTED and out[0].mission_type == 1
    rally = [MissionItem(0, 6, 5100, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 20.0, 2)]
    gcs.count(1, 0.0, mission_type=2)
    [ack] = gcs.item(rally[0], 0.0)
    assert ack.type == MissionResult.ACCEPTED
    assert norm(server.items(MissionType.FENCE)) == norm(fence)
    got = gcs.download(1.0, mission_type=1)
    assert all(same_item(m, it) for m, it in zip(got, fence)) and {m.current for m in got} == {0}
    assert server.items() == ()  # the mission itself is untouched
    [ack] = gcs.send(mavlink2.MAVLink_mission_clear_all_message(SYSID, 1, 255), 2.0)
    assert ack.type == MissionResult.ACCEPTED
    assert server.items(MissionType.FENCE) == () and server.items(MissionType.RALLY) == ()


def test_fence_polygon_needs_three_vertices():
    server = MissionServer()
    gcs = Gcs(server)
    gcs.count(2, 0.0, mission_type=1)
    out = gcs.item(MissionItem(0, 5, 5001, 0, 1, 2.0, 0, 0, 0, 1, 1, 0.0, 1), 0.0)
    assert out[0].type == MissionResult.ERROR


# ----- frames and PX4-like storage -----
def test_global_frame_follows_the_message_kind_as_px4():
    # PX4's format_mavlink_mission_item picks GLOBAL_RELATIVE_ALT_INT for an INT reply,
    # GLOBAL_RELATIVE_ALT for a legacy one, whatever the upload used.
    server = MissionServer()
    gcs = Gcs(server)
    float_frame = wp(0, frame=3, current=1)
    gcs.upload([float_frame])
    [it] = gcs.download()
    assert it.frame == FRAME_REL_INT and it.x == float_frame.x


@pytest.mark.parametrize("yaw_deg", [-90.0, -45.5, 0.0, 90.0, 359.9, 725.0])
def test_stored_like_px4_wraps_yaw_and_drops_params(yaw_deg):
    from sitl_mock.px4.mission_server import stored_like_px4
    item = MissionItem(0, 3, NAV_WAYPOINT, 1, 1, 2.0, 0.5, 7.0, yaw_deg, 1, 2, 10.0)
    got = stored_like_px4(item)
    # reference: the same wrap in float64; float32 radians<->degrees costs < 1e-4 deg at 360
    assert got.param4 == pytest.approx(yaw_deg % 360.0, abs=1e-4)
    assert 0.0 <= got.param4 < 360.0
    assert (got.frame, got.param1, got.param2, got.param3) == (FRAME_REL_INT, 2.0, 0.5, 0.0)
    takeoff = stored_like_px4(MissionItem(0, 6, NAV_TAKEOFF, 1, 1, 15.0, 0, 0, float("nan"), 1, 2, 5.0))
    assert takeoff.param1 == 0.0 and math.isnan(takeoff.param4)  # pitch not kept, NaN yaw stays NaN
    speed = MissionItem(1, FRAME_MISSION, DO_CHANGE_SPEED, 0, 1, 1.0, 3.0, -1.0, 0.0, 0, 0, 0.0)
    assert stored_like_px4(speed) == speed


def test_server_storing_like_px4_downloads_what_px4_would():
    server = MissionServer(config=MissionServerConfig(store_like_px4=True))
    gcs = Gcs(server)
    up = [MissionItem(0, 6, NAV_TAKEOFF, 1, 1, 15.0, 0, 0, -90.0, 1, 2, 5.0),
          MissionItem(1, 6, NAV_WAYPOINT, 0, 1, 2.0, 0.5, 7.0, -45.5, 3, 4, 6.0)]
    [ack] = gcs.upload(up)
    assert ack.type == MissionResult.ACCEPTED
    back = gcs.download()
    assert [m.param1 for m in back] == [0.0, 2.0] and back[1].param3 == 0.0
    assert [m.param4 for m in back] == [pytest.approx(270.0, abs=1e-4), pytest.approx(314.5, abs=1e-4)]

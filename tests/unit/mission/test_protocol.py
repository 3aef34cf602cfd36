"""The GCS-side mission protocol state machines with a fake clock and scripted vehicles.

References: the MAVLink mission-protocol description and PX4_NOTES.md "Mission protocol"
(message order, ACK semantics, COUNT 0 clears, timeouts/retries), and, as an
independent vehicle side, the mock team's PX4-like ``sitl_mock.px4.mission_server`` driven
in-process over the real pymavlink codec (bytes packed and parsed with CRC). Times are
exact: the fake clock advances in fixed steps, so a timeout after N retries happens at
a computable instant (tolerance: one clock step).
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from mission import wire  # noqa: E402
from mission.messages import (  # noqa: E402
    MissionAck, MissionClearAll, MissionCount, MissionItemInt, MissionRequestInt, MissionRequestList,
    MissionResult, items_wire_equal,
)
from mission.protocol import (  # noqa: E402
    PX4_TIMING, Clear, Download, Finished, Outcome, Output, Progress, ProtocolConfig, Upload,
)
from sitl_mock.px4.mission_server import MissionServer  # noqa: E402

DT_S = 0.01   # fake clock step; every timing assertion is exact to one step
FAST = ProtocolConfig(retry_timeout_s=0.25, max_retries=3)


def make_items(n: int, lat0: int = 473977420) -> list[MissionItemInt]:
    return [MissionItemInt(seq=i, frame=5, command=16, current=int(i == 0), autocontinue=1, param1=float(i),
                           param2=0.0, param3=0.0, param4=90.0, x=lat0 + 100 * i, y=85455940, z=500.0 + i)
            for i in range(n)]


class Script:
    """A scripted vehicle: ``on(msg, t) -> replies``; no own retries."""

    def __init__(self, handler):
        self.handler = handler
        self.received: list = []

    def handle(self, msg, t):
        self.received.append((t, msg))
        return self.handler(msg, t)

    def poll(self, t):
        return []


class ServerVehicle:
    """The mock's MissionServer behind the real pymavlink codec (pack -> bytes -> parse)."""

    def __init__(self, server: MissionServer | None = None):
        self.server = server or MissionServer(sysid=1, compid=1)
        self.gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = mavlink2.MAVLink(None)
        self.received: list = []

    def handle(self, msg, t):
        self.received.append((t, msg))
        packed = wire.encode(msg, self.gcs, 1, 1).pack(self.gcs)
        return self._replies(self.server.handle(self.parser.decode(bytearray(packed)), t))

    def poll(self, t):
        return self._replies(self.server.poll(t))

    @staticmethod
    def _replies(msgs):
        return [d for d in (wire.decode(m) for m in msgs) if d is not None]


class LossyLink:
    """A seeded link that loses a fraction ``loss`` of the messages each way and holds back a
    fraction ``hold`` of the rest, releasing each 1 clock step to ``max_hold_s`` later, after
    messages sent behind it (real reordering, also across retries: the hold can exceed the
    retry timeout). ``inversions`` counts messages delivered after a later-sent one."""

    def __init__(self, rng: np.random.Generator, loss: float, hold: float = 0.0, max_hold_s: float = 0.5):
        self.rng, self.loss, self.hold, self.max_hold_s = rng, loss, hold, max_hold_s
        self.held: list[tuple[float, int, str, object]] = []       # (release t, send index, direction, msg)
        self.lost = self.inversions = 0
        self._index = 0
        self._last_delivered = {"up": -1, "down": -1}

    def passes(self, direction, m, t) -> bool:
        """True: deliver now; False: lost, or held for :meth:`release`."""
        self._index += 1
        if self.rng.random() < self.loss:
            self.lost += 1
            return False
        if self.rng.random() < self.hold:
            delay_s = DT_S * int(self.rng.integers(1, round(self.max_hold_s / DT_S) + 1))
            self.held.append((round(t + delay_s, 9), self._index, direction, m))
            return False
        self._delivered(direction, self._index)
        return True

    def release(self, t) -> list[tuple[str, object]]:
        due = sorted((h for h in self.held if h[0] <= t), key=lambda h: h[:2])
        self.held = [h for h in self.held if h[0] > t]
        for _, index, direction, _ in due:
            self._delivered(direction, index)
        return [(direction, m) for _, _, direction, m in due]

    def _delivered(self, direction, index) -> None:
        if index < self._last_delivered[direction]:
            self.inversions += 1
        self._last_delivered[direction] = max(self._last_delivered[direction], index)


class _DropOnly:
    def __init__(self, drop):
        self.drop = drop

    def passes(self, direction, m, t) -> bool:
        return not self.drop(direction, m)

    def release(self, t):
        return []


def drive(transfer, vehicle, *, drop=None, link=None, max_t_s=120.0, settle_s=0.0):
    """Run ``transfer`` against ``vehicle`` on a fake clock. ``drop(direction, msg) -> bool``
    loses messages; ``link`` (a :class:`LossyLink`) also delays and reorders them. After the
    transfer finished the link and the vehicle run ``settle_s`` more (late messages arrive,
    the vehicle times out its side).

    Returns (result, events, sent) with sent = [(t, msg)] of everything the GCS sent.
    """
    t = 0.0
    events, sent = [], []
    if link is None and drop is not None:
        link = _DropOnly(drop)

    def exchange(to_vehicle, to_gcs):
        """Deliver instantly, within one clock step, until nothing is in flight."""
        for _ in range(10_000):
            if not to_vehicle and not to_gcs:
                return
            for m in to_vehicle:
                sent.append((t, m))
                if link is None or link.passes("up", m, t):
                    to_gcs += vehicle.handle(m, t)
            to_vehicle = []
            for m in to_gcs:
                if link is None or link.passes("down", m, t):
                    out = transfer.receive(m, t)
                    to_vehicle += out.send
                    events.extend(out.events)
            to_gcs = []
        raise AssertionError("message storm: no quiescence within one step")

    def step():
        to_vehicle, to_gcs = [], []
        for direction, m in (link.release(t) if link is not None else []):
            if direction == "up":
                to_gcs += vehicle.handle(m, t)
            else:
                out = transfer.receive(m, t)
                to_vehicle += out.send
                events.extend(out.events)
        exchange(to_vehicle, to_gcs + vehicle.poll(t))
        out = transfer.poll(t)
        events.extend(out.events)
        exchange(list(out.send), [])

    exchange(list(transfer.start(t).send), [])
    for _ in range(int(max_t_s / DT_S)):
        if transfer.done:
            break
        t = round(t + DT_S, 9)
        step()
    assert transfer.done, "transfer did not finish within the fake-clock bound"
    for _ in range(int(settle_s / DT_S)):
        t = round(t + DT_S, 9)
        step()
    return transfer.result, events, sent


# ----------------------------------------------------------------------------- upload

def test_upload_against_px4_like_server_stores_items_exactly():
    items = make_items(12)
    veh = ServerVehicle()
    res, events, sent = drive(Upload(items, FAST), veh)
    assert res.outcome is Outcome.SUCCESS and res.ok
    stored = [MissionItemInt(**{f: getattr(i, f) for f in MissionItemInt.__dataclass_fields__})
              for i in veh.server.items()]
    assert items_wire_equal(items, stored)
    assert [e.done for e in events if isinstance(e, Progress)] == list(range(1, 13))
    assert isinstance(events[-1], Finished) and events[-1].result is res
    assert isinstance(sent[0][1], MissionCount) and sent[0][1].count == 12


def test_upload_no_response_times_out_after_n_retries():
    veh = Script(lambda m, t: [])
    res, _, sent = drive(Upload(make_items(3), FAST), veh)
    assert res.outcome is Outcome.TIMEOUT
    assert "MISSION_REQUEST_INT after MISSION_COUNT" in res.detail and "3 retries" in res.detail
    counts = [(t, m) for t, m in sent if isinstance(m, MissionCount)]
    assert len(counts) == 1 + FAST.max_retries                  # the first send plus N resends
    assert [t for t, _ in counts] == pytest.approx([0.0, 0.25, 0.5, 0.75], abs=DT_S)
    assert isinstance(sent[-1][1], MissionAck) and sent[-1][1].type == MissionResult.OPERATION_CANCELLED


def test_upload_wrong_sequence_is_invalid_sequence_and_cancels():
    def vehicle(m, t):
        if isinstance(m, MissionCount):
            return [MissionRequestInt(0)]
        if isinstance(m, MissionItemInt) and m.seq == 0:
            return [MissionRequestInt(2)]          # skips item 1
        return []
    res, _, sent = drive(Upload(make_items(4), FAST), Script(vehicle))
    assert res.outcome is Outcome.INVALID_SEQUENCE
    assert res.seq == 2 and "requested item 2 but the next is 1 of 4" in res.detail
    assert sent[-1][1] == MissionAck(MissionResult.OPERATION_CANCELLED)


def test_upload_request_past_the_end_is_invalid_sequence():
    res, _, _ = drive(Upload(make_items(2), FAST), Script(
        lambda m, t: [MissionRequestInt(5)] if isinstance(m, MissionCount) else []))
    assert res.outcome is Outcome.INVALID_SEQUENCE and res.seq == 5


@pytest.mark.parametrize("ack", [MissionResult.NO_SPACE, MissionResult.UNSUPPORTED_FRAME, MissionResult.DENIED])
def test_upload_error_ack_mid_upload_is_rejected_with_the_ack(ack):
    def vehicle(m, t):
        if isinstance(m, MissionCount):
            return [MissionRequestInt(0)]
        if isinstance(m, MissionItemInt):
            return [MissionRequestInt(m.seq + 1)] if m.seq < 2 else [MissionAck(ack)]
        return []
    res, _, sent = drive(Upload(make_items(6), FAST), Script(vehicle))
    assert res.outcome is Outcome.REJECTED and res.ack is ack
    assert res.seq == 2 and f"MISSION_ACK {ack.name} at item 2 of 6" in res.detail
    assert not any(isinstance(m, MissionAck) for _, m in sent)   # the vehicle ended it; nothing to cancel


def test_upload_missing_final_ack_resends_last_item_then_times_out():
    def vehicle(m, t):
        if isinstance(m, MissionCount):
            return [MissionRequestInt(0)]
        if isinstance(m, MissionItemInt) and m.seq < 2:
            return [MissionRequestInt(m.seq + 1)]
        return []                                   # never ACKs
    res, _, sent = drive(Upload(make_items(3), FAST), Script(vehicle))
    assert res.outcome is Outcome.TIMEOUT and "final MISSION_ACK" in res.detail
    last = [m for _, m in sent if isinstance(m, MissionItemInt) and m.seq == 2]
    assert len(last) == 1 + FAST.max_retries


def test_upload_lost_final_ack_recovers_through_the_server_reack():
    """The server answers a repeated last item with ACCEPTED again (PX4 behaviour)."""
    dropped = {"n": 0}

    def drop(direction, m):
        if direction == "down" and isinstance(m, MissionAck) and dropped["n"] == 0:
            dropped["n"] += 1
            return True
        return False
    res, _, sent = drive(Upload(make_items(5), FAST), ServerVehicle(), drop=drop)
    assert res.ok and dropped["n"] == 1
    assert sum(isinstance(m, MissionItemInt) and m.seq == 4 for _, m in sent) == 2


def test_upload_duplicate_requests_are_served_again():
    def vehicle(m, t):
        if isinstance(m, MissionCount):
            return [MissionRequestInt(0), MissionRequestInt(0)]
        if isinstance(m, MissionItemInt):
            if m.seq == 2:
                return [MissionAck(MissionResult.ACCEPTED)]
            return [MissionRequestInt(m.seq + 1), MissionRequestInt(m.seq)]  # and a stale repeat
        return []
    res, events, sent = drive(Upload(make_items(3), FAST), Script(vehicle))
    assert res.ok
    assert [e.done for e in events if isinstance(e, Progress)] == [1, 2, 3]   # no double counting


def test_upload_accept_before_last_item_is_protocol_error():
    res, _, _ = drive(Upload(make_items(3), FAST), Script(
        lambda m, t: [MissionAck(MissionResult.ACCEPTED)] if isinstance(m, MissionCount) else []))
    assert res.outcome is Outcome.PROTOCOL_ERROR


def test_upload_of_nothing_clears_with_count_zero():
    veh = ServerVehicle()
    assert drive(Upload(make_items(4), FAST), veh)[0].ok
    res, _, sent = drive(Upload([], FAST), veh)
    assert res.ok and sent[0][1] == MissionCount(0) and veh.server.items() == ()


def test_other_mission_type_is_ignored():
    def vehicle(m, t):
        if isinstance(m, MissionCount):
            return [MissionAck(MissionResult.ACCEPTED, mission_type=1), MissionRequestInt(0)]
        if isinstance(m, MissionItemInt):
            return [MissionAck(MissionResult.ACCEPTED)]
        return []
    assert drive(Upload(make_items(1), FAST), Script(vehicle))[0].ok


def test_px4_timing_gives_up_after_protocol_timeout():
    res, _, sent = drive(Upload(make_items(2), PX4_TIMING), Script(lambda m, t: []))
    assert res.outcome is Outcome.TIMEOUT and "nothing for 5 s" in res.detail
    assert sent[-2][0] == pytest.approx(4.75, abs=DT_S)       # last resend before the 5 s bound
    assert sent[-1][0] == pytest.approx(5.0, abs=DT_S)


def test_items_must_be_numbered_in_order():
    with pytest.raises(ValueError, match="seq"):
        Upload([replace(make_items(2)[1], seq=1), make_items(2)[0]])


# ----------------------------------------------------------------------------- download

def test_download_roundtrip_with_server():
    veh = ServerVehicle()
    items = make_items(9)
    assert drive(Upload(items, FAST), veh)[0].ok
    res, events, sent = drive(Download(FAST), veh)
    assert res.ok and items_wire_equal(items, list(res.items))
    assert sent[0][1] == MissionRequestList() and sent[-1][1] == MissionAck(MissionResult.ACCEPTED)
    assert [m.seq for _, m in sent if isinstance(m, MissionRequestInt)] == list(range(9))


def test_download_no_response_to_request_list_times_out():
    res, _, sent = drive(Download(FAST), Script(lambda m, t: []))
    assert res.outcome is Outcome.TIMEOUT and "MISSION_COUNT after MISSION_REQUEST_LIST" in res.detail
    assert sum(isinstance(m, MissionRequestList) for _, m in sent) == 1 + FAST.max_retries


def test_download_empty_mission():
    res, _, sent = drive(Download(FAST), Script(lambda m, t: [MissionCount(0)] if isinstance(
        m, MissionRequestList) else []))
    assert res.ok and res.items == () and sent[-1][1] == MissionAck(MissionResult.ACCEPTED)


def _serving(items, wrong=None):
    def vehicle(m, t):
        if isinstance(m, MissionRequestList):
            return [MissionCount(len(items))]
        if isinstance(m, MissionRequestInt):
            return wrong(m) if wrong else [items[m.seq]]
        return []
    return Script(vehicle)


def test_download_wrong_sequence_rerequests_then_succeeds():
    items = make_items(4)
    sent_wrong = set()

    def wrong(m):
        if m.seq == 1 and 1 not in sent_wrong:
            sent_wrong.add(1)
            return [items[3]]                          # out of order once
        return [items[m.seq], items[m.seq]]           # and every item twice (duplicates)
    res, _, sent = drive(Download(FAST), _serving(items, wrong))
    assert res.ok and items_wire_equal(items, list(res.items))
    assert [m.seq for _, m in sent if isinstance(m, MissionRequestInt)] == [0, 1, 1, 2, 3]


def test_download_persistent_wrong_sequence_is_invalid_sequence():
    items = make_items(3)
    res, _, _ = drive(Download(FAST), _serving(items, lambda m: [items[2]] if m.seq == 1 else [items[m.seq]]))
    assert res.outcome is Outcome.INVALID_SEQUENCE and "item 2 while item 1" in res.detail


def test_download_missing_item_times_out_naming_it():
    items = make_items(5)
    res, _, _ = drive(Download(FAST), _serving(items, lambda m: [] if m.seq == 3 else [items[m.seq]]))
    assert res.outcome is Outcome.TIMEOUT and "MISSION_ITEM_INT 3 of 5" in res.detail and res.seq == 3


def test_download_error_ack_is_rejected():
    res, _, _ = drive(Download(FAST), Script(
        lambda m, t: [MissionAck(MissionResult.ERROR)] if isinstance(m, MissionRequestList) else []))
    assert res.outcome is Outcome.REJECTED and res.ack is MissionResult.ERROR


def test_download_count_changing_midway_is_protocol_error():
    items = make_items(3)
    res, _, _ = drive(Download(FAST), _serving(items, lambda m: [MissionCount(7)]))
    assert res.outcome is Outcome.PROTOCOL_ERROR


def test_download_repeats_final_ack_when_vehicle_repeats_last_item():
    items = make_items(2)
    d = Download(FAST)
    d.start(0.0)
    d.receive(MissionCount(2), 0.0)
    d.receive(items[0], 0.0)
    last = d.receive(items[1], 0.0)
    assert d.done and last.send == (MissionAck(MissionResult.ACCEPTED),)
    assert d.receive(items[1], 1.0).send == (MissionAck(MissionResult.ACCEPTED),)
    assert d.receive(items[0], 1.0).send == ()


# ----------------------------------------------------------------------------- clear

def test_clear_with_server_and_timeout():
    veh = ServerVehicle()
    assert drive(Upload(make_items(3), FAST), veh)[0].ok
    res, _, sent = drive(Clear(FAST), veh)
    assert res.ok and sent[0][1] == MissionClearAll() and veh.server.items() == ()
    res, _, _ = drive(Clear(FAST), Script(lambda m, t: []))
    assert res.outcome is Outcome.TIMEOUT and "MISSION_ACK after MISSION_CLEAR_ALL" in res.detail


def test_cancel_tells_the_vehicle():
    u = Upload(make_items(2), FAST)
    u.start(0.0)
    out = u.cancel(0.1)
    assert u.result.outcome is Outcome.CANCELLED
    assert out.send == (MissionAck(MissionResult.OPERATION_CANCELLED),)


# ----------------------------------------------------------------------------- loss

SEEDS = range(16)
OLD_ITEMS, NEW_ITEMS = make_items(3, lat0=470000000), make_items(20)


def _stored(veh):
    return [MissionItemInt(**{f: getattr(i, f) for f in MissionItemInt.__dataclass_fields__})
            for i in veh.server.items()]


def _lossy_upload(seed: int, loss: float, max_retries: int):
    """Upload 20 items over a LossyLink (loss each way, 20 % of the rest held up to 0.5 s)
    to a vehicle holding 3 other items; the link and vehicle then run 6 s more (beyond the
    server's 5 s transfer timeout) so that late messages arrive. -> (result, stored, link)."""
    veh = ServerVehicle()
    assert drive(Upload(OLD_ITEMS, FAST), veh)[0].ok
    link = LossyLink(np.random.default_rng(seed), loss=loss, hold=0.2, max_hold_s=0.5)
    res, _, _ = drive(Upload(NEW_ITEMS, ProtocolConfig(retry_timeout_s=0.25, max_retries=max_retries)), veh,
                      link=link, settle_s=6.0)
    return res, _stored(veh), link


def _check_outcome(res, stored):
    """Success holds exactly the new items; a failure is named and, unless only the final
    ACK was missing (the vehicle may have committed: two generals), leaves the old ones."""
    if res.ok:
        assert items_wire_equal(NEW_ITEMS, stored), res
        return "success"
    assert res.outcome in (Outcome.TIMEOUT, Outcome.INVALID_SEQUENCE, Outcome.PROTOCOL_ERROR, Outcome.REJECTED)
    assert res.detail and res.total == len(NEW_ITEMS)
    if items_wire_equal(OLD_ITEMS, stored):
        return "failed, old kept"
    assert "final MISSION_ACK" in res.detail and items_wire_equal(NEW_ITEMS, stored), res
    return "failed at the final ACK, new committed"


def test_lossy_reordering_link_low_loss_always_succeeds():
    """25 % loss each way: a round trip gets through with p >= 0.75^2 = 0.56 (held messages
    arrive late but still count), so a step exhausts 1 + 15 tries with p <= 0.44^16 = 2e-6:
    over 21 steps and 16 seeds p(any failure) < 1e-3. Every seed must succeed, and in
    every run messages must have arrived out of order (late requests, late item copies
    that draw "No transfer" ERROR acks after the commit)."""
    for seed in SEEDS:
        res, stored, link = _lossy_upload(seed, loss=0.25, max_retries=15)
        assert res.ok, (seed, res)
        assert _check_outcome(res, stored) == "success"
        assert link.inversions > 0 and link.lost > 0, seed


def test_lossy_reordering_link_high_loss_succeeds_or_keeps_old_mission():
    """60 % loss each way: a try gets through with p = 0.4^2 = 0.16, so with 1 + 8 tries of
    ours and the vehicle's own re-requests a step fails with a few %, and a 21-step upload
    succeeds about half the time (26 of 40 seeds). Over 16 seeds both outcomes must occur,
    so both branches of the invariant are checked (p(all alike) ~ 0.6^16 + 0.4^16 < 1e-3
    for fresh seeds), and the link must have reordered."""
    outcomes, inversions = [], 0
    for seed in SEEDS:
        res, stored, link = _lossy_upload(seed, loss=0.6, max_retries=8)
        outcomes.append(_check_outcome(res, stored))
        inversions += link.inversions
    assert {"success", "failed, old kept"} <= set(outcomes), outcomes
    assert inversions > 0


def test_config_rejects_nonsense():
    with pytest.raises(ValueError):
        ProtocolConfig(retry_timeout_s=0)
    with pytest.raises(ValueError):
        ProtocolConfig(max_retries=-1)


def test_busy_ack_to_a_repeated_count_is_ignored_as_px4_continues():
    """PX4 (mavlink_mission.cpp handle_mission_count): a COUNT arriving after item 0 was
    taken is answered MISSION_ACK ERROR "Busy" while the transfer goes on. Our resent
    COUNT (first request late) can arrive so on a reordering link."""
    items = make_items(3)
    u = Upload(items, FAST)
    assert u.start(0.0).send == (MissionCount(3),)
    assert u.poll(0.25).send == (MissionCount(3),)                 # request 0 late: COUNT again
    assert u.receive(MissionRequestInt(0), 0.3).send == (items[0],)
    assert u.receive(MissionRequestInt(1), 0.3).send == (items[1],)
    assert u.receive(MissionAck(MissionResult.ERROR), 0.31) == Output()   # ignored, nothing sent
    assert not u.done
    assert u.receive(MissionRequestInt(2), 0.32).send == (items[2],)
    u.receive(MissionAck(MissionResult.ACCEPTED), 0.33)
    assert u.result.ok


def test_error_ack_beyond_the_repeated_counts_still_rejects():
    items = make_items(3)
    u = Upload(items, FAST)
    u.start(0.0)
    u.poll(0.25)                                                    # one COUNT resent: one credit
    u.receive(MissionRequestInt(0), 0.3)
    u.receive(MissionAck(MissionResult.ERROR), 0.3)                 # the Busy answer
    assert not u.done
    u.receive(MissionAck(MissionResult.ERROR), 0.3)                 # a real error
    assert u.result.outcome is Outcome.REJECTED and u.result.ack is MissionResult.ERROR
    v = Upload(items, FAST)
    v.start(0.0)
    v.poll(0.25)
    v.receive(MissionAck(MissionResult.NO_SPACE), 0.3)              # before any request: real
    assert v.result.outcome is Outcome.REJECTED and v.result.ack is MissionResult.NO_SPACE


def test_late_request_for_an_earlier_item_does_not_change_the_retry():
    """A reordering link delivers the vehicle's request for item 0 after the one for item 2:
    item 0 is served again, but a timeout still resends item 2 (the current step)."""
    items = make_items(3)
    u = Upload(items, FAST)
    u.start(0.0)
    for k in range(3):
        assert u.receive(MissionRequestInt(k), 0.0).send == (items[k],)
    assert u.receive(MissionRequestInt(0), 0.1).send == (items[0],)
    assert u.deadline_s == pytest.approx(0.25)              # armed by item 2, not by the late request
    assert u.poll(0.25).send == (items[2],)


def test_no_transfer_error_for_a_late_item_copy_after_the_commit_is_ignored():
    """PX4 (mavlink_mission.cpp handle_mission_item) answers an item that arrives when no
    transfer runs with MISSION_ACK ERROR "No transfer". A resent item 0 arriving late, after
    the vehicle took the whole mission and its ACCEPTED was lost, must not fail the upload:
    the last item is resent and the vehicle's repeated ACCEPTED completes it."""
    items = make_items(2)
    u = Upload(items, FAST)
    u.start(0.0)
    u.receive(MissionRequestInt(0), 0.0)
    assert u.poll(0.25).send == (items[0],)                 # item 0 resent: one late copy possible
    u.receive(MissionRequestInt(1), 0.3)
    assert u.receive(MissionAck(MissionResult.ERROR), 0.4) == Output()   # the late copy's answer
    assert not u.done and u.poll(0.55).send == (items[1],)
    u.receive(MissionAck(MissionResult.ACCEPTED), 0.56)
    assert u.result.ok
    v = Upload(items, FAST)                                   # nothing repeated: an ERROR is real
    v.start(0.0)
    v.receive(MissionRequestInt(0), 0.0)
    v.receive(MissionRequestInt(1), 0.0)
    v.receive(MissionAck(MissionResult.ERROR), 0.1)
    assert v.result.outcome is Outcome.REJECTED

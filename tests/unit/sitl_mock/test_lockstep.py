"""Lockstep registration and wait rules (COMMON.md contract), pure bookkeeping.

Reference: the contract text — a client of vehicle i is (sysid i+1, compid 191) and
registers by answering the latest ATTITUDE_QUATERNION's time_boot_ms; late clients are
dropped until they answer a tick again; other senders never hold the clock.
"""

from __future__ import annotations

from sitl_mock.io.lockstep import LockstepTracker


def test_registration_needs_the_latest_tick_stamp():
    tr = LockstepTracker(2)
    tr.tick_sent(0, 20)
    assert not tr.setpoint(0, 1, 191, 0)       # stale stamp
    assert not tr.any_active()
    assert tr.setpoint(0, 1, 191, 20)
    assert tr.is_active(0) and not tr.is_active(1)
    assert tr.registered_count() == 1


def test_only_compid_191_of_the_vehicle_registers():
    tr = LockstepTracker(2)
    tr.tick_sent(1, 40)
    assert not tr.setpoint(1, 2, 190, 40)      # MAVSDK (compid 190) never holds the clock
    assert not tr.setpoint(1, 1, 191, 40)      # wrong sysid for vehicle index 1
    assert tr.setpoint(1, 2, 191, 40)


def test_waiting_until_answered():
    tr = LockstepTracker(2)
    for i in (0, 1):
        tr.tick_sent(i, 0)
        tr.setpoint(i, i + 1, 191, 0)
    tr.tick_sent(0, 20)
    tr.tick_sent(1, 20)
    assert tr.waiting() == [0, 1]
    tr.setpoint(1, 2, 191, 20)
    assert tr.waiting() == [0]
    tr.setpoint(0, 1, 191, 20)
    assert tr.waiting() == []


def test_timeout_drops_then_rejoins_on_a_fresh_answer():
    tr = LockstepTracker(1)
    tr.tick_sent(0, 0)
    tr.setpoint(0, 1, 191, 0)
    tr.tick_sent(0, 20)
    assert tr.drop_waiting() == [0]
    assert not tr.any_active() and tr.drops == 1
    tr.tick_sent(0, 40)
    assert not tr.setpoint(0, 1, 191, 20)      # answering an old tick does not rejoin
    assert not tr.any_active()
    assert tr.setpoint(0, 1, 191, 40)
    assert tr.any_active() and tr.waiting() == []


def test_join_and_drop_events_are_reported_once():
    tr = LockstepTracker(1)
    tr.tick_sent(0, 0)
    tr.setpoint(0, 1, 191, 0)
    tr.tick_sent(0, 20)
    tr.setpoint(0, 1, 191, 20)      # answering again while active: no new event
    tr.tick_sent(0, 40)
    tr.drop_waiting()
    tr.tick_sent(0, 60)
    tr.setpoint(0, 1, 191, 60)
    assert tr.events == [("joined", 0), ("dropped", 0), ("joined", 0)]

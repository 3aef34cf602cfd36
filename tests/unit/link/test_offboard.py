"""The flight sequence state machine, driven by a fake vehicle on a fake clock.

Reference: PX4's offboard recipe (PX4_NOTES.md): setpoints streamed > 1 s before
OFFBOARD is requested; arming only once OFFBOARD is in effect; retries on vehicle time.
"""

import math

from companion.link.offboard import (
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    FlightSequence,
    Phase,
    SequenceConfig,
    VehicleStatus,
)
from companion.link.wire import MODE_LAND, MODE_OFFBOARD, MODE_POSCTL, Px4MainMode

DT = 0.02


def run_until(seq, vehicle_fn, t0, t1):
    """Step at 50 Hz; ``vehicle_fn(t, sent)`` returns the status after commands are sent."""
    sent = []
    t = t0
    status = vehicle_fn(t, sent)
    while t < t1:
        cmds = seq.step(t, status)
        sent.extend((t, c) for c in cmds)
        status = vehicle_fn(t, sent)
        t += DT
    return sent, t


def cooperative_vehicle():
    state = {"mode": MODE_POSCTL, "armed": False}

    def fn(t, sent):
        for _, c in sent:
            if c.command == MAV_CMD_DO_SET_MODE:
                state["mode"] = MODE_OFFBOARD if int(c.params[1]) == Px4MainMode.OFFBOARD else MODE_LAND
            if c.command == MAV_CMD_COMPONENT_ARM_DISARM and c.params[0] == 1.0:
                state["armed"] = True
        return VehicleStatus(mode=state["mode"], armed=state["armed"])

    return fn, state


def test_streams_before_requesting_offboard_then_arms():
    seq = FlightSequence(SequenceConfig())
    fn, _ = cooperative_vehicle()
    sent, _ = run_until(seq, fn, 10.0, 14.0)
    first_mode = next(t for t, c in sent if c.command == MAV_CMD_DO_SET_MODE)
    first_arm = next(t for t, c in sent if c.command == MAV_CMD_COMPONENT_ARM_DISARM)
    assert first_mode - 10.0 > 1.0  # > 1 s of setpoints first (PX4 requirement)
    assert first_arm > first_mode
    assert seq.phase is Phase.FLYING
    # DO_SET_MODE carries base mode 1 (custom), main 6, sub 0; unused params NaN
    c = next(c for _, c in sent if c.command == MAV_CMD_DO_SET_MODE)
    assert c.params[:3] == (1.0, 6.0, 0.0) and all(math.isnan(p) for p in c.params[3:])


def test_refusing_vehicle_fails_after_bounded_retries():
    seq = FlightSequence(SequenceConfig(max_attempts=3, retry_period_s=1.0))
    sent, _ = run_until(seq, lambda t, s: VehicleStatus(mode=MODE_POSCTL, armed=False), 0.0, 10.0)
    mode_cmds = [c for _, c in sent if c.command == MAV_CMD_DO_SET_MODE]
    assert len(mode_cmds) == 3
    assert seq.phase is Phase.FAILED
    assert "OFFBOARD" in seq.reason


def test_refusal_reason_is_reported():
    seq = FlightSequence(SequenceConfig(max_attempts=2))

    def refusing(t, sent):
        if sent and sent[-1][0] == t:  # the vehicle answers each command with DENIED (4)
            seq.on_command_ack(MAV_CMD_DO_SET_MODE, 4)
        return VehicleStatus(MODE_POSCTL, False)

    run_until(seq, refusing, 0.0, 6.0)
    assert seq.phase is Phase.FAILED
    assert "MAV_RESULT 4" in seq.reason


def test_yields_when_vehicle_leaves_offboard():
    seq = FlightSequence(SequenceConfig())
    fn, state = cooperative_vehicle()
    run_until(seq, fn, 0.0, 4.0)
    assert seq.phase is Phase.FLYING
    seq.step(4.1, VehicleStatus(mode=MODE_POSCTL, armed=True))
    assert seq.phase is Phase.YIELDED and "POSCTL" in seq.reason
    assert seq.step(4.2, VehicleStatus(mode=MODE_OFFBOARD, armed=True)) == []


def test_stop_lands_then_done_when_disarmed():
    seq = FlightSequence(SequenceConfig())
    fn, state = cooperative_vehicle()
    run_until(seq, fn, 0.0, 4.0)
    seq.request_stop()
    cmds = seq.step(4.0, VehicleStatus(MODE_OFFBOARD, True))
    assert cmds and int(cmds[0].params[1]) == 4 and int(cmds[0].params[2]) == 6  # AUTO.LAND
    assert seq.commanding  # keeps flying the vehicle until AUTO.LAND takes over
    assert seq.step(4.5, VehicleStatus(MODE_LAND, True)) == []
    seq.step(9.0, VehicleStatus(MODE_LAND, False))
    assert seq.phase is Phase.DONE


def test_stop_before_takeoff_is_done_without_commands():
    seq = FlightSequence(SequenceConfig())
    seq.step(0.0, VehicleStatus(MODE_POSCTL, False))
    seq.request_stop()
    assert seq.step(0.1, VehicleStatus(MODE_POSCTL, False)) == []
    assert seq.phase is Phase.DONE

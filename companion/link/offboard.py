"""The companion's flight sequence as a state machine that does no I/O.

Vehicle status (from HEARTBEAT) and vehicle time go in; commands to send come out. The
sequence is PX4's offboard recipe (PX4_NOTES): stream setpoints first (they are the proof
of life; PX4 accepts OFFBOARD only after > 1 s of them), request OFFBOARD, arm, fly; on a
stop request switch the vehicle to AUTO.LAND. Retries run on vehicle time, so the same
logic works in real time and in lockstep.

If the vehicle leaves OFFBOARD on its own (a failsafe, or a GCS taking over), the machine
yields: it stops asking for anything and reports why. It never asks for OFFBOARD again by
itself; only when the vehicle is back in OFFBOARD and armed (the operator switched it
there) does it fly again (re-engaged). A stop request while yielded, or the vehicle
disarmed while yielded, ends it without a command: the vehicle stays with whoever holds it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from companion.link.wire import MODE_LAND, MODE_OFFBOARD, Px4Mode

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5


class Phase(enum.Enum):
    STREAMING = "streaming setpoints"
    REQUEST_OFFBOARD = "requesting OFFBOARD"
    ARMING = "arming"
    FLYING = "flying"
    LANDING = "landing"
    DONE = "done"
    YIELDED = "yielded"
    FAILED = "failed"


@dataclass(frozen=True)
class VehicleStatus:
    """What the latest vehicle HEARTBEAT says."""

    mode: Px4Mode | None
    armed: bool


@dataclass(frozen=True)
class SendCommand:
    """A COMMAND_LONG to send: command id and seven params (NaN where unused)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    label: str


@dataclass(frozen=True)
class SequenceConfig:
    stream_before_offboard_s: float = 1.5
    """PX4 needs > 1 s of setpoints before OFFBOARD; 0.5 s margin."""
    retry_period_s: float = 1.0
    """Resend a command not yet in effect after this much vehicle time."""
    max_attempts: int = 5


def set_mode_command(mode: Px4Mode) -> SendCommand:
    nan = float("nan")
    return SendCommand(
        MAV_CMD_DO_SET_MODE,
        (1.0, float(int(mode.main)), float(int(mode.sub)), nan, nan, nan, nan),
        f"set mode {mode.name}",
    )


def arm_command(arm: bool) -> SendCommand:
    nan = float("nan")
    return SendCommand(
        MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0, nan, nan, nan, nan, nan, nan),
        "arm" if arm else "disarm",
    )


class FlightSequence:
    """STREAMING → REQUEST_OFFBOARD → ARMING → FLYING → (stop) LANDING → DONE;
    FLYING ⇄ YIELDED (the vehicle left OFFBOARD / was switched back to it)."""

    def __init__(self, config: SequenceConfig) -> None:
        self._cfg = config
        self.phase = Phase.STREAMING
        self.reason = ""
        self._stream_start_s: float | None = None
        self._last_send_s: float | None = None
        self._attempts = 0
        self._last_refusal: str = ""
        self.flying_since_s: float | None = None
        self._stop_requested = False
        self.reengaged = 0
        """Times the vehicle was handed back in OFFBOARD after a yield."""

    def request_stop(self) -> None:
        """Ask for a landing at the next step (Ctrl-C, end of mission)."""
        self._stop_requested = True

    def on_command_ack(self, command: int, result: int) -> None:
        if result not in (MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS):
            self._last_refusal = f"command {command} refused with MAV_RESULT {result}"

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self._last_send_s = None
        self._attempts = 0
        self._last_refusal = ""

    def _retry(self, now_s: float, cmd: SendCommand) -> list[SendCommand]:
        if self._last_send_s is not None and now_s - self._last_send_s < self._cfg.retry_period_s:
            return []
        if self._attempts >= self._cfg.max_attempts:
            detail = f" ({self._last_refusal})" if self._last_refusal else ""
            self.reason = f"vehicle did not {cmd.label} after {self._attempts} attempts{detail}"
            self.phase = Phase.FAILED
            return []
        self._attempts += 1
        self._last_send_s = now_s
        return [cmd]

    def step(self, now_s: float, status: VehicleStatus) -> list[SendCommand]:
        """Advance on vehicle time ``now_s``; return the commands to send now."""
        if self.phase in (Phase.DONE, Phase.FAILED):
            return []
        if self.phase is Phase.YIELDED:
            return self._yielded(now_s, status)
        if self._stop_requested and self.phase is not Phase.LANDING:
            if status.armed:
                self._enter(Phase.LANDING)
            else:
                self.reason = "stopped before take-off"
                self.phase = Phase.DONE
                return []
        if self._stream_start_s is None:
            self._stream_start_s = now_s
        if self.phase is Phase.STREAMING:
            if now_s - self._stream_start_s >= self._cfg.stream_before_offboard_s:
                self._enter(Phase.REQUEST_OFFBOARD)
            else:
                return []
        if self.phase is Phase.REQUEST_OFFBOARD:
            if status.mode == MODE_OFFBOARD:
                self._enter(Phase.ARMING)
            else:
                return self._retry(now_s, set_mode_command(MODE_OFFBOARD))
        if self.phase is Phase.ARMING:
            if status.mode != MODE_OFFBOARD:
                self._enter(Phase.REQUEST_OFFBOARD)
                return self._retry(now_s, set_mode_command(MODE_OFFBOARD))
            if status.armed:
                self._enter(Phase.FLYING)
                self.flying_since_s = now_s
            else:
                return self._retry(now_s, arm_command(True))
        if self.phase is Phase.FLYING:
            if status.mode != MODE_OFFBOARD:
                mode = status.mode.name if status.mode else "unknown"
                self.reason = f"vehicle left OFFBOARD (now {mode}); yielding control"
                self.phase = Phase.YIELDED
            return []
        if self.phase is Phase.LANDING:
            if not status.armed:
                self.reason = "landed and disarmed"
                self.phase = Phase.DONE
                return []
            if status.mode == MODE_LAND:
                return []
            return self._retry(now_s, set_mode_command(MODE_LAND))
        return []

    def _yielded(self, now_s: float, status: VehicleStatus) -> list[SendCommand]:
        """Yielded: never a command. Back to FLYING only when the vehicle is in OFFBOARD and
        armed again (someone else put it there); done on a stop request or once disarmed."""
        if self._stop_requested:
            self.reason = "stopped while yielded; the vehicle keeps its mode"
            self.phase = Phase.DONE
        elif not status.armed:
            self.reason = "vehicle disarmed while yielded"
            self.phase = Phase.DONE
        elif status.mode == MODE_OFFBOARD:
            self.reason = "vehicle back in OFFBOARD: re-engaged"
            self.phase = Phase.FLYING
            self.reengaged += 1
        return []

    @property
    def commanding(self) -> bool:
        """True while our setpoints fly the vehicle: in flight, and while a landing is
        being requested (until the vehicle's own AUTO.LAND takes over, the companion must
        keep holding position, never fall back to idle setpoints)."""
        return self.phase in (Phase.FLYING, Phase.LANDING)

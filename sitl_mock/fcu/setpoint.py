"""The setpoint the commander hands the flight controller each tick: what it tracks
(:class:`ControlKind`) and the targets (:class:`ControlCommand`), in NED / FRD, SI."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class ControlKind(enum.IntEnum):
    """What the flight controller tracks this tick."""

    OFF = 0        # disarmed: motors stopped
    IDLE = 1       # armed on the ground: motors at idle
    ATTITUDE = 2   # attitude quaternion + collective thrust
    RATES = 3      # body rates + collective thrust
    POSITION = 4   # position (+ velocity feed-forward) + yaw


@dataclass(frozen=True)
class ControlCommand:
    """Setpoint for the vectorized flight controller (NED / FRD, SI)."""

    kind: ControlKind
    q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rates_frd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thrust_norm: float = 0.0
    pos_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    pos_weight: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Per axis: 1 tracks pos_ned, 0 flies vel_ned only (velocity setpoints)."""

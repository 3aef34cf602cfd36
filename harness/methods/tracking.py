"""Plain tracking, no avoidance: the floor every avoiding method is measured against.

A position-velocity tracking controller with acceleration feed-forward (the outer loop of a
geometric tracking controller, Lee, Leok and McClamroch 2010; the attitude part is the
companion's quadrotor mapping):

    a = a_ref + K_p (p_ref - p) + K_d (v_ref - v),   |a| <= a_max

per axis gains from PX4's multicopter position controller defaults, written as one loop:
PX4 flies v_sp = v_ref + MPC_XY_P (p_ref - p), a = a_ref + MPC_XY_VEL_P_ACC (v_sp - v), so
K_p = MPC_XY_P x MPC_XY_VEL_P_ACC and K_d = MPC_XY_VEL_P_ACC (MPC_Z_* vertically).
Neighbours are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.neighbours import NeighbourView
from companion.reference_source import RefPoint
from harness.methods.base import MethodCommand

MPC_XY_P_1_S = 0.95  # PX4 default
MPC_XY_VEL_P_ACC_1_S = 1.8  # PX4 default
MPC_Z_P_1_S = 1.0  # PX4 default
MPC_Z_VEL_P_ACC_1_S = 4.0  # PX4 default


@dataclass(frozen=True)
class TrackingGains:
    """Per-axis gains (N, E, D) and the acceleration limit."""

    kp_1_s2: tuple[float, float, float] = (MPC_XY_P_1_S * MPC_XY_VEL_P_ACC_1_S,) * 2 + (MPC_Z_P_1_S * MPC_Z_VEL_P_ACC_1_S,)
    kd_1_s: tuple[float, float, float] = (MPC_XY_VEL_P_ACC_1_S,) * 2 + (MPC_Z_VEL_P_ACC_1_S,)
    max_accel_m_s2: float = 4.0  # the airframe's max_accel_m_s2 (the mission file gives it)

    def __post_init__(self) -> None:
        if min(self.kp_1_s2) <= 0 or min(self.kd_1_s) <= 0 or self.max_accel_m_s2 <= 0:
            raise ValueError("tracking gains and the acceleration limit must be positive")


def clip_norm(a: np.ndarray, limit: float) -> np.ndarray:
    """``a`` scaled down to norm ``limit`` if longer."""
    n = float(np.linalg.norm(a))
    return a * (limit / n) if n > limit else a


def tracking_accel(ref_pos: np.ndarray, ref_vel: np.ndarray, ref_acc: np.ndarray, pos: np.ndarray,
                   vel: np.ndarray, gains: TrackingGains) -> np.ndarray:
    """The tracking law (module docstring), NED [m/s^2], saturated."""
    a = ref_acc + np.asarray(gains.kp_1_s2) * (ref_pos - pos) + np.asarray(gains.kd_1_s) * (ref_vel - vel)
    return clip_norm(a, gains.max_accel_m_s2)


@dataclass(frozen=True)
class Tracking:
    """The floor: track the reference, no avoidance."""

    gains: TrackingGains = TrackingGains()
    name: str = "tracking"

    def accel_ned(self, ref: RefPoint, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
                  nbr: NeighbourView) -> MethodCommand:
        return MethodCommand(tracking_accel(ref.pos_ned_m, ref.vel_ned_m_s, ref.acc_ned_m_s2, pos_ned_m,
                                            vel_ned_m_s, self.gains))

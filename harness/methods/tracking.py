"""Plain tracking, no avoidance: the floor every avoiding method is measured against.

A position-velocity tracking controller with acceleration feed-forward (the outer loop of a
geometric tracking controller, Lee, Leok and McClamroch 2010; the attitude part is the
companion's quadrotor mapping), in PX4's multicopter position controller's form and with its
default gains:

    v_sp = v_ref + K_p (p_ref - p),
    a = sat(a_ref + K_v (v_sp - v) + K_i integral(v_sp - v) dt),

K_p = MPC_XY_P / MPC_Z_P, K_v = MPC_XY_VEL_P_ACC / MPC_Z_VEL_P_ACC, K_i = MPC_XY_VEL_I_ACC /
MPC_Z_VEL_I_ACC per axis. The integral (each axis's contribution clamped to a_max, PX4's
anti-windup) holds the vehicle on its target against a steady wind or force: without it the
paper's 5 m/s gust and force step left each vehicle 1-1.5 m off its goal (measured, the
paper's hop). Neighbours are ignored.

Two rules shared with our law so that every method has the same actuators:
- sat is our law's budget (companion.core.control's ``_scale_to_budget``): the rotors'
  acceleration a - g e3 is at most g + a_max, a_max the airframe's max_accel_m_s2, the
  gravity compensation kept first; the quadrotor mapping then tilt-limits it. Clipping
  |a| <= a_max instead left a baseline 4 m/s^2 sideways where ours had up to 6.9 m/s^2 (the
  mapping's 35 deg at hover thrust): on the paper's hop the UAV taking off from q7 against
  the 5 m/s gust fell 11 m behind its reference (measured, seed 2), so that it never met
  the head-on UAV where the reference has them pass 0.9 m apart.
- the integral is held at zero until take-off (the vehicle first more than
  ``AIRBORNE_HEIGHT_M`` above the mission frame's ground, z = 0), as PX4's position
  controller resets its integrator until take-off: sitting at q7 before its hop, a baseline
  wound 3.7 m/s^2 of the vertical integral down against the ground and 1 m/s^2 sideways
  (measured, the paper's hop). After take-off it integrates down to the ground: holding it
  at zero below 1 m on the way down left the UAV landing at q7 1.7 m off it, pushed by the
  gust (measured, seed 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.control import _scale_to_budget  # our law's actuator budget, shared (module docstring)
from companion.neighbours import NeighbourView
from companion.reference_source import RefPoint
from companion.units import G0_M_S2
from harness.methods.base import MethodCommand

GRAVITY_COMP_NED_M_S2 = np.array([0.0, 0.0, -G0_M_S2])
"""The rotors' acceleration that holds a hover, NED [m/s^2]."""

MPC_XY_P_1_S = 0.95  # PX4 default
MPC_XY_VEL_P_ACC_1_S = 1.8  # PX4 default
MPC_Z_P_1_S = 1.0  # PX4 default
MPC_Z_VEL_P_ACC_1_S = 4.0  # PX4 default
MPC_XY_VEL_I_ACC_1_S2 = 0.4  # PX4 default
MPC_Z_VEL_I_ACC_1_S2 = 2.0  # PX4 default
MAX_INTEGRATION_STEP_S = 0.1  # a longer gap between steps (a pause of the stream) is not integrated over
AIRBORNE_HEIGHT_M = 1.0  # above this height the vehicle flies: companion.agent's test before the GP learns


@dataclass(frozen=True)
class TrackingGains:
    """Per-axis gains (N, E, D) and the acceleration limit."""

    kp_1_s: tuple[float, float, float] = (MPC_XY_P_1_S, MPC_XY_P_1_S, MPC_Z_P_1_S)
    kv_1_s: tuple[float, float, float] = (MPC_XY_VEL_P_ACC_1_S, MPC_XY_VEL_P_ACC_1_S, MPC_Z_VEL_P_ACC_1_S)
    ki_1_s2: tuple[float, float, float] = (MPC_XY_VEL_I_ACC_1_S2, MPC_XY_VEL_I_ACC_1_S2, MPC_Z_VEL_I_ACC_1_S2)
    max_accel_m_s2: float = 4.0  # the airframe's max_accel_m_s2 (the mission file gives it)

    def __post_init__(self) -> None:
        if min(self.kp_1_s) <= 0 or min(self.kv_1_s) <= 0 or min(self.ki_1_s2) < 0 or self.max_accel_m_s2 <= 0:
            raise ValueError("tracking gains and the acceleration limit must be positive")


def clip_norm(a: np.ndarray, limit: float) -> np.ndarray:
    """``a`` scaled down to norm ``limit`` if longer."""
    n = float(np.linalg.norm(a))
    return a * (limit / n) if n > limit else a


def rotor_budget(accel_ned_m_s2: np.ndarray, max_accel_m_s2: float) -> np.ndarray:
    """The acceleration above gravity compensation scaled so that |a - g e3| <= g + max_accel_m_s2
    (our law's budget, gravity compensation first: module docstring)."""
    a, _ = _scale_to_budget(np.asarray(accel_ned_m_s2, float), GRAVITY_COMP_NED_M_S2, G0_M_S2 + max_accel_m_s2)
    return a


def budget_reach(max_accel_m_s2: float) -> float:
    """How far the budget reaches along a horizontal axis at hover thrust, sqrt((g + a_max)^2 - g^2) [m/s^2]."""
    return math.sqrt((G0_M_S2 + max_accel_m_s2) ** 2 - G0_M_S2**2)


def airborne(pos_ned_m: np.ndarray) -> bool:
    """More than AIRBORNE_HEIGHT_M above the mission frame's ground (z = 0)."""
    return -float(pos_ned_m[2]) > AIRBORNE_HEIGHT_M


class VelocityLoop:
    """The velocity loop with its integral: a = a_ff + K_v e + K_i integral(e) (module docstring).

    One per agent (it holds the integral); ``t_s`` the vehicle time of the step; ``flying``
    (airborne now): until the first step that is, the integral is held at zero (module docstring).
    """

    def __init__(self, gains: TrackingGains) -> None:
        self.gains = gains
        self.integral_m_s2 = np.zeros(3)  # K_i integral(e) dt, per axis
        self._t_s: float | None = None
        self.taken_off = False

    def accel(self, t_s: float, v_sp: np.ndarray, vel: np.ndarray, a_ff: np.ndarray,
              flying: bool = True) -> np.ndarray:
        g = self.gains
        e = np.asarray(v_sp, float) - np.asarray(vel, float)
        self.taken_off = self.taken_off or flying
        if self.taken_off and self._t_s is not None:
            dt = min(max(t_s - self._t_s, 0.0), MAX_INTEGRATION_STEP_S)
            self.integral_m_s2 = np.clip(self.integral_m_s2 + np.asarray(g.ki_1_s2) * e * dt,
                                         -g.max_accel_m_s2, g.max_accel_m_s2)
        self._t_s = t_s
        return rotor_budget(np.asarray(a_ff, float) + np.asarray(g.kv_1_s) * e + self.integral_m_s2, g.max_accel_m_s2)


def tracking_setpoint(ref_pos: np.ndarray, ref_vel: np.ndarray, pos: np.ndarray, gains: TrackingGains) -> np.ndarray:
    """v_sp = v_ref + K_p (p_ref - p) [m/s]."""
    return np.asarray(ref_vel, float) + np.asarray(gains.kp_1_s) * (np.asarray(ref_pos, float) - np.asarray(pos, float))


class Tracking:
    """The floor: track the reference, no avoidance (one per agent: it holds the integral)."""

    name = "tracking"

    def __init__(self, gains: TrackingGains = TrackingGains()) -> None:
        self.gains = gains
        self.loop = VelocityLoop(gains)

    def accel_ned(self, t_s: float, ref: RefPoint, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
                  nbr: NeighbourView) -> MethodCommand:
        v_sp = tracking_setpoint(ref.pos_ned_m, ref.vel_ned_m_s, pos_ned_m, self.gains)
        return MethodCommand(self.loop.accel(t_s, v_sp, vel_ned_m_s, ref.acc_ned_m_s2, airborne(pos_ned_m)))

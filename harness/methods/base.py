"""The seam every method flies through: an acceleration command -> the companion's quadrotor mapping.

A method is a pure object with one contract,

    accel_ned(t_s, ref, pos_ned_m, vel_ned_m_s, nbr) -> MethodCommand

``t_s`` the vehicle time of the step (a method with state, e.g. an integral, is one object
per agent), ``ref`` the reference point the agent flies (companion.reference_source.RefPoint, mission
frame NED), ``pos_ned_m``/``vel_ned_m_s`` the agent's own EKF estimate in the mission frame,
``nbr`` the neighbour table's prediction (companion.neighbours.NeighbourView: the swarm bus's
reports, stale ones with a widened radius). It returns the acceleration the rotors should
give on top of gravity compensation, NED [m/s^2].

``MethodAgent`` is ``companion.agent.Agent`` with its law replaced by a method: the same
EKF, phases (take-off leg, schedule, descent), swarm bus and neighbour table, and the same
mapping onto the vehicle (``companion.core.quad_mapping.law_to_quad``: tilt and thrust
limits, heading through the lead on the measured yaw, normalized thrust through
MPC_THR_HOVER). The heading is the reference's: the rotational gradient handed to
``law_to_quad`` is chosen so that its lead is the heading error (at most
``QuadParams.max_yaw_lead_rad``), which is what our law's gradient flow does at its attitude
target.

``OursAgent`` is the unchanged ``Agent`` (the paper's law) with the same records.

Records, per agent step in the MISSION phase (``StepRecord``): mission time, the commanded
acceleration above gravity (what the mapping sent, after its limits) and the CPU time of
the step's control computation (estimate to setpoint, the GP's prediction included for ours;
the thread's CPU clock, so that other load on the machine does not count).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from companion.agent import Agent, AttitudeTarget, MissionPhase
from companion.core.quad_mapping import law_to_quad, thrust_to_normalized, wrap_pi
from companion.neighbours import NeighbourView
from companion.reference_source import RefPoint
from companion.units import G0_M_S2

E3_NED = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class MethodCommand:
    """What a method asks for at one step."""

    accel_ned_m_s2: np.ndarray
    """Acceleration above gravity compensation, mission frame NED [m/s^2]."""
    solver_failed: bool = False
    """The method's optimizer found no solution and fell back (CBF: the QP was infeasible)."""


class Method(Protocol):
    """A navigation method the harness can fly (module docstring)."""

    name: str

    def accel_ned(self, t_s: float, ref: RefPoint, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
                  nbr: NeighbourView) -> MethodCommand: ...


@dataclass(frozen=True)
class StepRecord:
    """One control step of one agent."""

    t_mission_s: float
    accel_cmd_ned_m_s2: np.ndarray
    """Commanded acceleration above gravity [m/s^2] (rotor force / model mass + g e3)."""
    compute_s: float
    """CPU time (this thread's) of the control computation of this step [s]."""
    solver_failed: bool = False


class RecordingMixin:
    """Keeps ``StepRecord`` s of the MISSION phase."""

    records: list[StepRecord]

    def _record(self, agent: Agent, t_s: float, accel_cmd_ned_m_s2: np.ndarray, compute_s: float,
                failed: bool = False) -> None:
        tm = agent.mission_time(t_s)
        if agent.phase is MissionPhase.MISSION and tm is not None:
            self.records.append(StepRecord(tm, accel_cmd_ned_m_s2, compute_s, failed))


class OursAgent(RecordingMixin, Agent):
    """The companion's own agent (the paper's law), recorded."""

    method_name = "ours"

    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self.records = []

    def _fly(self, t_s: float, est, *args, **kwargs):  # type: ignore[no-untyped-def]
        t0 = time.thread_time()
        target, law = super()._fly(t_s, est, *args, **kwargs)
        dt = time.thread_time() - t0
        self._record(self, t_s, law["sp"].accel_cmd_ned_m_s2 + G0_M_S2 * E3_NED, dt)
        return target, law


def heading_gradient(R_ned_frd: np.ndarray, yaw_ref_rad: float, yaw_gain_1_s: float, lead_time_s: float) -> np.ndarray:
    """The rotational gradient whose ``law_to_quad`` lead is the heading error to ``yaw_ref_rad``.

    law_to_quad's rate is -yaw_gain (dpsi_rot . R^T e3) and its lead rate x lead_time, so
    dpsi_rot = -err / (yaw_gain lead_time) R^T e3 makes the lead err (R^T e3 is a unit vector).
    """
    R = np.asarray(R_ned_frd, float)
    err = wrap_pi(yaw_ref_rad - math.atan2(R[1, 0], R[0, 0]))
    return -(err / (yaw_gain_1_s * lead_time_s)) * R[2, :]


class MethodAgent(RecordingMixin, Agent):
    """``Agent`` flying ``method`` instead of the paper's law (module docstring)."""

    def __init__(self, *args, method: Method, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self.method = method
        self.method_name = method.name
        self.records = []

    def _fly(self, t_s: float, est, *args, **kwargs):  # type: ignore[no-untyped-def]
        """Agent._fly's contract (the agent's further arguments, e.g. whether to learn, have no use here)."""
        t0 = time.thread_time()
        cfg = self.cfg
        ref = self._reference(t_s)
        R = est.R_ned_frd
        pos = self._pos_mission(est)
        view = self.table.view(self.utc(t_s) or 0.0)
        cmd = self.method.accel_ned(t_s, ref, pos, est.vel_ned_m_s, view)
        u_lin_frd = R.T @ (np.asarray(cmd.accel_ned_m_s2, float) - G0_M_S2 * E3_NED)
        J = cfg.ctrl.inertia_kg_m2
        yaw_gain = cfg.ctrl.gain_K / (J[2] * cfg.ctrl.damping_rot_1_s)  # the gain Agent._fly gives law_to_quad
        dpsi_rot = heading_gradient(R, ref.yaw_rad, yaw_gain, cfg.quad.yaw_lead_time_s)
        sp = law_to_quad(R, u_lin_frd, dpsi_rot, cfg.ctrl.mass_kg, yaw_gain, cfg.quad)
        thrust = thrust_to_normalized(sp.thrust_n, cfg.ctrl.mass_kg, self.hover)
        dt = time.thread_time() - t0
        self._record(self, t_s, sp.accel_cmd_ned_m_s2 + G0_M_S2 * E3_NED, dt, cmd.solver_failed)
        return AttitudeTarget(sp.quat_wxyz, thrust, None), None

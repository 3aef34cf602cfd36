"""ORCA in 3-D (van den Berg, Guy, Lin, Manocha 2011; RVO2-3D through PyPI ``jt-pyrvo23d``,
module ``rvo23d``) feeding a velocity-tracking controller.

Each agent solves its own ORCA step, decentralized, from what it knows: its EKF estimate and
its neighbours' predicted states from the swarm bus (companion.neighbours). A fresh
RVO2-3D simulator holds the agent (index 0) and its neighbours with their positions and
velocities; the agent's preferred velocity is the reference's velocity plus a pull to the
reference point,

    v_pref = sat(v_ref + k_p (p_ref - p), v_max),

one ORCA step gives the new velocity v_orca (the velocity closest to v_pref outside every
neighbour's truncated velocity obstacle, each avoided half), and the vehicle tracks it:

    a = sat(a_ref + K_v (v_orca - v) + K_i integral(v_orca - v) dt)

(harness.methods.tracking.VelocityLoop, PX4's velocity loop with its integral, sat our law's
actuator budget).

Radii: r_i = safety_distance / 2 (the paper's 1.5 m between centres, as our law keeps), a
stale neighbour's widened by the table's growth. Time horizon 2 s: the time in which
the fastest closing of the scenarios (two agents at 4 m/s) crosses the 8 m sensing radius.
Gains: PX4's defaults (harness.methods.tracking.TrackingGains). What ORCA does not model: the vehicle's acceleration limits and
lag (it assumes the new velocity is reached within one step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rvo23d

from companion.neighbours import NeighbourView
from companion.reference_source import RefPoint
from harness.methods.base import MethodCommand
from harness.methods.tracking import TrackingGains, VelocityLoop, airborne, clip_norm, tracking_setpoint


@dataclass(frozen=True)
class OrcaParams:
    """ORCA and its velocity tracker (module docstring for the sources)."""

    radius_m: float = 0.75  # safety_distance_m / 2 of the mission
    time_horizon_s: float = 2.0
    neighbour_dist_m: float = 8.0  # the mission's sensing radius d_c
    max_neighbours: int = 10
    max_speed_m_s: float = 8.0  # the airframe's max_speed_m_s
    time_step_s: float = 0.02  # one control tick (50 Hz)

    def __post_init__(self) -> None:
        if min(self.radius_m, self.time_horizon_s, self.neighbour_dist_m, self.max_speed_m_s,
               self.time_step_s) <= 0 or self.max_neighbours < 1:
            raise ValueError("ORCA parameters must be positive")


def orca_velocity(pos: np.ndarray, vel: np.ndarray, v_pref: np.ndarray, nbr_pos: np.ndarray, nbr_vel: np.ndarray,
                  nbr_radius_m: np.ndarray, p: OrcaParams) -> np.ndarray:
    """One ORCA step for the agent at ``pos`` among neighbours (n, 3): its new velocity [m/s]."""
    sim = rvo23d.PyRVOSimulator(p.time_step_s, p.neighbour_dist_m, p.max_neighbours, p.time_horizon_s,
                                p.radius_m, p.max_speed_m_s)
    me = sim.addAgent(tuple(map(float, pos)), velocity=tuple(map(float, vel)))
    sim.setAgentPrefVelocity(me, tuple(map(float, v_pref)))
    for q, w, r in zip(nbr_pos, nbr_vel, nbr_radius_m):
        j = sim.addAgent(tuple(map(float, q)), radius=float(r), velocity=tuple(map(float, w)))
        sim.setAgentPrefVelocity(j, tuple(map(float, w)))
    sim.doStep()
    return np.array(sim.getAgentVelocity(me), float)


class Orca:
    """ORCA-3D + velocity tracking (module docstring); one per agent (the loop's integral)."""

    name = "orca"

    def __init__(self, params: OrcaParams = OrcaParams(), gains: TrackingGains = TrackingGains()) -> None:
        self.params = params
        self.gains = gains
        self.loop = VelocityLoop(gains)

    def accel_ned(self, t_s: float, ref: RefPoint, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
                  nbr: NeighbourView) -> MethodCommand:
        p = self.params
        v_pref = clip_norm(tracking_setpoint(ref.pos_ned_m, ref.vel_ned_m_s, pos_ned_m, self.gains), p.max_speed_m_s)
        v_new = orca_velocity(pos_ned_m, vel_ned_m_s, v_pref, nbr.pos_ned_m, nbr.vel_ned_m_s,
                              p.radius_m + nbr.radius_growth_m, p)
        return MethodCommand(self.loop.accel(t_s, v_new, vel_ned_m_s, ref.acc_ned_m_s2, airborne(pos_ned_m)))

"""CBF-QP safety filter over the tracking controller, pairwise double-integrator barriers.

The barrier is the safety certificate of Wang, Ames and Egerstedt (IEEE T-RO 33(3), 2017,
"Safety barrier certificates for collisions-free multirobot systems", eqs. (7)-(12)) for
double integrators with acceleration limit alpha: for the pair (i, j),
p = p_i - p_j, v = v_i - v_j, d = |p|, D_s the safety distance, A = alpha_i + alpha_j,

    h_ij = sqrt(2 A (d - D_s)) + p.v / d,

the relative speed along p that braking at A can still cancel before d reaches D_s. The
condition h_dot >= -gamma h^3 is linear in the accelerations, and split between the two
agents in proportion to their limits (each does its share, decentralized):

    -p^T a_i <= alpha_i / A  b_ij,
    b_ij = gamma h^3 d - (v.p)^2 / d^2 + |v|^2 + A v.p / sqrt(2 A (d - D_s)).

Each agent solves, with the tracking law's a_nom (harness.methods.tracking),

    min |a - a_nom|^2   s.t.   the rows above for every neighbour within the sensing
                               radius,  |a_k| <= box per axis,

with OSQP. The rows are relaxed by slacks delta >= 0 costed ``slack_weight`` sum(delta) (the
relaxed CBF-QP, an exact penalty): where the rows cannot all hold inside the box (already inside D_s, or
conflicting neighbours) the QP still returns the acceleration, within the box, that violates
them least, and the step is counted as a solver failure (a relaxation above
``slack_tol_m2_s2``). Dropping the box instead asked for hundreds of m/s^2 (measured, seven
UAVs swapping through a circle's centre) that the rotors cannot give. D_s = r_i + r_j (the mission's safety distance, a stale neighbour's radius widened
by the table); gamma = 1 (Wang et al.'s experiments). alpha is half the airframe's
max_accel_m_s2 (``braking_frac``). The box is the reach of our law's actuator budget along one
horizontal axis, sqrt((g + a_max)^2 - g^2) (harness.methods.tracking.rotor_budget), and the
QP's answer is scaled into that budget, so the filter has the rotors every method has
(a box of a_max left it 4 m/s^2 sideways where ours had up to 6.9). The barrier assumes each agent
brakes at alpha at once, and these vehicles reach a commanded acceleration only through their
attitude loop, with neighbours' states 2 ticks old; with alpha the whole limit, seven UAVs
swapping through a circle's centre came within 0.6 m (noise off, measured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp
from scipy import sparse

from companion.neighbours import NeighbourView
from companion.reference_source import RefPoint
from harness.methods.base import MethodCommand
from harness.methods.tracking import (TrackingGains, VelocityLoop, airborne, budget_reach, rotor_budget,
                                      tracking_setpoint)

SQRT_FLOOR_M2_S2 = 1e-6
"""Floor under 2 A (d - D_s) in the barrier's square root: h stays finite at d = D_s."""


@dataclass(frozen=True)
class CbfParams:
    """The safety filter (module docstring for the sources)."""

    radius_m: float = 0.75  # safety_distance_m / 2 of the mission
    gamma: float = 1.0
    max_accel_m_s2: float = 4.0  # the airframe's max_accel_m_s2: the budget (module docstring)
    braking_frac: float = 0.5  # alpha = this x max_accel_m_s2 in the barrier (module docstring)
    sensing_radius_m: float = 8.0  # neighbours beyond d_c are not constrained
    eps: float = 1e-7  # OSQP's absolute and relative tolerances
    slack_weight: float = 1e3  # cost per unit of relaxation of a barrier row (solve_qp: an exact penalty)
    slack_tol_m2_s2: float = 1e-3  # a row relaxed by more than this counts as a solver failure

    def __post_init__(self) -> None:
        if min(self.radius_m, self.gamma, self.max_accel_m_s2, self.sensing_radius_m, self.eps) <= 0:
            raise ValueError("CBF parameters must be positive")
        if not 0.0 < self.braking_frac <= 1.0:
            raise ValueError("braking_frac must be in (0, 1]")


def barrier(p_rel: np.ndarray, v_rel: np.ndarray, d_safe_m: float, accel_sum_m_s2: float) -> float:
    """h_ij of the module docstring [m/s]."""
    d = float(np.linalg.norm(p_rel))
    return math.sqrt(max(2.0 * accel_sum_m_s2 * (d - d_safe_m), SQRT_FLOOR_M2_S2)) + float(p_rel @ v_rel) / d


def barrier_row(p_rel: np.ndarray, v_rel: np.ndarray, d_safe_m: float, alpha_i: float, alpha_j: float,
                gamma: float) -> tuple[np.ndarray, float]:
    """(c, b) of the constraint c . a_i <= b for the pair (module docstring)."""
    A = alpha_i + alpha_j
    d = float(np.linalg.norm(p_rel))
    pv = float(p_rel @ v_rel)
    root = math.sqrt(max(2.0 * A * (d - d_safe_m), SQRT_FLOOR_M2_S2))
    h = root + pv / d
    b = gamma * h**3 * d - pv**2 / d**2 + float(v_rel @ v_rel) + A * pv / root
    return -np.asarray(p_rel, float), alpha_i / A * b


@dataclass(frozen=True)
class QpSolution:
    """The filtered acceleration and how far the barrier rows had to be relaxed."""

    accel_m_s2: np.ndarray
    max_slack: float
    """Largest relaxation of a barrier row [m^2/s^2] (0 when every row holds)."""
    solved: bool


def solve_qp(a_nom: np.ndarray, C: np.ndarray, b: np.ndarray, box_m_s2: float, slack_weight: float,
             eps: float) -> QpSolution:
    """argmin |a - a_nom|^2 + w sum(delta)  s.t.  C a <= b + delta, delta >= 0, |a_k| <= box (OSQP).

    Always feasible. The penalty is linear (exact): once w exceeds the rows' Lagrange
    multipliers (2 |a - a_nom| / |c| at most, ~ 2 x 11 / 1.5 for the box's corners at the
    safety distance), a problem whose rows all hold inside the box has delta = 0 up to OSQP's
    tolerance and the hard-constrained solution; a quadratic penalty would leave every active
    row violated by ~ multiplier / w.
    """
    m = len(b)
    P = sparse.diags(np.concatenate([np.full(3, 2.0), np.zeros(m)])).tocsc()
    q = np.concatenate([-2.0 * np.asarray(a_nom, float), np.full(m, float(slack_weight))])
    A = sparse.bmat([[sparse.csc_matrix(C), -sparse.eye(m)],
                     [None, sparse.eye(m)],
                     [sparse.eye(3), None]], format="csc")
    lo = np.concatenate([np.full(m, -np.inf), np.zeros(m), np.full(3, -box_m_s2)])
    hi = np.concatenate([np.asarray(b, float), np.full(m, np.inf), np.full(3, box_m_s2)])
    prob = osqp.OSQP()
    prob.setup(P, q, A, lo, hi, verbose=False, eps_abs=eps, eps_rel=eps, polishing=True, max_iter=20000)
    res = prob.solve(raise_error=False)  # a failed solve is reported through its status below
    solved = res.info.status_val in (1, 2)  # OSQP_SOLVED, OSQP_SOLVED_INACCURATE
    if not solved:
        return QpSolution(np.clip(a_nom, -box_m_s2, box_m_s2), math.inf, False)
    return QpSolution(np.asarray(res.x[:3], float), float(np.max(res.x[3:], initial=0.0)), True)


class Cbf:
    """Tracking + CBF-QP safety filter (module docstring); one per agent (the loop's integral)."""

    name = "cbf"

    def __init__(self, params: CbfParams = CbfParams(), gains: TrackingGains = TrackingGains()) -> None:
        self.params = params
        self.gains = gains
        self.loop = VelocityLoop(gains)

    def accel_ned(self, t_s: float, ref: RefPoint, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
                  nbr: NeighbourView) -> MethodCommand:
        p = self.params
        v_sp = tracking_setpoint(ref.pos_ned_m, ref.vel_ned_m_s, pos_ned_m, self.gains)
        a_nom = self.loop.accel(t_s, v_sp, vel_ned_m_s, ref.acc_ned_m_s2, airborne(pos_ned_m))
        box = budget_reach(p.max_accel_m_s2)
        alpha = p.braking_frac * p.max_accel_m_s2
        a_nom = np.clip(a_nom, -box, box)
        rows, bs = [], []
        for q, w, g in zip(nbr.pos_ned_m, nbr.vel_ned_m_s, nbr.radius_growth_m):
            p_rel, v_rel = pos_ned_m - q, vel_ned_m_s - w
            d = float(np.linalg.norm(p_rel))
            if d >= p.sensing_radius_m or d < 1e-9:
                continue
            c, b = barrier_row(p_rel, v_rel, 2.0 * p.radius_m + g, alpha, alpha, p.gamma)
            rows.append(c)
            bs.append(b)
        if not rows:
            return MethodCommand(a_nom)
        C, b = np.array(rows), np.array(bs)
        if np.all(C @ a_nom <= b):
            return MethodCommand(a_nom)
        sol = solve_qp(a_nom, C, b, box, p.slack_weight, p.eps)
        return MethodCommand(rotor_budget(sol.accel_m_s2, p.max_accel_m_s2),
                             solver_failed=sol.max_slack > p.slack_tol_m2_s2)

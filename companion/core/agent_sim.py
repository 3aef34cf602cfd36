"""Fully actuated SE(3) agents (the paper's exact plant) flying the decentralized law.

Pure numpy, in-process, no I/O: for checking the theory (V_dot <= 0, convergence, no
collision) and for the GP-compensation test. Several independent "worlds" of the same
size can be simulated in one vectorized batch (e.g. 100 random 7-agent swaps at once);
agents only see the other agents of their own world, and each agent's control uses only
its own state, its own target and its neighbours' positions and velocities.

Plant (paper eq. (1) = Newton-Euler in the body frame, DESIGN section 4), per agent:
    R_dot = R hat(Omega), q_dot = R v,
    xi_dot = u + II# ad*_xi(II xi) + g_body + a_uk(t, R, q, Omega, v),   g_body = (0, R^T (0, 0, g0)),
with ad* and II from se3 (the Euler-Poincare form), not the law's control.coriolis /
control.gravity_body, so that a sign error there cannot cancel (tests pin both to closed forms),
i.e. J Omega_dot = J Omega x Omega + J u_rot + ..., m v_dot = m v x Omega + m u_lin + m R^T g0 e_z + ...
with u and a_uk accelerations (rad/s^2, m/s^2, body, order (rotation, translation)).
A disturbance given as a wrench w (N m, N) converts with ``se3.inertia_sharp(J, m, w)``.

Integrator: RKMK4 (Runge-Kutta-Munthe-Kaas, order 4) on SO(3) x R^9: within a step
R = R_n exp(hat(eta)), eta_dot = J_r(eta)^-1 Omega (se3.so3_right_jacobian_inv), classical
RK4 on (eta, q, Omega, v); R stays exactly orthonormal. The control is evaluated either at
every RK stage (``hold_control=False``: the continuous-time law, for the Lyapunov check) or
once per step and held (zero-order hold, like a 50 Hz companion).

API
---
``SwarmState(t_s, R (N,3,3), q_ned (N,3), omega_frd (N,3), v_frd (N,3))`` frozen.
``Targets(R_d (N,3,3), q_d (N,3), vel_ned=None, acc_ned=None)``: set point, or a moving
    reference sample with feed-forward (companion.core.reference).
``SwarmSim(nav, ctrl, n_worlds, n_agents, disturbance=None, hold_control=True)``
    ``.neighbours(state) -> (nbr_pos (N,n,3), nbr_vel (N,n,3))`` (n = n_agents - 1)
    ``.control(state, targets, mu_gp=None) -> ControlOutput``
    ``.xi_dot(state, u) -> (N,6)`` exact plant acceleration (for GP targets)
    ``.step(state, targets, dt_s, mu_gp=None) -> (SwarmState, ControlOutput)``
``settle_time(t_s (T,), ok (T, ...)) -> float``: first sample time from which ``ok`` holds
    everywhere until the end (inf if it does not hold at the end).
``time_bound_s(nav, ctrl, hop_s, path_m, detour_m, tol_m) -> float``: a derived upper bound
    on when an agent of the law is at rest at its target (see its docstring).
``rkmk4_step(state, accel_fn, dt_s) -> SwarmState``: the bare integrator,
    accel_fn(t_s, R, q_ned, omega_frd, v_frd) -> xi_dot (N,6).
``simulate(sim, state0, target_fn, duration_s, dt_s, mu_gp_fn=None) -> Trajectory``
    target_fn(t_s) -> Targets; mu_gp_fn(state) -> (N,6) or None.
Disturbance callback: ``disturbance(t_s, R, q_ned, omega_frd, v_frd) -> (N,6)`` body
acceleration (rad/s^2, m/s^2) added to the plant, unknown to the law.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from companion.core import control as ctl
from companion.core import navfn, se3

Disturbance = Callable[[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class SwarmState:
    """States of N agents: t [s], R body->NED, q NED [m], Omega FRD [rad/s], v FRD [m/s]."""

    t_s: float
    R: np.ndarray
    q_ned: np.ndarray
    omega_frd: np.ndarray
    v_frd: np.ndarray

    @property
    def vel_ned(self) -> np.ndarray:
        """q_dot = R v [m/s]."""
        return np.einsum("nij,nj->ni", self.R, self.v_frd)


@dataclass(frozen=True)
class Targets:
    """Per-agent target pose, optionally with reference velocity/acceleration (NED)."""

    R_d: np.ndarray
    q_d: np.ndarray
    vel_ned: np.ndarray | None = None
    acc_ned: np.ndarray | None = None


@dataclass(frozen=True)
class Trajectory:
    """Recorded samples (T,...) of :func:`simulate`."""

    t_s: np.ndarray  # (T,)
    q_ned: np.ndarray  # (T,N,3)
    R: np.ndarray  # (T,N,3,3)
    omega_frd: np.ndarray  # (T,N,3)
    v_frd: np.ndarray  # (T,N,3)
    psi: np.ndarray  # (T,N)
    G: np.ndarray  # (T,N)
    u: np.ndarray  # (T,N,6)
    theta_deficit: np.ndarray  # (T,N)
    tiebreak_power: np.ndarray  # (T,N) [W]
    min_sep_m: np.ndarray  # (T, n_worlds) smallest pairwise distance per world


class SwarmSim:
    """Vectorized fully actuated agents in ``n_worlds`` independent worlds of ``n_agents``."""

    def __init__(self, nav: navfn.NavParams, ctrl: ctl.ControlParams, n_worlds: int = 1, n_agents: int = 1,
                 disturbance: Disturbance | None = None, hold_control: bool = True) -> None:
        self.nav, self.ctrl = nav, ctrl
        self.n_worlds, self.n_agents = n_worlds, n_agents
        self.N = n_worlds * n_agents
        self.disturbance = disturbance
        self.hold_control = hold_control
        self._J = np.diag(ctrl.inertia_kg_m2)
        base = np.arange(self.N).reshape(n_worlds, n_agents)
        others = np.array([[j for j in range(n_agents) if j != i] for i in range(n_agents)], dtype=int)
        self._nbr_idx = (base[:, others]).reshape(self.N, max(n_agents - 1, 0))

    def neighbours(self, state: SwarmState) -> tuple[np.ndarray, np.ndarray]:
        """Neighbour positions and NED velocities (N, n_agents - 1, 3) of every agent."""
        return state.q_ned[self._nbr_idx], state.vel_ned[self._nbr_idx]

    def control(self, state: SwarmState, targets: Targets, mu_gp: np.ndarray | None = None) -> ctl.ControlOutput:
        """The decentralized law for every agent (each from its own neighbours)."""
        nbr_pos, nbr_vel = self.neighbours(state)
        return ctl.control_law(state.R, state.q_ned, state.omega_frd, state.v_frd, targets.R_d, targets.q_d,
                               nbr_pos, nbr_vel, self.nav, self.ctrl, mu_gp=mu_gp,
                               ref_vel_ned=targets.vel_ned, ref_acc_ned=targets.acc_ned)

    def _accel(self, t: float, R, q, omega, v, u) -> np.ndarray:
        # The plant's own terms, written apart from the law's (control.coriolis and
        # control.gravity_body) so that a sign error cannot cancel between the two: paper
        # eq. (1) in its Euler-Poincare form II# ad*_xi(II xi) through se3, and gravity
        # R^T (0, 0, g) as the NED down axis seen in the body frame.
        xi = np.concatenate([omega, v], axis=-1)
        ep = se3.inertia_sharp(self._J, self.ctrl.mass_kg, se3.ad_star(xi, se3.inertia_map(self._J, self.ctrl.mass_kg, xi)))
        g_body = np.einsum("nji,j->ni", R, np.array([0.0, 0.0, self.ctrl.gravity_m_s2]))
        a = u + ep + np.concatenate([np.zeros_like(g_body), g_body], axis=-1)
        if self.disturbance is not None:
            a = a + self.disturbance(t, R, q, omega, v)
        return a

    def xi_dot(self, state: SwarmState, u: np.ndarray) -> np.ndarray:
        """Exact plant acceleration xi_dot (N,6) at ``state`` under command ``u``."""
        return self._accel(state.t_s, state.R, state.q_ned, state.omega_frd, state.v_frd, u)

    def step(self, state: SwarmState, targets: Targets, dt_s: float,
             mu_gp: np.ndarray | None = None) -> tuple[SwarmState, ctl.ControlOutput]:
        """One RKMK4 step; returns the new state and the control output at the step start."""
        out0 = self.control(state, targets, mu_gp)

        def accel(t, R, q, om, v):
            if self.hold_control:
                u = out0.u
            else:
                u = self.control(SwarmState(t, R, q, om, v), targets, mu_gp).u
            return self._accel(t, R, q, om, v, u)

        return rkmk4_step(state, accel, dt_s), out0


AccelFn = Callable[[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def rkmk4_step(state: SwarmState, accel: AccelFn, dt_s: float) -> SwarmState:
    """RKMK4 step of R_dot = R hat(Omega), q_dot = R v, xi_dot = accel(t, R, q, Omega, v).

    R = R_n exp(hat(eta)) inside the step, eta_dot = J_r(eta)^-1 Omega, classical RK4 on
    (eta, q, Omega, v) (module docstring).
    """
    R0 = state.R

    def deriv(t, eta, q, om, v):
        R = R0 @ se3.so3_exp(eta)
        a = accel(t, R, q, om, v)
        eta_dot = np.einsum("nij,nj->ni", se3.so3_right_jacobian_inv(eta), om)
        return eta_dot, np.einsum("nij,nj->ni", R, v), a[:, :3], a[:, 3:]

    y0 = (np.zeros_like(state.q_ned), state.q_ned, state.omega_frd, state.v_frd)
    h = dt_s
    t0 = state.t_s
    k1 = deriv(t0, *y0)
    k2 = deriv(t0 + h / 2, *[y + h / 2 * k for y, k in zip(y0, k1)])
    k3 = deriv(t0 + h / 2, *[y + h / 2 * k for y, k in zip(y0, k2)])
    k4 = deriv(t0 + h, *[y + h * k for y, k in zip(y0, k3)])
    y1 = [y + h / 6 * (a + 2 * b + 2 * c + d) for y, a, b, c, d in zip(y0, k1, k2, k3, k4)]
    return SwarmState(t0 + h, R0 @ se3.so3_exp(y1[0]), y1[1], y1[2], y1[3])


def min_separation(sim: SwarmSim, q_ned: np.ndarray) -> np.ndarray:
    """Smallest pairwise distance [m] in each world, shape (n_worlds,)."""
    P = q_ned.reshape(sim.n_worlds, sim.n_agents, 3)
    d = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=-1)
    d[:, np.arange(sim.n_agents), np.arange(sim.n_agents)] = np.inf
    return d.min(axis=(1, 2))


def simulate(sim: SwarmSim, state0: SwarmState, target_fn: Callable[[float], Targets], duration_s: float,
             dt_s: float, mu_gp_fn: Callable[[SwarmState], np.ndarray | None] | None = None) -> Trajectory:
    """Fly ``duration_s`` in steps of ``dt_s``; records every step (control at step start)."""
    n_steps = int(round(duration_s / dt_s))
    rec: dict[str, list] = {k: [] for k in ("t", "q", "R", "om", "v", "psi", "G", "u", "defc", "tbp", "sep")}
    state = state0
    for _ in range(n_steps):
        mu = None if mu_gp_fn is None else mu_gp_fn(state)
        new, out = sim.step(state, target_fn(state.t_s), dt_s, mu)
        rec["t"].append(state.t_s)
        rec["q"].append(state.q_ned)
        rec["R"].append(state.R)
        rec["om"].append(state.omega_frd)
        rec["v"].append(state.v_frd)
        rec["psi"].append(out.nav.psi)
        rec["G"].append(out.nav.G)
        rec["u"].append(out.u)
        rec["defc"].append(out.theta_deficit)
        rec["tbp"].append(out.tiebreak_power)
        rec["sep"].append(min_separation(sim, state.q_ned))
        state = new
    return Trajectory(np.array(rec["t"]), np.array(rec["q"]), np.array(rec["R"]), np.array(rec["om"]),
                      np.array(rec["v"]), np.array(rec["psi"]), np.array(rec["G"]), np.array(rec["u"]),
                      np.array(rec["defc"]), np.array(rec["tbp"]), np.array(rec["sep"]))


def rest_state(q_ned: np.ndarray, R: np.ndarray | None = None, t_s: float = 0.0) -> SwarmState:
    """Agents at rest at positions q_ned (N,3), attitude R (N,3,3) or identity."""
    q_ned = np.asarray(q_ned, dtype=float)
    N = q_ned.shape[0]
    R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy() if R is None else np.asarray(R, dtype=float)
    return SwarmState(t_s, R, q_ned.copy(), np.zeros((N, 3)), np.zeros((N, 3)))


def settle_time(t_s: np.ndarray, ok: np.ndarray) -> float:
    """First time of ``t_s`` (T,) from which ``ok`` (T, ...) is true at every later sample
    (all trailing entries at once); inf if it is false at the last sample."""
    a = np.asarray(ok, dtype=bool).reshape(len(t_s), -1).all(axis=1)
    if not a[-1]:
        return float("inf")
    bad = np.flatnonzero(~a)
    return float(t_s[0] if bad.size == 0 else t_s[bad[-1] + 1])


def time_bound_s(nav: navfn.NavParams, ctrl: ctl.ControlParams, hop_s: float, path_m: float, detour_m: float,
                 tol_m: float) -> float:
    """Upper bound [s] on when an agent flying the law reaches tol_m of its target.

    T = hop_s + (path_m + detour_m)/v + 2 ln(c/tol_m)/d_lin, with c = ``carrot_m`` and
    v = min(v_c, v_s), the slower of
      v_c = K (2c/l^2)/(1 + c^2/l^2)^2/(m d_lin), the terminal speed of
            m v_dot = -K dpsi/dq - m d_lin v with k = 1, G = 1 and the carrot saturated
            (gamma = c^2/l^2): progress in free space once the reference has stopped;
      v_s = kappa (1 - X)/d_lin, the tie-break's terminal slide speed at G = X, the level
            at which crowds stall (control module docstring): progress around neighbours.
    The last term is the envelope of the linear approach from c to tol_m near the goal
    (decay rate d_lin/2; underdamped for the defaults, w_n^2 = 2K/(m l^2) > d_lin^2/4).
    Assumptions, stated: the agent covers at most its straight path plus ``detour_m`` after
    the reference stops, never slower than v. Not a theorem: a check that a run did not
    deadlock (a deadlocked agent makes no progress and fails it).
    """
    c, l, K = ctrl.carrot_m, nav.length_m, ctrl.gain_K
    v_c = K * (2.0 * c / l**2) / (1.0 + c**2 / l**2) ** 2 / (ctrl.mass_kg * ctrl.damping_lin_1_s)
    v_s = ctrl.tiebreak_m_s2 * (1.0 - nav.x_threshold) / ctrl.damping_lin_1_s if ctrl.tiebreak_m_s2 > 0 else v_c
    v = min(v_c, v_s)
    return hop_s + (path_m + detour_m) / v + 2.0 * np.log(c / tol_m) / ctrl.damping_lin_1_s

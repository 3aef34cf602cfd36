"""The decentralized control law of Theorems 1-2 at acceleration level (pure numpy).

Everything here is in se(3) as an ACCELERATION, body frame, order (rotation,
translation): rad/s^2 and m/s^2 (PAPER_NOTES 10: the paper mixes wrenches and
accelerations; we pick accelerations everywhere). A wrench is II u.

Plant (paper eq. (1), with gravity and an unknown term added):
    xi_dot = u + II# ad*_xi(II xi) + g_body + f_uk,     g_body = (0, R^T (0, 0, g0))  (NED, z down)
Law, per agent i (Theorem 2 with our regularizations):
    u = -II#(K dpsi) + sat(xi theta) - D (xi - xi_ref) + xi_ref_dot - II# ad*_xi(II xi)
        + a_tb - g_body - mu_GP,                       then actuator saturation
  - dpsi: left-trivialized differential of psi_i (companion.core.navfn), K = ``gain_K``.
  - theta = -c |dpsi/dt| / max(tanh(<<xi, xi>>_II), eps) (paper Theorem 1; c > K checked).
    The paper's theta is singular at xi = 0 (PAPER_NOTES 8); the floor eps and the
    saturation of |xi theta| per block (``theta_max_*``) make it bounded. Consequence,
    stated as measured by ``ControlOutput.theta_deficit``: with the floor the theorem's
    inequality K psi_t + theta <<xi, xi>> <= 0 fails only while <<xi, xi>> < eps K / c
    (or while the saturation is active), by at most K |psi_t|: practical, not asymptotic,
    stability.
  - F_d xi = -D xi with D = diag(d_rot I3, d_lin I3): <<F_d xi, xi>>_II < 0 for xi != 0.
  - xi_ref: zero in set-point mode (the theorems). In moving-reference mode
    (companion.core.reference) xi_ref = s (0, R^T v_cmd) and xi_ref_dot = s (0, R^T a_ref -
    Omega x R^T v_ref), the body-frame derivative of R^T v_ref along the motion, so that
    the agent flies the reference with feed-forward. Also in this mode the target of gamma
    is the carrot q_d' = q + sat(q_d - q, ``carrot_m``) (the point of the reference at most
    carrot_m away), so that an agent held back by its neighbours is still pulled with the
    near-goal stiffness rather than the weak far-field one (PAPER_NOTES 4: stalls).
    The yield s = prod_j S((d_ca,j - r_i - r_j)/``yield_margin_m``) (C^1 smoothstep S),
    d_ca,j the smallest distance to neighbour j over the next ``yield_horizon_s`` if both
    kept their velocities (the current distance if they are parting): s = 1 while every
    neighbour will stay clear by the margin, 0 for a neighbour about to come within
    r_i + r_j, and there the law is the theorems' set-point law again (absolute damping, no
    feed-forward), which is what stops two fast agents in time. Why predicted, not G: the
    first form, s = S((G_rel - X)/(1 - X)), yielded for any neighbour inside d_c; on the
    paper's mission the seven hop side by side 7-10 m apart (G_rel ~ 0.2-0.7) and lost
    their feed-forward on every hop, and the UAV landing at q7 fell 15-21 m behind its
    8 s hop (63 % of hops on time, mission fly seed 1). Horizon 1 s and margin 2 m: with
    1 s and 1.5 m eight agents crossing through one point came within 1.39 m of each other
    (test_crowd_crossings, seeds 2-4; 1.99 m now); a 2 s horizon yielded so early at the
    q7 head-on that the landing UAV caught up late and met the ground at up to 6.8 m/s
    sideways (mission fly seed 1, report.json touchdowns; now at most 1.9 m/s).
    v_cmd = sat(v_ref + sat(k_c (q_d - q), ``catchup_max_m_s``), max(``max_speed_m_s``, |v_ref|)):
    the damping pulls towards the reference POINT as well as its velocity (k_c =
    ``catchup_gain_1_s``). Without it an agent that fell behind (an evasion) closes the gap
    only at the terminal speed of the carrot's attraction against D, K |dpsi|/(m d_lin)
    ~ 2.6 m/s, and arrives after the next hop departs. Near the target it adds D k_c to
    the translational stiffness (2 K/(l^2 m) = 3.4 s^-2 -> 4.7 s^-2, damping ratio
    d_lin / (2 sqrt(4.7)) = 0.58). The descent part of v_cmd is at most
    ``land_speed_m_s`` a + ``descent_slope_1_s`` h at height h above ``ground_ned_z_m``, so
    an agent catching up towards a target on the ground does not arrive diving; a =
    max(0, 1 - e_h/``land_align_m``) with e_h the horizontal distance to the reference point,
    so an agent still off its landing point sinks only as e^(-t) towards the ground and
    puts down once above it, as PX4's land mode holds position while descending. (Without a,
    on the paper's mission with its northward gust the UAVs landing at q7 after the head-on
    touched down still moving, 0.8-1.4 m past the point, and 14 of 147 hops missed it by
    more than 1 m in SITL seed 1.)
    Both are multiplied by s: they vanish where the theorems' law takes over.
  - a_tb: deliberate tie-break for symmetric encounters (PAPER_NOTES 7: the collinear
    head-on sits on a saddle; a crowd can also deadlock), a "keep right" lateral
    acceleration on the translational block,
        a_tb = kappa (1 - G_rel) S((|e| - r_in)/(r_out - r_in)) R^T (e_down x n),
        e = q_d - q (q_d the carrot in reference mode),  n = e/|e|,
    kappa = ``tiebreak_m_s2``, r_in = ``tiebreak_inner_m``, r_out = ``tiebreak_outer_m``, S the
    C^1 smoothstep: each agent slides to its own right of the line to its target (seen from
    above, NED down), so a head-on pair passes right-to-right and a jam turns into a
    roundabout. It vanishes in free space (G = 1), when the target is straight above or
    below, and within r_in of the target.
    Why the distance fade: without it a_tb never vanishes at a target inside d_c of a
    neighbour (1 - G_rel > 0 there) and pushes tangentially around the target, its direction
    flipping with n as the agent crosses it: two agents swapping to targets 5 m apart still
    circled 0.1-0.34 m from them at up to 0.86 m/s after 60 s (~ kappa (1 - G)/d_lin). With the fade the
    law within r_in of the target is Theorem 1's law (the feed-forward vanishes once the
    reference is at rest), so V does not increase there and the agent comes to rest AT g_d.
    Why r_out = 2 m is enough: the stalls the tie-break is for have the blocking neighbour
    between the agent and its target; a neighbour at rest at its own target then keeps the
    agent at least r_i + r_j + (target spacing, >= 4 m for G > X = 0.3; 3 m at X = 0.1)
    from its target, beyond r_out.
    Why not gate it on closing speed: a static deadlock has no relative velocity, so such a
    gate switches the tie-break off exactly where it is needed. What deadlocks a crossing
    with the tie-break off (measured, six agents on a 6 m circle swapping through the
    centre) is geometry, not the carrot or the reference: a ring contracting to its centre
    closes every pairwise distance at once, and psi = gamma/(gamma + G) balances where
    |grad log G| = 2/|e| along the radius; with the 4 m carrot that is where G reaches X
    (ring radius 5.4 m, G = 0.299, f switching on), in set-point mode (|e| ~ 13 m) at 7.05 m,
    with an 8 m carrot at 6.5 m; the reference's yield s is already 0 there. Only a motion
    across the radius lets the agents pass, which is what a_tb gives.
    In reference mode the weight is max(1 - G_rel, 1 - s_tb), s_tb the yield's clearance
    over ``tiebreak_horizon_s`` (3 s, longer than the yield's 1 s): a head-on pair closing
    at 12 m/s starts sliding ~36 m apart, where a lateral 1.5 m costs 0.3 m/s^2 and no
    braking, instead of inside d_c, where it takes the full kappa and the yield stops them.
    Side rule (reference mode): keep-right is only a convention, and a pair that arrives
    already offset the other way (one displaced by an earlier evasion) is pushed through
    each other by it (measured: 1.08 m at the paper's q7). So the lateral direction is
    multiplied by g = 1 - w (1 - clip((m + b)/b, -1, 1)), m = -d_ca . lateral the side on
    which the most critical neighbour (smallest clearance factor) will pass (> 0: on the
    left, keep right), b = ``tiebreak_side_bias_m``, w = S(closing speed /
    ``tiebreak_side_closing_m_s``): an approaching neighbour that will pass clearly on the
    right (m < -2 b) makes the agent keep LEFT. For a head-on pair both get the same g (m
    changes sign with the lateral), so they always part; without closing speed (a static
    jam) w = 0 and the roundabout above is kept.
    Its power m a_tb . v <= m kappa (1 - G)|v| is the one term that can raise V; set
    kappa = 0 to recover Theorem 1 exactly (the Lyapunov tests do both).
  - theta uses max(psi_t, 0) (``theta_one_sided``): the theorem needs K psi_t + theta
    <<xi, xi>> <= 0, which psi_t <= 0 meets with theta = 0; |psi_t| braked the agent (up
    to ``theta_max_m_s2``) also while its neighbours' motion LOWERED psi, e.g. when they
    fly away from it.
  - mu_GP: the GP's predicted residual acceleration (6-vector, same units/frame), optional.
  - gravity is known dynamics and is compensated explicitly (DESIGN section 4).
  - Actuator saturation: |u_rot| <= ``max_ang_accel_rad_s2``; the translational block is
    scaled (gravity compensation kept first) so that |u_lin| <= ``max_lin_accel_m_s2``.

GP target (what core-gp learns, PAPER_NOTES 10): the residual acceleration
    y = xi_dot - II# ad*_xi(II xi) - u - g_body        (= f_uk exactly for this plant),
see :func:`gp_target`; the law takes mu_GP as an argument and does not import the GP.

Public API
----------
``control_law(R, q, omega, v, R_d, q_d, nbr_pos, nbr_vel, nav, ctrl, mu_gp=None,
             ref_vel_ned=None, ref_acc_ned=None, nbr_valid=None, nbr_radius_m=None) -> ControlOutput``
    batched over N agents: R (N,3,3), q/omega/v/q_d (N,3), R_d (N,3,3), nbr_pos and
    nbr_vel (N,n,3) NED; returns body accelerations ``u`` (N,6).
``gp_target(R, omega, v, xi_dot, u, ctrl) -> (N,6)``.
``lyapunov(psi, omega, v, ctrl) -> V``  (Theorem 1: V = sum K psi + 1/2 <<xi, xi>>).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.core import navfn, se3
from companion.core.camera import camera_target_margin
from companion.units import G0_M_S2


class ControlParamsError(ValueError):
    """Inconsistent control-law parameters."""


@dataclass(frozen=True)
class ControlParams:
    """Control-law parameters (units in names; sources in comments)."""

    mass_kg: float = 1.3  # paper section V
    inertia_kg_m2: tuple[float, float, float] = (0.02, 0.02, 0.04)  # paper section V, diagonal J
    gain_K: float = 80.0  # K_i [J per unit psi]: barrier height > 1/2 m v^2 at the paper's 7.9 m/s hop (40 J)
    theta_c: float = 100.0  # c > max K_i (paper Theorem 1)
    theta_floor: float = 0.05  # eps: floor of tanh(<<xi, xi>>) (PAPER_NOTES 8)
    theta_max_rad_s2: float = 5.0  # saturation of the rotational block of xi theta
    theta_max_m_s2: float = 3.0  # saturation of the translational block of xi theta
    damping_rot_1_s: float = 15.0  # d_rot of D (F_d = -D), ~critical for attitude w_n ~ 7.3 rad/s
    damping_lin_1_s: float = 2.5  # d_lin of D: zeta ~ 0.7 for w_n ~ 1.85 rad/s
    max_ang_accel_rad_s2: float = 60.0  # actuator limit, rotational
    max_lin_accel_m_s2: float = 20.0  # actuator limit incl. gravity (~2 g thrust-to-weight)
    gravity_m_s2: float = G0_M_S2  # known dynamics, compensated (0 disables)
    tiebreak_m_s2: float = 4.0  # kappa of the keep-right tie-break (PAPER_NOTES 7); 0 = off
    carrot_m: float = 4.0  # reference mode: gamma's target at most this far (~ length_m)
    tiebreak_inner_m: float = 0.5  # a_tb = 0 within this distance of gamma's target (module docstring)
    tiebreak_outer_m: float = 2.0  # a_tb at full strength beyond it; < r_i + r_j + the smallest target spacing
    yield_horizon_s: float = 1.0  # reference mode: closest approach predicted this far ahead (module docstring)
    tiebreak_horizon_s: float = 3.0  # reference mode: a_tb also from the closest approach this far ahead
    tiebreak_side_bias_m: float = 0.3  # reference mode: keep left once the neighbour passes > 2x this on the right
    tiebreak_side_closing_m_s: float = 0.5  # ... and closes at least this fast (static jams keep right)
    catchup_gain_1_s: float = 0.5  # reference mode: damping towards v_ref + sat(k (p_ref - q), catchup_max_m_s)
    catchup_max_m_s: float = 4.0
    max_speed_m_s: float = 8.0  # reference mode: |v_ref + catch-up| cap (the airframe's max_speed_m_s)
    ground_ned_z_m: float | None = 0.0  # reference mode: the ground plane (mission frame, z = 0 at the origin)
    land_speed_m_s: float = 0.7  # ... commanded descent at most this + descent_slope_1_s x height (PX4 MPC_LAND_SPEED)
    descent_slope_1_s: float = 1.0
    land_align_m: float = 1.0  # ... the land_speed part only while the reference is within this horizontally
    yield_margin_m: float = 2.0  # full feed-forward once every predicted closest approach is r_i + r_j + this
    theta_one_sided: bool = True  # theta from max(psi_t, 0) instead of |psi_t| (module docstring)

    def __post_init__(self) -> None:
        if self.theta_c <= self.gain_K:
            raise ControlParamsError(f"theta_c must exceed gain_K (Theorem 1): {self.theta_c} <= {self.gain_K}")
        if min(self.inertia_kg_m2) <= 0 or self.mass_kg <= 0 or self.gain_K <= 0:
            raise ControlParamsError("mass, inertia and gain_K must be positive")
        if self.damping_rot_1_s <= 0 or self.damping_lin_1_s <= 0 or self.theta_floor <= 0:
            raise ControlParamsError("damping and theta_floor must be positive")
        if self.carrot_m <= 0 or self.tiebreak_m_s2 < 0:
            raise ControlParamsError("need carrot_m > 0 and tiebreak_m_s2 >= 0")
        if not 0.0 <= self.tiebreak_inner_m < self.tiebreak_outer_m:
            raise ControlParamsError("need 0 <= tiebreak_inner_m < tiebreak_outer_m")
        if self.yield_horizon_s < 0 or self.yield_margin_m <= 0:
            raise ControlParamsError("need yield_horizon_s >= 0 and yield_margin_m > 0")
        if self.max_lin_accel_m_s2 <= self.gravity_m_s2:
            raise ControlParamsError("max_lin_accel_m_s2 must exceed gravity")

    @property
    def J(self) -> np.ndarray:
        """Inertia matrix [kg m^2]."""
        return np.diag(self.inertia_kg_m2)

    @property
    def inv_inertia_6(self) -> np.ndarray:
        """Diagonal of II# = diag(J^-1, I3/m) [1/(kg m^2), 1/kg]."""
        return 1.0 / np.array(list(self.inertia_kg_m2) + [self.mass_kg] * 3)


@dataclass(frozen=True)
class ControlOutput:
    """Result of :func:`control_law` for N agents."""

    u: np.ndarray  # (N,6) commanded body acceleration (rad/s^2, m/s^2), incl. gravity compensation
    nav: navfn.NavEval  # potential and gradients used
    psi_t: np.ndarray  # (N,) dpsi/dt from neighbour velocities
    theta: np.ndarray  # (N,) regularized theta
    theta_deficit: np.ndarray  # (N,) max(0, K psi_t + <<sat(xi theta), xi>>) [W]: V_dot slack
    saturated: np.ndarray  # (N,) actuator saturation active
    tiebreak_power: np.ndarray  # (N,) m a_tb . v [W]: the tie-break's contribution to V_dot


def _sat_block(x: np.ndarray, limit: float) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return np.where(n > limit, x * (limit / np.maximum(n, limit)), x)


def _smoothstep(t: np.ndarray) -> np.ndarray:
    tc = np.clip(t, 0.0, 1.0)
    return tc * tc * (3.0 - 2.0 * tc)


def gravity_body(R: np.ndarray, ctrl: ControlParams) -> np.ndarray:
    """(0, R^T (0, 0, g0)): gravity as a body acceleration in se(3), NED z down."""
    gb = ctrl.gravity_m_s2 * np.swapaxes(R, -1, -2)[..., :, 2]
    return np.concatenate([np.zeros_like(gb), gb], axis=-1)


def coriolis(omega: np.ndarray, v: np.ndarray, ctrl: ControlParams) -> np.ndarray:
    """II# ad*_xi(II xi) = (J^-1 (J Omega x Omega), v x Omega)."""
    Jd = np.asarray(ctrl.inertia_kg_m2)
    rot = se3.cross(Jd * omega, omega) / Jd
    return np.concatenate([rot, se3.cross(v, omega)], axis=-1)


def kinetic(omega: np.ndarray, v: np.ndarray, ctrl: ControlParams) -> np.ndarray:
    """<<xi, xi>>_II = Omega^T J Omega + m |v|^2 (twice the kinetic energy) [J]."""
    Jd = np.asarray(ctrl.inertia_kg_m2)
    return np.sum(Jd * omega * omega, axis=-1) + ctrl.mass_kg * np.sum(v * v, axis=-1)


def lyapunov(psi: np.ndarray, omega: np.ndarray, v: np.ndarray, ctrl: ControlParams) -> np.ndarray:
    """V = sum_i (K psi_i + 1/2 <<xi_i, xi_i>>) over the last axis (paper Theorem 1, notes 12)."""
    return np.sum(ctrl.gain_K * psi + 0.5 * kinetic(omega, v, ctrl), axis=-1)


def gp_target(R: np.ndarray, omega: np.ndarray, v: np.ndarray, xi_dot: np.ndarray, u: np.ndarray,
              ctrl: ControlParams) -> np.ndarray:
    """GP training target y = xi_dot - II# ad*_xi(II xi) - u - g_body (rad/s^2, m/s^2, body)."""
    return xi_dot - coriolis(omega, v, ctrl) - u - gravity_body(R, ctrl)


def closest_approach(q: np.ndarray, vel_ned: np.ndarray, nbr_pos: np.ndarray, nbr_vel: np.ndarray,
                     horizon_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(N,n,3) offset to each neighbour at the closest approach within ``horizon_s`` on
    straight-line motion (the current offset if receding), and (N,n) closing speed [m/s]."""
    dp = np.asarray(nbr_pos, dtype=float) - q[:, None, :]
    dv = np.asarray(nbr_vel, dtype=float) - vel_ned[:, None, :]
    vv = np.sum(dv * dv, axis=-1)
    along = -np.sum(dp * dv, axis=-1)
    t_ca = np.clip(along / np.maximum(vv, 1e-12), 0.0, horizon_s)
    closing = along / np.maximum(np.linalg.norm(dp, axis=-1), 1e-9)
    return dp + dv * t_ca[..., None], closing


def _clearance_factors(d_ca: np.ndarray, nav: navfn.NavParams, ctrl: ControlParams, nbr_valid: np.ndarray | None,
                       nbr_radius_m: np.ndarray | None) -> np.ndarray:
    r_j = nav.radius_m if nbr_radius_m is None else np.asarray(nbr_radius_m, dtype=float)
    sig = _smoothstep((np.linalg.norm(d_ca, axis=-1) - (nav.radius_m + r_j)) / ctrl.yield_margin_m)
    if nbr_valid is not None:
        sig = np.where(np.asarray(nbr_valid, dtype=bool), sig, 1.0)
    return sig


def approach_clearance(q: np.ndarray, vel_ned: np.ndarray, nbr_pos: np.ndarray, nbr_vel: np.ndarray,
                       nav: navfn.NavParams, ctrl: ControlParams, nbr_valid: np.ndarray | None = None,
                       nbr_radius_m: np.ndarray | None = None, horizon_s: float | None = None) -> np.ndarray:
    """(N,) s in [0, 1]: prod_j S((d_ca,j - r_ij)/``yield_margin_m``), d_ca,j the smallest distance
    to neighbour j over the next ``yield_horizon_s`` on straight-line motion (now, if receding)."""
    if np.asarray(nbr_pos).shape[1] == 0:
        return np.ones(len(q))
    h = ctrl.yield_horizon_s if horizon_s is None else horizon_s
    d_ca, _ = closest_approach(q, vel_ned, nbr_pos, nbr_vel, h)
    return np.prod(_clearance_factors(d_ca, nav, ctrl, nbr_valid, nbr_radius_m), axis=-1)


def tiebreak_side(lateral_ned: np.ndarray, d_ca: np.ndarray, closing: np.ndarray, clearance: np.ndarray,
                  ctrl: ControlParams) -> np.ndarray:
    """(N,) g in [-1, 1], the side of the keep-right tie-break: +1 keeps right; -1 keeps left
    when the most critical approaching neighbour (smallest clearance factor) will pass clearly
    on the agent's right (module docstring). ``d_ca``, ``closing`` from :func:`closest_approach`
    over ``tiebreak_horizon_s``, ``clearance`` their factors S((|d_ca| - r_ij)/margin) (N, n)."""
    k = np.argmin(clearance, axis=-1)
    rows = np.arange(len(lateral_ned))
    miss = -np.sum(d_ca[rows, k] * lateral_ned, axis=-1)  # > 0: the neighbour passes on the left
    g_raw = np.clip((miss + ctrl.tiebreak_side_bias_m) / ctrl.tiebreak_side_bias_m, -1.0, 1.0)
    w = _smoothstep(closing[rows, k] / ctrl.tiebreak_side_closing_m_s)
    return 1.0 - w * (1.0 - g_raw)


def _scale_to_budget(a: np.ndarray, g: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """Largest s in [0, 1] with |s a + g| <= limit (|g| < limit), applied to a."""
    aa = np.sum(a * a, axis=-1)
    ag = np.sum(a * g, axis=-1)
    gg = np.sum(g * g, axis=-1)
    over = np.sum((a + g) ** 2, axis=-1) > limit**2
    disc = np.maximum(ag**2 - aa * (gg - limit**2), 0.0)
    s = np.where(over, (-ag + np.sqrt(disc)) / np.maximum(aa, 1e-300), 1.0)
    return a * np.clip(s, 0.0, 1.0)[..., None], over


def control_law(R: np.ndarray, q: np.ndarray, omega: np.ndarray, v: np.ndarray, R_d: np.ndarray,
                q_d: np.ndarray, nbr_pos: np.ndarray, nbr_vel: np.ndarray, nav: navfn.NavParams,
                ctrl: ControlParams, mu_gp: np.ndarray | None = None, ref_vel_ned: np.ndarray | None = None,
                ref_acc_ned: np.ndarray | None = None, nbr_valid: np.ndarray | None = None,
                nbr_radius_m: np.ndarray | None = None) -> ControlOutput:
    """u_i of the module docstring for N agents (body accelerations, (rotation, translation))."""
    R = np.asarray(R, dtype=float)
    omega = np.asarray(omega, dtype=float)
    v = np.asarray(v, dtype=float)
    q = np.asarray(q, dtype=float)
    q_d = np.asarray(q_d, dtype=float)
    q_ref = q_d
    if ref_vel_ned is not None:
        e = q_d - q
        ne = np.linalg.norm(e, axis=-1, keepdims=True)
        q_d = q + e * np.minimum(1.0, ctrl.carrot_m / np.maximum(ne, 1e-300))
    band = None
    if ref_vel_ned is not None and nav.camera is not None:
        band = camera_target_margin(np.linalg.norm(np.asarray(ref_vel_ned, dtype=float), axis=-1), nav.camera)
    ev = navfn.evaluate(R, q, R_d, q_d, nbr_pos, nav, nbr_valid, nbr_radius_m, band)
    if nbr_valid is not None:
        nbr_vel = np.where(np.asarray(nbr_valid, dtype=bool)[..., None], nbr_vel, 0.0)
    psi_t = navfn.dpsi_dt(ev, nbr_vel)
    m = ctrl.mass_kg
    xi = np.concatenate([omega, v], axis=-1)
    x = kinetic(omega, v, ctrl)
    rise = np.maximum(psi_t, 0.0) if ctrl.theta_one_sided else np.abs(psi_t)
    theta = -ctrl.theta_c * rise / np.maximum(np.tanh(x), ctrl.theta_floor)
    xth = theta[:, None] * xi
    xth = np.concatenate([_sat_block(xth[:, :3], ctrl.theta_max_rad_s2), _sat_block(xth[:, 3:], ctrl.theta_max_m_s2)], axis=-1)
    inertia6 = 1.0 / ctrl.inv_inertia_6
    deficit = np.maximum(0.0, ctrl.gain_K * psi_t + np.sum(inertia6 * xth * xi, axis=-1))
    a = -ctrl.inv_inertia_6 * (ctrl.gain_K * ev.dpsi) + xth
    Rt = np.swapaxes(R, -1, -2)
    xi_ref = np.zeros_like(xi)
    ff = np.zeros_like(xi)
    look = None  # (d_ca, closing, clearance factors) over tiebreak_horizon_s: the tie-break's look-ahead
    if ref_vel_ned is not None:
        v_ned = np.einsum("nij,nj->ni", R, v)
        s = approach_clearance(q, v_ned, nbr_pos, nbr_vel, nav, ctrl, nbr_valid, nbr_radius_m)[:, None]
        if np.asarray(nbr_pos).shape[1] > 0:
            d3, closing3 = closest_approach(q, v_ned, nbr_pos, nbr_vel, ctrl.tiebreak_horizon_s)
            look = (d3, closing3, _clearance_factors(d3, nav, ctrl, nbr_valid, nbr_radius_m))
        v_cmd = np.asarray(ref_vel_ned, dtype=float)
        if ctrl.catchup_gain_1_s > 0:
            v_cmd = _sat_block(v_cmd + _sat_block(ctrl.catchup_gain_1_s * (q_ref - q), ctrl.catchup_max_m_s),
                               max(ctrl.max_speed_m_s, float(np.max(np.linalg.norm(v_cmd, axis=-1)))))
        if ctrl.ground_ned_z_m is not None:
            height = np.maximum(ctrl.ground_ned_z_m - q[:, 2], 0.0)
            v_cmd = v_cmd.copy()
            align = np.clip(1.0 - np.linalg.norm((q_ref - q)[:, :2], axis=-1) / ctrl.land_align_m, 0.0, 1.0)
            v_cmd[:, 2] = np.minimum(v_cmd[:, 2], ctrl.land_speed_m_s * align + ctrl.descent_slope_1_s * height)
        vb = np.einsum("nij,nj->ni", Rt, v_cmd)
        vb_ref = np.einsum("nij,nj->ni", Rt, ref_vel_ned)
        xi_ref[:, 3:] = s * vb
        acc = np.zeros_like(vb) if ref_acc_ned is None else np.einsum("nij,nj->ni", Rt, ref_acc_ned)
        ff[:, 3:] = s * (acc - se3.cross(omega, vb_ref))
    D = np.array([ctrl.damping_rot_1_s] * 3 + [ctrl.damping_lin_1_s] * 3)
    a = a - D * (xi - xi_ref) + ff - coriolis(omega, v, ctrl)
    tb_power = np.zeros(len(a))
    if ctrl.tiebreak_m_s2 > 0.0:
        e = q_d - q
        ne = np.linalg.norm(e, axis=-1, keepdims=True)
        fade = _smoothstep((ne - ctrl.tiebreak_inner_m) / (ctrl.tiebreak_outer_m - ctrl.tiebreak_inner_m))
        w_rel = np.clip(1.0 - np.exp(ev.log_G_rel), 0.0, 1.0)
        if look is not None:
            w_rel = np.maximum(w_rel, 1.0 - np.prod(look[2], axis=-1))
        w_tb = w_rel[:, None] * fade
        n = e / np.maximum(ne, 1e-9)
        lateral = np.stack([-n[:, 1], n[:, 0], np.zeros(len(n))], axis=-1)  # e_down x n
        if look is not None:
            lateral = lateral * tiebreak_side(lateral, *look, ctrl)[:, None]
        a_tb = ctrl.tiebreak_m_s2 * w_tb * np.einsum("nij,nj->ni", Rt, lateral)
        a[:, 3:] += a_tb
        tb_power = m * np.sum(a_tb * v, axis=-1)
    if mu_gp is not None:
        a = a - np.asarray(mu_gp, dtype=float)
    gcomp = -gravity_body(R, ctrl)
    rot = _sat_block(a[:, :3], ctrl.max_ang_accel_rad_s2)
    lin, over = _scale_to_budget(a[:, 3:], gcomp[:, 3:], ctrl.max_lin_accel_m_s2)
    sat = over | (np.linalg.norm(a[:, :3], axis=-1) > ctrl.max_ang_accel_rad_s2)
    u = np.concatenate([rot, lin + gcomp[:, 3:]], axis=-1)
    return ControlOutput(u=u, nav=ev, psi_t=psi_t, theta=theta, theta_deficit=deficit, saturated=sat,
                         tiebreak_power=tb_power)

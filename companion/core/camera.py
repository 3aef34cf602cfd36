"""Camera term of the navigation function (pure numpy, no I/O).

The paper (section V) uses a camera term but prints no formula; this is ours
(PAPER_NOTES 5, DESIGN section 4). The camera is fixed on the body, boresight along the
body unit vector e (default +x, FRD), a cone of half-angle alpha.

For agent i at (R, q) and neighbour j at q_j, with c = R e the boresight in NED,
u = (q_j - q)/d the unit vector to j and d = |q_j - q|:

    beta_cam = cos(alpha) - c . u          (PAPER_NOTES 5)

beta_cam is positive while j is outside the cone, zero on its edge, negative inside
(minimum cos(alpha) - 1 on the boresight).

The camera cost (what navfn flies)
----------------------------------
    h(beta)   = ((M - beta)/M)^2 for beta < M, else 0         (M = ``cost_margin``, C^1, h'' = 2/M^2)
    w(d)      = 1 - S(clip((d - fade_start)/(range - fade_start), 0, 1))   (range fade, S = 3t^2 - 2t^3)
    chi       = 1 - S(clip((beta_d - M)/M_t, 0, 1)),  beta_d = cos(alpha) - c_d . u,  c_d = R_d e
    c_i       = kappa w_R sum_j w(d_j) h(beta_j) chi_j          (kappa = ``cost_gain``, w_R = NavParams.w_rot)

and navfn puts it into the numerator of psi: N = gamma + f + G c, psi = N/(N^k + G)^(1/k).
For k = 1 and f = 0 that is psi = (gamma/G + c)/(gamma/G + c + 1): c is an attitude (and
bearing) preference added to gamma/G, the same measure the attraction lives in.

Why not a factor of G (the first form, :func:`camera_log_factor`, kept for comparison)
------------------------------------------------------------------------------------
psi >= 0 and psi = 0 exactly where gamma + f = 0, so a target with f = 0 (G > X) is a
global minimum of psi whatever factor the camera puts into G: a factor can move the
camera at a target only through f, i.e. only if it drags G below X. At the paper's q5 and
q6 the neighbour ahead sits 26.6 deg off the boresight at 11.2 m, the factor leaves
G = 0.33 > X and psi(g_d) = 0: the camera keeps filming it (test_paper_scenario). A factor strong
enough to drag G below X anywhere inside the cone (tried: 0.1 on the cone's edge) puts the
camera against f's edge, where psi'' is orders of magnitude above the attitude stiffness:
at 50 Hz the held control chattered (the agents at q1, q5, q6 still turning at 0.9-2.9
rad/s after 20 s). In the numerator, c moves the minimum at a target for any G, and its
stiffness is bounded (below).

What the cost does
------------------
- At a target whose camera would film j (c > 0 there), g_di is not the minimum of psi_i:
  the attitude turns until gamma_R/G + c is stationary. For j on the target boresight and
  a rotation about an axis with Ghat weights g_a, g_b, the balance
  w_R (g_a + g_b) = kappa w G 2 (M - beta)/M^2 puts j at beta = M - (g_a + g_b) M^2/(2 kappa w G),
  outside the cone (beta >= 0) iff kappa w G >= (g_a + g_b) M/2 (0.285 for yaw with the
  defaults): at every target with G >= 0.19 for neighbours within fade_start_m, and at
  G = 1 up to 13.6 m. Defaults, G = 1, w = 1: j ends 62.1 deg off the boresight (the band
  ends at 62.6 deg). A neighbour off the target boresight needs less turning (sin(alpha -
  angle) < sin alpha), so the boresight case is the worst.
- The position settles off the target by |e| <= (l^2/2)(w_R (g_a + g_b)/d + gamma_R |grad_q log G|)
  + the range-fade term: the attitude torque the camera holds, seen through the bearing
  (|d beta/dq| <= |d beta/d theta|/d), plus the relations' G seen through the attitude
  error. At the paper's q1 (q2 at 10 m) 2.3 cm, at q5/q6 1.3 cm (measured).
- chi: only neighbours that lie near the TARGET boresight (within M of it in beta, fully;
  not at all beyond M + M_t, 102 deg with M_t = 0.6) count. M_t was 0.2 (78 deg): on the
  paper's mission a camera turning ~62 deg away from the neighbour ahead then filmed,
  at no cost, the one arriving beside it (at q6, turning south away from q3 films the UAV
  arriving at q5; north films q1), 5 s at a time. Measured in the harness (first 78 s of
  the paper's mission, seed 1, yaw lead 0.15 s): camera occupancy 6-13 s per UAV with
  M_t = 0.2, 2.3-6.3 s with 0.6, 0.5-4.8 s with 1.0; but with 0.8 or more two agents whose
  targets are 5 m apart (test_crowd_pairs) come to rest 0.16 m off them, the snow plough
  below held by a neighbour 90 deg off the target boresight. Without chi a neighbour
  sweeping across the view pushes the boresight ahead of it ("snow plough"): in a head-on
  swap of two agents with cameras north the boresight was pushed to 152 deg and held
  there by the neighbour's own band (the way back crosses the neighbour, the way round
  crosses gamma_R's maximum), a local minimum 0.2 m off in position. With chi the
  neighbour stops counting once it is
  far from where the camera must point, and the camera comes back through it. chi does not
  depend on the agent's own attitude, so it adds no attitude stiffness.
- Two bands: M_t = ``target_margin`` (0.6) while the agent's reference is at rest, and
  ``target_margin_moving`` (1.0, 130 deg) while it moves (from ``moving_speed_m_s``,
  :func:`camera_target_margin`; a parameter taken from the schedule like the target, so it
  adds no gradient). At rest the narrow band is what test_crowd_pairs needs (above). In
  motion the wide one keeps a camera that turned away from one neighbour clear of the next:
  on the paper's mission the camera at q5 turns south away from q4, and the UAV arriving
  from q4 sweeps that side; with 0.6 the camera first ran ahead of it and then came back
  through it during the next hop, 1.2-2.6 s per UAV per cycle. Measured in the harness (the
  paper's mission, seed 1, first 120 s): camera occupancy in the first full cycle 1.9-3.7 s
  per UAV with 0.6 throughout, 0.4-1.0 s with the two bands.
- Stiffness at a 50 Hz held control: with psi = (gamma/G + c)/(gamma/G + c + 1),
  psi'' <= gamma_R''/G + sum_j c_j'', c_j'' <= kappa w_R 2 sin^2(theta_M)/M^2 (0.197 per
  neighbour, theta_M = 62.6 deg the band's end) against gamma_R'' = w_R (g_a + g_b) ~ 0.014.
  A held gradient law J w_dot = -K psi' - J d_rot w is stable iff K psi''/J < 2 d_rot/dt
  (the discrete map's constant coefficient 1 - d_rot dt + K psi'' dt^2/(2J) must stay
  below 1): psi'' < 0.75 about z (J = 0.04) and < 0.375 about x, y (J = 0.02) with
  K = 80, d_rot = 15, dt = 20 ms. One neighbour in the band keeps both for G > 0.08; two
  neighbours in the band at once exceed the roll/pitch limit of the fully actuated plant.
  The quadrotor uses only the yaw part (companion.core.quad_mapping, same limit).
- The attitudes that put j at the band's edge form a circle of boresights round j, along
  which gamma_R changes only by w_R (g_a - g_b)(1 - cos theta): a shallow valley. The
  fully actuated agent arriving at q1 from q7 creeps along it from a yaw towards the
  cheaper pitch solution for ~30 s (rates below 0.01 rad/s only 38 s after departure,
  measured); a pure-yaw start stays in the horizontal plane by symmetry. A yaw-only
  quadrotor has no valley.
- Exactly on the boresight the gradient vanishes by symmetry (a smooth function of c.u),
  an unstable critical point (h' != 0 there) that attitude noise leaves. On a quadrotor
  (yaw only) the paper's q5 and q6 are such a point: the neighbour lies in the boresight's
  vertical plane, so the yaw gradient is zero there, and yaw alone must turn ~59 deg to
  clear it (the fully actuated agent pitches up 36.7 deg instead: g1 + g3 < g1 + g2).

For the mission validator: the paper's requirement G_i > X is about collisions and stays
the relations' G (navfn.G_value, include_camera=False). Whether a target's camera films
a neighbour is navfn.camera_cost_value(R_d, q_d, others) > 0; such a target is flyable,
but its attitude will not be held (the camera turns away as above): report it as a warning
naming the vehicle, the target and the neighbour, not as an error (the paper's own q1, q5
and q6 are such targets). If kappa w G < (g_a + g_b) M/2 at that target (G too low, or the
neighbour near the end of the camera's range), say instead that the camera will NOT clear
the neighbour.

The factor form (:func:`camera_log_factor`, not used by navfn)
-------------------------------------------------------------
    t     = clip((beta_cam - (cos(alpha) - 1)) / (margin - (cos(alpha) - 1)), 0, 1)
    phi   = 1 - (1 - floor) * w(d) * (1 - S(t))
phi = 1 when j is outside the cone by at least ``margin`` or beyond ``range_m``, and
``floor`` (> 0) when j sits on the boresight within ``fade_start_m``.

Gradients are left-trivialized in the rotation (body rate direction omega, R -> R exp(e
hat omega)) and Euclidean in the NED positions:
    d(c.u)/d omega = e x (R^T u),   d(c.u)/d q_j = (c - (c.u) u)/d = -d(c.u)/d q.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.se3 import cross


class CameraParamsError(ValueError):
    """Inconsistent camera-term parameters."""


@dataclass(frozen=True)
class CameraParams:
    """Camera-occlusion relation parameters (units in names)."""

    half_angle_rad: float = math.radians(45.0)  # PAPER_NOTES 5 default half field of view
    range_m: float = 15.0  # neighbours farther than this never count (q1-q2 is 10 m in paper section V)
    fade_start_m: float = 10.0  # full weight inside, fading smoothly to 0 at range_m
    floor: float = 0.05  # factor form only: factor on G with a neighbour on the boresight
    margin: float = 0.1  # factor form only: beta_cam beyond which the factor is exactly 1
    cost_gain: float = 1.5  # kappa [units of w_R]: clears the cone at a target for kappa w G >= 0.285 (docstring)
    cost_margin: float = 0.3  # M: cost 0 for beta_cam >= M (j >= 62.6 deg off for alpha = 45 deg); c'' ~ kappa/M^2
    target_margin: float = 0.6  # M_t: j counts fully within M of the TARGET boresight, not at all beyond M + M_t (102 deg)
    target_margin_moving: float = 1.0  # M_t while the agent's reference moves (130 deg): camera_target_margin
    moving_speed_m_s: float = 0.5  # reference speed from which M_t is target_margin_moving (smoothstep from 0)
    boresight_frd: tuple[float, float, float] = (1.0, 0.0, 0.0)  # DESIGN section 3: along body +x

    def __post_init__(self) -> None:
        if not 0.0 < self.half_angle_rad < math.pi / 2:
            raise CameraParamsError(f"half_angle_rad must be in (0, pi/2), got {self.half_angle_rad}")
        if not 0.0 <= self.fade_start_m < self.range_m:
            raise CameraParamsError("need 0 <= fade_start_m < range_m")
        if not 0.0 < self.floor <= 1.0:
            raise CameraParamsError(f"floor must be in (0, 1], got {self.floor}")
        if min(self.margin, self.cost_margin, self.target_margin, self.target_margin_moving, self.moving_speed_m_s) <= 0.0:
            raise CameraParamsError("margin, cost_margin, target_margin(_moving) and moving_speed_m_s must be > 0")
        if self.cost_gain < 0.0:
            raise CameraParamsError(f"cost_gain must be >= 0, got {self.cost_gain}")
        if abs(np.linalg.norm(self.boresight_frd) - 1.0) > 1e-9:
            raise CameraParamsError("boresight_frd must be a unit vector")


def _smoothstep(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S(t) = 3t^2 - 2t^3 on [0, 1] (clipped outside) and dS/dt."""
    tc = np.clip(t, 0.0, 1.0)
    return tc * tc * (3.0 - 2.0 * tc), 6.0 * tc * (1.0 - tc)


def camera_beta(R: np.ndarray, q: np.ndarray, nbr_pos: np.ndarray, e_body: np.ndarray,
                half_angle_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """beta_cam = cos(alpha) - (R e).u for each neighbour, with its gradients.

    Shapes: R (N,3,3), q (N,3), nbr_pos (N,n,3). Returns beta (N,n), dbeta/domega (N,n,3)
    (left-trivialized, body), dbeta/dq (N,n,3) (own NED position; d/dq_j is its negative),
    and the distance d (N,n).
    """
    c = R @ e_body  # (N,3)
    dvec = nbr_pos - q[:, None, :]
    d = np.linalg.norm(dvec, axis=-1)
    u = dvec / np.maximum(d, 1e-12)[..., None]
    cu = np.einsum("ni,nji->nj", c, u)
    beta = math.cos(half_angle_rad) - cu
    Rtu = np.einsum("nki,njk->nji", R, u)  # R^T u
    dbeta_drot = -cross(np.broadcast_to(e_body, Rtu.shape), Rtu)
    dbeta_dq = (c[:, None, :] - cu[..., None] * u) / np.maximum(d, 1e-12)[..., None]
    return beta, dbeta_drot, dbeta_dq, d


def camera_log_factor(R: np.ndarray, q: np.ndarray, nbr_pos: np.ndarray, valid: np.ndarray,
                      p: CameraParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """log(phi_j) for each neighbour (module docstring) and its gradients.

    Returns log_phi (N,n), dlog_phi/domega (N,n,3) body, dlog_phi/dq (N,n,3) own NED
    position (the gradient w.r.t. neighbour j's position is minus this). Invalid
    neighbours (``valid`` False) give exactly 0 and zero gradients.
    """
    e = np.asarray(p.boresight_frd, dtype=float)
    beta, db_drot, db_dq, d = camera_beta(R, q, nbr_pos, e, p.half_angle_rad)
    lo = math.cos(p.half_angle_rad) - 1.0
    span = p.margin - lo
    S, dS = _smoothstep((beta - lo) / span)
    W, dW = _smoothstep((d - p.fade_start_m) / (p.range_m - p.fade_start_m))
    w = 1.0 - W
    dvec = nbr_pos - q[:, None, :]
    u = dvec / np.maximum(d, 1e-12)[..., None]
    # dw/dq = -dW/dt * (1/(range - fade)) * dd/dq, dd/dq = -u
    dw_dq = (dW / (p.range_m - p.fade_start_m))[..., None] * u
    k = 1.0 - p.floor
    phi = 1.0 - k * w * (1.0 - S)
    valid = np.asarray(valid, dtype=bool)
    phi = np.where(valid, phi, 1.0)
    inv = 1.0 / phi
    # d phi = -k [ dw (1 - S) - w dS/dt dbeta / span ]
    coef_beta = np.where(valid, k * w * dS / span * inv, 0.0)
    coef_w = np.where(valid, -k * (1.0 - S) * inv, 0.0)
    dlog_drot = coef_beta[..., None] * db_drot
    dlog_dq = coef_beta[..., None] * db_dq + coef_w[..., None] * dw_dq
    return np.log(phi), dlog_drot, dlog_dq


def camera_target_margin(ref_speed_m_s: np.ndarray, p: CameraParams) -> np.ndarray:
    """chi's band M_t per agent from the speed of its reference (N,): ``target_margin`` with the
    reference at rest, ``target_margin_moving`` from ``moving_speed_m_s`` on, smoothstep between.

    A parameter of the cost like the target itself (exogenous: the schedule's), not a function
    of the agent's state, so it adds no gradient. Why two bands: module docstring, chi."""
    t, _ = _smoothstep(np.asarray(ref_speed_m_s, dtype=float) / p.moving_speed_m_s)
    return p.target_margin + (p.target_margin_moving - p.target_margin) * t


def camera_cost(R: np.ndarray, q: np.ndarray, R_d: np.ndarray, nbr_pos: np.ndarray, valid: np.ndarray,
                p: CameraParams, w_rot: float,
                target_margin: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Camera cost c_i = kappa w_R sum_j w(d_j) h(beta_j) chi(beta_dj) (module docstring) and
    its gradients.

    R (N,3,3) attitude, q (N,3) NED position, R_d (N,3,3) target attitude, nbr_pos (N,n,3);
    ``target_margin`` (N,) chi's M_t per agent (default ``p.target_margin`` for all, see
    :func:`camera_target_margin`). Returns c (N,), dc/domega (N,3) left-trivialized (body),
    dc/dq (N,3) own NED position, and dc/dq_j (N,n,3) per neighbour (NED). Invalid neighbours
    contribute nothing.
    """
    e = np.asarray(p.boresight_frd, dtype=float)
    beta, db_drot, db_dq, d = camera_beta(R, q, nbr_pos, e, p.half_angle_rad)
    beta_d, _, dbd_dq, _ = camera_beta(R_d, q, nbr_pos, e, p.half_angle_rad)
    M = p.cost_margin
    gap = np.maximum(M - beta, 0.0)
    h = (gap / M) ** 2
    dh = -2.0 * gap / M**2
    mt = p.target_margin if target_margin is None else np.asarray(target_margin, dtype=float)[:, None]
    X, dX = _smoothstep((beta_d - M) / mt)
    chi = 1.0 - X
    dchi_dq = (-dX / mt)[..., None] * dbd_dq
    W, dW = _smoothstep((d - p.fade_start_m) / (p.range_m - p.fade_start_m))
    w = 1.0 - W
    dvec = nbr_pos - q[:, None, :]
    u = dvec / np.maximum(d, 1e-12)[..., None]
    dw_dq = (dW / (p.range_m - p.fade_start_m))[..., None] * u  # own position: dd/dq = -u, dw/dd = -dW/(range - fade)
    scale = p.cost_gain * w_rot * np.asarray(valid, dtype=bool)
    cj = scale * w * h * chi
    coef_beta = scale * w * dh * chi
    dcj_dq = (coef_beta[..., None] * db_dq + (scale * h * chi)[..., None] * dw_dq
              + (scale * w * h)[..., None] * dchi_dq)
    return cj.sum(axis=1), (coef_beta[..., None] * db_drot).sum(axis=1), dcj_dq.sum(axis=1), -dcj_dq

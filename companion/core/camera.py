"""Camera-occlusion relation of the navigation function (pure numpy, no I/O).

The paper (section V) uses a camera term but prints no formula; this is ours
(PAPER_NOTES 5, DESIGN section 4). The camera is fixed on the body, boresight along the
body unit vector e (default +x, FRD), a cone of half-angle alpha.

For agent i at (R, q) and neighbour j at q_j, with c = R e the boresight in NED,
u = (q_j - q)/d the unit vector to j and d = |q_j - q|:

    beta_cam = cos(alpha) - c . u          (PAPER_NOTES 5)

beta_cam is positive while j is outside the cone, zero on its edge, negative inside
(minimum cos(alpha) - 1 on the boresight). A raw beta_cam cannot be a factor of G: it is
negative inside the cone, and the paper's own start (UAV 2 in UAV 1's view) begins there.
So it enters G_i as a smooth, strictly positive factor (a "soft" relation):

    t     = clip((beta_cam - (cos(alpha) - 1)) / (margin - (cos(alpha) - 1)), 0, 1)
    S(t)  = 3 t^2 - 2 t^3                                  (C^1 smoothstep)
    w(d)  = 1 - S(clip((d - fade_start) / (range - fade_start), 0, 1))   (range fade)
    phi   = 1 - (1 - floor) * w(d) * (1 - S(t))

phi = 1 when j is outside the cone by at least ``margin`` or beyond ``range_m``, and
decreases smoothly to ``floor`` (> 0) when j sits on the boresight within
``fade_start_m``. G_i is multiplied by phi for every neighbour inside the camera range, so
log G_i gains log(phi). Choosing floor < X (the f-threshold of navfn) makes the term act
even at a target (gamma = 0) through f_i, i.e. the minimum moves so that the camera turns
away, as the paper describes; a target whose camera sees a neighbour then fails the
"G_i > X at targets" check, which is the honest outcome.

Behaviour (tested in test_agent_sim): at a target whose camera films a neighbour (the
paper's UAV 1 vs UAV 2 at t = 0), psi_i trades the attitude distance against G_i and the
camera settles with the neighbour at the cone's edge (44.3 deg for alpha = 45 deg with
the defaults), inside the margin band. Exactly on the boresight the gradient vanishes
by symmetry (any smooth function of c.u does), a critical point that attitude noise
(sigma 0.5 deg) leaves within ~3 s.

Known limit (measured, 7-agent swaps with every camera north, 50 Hz zero-order hold):
when the target itself films a neighbour (G_i <= X there), the displaced minimum lies on
the edge where G crosses X and f switches on; on that side the attitude stiffness
K psi''/J_z gives w_n ~ 900 rad/s (w_n dt ~ 18 at 20 ms) against ~4-10 rad/s on the
other, so a held control chatters against it (up to 0.3 m and 0.7 rad off, still up to
0.5 m/s at 40 s). With the law evaluated continuously (5 ms, every RK stage) the same
agents slow to < 1 cm/s by 40 s. Camera-compatible targets (G_i > X with this term) are
the exact minimum and are reached (test_agent_sim, 100 swaps: errors < 1e-4 m).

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
    floor: float = 0.05  # factor on G with a neighbour on the boresight; < NavParams.x_threshold
    margin: float = 0.1  # beta_cam beyond which the factor is exactly 1 (a little outside the cone)
    boresight_frd: tuple[float, float, float] = (1.0, 0.0, 0.0)  # DESIGN section 3: along body +x

    def __post_init__(self) -> None:
        if not 0.0 < self.half_angle_rad < math.pi / 2:
            raise CameraParamsError(f"half_angle_rad must be in (0, pi/2), got {self.half_angle_rad}")
        if not 0.0 <= self.fade_start_m < self.range_m:
            raise CameraParamsError("need 0 <= fade_start_m < range_m")
        if not 0.0 < self.floor <= 1.0:
            raise CameraParamsError(f"floor must be in (0, 1], got {self.floor}")
        if self.margin <= 0.0:
            raise CameraParamsError("margin must be > 0")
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

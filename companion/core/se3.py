"""Geometry of SO(3) and SE(3) as the controller uses it (pure numpy, no I/O).

Conventions, stated once for the whole ``companion.core`` package:

- A pose is g = (R, q): R in SO(3) rotates body (FRD) vectors into the world (NED)
  frame, q is the body origin in NED metres. As a matrix g = [[R, q], [0, 1]].
- A twist xi in se(3) and a covector mu in se(3)* are 6-vectors in the order
  (rotation, translation): xi = (Omega, v) with Omega the body angular velocity
  [rad/s] and v the body linear velocity [m/s]; mu = (torque-like, force-like).
  The pairing is the dot product <mu, xi> = mu . xi.
- Body velocity: xi = g^-1 g_dot (paper eq. (1), typo fixed per PAPER_NOTES 12), i.e.
  R_dot = R hat(Omega), q_dot = R v.
- Left-trivialized differential of f : SE(3) -> R: the covector df in se(3)* with
  d/de f(g exp(e eta)) |_{e=0} = <df, eta> for every eta (DESIGN section 4).
- ad and ad* are the paper's (section II) in the vector forms of PAPER_NOTES 11:
  ad_(w, v)(w2, v2) = (w x w2, w x v2 - w2 x v),
  ad*_(w, v)(pi, p) = (pi x w + p x v, p x w), so that <ad*_xi mu, eta> = <mu, ad_xi eta>.
- Inertia map II : se(3) -> se(3)*, II(Omega, v) = (J Omega, m v) for II = diag(J, m I3);
  its inverse II#. The Euler-Poincare equations II xi_dot = ad*_xi(II xi) + wrench are
  then J Omega_dot = J Omega x Omega + tau, m v_dot = m v x Omega + f (Newton-Euler in
  the body frame).

All functions accept a single element or a leading batch dimension (shape (..., 3),
(..., 3, 3), (..., 6)) unless stated.
"""

from __future__ import annotations

import numpy as np

_SMALL_ANGLE_RAD = 1e-6
"""Below this rotation angle [rad] closed forms divide by ~0; two-term series are exact
to O(theta^4) ~ 1e-24 there."""
_SERIES_ANGLE_RAD = 1e-2
"""Below this angle [rad] sin t/t and (t - sin t)/t^3 come from their Taylor series."""


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (same as numpy.cross, ~8x faster on small arrays)."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


def hat(w: np.ndarray) -> np.ndarray:
    """so(3) hat map: hat(w) @ x == cross(w, x). Shape (..., 3) -> (..., 3, 3)."""
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def vee(W: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` on the skew part: vee(W) = (W21, W02, W10) of (W - W^T)/2."""
    W = np.asarray(W, dtype=float)
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def _angle_coeffs(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A = sin t/t, B = (1 - cos t)/t^2, C = (t - sin t)/t^3 without cancellation.

    B is evaluated as 2 sin^2(t/2)/t^2 (no cancellation); A and C use their Taylor series
    below t = 1e-2 rad (truncation error t^8/9! ~ 3e-22), where t - sin t would lose digits.
    """
    small = theta < _SERIES_ANGLE_RAD
    t = np.where(theta < _SMALL_ANGLE_RAD, 1.0, theta)
    t2 = theta * theta
    A = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0 - t2**3 / 5040.0, np.sin(t) / t)
    half = np.sin(0.5 * t) / t
    B = np.where(theta < _SMALL_ANGLE_RAD, 0.5 - t2 / 24.0, 2.0 * half * half)
    C = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2**3 / 362880.0,
                 (t - np.sin(t)) / (t * t * t))
    return A, B, C


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rodrigues: exp(hat(w)) = I + A hat(w) + B hat(w)^2, A = sin t/t, B = (1-cos t)/t^2."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    A, B, _ = _angle_coeffs(theta)
    W = hat(w)
    return np.eye(3) + A[..., None, None] * W + B[..., None, None] * (W @ W)


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector w with so3_exp(w) = R, |w| in [0, pi].

    theta = atan2(|vee(R)|, (tr R - 1)/2) with vee(R) = sin(theta) axis; near pi the axis
    comes from the symmetric part (R + R^T)/2 - cos(theta) I = (1 - cos theta) a a^T, since
    vee(R) vanishes there.
    """
    R = np.asarray(R, dtype=float)
    s = vee(R)  # = sin(theta) * axis
    sin_t = np.linalg.norm(s, axis=-1)
    cos_t = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    theta = np.arctan2(sin_t, cos_t)
    small = theta < _SMALL_ANGLE_RAD
    factor = np.where(small, 1.0 + theta * theta / 6.0, theta / np.where(small, 1.0, np.sin(theta)))
    w = factor[..., None] * s
    near_pi = cos_t < -0.99
    if np.any(near_pi):
        Rb = np.broadcast_to(R, s.shape[:-1] + (3, 3)).reshape(-1, 3, 3)
        wb = w.reshape(-1, 3).copy()
        tb = np.broadcast_to(theta, s.shape[:-1]).reshape(-1)
        sb = s.reshape(-1, 3)
        for idx in np.flatnonzero(np.broadcast_to(near_pi, s.shape[:-1]).reshape(-1)):
            # R = cos t I + (1 - cos t) a a^T + sin t hat(a) -> (R + R^T)/2 - cos t I = (1 - cos t) a a^T
            M = 0.5 * (Rb[idx] + Rb[idx].T) - np.cos(tb[idx]) * np.eye(3)
            col = int(np.argmax(np.diag(M)))
            a = M[:, col] / np.sqrt(max(M[col, col], 1e-300))
            a /= np.linalg.norm(a)
            if np.dot(a, sb[idx]) < 0.0:
                a = -a
            wb[idx] = tb[idx] * a
        w = wb.reshape(w.shape)
    return w


def so3_left_jacobian(w: np.ndarray) -> np.ndarray:
    """J_l(w) = I + B hat(w) + C hat(w)^2: d/de exp(w + e d) = hat(J_l(w) d) exp(w) (to 1st order)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    _, B, C = _angle_coeffs(theta)
    W = hat(w)
    return np.eye(3) + B[..., None, None] * W + C[..., None, None] * (W @ W)


def so3_right_jacobian(w: np.ndarray) -> np.ndarray:
    """J_r(w) = J_l(-w): exp(w + e d) = exp(w) exp(e hat(J_r(w) d)) to first order in e.

    This is the left-trivialized differential of exp on SO(3): if R(t) = R0 exp(hat(eta(t)))
    then the body rate is Omega = J_r(eta) eta_dot.
    """
    return so3_left_jacobian(-np.asarray(w, dtype=float))


def so3_right_jacobian_inv(w: np.ndarray) -> np.ndarray:
    """Inverse of :func:`so3_right_jacobian`: I + hat(w)/2 + D hat(w)^2,
    D = 1/t^2 - (1 + cos t)/(2 t sin t) (series 1/12 + t^2/720 + t^4/30240 below 1e-2 rad,
    where the two terms of size 1/t^2 would cancel)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    small = theta < _SERIES_ANGLE_RAD
    t = np.where(small, 1.0, theta)
    t2 = theta * theta
    D = np.where(small, 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
                 1.0 / t**2 - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t)))
    W = hat(w)
    return np.eye(3) + 0.5 * W + D[..., None, None] * (W @ W)


def se3_exp(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp of xi = (w, v) in se(3): (R, q) = (exp(hat w), J_l(w) v)."""
    xi = np.asarray(xi, dtype=float)
    w, v = xi[..., :3], xi[..., 3:]
    return so3_exp(w), np.einsum("...ij,...j->...i", so3_left_jacobian(w), v)


def se3_log(R: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Inverse of :func:`se3_exp`: xi = (w, J_l(w)^-1 q) with w = so3_log(R)."""
    w = so3_log(R)
    v = np.linalg.solve(so3_left_jacobian(w), np.asarray(q, dtype=float)[..., None])[..., 0]
    return np.concatenate([w, v], axis=-1)


def se3_matrix(R: np.ndarray, q: np.ndarray) -> np.ndarray:
    """4x4 homogeneous matrix [[R, q], [0, 1]]."""
    R = np.asarray(R, dtype=float)
    out = np.zeros(R.shape[:-2] + (4, 4))
    out[..., :3, :3] = R
    out[..., :3, 3] = q
    out[..., 3, 3] = 1.0
    return out


def se3_hat(xi: np.ndarray) -> np.ndarray:
    """4x4 matrix of xi = (w, v): [[hat w, v], [0, 0]]."""
    xi = np.asarray(xi, dtype=float)
    out = np.zeros(xi.shape[:-1] + (4, 4))
    out[..., :3, :3] = hat(xi[..., :3])
    out[..., :3, 3] = xi[..., 3:]
    return out


def compose(R1: np.ndarray, q1: np.ndarray, R2: np.ndarray, q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g1 g2 = (R1 R2, q1 + R1 q2)."""
    return R1 @ R2, q1 + np.einsum("...ij,...j->...i", R1, q2)


def right_perturb(R: np.ndarray, q: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g exp(eta): the group direction along which left-trivialized differentials act."""
    dR, dq = se3_exp(eta)
    return compose(R, q, dR, dq)


def ad(xi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """ad_xi eta = [xi, eta] = (w x w2, w x v2 - w2 x v) (paper section II, PAPER_NOTES 11)."""
    w, v = xi[..., :3], xi[..., 3:]
    w2, v2 = eta[..., :3], eta[..., 3:]
    return np.concatenate([cross(w, w2), cross(w, v2) - cross(w2, v)], axis=-1)


def ad_star(xi: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """ad*_xi mu = (pi x w + p x v, p x w) for xi = (w, v), mu = (pi, p) (PAPER_NOTES 11).

    This is the paper's printed form (section II) with its letters renamed: the paper writes
    ad*_(xi, alpha)(mu, beta) = (mu x xi - alpha x beta, -xi x beta) with xi = w, alpha = v,
    mu = pi, beta = p, and -v x p = p x v, -w x p = p x w, so the two agree term by term.
    It is the dual of :func:`ad`: <ad*_xi mu, eta> = <mu, ad_xi eta> (both tested).
    """
    w, v = xi[..., :3], xi[..., 3:]
    pi, p = mu[..., :3], mu[..., 3:]
    return np.concatenate([cross(pi, w) + cross(p, v), cross(p, w)], axis=-1)


def ad_matrix(xi: np.ndarray) -> np.ndarray:
    """6x6 matrix of ad_xi: [[hat w, 0], [hat v, hat w]]."""
    xi = np.asarray(xi, dtype=float)
    out = np.zeros(xi.shape[:-1] + (6, 6))
    W, V = hat(xi[..., :3]), hat(xi[..., 3:])
    out[..., :3, :3] = W
    out[..., 3:, :3] = V
    out[..., 3:, 3:] = W
    return out


def Ad_matrix(R: np.ndarray, q: np.ndarray) -> np.ndarray:
    """6x6 adjoint of g = (R, q) on (w, v) twists: Ad_g = [[R, 0], [hat(q) R, R]]."""
    R = np.asarray(R, dtype=float)
    out = np.zeros(R.shape[:-2] + (6, 6))
    out[..., :3, :3] = R
    out[..., 3:, :3] = hat(q) @ R
    out[..., 3:, 3:] = R
    return out


def inertia_map(J_kg_m2: np.ndarray, mass_kg: float | np.ndarray, xi: np.ndarray) -> np.ndarray:
    """II(xi) = (J Omega, m v) in se(3)*; J is (3, 3) or (..., 3, 3), m scalar or (...,)."""
    xi = np.asarray(xi, dtype=float)
    m = np.asarray(mass_kg, dtype=float)[..., None]
    return np.concatenate([np.einsum("...ij,...j->...i", J_kg_m2, xi[..., :3]), m * xi[..., 3:]], axis=-1)


def inertia_sharp(J_kg_m2: np.ndarray, mass_kg: float | np.ndarray, mu: np.ndarray) -> np.ndarray:
    """II#(mu) = (J^-1 pi, p / m): covector (wrench) -> vector (acceleration)."""
    mu = np.asarray(mu, dtype=float)
    m = np.asarray(mass_kg, dtype=float)[..., None]
    J = np.broadcast_to(np.asarray(J_kg_m2, dtype=float), mu.shape[:-1] + (3, 3))
    rot = np.linalg.solve(J, mu[..., :3, None])[..., 0]
    return np.concatenate([rot, mu[..., 3:] / m], axis=-1)


def metric(J_kg_m2: np.ndarray, mass_kg: float | np.ndarray, xi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """<<xi, eta>>_II = <II xi, eta> (paper section II)."""
    return np.sum(inertia_map(J_kg_m2, mass_kg, xi) * np.asarray(eta, dtype=float), axis=-1)


def left_trivialize(R: np.ndarray, dfdR: np.ndarray, dfdq: np.ndarray) -> np.ndarray:
    """Left-trivialized differential from Euclidean partials of f(R, q).

    With E = df/dR (3x3, entries df/dR_ab) and df/dq (world), the covector is
    (vee(R^T E - E^T R), R^T df/dq) since d/de f(R exp(e hat w), q + e R v) =
    tr(E^T R hat w) + (R^T df/dq) . v and tr(A^T hat w) = vee(A - A^T) . w.
    """
    A = np.swapaxes(R, -1, -2) @ dfdR
    rot = 2.0 * vee(A)  # vee() takes the half skew part; 2 vee(A) = vee(A - A^T) as written
    lin = np.einsum("...ji,...j->...i", R, dfdq)
    return np.concatenate([rot, lin], axis=-1)

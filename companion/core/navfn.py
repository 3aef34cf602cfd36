"""Decentralized navigation function psi_i on SE(3) (paper section III, DESIGN section 4).

Pure numpy; every function is batched over a leading agent axis N (one agent: N = 1)
and each agent's value depends only on its own pose, its own target and the neighbour
positions given for it (decentralized by construction).

Formula, with every correction of PAPER_NOTES 1-7
-------------------------------------------------
gamma_i = w_R tr(Ghat (I - R_d^T R)) + |q - q_d|^2 / l^2
    Erratum (PAPER_NOTES 1): the paper prints tr(R R_d^T - I) <= 0. Ghat = diag of distinct
    positive entries, w_R the rotation weight, l the length scale (``length_m``).
b_ij (normalized RPF, PAPER_NOTES 2): x = (|q - q_j|^2 - r^2)/(d_c^2 - r^2), r = r_i + r_j,
    d_c the sensing radius; b = a x for x <= x0; a (x - (x - x0)^2 / (2 (1 - x0))) on
    [x0, 1]; 1 for x >= 1, with a = 2/(1 + x0) so that b is C^1 and exactly 1 from d_c on.
    Below y_eps = ``contact_floor`` (y = a x) b = y_eps exp(y/y_eps - 1) keeps b > 0 with
    a bounded log-gradient if an estimate ever falls inside r (the paper's b is <= 0 there).
Relations (PAPER_NOTES 3): the neighbours are ranked by distance; the nearest
    ``max_neighbours`` = m inside d_c take part (cap; a further neighbour inside d_c is
    ignored until it is among the m nearest, the only case where G can jump). Relations
    are the non-empty subsets of them, level l = subset size: 2^n_in - 1 relations.
b_R (ours, replacing the paper's sum of the members' beta): b_R = 1 - prod_{j in R}(1 - b_j).
    It vanishes iff every member is at contact, equals the paper's sum to first order near
    contact, and is exactly 1 when one member is at or beyond d_c. With the paper's sum,
    a far member still lowers every relation containing it, so G jumps when a neighbour
    crosses d_c and a single near neighbour is counted 2^(n-1) times (log G ~ -10 for one
    neighbour at 5 m among six), which flattens psi: the fix of PAPER_NOTES 2 then fails.
h_R = b_R + lambda b_R (1 - b_R)/(b_R + B_Rc^(1/sigma)), B_Rc = prod of b_R' over the other
    relations of the same level (1 at the top level): the paper's RVF with the factor
    (1 - b_R) (ours) so that h_R = 1 exactly for a relation with a far member.
    Products in log space: log B_Rc = S_l - log b_R with S_l the level sum (O(2^n)).
log G_i = sum_R log h_R. Far neighbours are exactly neutral, so G = 1 in free space with
    no separate normalizer (PAPER_NOTES 2) and G is continuous when a neighbour enters or
    leaves d_c. G holds the relations only: the camera is not a factor of G.
f_i(G) = a0 + a2 G^2 + a3 G^3 for G <= X (a2 = -3 a0/X^2, a3 = 2 a0/X^3), else 0 (C^1).
c_i = camera cost of :mod:`companion.core.camera` (PAPER_NOTES 5; 0 without a camera or
    with no neighbour near the cone), in the numerator: N = gamma + f + G c.
psi_i = N/(N^k + G)^(1/k), general k > 0 (paper eq. potfun, k = 1 default; c = 0 gives
    the paper's form). A factor of G could move the camera at a target only through f
    (psi = 0 wherever gamma + f = 0); c moves it for any G > X (camera module docstring).

Gradient order and meaning: ``dpsi`` is the left-trivialized differential in se(3)*, a
6-vector (rotation, translation): d/de psi(g exp(e eta)) = dpsi . eta. ``dpsi_dnbr`` is the
Euclidean gradient w.r.t. each neighbour's NED position, so that
dpsi/dt = sum_j dpsi_dnbr_j . q_dot_j (paper Theorem 1; PAPER_NOTES 9).

Public API
----------
``evaluate(R, q, R_d, q_d, nbr_pos, params, nbr_valid=None, nbr_radius_m=None) -> NavEval``
    batched: R (N,3,3), q (N,3), R_d (N,3,3), q_d (N,3), nbr_pos (N,n,3) NED m.
``potential(R, q, R_d, q_d, nbr_pos, params, ...) -> float`` and
``gradient(...) -> (dpsi (6,), dpsi_dnbr (n,3))``: single agent, R (3,3), nbr_pos (n,3).
``dpsi_dt(ev, nbr_vel_ned) -> (N,)``.
``log_G(R, q, nbr_pos, params, nbr_valid=None, nbr_radius_m=None, include_camera=False) -> float``
``G_value(...) -> float`` = exp(log_G): single agent, for "G_i > X at the target
    configuration" checks (pass the target pose of i and the target positions of the
    others; compare with ``params.x_threshold``). ``include_camera`` changes nothing.
``camera_cost_value(R, q, nbr_pos, params, nbr_valid=None, R_d=None) -> float``: c_i for
    one agent; > 0 at a target pose means its camera will turn away there.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from companion.core.camera import CameraParams, camera_cost


class NavParamsError(ValueError):
    """Inconsistent navigation-function parameters."""


@dataclass(frozen=True)
class NavParams:
    """Navigation-function parameters; each with its unit and source."""

    k: float = 1.0  # paper section V: k = 1
    x_threshold: float = 0.3  # X: f_i switches on for G <= X; targets need G > X (paper section III)
    a0: float = 1.0  # f_i(0); makes psi -> 1 at contact even at gamma = 0
    lambda_rvf: float = 0.1  # lambda of the RVF (paper section III), dimensionless (b normalized)
    sigma_rvf: float = 2.0  # sigma of the RVF (paper section III)
    radius_m: float = 0.75  # r_i: r_i + r_j = 1.5 m safety distance (PAPER_NOTES 6)
    sensing_radius_m: float = 8.0  # d_c: b = 1 beyond; sized for the paper's 7.9 m/s q6->q7 hop (PAPER_NOTES 6)
    knee_x0: float = 0.5  # start of the C^1 saturation knee in normalized x
    contact_floor: float = 1e-3  # y_eps of the positive extension inside r
    max_neighbours: int = 6  # m relation slots -> 2^m - 1 relations (63; PAPER_NOTES 3 cap)
    w_rot: float = 0.0075  # w_R: attitude w_n^2 = K w_R (g_a + g_b)/J ~ 54 rad^2/s^2 with K = 80 (PAPER_NOTES 1)
    g_hat: tuple[float, float, float] = (1.0, 0.9, 0.8)  # Ghat diagonal, distinct (PAPER_NOTES 1)
    length_m: float = 6.0  # l: translational w_n^2 = 2 K/(l^2 m) ~ 3.4 s^-2 with K = 80, m = 1.3 (PAPER_NOTES 4)
    camera: CameraParams | None = field(default_factory=CameraParams)  # None disables the term

    def __post_init__(self) -> None:
        if self.k <= 0 or not 0 < self.x_threshold < 1 or self.a0 < 0:
            raise NavParamsError("need k > 0, 0 < x_threshold < 1, a0 >= 0")
        if not 0 <= self.lambda_rvf <= 1 or self.sigma_rvf <= 0:
            raise NavParamsError("need 0 <= lambda_rvf <= 1 (keeps h_R <= 1, so G <= 1) and sigma_rvf > 0")
        if self.sensing_radius_m <= 2 * self.radius_m:
            raise NavParamsError("sensing_radius_m must exceed the safety distance 2 radius_m")
        if not 0.0 < self.knee_x0 < 1.0 or not 0.0 < self.contact_floor < 0.1:
            raise NavParamsError("need 0 < knee_x0 < 1 and 0 < contact_floor < 0.1")
        if not 1 <= self.max_neighbours <= 10:
            raise NavParamsError("max_neighbours must be in 1..10 (2^m - 1 relations)")
        if len(set(self.g_hat)) != 3 or min(self.g_hat) <= 0 or self.w_rot < 0 or self.length_m <= 0:
            raise NavParamsError("g_hat needs 3 distinct positive entries; w_rot >= 0; length_m > 0")


@dataclass(frozen=True)
class NavEval:
    """psi_i and its derivatives for a batch of N agents (arrays, see module docstring)."""

    psi: np.ndarray  # (N,)
    dpsi: np.ndarray  # (N,6) se(3)* (rotation, translation)
    dpsi_dnbr: np.ndarray  # (N,n,3) d psi / d q_j, NED
    gamma: np.ndarray  # (N,)
    f: np.ndarray  # (N,)
    G: np.ndarray  # (N,) normalized, 1 in free space
    log_G: np.ndarray  # (N,)
    log_G_rel: np.ndarray  # (N,) relations part only (no camera factors)
    dlogG: np.ndarray  # (N,6) se(3)*
    dlogG_dnbr: np.ndarray  # (N,n,3)
    n_in_range: np.ndarray  # (N,) neighbours inside d_c taking part (<= max_neighbours)
    n_relations: np.ndarray  # (N,) relations enumerated per agent, 2^n_in - 1
    camera_cost: np.ndarray  # (N,) c_i of companion.core.camera (0 without a camera or neighbours in view)


# ----------------------------------------------------------------------------- pieces


def gamma_and_grad(R: np.ndarray, q: np.ndarray, R_d: np.ndarray, q_d: np.ndarray,
                   p: NavParams) -> tuple[np.ndarray, np.ndarray]:
    """gamma = w_R tr(Ghat(I - R_d^T R)) + |q - q_d|^2/l^2 and its se(3)* gradient
    (w_R (Ghat R_d^T R - R^T R_d Ghat)^vee, 2 R^T (q - q_d)/l^2) (PAPER_NOTES 1)."""
    Gh = np.diag(p.g_hat)
    M = Gh @ np.swapaxes(R_d, -1, -2) @ R
    e = q - q_d
    gam = p.w_rot * (sum(p.g_hat) - np.trace(M, axis1=-2, axis2=-1)) + np.sum(e * e, axis=-1) / p.length_m**2
    A = M - np.swapaxes(M, -1, -2)
    rot = p.w_rot * np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]], axis=-1)
    lin = 2.0 * np.einsum("...ji,...j->...i", R, e) / p.length_m**2
    return gam, np.concatenate([rot, lin], axis=-1)


def rpf(d2: np.ndarray, r_sum_m: np.ndarray, p: NavParams) -> tuple[np.ndarray, np.ndarray]:
    """Normalized, saturated RPF b(d^2) and db/d(d^2) (module docstring, PAPER_NOTES 2)."""
    dc2 = p.sensing_radius_m**2
    r2 = r_sum_m**2
    scale = 1.0 / (dc2 - r2)
    x = (d2 - r2) * scale
    x0 = p.knee_x0
    a = 2.0 / (1.0 + x0)
    y = a * x
    ye = p.contact_floor
    lin = x <= x0
    knee = (x > x0) & (x < 1.0)
    b = np.where(x >= 1.0, 1.0, np.where(knee, a * (x - (x - x0) ** 2 / (2.0 * (1.0 - x0))), y))
    db_dx = np.where(x >= 1.0, 0.0, np.where(knee, a * (1.0 - (x - x0) / (1.0 - x0)), a))
    inside = lin & (y < ye)
    ex = ye * np.exp(np.minimum(y, ye) / ye - 1.0)
    b = np.where(inside, ex, b)
    db_dx = np.where(inside, a * ex / ye, db_dx)
    return b, db_dx * scale


@lru_cache(maxsize=16)
def relation_structure(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Membership matrix (2^m - 1, m) of all non-empty slot subsets, and each one's level."""
    rows, levels = [], []
    for level in range(1, m + 1):
        for comb in itertools.combinations(range(m), level):
            row = np.zeros(m)
            row[list(comb)] = 1.0
            rows.append(row)
            levels.append(level)
    M = np.array(rows)
    M.setflags(write=False)
    lv = np.array(levels)
    lv.setflags(write=False)
    return M, lv


def relation_rpf(b: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """b_R = 1 - prod_{j in R}(1 - b_j) for all relations, and J = d b_R / d b_j (N, nrel, m).

    Our aggregation of a relation's binary RPFs (module docstring): zero iff every member
    is at contact (the paper's "a relation holds when all its binary relations vanish"),
    equal to the paper's sum b_j + b_k + ... to first order near contact, and exactly 1 as
    soon as one member is at or beyond the sensing radius (b_j = 1), so that far
    neighbours are neutral. The paper's raw sum is not: it makes G jump when a neighbour
    crosses d_c and multiplies a single neighbour's effect 2^(m-1) times.
    """
    M, _ = relation_structure(m)
    ell = np.log(np.maximum(1.0 - b, 1e-300))  # (N, m); b = 1 -> ~ -690, exp() -> 0
    sR = ell @ M.T  # log prod (1 - b_j) over members
    bR = 1.0 - np.exp(sR)
    J = M[None, :, :] * np.exp(sR[:, :, None] - ell[:, None, :])  # prod over the other members
    return bR, J


def rvf_log(b: np.ndarray, m: int, lam: float, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sum_R log h_R over all relations for slot RPFs b (N,m), its gradient d/db (N,m), and h.

    h_R = b_R + lam b_R (1 - b_R)/(b_R + C_R), C_R = B_Rc^(1/sigma) = exp((S_l - log b_R)/sigma),
    S_l the sum of log b_R' over level l. The factor (1 - b_R) (ours) makes h_R = 1 exactly
    for a relation with a member beyond d_c; the paper's switching property (h_R -> 0 iff
    b_R -> 0 while the complement stays positive) is unchanged.
    Derivative: with s = b + C, u = s + lam (1 - b),
    dlog h/db|_C = 1/b - lam (1 + C)/(s u), E = dlog h/dC = -lam (1 - b)/(s u),
    d/d b_R' (total) = dlog h_R'/db|_C + (T_l - E_R' C_R'/sigma)/b_R', T_l = sum_l E C/sigma.
    """
    M, lv = relation_structure(m)
    bR, J = relation_rpf(b, m)
    bR = np.maximum(bR, 1e-300)
    L = np.log(bR)
    onehot = (lv[:, None] == np.arange(1, m + 1)[None, :]).astype(float)  # (nrel, levels)
    S = L @ onehot
    logC = np.minimum((S @ onehot.T - L) / sigma, 700.0)
    C = np.exp(logC)
    s = bR + C
    one_b = 1.0 - bR
    u = s + lam * one_b
    loghR = L + np.log1p(lam * one_b / s)
    A = 1.0 / bR - lam * (1.0 + C) / (s * u)
    EC = -lam * one_b * (C / s) / u  # E * C without overflow
    T = (EC / sigma) @ onehot
    g = A + ((T @ onehot.T) - EC / sigma) / bR
    return loghR.sum(axis=-1), np.einsum("nr,nrj->nj", g, J), np.exp(loghR)


def f_and_grad(G: np.ndarray, p: NavParams) -> tuple[np.ndarray, np.ndarray]:
    """f(G) = a0 + a2 G^2 + a3 G^3 for G <= X else 0, and f'(G) (paper section III)."""
    X, a0 = p.x_threshold, p.a0
    a2, a3 = -3.0 * a0 / X**2, 2.0 * a0 / X**3
    on = G <= X
    return np.where(on, a0 + a2 * G**2 + a3 * G**3, 0.0), np.where(on, 2 * a2 * G + 3 * a3 * G**2, 0.0)


def psi_from(gamma: np.ndarray, G: np.ndarray, p: NavParams,
             cam: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """psi = N/(N^k + G)^(1/k), N = gamma + f(G) + G c; returns psi, dpsi/dN, dpsi/dG (total), f.

    c is the camera cost (``cam``, 0 if None). dpsi/dN = G D^(-1/k - 1),
    dpsi/dG|_N = -(1/k) N D^(-1/k - 1), D = N^k + G, and N depends on G through f and G c.
    """
    f, fp = f_and_grad(G, p)
    c = 0.0 if cam is None else cam
    N = gamma + f + G * c
    k = p.k
    Nk = N**k
    D = Nk + G
    Dp = D ** (-1.0 / k - 1.0)
    psi = N * D ** (-1.0 / k)
    P = G * Dp
    Q = P * (fp + c) - N * Dp / k
    return psi, P, Q, f


# ----------------------------------------------------------------------------- batched core


def _select_slots(q: np.ndarray, nbr_pos: np.ndarray, valid: np.ndarray, m: int) -> np.ndarray:
    """Indices (N, min(n, m)) of the nearest valid neighbours (invalid ranked last)."""
    d2 = np.sum((nbr_pos - q[:, None, :]) ** 2, axis=-1)
    d2 = np.where(valid, d2, np.inf)
    return np.argsort(d2, axis=1, kind="stable")[:, :m]


def log_G_batch(R: np.ndarray, q: np.ndarray, nbr_pos: np.ndarray, p: NavParams,
                nbr_valid: np.ndarray | None = None,
                nbr_radius_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """log G_i (N,), its se(3)* gradient (N,6), d log G/d q_j (N,n,3), neighbours in range (N,)
    and log G_i again (N,): the relations are all of G (the camera term is the cost c of
    :func:`evaluate`, not a factor of G); the fifth value is kept for callers of the
    relations-only part."""
    N, n = nbr_pos.shape[0], nbr_pos.shape[1]
    valid = np.ones((N, n), dtype=bool) if nbr_valid is None else np.asarray(nbr_valid, dtype=bool)
    rj = np.full((N, n), p.radius_m) if nbr_radius_m is None else np.asarray(nbr_radius_m, dtype=float)
    m = p.max_neighbours
    logG = np.zeros(N)
    dq_own = np.zeros((N, 3))  # world gradient w.r.t. own position
    drot = np.zeros((N, 3))
    dnbr = np.zeros((N, n, 3))
    n_in = np.zeros(N, dtype=int)
    if n > 0:
        idx = _select_slots(q, nbr_pos, valid, m)
        rows = np.arange(N)[:, None]
        P = nbr_pos[rows, idx]  # (N, ms, 3)
        diff = q[:, None, :] - P
        d2 = np.sum(diff * diff, axis=-1)
        b, db_dd2 = rpf(d2, p.radius_m + rj[rows, idx], p)
        vs = valid[rows, idx]
        b = np.where(vs, b, 1.0)
        db_dd2 = np.where(vs, db_dd2, 0.0)
        n_in = np.sum(b < 1.0, axis=1)
        # slots are sorted by distance, so the in-range neighbours come first; neighbours
        # with b = 1 are exactly neutral, so relations over the first max(n_in) slots give
        # every agent of the batch its exact G.
        ms = int(n_in.max())
        active = n_in > 0
        if ms > 0:
            sl, dsl, _ = rvf_log(b[active][:, :ms], ms, p.lambda_rvf, p.sigma_rvf)
            logG[active] = sl
            dlog_db = np.zeros((N, ms))
            dlog_db[active] = dsl
            idx, diff, db_dd2 = idx[:, :ms], diff[:, :ms], db_dd2[:, :ms]
            coef = (dlog_db * db_dd2)[..., None] * 2.0 * diff  # d log G / d q_own per slot
            dq_own += coef.sum(axis=1)
            dnbr[rows, idx] = -coef  # slot indices are distinct within a row
    lin = np.einsum("nji,nj->ni", R, dq_own)
    return logG, np.concatenate([drot, lin], axis=-1), dnbr, n_in, logG.copy()


def evaluate(R: np.ndarray, q: np.ndarray, R_d: np.ndarray, q_d: np.ndarray, nbr_pos: np.ndarray,
             params: NavParams, nbr_valid: np.ndarray | None = None,
             nbr_radius_m: np.ndarray | None = None, camera_target_margin: np.ndarray | None = None) -> NavEval:
    """psi_i, dpsi (se(3)*, (rotation, translation)) and dpsi/dq_j for N agents at once.

    dpsi = P (dgamma + G dc) + Q G dlogG and dpsi/dq_j = P G dc/dq_j + Q G dlogG/dq_j, with
    P, Q of :func:`psi_from` and c the camera cost (0 without a camera; ``camera_target_margin``
    (N,) its chi band per agent, camera.camera_cost).
    """
    R = np.asarray(R, dtype=float)
    q = np.asarray(q, dtype=float)
    nbr_pos = np.asarray(nbr_pos, dtype=float)
    gam, dgam = gamma_and_grad(R, q, np.asarray(R_d, dtype=float), np.asarray(q_d, dtype=float), params)
    logG, dlogG, dlogG_nbr, n_in, log_rel = log_G_batch(R, q, nbr_pos, params, nbr_valid, nbr_radius_m)
    G = np.exp(logG)
    N, n = nbr_pos.shape[0], nbr_pos.shape[1]
    if params.camera is not None and n > 0:
        valid = np.ones((N, n), dtype=bool) if nbr_valid is None else np.asarray(nbr_valid, dtype=bool)
        c, dc_rot, dc_q, dc_nbr = camera_cost(R, q, np.asarray(R_d, dtype=float), nbr_pos, valid, params.camera,
                                              params.w_rot, camera_target_margin)
        dc = np.concatenate([dc_rot, np.einsum("nji,nj->ni", R, dc_q)], axis=-1)
    else:
        c, dc, dc_nbr = np.zeros(N), np.zeros((N, 6)), np.zeros((N, n, 3))
    psi, P, Q, f = psi_from(gam, G, params, c)
    QG = Q * G
    PG = P * G
    dpsi = P[:, None] * dgam + PG[:, None] * dc + QG[:, None] * dlogG
    dnbr = PG[:, None, None] * dc_nbr + QG[:, None, None] * dlogG_nbr
    return NavEval(psi=psi, dpsi=dpsi, dpsi_dnbr=dnbr, gamma=gam, f=f, G=G, log_G=logG, log_G_rel=log_rel, dlogG=dlogG,
                   dlogG_dnbr=dlogG_nbr, n_in_range=n_in, n_relations=2 ** n_in - 1, camera_cost=c)


def dpsi_dt(ev: NavEval, nbr_vel_ned: np.ndarray) -> np.ndarray:
    """dpsi_i/dt = sum_j <dpsi_i/dq_j, q_dot_j> from neighbours' NED velocities (N,n,3)."""
    return np.einsum("nji,nji->n", ev.dpsi_dnbr, np.asarray(nbr_vel_ned, dtype=float))


# ----------------------------------------------------------------------------- single agent


def _one(R, q, R_d, q_d, nbr_pos, valid, radius):
    nbr = np.asarray(nbr_pos, dtype=float).reshape(1, -1, 3)
    v = None if valid is None else np.asarray(valid, dtype=bool).reshape(1, -1)
    r = None if radius is None else np.asarray(radius, dtype=float).reshape(1, -1)
    return (np.asarray(R, dtype=float)[None], np.asarray(q, dtype=float)[None],
            np.asarray(R_d, dtype=float)[None], np.asarray(q_d, dtype=float)[None], nbr, v, r)


def potential(R, q, R_d, q_d, nbr_pos, params: NavParams, nbr_valid=None, nbr_radius_m=None) -> float:
    """psi_i for one agent: R (3,3), q (3,), R_d (3,3), q_d (3,), nbr_pos (n,3) NED."""
    a = _one(R, q, R_d, q_d, nbr_pos, nbr_valid, nbr_radius_m)
    return float(evaluate(*a[:5], params, a[5], a[6]).psi[0])


def gradient(R, q, R_d, q_d, nbr_pos, params: NavParams, nbr_valid=None,
             nbr_radius_m=None) -> tuple[np.ndarray, np.ndarray]:
    """(dpsi (6,) in se(3)* (rotation, translation), dpsi/dq_j (n,3)) for one agent."""
    a = _one(R, q, R_d, q_d, nbr_pos, nbr_valid, nbr_radius_m)
    ev = evaluate(*a[:5], params, a[5], a[6])
    return ev.dpsi[0], ev.dpsi_dnbr[0]


def log_G(R, q, nbr_pos, params: NavParams, nbr_valid=None, nbr_radius_m=None,
          include_camera: bool = False) -> float:
    """log G_i (normalized: 0 in free space) for one agent at pose (R, q) among nbr_pos (n,3).

    ``include_camera`` is accepted for existing callers and changes nothing: the camera
    term is the cost c (:func:`camera_cost`), not a factor of G."""
    a = _one(R, q, R, q, nbr_pos, nbr_valid, nbr_radius_m)
    return float(log_G_batch(a[0], a[1], a[4], params, a[5], a[6])[0][0])


def G_value(R, q, nbr_pos, params: NavParams, nbr_valid=None, nbr_radius_m=None,
            include_camera: bool = False) -> float:
    """G_i = exp(log G_i) in (0, 1] (1 in free space; h_R <= b_R + lambda (1 - b_R) <= 1
    for lambda <= 1); the paper requires G_i > X
    (``params.x_threshold``) at every target configuration. ``include_camera``: see :func:`log_G`."""
    return math.exp(log_G(R, q, nbr_pos, params, nbr_valid, nbr_radius_m))


def camera_cost_value(R, q, nbr_pos, params: NavParams, nbr_valid=None, R_d=None) -> float:
    """c_i for one agent at pose (R, q) among nbr_pos (n,3): 0 iff no neighbour within the
    camera's range is inside its cone widened by the cost margin (companion.core.camera).
    At a target, c_i > 0 means the camera will turn away: g_di is then not the minimum of
    psi_i and the attitude settles beside it (what the mission validator should report)."""
    if params.camera is None:
        return 0.0
    a = _one(R, q, R, q, nbr_pos, nbr_valid, None)
    valid = np.ones(a[4].shape[:2], dtype=bool) if a[5] is None else a[5]
    Rd = a[0] if R_d is None else np.asarray(R_d, dtype=float)[None]
    return float(camera_cost(a[0], a[1], Rd, a[4], valid, params.camera, params.w_rot)[0][0])

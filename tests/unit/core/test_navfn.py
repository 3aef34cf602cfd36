"""Navigation function psi_i: every gradient against central differences, invariants.

Reference for gradients: central differences of the same scalar function along the
six group directions g exp(h e_k) (left-trivialized differential, DESIGN section 4) and
along the Euclidean axes of each neighbour position. Step h = 1e-6: truncation
~h^2 |f'''| ~ 1e-12 and round-off ~eps |f| / h ~ 2e-10 for |f| ~ 1; so we assert
|analytic - fd| <= 1e-6 (1 + |analytic|) which is far below any sign, factor or
missing-term error (those are O(|gradient|)). The generic configurations keep every
neighbour at least 1.7 m away; the steep band (r_i + r_j, 1.7 m] has its own tests
(*_near_contact) with the conditioning there stated; for the piecewise parts
(saturation knee at x0 and at d_c, f at X), a test that its pieces join C^1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from companion.core import navfn, se3
from companion.core.camera import camera_cost, camera_target_margin

H = 1e-6
P = navfn.NavParams()
P_NOCAM = navfn.NavParams(camera=None)
P_K3 = navfn.NavParams(k=3.0)


def _config(seed: int, n: int, spread_m: tuple[float, float] = (1.7, 9.0)):
    rng = np.random.default_rng(seed)
    R = se3.so3_exp(rng.normal(size=3))
    q = rng.normal(size=3) * 5.0
    dirs = rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    nbr = q + dirs * rng.uniform(*spread_m, size=(n, 1))
    # put one neighbour into the camera cone so the camera factor is active
    if n > 0:
        nbr[0] = q + R @ np.array([1.0, 0.1, -0.05]) * rng.uniform(2.0, 12.0)
    R_d = se3.so3_exp(rng.normal(size=3))
    q_d = q + rng.normal(size=3) * 3.0
    return R, q, R_d, q_d, nbr


def _group_fd(fun, R, q):
    out = np.zeros(6)
    for k in range(6):
        e = np.zeros(6)
        e[k] = H
        Rp, qp = se3.right_perturb(R, q, e)
        Rm, qm = se3.right_perturb(R, q, -e)
        out[k] = (fun(Rp, qp) - fun(Rm, qm)) / (2 * H)
    return out


def _nbr_fd(fun, nbr):
    out = np.zeros_like(nbr)
    for j in range(nbr.shape[0]):
        for a in range(3):
            p, m = nbr.copy(), nbr.copy()
            p[j, a] += H
            m[j, a] -= H
            out[j, a] = (fun(p) - fun(m)) / (2 * H)
    return out


def _close(analytic, fd):
    np.testing.assert_allclose(analytic, fd, rtol=0, atol=1e-6 * (1.0 + np.abs(analytic).max()))


seeds = st.integers(min_value=0, max_value=2**31 - 1)


@given(seeds)
@settings(max_examples=40, deadline=None)
def test_gamma_gradient(seed):
    """gamma's se(3)* gradient (PAPER_NOTES 1 formula) vs group central differences."""
    R, q, R_d, q_d, _ = _config(seed, 0)
    _, g = navfn.gamma_and_grad(R[None], q[None], R_d[None], q_d[None], P)
    fd = _group_fd(lambda R_, q_: navfn.gamma_and_grad(R_[None], q_[None], R_d[None], q_d[None], P)[0][0], R, q)
    _close(g[0], fd)


def test_gamma_erratum_sign_and_unique_zero():
    """gamma >= 0 with gamma = 0 only at g_d (the paper's printed tr(R R_d^T - I) is <= 0)."""
    rng = np.random.default_rng(7)
    R_d = se3.so3_exp(rng.normal(size=3))
    q_d = rng.normal(size=3)
    g0, d0 = navfn.gamma_and_grad(R_d[None], q_d[None], R_d[None], q_d[None], P)
    assert abs(g0[0]) < 1e-14 and np.abs(d0).max() < 1e-14
    for _ in range(500):
        R = se3.so3_exp(rng.normal(size=3) * 2)
        q = q_d + rng.normal(size=3) * 0.1
        g, _ = navfn.gamma_and_grad(R[None], q[None], R_d[None], q_d[None], P)
        assert g[0] > 0.0
    # the four rotations R_d diag(+-1) are the attitude critical points; distinct Ghat makes their values differ
    vals = []
    for s in ([1, -1, -1], [-1, 1, -1], [-1, -1, 1]):
        R = R_d @ np.diag(s)
        vals.append(navfn.gamma_and_grad(R[None], q_d[None], R_d[None], q_d[None], P)[0][0])
    assert len({round(v, 12) for v in vals}) == 3


@given(st.floats(min_value=0.3, max_value=90.0), st.floats(min_value=1.0, max_value=2.0))
@settings(max_examples=200, deadline=None)
def test_rpf_derivative(d2, r_sum):
    """db/d(d^2) of the normalized, saturated RPF vs central differences in d^2."""
    b, db = navfn.rpf(np.array([d2]), np.array([r_sum]), P)
    bp, _ = navfn.rpf(np.array([d2 + H]), np.array([r_sum]), P)
    bm, _ = navfn.rpf(np.array([d2 - H]), np.array([r_sum]), P)
    assert 0.0 < b[0] <= 1.0
    assert abs(db[0] - (bp[0] - bm[0]) / (2 * H)) <= 1e-6 * (1 + abs(db[0]))


def test_rpf_is_c1_at_every_joint_and_one_beyond_dc():
    """Value and slope continuous at the contact floor, the knee start x0 and at d_c."""
    r = np.array([1.5])
    dc2, r2 = P.sensing_radius_m**2, 2.25
    a = 2 / (1 + P.knee_x0)
    joints_x = [P.contact_floor / a, P.knee_x0, 1.0]
    for x in joints_x:
        d2 = r2 + x * (dc2 - r2)
        e = 1e-9
        bl, dl = navfn.rpf(np.array([d2 - e]), r, P)
        br, dr = navfn.rpf(np.array([d2 + e]), r, P)
        assert abs(bl[0] - br[0]) < 1e-9
        assert abs(dl[0] - dr[0]) < 1e-6 * (1 + abs(dl[0]))
    b, db = navfn.rpf(np.array([dc2, dc2 * 4]), np.array([1.5, 1.5]), P)
    assert np.all(b == 1.0) and np.all(db == 0.0)


@given(seeds, st.integers(min_value=1, max_value=6))
@settings(max_examples=40, deadline=None)
def test_rvf_gradient_wrt_slot_rpfs(seed, m):
    """d(sum log h_R)/d b_j (all relations and levels) vs central differences in b_j."""
    rng = np.random.default_rng(seed)
    b = rng.uniform(0.02, 0.98, size=(1, m))
    _, g, _ = navfn.rvf_log(b, m, P.lambda_rvf, P.sigma_rvf)
    fd = np.zeros(m)
    for j in range(m):
        bp, bm = b.copy(), b.copy()
        bp[0, j] += H
        bm[0, j] -= H
        fd[j] = (navfn.rvf_log(bp, m, P.lambda_rvf, P.sigma_rvf)[0][0]
                 - navfn.rvf_log(bm, m, P.lambda_rvf, P.sigma_rvf)[0][0]) / (2 * H)
    _close(g[0], fd)


def test_rvf_matches_paper_formula_by_explicit_enumeration():
    """Reference: h_R written out with Python sets and products (no log space), m = 4."""
    import itertools

    rng = np.random.default_rng(3)
    m, lam, sig = 4, P.lambda_rvf, P.sigma_rvf
    b = rng.uniform(0.05, 0.95, size=m)
    rels = [c for lv in range(1, m + 1) for c in itertools.combinations(range(m), lv)]
    bR = {c: 1 - math.prod(1 - b[j] for j in c) for c in rels}
    total = 0.0
    for c in rels:
        Bc = math.prod(bR[o] for o in rels if len(o) == len(c) and o != c)
        h = bR[c] + lam * bR[c] * (1 - bR[c]) / (bR[c] + Bc ** (1 / sig))
        total += math.log(h)
    got = navfn.rvf_log(b[None], m, lam, sig)[0][0]
    assert abs(got - total) < 1e-12
    assert navfn.relation_structure(m)[0].shape == (15, 4)
    assert navfn.relation_structure(6)[0].shape == (63, 6)  # PAPER_NOTES 3: levels 6, 15, 20, 15, 6, 1


@given(seeds, st.integers(min_value=1, max_value=7))
@settings(max_examples=30, deadline=None)
def test_logG_gradients(seed, n):
    """log G (relations + camera): se(3)* gradient and neighbour gradients vs differences."""
    R, q, _, _, nbr = _config(seed, n)
    lg = lambda R_, q_, nb=nbr: navfn.log_G(R_, q_, nb, P)  # noqa: E731
    out = navfn.log_G_batch(R[None], q[None], nbr[None], P)
    _close(out[1][0], _group_fd(lg, R, q))
    _close(out[2][0], _nbr_fd(lambda nb: navfn.log_G(R, q, nb, P), nbr))


# ----------------------------------------------------------------------------- steep band
# Near contact the barrier is log b ~ log(gap): with gap = d - (r_i + r_j), d log b/dd ~ 1/gap
# and the central difference's relative truncation error is h^2 |f'''|/(6 |f'|) ~ h^2/(3 gap^2).
# With h = 1e-6 m and gap >= 1e-3 m that is <= 3.3e-7, inside the 1e-6 (1 + |analytic|)
# tolerance, and round-off stays ~eps |log G|/h ~ 1e-8 against gradients >= 1. Below the
# contact floor (gap < ~1.5 cm here) b is exponential in y, so the log-gradient is bounded
# (~65 per m); the sampled gaps, log-uniform in [1e-3, 0.2] m, cover both sides of that joint.
GAP_M = (1e-3, 0.2)


def _near_contact_config(seed: int, n: int, n_near: int):
    """_config with n_near neighbours (after the camera one when n_near < n) moved to
    d = r_i + r_j + gap, gap log-uniform in GAP_M: the band (1.5, 1.7] m."""
    R, q, R_d, q_d, nbr = _config(seed, n)
    rng = np.random.default_rng(seed + 1)
    r_sum = 2 * P.radius_m
    first = 1 if n_near < n else 0
    for j in range(first, first + n_near):
        u = rng.normal(size=3)
        gap = math.exp(rng.uniform(math.log(GAP_M[0]), math.log(GAP_M[1])))
        nbr[j] = q + (r_sum + gap) * u / np.linalg.norm(u)
    return R, q, R_d, q_d, nbr


@given(seeds, st.integers(min_value=1, max_value=7), st.integers(min_value=1, max_value=2))
@settings(max_examples=40, deadline=None)
def test_logG_gradients_near_contact(seed, n, n_near):
    """log G (relations + camera; beta and h_R in the steep band) vs central differences."""
    n_near = min(n_near, n)
    R, q, _, _, nbr = _near_contact_config(seed, n, n_near)
    d = np.linalg.norm(nbr - q, axis=1)
    assert np.sum((d > 2 * P.radius_m) & (d <= 1.7 + 1e-12)) >= n_near  # the band is sampled
    out = navfn.log_G_batch(R[None], q[None], nbr[None], P)
    _close(out[1][0], _group_fd(lambda R_, q_: navfn.log_G(R_, q_, nbr, P), R, q))
    _close(out[2][0], _nbr_fd(lambda nb: navfn.log_G(R, q, nb, P), nbr))


@given(seeds, st.integers(min_value=1, max_value=7), st.integers(min_value=1, max_value=2),
       st.sampled_from(["default", "nocam", "k3"]))
@settings(max_examples=40, deadline=None)
def test_psi_gradients_near_contact(seed, n, n_near, which):
    """dpsi and dpsi/dq_j in the steep band: G < X there, so f is active (psi -> 1)."""
    p = {"default": P, "nocam": P_NOCAM, "k3": P_K3}[which]
    n_near = min(n_near, n)
    R, q, R_d, q_d, nbr = _near_contact_config(seed, n, n_near)
    ev = navfn.evaluate(R[None], q[None], R_d[None], q_d[None], nbr[None], p)
    assert ev.G[0] < p.x_threshold
    _close(ev.dpsi[0], _group_fd(lambda R_, q_: navfn.potential(R_, q_, R_d, q_d, nbr, p), R, q))
    _close(ev.dpsi_dnbr[0], _nbr_fd(lambda nb: navfn.potential(R, q, R_d, q_d, nb, p), nbr))


@given(seeds, st.integers(min_value=1, max_value=6))
@settings(max_examples=40, deadline=None)
def test_rvf_gradient_wrt_slot_rpfs_near_contact(seed, m):
    """d(sum log h_R)/d b_j with slot RPFs down to the band's values (b log-uniform in
    [3e-4, 0.98]; b(1.5 m + 1 mm) ~ 3.7e-4). log h ~ log b has |f'''/f'| ~ 2/b^2, so the step
    is relative, h_j = 1e-4 b_j: truncation ~ 3e-9 relative, round-off ~ 1e-11."""
    rng = np.random.default_rng(seed)
    b = np.exp(rng.uniform(math.log(3e-4), math.log(0.98), size=(1, m)))
    _, g, _ = navfn.rvf_log(b, m, P.lambda_rvf, P.sigma_rvf)
    fd = np.zeros(m)
    for j in range(m):
        hj = 1e-4 * b[0, j]
        bp, bm = b.copy(), b.copy()
        bp[0, j] += hj
        bm[0, j] -= hj
        fd[j] = (navfn.rvf_log(bp, m, P.lambda_rvf, P.sigma_rvf)[0][0]
                 - navfn.rvf_log(bm, m, P.lambda_rvf, P.sigma_rvf)[0][0]) / (2 * hj)
    _close(g[0], fd)


@given(st.floats(min_value=0.0, max_value=1.5))
@settings(max_examples=200, deadline=None)
def test_f_derivative_and_c1_at_X(G):
    """f'(G) vs central differences; f(X) = f'(X) = 0 (paper section III coefficients)."""
    assume(abs(G - P.x_threshold) > 1e-5)
    f, fp = navfn.f_and_grad(np.array([G]), P)
    fpl = navfn.f_and_grad(np.array([G + H]), P)[0][0]
    fmi = navfn.f_and_grad(np.array([G - H]), P)[0][0]
    assert abs(fp[0] - (fpl - fmi) / (2 * H)) < 1e-6
    fX, fpX = navfn.f_and_grad(np.array([P.x_threshold]), P)
    assert abs(fX[0]) < 1e-12 and abs(fpX[0]) < 1e-12
    assert navfn.f_and_grad(np.array([0.0]), P)[0][0] == P.a0


@given(seeds, st.integers(min_value=0, max_value=7), st.sampled_from(["default", "nocam", "k3"]))
@settings(max_examples=40, deadline=None)
def test_psi_gradients(seed, n, which):
    """dpsi (se(3)*) and dpsi/dq_j vs central differences, for k = 1 and k = 3, camera on/off."""
    p = {"default": P, "nocam": P_NOCAM, "k3": P_K3}[which]
    R, q, R_d, q_d, nbr = _config(seed, n)
    dpsi, dnbr = navfn.gradient(R, q, R_d, q_d, nbr, p)
    _close(dpsi, _group_fd(lambda R_, q_: navfn.potential(R_, q_, R_d, q_d, nbr, p), R, q))
    if n:
        _close(dnbr, _nbr_fd(lambda nb: navfn.potential(R, q, R_d, q_d, nb, p), nbr))


def test_psi_gradient_with_f_active():
    """Configurations with G < X (f active) still match differences (f enters via N)."""
    rng = np.random.default_rng(5)
    R, q = se3.so3_exp(rng.normal(size=3)), np.zeros(3)
    R_d, q_d = np.eye(3), np.array([3.0, -2.0, 1.0])
    hits = 0
    for d in np.linspace(1.6, 4.0, 25):
        u = rng.normal(size=3)
        nbr = np.vstack([d * u / np.linalg.norm(u), [[6.0, 5.0, 0.0]]])
        G = navfn.G_value(R, q, nbr, P)
        if not 0.01 < G < P.x_threshold:
            continue
        hits += 1
        dpsi, dnbr = navfn.gradient(R, q, R_d, q_d, nbr, P)
        _close(dpsi, _group_fd(lambda R_, q_: navfn.potential(R_, q_, R_d, q_d, nbr, P), R, q))
        _close(dnbr, _nbr_fd(lambda nb: navfn.potential(R, q, R_d, q_d, nb, P), nbr))
    assert hits >= 3


def test_free_space_G_is_one_and_far_neighbours_are_neutral():
    """G = 1 with nobody inside d_c (PAPER_NOTES 2); a neighbour beyond d_c changes nothing."""
    R, q = np.eye(3), np.zeros(3)
    far = np.array([[20.0, 0, 0], [0, 9.0, 0], [0, 0, -30.0]])
    assert navfn.G_value(R, q, far, P_NOCAM) == 1.0
    near = np.array([[0.0, 3.0, 0.5], [2.5, -1.0, 0.0]])
    g_near = navfn.log_G(R, q, near, P_NOCAM)
    g_both = navfn.log_G(R, q, np.vstack([near, far]), P_NOCAM)
    assert g_near < 0.0 and abs(g_near - g_both) < 1e-13


def test_G_continuous_when_neighbour_crosses_sensing_radius():
    """log G just inside vs just outside d_c differ by O(step) (no jump; PAPER_NOTES 3)."""
    R, q = np.eye(3), np.zeros(3)
    others = np.array([[0.0, 3.0, 0.0], [0.0, -2.5, 1.0]])
    dc = P.sensing_radius_m
    vals = [navfn.log_G(R, q, np.vstack([others, [[0.0, 0.0, dc + s]]]), P_NOCAM) for s in (-1e-6, 1e-6)]
    assert abs(vals[0] - vals[1]) < 1e-9


def test_G_vanishes_at_contact_and_psi_reaches_one():
    """Barrier: G -> 0 and psi -> 1 as a neighbour approaches r_i + r_j (paper section III)."""
    R, q = np.eye(3), np.zeros(3)
    R_d, q_d = np.eye(3), np.array([5.0, 0.0, 0.0])
    prev = None
    for d in (4.0, 3.0, 2.0, 1.6, 1.51, 1.5001):
        G = navfn.G_value(R, q, np.array([[0.0, d, 0.0]]), P_NOCAM)
        psi = navfn.potential(R, q, R_d, q_d, np.array([[0.0, d, 0.0]]), P_NOCAM)
        if prev is not None:
            assert G < prev
        prev = G
    assert G < 1e-3 and psi > 0.999


def test_relation_cap_and_batch_equals_single():
    """Batch evaluation equals per-agent calls; n_relations = 2^n_in - 1 with n_in <= cap."""
    rng = np.random.default_rng(11)
    cases = [_config(int(s), 7) for s in rng.integers(0, 1000, size=4)]
    R = np.stack([c[0] for c in cases])
    q = np.stack([c[1] for c in cases])
    R_d = np.stack([c[2] for c in cases])
    q_d = np.stack([c[3] for c in cases])
    nbr = np.stack([c[4] for c in cases])
    ev = navfn.evaluate(R, q, R_d, q_d, nbr, P)
    for i in range(4):
        assert abs(ev.psi[i] - navfn.potential(R[i], q[i], R_d[i], q_d[i], nbr[i], P)) < 1e-14
    assert np.all(ev.n_in_range <= P.max_neighbours)
    assert np.all(ev.n_relations == 2**ev.n_in_range - 1)


def test_G_value_and_camera_cost_checks_for_targets():
    """The validator's checks. G_i > X: targets 10 m apart (paper section V) give G = 1; G
    holds the relations only, so ``include_camera`` changes nothing. Whether a target's
    camera films a neighbour: camera_cost_value > 0, here for one on the boresight at 9 m
    (beyond d_c, inside the camera's full weight), equal to the closed form
    kappa w_R ((M - beta)/M)^2 with beta = cos(alpha) - 1; 0 for one 90 deg off."""
    R = np.eye(3)
    targets = np.array([[0.0, 10.0, 0.0], [10.0, 10.0, -5.0]])
    assert navfn.G_value(R, np.zeros(3), targets, P, include_camera=False) == 1.0
    on_axis = np.array([[9.0, 0.0, 0.0]])
    assert navfn.G_value(R, np.zeros(3), on_axis, P, include_camera=True) == 1.0
    cam = P.camera
    beta = math.cos(cam.half_angle_rad) - 1.0
    expect = cam.cost_gain * P.w_rot * ((cam.cost_margin - beta) / cam.cost_margin) ** 2
    assert abs(navfn.camera_cost_value(R, np.zeros(3), on_axis, P) - expect) < 1e-15
    assert navfn.camera_cost_value(R, np.zeros(3), np.array([[0.0, 9.0, 0.0]]), P) == 0.0
    assert navfn.camera_cost_value(R, np.zeros(3), on_axis, P_NOCAM) == 0.0


def test_params_validation():
    """Typed errors for inconsistent parameters."""
    with pytest.raises(navfn.NavParamsError):
        navfn.NavParams(g_hat=(1.0, 1.0, 0.5))
    with pytest.raises(navfn.NavParamsError):
        navfn.NavParams(sensing_radius_m=1.0)


# ----------------------------------------------------------------------------- camera cost
# Reference values written out from the camera module's formulas; gradients against central
# differences (same step and tolerance as above: h = 1e-6 on O(0.01-1) smooth functions).


def _cam_cost(R, q, R_d, nbr, cam=P.camera, valid=None):
    v = np.ones((1, len(nbr)), bool) if valid is None else valid
    return camera_cost(R[None], q[None], R_d[None], nbr[None], v, cam, P.w_rot)


def test_camera_cost_closed_form_values():
    """c = kappa w_R w(d) h(beta) chi(beta_d): h = ((M - beta)/M)^2 below M, 0 above; w = 1 inside
    fade_start, 1 - S(1/2) = 1/2 half way to range_m, 0 beyond; chi = 1 when j is within M of
    the TARGET boresight, 1 - S(1/2) = 1/2 half way through M_t beyond, 0 further; invalid
    neighbours add nothing."""
    cam = P.camera
    k = cam.cost_gain * P.w_rot
    M, Mt, ca = cam.cost_margin, cam.target_margin, math.cos(cam.half_angle_rad)
    R, q = np.eye(3), np.zeros(3)

    def at(beta, d):  # neighbour at d with c.u = cos(alpha) - beta, in the x-y plane
        ang = math.acos(ca - beta)
        return np.array([[d * math.cos(ang), d * math.sin(ang), 0.0]])

    mid_fade = 0.5 * (cam.fade_start_m + cam.range_m)
    cases = [(at(-0.1, 5.0), R, k * ((M + 0.1) / M) ** 2), (at(M / 2, 5.0), R, k / 4), (at(M, 5.0), R, 0.0),
             (at(M + 0.2, 5.0), R, 0.0), (at(M / 2, mid_fade), R, k / 8), (at(M / 2, cam.range_m + 0.1), R, 0.0)]
    # chi: turn the target so that j sits at beta_d = M + M_t/2, then beyond M + M_t
    for beta_d, factor in ((M + Mt / 2, 0.5), (M + Mt + 0.01, 0.0)):
        nbr = at(M / 2, 5.0)
        ang_j = math.atan2(nbr[0, 1], nbr[0, 0])
        R_d = se3.so3_exp(np.array([0.0, 0.0, ang_j - math.acos(ca - beta_d)]))
        cases.append((nbr, R_d, factor * k / 4))
    for nbr, R_d, expect in cases:
        c = _cam_cost(R, q, R_d, nbr)[0][0]
        assert abs(c - expect) < 1e-15, (nbr, expect, c)
    c, g_rot, g_q, g_n = _cam_cost(R, q, R, at(-0.1, 5.0), valid=np.zeros((1, 1), bool))
    assert c[0] == 0.0 and not g_rot.any() and not g_q.any() and not g_n.any()


def test_camera_band_follows_the_reference_speed():
    """camera_target_margin: M_t = target_margin with the reference at rest, target_margin_moving
    from moving_speed_m_s on, the smoothstep's midpoint (S(1/2) = 1/2) half way; and the cost uses
    each agent's own band: j 90 deg off the target boresight (beta_d = cos(alpha)), on the
    boresight itself, so chi = 1 - S((cos(alpha) - M)/M_t) with M_t per agent (closed form)."""
    cam = P.camera
    Mt0, Mt1, v1 = cam.target_margin, cam.target_margin_moving, cam.moving_speed_m_s
    band = camera_target_margin(np.array([0.0, v1 / 2, v1, 3 * v1]), cam)
    assert np.allclose(band, [Mt0, (Mt0 + Mt1) / 2, Mt1, Mt1], rtol=0, atol=1e-15)
    k = cam.cost_gain * P.w_rot
    M, ca = cam.cost_margin, math.cos(cam.half_angle_rad)
    R = se3.so3_exp(np.array([0.0, 0.0, math.pi / 2]))   # camera east, onto j
    nbr = np.array([[[0.0, 5.0, 0.0]]] * 2)                # j 5 m east; the target boresight north
    h = ((M - (ca - 1.0)) / M) ** 2
    c, *_ = camera_cost(np.stack([R, R]), np.zeros((2, 3)), np.stack([np.eye(3)] * 2), nbr, np.ones((2, 1), bool),
                        cam, P.w_rot, np.array([Mt0, Mt1]))
    for ci, mt in zip(c, (Mt0, Mt1)):
        t = (ca - M) / mt
        assert abs(ci - k * h * (1.0 - (3 * t * t - 2 * t ** 3))) < 1e-15
    assert c[1] > 2 * c[0]                                 # the moving band keeps j in the cost


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_camera_cost_gradients_with_a_band_per_agent(seed):
    """The band is a parameter (no gradient of its own): with M_t = target_margin_moving the
    gradients still match central differences."""
    R, q, R_d, nbr = _cam_config(seed)
    mt = np.array([P.camera.target_margin_moving])

    def cost(R_, q_, nb=nbr):
        return camera_cost(R_[None], q_[None], R_d[None], nb[None], np.ones((1, len(nb)), bool), P.camera, P.w_rot, mt)

    c, g_rot, g_q, g_n = cost(R, q)
    _close(np.concatenate([g_rot[0], R.T @ g_q[0]]), _group_fd(lambda R_, q_: cost(R_, q_)[0][0], R, q))
    _close(g_n[0], _nbr_fd(lambda nb: cost(R, q, nb)[0][0], nbr))


def _cam_config(seed: int, n: int = 4):
    """Own pose random; target attitude within ~0.6 rad of it (so chi runs through its band
    for some neighbours); neighbours around the boresight at 2..15 m, so that the cone, the
    cost band, the range fade and chi's band all appear."""
    rng = np.random.default_rng(seed)
    R = se3.so3_exp(rng.normal(size=3))
    q = rng.normal(size=3) * 3
    R_d = R @ se3.so3_exp(rng.normal(size=3) * 0.6)
    dirs = (R @ (np.array([1.0, 0.0, 0.0]) + rng.normal(size=(n, 3)) * 0.7).T).T
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    return R, q, R_d, q + dirs * rng.uniform(2.0, 15.0, size=(n, 1))


@given(seeds)
@settings(max_examples=60, deadline=None)
def test_camera_cost_gradients(seed):
    """dc/domega (left-trivialized), dc/dq (own, NED) and dc/dq_j vs central differences along
    g exp(h e_k) and the neighbours' axes."""
    R, q, R_d, nbr = _cam_config(seed)
    c, g_rot, g_q, g_n = _cam_cost(R, q, R_d, nbr)
    fd = _group_fd(lambda R_, q_: _cam_cost(R_, q_, R_d, nbr)[0][0], R, q)
    _close(np.concatenate([g_rot[0], R.T @ g_q[0]]), fd)
    _close(g_n[0], _nbr_fd(lambda nb: _cam_cost(R, q, R_d, nb)[0][0], nbr))


def test_camera_cost_gradient_cases_cover_every_band():
    """The configurations of the gradient test do exercise the cost: over 60 seeds some
    neighbours have h > 0 with chi = 1, some chi strictly between 0 and 1, some 0 < w < 1."""
    cam = P.camera
    hits = {"h_chi1": 0, "chi_band": 0, "fade": 0}
    for seed in range(60):
        R, q, R_d, nbr = _cam_config(seed)
        e = np.array(cam.boresight_frd)
        u = (nbr - q) / np.linalg.norm(nbr - q, axis=1)[:, None]
        d = np.linalg.norm(nbr - q, axis=1)
        beta = math.cos(cam.half_angle_rad) - u @ (R @ e)
        beta_d = math.cos(cam.half_angle_rad) - u @ (R_d @ e)
        live = beta < cam.cost_margin
        hits["h_chi1"] += int(np.sum(live & (beta_d < cam.cost_margin)))
        hits["chi_band"] += int(np.sum(live & (beta_d > cam.cost_margin) & (beta_d < cam.cost_margin + cam.target_margin)))
        hits["fade"] += int(np.sum(live & (d > cam.fade_start_m) & (d < cam.range_m)))
    assert min(hits.values()) >= 5, hits


@given(seeds, st.integers(min_value=1, max_value=5), st.sampled_from(["default", "k3"]))
@settings(max_examples=40, deadline=None)
def test_psi_gradients_with_camera_cost(seed, n, which):
    """dpsi and dpsi/dq_j with the camera cost active (c > 0 asserted): N = gamma + f + G c,
    k = 1 and k = 3, relations active (one neighbour within d_c)."""
    p = {"default": P, "k3": P_K3}[which]
    R, q, R_d, nbr = _cam_config(seed, n)
    nbr = np.vstack([nbr, q + R @ np.array([0.0, 3.0, 1.0])])  # within d_c, beside the camera
    q_d = q + np.random.default_rng(seed).normal(size=3) * 2
    ev = navfn.evaluate(R[None], q[None], R_d[None], q_d[None], nbr[None], p)
    assume(ev.camera_cost[0] > 1e-4)
    dpsi, dnbr = navfn.gradient(R, q, R_d, q_d, nbr, p)
    _close(dpsi, _group_fd(lambda R_, q_: navfn.potential(R_, q_, R_d, q_d, nbr, p), R, q))
    _close(dnbr, _nbr_fd(lambda nb: navfn.potential(R, q, R_d, q_d, nb, p), nbr))


def test_psi_with_camera_cost_written_out():
    """psi = N/(N + G) with N = gamma + f(G) + G c (k = 1), from gamma, G and c evaluated
    separately: the cost sits in the numerator, scaled by G."""
    R, q, R_d, nbr = _cam_config(3, 3)
    nbr = np.vstack([nbr, q + R @ np.array([0.0, 2.5, 0.5])])
    q_d = q + np.array([1.0, -2.0, 0.5])
    ev = navfn.evaluate(R[None], q[None], R_d[None], q_d[None], nbr[None], P)
    G = navfn.G_value(R, q, nbr, P)
    gam = navfn.gamma_and_grad(R[None], q[None], R_d[None], q_d[None], P)[0][0]
    c = _cam_cost(R, q, R_d, nbr)[0][0]
    f = navfn.f_and_grad(np.array([G]), P)[0][0]
    N = gam + f + G * c
    assert c > 0 and G < 1
    assert abs(ev.psi[0] - N / (N + G)) < 1e-14

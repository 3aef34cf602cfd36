"""SE(3) geometry against scipy's Rotation, closed forms and finite differences.

Tolerances: float64 round-off on O(1) quantities is ~1e-15 per operation; exp/log
chains of a few dozen operations stay below 1e-12, which is what we assert
(1e-9 near theta = pi, where the log is conditioned like 1/sin(theta)). Central
differences with step h have truncation error ~h^2 |f'''| and round-off ~eps/h; with
h = 1e-5 both are ~1e-10, so 1e-7 is a safe bound that still catches any sign or
factor error (those are O(1)).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from companion.core import se3

finite = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
vec6 = st.tuples(*(finite for _ in range(6))).map(np.array)
FD_STEP = 1e-5


def _rotvec_below_pi(w: np.ndarray) -> np.ndarray:
    """Map w into the open ball of radius pi - 1e-3 (log's principal branch)."""
    n = np.linalg.norm(w)
    return w if n < np.pi - 1e-3 else w * (np.pi - 1e-3) / n


def test_hat_vee_cross_product():
    """Reference: the definition hat(w) x = w x x (numpy.cross)."""
    rng = np.random.default_rng(1)
    w, x = rng.normal(size=(2, 50, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", se3.hat(w), x), np.cross(w, x), atol=1e-14)
    np.testing.assert_allclose(se3.vee(se3.hat(w)), w, atol=1e-15)


@pytest.mark.parametrize("shape_a, shape_b", [((3,), (3,)), ((50, 3), (50, 3)), ((4, 6, 3), (4, 6, 3)),
                                              ((3,), (4, 6, 3)), ((4, 1, 3), (1, 6, 3))])
def test_cross_matches_numpy_cross(shape_a, shape_b):
    """se3.cross (explicit components, used on the hot path instead of numpy.cross) equals
    numpy.cross, broadcasting included. Same products and differences in the same order, so
    the results agree to rounding: asserted 1e-15 on O(1) values."""
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=shape_a), rng.normal(size=shape_b)
    got = se3.cross(a, b)
    ref = np.cross(a, b)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)


@given(vec3)
@settings(max_examples=200, deadline=None)
def test_so3_exp_matches_scipy(w):
    """Reference: scipy Rotation.from_rotvec(w).as_matrix()."""
    np.testing.assert_allclose(se3.so3_exp(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-12)


@given(vec3)
@settings(max_examples=200, deadline=None)
def test_so3_log_matches_scipy_and_inverts_exp(w):
    """Reference: scipy as_rotvec (principal branch, |w| <= pi) and exp(log R) = R."""
    w = _rotvec_below_pi(w)
    R = Rotation.from_rotvec(w).as_matrix()
    np.testing.assert_allclose(se3.so3_log(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-10)
    np.testing.assert_allclose(se3.so3_exp(se3.so3_log(R)), R, atol=1e-12)


def test_so3_log_near_pi_and_tiny_angles():
    """Reference: scipy round trip at theta = pi - 1e-9, pi, 1e-9 and 0 (branch edges)."""
    rng = np.random.default_rng(2)
    for theta in (np.pi - 1e-9, np.pi, np.pi - 0.05, 1e-9, 0.0, 0.3):
        for _ in range(20):
            a = rng.normal(size=3)
            a /= np.linalg.norm(a)
            R = Rotation.from_rotvec(theta * a).as_matrix()
            np.testing.assert_allclose(se3.so3_exp(se3.so3_log(R)), R, atol=1e-9)
            assert abs(np.linalg.norm(se3.so3_log(R)) - theta) < 1e-8


def test_batched_shapes():
    """Batch in, batch out, same as a loop over elements (reference: the scalar path)."""
    rng = np.random.default_rng(3)
    w = rng.normal(size=(4, 5, 3))
    Rb = se3.so3_exp(w)
    assert Rb.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(Rb[2, 3], se3.so3_exp(w[2, 3]), atol=0)
    np.testing.assert_allclose(se3.so3_log(Rb)[1, 4], se3.so3_log(Rb[1, 4]), atol=1e-15)


@given(vec6)
@settings(max_examples=150, deadline=None)
def test_se3_exp_matches_matrix_exponential(xi):
    """Reference: scipy.linalg.expm of the 4x4 matrix [[hat w, v], [0, 0]]; log inverts exp."""
    from scipy.linalg import expm

    xi = np.concatenate([_rotvec_below_pi(xi[:3]), xi[3:]])
    R, q = se3.se3_exp(xi)
    np.testing.assert_allclose(se3.se3_matrix(R, q), expm(se3.se3_hat(xi)), atol=1e-11)
    np.testing.assert_allclose(se3.se3_log(R, q), xi, atol=1e-8)


@given(vec6, vec6)
@settings(max_examples=150, deadline=None)
def test_ad_is_matrix_commutator(xi, eta):
    """Reference: [hat xi, hat eta] of 4x4 matrices (definition ad_xi eta = [xi, eta])."""
    X, Y = se3.se3_hat(xi), se3.se3_hat(eta)
    C = X @ Y - Y @ X
    got = se3.ad(xi, eta)
    np.testing.assert_allclose(se3.se3_hat(got), C, atol=1e-12)
    np.testing.assert_allclose(se3.ad_matrix(xi) @ eta, got, atol=1e-12)


@given(vec6, vec6, vec6)
@settings(max_examples=150, deadline=None)
def test_ad_star_is_dual_of_ad(xi, mu, eta):
    """Reference: duality <ad*_xi mu, eta> = <mu, ad_xi eta> (defines ad*)."""
    lhs = se3.ad_star(xi, mu) @ eta
    rhs = mu @ se3.ad(xi, eta)
    assert abs(lhs - rhs) <= 1e-11 * (1.0 + abs(rhs))


@given(vec6, vec6)
@settings(max_examples=150, deadline=None)
def test_ad_star_equals_the_paper_as_printed(xi, mu):
    """Reference: the paper's section II formula typed as printed (numpy.cross),
    ad*_(xi, alpha)(mu, beta) = (mu x xi - alpha x beta, -xi x beta) with xi = w, alpha = v,
    mu = pi, beta = p. It agrees with se3.ad_star term by term (the docstring's claim);
    flipping the sign of either printed term fails this. Tolerance as for ad (rounding)."""
    w, v, pi, p = xi[:3], xi[3:], mu[:3], mu[3:]
    printed = np.concatenate([np.cross(pi, w) - np.cross(v, p), -np.cross(w, p)])
    np.testing.assert_allclose(se3.ad_star(xi, mu), printed, atol=1e-12)
    wrong = np.concatenate([np.cross(pi, w) + np.cross(v, p), -np.cross(w, p)])  # the sign the old docstring suggested
    if np.linalg.norm(np.cross(v, p)) > 1e-6:
        assert not np.allclose(se3.ad_star(xi, mu), wrong, atol=1e-12)


@given(vec6)
@settings(max_examples=100, deadline=None)
def test_ad_star_inertia_does_no_work(xi):
    """PAPER_NOTES 11: <ad*_xi(II xi), xi> = 0 for any inertia (here a random SPD J, m)."""
    J = np.array([[0.02, 0.001, 0.0], [0.001, 0.025, 0.002], [0.0, 0.002, 0.04]])
    m = 1.3
    val = se3.ad_star(xi, se3.inertia_map(J, m, xi)) @ xi
    assert abs(val) < 1e-12


def test_euler_poincare_equals_newton_euler():
    """II# ad*_xi(II xi) = (J^-1 (J w x w), v x w) (DESIGN section 4: Newton-Euler in body)."""
    rng = np.random.default_rng(4)
    J = np.diag([0.02, 0.02, 0.04])
    m = 1.3
    for _ in range(20):
        xi = rng.normal(size=6)
        w, v = xi[:3], xi[3:]
        got = se3.inertia_sharp(J, m, se3.ad_star(xi, se3.inertia_map(J, m, xi)))
        np.testing.assert_allclose(got[:3], np.linalg.solve(J, np.cross(J @ w, w)), atol=1e-12)
        np.testing.assert_allclose(got[3:], np.cross(v, w), atol=1e-12)
        np.testing.assert_allclose(se3.inertia_map(J, m, se3.inertia_sharp(J, m, xi)), xi, atol=1e-12)


def test_Ad_matches_conjugation():
    """Reference: g hat(xi) g^-1 = hat(Ad_g xi) with 4x4 matrices."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        R = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
        q = rng.normal(size=3)
        xi = rng.normal(size=6)
        g = se3.se3_matrix(R, q)
        lhs = g @ se3.se3_hat(xi) @ np.linalg.inv(g)
        np.testing.assert_allclose(se3.se3_hat(se3.Ad_matrix(R, q) @ xi), lhs, atol=1e-12)


@given(vec3, vec3)
@settings(max_examples=100, deadline=None)
def test_right_jacobian_by_finite_differences(w, d):
    """Reference: central differences of exp(-w) exp(w + h d) ~ I + h hat(J_r(w) d)."""
    w = _rotvec_below_pi(w) * 0.9
    h = FD_STEP
    Rp = se3.so3_exp(w).T @ se3.so3_exp(w + h * d)
    Rm = se3.so3_exp(w).T @ se3.so3_exp(w - h * d)
    fd = se3.vee((Rp - Rm) / (2 * h))
    np.testing.assert_allclose(fd, se3.so3_right_jacobian(w) @ d, atol=1e-7 * (1 + np.linalg.norm(d)))
    np.testing.assert_allclose(se3.so3_right_jacobian_inv(w) @ se3.so3_right_jacobian(w), np.eye(3), atol=1e-10)


@given(vec3, vec3, vec3, vec6)
@settings(max_examples=100, deadline=None)
def test_left_trivialize_matches_group_finite_differences(w, q, a, eta):
    """Reference: d/de f(g exp(e eta)) by central differences, for f = a.(R e1) + |q|^2/2.

    Euclidean partials: df/dR = a e1^T, df/dq = q.
    """
    R = se3.so3_exp(w)
    f = lambda R_, q_: a @ R_[:, 0] + 0.5 * q_ @ q_  # noqa: E731
    dfdR = np.outer(a, [1.0, 0.0, 0.0])
    cov = se3.left_trivialize(R, dfdR, q)
    h = FD_STEP
    Rp, qp = se3.right_perturb(R, q, h * eta)
    Rm, qm = se3.right_perturb(R, q, -h * eta)
    fd = (f(Rp, qp) - f(Rm, qm)) / (2 * h)
    assert abs(fd - cov @ eta) < 1e-7 * (1.0 + np.abs(a).sum() + np.abs(q).sum()) * (1 + np.abs(eta).sum())


def test_core_modules_import_no_io():
    """STYLE habit 1 / issue 4: the navigation core is pure. Reference: sys.modules of a fresh
    interpreter after importing the modules (no pymavlink, sockets, asyncio, subprocess)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "import companion.core.se3, companion.core.navfn, companion.core.camera\n"
            "import companion.core.control, companion.core.reference, companion.core.agent_sim\n"
            "bad = [m for m in ('pymavlink', 'socket', 'asyncio', 'subprocess', 'threading') if m in sys.modules]\n"
            "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == ""

"""Golden vectors pinning the frame conventions (DESIGN §3).

References: the conventions themselves — NED world, FRD body, quaternion [w, x, y, z]
Hamilton rotating body -> NED (MAVLink SET_ATTITUDE_TARGET.q). Exact rotations, so the
tolerance is floating-point round-off (1e-12).
"""

import numpy as np
from numpy.testing import assert_allclose

from companion.core.quad_mapping import attitude_from_force, matrix_from_quat_wxyz, quat_wxyz_from_matrix
from companion.units import G0_M_S2


def test_90_deg_yaw_maps_body_x_to_east():
    half = np.pi / 4
    q = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])  # +90° about NED z (down): north -> east
    R = matrix_from_quat_wxyz(q)
    assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    assert_allclose(R @ [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], atol=1e-12)  # body right -> south
    assert_allclose(R @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], atol=1e-12)


def test_thrust_along_body_minus_z_lifts():
    """Below its target the law asks for more than hover thrust, with the body z axis
    pointing down, so the rotor force R·(0, 0, −T) points up (negative NED z)."""
    from companion.core import control, navfn
    from companion.core.quad_mapping import QuadParams, law_to_quad

    nav, ctrl = navfn.NavParams(camera=None), control.ControlParams()
    I = np.eye(3)[None]
    z = np.zeros((1, 3))
    out = control.control_law(I, z, z, z, I, np.array([[0.0, 0.0, -5.0]]), np.zeros((1, 0, 3)), np.zeros((1, 0, 3)),
                              nav, ctrl)
    sp = law_to_quad(np.eye(3), out.u[0, 3:], out.nav.dpsi[0, :3], ctrl.mass_kg, 1.0, QuadParams())
    R = matrix_from_quat_wxyz(sp.quat_wxyz)
    assert sp.thrust_n > ctrl.mass_kg * G0_M_S2
    assert_allclose(R @ [0, 0, 1], [0, 0, 1], atol=1e-12)  # level, body z down
    force_ned = R @ np.array([0.0, 0.0, -sp.thrust_n])
    assert force_ned[2] < -ctrl.mass_kg * G0_M_S2  # net upward beyond gravity: it climbs


def test_hover_force_gives_level_attitude_at_heading():
    m = 1.3
    for yaw in (0.0, 0.7, -2.5):
        q, T = attitude_from_force(np.array([0.0, 0.0, -m * G0_M_S2]), yaw)
        R = matrix_from_quat_wxyz(q)
        assert_allclose(T, m * G0_M_S2, rtol=1e-12)
        assert_allclose(R @ [0, 0, 1], [0, 0, 1], atol=1e-12)
        assert_allclose(R @ [1, 0, 0], [np.cos(yaw), np.sin(yaw), 0.0], atol=1e-12)


def test_quaternion_round_trip_and_sign():
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q2 = quat_wxyz_from_matrix(matrix_from_quat_wxyz(q))
        assert q2[0] >= 0
        assert_allclose(q2, q if q[0] >= 0 else -q, atol=1e-12)

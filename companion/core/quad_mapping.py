"""Quadrotor mapping: a desired force and heading -> attitude + collective thrust.

A multirotor produces force only along its body -z (FRD). Given the force the rotors
must deliver, F_ned (N), and a heading yaw (rad, from north towards east):

- thrust T = |F| (we command the attitude that aligns -z_body with F),
- z_body = -F/|F|, x_body = the heading projected orthogonally to z_body,
  y_body = z_body × x_body, R = [x y z] (columns), rotating body -> NED.

Normalized thrust for SET_ATTITUDE_TARGET goes through the hover throttle (PX4
MPC_THR_HOVER, read from the vehicle): thrust_norm = thr_hover · T / (m g). This is
exact for a rotor set whose thrust is linear in the normalized command; any curvature or
a wrong MPC_THR_HOVER is a model error the outer loop's integral (and later the GP)
absorbs.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from companion.units import G0_M_S2


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> NED) -> quaternion [w, x, y, z], w ≥ 0."""
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def matrix_from_quat_wxyz(q_wxyz: np.ndarray) -> np.ndarray:
    """Quaternion [w, x, y, z] (body -> NED) -> rotation matrix."""
    w, x, y, z = q_wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def yaw_from_quat_wxyz(q_wxyz: np.ndarray) -> float:
    """Heading [rad] of the body x axis projected on the horizontal plane."""
    R = matrix_from_quat_wxyz(q_wxyz)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def attitude_from_force(force_ned_n: np.ndarray, yaw_rad: float) -> tuple[np.ndarray, float]:
    """Attitude (quaternion wxyz, body -> NED) and thrust [N] that deliver ``force_ned_n``."""
    f = np.asarray(force_ned_n, float)
    thrust = float(np.linalg.norm(f))
    if thrust < 1e-9:
        z_b = np.array([0.0, 0.0, 1.0])
    else:
        z_b = -f / thrust
    heading = np.array([np.cos(yaw_rad), np.sin(yaw_rad), 0.0])
    y_b = np.cross(z_b, heading)
    n = np.linalg.norm(y_b)
    if n < 1e-6:  # thrust axis horizontal along the heading: pick any orthogonal axis
        y_b = np.cross(z_b, np.array([0.0, 0.0, 1.0]))
        n = np.linalg.norm(y_b)
    y_b /= n
    x_b = np.cross(y_b, z_b)
    R = np.column_stack([x_b, y_b, z_b])
    return quat_wxyz_from_matrix(R), thrust


def thrust_to_normalized(thrust_n: float, mass_kg: float, hover_throttle: float) -> float:
    """Collective thrust [N] -> normalized thrust in [0, 1] through the hover throttle."""
    if not 0.0 < hover_throttle < 1.0:
        raise ValueError(f"hover throttle must be in (0, 1), got {hover_throttle}")
    return float(np.clip(hover_throttle * thrust_n / (mass_kg * G0_M_S2), 0.0, 1.0))

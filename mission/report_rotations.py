"""The report's rotations and camera cone: its own implementation, since the report checks the
companion and must not share its math.

Quaternions [w, x, y, z] body FRD -> NED, positions NED [m], as everywhere in :mod:`mission.report`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["angle_between_quats_deg", "camera_in_cone", "quat_to_euler_deg", "quat_to_matrix"]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) [w, x, y, z], body -> NED."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def quat_to_euler_deg(q: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) [deg], ZYX (aerospace) angles of quaternions (..., 4) [w, x, y, z]."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack([roll, pitch, yaw], axis=-1))


def angle_between_quats_deg(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle [deg] taking attitude q1 to q2 (both (..., 4), either sign)."""
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    dot = np.abs(np.sum(a * b, axis=-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def camera_in_cone(quat_obs: np.ndarray, pos_obs_ned: np.ndarray, pos_other_ned: np.ndarray,
                   half_angle_deg: float, range_m: float) -> np.ndarray:
    """True where the other vehicle is inside the observer's camera cone (boresight body +x).

    Shapes: quat_obs (T, 4), pos_obs_ned (T, 3), pos_other_ned (T, 3); NaN rows give False.
    """
    boresight_ned = quat_to_matrix(quat_obs)[..., :, 0]
    d = pos_other_ned - pos_obs_ned
    dist = np.linalg.norm(d, axis=-1)
    with np.errstate(invalid="ignore"):
        inside = (dist <= range_m) & (dist > 0) & (
            np.sum(d * boresight_ned, axis=-1) >= dist * math.cos(math.radians(half_angle_deg)))
    return np.asarray(inside & np.isfinite(dist), dtype=bool)

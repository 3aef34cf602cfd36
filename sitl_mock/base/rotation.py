"""Rotations of the mock: quaternions [w, x, y, z] (Hamilton, body FRD -> NED), their
matrices, Euler angles and headings. The bottom of the mock's plant and flight control:
numpy and scipy only, nothing else of the mock.

Vectorized helpers take (N, 4) arrays; ``yaw_of`` and ``euler_zyx_rad`` take one
quaternion (a 4-sequence) and return floats, for the per-message paths. scipy's Rotation
uses [x, y, z, w] and is converted only by ``quat_wxyz_to_rotation`` /
``rotation_to_quat_wxyz``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation


def _dcm_coeffs() -> np.ndarray:
    """(16, 9) C with R.flat = (q q^T).flat @ C (homogeneous quaternion-to-DCM form)."""
    c = np.zeros((4, 4, 9))
    w, x, y, z = range(4)

    def put(i: int, j: int, k: int, v: float) -> None:
        c[i, j, k] += v
        c[j, i, k] += v

    for k, signs in ((0, (1, 1, -1, -1)), (4, (1, -1, 1, -1)), (8, (1, -1, -1, 1))):
        for i, sign in enumerate(signs):
            c[i, i, k] = sign  # R00 = ww + xx - yy - zz, R11, R22 alike
    for i, j, k, v in ((x, y, 1, 1.0), (w, z, 1, -1.0),   # R01 = 2(xy - wz)
                       (x, z, 2, 1.0), (w, y, 2, 1.0),    # R02 = 2(xz + wy)
                       (x, y, 3, 1.0), (w, z, 3, 1.0),    # R10 = 2(xy + wz)
                       (y, z, 5, 1.0), (w, x, 5, -1.0),   # R12 = 2(yz - wx)
                       (x, z, 6, 1.0), (w, y, 6, -1.0),   # R20 = 2(xz - wy)
                       (y, z, 7, 1.0), (w, x, 7, 1.0)):   # R21 = 2(yz + wx)
        put(i, j, k, v)
    return c.reshape(16, 9)


def _hamilton_coeffs() -> np.ndarray:
    """(16, 4) H with (p (x) r) = (p r^T).flat @ H (Hamilton product)."""
    h = np.zeros((4, 4, 4))
    # w = pw rw - px rx - py ry - pz rz
    h[0, 0, 0], h[1, 1, 0], h[2, 2, 0], h[3, 3, 0] = 1, -1, -1, -1
    # x = pw rx + px rw + py rz - pz ry
    h[0, 1, 1], h[1, 0, 1], h[2, 3, 1], h[3, 2, 1] = 1, 1, 1, -1
    # y = pw ry - px rz + py rw + pz rx
    h[0, 2, 2], h[1, 3, 2], h[2, 0, 2], h[3, 1, 2] = 1, -1, 1, 1
    # z = pw rz + px ry - py rx + pz rw
    h[0, 3, 3], h[1, 2, 3], h[2, 1, 3], h[3, 0, 3] = 1, 1, -1, 1
    return h.reshape(16, 4)


DCM_COEFFS = _dcm_coeffs()
"""(16, 9): R(q).flat = (q q^T).flat @ DCM_COEFFS (row-major R, homogeneous form)."""
_HAM_H = _hamilton_coeffs()
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
_ONES3 = np.ones(3)
_ONES4 = np.ones(4)


def quat_to_dcm(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices R (body -> NED) from (N, 4) unit quaternions [w,x,y,z]."""
    outer = quat_wxyz[:, :, None] * quat_wxyz[:, None, :]
    return (outer.reshape(-1, 16) @ DCM_COEFFS).reshape(-1, 3, 3)


def quat_mul(p_wxyz: np.ndarray, r_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4) Hamilton product p (x) r of (N, 4) quaternions [w, x, y, z]."""
    outer = p_wxyz[:, :, None] * r_wxyz[:, None, :]
    return outer.reshape(-1, 16) @ _HAM_H


def quat_conj(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4) conjugate (inverse for unit quaternions)."""
    return quat_wxyz * _CONJ


def quat_exp(rotvec: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternion exp(theta / 2) = [cos(a/2), sin(a/2) theta / a] of (N, 3)
    rotation vectors theta [rad], a = |theta| (a tiny offset keeps a = 0 finite; then
    theta = 0 and the vector part is 0 as it should be)."""
    angle = np.sqrt((rotvec * rotvec) @ _ONES3)
    half = 0.5 * angle
    out = np.empty((rotvec.shape[0], 4))
    out[:, 0] = np.cos(half)
    out[:, 1:] = rotvec * (np.sin(half) / (angle + 1e-300))[:, None]
    return out


def quat_normalize(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions scaled to unit norm."""
    return quat_wxyz * (1.0 / np.sqrt((quat_wxyz * quat_wxyz) @ _ONES4))[:, None]


def quat_yaw_rad(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N,) heading (ZYX yaw) [rad] of body -> NED quaternions (``yaw_of`` on arrays)."""
    w, x, y, z = quat_wxyz.T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_yaw(yaw_rad: np.ndarray) -> np.ndarray:
    """(N, 4) level attitude with heading ``yaw_rad`` [rad]."""
    yaw_rad = np.asarray(yaw_rad, dtype=float).reshape(-1)
    out = np.zeros((yaw_rad.shape[0], 4))
    out[:, 0] = np.cos(0.5 * yaw_rad)
    out[:, 3] = np.sin(0.5 * yaw_rad)
    return out


def yaw_of(q_wxyz: Sequence[float]) -> float:
    """Heading (ZYX yaw) [rad] of one body -> NED quaternion [w, x, y, z]."""
    w, x, y, z = q_wxyz
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def euler_zyx_rad(q_wxyz: Sequence[float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad], ZYX Euler angles of one body -> NED quaternion
    [w, x, y, z] (MAVLink ATTITUDE's angles); pitch is clamped at +/- 90 deg."""
    w, x, y, z = q_wxyz
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch, yaw_of(q_wxyz)


def quat_wxyz_to_rotation(quat_wxyz: np.ndarray) -> Rotation:
    """scipy Rotation from [w, x, y, z] quaternions (the one place the order is swapped)."""
    q = np.asarray(quat_wxyz, dtype=float)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def rotation_to_quat_wxyz(rotation: Rotation) -> np.ndarray:
    """[w, x, y, z] quaternions (w >= 0) from a scipy Rotation."""
    q = np.atleast_2d(rotation.as_quat())[:, [3, 0, 1, 2]]
    return q * np.where(q[:, :1] < 0.0, -1.0, 1.0)

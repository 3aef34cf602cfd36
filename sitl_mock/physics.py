"""Rigid-body physics of N quadrotors on SE(3), struct-of-arrays, vectorized over vehicles.

State (``BodyStates``): position and velocity in NED, attitude quaternion [w, x, y, z]
(Hamilton, body FRD -> NED: v_ned = R(q) v_frd), body rates in FRD, rotor thrusts.

One ``step`` (fixed dt, inputs held over the step):
1. motors: exact first-order lag towards the saturated command (rotors.motor_step);
2. wrench: rotor thrusts x ground effect -> collective thrust along -z_FRD and torques;
3. forces: thrust + rotor drag (FRD) + parasitic drag + external disturbance (NED) +
   gravity; translation integrated exactly for the acceleration held over the step
   (p += v dt + a dt^2 / 2, v += a dt), so free fall is exact;
4. rotation: Euler's equations J w' = tau - w x J w (diagonal J) by Heun's method
   (2nd order), attitude by the exact quaternion exponential of the mean body rate,
   q <- q (x) exp(w_mean dt), then renormalized;
5. ground contact (ground plane z = 0): a vehicle whose new z is >= 0 is put on the
   ground: z = 0, velocity and body rates zero (sticky, perfectly inelastic: no
   penetration, no bounce, no sliding), attitude levelled to its heading. It leaves the
   ground only when the thrust lifts it (the unconstrained step ends above ground).

The specific force (what an accelerometer measures, FRD, m/s^2) is returned with the
new state: R^T (a - g e_z); (0, 0, -g) for a vehicle resting level on the ground.

Implementations: ``step_numpy`` (vectorized numpy, the reference) and ``step_compiled``
(``kernels.physics_kernel``, compiled by numba when installed); ``step`` picks the compiled
one when numba is available. They agree to 1e-12 (tests/unit/sitl_mock/test_physics_kernels.py).
For a whole control tick with the inner flight control use ``inner_loop.run_inner_loop``.

Quaternion helpers (quat_mul, quat_to_dcm, ...) live here too; scipy's Rotation uses
[x, y, z, w] and is converted only by ``quat_wxyz_to_rotation`` / ``rotation_to_quat_wxyz``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from sitl_mock import aero, kernels, rotors
from sitl_mock._jit import HAVE_JIT
from sitl_mock.params import PhysicsConfig


class PhysicsError(ValueError):
    """Raised for malformed physics inputs (shapes, non-finite values)."""


# ---------------------------------------------------------------- quaternion helpers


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


_DCM_C = _dcm_coeffs()
DCM_COEFFS = _DCM_C
"""(16, 9): R(q).flat = (q q^T).flat @ DCM_COEFFS (row-major R, homogeneous form)."""
_HAM_H = _hamilton_coeffs()
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
_ONES3 = np.ones(3)
_ONES4 = np.ones(4)


def quat_to_dcm(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices R (body -> NED) from (N, 4) unit quaternions [w,x,y,z]."""
    outer = quat_wxyz[:, :, None] * quat_wxyz[:, None, :]
    return (outer.reshape(-1, 16) @ _DCM_C).reshape(-1, 3, 3)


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
    """(N,) heading (ZYX yaw) [rad] of body -> NED quaternions."""
    w, x, y, z = quat_wxyz.T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_yaw(yaw_rad: np.ndarray) -> np.ndarray:
    """(N, 4) level attitude with heading ``yaw_rad`` [rad]."""
    yaw_rad = np.asarray(yaw_rad, dtype=float).reshape(-1)
    out = np.zeros((yaw_rad.shape[0], 4))
    out[:, 0] = np.cos(0.5 * yaw_rad)
    out[:, 3] = np.sin(0.5 * yaw_rad)
    return out


def quat_wxyz_to_rotation(quat_wxyz: np.ndarray) -> Rotation:
    """scipy Rotation from [w, x, y, z] quaternions (the one place the order is swapped)."""
    q = np.asarray(quat_wxyz, dtype=float)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def rotation_to_quat_wxyz(rotation: Rotation) -> np.ndarray:
    """[w, x, y, z] quaternions (w >= 0) from a scipy Rotation."""
    q = np.atleast_2d(rotation.as_quat())[:, [3, 0, 1, 2]]
    return q * np.where(q[:, :1] < 0.0, -1.0, 1.0)


# ---------------------------------------------------------------- state


@dataclass(frozen=True)
class BodyStates:
    """True state of N vehicles (struct of arrays).

    pos_ned_m (N, 3) [m]; vel_ned_m_s (N, 3) [m/s]; quat_wxyz (N, 4) body FRD -> NED;
    omega_frd_rad_s (N, 3) body rates [rad/s]; rotor_thrust_n (N, 4) thrust of each rotor
    (PX4 quad-X order) [N]; on_ground (N,) bool, resting in contact with z = 0.
    """

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    quat_wxyz: np.ndarray
    omega_frd_rad_s: np.ndarray
    rotor_thrust_n: np.ndarray
    on_ground: np.ndarray

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.pos_ned_m.shape[0]

    @classmethod
    def at_rest(cls, pos_ned_m: np.ndarray, yaw_rad: np.ndarray | None = None) -> "BodyStates":
        """N vehicles at rest, level, motors stopped; on the ground where z >= 0."""
        pos = np.array(pos_ned_m, dtype=float).reshape(-1, 3)
        n = pos.shape[0]
        yaw = np.zeros(n) if yaw_rad is None else np.asarray(yaw_rad, dtype=float).reshape(n)
        on_ground = pos[:, 2] >= 0.0
        pos[on_ground, 2] = 0.0
        return cls(pos, np.zeros((n, 3)), quat_from_yaw(yaw), np.zeros((n, 3)),
                   np.zeros((n, 4)), on_ground)

    def validate(self) -> None:
        """Raise PhysicsError unless shapes agree and every value is finite."""
        n = self.n
        shapes = {"pos_ned_m": (n, 3), "vel_ned_m_s": (n, 3), "quat_wxyz": (n, 4),
                  "omega_frd_rad_s": (n, 3), "rotor_thrust_n": (n, 4), "on_ground": (n,)}
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value.shape != shape:
                raise PhysicsError(f"{name} has shape {value.shape}, expected {shape}")
            if value.dtype != bool and not np.all(np.isfinite(value)):
                raise PhysicsError(f"{name} has non-finite values")


# ---------------------------------------------------------------- step


@dataclass(frozen=True)
class _Compiled:
    """Per-(config, dt) constants of the hot loop."""

    config: PhysicsConfig
    dt_s: float
    alloc_t: np.ndarray
    inv_mass: float
    inv_inertia: np.ndarray
    gyro_matrix: np.ndarray
    gain_up: float
    gain_down: float
    rotor_max_thrust_n: float
    hover_rotor_thrust_n: float
    rotor_drag_coeff: np.ndarray
    parasitic_coeff: float
    gravity_ned: np.ndarray
    kernel: tuple = ()


_CACHE: dict[tuple[int, float], _Compiled] = {}


def _compiled(config: PhysicsConfig, dt_s: float) -> _Compiled:
    key = (id(config), dt_s)
    hit = _CACHE.get(key)
    if hit is not None and hit.config is config:
        return hit
    if not dt_s > 0.0:
        raise PhysicsError(f"dt_s must be positive, got {dt_s}")
    af = config.airframe
    j = np.asarray(af.inertia_diag_kg_m2, dtype=float)
    up, down = rotors.lag_gains(af, dt_s)
    comp = _Compiled(
        config=config, dt_s=dt_s, alloc_t=af.allocation_matrix.T.copy(),
        inv_mass=1.0 / af.mass_kg, inv_inertia=1.0 / j,
        # Euler: J1 w1' = (J2 - J3) w2 w3 + tau1, cyclic
        gyro_matrix=_gyro_matrix(np.array([(j[1] - j[2]) / j[0], (j[2] - j[0]) / j[1], (j[0] - j[1]) / j[2]])),
        gain_up=up, gain_down=down, rotor_max_thrust_n=af.rotor_max_thrust_n,
        hover_rotor_thrust_n=af.weight_n / 4.0,
        rotor_drag_coeff=aero.rotor_drag_coeff_n_s_m(af, config.aero),
        parasitic_coeff=aero.parasitic_coeff_kg_m(config.aero),
        gravity_ned=np.array([0.0, 0.0, config.gravity_m_s2]),
    )
    comp = dataclasses.replace(comp, kernel=_kernel_consts(comp))
    if len(_CACHE) > 64:
        _CACHE.clear()
    _CACHE[key] = comp
    return comp


def _gyro_matrix(gyro_coeff: np.ndarray) -> np.ndarray:
    """(9, 3) G with (w w^T).flat @ G = (c_0 w_1 w_2, c_1 w_2 w_0, c_2 w_0 w_1)."""
    g = np.zeros((3, 3, 3))
    g[1, 2, 0] = gyro_coeff[0]
    g[2, 0, 1] = gyro_coeff[1]
    g[0, 1, 2] = gyro_coeff[2]
    return g.reshape(9, 3)


def _omega_dot(omega: np.ndarray, alpha_ext: np.ndarray, gyro_matrix: np.ndarray) -> np.ndarray:
    """Euler's equations for diagonal J: w_i' = alpha_i + c_i w_{i+1} w_{i+2}."""
    return alpha_ext + (omega[:, :, None] * omega[:, None, :]).reshape(-1, 9) @ gyro_matrix


def step_numpy(
    states: BodyStates,
    motor_cmd: np.ndarray,
    wind_ned_m_s: np.ndarray,
    fdist_ned_n: np.ndarray,
    tdist_frd_nm: np.ndarray,
    config: PhysicsConfig,
    dt_s: float,
) -> tuple[BodyStates, np.ndarray]:
    """``step`` in vectorized numpy (the reference the compiled kernel is tested against)."""
    c = _compiled(config, dt_s)
    dt = dt_s
    pos, vel, quat, omega = states.pos_ned_m, states.vel_ned_m_s, states.quat_wxyz, states.omega_frd_rad_s

    thrust = rotors.motor_step(states.rotor_thrust_n, motor_cmd, c.rotor_max_thrust_n,
                               c.gain_up, c.gain_down)
    k_ge = aero.ground_effect_factor(-pos[:, 2], config.airframe, config.aero)
    wrench = (thrust @ c.alloc_t) * k_ge[:, None]

    dcm = quat_to_dcm(quat)
    v_air = vel - wind_ned_m_s
    v_air_frd = (v_air[:, None, :] @ dcm)[:, 0, :]
    f_frd = aero.rotor_drag_frd_n(v_air_frd, aero.rotor_speed_ratio(thrust, c.hover_rotor_thrust_n),
                                  c.rotor_drag_coeff)
    f_frd[:, 2] -= wrench[:, 0]
    f_ned = (dcm @ f_frd[:, :, None])[:, :, 0]
    f_ned += aero.parasitic_drag_ned_n(v_air, c.parasitic_coeff)
    f_ned += fdist_ned_n
    acc = f_ned * c.inv_mass
    acc += c.gravity_ned
    pos_new = pos + (vel + acc * (0.5 * dt)) * dt
    vel_new = vel + acc * dt

    alpha_ext = (wrench[:, 1:] + tdist_frd_nm) * c.inv_inertia
    k1 = _omega_dot(omega, alpha_ext, c.gyro_matrix)
    k2 = _omega_dot(omega + k1 * dt, alpha_ext, c.gyro_matrix)
    omega_new = omega + (k1 + k2) * (0.5 * dt)
    quat_new = quat_normalize(quat_mul(quat, quat_exp((omega + omega_new) * (0.5 * dt))))

    sf_ned = acc
    sf_ned -= c.gravity_ned  # a - g e_z (acc no longer needed)
    contact = pos_new[:, 2] >= 0.0
    if contact.any():
        pos_new[contact, :2] = pos[contact, :2]  # static friction: no sliding
        pos_new[contact, 2] = 0.0
        vel_new[contact] = 0.0
        omega_new[contact] = 0.0
        quat_new[contact] = quat_from_yaw(quat_yaw_rad(quat_new[contact]))
        sf_ned[contact] = -c.gravity_ned
        dcm = dcm.copy()
        dcm[contact] = quat_to_dcm(quat_new[contact])
    specific_force_frd = (sf_ned[:, None, :] @ dcm)[:, 0, :]
    return BodyStates(pos_new, vel_new, quat_new, omega_new, thrust, contact), specific_force_frd


# ---------------------------------------------------------------- compiled kernel


def _kernel_consts(c: _Compiled) -> tuple:
    cfg = c.config
    af, ae = cfg.airframe, cfg.aero
    return (c.alloc_t.T.copy(), c.inv_inertia, np.array([c.gyro_matrix[5, 0], c.gyro_matrix[6, 1],
                                                        c.gyro_matrix[1, 2]]),
            c.rotor_drag_coeff, c.rotor_max_thrust_n, c.gain_up, c.gain_down, c.inv_mass,
            cfg.gravity_m_s2, c.parasitic_coeff, 0.25 / np.sqrt(c.hover_rotor_thrust_n),
            1.0 if ae.ground_effect else 0.0, af.rotor_height_m, 1.0 / af.rotor_radius_m,
            ae.ground_effect_min_height_over_radius)


def _as_n3(a: np.ndarray, n: int) -> np.ndarray:
    """(N, 3) C-contiguous float64 view of ``a`` ((N, 3) or (3,)), copying only if needed."""
    if type(a) is np.ndarray and a.shape == (n, 3) and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    out = np.empty((n, 3))
    out[:] = a
    return out


def step_compiled(
    states: BodyStates,
    motor_cmd: np.ndarray,
    wind_ned_m_s: np.ndarray,
    fdist_ned_n: np.ndarray,
    tdist_frd_nm: np.ndarray,
    config: PhysicsConfig,
    dt_s: float,
) -> tuple[BodyStates, np.ndarray]:
    """``step`` through ``kernels.physics_kernel`` (compiled when numba is installed)."""
    c = _compiled(config, dt_s)
    n = states.n
    out = (np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 3)),
           np.empty((n, 4)), np.empty(n, dtype=np.bool_), np.empty((n, 3)))
    kernels.physics_kernel(states.pos_ned_m, states.vel_ned_m_s, states.quat_wxyz, states.omega_frd_rad_s,
                   states.rotor_thrust_n, np.ascontiguousarray(motor_cmd, dtype=float),
                   _as_n3(wind_ned_m_s, n), _as_n3(fdist_ned_n, n), _as_n3(tdist_frd_nm, n),
                   *c.kernel, dt_s, *out)
    return BodyStates(*out[:6]), out[6]


def step(
    states: BodyStates,
    motor_cmd: np.ndarray,
    wind_ned_m_s: np.ndarray,
    fdist_ned_n: np.ndarray,
    tdist_frd_nm: np.ndarray,
    config: PhysicsConfig,
    dt_s: float,
) -> tuple[BodyStates, np.ndarray]:
    """Advance N vehicles by ``dt_s`` with inputs held over the step.

    motor_cmd (N, 4) normalized rotor commands (clipped to [0, 1]); wind_ned_m_s (N, 3)
    or (3,) air velocity; fdist_ned_n (N, 3) or (3,) external force (NED); tdist_frd_nm
    (N, 3) or (3,) external torque (FRD). Returns (new states, specific force (N, 3) FRD
    [m/s^2]). Runs the compiled kernel when numba is available, else vectorized numpy;
    both compute the same step (tested to 1e-12).
    """
    if HAVE_JIT:
        return step_compiled(states, motor_cmd, wind_ned_m_s, fdist_ned_n, tdist_frd_nm, config, dt_s)
    return step_numpy(states, motor_cmd, wind_ned_m_s, fdist_ned_n, tdist_frd_nm, config, dt_s)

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
(``kernels.physics_kernel``, compiled by numba when installed); ``step`` takes the choice
as its ``compiled`` parameter (default: compiled when numba is installed, sitl_mock.base.jit).
They agree to 1e-12 (tests/unit/sitl_mock/test_physics_kernels.py).
For a whole control tick with the inner flight control use ``inner_loop.run_inner_loop``.

The constants of a step (``plant_constants``) are built once per airframe and dt by the
caller and handed in. The quaternion helpers live in ``sitl_mock.base.rotation`` (re-exported
here).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from sitl_mock.base import kernels
from sitl_mock.base.arrays import as_c
from sitl_mock.base.jit import HAVE_JIT, use_compiled
from sitl_mock.base.rotation import (  # noqa: F401 - the plant's rotation helpers, re-exported
    DCM_COEFFS,
    quat_conj,
    quat_exp,
    quat_from_yaw,
    quat_mul,
    quat_normalize,
    quat_to_dcm,
    quat_wxyz_to_rotation,
    quat_yaw_rad,
    rotation_to_quat_wxyz,
)
from sitl_mock.plant import aero, rotors
from sitl_mock.plant.airframe import PhysicsConfig

__all__ = ["HAVE_JIT", "BodyStates", "PhysicsError", "PlantConstants", "plant_constants", "step",
           "step_numpy", "step_compiled", "DCM_COEFFS", "quat_conj", "quat_exp", "quat_from_yaw",
           "quat_mul", "quat_normalize", "quat_to_dcm", "quat_wxyz_to_rotation", "quat_yaw_rad",
           "rotation_to_quat_wxyz"]


class PhysicsError(ValueError):
    """Raised for malformed physics inputs (shapes, non-finite values)."""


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

    def take(self, idx: np.ndarray) -> "BodyStates":
        """The states of vehicles ``idx`` (contiguous copies)."""
        return BodyStates(self.pos_ned_m[idx], self.vel_ned_m_s[idx], self.quat_wxyz[idx],
                          self.omega_frd_rad_s[idx], self.rotor_thrust_n[idx], self.on_ground[idx])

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
class PlantConstants:
    """What one physics step of an airframe at ``dt_s`` needs, computed once
    (``plant_constants``): the numpy reference's arrays and the kernel's record."""

    config: PhysicsConfig
    dt_s: float
    alloc_t: np.ndarray            # (4, 4) transposed allocation matrix
    inv_mass: float                # [1/kg]
    inv_inertia: np.ndarray        # (3,) [1/(kg m^2)]
    gyro_matrix: np.ndarray        # (9, 3) see _gyro_matrix
    gain_up: float                 # motor-lag gains over dt_s
    gain_down: float
    rotor_max_thrust_n: float
    hover_rotor_thrust_n: float
    rotor_drag_coeff: np.ndarray   # (3,) [N s/m]
    parasitic_coeff: float         # [kg/m]
    gravity_ned: np.ndarray        # (3,) [m/s^2]
    kernel: kernels.PlantConsts    # the same for physics_kernel / inner_loop_kernel


def plant_constants(config: PhysicsConfig, dt_s: float) -> PlantConstants:
    """The constants of ``config`` at step ``dt_s`` [s]; build once, step many times."""
    if not dt_s > 0.0:
        raise PhysicsError(f"dt_s must be positive, got {dt_s}")
    af, ae = config.airframe, config.aero
    j = np.asarray(af.inertia_diag_kg_m2, dtype=float)
    up, down = rotors.lag_gains(af, dt_s)
    # Euler: J1 w1' = (J2 - J3) w2 w3 + tau1, cyclic
    gyro_coeff = np.array([(j[1] - j[2]) / j[0], (j[2] - j[0]) / j[1], (j[0] - j[1]) / j[2]])
    hover_rotor = af.weight_n / 4.0
    drag = aero.rotor_drag_coeff_n_s_m(af, ae)
    par = aero.parasitic_coeff_kg_m(ae)
    gyro_matrix = _gyro_matrix(gyro_coeff)
    kernel = kernels.PlantConsts(
        alloc=np.ascontiguousarray(af.allocation_matrix, dtype=float), inv_j=1.0 / j,
        gyro_c=np.array([gyro_matrix[5, 0], gyro_matrix[6, 1], gyro_matrix[1, 2]]),
        drag_c=drag, t_max=float(af.rotor_max_thrust_n), gain_up=up, gain_down=down,
        inv_mass=1.0 / af.mass_kg, grav=float(config.gravity_m_s2), par_k=float(par),
        ratio_c=float(0.25 / np.sqrt(hover_rotor)), ge_on=1.0 if ae.ground_effect else 0.0,
        rotor_h=float(af.rotor_height_m), inv_r=1.0 / af.rotor_radius_m,
        zr_min=float(ae.ground_effect_min_height_over_radius))
    return PlantConstants(
        config=config, dt_s=dt_s, alloc_t=af.allocation_matrix.T.copy(),
        inv_mass=1.0 / af.mass_kg, inv_inertia=1.0 / j, gyro_matrix=gyro_matrix,
        gain_up=up, gain_down=down, rotor_max_thrust_n=af.rotor_max_thrust_n,
        hover_rotor_thrust_n=hover_rotor, rotor_drag_coeff=drag, parasitic_coeff=par,
        gravity_ned=np.array([0.0, 0.0, config.gravity_m_s2]), kernel=kernel)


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


def _drag(vel: np.ndarray, dcm: np.ndarray, thrust: np.ndarray, wind_ned_m_s: np.ndarray,
          c: PlantConstants) -> tuple[np.ndarray, np.ndarray]:
    """(rotor drag (N, 3) FRD, parasitic drag (N, 3) NED) [N] in the air-relative velocity."""
    v_air = vel - wind_ned_m_s
    v_air_frd = (v_air[:, None, :] @ dcm)[:, 0, :]
    f_frd = aero.rotor_drag_frd_n(v_air_frd, aero.rotor_speed_ratio(thrust, c.hover_rotor_thrust_n),
                                  c.rotor_drag_coeff)
    return f_frd, aero.parasitic_drag_ned_n(v_air, c.parasitic_coeff)


def aero_force_ned_n(states: BodyStates, wind_ned_m_s: np.ndarray, constants: PlantConstants, *,
                     compiled: bool | None = None, kernel: Callable | None = None) -> np.ndarray:
    """(N, 3) aerodynamic force on each vehicle [N, NED], the terms ``step`` applies: rotor
    drag (scaled by the mean rotor speed) and parasitic drag in the air-relative velocity,
    at the present state; zero for a vehicle resting on the ground (the contact holds it).
    ``compiled``: ``kernels.aero_force_kernel`` (or ``kernel``, that kernel specialized by
    the caller) or the numpy form, None the default (sitl_mock.base.jit.use_compiled)."""
    s = states
    n = s.n
    if use_compiled(compiled):
        k = constants.kernel
        out = np.empty((n, 3))
        (kernel or kernels.aero_force_kernel)(
            s.vel_ned_m_s, s.quat_wxyz, s.rotor_thrust_n, as_c(wind_ned_m_s, (n, 3)), k.drag_c, k.par_k,
            k.ratio_c, s.on_ground, out)
        return out
    dcm = quat_to_dcm(s.quat_wxyz)
    f_frd, f_par = _drag(s.vel_ned_m_s, dcm, s.rotor_thrust_n, wind_ned_m_s, constants)
    out = (dcm @ f_frd[:, :, None])[:, :, 0] + f_par
    out[s.on_ground] = 0.0
    return out


def step_numpy(
    states: BodyStates,
    motor_cmd: np.ndarray,
    wind_ned_m_s: np.ndarray,
    fdist_ned_n: np.ndarray,
    tdist_frd_nm: np.ndarray,
    config: PhysicsConfig,
    dt_s: float,
    *,
    constants: PlantConstants | None = None,
) -> tuple[BodyStates, np.ndarray]:
    """``step`` in vectorized numpy (the reference the compiled kernel is tested against)."""
    c = plant_constants(config, dt_s) if constants is None else constants
    dt = dt_s
    pos, vel, quat, omega = states.pos_ned_m, states.vel_ned_m_s, states.quat_wxyz, states.omega_frd_rad_s

    thrust = rotors.motor_step(states.rotor_thrust_n, motor_cmd, c.rotor_max_thrust_n,
                               c.gain_up, c.gain_down)
    k_ge = aero.ground_effect_factor(-pos[:, 2], config.airframe, config.aero)
    wrench = (thrust @ c.alloc_t) * k_ge[:, None]

    dcm = quat_to_dcm(quat)
    f_frd, f_par = _drag(vel, dcm, thrust, wind_ned_m_s, c)
    f_frd[:, 2] -= wrench[:, 0]
    f_ned = (dcm @ f_frd[:, :, None])[:, :, 0]
    f_ned += f_par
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


def step_compiled(
    states: BodyStates,
    motor_cmd: np.ndarray,
    wind_ned_m_s: np.ndarray,
    fdist_ned_n: np.ndarray,
    tdist_frd_nm: np.ndarray,
    config: PhysicsConfig,
    dt_s: float,
    *,
    constants: PlantConstants | None = None,
) -> tuple[BodyStates, np.ndarray]:
    """``step`` through ``kernels.physics_kernel`` (compiled when numba is installed)."""
    c = plant_constants(config, dt_s) if constants is None else constants
    n = states.n
    out = (np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 3)),
           np.empty((n, 4)), np.empty(n, dtype=np.bool_), np.empty((n, 3)))
    kernels.physics_kernel(states.pos_ned_m, states.vel_ned_m_s, states.quat_wxyz, states.omega_frd_rad_s,
                           states.rotor_thrust_n, as_c(motor_cmd, (n, 4)),
                           as_c(wind_ned_m_s, (n, 3)), as_c(fdist_ned_n, (n, 3)),
                           as_c(tdist_frd_nm, (n, 3)), *c.kernel, dt_s, *out)
    return BodyStates(*out[:6]), out[6]


def step(
    states: BodyStates,
    motor_cmd: np.ndarray,
    wind_ned_m_s: np.ndarray,
    fdist_ned_n: np.ndarray,
    tdist_frd_nm: np.ndarray,
    config: PhysicsConfig,
    dt_s: float,
    *,
    constants: PlantConstants | None = None,
    compiled: bool | None = None,
) -> tuple[BodyStates, np.ndarray]:
    """Advance N vehicles by ``dt_s`` with inputs held over the step.

    motor_cmd (N, 4) normalized rotor commands (clipped to [0, 1]); wind_ned_m_s (N, 3)
    or (3,) air velocity; fdist_ned_n (N, 3) or (3,) external force (NED); tdist_frd_nm
    (N, 3) or (3,) external torque (FRD). Returns (new states, specific force (N, 3) FRD
    [m/s^2]). ``constants``: ``plant_constants(config, dt_s)`` built once by the caller
    (else built here). ``compiled``: True the kernel, False vectorized numpy, None the
    default (``sitl_mock.base.jit.use_compiled``); both compute the same step (tested to 1e-12).
    """
    stepper = step_compiled if use_compiled(compiled) else step_numpy
    return stepper(states, motor_cmd, wind_ned_m_s, fdist_ned_n, tdist_frd_nm, config, dt_s,
                   constants=constants)

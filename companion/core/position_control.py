"""Geometric (Lee-style) position controller for a quadrotor, in NED/FRD.

Reference: T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor
UAV on SE(3)", CDC 2010, eq. (11)-(12), written here for NED (z down) and FRD (thrust
along -z_body). The commanded acceleration

    a_cmd_ned = a_ref - kp (p - p_ref) - kv (v - v_ref) - ki ∫(p - p_ref) dt

is turned into the force the rotors must produce,

    F_ned = m (a_cmd_ned - g e3)        (gravity is +g e3 in NED),

a collective thrust T = -F · R e3 (the body z axis points down, thrust points up), and a
desired attitude whose body z axis is -F/|F| with the heading ``yaw_rad`` (see
:func:`companion.core.quad_mapping.attitude_from_force`).

Pure: arrays and dataclasses in, dataclasses out; the integrator state is explicit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from companion.core.quad_mapping import attitude_from_force
from companion.units import G0_M_S2

E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class PositionGains:
    """Gains of the outer loop, as accelerations per unit error.

    Defaults give a critically-damped-ish pair (ωn = 2 rad/s, ζ ≈ 0.9), slow enough to sit
    well inside the vehicle's attitude loop bandwidth (PX4 MC_ROLL_P = 6.5 -> ~6 rad/s).
    """

    kp_1_s2: tuple[float, float, float] = (4.0, 4.0, 4.0)
    kv_1_s: tuple[float, float, float] = (3.6, 3.6, 3.6)
    ki_1_s3: tuple[float, float, float] = (0.5, 0.5, 1.0)
    integral_limit_m_s: float = 1.0
    """Anti-windup bound on each component of ∫e dt [m·s]."""
    integral_zone_m: float = 0.5
    """Integrate an axis only while its error is inside this band (conditional integration
    against wind-up during large transients; the integral is for steady offsets such as a
    hover-throttle error)."""
    max_tilt_rad: float = 0.6
    """Largest commanded tilt of the thrust axis from vertical (PX4 MPC_TILTMAX_AIR 45° default; 35° here)."""
    max_accel_m_s2: float = 8.0
    """Bound on |a_cmd| before adding gravity."""


@dataclass(frozen=True)
class Reference:
    """Position reference with feed-forward, NED."""

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acc_ned_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class ThrustAttitudeCommand:
    """What the outer loop asks of the vehicle: attitude body->NED and collective thrust."""

    quat_wxyz: np.ndarray
    thrust_n: float
    force_ned_n: np.ndarray


def position_control_step(
    pos_ned_m: np.ndarray,
    vel_ned_m_s: np.ndarray,
    ref: Reference,
    integral_m_s: np.ndarray,
    dt_s: float,
    mass_kg: float,
    gains: PositionGains,
    extra_accel_ned_m_s2: np.ndarray | None = None,
) -> tuple[ThrustAttitudeCommand, np.ndarray]:
    """One outer-loop step. Returns the command and the new integral state ∫e dt.

    ``extra_accel_ned_m_s2`` is subtracted from the commanded acceleration (an estimate of
    an unmodelled acceleration to cancel, e.g. a learned disturbance).
    """
    err = np.asarray(pos_ned_m, float) - ref.pos_ned_m
    err_v = np.asarray(vel_ned_m_s, float) - ref.vel_ned_m_s
    lim = gains.integral_limit_m_s
    inside = np.abs(err) < gains.integral_zone_m
    integral = np.clip(integral_m_s + np.where(inside, err, 0.0) * dt_s, -lim, lim)
    a_cmd = (
        ref.acc_ned_m_s2
        - np.asarray(gains.kp_1_s2) * err
        - np.asarray(gains.kv_1_s) * err_v
        - np.asarray(gains.ki_1_s3) * integral
    )
    if extra_accel_ned_m_s2 is not None:
        a_cmd = a_cmd - extra_accel_ned_m_s2
    norm = np.linalg.norm(a_cmd)
    if norm > gains.max_accel_m_s2:
        a_cmd = a_cmd * (gains.max_accel_m_s2 / norm)
    force = mass_kg * (a_cmd - G0_M_S2 * E3)
    force = _limit_tilt(force, gains.max_tilt_rad)
    quat, thrust = attitude_from_force(force, ref.yaw_rad)
    return ThrustAttitudeCommand(quat_wxyz=quat, thrust_n=thrust, force_ned_n=force), integral


def _limit_tilt(force_ned_n: np.ndarray, max_tilt_rad: float) -> np.ndarray:
    """Keep the vertical (upward) component and shrink the horizontal part to the tilt limit."""
    up = -force_ned_n[2]
    if up <= 0.0:
        # Never command a downward or horizontal thrust: keep a small upward component.
        up = 1e-3
    horiz = force_ned_n[:2]
    h = np.linalg.norm(horiz)
    h_max = up * np.tan(max_tilt_rad)
    if h > h_max:
        horiz = horiz * (h_max / h)
    return np.array([horiz[0], horiz[1], -up])


def min_jerk_segment(
    p0_ned_m: np.ndarray, p1_ned_m: np.ndarray, duration_s: float, t_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest minimum-jerk path (quintic 10τ³ − 15τ⁴ + 6τ⁵): position, velocity, acceleration."""
    p0 = np.asarray(p0_ned_m, float)
    d = np.asarray(p1_ned_m, float) - p0
    if duration_s <= 0.0 or t_s >= duration_s:
        return p0 + d, np.zeros(3), np.zeros(3)
    tau = max(t_s, 0.0) / duration_s
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration_s
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration_s**2
    return p0 + d * s, d * ds, d * dds

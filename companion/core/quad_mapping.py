"""Quadrotor mapping: a desired force and heading -> attitude + collective thrust.

A multirotor produces force only along its body -z (FRD). Given the force the rotors
must deliver, F_ned (N), and a heading yaw (rad, from north towards east):

- thrust T = |F| (we command the attitude that aligns -z_body with F),
- z_body = -F/|F|, x_body = y_c × z_body (y_c the horizontal axis right of the heading,
  PX4's construction, so the Euler yaw of R is the heading), y_body = z_body × x_body,
  R = [x y z] (columns), rotating body -> NED.

Normalized thrust for SET_ATTITUDE_TARGET goes through the hover throttle (PX4
MPC_THR_HOVER, read from the vehicle): thrust_norm = thr_hover · T / (m g). This is
exact for a rotor set whose thrust is linear in the normalized command; any curvature or
a wrong MPC_THR_HOVER is a model error the GP learns (companion.learner).

``law_to_quad`` maps the paper's fully actuated law onto this (its docstring says what a
quadrotor cannot follow and what is done with it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.units import G0_M_S2


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> NED) -> quaternion [w, x, y, z], w ≥ 0.

    Shepperd's method (the largest of the four squared components picks the branch, so
    no division by a small number); scipy's Rotation.from_matrix gives the same result
    (tests) at ~50x the cost for one matrix, which the 50 Hz loop calls twice a tick.
    """
    m = np.asarray(R, float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    k = int(np.argmax((tr, m[0, 0], m[1, 1], m[2, 2])))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif k == 1:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 0.0))
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 0.0))
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    out = np.array(q)
    out /= np.linalg.norm(out)
    return out if out[0] >= 0 else -out


def matrix_from_quat_wxyz(q_wxyz: np.ndarray) -> np.ndarray:
    """Quaternion [w, x, y, z] (body -> NED, normalized here) -> rotation matrix (Hamilton)."""
    w, x, y, z = np.asarray(q_wxyz, float) / np.linalg.norm(q_wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def yaw_from_quat_wxyz(q_wxyz: np.ndarray) -> float:
    """Heading [rad] of the body x axis projected on the horizontal plane."""
    R = matrix_from_quat_wxyz(q_wxyz)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two 3-vectors (numpy.cross is ~20x slower for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def attitude_from_force(force_ned_n: np.ndarray, yaw_rad: float) -> tuple[np.ndarray, float]:
    """Attitude (quaternion wxyz, body -> NED) and thrust [N] that deliver ``force_ned_n``."""
    f = np.asarray(force_ned_n, float)
    thrust = math.sqrt(float(f @ f))
    if thrust < 1e-9:
        z_b = np.array([0.0, 0.0, 1.0])
    else:
        z_b = -f / thrust
    # PX4's construction (bodyzToAttitude): x_b = y_c x z_b with y_c the horizontal axis
    # 90 deg right of the heading, so the body x axis projects exactly onto the heading
    # (atan2(R[1,0], R[0,0]) = yaw, PX4's Euler yaw) whatever the tilt.
    y_c = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    x_b = _cross(y_c, z_b)
    n = math.sqrt(float(x_b @ x_b))
    if n < 1e-6:  # thrust axis horizontal along y_c: keep the heading as the body x axis
        x_b = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
        n = 1.0
    x_b /= n
    y_b = _cross(z_b, x_b)
    R = np.column_stack([x_b, y_b, z_b])
    return quat_wxyz_from_matrix(R), thrust


def thrust_to_normalized(thrust_n: float, mass_kg: float, hover_throttle: float) -> float:
    """Collective thrust [N] -> normalized thrust in [0, 1] through the hover throttle."""
    if not 0.0 < hover_throttle < 1.0:
        raise ValueError(f"hover throttle must be in (0, 1), got {hover_throttle}")
    return float(np.clip(hover_throttle * thrust_n / (mass_kg * G0_M_S2), 0.0, 1.0))


# ----------------------------------------------------------------------------- the law on a quadrotor


@dataclass(frozen=True)
class QuadParams:
    """Limits of the quadrotor mapping (units in names; sources in comments)."""

    max_tilt_rad: float = math.radians(35.0)  # below PX4's MPC_TILTMAX_AIR (45 deg default)
    min_thrust_frac: float = 0.12  # of the model weight; PX4 MPC_THR_MIN 0.12 keeps the rotors spinning
    yaw_lead_time_s: float = 0.15  # heading setpoint = measured + rate x this (docstring of law_to_quad)
    max_yaw_lead_rad: float = 0.5  # the yaw setpoint stays this close to the measured heading

    def __post_init__(self) -> None:
        if not 0.0 < self.max_tilt_rad < math.pi / 2:
            raise ValueError("max_tilt_rad must be in (0, pi/2)")
        if not 0.0 <= self.min_thrust_frac < 1.0 or self.yaw_lead_time_s <= 0 or self.max_yaw_lead_rad <= 0:
            raise ValueError("need 0 <= min_thrust_frac < 1, yaw_lead_time_s > 0, max_yaw_lead_rad > 0")


@dataclass(frozen=True)
class QuadSetpoint:
    """What goes into SET_ATTITUDE_TARGET, and what the mapping did to the law's demand."""

    quat_wxyz: np.ndarray  # attitude setpoint, body -> NED
    thrust_n: float  # collective thrust [N] (model)
    yaw_sp_rad: float  # heading of the setpoint
    yaw_rate_rad_s: float  # the gradient flow's rate -yaw_gain (dpsi_rot . R^T e3) (not sent: the lead carries it)
    force_ned_n: np.ndarray  # force after the tilt and thrust limits [N]
    tilt_limited: bool
    accel_cmd_ned_m_s2: np.ndarray  # what the rotors are asked to deliver, per unit model mass (thrust axis)


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return float(math.atan2(math.sin(angle_rad), math.cos(angle_rad)))


def law_to_quad(R_ned_frd: np.ndarray, u_lin_frd_m_s2: np.ndarray, dpsi_rot: np.ndarray, mass_kg: float,
                yaw_gain_1_s: float, p: QuadParams) -> QuadSetpoint:
    """Map the fully actuated law's output onto a quadrotor's attitude + thrust setpoint.

    Translation: the law's translational block u_lin (body acceleration the actuators must
    give, gravity compensation included) is the desired rotor force F = m R u_lin in NED
    (for the body-frame plant m v_dot = m v x Omega + m u_lin + m R^T g e3, the NED
    acceleration is R u_lin + g e3, whatever the attitude). The thrust axis is -F/|F|,
    tilted at most ``max_tilt_rad`` (the vertical part kept, the horizontal part shrunk),
    the collective thrust at least ``min_thrust_frac`` of the weight.
    Rotation: a quadrotor cannot follow the law's roll and pitch demands, which the thrust
    direction owns; they are dropped. The heading follows the law's rotational gradient
    (the attitude distance and the camera term) as a damped gradient flow about the NED
    down axis: yaw_rate = -yaw_gain (dpsi_rot . R^T e3), yaw_gain = K/(J_z d_rot) (the
    overdamped limit of the law's own attitude dynamics J w_dot = -K dpsi - J d_rot w), so
    psi never increases through the heading. The setpoint leads the MEASURED heading by
    that rate times ``yaw_lead_time_s`` (at most ``max_yaw_lead_rad``), and the vehicle's
    yaw loop (MC_YAW_P = 2.8/s on PX4) turns it: yaw_dot ~ MC_YAW_P T yaw_rate, at rest
    exactly where dpsi/dyaw = 0. No integrator: an earlier form integrated the rate into
    the setpoint, and against PX4's slow yaw loop it wound up and cycled +-20 deg at
    1.6 s round the camera's band edge (the paper's mission, measured). T sets how hard the
    gradient drives the yaw loop: where the camera cost is stiffest (psi'' <= 0.197 per
    neighbour in the band, camera module docstring) the setpoint leads by yaw_gain T psi''
    = 133 x 0.15 x 0.197 ~ 3.9 times the heading error, so the heading is held ~5x
    stiffer than by MC_YAW_P alone; in free space (psi'' = w_R (g_a + g_b) ~ 0.013) it
    returns with a time constant of 1/(2.8 x 133 x 0.15 x 0.013) ~ 1.4 s. Measured on the
    paper's mission in the harness (7 UAVs, the first 78 s of mission time, seed 1):
    camera occupancy summed over the run 13-33 s per UAV with T = 0.04 s, 6-13 s with 0.15 s
    and 7-13 s with 0.3 s (camera.CameraParams.target_margin 0.2); with 0.6 (now the band at rest), 2.3-6.3 s
    at 0.15 s and 3.5-7.8 s at 0.25 s.
    """
    R = np.asarray(R_ned_frd, float)
    F = mass_kg * (R @ np.asarray(u_lin_frd_m_s2, float))
    up = max(-F[2], p.min_thrust_frac * mass_kg * G0_M_S2)
    horiz = F[:2]
    h = float(np.hypot(horiz[0], horiz[1]))
    h_max = up * math.tan(p.max_tilt_rad)
    limited = h > h_max
    if limited:
        horiz = horiz * (h_max / h)
    F = np.array([horiz[0], horiz[1], -up])
    b3 = R[2, :]  # R^T e3: the NED down axis in body coordinates
    rate = -yaw_gain_1_s * float(np.dot(dpsi_rot, b3))
    yaw_meas = float(np.arctan2(R[1, 0], R[0, 0]))
    lead = float(np.clip(rate * p.yaw_lead_time_s, -p.max_yaw_lead_rad, p.max_yaw_lead_rad))
    yaw_sp = wrap_pi(yaw_meas + lead)
    quat, thrust = attitude_from_force(F, yaw_sp)
    return QuadSetpoint(quat_wxyz=quat, thrust_n=thrust, yaw_sp_rad=yaw_sp, yaw_rate_rad_s=rate, force_ned_n=F,
                        tilt_limited=limited, accel_cmd_ned_m_s2=F / mass_kg)

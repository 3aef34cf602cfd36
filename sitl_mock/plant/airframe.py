"""Physical parameters of the mock vehicle: airframe, rotors, aerodynamics, ground.

Every coefficient carries its unit in its name and its source in a comment. The values
describe the *true* vehicle; the autopilot's parameters (MPC_THR_HOVER, ...) are what the
vehicle *believes*, and live in the PX4 parameter table, not here.

Thrust curve (normalized throttle -> thrust). Each rotor's thrust is linear in its
normalized command u in [0, 1]: ``thrust_n = u * rotor_max_thrust_n``. This is the thrust
curve PX4's allocation assumes once THR_MDL_FAC linearizes the ESC/motor/propeller chain
(thrust ~ omega^2). A collective normalized thrust ``thrust_norm`` (SET_ATTITUDE_TARGET
.thrust, or the output of the vehicle's position controller) therefore produces a total
thrust ``thrust_norm * 4 * rotor_max_thrust_n``, and the airframe hovers (out of ground
effect) at exactly ``Airframe.hover_throttle = m g / (4 rotor_max_thrust_n)``. The
vehicle's MPC_THR_HOVER matches the airframe when it equals ``hover_throttle``; a different
MPC_THR_HOVER makes the vehicle's own position controller (and any client that trusts the
parameter) command the wrong hover thrust, as on a real PX4.

Frames: body FRD, rotor positions in FRD metres from the centre of mass; the landing-gear
contact point is the body origin's vertical projection (the origin sits at z = 0 when
landed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from companion.units import G0_M_S2


def _quad_x_positions(diagonal_m: float) -> tuple[tuple[float, float, float], ...]:
    """Rotor positions (FRD, m) in PX4's quad-X order: 1 front-right, 2 rear-left,
    3 front-left, 4 rear-right (PX4 airframe reference, "Quadrotor x")."""
    a = 0.5 * diagonal_m / math.sqrt(2.0)  # x/y offset of each rotor [m]
    return ((a, a, 0.0), (-a, -a, 0.0), (a, -a, 0.0), (-a, a, 0.0))


@dataclass(frozen=True)
class Airframe:
    """Rigid body and rotor set of one vehicle (quad-X, FRD)."""

    mass_kg: float = 1.3
    """Total mass [kg]. Source: paper §V (1.3 kg)."""
    inertia_diag_kg_m2: tuple[float, float, float] = (0.02, 0.02, 0.04)
    """Principal inertia about FRD x, y, z [kg m^2]. Source: paper §V."""
    diagonal_m: float = 0.45
    """Motor-to-motor diagonal [m]. Source: paper §V (450 mm frame)."""
    rotor_spin_ccw: tuple[bool, bool, bool, bool] = (True, True, False, False)
    """Spin direction seen from above, PX4 quad-X: motors 1, 2 CCW; 3, 4 CW (PX4 airframe
    reference). A CCW rotor's reaction torque on the body is clockwise seen from above,
    i.e. +z in FRD."""
    thrust_to_weight: float = 2.0
    """Max total thrust / weight [-]. Assumed: typical of 450-class quads (1.8-2.5) and the
    value that makes hover_throttle equal PX4's default MPC_THR_HOVER = 0.5."""
    yaw_moment_coeff_m: float = 0.016
    """Rotor reaction torque / rotor thrust [N m / N = m]. Source: C_Q D / C_T for a
    10x4.5 propeller (C_T ~ 0.11, C_P ~ 0.045, UIUC propeller data), ~0.016 m; PX4's
    gazebo iris uses 0.06 (PX4_NOTES), which over-states yaw authority."""
    motor_tau_up_s: float = 0.0125
    """First-order motor time constant when thrust rises [s]. Source: PX4 gazebo iris
    (PX4_NOTES: 0.0125 s up)."""
    motor_tau_down_s: float = 0.025
    """First-order motor time constant when thrust falls [s]. Source: PX4 gazebo iris
    (PX4_NOTES: 0.025 s down). The lag is asymmetric: tau_up when the command is above
    the current thrust, tau_down otherwise."""
    rotor_radius_m: float = 0.127
    """Propeller radius [m]. Assumed: 10-inch propellers, standard on 450 frames."""
    rotor_height_m: float = 0.12
    """Height of the rotor plane above the landing-gear contact point [m]. Assumed."""

    def __post_init__(self) -> None:
        if self.mass_kg <= 0.0 or min(self.inertia_diag_kg_m2) <= 0.0:
            raise ValueError("mass and inertia must be positive")
        if self.thrust_to_weight <= 1.0:
            raise ValueError("thrust_to_weight must exceed 1 for the vehicle to fly")
        if self.motor_tau_up_s <= 0.0 or self.motor_tau_down_s <= 0.0:
            raise ValueError("motor time constants must be positive")

    @property
    def weight_n(self) -> float:
        """Weight m g [N]."""
        return self.mass_kg * G0_M_S2

    @property
    def rotor_max_thrust_n(self) -> float:
        """Thrust of one rotor at full command [N] (thrust_to_weight * m g / 4)."""
        return self.thrust_to_weight * self.weight_n / 4.0

    @property
    def hover_throttle(self) -> float:
        """Normalized collective thrust that balances the weight out of ground effect [-].

        The value MPC_THR_HOVER must have for the vehicle's parameter to match the
        airframe (see the module docstring)."""
        return self.weight_n / (4.0 * self.rotor_max_thrust_n)

    @property
    def rotor_positions_frd_m(self) -> np.ndarray:
        """(4, 3) rotor positions in FRD [m], PX4 quad-X order."""
        return np.array(_quad_x_positions(self.diagonal_m))

    @property
    def allocation_matrix(self) -> np.ndarray:
        """(4, 4) effectiveness B: [thrust_n, tau_x_nm, tau_y_nm, tau_z_nm] = B @ rotor_thrust_n.

        Each rotor thrusts along -z_FRD at r = (x, y, 0): torque r x (0, 0, -T) =
        (-y T, x T, 0), plus the reaction torque +/- k_m T about z (+ for CCW)."""
        pos = self.rotor_positions_frd_m
        spin = np.where(np.array(self.rotor_spin_ccw), 1.0, -1.0)
        return np.vstack(
            [np.ones(4), -pos[:, 1], pos[:, 0], spin * self.yaw_moment_coeff_m]
        )


@dataclass(frozen=True)
class Aero:
    """Aerodynamic coefficients (against the air-relative velocity v - wind)."""

    air_density_kg_m3: float = 1.225
    """Air density [kg/m^3]. Source: ISA sea level."""
    parasitic_cd_area_m2: float = 0.05
    """Drag coefficient times reference area for quadratic body drag [m^2]. Assumed:
    C_d ~ 1 on ~0.05 m^2 frontal area of a 450 frame with battery and gear; isotropic."""
    rotor_drag_per_mass_1_s: tuple[float, float, float] = (0.35, 0.35, 0.0)
    """Linear rotor (induced + blade-flapping) drag D / m in FRD at hover rotor speed
    [1/s]: F_frd = -m D v_air_frd. Source: same order as identified by Faessler, Franchi
    & Scaramuzza, RA-L 2018 (0.3-0.6 1/s in the rotor plane, ~0 along z). Scaled by the
    mean rotor speed relative to hover (rotor speed ~ sqrt(thrust)), so idle rotors
    cause no rotor drag."""
    ground_effect: bool = True
    """Cheeseman-Bennett ground effect on rotor thrust (see aero.py)."""
    ground_effect_min_height_over_radius: float = 0.5
    """Lower bound of z_rotor / R used in the Cheeseman-Bennett factor [-]: below it the
    factor is held at 1 / (1 - (1/(4*0.5))^2) = 4/3. Source: the formula diverges at
    z/R = 1/4; measured rotor data saturate near this height (Cheeseman & Bennett 1955,
    NACA R-3938 data range)."""


@dataclass(frozen=True)
class PhysicsConfig:
    """What the world steps: airframe, aerodynamics, gravity."""

    airframe: Airframe = field(default_factory=Airframe)
    aero: Aero = field(default_factory=Aero)
    gravity_m_s2: float = G0_M_S2
    """Gravity along +z NED [m/s^2]. Source: companion.units.G0_M_S2 (ISO 80000-3)."""
    physics_hz: float = 500.0
    """Default physics rate [Hz]. DESIGN §5 asks >= 250 Hz."""

    @property
    def dt_s(self) -> float:
        """Default physics step [s]."""
        return 1.0 / self.physics_hz

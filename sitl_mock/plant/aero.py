"""Aerodynamics: rotor drag, parasitic drag and ground effect, vectorized over N vehicles.

All drag acts against the air-relative velocity v_air = v - wind (NED).

- Rotor drag (induced drag and blade flapping): linear in the air-relative velocity in
  body axes, F_frd = -m D s v_air_frd with D = diag(Aero.rotor_drag_per_mass_1_s) and
  s = mean_i sqrt(T_i / T_hover_rotor) the mean rotor speed relative to hover (rotor speed
  ~ sqrt(thrust)); Faessler et al., RA-L 2018, model the same linear drag with s = 1.
- Parasitic drag: quadratic, isotropic, F_ned = -1/2 rho C_d A |v_air| v_air.
- Ground effect (Cheeseman & Bennett 1955): T_IGE / T_OGE = 1 / (1 - (R / (4 z))^2) with
  z the rotor-plane height above ground and R the rotor radius, z / R held at or above
  Aero.ground_effect_min_height_over_radius.

Coefficient functions turn the parameters into the numbers the hot loop uses; the force
functions take those numbers, so the physics step precomputes them once.
"""

from __future__ import annotations

import numpy as np

from sitl_mock.plant.airframe import Aero, Airframe

_ONES3 = np.ones(3)


def rotor_drag_coeff_n_s_m(airframe: Airframe, aero: Aero) -> np.ndarray:
    """(3,) FRD rotor drag coefficients at hover rotor speed, m D [N s/m]."""
    return airframe.mass_kg * np.asarray(aero.rotor_drag_per_mass_1_s, dtype=float)


def parasitic_coeff_kg_m(aero: Aero) -> float:
    """Quadratic drag coefficient 1/2 rho C_d A [kg/m] (force = k |v| v)."""
    return 0.5 * aero.air_density_kg_m3 * aero.parasitic_cd_area_m2


def rotor_speed_ratio(rotor_thrust_n: np.ndarray, hover_rotor_thrust_n: float) -> np.ndarray:
    """(N,) mean rotor speed relative to hover, mean_i sqrt(T_i / T_hover_rotor)."""
    return np.sqrt(rotor_thrust_n) @ np.full(4, 0.25 / np.sqrt(hover_rotor_thrust_n))


def rotor_drag_frd_n(
    v_air_frd_m_s: np.ndarray, speed_ratio: np.ndarray, coeff_n_s_m: np.ndarray
) -> np.ndarray:
    """(N, 3) rotor drag force in FRD [N] from the air-relative velocity in FRD."""
    return v_air_frd_m_s * (speed_ratio[:, None] * -coeff_n_s_m)


def parasitic_drag_ned_n(v_air_ned_m_s: np.ndarray, coeff_kg_m: float) -> np.ndarray:
    """(N, 3) quadratic body drag in NED [N] from the air-relative velocity in NED."""
    speed = np.sqrt((v_air_ned_m_s * v_air_ned_m_s) @ _ONES3)
    return v_air_ned_m_s * (-coeff_kg_m * speed)[:, None]


def ground_effect_factor(height_m: np.ndarray, airframe: Airframe, aero: Aero) -> np.ndarray:
    """(N,) thrust multiplier T_IGE / T_OGE for body-origin heights above ground [m]."""
    if not aero.ground_effect:
        return np.ones_like(height_m)
    z_over_r = np.maximum(
        (height_m + airframe.rotor_height_m) * (1.0 / airframe.rotor_radius_m),
        aero.ground_effect_min_height_over_radius,
    )
    ratio = 0.25 / z_over_r
    return 1.0 / (1.0 - ratio * ratio)


def terminal_speed_quadratic_m_s(force_n: float, aero: Aero) -> float:
    """Closed-form terminal speed sqrt(F / k) under a constant force and parasitic drag only."""
    return float(np.sqrt(force_n / parasitic_coeff_kg_m(aero)))

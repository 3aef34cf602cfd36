"""Rotor set: first-order motor lag with saturation, and the rotor-thrust -> wrench map.

Pure functions on (N, 4) arrays, vectorized over N vehicles.
"""

from __future__ import annotations

import math

import numpy as np

from sitl_mock.plant.airframe import Airframe


def lag_gains(airframe: Airframe, dt_s: float) -> tuple[float, float]:
    """Exact discrete gains (1 - exp(-dt/tau)) of the first-order motor lag, (up, down)."""
    return (
        1.0 - math.exp(-dt_s / airframe.motor_tau_up_s),
        1.0 - math.exp(-dt_s / airframe.motor_tau_down_s),
    )


def motor_step(
    rotor_thrust_n: np.ndarray, motor_cmd: np.ndarray, rotor_max_thrust_n: float,
    gain_up: float, gain_down: float,
) -> np.ndarray:
    """Advance the rotor thrusts one step towards the saturated command.

    The command is clipped to [0, 1] (NaN counts as 0: a motor given garbage stops) and
    scaled to [0, rotor_max_thrust_n]. With the
    command held over the step, the exact solution of the first-order lag
    T' = (T_cmd - T)/tau is T + (1 - exp(-dt/tau)) (T_cmd - T); tau is tau_up when the
    command is above the current thrust, tau_down otherwise (PX4 gazebo motor model).
    Selecting the gain: for delta > 0 the larger of (g_up delta, g_down delta) is the
    one with the larger gain, for delta < 0 the smaller, hence max/min below.
    """
    target = np.fmin(np.fmax(motor_cmd, 0.0), 1.0) * rotor_max_thrust_n  # fmax: NaN -> 0
    delta = target - rotor_thrust_n
    pick = np.maximum if gain_up >= gain_down else np.minimum
    return rotor_thrust_n + pick(delta * gain_up, delta * gain_down)


def wrench_from_thrust(rotor_thrust_n: np.ndarray, airframe: Airframe) -> np.ndarray:
    """(N, 4) [collective thrust N, tau_x, tau_y, tau_z N m] from (N, 4) rotor thrusts."""
    return rotor_thrust_n @ airframe.allocation_matrix.T

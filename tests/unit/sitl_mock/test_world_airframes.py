"""Each vehicle of a world flies its own airframe (mass, inertia, rotor geometry).

References: Newton's and Euler's laws in closed form (hover: collective thrust x ground-
effect factor = m g; a torque step on a body with only that axis spinning: p = tau t / Ixx
exactly, no gyroscopic term), the airframe's own hover throttle m g / (4 T_max), and
worlds of one vehicle each (a world of several airframes must step each vehicle exactly
as a world of that vehicle alone does: vehicles share only wind and collision checks).
"""

from __future__ import annotations

import numpy as np
import pytest

from companion.units import G0_M_S2
from sitl_mock.plant import aero
from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
from sitl_mock.plant.disturbance import DisturbanceEvent
from sitl_mock.plant.airframe import Airframe, PhysicsConfig
from sitl_mock.plant.sensors import SensorNoise
from sitl_mock.world import World, WorldConfig, WorldError

LIGHT = Airframe(mass_kg=1.0, inertia_diag_kg_m2=(0.01, 0.012, 0.02), diagonal_m=0.35)
HEAVY = Airframe(mass_kg=2.6, inertia_diag_kg_m2=(0.05, 0.06, 0.09), diagonal_m=0.55,
                 thrust_to_weight=1.6)
"""Two airframes whose masses, inertias, rotor geometry and hover throttles (0.5, 0.625) all
differ, so a vehicle flown with the other's constants could not pass."""
STARTS = ((0.0, 0.0, -10.0), (5.0, 0.0, -10.0))
OFF = ControlCommand(ControlKind.OFF)


def two_airframe_world(**kw) -> World:
    cfg = WorldConfig(2, start_ned=STARTS, airframes=(LIGHT, HEAVY), noise=SensorNoise(enabled=False), **kw)
    return World(cfg, [LIGHT.hover_throttle, HEAVY.hover_throttle])


def test_hover_throttle_is_each_airframes_own():
    assert LIGHT.hover_throttle == pytest.approx(1.0 * G0_M_S2 / (4 * LIGHT.rotor_max_thrust_n), rel=1e-15)
    assert HEAVY.hover_throttle == pytest.approx(1 / 1.6, rel=1e-15)


def test_two_masses_hold_position_each_at_its_own_hover_thrust():
    """Position hold for 10 s at 10 m: the collective thrust (truth, x ground effect) equals
    each vehicle's own weight, and the commanded normalized thrust its own hover throttle
    (the velocity integral is ~0 because MPC_THR_HOVER matches the airframe). The altitude
    loop's transient (time constant ~1 s) has decayed below 1e-4 of g by then (measured
    4e-6), hence rel 1e-4."""
    w = two_airframe_world()
    cmds = [ControlCommand(ControlKind.POSITION, pos_ned=p) for p in STARTS]
    for _ in range(500):
        w.tick(cmds, np.array([False, False]))
    s = w.states
    k_ge = aero.ground_effect_factor(-s.pos_ned_m[:, 2], LIGHT, PhysicsConfig().aero)  # same rotor size
    thrust_n = s.rotor_thrust_n.sum(axis=1) * k_ge
    weight_n = np.array([LIGHT.weight_n, HEAVY.weight_n])
    np.testing.assert_allclose(thrust_n, weight_n, rtol=1e-4)
    np.testing.assert_allclose(w.control.thrust_norm, [0.5, 0.625], rtol=1e-4)
    np.testing.assert_allclose(s.pos_ned_m, STARTS, atol=1e-3)


def test_attitude_setpoint_at_each_hover_throttle_holds_altitude():
    """Level attitude at thrust = the vehicle's hover throttle (what a companion sends after
    reading MPC_THR_HOVER): once the motors spun up (5 x the 12.5 ms lag), the specific
    force is -g for both (rel 1e-4 covers ground effect at 10 m, 1 + 4e-5)."""
    w = two_airframe_world()
    cmds = [ControlCommand(ControlKind.ATTITUDE, thrust_norm=af.hover_throttle) for af in (LIGHT, HEAVY)]
    for _ in range(25):
        w.tick(cmds, np.array([False, False]))
    np.testing.assert_allclose(w.specific_force_frd[:, 2], -G0_M_S2, rtol=1e-4)
    assert np.abs(w.specific_force_frd[:, :2]).max() < 1e-6


def test_torque_step_spins_each_vehicle_by_its_own_inertia():
    """Motors off, 0.02 N m about body x from t = 0.1 s: p(t) = tau (t - 0.1) / Ixx (Euler's
    equation with only p non-zero has no gyroscopic term; Heun integrates constant
    acceleration exactly), so rel 1e-9."""
    tau = 0.02
    w = two_airframe_world(disturbances=(DisturbanceEvent(start_s=0.1, torque_frd_nm=(tau, 0.0, 0.0)),))
    for _ in range(30):
        w.tick([OFF, OFF], np.array([False, False]))
    expected = tau * (0.6 - 0.1) / np.array([LIGHT.inertia_diag_kg_m2[0], HEAVY.inertia_diag_kg_m2[0]])
    np.testing.assert_allclose(w.states.omega_frd_rad_s[:, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(w.states.omega_frd_rad_s[:, 1:], 0.0, atol=1e-15)


def test_mixed_world_steps_each_vehicle_as_its_own_world():
    """The same commands in a two-airframe world and in two one-vehicle worlds: identical
    truth (1e-12; the grouped call runs the same kernel on the same rows)."""
    cmds = [ControlCommand(ControlKind.POSITION, pos_ned=(1.0, -1.0, -12.0), yaw_rad=0.3),
            ControlCommand(ControlKind.ATTITUDE, q_wxyz=(0.9988, 0.0349, 0.0349, 0.0), thrust_norm=0.64)]
    both = two_airframe_world()
    alone = [World(WorldConfig(1, start_ned=(p,), airframes=(af,), noise=SensorNoise(enabled=False)),
                   [af.hover_throttle]) for p, af in zip(STARTS, (LIGHT, HEAVY))]
    for _ in range(100):
        both.tick(cmds, np.array([False, False]))
        for k, w in enumerate(alone):
            w.tick([cmds[k]], np.array([False]))
    for k, w in enumerate(alone):
        for name in ("pos_ned_m", "vel_ned_m_s", "quat_wxyz", "omega_frd_rad_s", "rotor_thrust_n"):
            np.testing.assert_allclose(getattr(both.states, name)[k], getattr(w.states, name)[0],
                                       rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(both.specific_force_frd[k], w.specific_force_frd[0], atol=1e-12)


def test_default_is_the_physics_airframe_for_all():
    cfg = WorldConfig(3)
    assert cfg.vehicle_airframes() == (cfg.physics.airframe,) * 3


def test_airframe_count_must_match_vehicles():
    with pytest.raises(WorldError, match="2 airframes for 3 vehicles"):
        WorldConfig(3, airframes=(LIGHT, HEAVY))

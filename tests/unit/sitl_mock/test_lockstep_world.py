"""The world the lockstep clock steps: wind and disturbances reach the physics, the truth
log records what was applied, and a seed fixes every random draw.

References: a point mass with quadratic drag integrated independently by scipy's
solve_ivp (motors off: no thrust, no rotor drag — params.Aero's rotor drag scales with
rotor speed), Newton's F = m a in closed form, and equality of two runs.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from companion.units import G0_M_S2
from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
from sitl_mock.plant.disturbance import DisturbanceEvent
from sitl_mock.plant.airframe import PhysicsConfig
from sitl_mock.plant.sensors import SensorNoise
from sitl_mock.io.truthlog import HEADER
from sitl_mock.plant.wind import WindConfig
from sitl_mock.world import World, WorldConfig

OFF = ControlCommand(ControlKind.OFF)


def falling_world(**kw) -> World:
    cfg = WorldConfig(1, start_ned=((0.0, 0.0, -100.0),), noise=SensorNoise(enabled=False), **kw)
    return World(cfg, [0.5])


def test_disturbance_force_accelerates_and_is_logged():
    """1.3 N north on 1.3 kg for 0.2 s: x = F t^2 / (2 m) = 0.02 m. Drag at <= 2 m/s is
    below 1 % of the force here, hence the 2 % tolerance."""
    force = (1.3, 0.0, 0.0)
    w = falling_world(disturbances=(DisturbanceEvent(start_s=0.0, force_ned_n=force),))
    for _ in range(10):
        w.tick([OFF], np.array([False]))
    x = w.states.pos_ned_m[0, 0]
    assert x == pytest.approx(1.3 * 0.2**2 / (2 * 1.3), rel=0.02)
    (row,) = w.truth_rows([False], [False])
    cols = HEADER.split(",")
    assert [row[cols.index(c)] for c in ("fdist_x_n", "fdist_y_n", "fdist_z_n")] == list(force)
    assert row[cols.index("t_s")] == pytest.approx(0.2)


def test_mean_wind_drags_a_falling_vehicle_as_a_point_mass():
    """Mean wind 3 m/s east, motors off, 1 s of fall: the trajectory of the quadratic-drag
    point mass m v' = m g e_z - k |v - w| (v - w) from solve_ivp (rtol 1e-10). The mock
    holds drag over each 2 ms step (first order in dt): 2 mm over 1 s bounds that error."""
    wind = np.array([0.0, 3.0, 0.0])
    w = falling_world(wind=WindConfig(mean_ned_m_s=tuple(wind)))
    for _ in range(50):
        w.tick([OFF], np.array([False]))
    aero = PhysicsConfig().aero
    k = 0.5 * aero.air_density_kg_m3 * aero.parasitic_cd_area_m2
    m = PhysicsConfig().airframe.mass_kg

    def f(_t, y):
        v = y[3:]
        rel = v - wind
        a = -k * np.linalg.norm(rel) * rel / m
        a[2] += G0_M_S2
        return np.concatenate([v, a])

    ref = solve_ivp(f, (0.0, 1.0), [0.0, 0.0, -100.0, 0.0, 0.0, 0.0], rtol=1e-10, atol=1e-12)
    assert w.states.pos_ned_m[0] == pytest.approx(ref.y[:3, -1], abs=2e-3)
    assert w.states.pos_ned_m[0, 1] > 0.01  # the wind really moved it east


def test_seed_fixes_noise_and_differs_between_seeds():
    def run(seed: int) -> list:
        cfg = WorldConfig(2, seed=seed, wind=WindConfig())
        w = World(cfg, [0.5, 0.5])
        out = []
        for _ in range(20):
            w.tick([OFF, OFF], np.array([True, True]))
            out.append(w.samples())
        return out

    a, b, c = run(3), run(3), run(4)
    assert a == b
    assert a != c


def _hovering_world(wind_ned: tuple[float, float, float], vel_ned: tuple[float, float, float]) -> World:
    """One level vehicle 20 m up, every rotor at hover thrust, moving at ``vel_ned``."""
    w = World(WorldConfig(1, start_ned=((0.0, 0.0, -20.0),), noise=SensorNoise(enabled=False),
                          wind=WindConfig(mean_ned_m_s=wind_ned)), [0.5])
    af = w.cfg.physics.airframe
    hover_rotor = af.mass_kg * G0_M_S2 / 4
    s = w.states
    w.states = type(s)(s.pos_ned_m, np.array([vel_ned], dtype=float), s.quat_wxyz, s.omega_frd_rad_s,
                       np.full((1, 4), hover_rotor), np.array([False]))
    return w


def test_logged_aero_force_is_the_closed_form_drag():
    """Level, yaw 0 (FRD = NED axes), rotors at hover (speed ratio 1), air-relative velocity
    v_air = v - wind: F = -m D v_air - k |v_air| v_air with D = Aero.rotor_drag_per_mass_1_s
    and k = rho C_d A / 2 (the aero model's stated form, written out here). Tolerance 1e-9 N:
    the same arithmetic in another order."""
    wind, vel = (1.0, 5.0, 0.0), (2.0, -1.0, 0.5)
    w = _hovering_world(wind, vel)
    pc = w.cfg.physics
    v_air = np.subtract(vel, wind)
    k = 0.5 * pc.aero.air_density_kg_m3 * pc.aero.parasitic_cd_area_m2
    want = -pc.airframe.mass_kg * np.asarray(pc.aero.rotor_drag_per_mass_1_s) * v_air \
        - k * np.linalg.norm(v_air) * v_air
    np.testing.assert_allclose(w.aero_force_ned_n()[0], want, rtol=0, atol=1e-9)
    (row,) = w.truth_rows([True], [False])
    cols = HEADER.split(",")
    np.testing.assert_allclose([row[cols.index(c)] for c in ("faero_x_n", "faero_y_n", "faero_z_n")],
                               want, rtol=0, atol=1e-9)


def test_logged_aero_force_is_what_the_physics_applies():
    """The physics step's own acceleration over one 2 ms substep, level, each motor
    commanded exactly its present (hover) thrust so the rotors do not change: m (v1 - v0) / dt
    = k_ge thrust + F_aero + m g (k_ge the ground-effect factor), so F_aero = m ((v1 - v0) /
    dt - g) - k_ge thrust. The step holds the
    drag of its start state, which is what the world logs; the tolerance, 1e-6 N, is float
    rounding of a 2 ms difference quotient."""
    from sitl_mock.plant import physics as ph

    w = _hovering_world((0.0, 6.0, 0.0), (1.5, 0.0, -0.3))
    pc, dt = w.cfg.physics, 0.002
    f_aero = w.aero_force_ned_n()[0]
    s0 = w.states
    hold = s0.rotor_thrust_n / pc.airframe.rotor_max_thrust_n  # target = present thrust: no lag
    wind = np.broadcast_to(w.wind_ned_m_s, (1, 3))
    s1, _ = ph.step_numpy(s0, hold, wind, np.zeros((1, 3)), np.zeros((1, 3)), pc, dt)
    np.testing.assert_allclose(s1.rotor_thrust_n, s0.rotor_thrust_n, rtol=1e-12)
    af = pc.airframe
    z_over_r = (20.0 + af.rotor_height_m) / af.rotor_radius_m  # Cheeseman & Bennett at 20 m: 1 + 2e-6
    k_ge = 1.0 / (1.0 - (0.25 / z_over_r) ** 2)
    thrust_ned = np.array([0.0, 0.0, -k_ge * float(s0.rotor_thrust_n.sum())])  # level: -T e_z
    acc = (s1.vel_ned_m_s[0] - s0.vel_ned_m_s[0]) / dt
    implied = pc.airframe.mass_kg * (acc - np.array([0.0, 0.0, pc.gravity_m_s2])) - thrust_ned
    np.testing.assert_allclose(implied, f_aero, rtol=0, atol=1e-6)


def test_compiled_aero_force_equals_the_numpy_form_over_mixed_airframes():
    """kernels.aero_force_kernel against World's numpy form (the aero module's functions),
    random states, two airframes (two groups), one vehicle on the ground: 1e-12 N, float
    rounding of the same terms in another order."""
    from sitl_mock.plant.airframe import Airframe

    rng = np.random.default_rng(7)
    heavy = Airframe(mass_kg=2.4)
    w = World(WorldConfig(5, noise=SensorNoise(enabled=False), airframes=(heavy, Airframe(), heavy, Airframe(), heavy),
                          wind=WindConfig(mean_ned_m_s=(2.0, -3.0, 0.5))), [0.5] * 5)
    s = w.states
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w.states = type(s)(s.pos_ned_m - 5.0, rng.normal(0, 4, (5, 3)), q, s.omega_frd_rad_s,
                       rng.uniform(0.5, 8.0, (5, 4)), np.array([False, False, True, False, False]))
    got = w.aero_force_ned_n(compiled=True)
    np.testing.assert_allclose(got, w.aero_force_ned_n(compiled=False), rtol=0, atol=1e-12)
    assert np.all(got[2] == 0.0) and np.all(np.abs(got[[0, 1, 3, 4]]).sum(axis=1) > 0.1)

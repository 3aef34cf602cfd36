"""sitl_mock.plant.physics against closed forms and scipy (frames, free fall, hover, rotation,
motor lag, drag, ground contact)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from companion.units import G0_M_S2
from sitl_mock.plant import aero, physics as ph
from sitl_mock.plant.airframe import Aero, Airframe, PhysicsConfig

Z3 = np.zeros((1, 3))
NO_DRAG = Aero(parasitic_cd_area_m2=0.0, rotor_drag_per_mass_1_s=(0.0, 0.0, 0.0), ground_effect=False)


def _with(states: ph.BodyStates, **kw: np.ndarray) -> ph.BodyStates:
    fields = {k: getattr(states, k) for k in
              ("pos_ned_m", "vel_ned_m_s", "quat_wxyz", "omega_frd_rad_s", "rotor_thrust_n", "on_ground")}
    fields.update(kw)
    return ph.BodyStates(**fields)


def _run(states, cmd, cfg, dt, steps, wind=Z3, fdist=Z3, tdist=Z3):
    sf = None
    for _ in range(steps):
        states, sf = ph.step(states, cmd, wind, fdist, tdist, cfg, dt)
    return states, sf


# ---------------------------------------------------------------- quaternion helpers vs scipy


def test_quaternion_helpers_match_scipy() -> None:
    """Reference: scipy Rotation (independent implementation); tolerance = double rounding."""
    r1 = Rotation.random(20, random_state=1)
    r2 = Rotation.random(20, random_state=2)
    q1, q2 = ph.rotation_to_quat_wxyz(r1), ph.rotation_to_quat_wxyz(r2)
    np.testing.assert_allclose(ph.quat_to_dcm(q1), r1.as_matrix(), atol=1e-14)
    np.testing.assert_allclose(ph.quat_to_dcm(ph.quat_mul(q1, q2)), (r1 * r2).as_matrix(), atol=1e-14)
    rotvec = np.random.default_rng(3).normal(size=(20, 3)) * np.logspace(-9, 0.5, 20)[:, None]
    np.testing.assert_allclose(
        ph.quat_to_dcm(ph.quat_exp(rotvec)), Rotation.from_rotvec(rotvec).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(ph.quat_yaw_rad(q1), r1.as_euler("ZYX")[:, 0], atol=1e-12)
    np.testing.assert_allclose(ph.quat_wxyz_to_rotation(q1).as_matrix(), r1.as_matrix(), atol=1e-14)


def test_golden_frames_yaw90_maps_forward_to_east_and_thrust_lifts() -> None:
    """Golden vectors (DESIGN §3): yaw +90 deg turns body +x into NED east; thrust along
    body -z accelerates the vehicle upward (-z NED)."""
    q = ph.quat_from_yaw(np.array([math.pi / 2]))
    np.testing.assert_allclose(ph.quat_to_dcm(q)[0] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    cfg = PhysicsConfig(aero=NO_DRAG)
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -50.0]]))
    s = _with(s, rotor_thrust_n=np.full((1, 4), cfg.airframe.rotor_max_thrust_n))
    s, sf = ph.step(s, np.ones((1, 4)), Z3, Z3, Z3, cfg, 0.002)
    assert s.vel_ned_m_s[0, 2] < 0.0  # up
    # specific force of full thrust: -4 T_max / m along body z = -(T/W) g
    np.testing.assert_allclose(sf[0], [0.0, 0.0, -cfg.airframe.thrust_to_weight * G0_M_S2], atol=1e-12)


# ---------------------------------------------------------------- translation


def test_free_fall_matches_half_g_t_squared() -> None:
    """Closed form z = z0 + g t^2 / 2. The integrator is exact for constant acceleration,
    so only rounding remains (1e-9 m over 100 m of fall)."""
    cfg = PhysicsConfig(aero=NO_DRAG)
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -1000.0], [5.0, 5.0, -500.0]]))
    z = np.zeros((2, 3))
    t = 3.0
    s, sf = _run(s, np.zeros((2, 4)), cfg, 0.002, 1500, wind=z, fdist=z, tdist=z)
    np.testing.assert_allclose(s.pos_ned_m[:, 2], np.array([-1000.0, -500.0]) + 0.5 * G0_M_S2 * t**2, atol=1e-9)
    np.testing.assert_allclose(s.vel_ned_m_s[:, 2], G0_M_S2 * t, atol=1e-10)
    np.testing.assert_allclose(sf, 0.0, atol=1e-12)  # a falling accelerometer reads zero


def test_hover_trim_thrust_equals_weight_at_hover_throttle() -> None:
    """Params contract: total thrust = weight exactly at the airframe's hover throttle
    (= MPC_THR_HOVER when the vehicle's parameter matches). Reference: m g; the vertical
    acceleration must vanish to rounding, so 1 s of hover moves < 1e-9 m."""
    cfg = PhysicsConfig(aero=NO_DRAG)
    af = cfg.airframe
    assert af.hover_throttle == pytest.approx(0.5, abs=1e-15)  # T/W = 2 (PX4 default MPC_THR_HOVER)
    assert 4 * af.rotor_max_thrust_n * af.hover_throttle == pytest.approx(af.mass_kg * G0_M_S2, rel=1e-15)
    hover = af.hover_throttle * af.rotor_max_thrust_n
    s = _with(ph.BodyStates.at_rest(np.array([[0.0, 0.0, -20.0]])), rotor_thrust_n=np.full((1, 4), hover))
    s, sf = _run(s, np.full((1, 4), af.hover_throttle), cfg, 0.002, 500)
    assert abs(s.pos_ned_m[0, 2] + 20.0) < 1e-9
    np.testing.assert_allclose(sf[0], [0.0, 0.0, -G0_M_S2], atol=1e-12)


def test_motor_lag_step_response_is_first_order() -> None:
    """Closed form T(t) = T_max (1 - exp(-t / tau_up)) rising and T_max exp(-t / tau_down)
    falling (PX4 iris time constants); the discrete lag is exact at the samples."""
    cfg = PhysicsConfig(aero=NO_DRAG)
    af = cfg.airframe
    dt = 0.002
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -100.0]]))
    for k in range(1, 26):
        s, _ = ph.step(s, np.ones((1, 4)), Z3, Z3, Z3, cfg, dt)
        expect = af.rotor_max_thrust_n * (1.0 - math.exp(-k * dt / af.motor_tau_up_s))
        np.testing.assert_allclose(s.rotor_thrust_n[0], expect, rtol=1e-12)
    s = _with(s, rotor_thrust_n=np.full((1, 4), af.rotor_max_thrust_n))
    for k in range(1, 26):
        s, _ = ph.step(s, np.zeros((1, 4)), Z3, Z3, Z3, cfg, dt)
        expect = af.rotor_max_thrust_n * math.exp(-k * dt / af.motor_tau_down_s)
        np.testing.assert_allclose(s.rotor_thrust_n[0], expect, rtol=1e-12)
    # saturation: commands outside [0, 1] are clipped; NaN stops the motor
    s, _ = _run(s, np.full((1, 4), 7.0), cfg, dt, 2000)
    np.testing.assert_allclose(s.rotor_thrust_n[0], af.rotor_max_thrust_n, rtol=1e-12)
    for stepper in (ph.step_numpy, ph.step_compiled):
        s2, _ = stepper(s, np.array([[np.nan, -1.0, 0.5, 1.0]]), Z3, Z3, Z3, cfg, dt)
        decay = af.rotor_max_thrust_n * math.exp(-dt / af.motor_tau_down_s)
        np.testing.assert_allclose(s2.rotor_thrust_n[0, :2], decay, rtol=1e-12)
        assert np.all(np.isfinite(s2.pos_ned_m))


def test_parasitic_drag_free_fall_follows_tanh_to_terminal_speed() -> None:
    """Closed form for m v' = m g - k v^2: v(t) = v_t tanh(g t / v_t), v_t = sqrt(m g / k).
    The drag is held over each step (first order), so the error shrinks linearly with dt:
    bounded by g dt (one step's change of velocity) and halved when dt is halved."""
    a = Aero(rotor_drag_per_mass_1_s=(0.0, 0.0, 0.0), ground_effect=False)
    cfg = PhysicsConfig(aero=a)
    v_t = aero.terminal_speed_quadratic_m_s(cfg.airframe.weight_n, a)
    errors = []
    for dt in (0.002, 0.001):
        s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -1e5]]))
        worst = 0.0
        for k in range(1, int(round(8.0 / dt)) + 1):
            s, _ = ph.step(s, np.zeros((1, 4)), Z3, Z3, Z3, cfg, dt)
            worst = max(worst, abs(s.vel_ned_m_s[0, 2] - v_t * math.tanh(G0_M_S2 * k * dt / v_t)))
        errors.append(worst)
        assert worst < G0_M_S2 * dt
    assert 1.6 < errors[0] / errors[1] < 2.4  # first order
    s, _ = _run(s, np.zeros((1, 4)), cfg, 0.002, 10000)  # 20 s more: tanh(~10) = 1 - 4e-9
    assert s.vel_ned_m_s[0, 2] == pytest.approx(v_t, rel=1e-6)


def test_rotor_drag_terminal_speed_and_air_relative_wind() -> None:
    """Rotor drag only (linear, Faessler-type): a level hovering vehicle pushed by a constant
    horizontal force F reaches v = F / (m d_x) (rotor speed = hover); in a steady wind it
    drifts with the air, ground speed -> wind. Time constant 1/d_x = 2.9 s; 60 s leaves
    exp(-21) ~ 1e-9 of the initial error."""
    a = Aero(parasitic_cd_area_m2=0.0, ground_effect=False)
    cfg = PhysicsConfig(aero=a)
    af = cfg.airframe
    hover = np.full((2, 4), af.hover_throttle)
    s = _with(ph.BodyStates.at_rest(np.array([[0.0, 0.0, -50.0], [0.0, 0.0, -50.0]])),
              rotor_thrust_n=hover * af.rotor_max_thrust_n)
    force = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    wind = np.array([[0.0, 0.0, 0.0], [3.0, -4.0, 0.0]])
    s, _ = _run(s, hover, cfg, 0.002, 30000, wind=wind, fdist=force, tdist=np.zeros((2, 3)))
    d_x = a.rotor_drag_per_mass_1_s[0]
    np.testing.assert_allclose(s.vel_ned_m_s[0], [2.0 / (af.mass_kg * d_x), 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(s.vel_ned_m_s[1], [3.0, -4.0, 0.0], atol=1e-6)


def test_ground_effect_factor_closed_form() -> None:
    """Cheeseman-Bennett 1/(1 - (R/4z)^2) at the rotor height, capped at z/R = 0.5 (4/3)."""
    af, a = Airframe(), Aero()
    h = np.array([0.0, 0.5, 2.0, 100.0])
    z = h + af.rotor_height_m
    expect = 1.0 / (1.0 - (af.rotor_radius_m / (4.0 * z)) ** 2)
    np.testing.assert_allclose(aero.ground_effect_factor(h, af, a), expect, rtol=1e-14)
    low = Airframe(rotor_height_m=0.01)
    np.testing.assert_allclose(aero.ground_effect_factor(np.zeros(1), low, a), 4.0 / 3.0, rtol=1e-14)
    np.testing.assert_allclose(aero.ground_effect_factor(h, af, Aero(ground_effect=False)), 1.0)


def test_hover_throttle_in_ground_effect_accelerates_upward() -> None:
    """At 0.3 m the hover throttle gives thrust k_ge m g, i.e. a = -(k_ge - 1) g (NED)."""
    a = Aero(parasitic_cd_area_m2=0.0, rotor_drag_per_mass_1_s=(0.0, 0.0, 0.0))
    cfg = PhysicsConfig(aero=a)
    af = cfg.airframe
    s = _with(ph.BodyStates.at_rest(np.array([[0.0, 0.0, -0.3]])),
              rotor_thrust_n=np.full((1, 4), af.hover_throttle * af.rotor_max_thrust_n))
    s, sf = ph.step(s, np.full((1, 4), af.hover_throttle), Z3, Z3, Z3, cfg, 0.001)
    k = aero.ground_effect_factor(np.array([0.3]), af, a)[0]
    np.testing.assert_allclose(sf[0, 2], -k * G0_M_S2, rtol=1e-12)


# ---------------------------------------------------------------- rotation


@pytest.mark.parametrize("inertia", [(0.02, 0.03, 0.04), (0.02, 0.02, 0.04)])
def test_torque_free_rotation_conserves_energy_and_momentum(inertia) -> None:
    """Torque-free rigid body: kinetic energy 1/2 w.Jw and world angular momentum R J w are
    invariants; w(t) is compared with scipy solve_ivp (rtol 1e-12) of Euler's equations.
    Heun + exponential map is second order. Its leading error is the phase error of a
    rotation at the precession rate lam = c_max |w| (c_max = max |(J_j - J_k)/J_i|):
    lam^3 dt^3 / 6 per step, lam^3 dt^2 T / 6 over T; the bound is twice that, and the
    errors must divide by 4 +/- 1 when dt is halved."""
    w0 = np.array([1.0, 0.5, 2.0])
    j = np.array(inertia)
    cfg = PhysicsConfig(airframe=Airframe(inertia_diag_kg_m2=inertia), aero=NO_DRAG)

    def euler(_t, w):
        return [(j[1] - j[2]) / j[0] * w[1] * w[2], (j[2] - j[0]) / j[1] * w[2] * w[0],
                (j[0] - j[1]) / j[2] * w[0] * w[1]]

    ref = solve_ivp(euler, (0.0, 10.0), w0, rtol=1e-12, atol=1e-12).y[:, -1]
    errs = []
    for dt in (0.002, 0.001):
        s = _with(ph.BodyStates.at_rest(np.array([[0.0, 0.0, -1e4]])), omega_frd_rad_s=w0[None, :])
        energy0 = 0.5 * w0 @ (j * w0)
        mom0 = ph.quat_to_dcm(s.quat_wxyz)[0] @ (j * w0)
        s, _ = _run(s, np.zeros((1, 4)), cfg, dt, int(round(10.0 / dt)))
        w = s.omega_frd_rad_s[0]
        mom = ph.quat_to_dcm(s.quat_wxyz)[0] @ (j * w)
        c_max = max(abs(j[1] - j[2]) / j[0], abs(j[2] - j[0]) / j[1], abs(j[0] - j[1]) / j[2])
        bound = (c_max * np.linalg.norm(w0)) ** 3 * dt**2 * 10.0 / 3.0
        e_energy = abs(0.5 * w @ (j * w) - energy0) / energy0
        e_mom = np.linalg.norm(mom - mom0) / np.linalg.norm(mom0)
        e_w = np.abs(w - ref).max() / np.linalg.norm(w0)
        assert e_energy < bound and e_mom < bound and e_w < bound
        assert abs(np.linalg.norm(s.quat_wxyz) - 1.0) < 1e-12
        errs.append(max(e_mom, e_w))
    assert 3.0 < errs[0] / errs[1] < 5.0


def test_rotor_torques_roll_pitch_yaw_signs() -> None:
    """Quad-X FRD: more thrust on the left rotors rolls right (+x), on the front rotors
    pitches up (+y), on the CCW rotors yaws right (+z); magnitudes from r x F and k_m T."""
    af = Airframe()
    b = af.allocation_matrix
    a = 0.5 * af.diagonal_m / math.sqrt(2.0)
    left = np.array([0.0, 1.0, 1.0, 0.0])   # rotors 2 (rear-left), 3 (front-left)
    front = np.array([1.0, 0.0, 1.0, 0.0])  # rotors 1, 3
    ccw = np.array([1.0, 1.0, 0.0, 0.0])    # rotors 1, 2
    np.testing.assert_allclose(b @ left, [2.0, 2 * a, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(b @ front, [2.0, 0.0, 2 * a, 0.0], atol=1e-15)
    np.testing.assert_allclose(b @ ccw, [2.0, 0.0, 0.0, 2 * af.yaw_moment_coeff_m], atol=1e-15)


# ---------------------------------------------------------------- ground contact


def test_vehicle_at_rest_on_ground_with_idle_motors_stays_still() -> None:
    """Contact model: z = 0, no motion, accelerometer reads (0, 0, -g) (the normal force)."""
    cfg = PhysicsConfig()
    s0 = ph.BodyStates.at_rest(np.array([[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]]), yaw_rad=np.array([0.3, -2.0]))
    z = np.zeros((2, 3))
    s, sf = _run(s0, np.full((2, 4), 0.05), cfg, 0.002, 2500, wind=z + [2.0, 1.0, 0.0], fdist=z, tdist=z)
    np.testing.assert_array_equal(s.pos_ned_m, s0.pos_ned_m)
    np.testing.assert_array_equal(s.vel_ned_m_s, 0.0)
    np.testing.assert_allclose(s.quat_wxyz, s0.quat_wxyz, atol=1e-15)
    assert s.on_ground.all()
    np.testing.assert_allclose(sf, [[0.0, 0.0, -G0_M_S2]] * 2, atol=1e-12)


def test_drop_lands_without_penetration_or_bounce_then_takes_off() -> None:
    """Dropped from 2 m the vehicle never goes below z = 0, stops on touchdown and stays;
    full thrust (T/W = 2 > ground-effect-free weight) lifts it off again."""
    cfg = PhysicsConfig()
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -2.0]]))
    touched = None
    for k in range(1500):
        s, _ = ph.step(s, np.zeros((1, 4)), Z3, Z3, Z3, cfg, 0.002)
        assert s.pos_ned_m[0, 2] <= 0.0
        if s.on_ground[0] and touched is None:
            touched = k
        if touched is not None:
            assert s.pos_ned_m[0, 2] == 0.0 and s.on_ground[0]
            np.testing.assert_array_equal(s.vel_ned_m_s[0], 0.0)
    assert touched is not None
    s, _ = _run(s, np.ones((1, 4)), cfg, 0.002, 250)
    assert s.pos_ned_m[0, 2] < -0.5 and not s.on_ground[0]


def test_tilted_touchdown_is_levelled_keeping_heading() -> None:
    """Landing gear: a vehicle touching down tilted rests level with its heading kept."""
    cfg = PhysicsConfig()
    q = ph.rotation_to_quat_wxyz(Rotation.from_euler("ZYX", [0.7, 0.1, -0.15]))
    s = _with(ph.BodyStates.at_rest(np.array([[0.0, 0.0, -0.01]])), quat_wxyz=q)
    s, _ = _run(s, np.zeros((1, 4)), cfg, 0.002, 100)
    assert s.on_ground[0]
    np.testing.assert_allclose(ph.quat_wxyz_to_rotation(s.quat_wxyz).as_euler("ZYX")[0], [0.7, 0.0, 0.0],
                               atol=1e-12)


def test_validate_rejects_bad_shapes_and_non_finite() -> None:
    s = ph.BodyStates.at_rest(np.zeros((2, 3)))
    s.validate()
    with pytest.raises(ph.PhysicsError):
        _with(s, quat_wxyz=np.zeros((2, 3))).validate()
    with pytest.raises(ph.PhysicsError):
        _with(s, vel_ned_m_s=np.full((2, 3), np.nan)).validate()
    with pytest.raises(ph.PhysicsError):
        ph.step(s, np.zeros((2, 4)), np.zeros(3), np.zeros((2, 3)), np.zeros((2, 3)), PhysicsConfig(), 0.0)

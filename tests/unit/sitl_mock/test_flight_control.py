"""sitl_mock.fcu.position_control: attitude law (PX4 closed forms), mixer exactness and
priorities, closed-loop attitude steps, position hold and the MPC_THR_HOVER contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from companion.units import G0_M_S2
from sitl_mock.fcu import position_control as fc
from sitl_mock.plant import physics as ph
from sitl_mock.plant.airframe import Aero, PhysicsConfig

GAINS = fc.FlightControlConfig()
CFG = PhysicsConfig(aero=Aero(ground_effect=False))
AF = CFG.airframe


def _q(yaw_deg=0.0, pitch_deg=0.0, roll_deg=0.0) -> np.ndarray:
    return ph.rotation_to_quat_wxyz(Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True))


# ---------------------------------------------------------------- attitude law


def test_attitude_law_pure_roll_and_pure_yaw_errors_closed_form() -> None:
    """PX4 AttitudeControl: rate = 2 P qe_xyz. A pure roll error th gives 2 P_roll sin(th/2)
    about x; a pure yaw error psi gives 2 P_roll sin(w psi / 2) about z with the yaw weight
    w = P_yaw / P_roll (the reduced-attitude split). Exact up to rounding."""
    g = GAINS.attitude
    th = math.radians(10.0)
    rate = fc.attitude_control(_q(), _q(roll_deg=10.0), g)
    np.testing.assert_allclose(rate[0], [2 * g.roll_p_1_s * math.sin(th / 2), 0.0, 0.0], atol=1e-12)
    psi = math.radians(30.0)
    w = g.yaw_p_1_s / g.roll_p_1_s
    rate = fc.attitude_control(_q(yaw_deg=15.0), _q(yaw_deg=45.0), g)
    np.testing.assert_allclose(rate[0], [0.0, 0.0, 2 * g.roll_p_1_s * math.sin(w * psi / 2)], atol=1e-12)


def test_attitude_law_small_error_is_p_times_rotation_vector() -> None:
    """Reference: scipy rotation vector of q^-1 q_d; for a 0.5 deg error the law equals
    P (roll/pitch) times it to second order ((0.0087 rad)^2 relative)."""
    g = GAINS.attitude
    q = _q(30.0, 5.0, -3.0)
    dq = Rotation.from_rotvec([0.006, -0.005, 0.0])
    q_sp = ph.rotation_to_quat_wxyz(ph.quat_wxyz_to_rotation(q) * dq)
    rate = fc.attitude_control(q, q_sp, g)[0]
    np.testing.assert_allclose(rate[:2], g.roll_p_1_s * dq.as_rotvec()[:2], rtol=2e-3, atol=1e-6)


def test_attitude_rates_limited_and_feed_forward_added() -> None:
    """Large errors saturate at MC_ROLLRATE_MAX; body-rate feed-forward adds (then limits)."""
    g = GAINS.attitude
    rate = fc.attitude_control(_q(), _q(roll_deg=170.0), g)
    assert rate[0, 0] == pytest.approx(g.rollrate_max_rad_s)
    ff = np.array([[0.0, 0.1, -0.2]])
    np.testing.assert_allclose(fc.attitude_control(_q(20.0), _q(20.0), g, rate_ff_frd_rad_s=ff), ff, atol=1e-12)
    # world yaw-rate feed-forward on a level vehicle appears about body z
    out = fc.attitude_control(_q(20.0), _q(20.0), g, yawrate_ff_rad_s=np.array([0.3]))
    np.testing.assert_allclose(out, [[0.0, 0.0, 0.3]], atol=1e-12)


# ---------------------------------------------------------------- mixer


def test_mixer_unsaturated_is_exact_inverse_of_effectiveness() -> None:
    """Reference: the allocation matrix B; B (cmd T_max) must reproduce (thrust, torque)."""
    thrust = np.array([12.0, 10.0])
    torque = np.array([[0.3, -0.2, 0.05], [0.0, 0.1, -0.03]])
    cmd = fc.mix(thrust, torque, AF)
    wrench = (cmd * AF.rotor_max_thrust_n) @ AF.allocation_matrix.T
    np.testing.assert_allclose(wrench, np.c_[thrust, torque], atol=1e-12)


def test_mixer_saturation_keeps_roll_pitch_and_cuts_yaw_first() -> None:
    """Priority roll/pitch > collective > yaw: a large yaw demand with roll at hover thrust
    keeps thrust and roll torque exactly and only reduces yaw; commands stay in [0, 1]."""
    thrust = np.array([AF.weight_n])
    torque = np.array([[0.5, 0.0, 2.0]])
    cmd = fc.mix(thrust, torque, AF)
    assert cmd.min() >= 0.0 and cmd.max() <= 1.0
    wrench = (cmd * AF.rotor_max_thrust_n) @ AF.allocation_matrix.T
    np.testing.assert_allclose(wrench[0, :3], [AF.weight_n, 0.5, 0.0], atol=1e-12)
    assert 0.0 < wrench[0, 3] < 2.0


def test_mixer_full_thrust_with_roll_lowers_collective_not_roll() -> None:
    """At full collective a roll demand lowers the collective to make room (PX4 desaturation)."""
    t_full = np.array([4 * AF.rotor_max_thrust_n])
    cmd = fc.mix(t_full, np.array([[0.4, 0.0, 0.0]]), AF)
    wrench = (cmd * AF.rotor_max_thrust_n) @ AF.allocation_matrix.T
    assert wrench[0, 1] == pytest.approx(0.4, abs=1e-12)
    assert wrench[0, 0] < t_full[0]
    assert cmd.max() == pytest.approx(1.0)


def test_mixer_zero_thrust_gives_no_torque_airmode_disabled() -> None:
    """PX4 default MC_AIRMODE = 0: at zero collective the torque is dropped (motors idle)."""
    cmd = fc.mix(np.zeros(1), np.array([[0.3, 0.3, 0.1]]), AF)
    np.testing.assert_allclose(cmd, 0.0, atol=1e-12)


def test_thrust_curve_maps_hover_throttle_to_weight() -> None:
    """Linear thrust curve (params): thrust_norm * 4 T_max, weight at hover_throttle."""
    np.testing.assert_allclose(fc.thrust_norm_to_n(np.array([AF.hover_throttle, 1.5, -0.2]), AF),
                               [AF.weight_n, 4 * AF.rotor_max_thrust_n, 0.0], rtol=1e-15)


# ---------------------------------------------------------------- closed loop


def _fly_attitude(q_sp: np.ndarray, seconds: float) -> np.ndarray:
    """Attitude (250 Hz) + rate (500 Hz) + mixer + physics at hover thrust; returns the
    history of the rotation angle to the setpoint [deg] and of the body->NED quaternion."""
    dt = 0.002
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -50.0]]))
    s = ph.BodyStates(s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s,
                      np.full((1, 4), AF.hover_throttle * AF.rotor_max_thrust_n), s.on_ground)
    rs = fc.RateControlState.zeros(1)
    z = np.zeros((1, 3))
    quats = []
    for k in range(int(round(seconds / dt))):
        if k % 2 == 0:
            rate_sp = fc.attitude_control(s.quat_wxyz, q_sp, GAINS.attitude)
        torque, rs = fc.rate_control(rs, s.omega_frd_rad_s, rate_sp, GAINS.rate, AF, dt)
        s, _ = ph.step(s, fc.mix(np.array([AF.weight_n]), torque, AF), z, z, z, CFG, dt)
        quats.append(s.quat_wxyz[0])
    return np.array(quats)


@pytest.mark.parametrize("axis", [2, 1])
def test_roll_pitch_step_settles_with_bounded_overshoot(axis: int) -> None:
    """20 deg roll (pitch) step. Linear design: inner rate loop ~18 rad/s, outer P 6.5 1/s
    gives damping ~0.8 (2.6 % overshoot); motor lag adds phase, so the stated bound is
    10 % overshoot, 90 % rise within 0.4 s and < 0.5 deg error after 1.5 s."""
    eul = [0.0, 0.0, 0.0]
    eul[axis] = 20.0
    quats = _fly_attitude(_q(*eul), 1.5)
    angle = ph.quat_wxyz_to_rotation(quats).as_euler("ZYX", degrees=True)[:, axis]
    assert angle.max() <= 22.0
    assert np.argmax(angle > 18.0) * 0.002 < 0.4
    err = (ph.quat_wxyz_to_rotation(_q(*eul)).inv() * ph.quat_wxyz_to_rotation(quats[-1:])).magnitude()
    assert math.degrees(err[0]) < 0.5


def test_yaw_step_settles_with_bounded_overshoot() -> None:
    """45 deg yaw step: yaw torque authority is small (k_m = 0.016 m) and the rate is
    limited, so the bound is looser: overshoot <= 10 %, error < 1 deg after 3 s."""
    quats = _fly_attitude(_q(45.0), 3.0)
    yaw = np.degrees(np.unwrap(ph.quat_yaw_rad(quats)))
    assert yaw.max() <= 49.5
    assert abs(yaw[-1] - 45.0) < 1.0


def _fly_position(hover_param: float, seconds: float, start_z=-10.0, target_z=-10.0):
    dt = 0.002
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, start_z]]))
    s = ph.BodyStates(s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s,
                      np.full((1, 4), AF.hover_throttle * AF.rotor_max_thrust_n), s.on_ground)
    sp = fc.PositionSetpoint.hold(np.array([[1.0, -2.0, target_z]]), np.array([0.5]))
    rs, ps = fc.RateControlState.zeros(1), fc.PositionControlState.zeros(1)
    z = np.zeros((1, 3))
    thrusts = []
    for k in range(int(round(seconds / dt))):
        if k % 10 == 0:  # 50 Hz position loop
            q_sp, thr, ps = fc.position_control(ps, s.pos_ned_m, s.vel_ned_m_s, sp, hover_param,
                                                GAINS.position, 0.02)
            thrusts.append(thr[0])
        if k % 2 == 0:
            rate_sp = fc.attitude_control(s.quat_wxyz, q_sp, GAINS.attitude)
        torque, rs = fc.rate_control(rs, s.omega_frd_rad_s, rate_sp, GAINS.rate, AF, dt)
        s, _ = ph.step(s, fc.mix(fc.thrust_norm_to_n(thr, AF), torque, AF), z, z, z, CFG, dt)
    return s, np.array(thrusts)


def test_position_controller_hover_thrust_is_mpc_thr_hover() -> None:
    """At zero error the position controller outputs exactly MPC_THR_HOVER, level, with the
    setpoint heading; a wrong MPC_THR_HOVER (0.42 on a 0.5 airframe) therefore starts with
    a net vertical acceleration g (0.42 / 0.5 - 1) = -0.16 g (sinking), as on PX4."""
    ps = fc.PositionControlState.zeros(2)
    sp = fc.PositionSetpoint.hold(np.array([[0.0, 0.0, -5.0]] * 2), np.array([0.3, -1.0]))
    q_sp, thr, _ = fc.position_control(ps, sp.pos_ned_m, np.zeros((2, 3)), sp, np.array([0.5, 0.42]),
                                       GAINS.position, 0.02)
    np.testing.assert_allclose(thr, [0.5, 0.42], rtol=1e-15)
    np.testing.assert_allclose(ph.quat_yaw_rad(q_sp), [0.3, -1.0], atol=1e-12)
    np.testing.assert_allclose(ph.quat_to_dcm(q_sp)[:, :, 2], [[0.0, 0.0, 1.0]] * 2, atol=1e-12)
    accel = G0_M_S2 * (1.0 - fc.thrust_norm_to_n(thr, AF) / AF.weight_n)  # NED, + = down
    np.testing.assert_allclose(accel, [0.0, G0_M_S2 * (1.0 - 0.42 / 0.5)], atol=1e-12)


@pytest.mark.parametrize("hover_param", [0.5, 0.42])
def test_position_hold_converges_even_with_wrong_hover_param(hover_param: float) -> None:
    """Closed loop, 25 s: the velocity integral absorbs a wrong MPC_THR_HOVER, so the
    position converges (< 2 cm) and the thrust settles at the airframe's true hover value
    (< 1e-3). Time constant of the slowest mode ~1/(MPC_XY_P) ~ 1 s, 25 s leaves e^-20."""
    s, thrusts = _fly_position(hover_param, 25.0, start_z=-8.0, target_z=-10.0)
    np.testing.assert_allclose(s.pos_ned_m[0], [1.0, -2.0, -10.0], atol=0.02)
    assert thrusts[-1] == pytest.approx(AF.hover_throttle, abs=1e-3)
    assert ph.quat_yaw_rad(s.quat_wxyz)[0] == pytest.approx(0.5, abs=1e-3)


def test_body_z_to_quat_matches_scipy_frame() -> None:
    """Reference: the columns of scipy's matrix; body z as requested, heading kept."""
    bz = np.array([[0.2, -0.1, 1.0], [0.0, 0.0, 1.0]])
    bz /= np.linalg.norm(bz, axis=1)[:, None]
    q = fc.body_z_to_quat(bz, np.array([0.4, -2.5]))
    m = ph.quat_wxyz_to_rotation(q).as_matrix()
    np.testing.assert_allclose(m[:, :, 2], bz, atol=1e-12)
    assert abs(m[1, 1, 0] / m[1, 0, 0] - math.tan(-2.5)) < 1e-9  # level: x axis at yaw


def test_body_z_to_quat_closed_form_equals_px4_matrix_construction() -> None:
    """The ZYX closed form equals PX4's cross-product construction (built with scipy's
    from_matrix) for random upright thrust axes and headings, to rounding."""
    rng = np.random.default_rng(4)
    bz = rng.normal(size=(200, 3)) * [0.6, 0.6, 0.0] + [0.0, 0.0, 1.0]
    bz /= np.linalg.norm(bz, axis=1)[:, None]
    yaw = rng.uniform(-math.pi, math.pi, 200)
    np.testing.assert_allclose(fc.body_z_to_quat(bz, yaw), fc._body_z_to_quat_matrix(bz, yaw), atol=1e-12)
    down = np.array([[0.0, 0.3, -1.0]]) / math.hypot(0.3, 1.0)  # upside down: matrix branch
    np.testing.assert_allclose(ph.quat_to_dcm(fc.body_z_to_quat(down, np.zeros(1)))[0, :, 2], down[0], atol=1e-12)


def test_rate_control_p_term_and_integral_limit() -> None:
    """First step from rest: torque = J P e (no integral yet is I e dt, D zero for a constant
    rate); a long saturated error drives the integral to its limit exactly."""
    g = GAINS.rate
    rs = fc.RateControlState.zeros(1)
    err = np.array([[0.1, -0.2, 0.05]])
    tq, rs = fc.rate_control(rs, np.zeros((1, 3)), err, g, AF, 0.002)
    expect = np.array(AF.inertia_diag_kg_m2) * (np.array(g.p_1_s) * err[0] + np.array(g.i_1_s2) * err[0] * 0.002)
    np.testing.assert_allclose(tq[0], expect, rtol=1e-12)
    for _ in range(5000):
        _, rs = fc.rate_control(rs, np.zeros((1, 3)), err * 100, g, AF, 0.002)
    np.testing.assert_allclose(np.abs(rs.integral_rad_s2[0]), g.integral_limit_rad_s2, rtol=1e-15)
    rs = fc.reset_rate_integral(rs, np.array([True]))
    np.testing.assert_array_equal(rs.integral_rad_s2, 0.0)


def test_land_setpoint_descends_at_land_speed_and_touches_down() -> None:
    """AUTO.LAND shape: hold x/y, fly vel_ff z = MPC_LAND_SPEED 0.7 m/s (PX4 default) down.
    From 3 m the descent rate settles to 0.7 m/s (< 0.05 m/s error: the velocity PID's
    integral removes the steady error; ground effect perturbs only the last ~0.5 m), the
    vehicle touches down at its x/y (< 5 cm) and rests on the ground."""
    cfg = PhysicsConfig()
    dt = 0.002
    s = ph.BodyStates.at_rest(np.array([[2.0, 1.0, -3.0]]))
    s = ph.BodyStates(s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s,
                      np.full((1, 4), AF.weight_n / 4), s.on_ground)
    sp = fc.PositionSetpoint(np.array([[2.0, 1.0, 0.0]]), np.array([[0.0, 0.0, 0.7]]), np.zeros(1),
                             np.array([[1.0, 1.0, 0.0]]))
    rs, ps = fc.RateControlState.zeros(1), fc.PositionControlState.zeros(1)
    z = np.zeros((1, 3))
    vz_at_1m = None
    for k in range(6000):
        if k % 10 == 0:
            q_sp, thr, ps = fc.position_control(ps, s.pos_ned_m, s.vel_ned_m_s, sp, AF.hover_throttle,
                                                GAINS.position, 0.02)
            if s.on_ground[0]:
                thr = np.zeros(1)  # land detector: motors to idle on touchdown
        if k % 2 == 0:
            rate_sp = fc.attitude_control(s.quat_wxyz, q_sp, GAINS.attitude)
        torque, rs = fc.rate_control(rs, s.omega_frd_rad_s, rate_sp, GAINS.rate, AF, dt)
        s, _ = ph.step(s, fc.mix(fc.thrust_norm_to_n(thr, AF), torque, AF), z, z, z, cfg, dt)
        if vz_at_1m is None and s.pos_ned_m[0, 2] > -1.0:
            vz_at_1m = s.vel_ned_m_s[0, 2]
    assert vz_at_1m == pytest.approx(0.7, abs=0.05)
    assert s.on_ground[0] and s.pos_ned_m[0, 2] == 0.0
    np.testing.assert_allclose(s.pos_ned_m[0, :2], [2.0, 1.0], atol=0.05)


@settings(max_examples=300, deadline=None)
@given(thrust_frac=st.floats(0.0, 1.0), tx=st.floats(-3.0, 3.0), ty=st.floats(-3.0, 3.0),
       tz=st.floats(-0.5, 0.5))
def test_mixer_properties(thrust_frac: float, tx: float, ty: float, tz: float) -> None:
    """Any demand: commands in [0, 1]; the realized roll/pitch torque is the demand scaled
    by one k in [0, 1] (direction kept), the realized yaw by its own k_yaw in [0, 1]; a
    demand the rotors can meet is met exactly (reference: the effectiveness matrix)."""
    thrust = np.array([thrust_frac * 4 * AF.rotor_max_thrust_n])
    demand = np.array([[tx, ty, tz]])
    cmd = fc.mix(thrust, demand, AF)
    assert cmd.min() >= 0.0 and cmd.max() <= 1.0
    wrench = ((cmd * AF.rotor_max_thrust_n) @ AF.allocation_matrix.T)[0]
    exact = np.linalg.solve(AF.allocation_matrix, np.r_[thrust, demand[0]]) / AF.rotor_max_thrust_n
    if exact.min() >= 0.0 and exact.max() <= 1.0:
        np.testing.assert_allclose(wrench, np.r_[thrust, demand[0]], atol=1e-9)
        return
    rp = np.hypot(tx, ty)
    if rp > 1e-9:
        k = np.hypot(*wrench[1:3]) / rp
        assert -1e-9 <= k <= 1.0 + 1e-9
        np.testing.assert_allclose(wrench[1:3], k * demand[0, :2], atol=1e-9)
    if abs(tz) > 1e-9:
        k_yaw = wrench[3] / tz
        assert -1e-9 <= k_yaw <= 1.0 + 1e-9

"""The compiled kernels compute what the vectorized numpy references compute.

Reference: physics.step_numpy and the flight_control functions (themselves tested
against closed forms). Tolerance 1e-12: the same float64 arithmetic in a different order,
over at most a few hundred steps of a stable loop, differs by a few ulps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sitl_mock.fcu import position_control as fc, inner_loop as il
from sitl_mock.base import kernels
from sitl_mock.plant import physics as ph
from sitl_mock.base.jit import HAVE_JIT
from sitl_mock.plant.airframe import Aero, PhysicsConfig

FIELDS = ("pos_ned_m", "vel_ned_m_s", "quat_wxyz", "omega_frd_rad_s", "rotor_thrust_n")


def _random_states(n: int, seed: int) -> ph.BodyStates:
    rng = np.random.default_rng(seed)
    pos = np.c_[rng.normal(size=(n, 2)) * 5, -rng.uniform(0.0, 3.0, n)]
    pos[0, 2] = 0.0  # one on the ground
    s = ph.BodyStates.at_rest(pos)
    return ph.BodyStates(s.pos_ned_m, rng.normal(size=(n, 3)),
                         ph.rotation_to_quat_wxyz(Rotation.random(n, random_state=seed)),
                         rng.normal(size=(n, 3)), rng.uniform(0.0, 6.0, (n, 4)), s.on_ground)


def _assert_states_close(a: ph.BodyStates, b: ph.BodyStates) -> None:
    for f in FIELDS:
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-12, rtol=1e-12, err_msg=f)
    np.testing.assert_array_equal(a.on_ground, b.on_ground)


@pytest.mark.parametrize("aero_cfg", [Aero(), Aero(ground_effect=False)])
def test_compiled_physics_step_matches_numpy(aero_cfg: Aero) -> None:
    cfg = PhysicsConfig(aero=aero_cfg)
    rng = np.random.default_rng(1)
    s_c = s_n = _random_states(7, 2)
    wind, fdist, tdist = rng.normal(size=3), rng.normal(size=(7, 3)), rng.normal(size=(7, 3)) * 0.05
    for k in range(200):
        cmd = rng.uniform(-0.2, 1.2, (7, 4))
        cmd[0] = 0.1  # vehicle 0 stays on the ground (contact branch)
        s_c, sf_c = ph.step_compiled(s_c, cmd, wind, fdist, tdist, cfg, 0.002)
        s_n, sf_n = ph.step_numpy(s_n, cmd, wind, fdist, tdist, cfg, 0.002)
        _assert_states_close(s_c, s_n)
        np.testing.assert_allclose(sf_c, sf_n, atol=1e-11)
    assert s_c.on_ground[0] and not s_c.on_ground.all()


def test_kernel_source_runs_as_plain_python() -> None:
    """The kernels' Python source (what runs without numba) gives the same step."""
    cfg = PhysicsConfig()
    s = _random_states(3, 5)
    cmd = np.full((3, 4), 0.6)
    z = np.zeros((3, 3))
    func = kernels.physics_kernel.py_func if HAVE_JIT else kernels.physics_kernel
    out = (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 4)), np.empty((3, 3)), np.empty((3, 4)),
           np.empty(3, dtype=bool), np.empty((3, 3)))
    func(s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s, s.rotor_thrust_n, cmd, z, z, z,
         *ph.plant_constants(cfg, 0.002).kernel, 0.002, *out)
    ref, sf = ph.step_numpy(s, cmd, z, z, z, cfg, 0.002)
    _assert_states_close(ph.BodyStates(*out[:6]), ref)
    np.testing.assert_allclose(out[6], sf, atol=1e-11)


def _command(n: int, seed: int) -> il.InnerLoopCommand:
    rng = np.random.default_rng(seed)
    return il.InnerLoopCommand(
        ph.rotation_to_quat_wxyz(Rotation.random(n, random_state=seed + 1)), rng.uniform(5.0, 24.0, n),
        rng.normal(size=(n, 3)) * 0.1, rng.normal(size=(n, 3)),
        np.arange(n) % 3 == 1, np.arange(n) % 4 == 2, np.full(n, 0.1))


@pytest.mark.parametrize("att_every", [1, 2])
def test_inner_loop_kernel_matches_numpy_reference(att_every: int) -> None:
    """Attitude (incl. large errors), direct rate mode, saturated mixing, motor override."""
    cfg = PhysicsConfig()
    gains = fc.FlightControlConfig()
    rng = np.random.default_rng(3)
    s_c = s_n = _random_states(7, 4)
    r_c = r_n = fc.RateControlState(rng.normal(size=(7, 3)), rng.normal(size=(7, 3)))
    for tick in range(20):
        cmd = _command(7, 10 + tick)
        args = (cmd, rng.normal(size=3), rng.normal(size=(7, 3)), rng.normal(size=(7, 3)) * 0.02,
                cfg, gains, 0.002, 10, att_every)
        a = il.run_inner_loop(s_c, r_c, *args, compiled=True)
        b = il.run_inner_loop(s_n, r_n, *args, compiled=False)
        _assert_states_close(a.states, b.states)
        np.testing.assert_allclose(a.rate_state.integral_rad_s2, b.rate_state.integral_rad_s2, atol=1e-12)
        np.testing.assert_allclose(a.rate_sp_frd_rad_s, b.rate_sp_frd_rad_s, atol=1e-12)
        np.testing.assert_allclose(a.specific_force_frd_m_s2, b.specific_force_frd_m_s2, atol=1e-11)
        s_c, r_c, s_n, r_n = a.states, a.rate_state, b.states, b.rate_state


def test_inner_loop_does_not_modify_inputs_and_hovers() -> None:
    """Inputs are copied; at hover thrust and level setpoint a hovering vehicle stays put."""
    cfg = PhysicsConfig(aero=Aero(ground_effect=False))
    af = cfg.airframe
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -5.0]]))
    s = ph.BodyStates(s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s,
                      np.full((1, 4), af.weight_n / 4), s.on_ground)
    before = s.pos_ned_m.copy()
    cmd = il.InnerLoopCommand.attitude(s.quat_wxyz, np.array([af.weight_n]))
    res = il.run_inner_loop(s, fc.RateControlState.zeros(1), cmd, np.zeros(3), np.zeros(3), np.zeros(3),
                            cfg, fc.FlightControlConfig(), 0.002, 500)
    np.testing.assert_array_equal(s.pos_ned_m, before)
    np.testing.assert_allclose(res.states.pos_ned_m, before, atol=1e-9)
    with pytest.raises(ValueError):
        il.run_inner_loop(s, fc.RateControlState.zeros(1), cmd, np.zeros(3), np.zeros(3), np.zeros(3),
                          cfg, fc.FlightControlConfig(), 0.002, 0)


def test_position_kernel_matches_numpy_reference() -> None:
    """Random errors large enough to hit the speed, acceleration and tilt limits, partial
    position weights, per-vehicle hover throttles."""
    rng = np.random.default_rng(8)
    n = 60
    state = fc.PositionControlState(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    sp = fc.PositionSetpoint(rng.normal(size=(n, 3)) * 20, rng.normal(size=(n, 3)) * 3,
                             rng.uniform(-3.2, 3.2, n), (rng.uniform(size=(n, 3)) > 0.3) * 1.0)
    pos, vel = rng.normal(size=(n, 3)) * 5, rng.normal(size=(n, 3)) * 3
    hover = rng.uniform(0.3, 0.7, n)
    # MPC_ACC_HOR_MAX = 5 m/s^2 alone keeps the tilt at atan(5/g) = 27 deg; raise it so the
    # 45 deg tilt limit is exercised too
    gains = dataclasses.replace(fc.PositionGains(), xy_acc_max_m_s2=20.0)
    for _ in range(5):
        qa, ta, sa = fc.position_control(state, pos, vel, sp, hover, gains, 0.02, compiled=True)
        qb, tb, sb = fc.position_control(state, pos, vel, sp, hover, gains, 0.02, compiled=False)
        np.testing.assert_allclose(qa, qb, atol=1e-12)
        np.testing.assert_allclose(ta, tb, atol=1e-12)
        np.testing.assert_allclose(sa.integral_m_s2, sb.integral_m_s2, atol=1e-12)
        np.testing.assert_array_equal(sa.vel_prev_ned_m_s, sb.vel_prev_ned_m_s)
        state, vel = sa, vel + rng.normal(size=(n, 3))
    tilt = np.degrees(np.arccos(np.clip(ph.quat_to_dcm(qa)[:, 2, 2], -1, 1)))
    assert tilt.max() == pytest.approx(45.0, abs=1e-9)  # the tilt limit was exercised


def test_warm_up_runs_every_kernel() -> None:
    kernels.warm_up()  # must not raise (and compiles/loads every kernel when numba is present)


def test_same_seed_same_flight_through_wind_and_sensors() -> None:
    """Reproducibility: the whole chain (Dryden wind, sensors, position + inner loops,
    physics) run twice with one seed gives identical arrays; another seed differs."""
    from sitl_mock.plant import sensors, wind

    def fly(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        field = wind.WindField(wind.WindConfig(mean_ned_m_s=(2.0, 0.0, 0.0),
                                               turbulence=wind.DrydenTurbulence(8.0)), rng)
        suite = sensors.SensorSuite(3, sensors.SensorNoise(), rng)
        cfg, gains = PhysicsConfig(), fc.FlightControlConfig()
        s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 5.0, 0.0]]))
        sp = fc.PositionSetpoint.hold(s.pos_ned_m + [0.0, 0.0, -3.0], np.zeros(3))
        rs, ps = fc.RateControlState.zeros(3), fc.PositionControlState.zeros(3)
        out = []
        for tick in range(100):
            pos_meas = suite.position(s.pos_ned_m)
            q_sp, thr, ps = fc.position_control(ps, pos_meas, suite.velocity(s.vel_ned_m_s), sp,
                                                0.5, gains.position, 0.02)
            cmd = il.InnerLoopCommand.attitude(q_sp, fc.thrust_norm_to_n(thr, cfg.airframe))
            res = il.run_inner_loop(s, rs, cmd, field.at(tick * 0.02), np.zeros(3), np.zeros(3),
                                    cfg, gains, 0.002, 10, 2)
            s, rs = res.states, res.rate_state
            out.append(np.concatenate([s.pos_ned_m.ravel(), s.quat_wxyz.ravel(), pos_meas.ravel()]))
        return np.array(out)

    a = fly(5)
    np.testing.assert_array_equal(fly(5), a)
    assert not np.array_equal(fly(6), a)

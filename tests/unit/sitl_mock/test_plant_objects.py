"""The objects that hold the constants of the plant and flight control (built once) compute
what the one-call functions compute, and the implementation choice is explicit.

Reference: run_inner_loop / position_control, which build their constants per call;
bit-equal (assert_array_equal) because both paths run the same compiled code on the same
inputs, only the constants' construction and the call route (specialized entry point vs
numba's dispatcher) differ."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sitl_mock.base import jit as _jit, kernels
from sitl_mock.fcu import position_control as fc, inner_loop as il
from sitl_mock.plant import physics as ph
from sitl_mock.plant.airframe import PhysicsConfig


def _states(n: int, seed: int) -> ph.BodyStates:
    rng = np.random.default_rng(seed)
    pos = np.c_[rng.normal(size=(n, 2)) * 5, -rng.uniform(0.5, 3.0, n)]
    s = ph.BodyStates.at_rest(pos)
    return ph.BodyStates(s.pos_ned_m, rng.normal(size=(n, 3)),
                         ph.rotation_to_quat_wxyz(Rotation.random(n, random_state=seed)),
                         rng.normal(size=(n, 3)), rng.uniform(0.0, 6.0, (n, 4)), s.on_ground)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_inner_loop_object_equals_the_one_call_form(compiled: bool) -> None:
    cfg, gains = PhysicsConfig(), fc.FlightControlConfig()
    loop = il.InnerLoop(cfg, gains, 0.002, 10, 2, compiled=compiled)
    s, rs = _states(5, 1), fc.RateControlState.zeros(5)
    cmd = il.InnerLoopCommand.attitude(ph.rotation_to_quat_wxyz(Rotation.random(5, random_state=2)),
                                       np.full(5, 14.0))
    wind = np.array([1.0, -0.5, 0.2])
    for _ in range(5):
        a = loop.run(s, rs, cmd, wind, np.zeros(3), np.zeros(3))
        b = il.run_inner_loop(s, rs, cmd, wind, np.zeros(3), np.zeros(3), cfg, gains, 0.002, 10, 2,
                              compiled=compiled)
        for f in ("pos_ned_m", "vel_ned_m_s", "quat_wxyz", "omega_frd_rad_s", "rotor_thrust_n", "on_ground"):
            np.testing.assert_array_equal(getattr(a.states, f), getattr(b.states, f), err_msg=f)
        np.testing.assert_array_equal(a.rate_state.integral_rad_s2, b.rate_state.integral_rad_s2)
        np.testing.assert_array_equal(a.specific_force_frd_m_s2, b.specific_force_frd_m_s2)
        s, rs = a.states, a.rate_state


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_position_controller_equals_position_control(compiled: bool) -> None:
    rng = np.random.default_rng(4)
    n = 9
    gains = fc.PositionGains()
    ctl = fc.PositionController(gains, 0.02, compiled=compiled)
    state = fc.PositionControlState(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    sp = fc.PositionSetpoint(rng.normal(size=(n, 3)) * 10, rng.normal(size=(n, 3)),
                             rng.uniform(-3.0, 3.0, n), np.ones((n, 3)))
    pos, vel = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    qa, ta, sa = ctl.run(state, pos, vel, sp, 0.5)
    qb, tb, sb = fc.position_control(state, pos, vel, sp, 0.5, gains, 0.02, compiled=compiled)
    np.testing.assert_array_equal(qa, qb)
    np.testing.assert_array_equal(ta, tb)
    np.testing.assert_array_equal(sa.integral_m_s2, sb.integral_m_s2)


def test_constant_records_are_typed_and_complete() -> None:
    """The records carry every field the kernels read, with float64 arrays."""
    cfg = PhysicsConfig()
    plant = ph.plant_constants(cfg, 0.002).kernel
    inner = fc.inner_constants(fc.FlightControlConfig(), cfg.airframe, 0.002)
    pos = fc.position_constants(fc.PositionGains(), 0.02)
    for rec, cls in ((plant, kernels.PlantConsts), (inner, kernels.InnerConsts),
                     (pos, kernels.PositionConsts)):
        assert type(rec) is cls
        for name, value in zip(cls._fields, rec):
            assert isinstance(value, (float, np.ndarray)), name
            if isinstance(value, np.ndarray):
                assert value.dtype == np.float64 and value.flags.c_contiguous, name
    with pytest.raises(ph.PhysicsError):
        ph.plant_constants(cfg, 0.0)


def test_the_implementation_is_a_parameter_and_its_default_is_logged(caplog, monkeypatch) -> None:
    assert _jit.use_compiled(True) is True
    assert _jit.use_compiled(False) is False
    monkeypatch.setattr(_jit, "_logged", False)
    with caplog.at_level(logging.INFO, logger="sitl_mock.base.kernels"):
        assert _jit.use_compiled(None) is _jit.HAVE_JIT
        _jit.use_compiled(None)
    lines = [r.getMessage() for r in caplog.records if r.name == "sitl_mock.base.kernels"]
    assert len(lines) == 1 and lines[0].startswith("hot loops: ")

"""sitl_mock.plant.disturbance profiles (closed forms) and the applied wrench in the physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_mock.plant import physics as ph
from sitl_mock.plant.disturbance import DisturbanceEvent, DisturbanceSchedule, Profile
from sitl_mock.plant.airframe import Aero, PhysicsConfig


def test_profiles_closed_form() -> None:
    step = DisturbanceEvent(50.0, force_ned_n=(1.0, 0.0, 0.0))
    ramp = DisturbanceEvent(10.0, force_ned_n=(1.0, 0.0, 0.0), profile=Profile.RAMP, rise_s=4.0, end_s=30.0)
    cos = DisturbanceEvent(10.0, torque_frd_nm=(0.0, 0.0, 0.1), profile=Profile.ONE_MINUS_COS, rise_s=2.0)
    assert step.level(49.99) == 0.0 and step.level(50.0) == 1.0 and step.level(1e6) == 1.0
    assert ramp.level(11.0) == pytest.approx(0.25) and ramp.level(20.0) == 1.0 and ramp.level(30.0) == 0.0
    assert cos.level(11.0) == pytest.approx(0.5) and cos.level(10.5) == pytest.approx(0.5 * (1 - math.cos(math.pi / 4)))
    with pytest.raises(ValueError):
        DisturbanceEvent(0.0, profile=Profile.RAMP)


def test_schedule_selects_vehicles_and_sums_events() -> None:
    sched = DisturbanceSchedule([
        DisturbanceEvent(50.0, force_ned_n=(2.0, 0.0, 0.0), vehicles=(1,)),
        DisturbanceEvent(50.0, force_ned_n=(0.0, 1.0, 0.0), torque_frd_nm=(0.0, 0.0, 0.05)),
    ], n_vehicles=3)
    f, t = sched.at(10.0)
    np.testing.assert_array_equal(f, 0.0)
    np.testing.assert_array_equal(t, 0.0)
    f, t = sched.at(60.0)
    np.testing.assert_allclose(f, [[0, 1, 0], [2, 1, 0], [0, 1, 0]])
    np.testing.assert_allclose(t, [[0, 0, 0.05]] * 3)
    with pytest.raises(ValueError):
        DisturbanceSchedule([DisturbanceEvent(0.0, vehicles=(3,))], n_vehicles=3)


def test_step_force_gives_closed_form_motion() -> None:
    """A 2.6 N step on a 1.3 kg body with no thrust and no drag: a = F/m + g e_z exactly, so
    x = F t^2 / (2 m) after the step (exact integrator for constant acceleration)."""
    cfg = PhysicsConfig(aero=Aero(parasitic_cd_area_m2=0.0, ground_effect=False))
    sched = DisturbanceSchedule([DisturbanceEvent(1.0, force_ned_n=(2.6, 0.0, 0.0))], 1)
    s = ph.BodyStates.at_rest(np.array([[0.0, 0.0, -1e4]]))
    dt = 0.002
    z = np.zeros((1, 3))
    for k in range(1500):
        f, tq = sched.at(k * dt)
        s, _ = ph.step(s, np.zeros((1, 4)), z, f, tq, cfg, dt)
    assert s.pos_ned_m[0, 0] == pytest.approx(2.6 / 1.3 * 2.0**2 / 2, rel=1e-9)

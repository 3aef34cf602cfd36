"""The restructured plant and flight control fly the trajectories the code flew before.

Fixture ``data/trajectory_pre_restructure.npz`` was recorded at commit 121d575 (before
the kernels' constants became typed records and the rotation helpers moved to
sitl_mock.base.rotation) by running ``_fly(compiled=True)`` and ``_fly_world()`` below on that
code and keeping every 5th tick (20 rows of each 2 s run):

    plant: 4 vehicles, position loop (50 Hz) + inner loop (500 Hz physics, attitude at
           250 Hz) through Dryden turbulence (seed 11), a step force/torque disturbance at
           0.6 s, one vehicle with its motors held off for 0.2 s on the ground;
    world: World.tick of 3 vehicles (seed 4, turbulence) under a position, an attitude
           and a body-rate command.

Tolerance 1e-9 (absolute, on metres, m/s, rad/s, newtons): the compiled path reproduces
the old numbers exactly (0.0 measured), the numpy reference agrees with it to ~1e-14 (a
different order of the same float64 operations, measured 1.4e-14 over 2 s); 1e-9 leaves
room for that rounding growing through a closed loop but not for any change of the model,
which would move these states by far more (measured: a 1e-6 relative change of the
attitude P gain moves them by 5e-6 within 2 s, of the mass by 1.5e-5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sitl_mock.fcu import position_control as fc, inner_loop as il
from sitl_mock.plant import physics as ph
from sitl_mock.plant.disturbance import DisturbanceEvent, DisturbanceSchedule
from sitl_mock.plant.airframe import PhysicsConfig
from sitl_mock.plant.wind import DrydenTurbulence, WindConfig, WindField

FIXTURE = Path(__file__).parent / "data" / "trajectory_pre_restructure.npz"
N = 4
TICKS = 100  # 2 s of 20 ms control ticks
KEEP = slice(4, None, 5)  # every 5th tick, as stored
ATOL = 1e-9


def _fly(compiled: bool) -> np.ndarray:
    cfg, gains = PhysicsConfig(), fc.FlightControlConfig()
    field = WindField(WindConfig(mean_ned_m_s=(2.0, -1.0, 0.0), turbulence=DrydenTurbulence(8.0)),
                      np.random.default_rng(11))
    sched = DisturbanceSchedule((DisturbanceEvent(0.6, force_ned_n=(1.5, 0.0, -0.5),
                                                  torque_frd_nm=(0.02, -0.01, 0.005)),), N)
    start = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, -2.0], [0.0, 5.0, 0.0], [5.0, 5.0, -1.0]])
    s = ph.BodyStates.at_rest(start, np.array([0.0, 0.5, -1.0, 2.5]))
    target = start + np.array([[3.0, 1.0, -4.0], [-2.0, 2.0, -1.0], [0.0, 0.0, -2.0], [0.0, 0.0, 0.0]])
    sp = fc.PositionSetpoint.hold(target, np.array([1.0, 0.5, -1.0, 2.5]))
    rs, ps = fc.RateControlState.zeros(N), fc.PositionControlState.zeros(N)
    rows = []
    for tick in range(TICKS):
        t = tick * 0.02
        wind = field.at(t)
        fdist, tdist = sched.at(t)
        q_sp, thr, ps = fc.position_control(ps, s.pos_ned_m, s.vel_ned_m_s, sp, 0.5, gains.position,
                                            0.02, compiled=compiled)
        cmd = il.InnerLoopCommand.attitude(q_sp, fc.thrust_norm_to_n(thr, cfg.airframe))
        if tick < 10:  # vehicle 3: motors off first (override), then flies attitude
            cmd = il.InnerLoopCommand(cmd.quat_sp_wxyz, cmd.thrust_n, cmd.rate_ff_frd_rad_s,
                                      cmd.rate_sp_frd_rad_s, cmd.use_rate_sp,
                                      np.array([False, False, False, True]), np.zeros(N))
        res = il.run_inner_loop(s, rs, cmd, wind, fdist, tdist, cfg, gains, 0.002, 10, 2,
                                compiled=compiled)
        s, rs = res.states, res.rate_state
        rows.append(np.concatenate([s.pos_ned_m.ravel(), s.vel_ned_m_s.ravel(), s.quat_wxyz.ravel(),
                                    s.omega_frd_rad_s.ravel(), s.rotor_thrust_n.ravel(),
                                    rs.integral_rad_s2.ravel(), ps.integral_m_s2.ravel(),
                                    res.specific_force_frd_m_s2.ravel()]))
    return np.array(rows)


def _fly_world() -> np.ndarray:
    from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
    from sitl_mock.world import World, WorldConfig

    w = World(WorldConfig(3, seed=4, wind=WindConfig(mean_ned_m_s=(1.0, 0.0, 0.0),
                                                    turbulence=DrydenTurbulence(6.0))), [0.5] * 3)
    cmds = [ControlCommand(ControlKind.POSITION, pos_ned=(1.0, 0.0, -3.0), yaw_rad=0.3),
            ControlCommand(ControlKind.ATTITUDE, q_wxyz=(1.0, 0.0, 0.0, 0.0), thrust_norm=0.6),
            ControlCommand(ControlKind.RATES, rates_frd=(0.0, 0.0, 0.2), thrust_norm=0.55)]
    rows = []
    for _ in range(TICKS):
        w.tick(cmds, np.zeros(3, bool))
        s = w.states
        rows.append(np.concatenate([s.pos_ned_m.ravel(), s.vel_ned_m_s.ravel(), s.quat_wxyz.ravel(),
                                    s.omega_frd_rad_s.ravel(), s.rotor_thrust_n.ravel(),
                                    w.specific_force_frd.ravel()]))
    return np.array(rows)


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(FIXTURE) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_plant_and_flight_control_fly_the_recorded_trajectory(recorded, compiled: bool) -> None:
    got = _fly(compiled)[KEEP]
    assert got.shape == recorded["plant"].shape
    np.testing.assert_allclose(got, recorded["plant"], rtol=0.0, atol=ATOL)


def test_world_flies_the_recorded_trajectory(recorded) -> None:
    got = _fly_world()[KEEP]
    assert got.shape == recorded["world"].shape
    np.testing.assert_allclose(got, recorded["world"], rtol=0.0, atol=ATOL)


def test_the_fixture_moves_enough_to_be_a_test(recorded) -> None:
    """The recorded runs climb, turn and feel the disturbance: not a vehicle at rest."""
    plant = recorded["plant"]
    assert np.ptp(plant[:, :12], axis=0).max() > 2.0   # metres travelled
    assert np.ptp(recorded["world"][:, :9], axis=0).max() > 1.0

"""Real-time factor of the mock vehicle's physics, alone and with its inner flight control.

Figures for 1 and 7 hovering vehicles (struct-of-arrays, one call for all vehicles):
- ``physics``: physics.step only (compiled kernel, and the vectorized numpy reference),
  rotor commands held at the hover throttle;
- ``inner``: the vehicle's whole inner loop per 20 ms control tick: position loop at
  50 Hz, then inner_loop.InnerLoop.run (attitude every step, rate loop, mixer and
  physics every step) compiled, and the numpy reference with the attitude loop at 250 Hz.
- ``--world-tick N ...``: instead, CPU time of one ``World.tick`` (position loop, inner
  loop, physics, truth collision check; no sensors, no MAVLink) for N vehicles holding
  5 m, best of 3 x 500 ticks.
Real-time factor = simulated seconds / seconds; both wall time and this process's CPU
time are shown (the CPU figure is less disturbed by other load on the machine).

Run: python bench/bench_physics.py [--sim-s 20] [--hz 500 250] [--world-tick 1 7 50]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sitl_mock.fcu import position_control as fc
from sitl_mock.fcu import inner_loop
from sitl_mock.plant import physics
from sitl_mock.plant.airframe import PhysicsConfig


def _hovering(n: int) -> physics.BodyStates:
    cfg = PhysicsConfig()
    af = cfg.airframe
    s = physics.BodyStates.at_rest(np.c_[np.arange(n) * 5.0, np.zeros(n), np.full(n, -5.0)])
    return physics.BodyStates(s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s,
                              np.full((n, 4), af.hover_throttle * af.rotor_max_thrust_n), s.on_ground)


def bench_physics(n: int, hz: float, sim_s: float, compiled: bool) -> tuple[float, float]:
    """(wall RTF, CPU RTF) of one physics step per call."""
    cfg = PhysicsConfig(physics_hz=hz)
    dt = cfg.dt_s
    s = _hovering(n)
    cmd = np.full((n, 4), cfg.airframe.hover_throttle)
    z = np.zeros((n, 3))
    stepper = physics.step_compiled if compiled else physics.step_numpy
    consts = physics.plant_constants(cfg, dt)  # built once, as the world does
    stepper(s, cmd, z, z, z, cfg, dt, constants=consts)  # compile / warm up
    steps = int(round(sim_s * hz))
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        s, _sf = stepper(s, cmd, z, z, z, cfg, dt, constants=consts)
    return sim_s / (time.perf_counter() - w0), sim_s / (time.process_time() - c0)


def bench_inner(n: int, hz: float, sim_s: float, compiled: bool) -> tuple[float, float]:
    """(wall RTF, CPU RTF) of position control per tick + the tick's inner loop."""
    cfg = PhysicsConfig(physics_hz=hz)
    af = cfg.airframe
    gains = fc.FlightControlConfig()
    dt = cfg.dt_s
    per_tick = int(round(hz / 50.0))
    att_every = 1 if compiled else max(1, int(round(hz / 250.0)))
    s = _hovering(n)
    sp = fc.PositionSetpoint.hold(s.pos_ned_m, np.zeros(n))
    rs, ps = fc.RateControlState.zeros(n), fc.PositionControlState.zeros(n)
    z = np.zeros((n, 3))
    ticks = int(round(sim_s * 50.0))
    loop = inner_loop.InnerLoop(cfg, gains, dt, per_tick, att_every, compiled=compiled)
    pos_consts = fc.position_constants(gains.position, 0.02)
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(ticks):
        q_sp, thr, ps = fc.position_control(ps, s.pos_ned_m, s.vel_ned_m_s, sp,
                                            af.hover_throttle, gains.position, 0.02,
                                            compiled=compiled, constants=pos_consts)
        cmd = inner_loop.InnerLoopCommand.attitude(q_sp, fc.thrust_norm_to_n(thr, af))
        res = loop.run(s, rs, cmd, z, z, z)
        s, rs = res.states, res.rate_state
    if np.abs(s.pos_ned_m - sp.pos_ned_m).max() > 0.05:
        raise RuntimeError("hover drifted: the benchmark flew something else than a hover")
    return sim_s / (time.perf_counter() - w0), sim_s / (time.process_time() - c0)


def bench_world_tick(n: int, ticks: int = 500) -> float:
    """CPU time of one World.tick [us], n vehicles holding 5 m (best of 3 x ``ticks``)."""
    from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
    from sitl_mock.world import World, WorldConfig

    world = World(WorldConfig(n), [0.5] * n)
    start, _ = world.cfg.start_positions()
    cmds = [ControlCommand(ControlKind.POSITION, pos_ned=(p[0], p[1], -5.0)) for p in start]
    landed = np.zeros(n, dtype=bool)
    for _ in range(400):  # climb to the hold (and compile)
        world.tick(cmds, landed)
    best = np.inf
    for _ in range(3):
        c0 = time.process_time()
        for _ in range(ticks):
            world.tick(cmds, landed)
        best = min(best, (time.process_time() - c0) / ticks * 1e6)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sim-s", type=float, default=20.0)
    p.add_argument("--hz", type=float, nargs="+", default=[500.0, 250.0])
    p.add_argument("--vehicles", type=int, nargs="+", default=[1, 7])
    p.add_argument("--world-tick", type=int, nargs="+", metavar="N",
                   help="print the CPU time of World.tick for these vehicle counts instead")
    a = p.parse_args()
    if a.world_tick:
        for n in a.world_tick:
            print(f"World.tick, {n} vehicle(s): {bench_world_tick(n):7.1f} us CPU per 20 ms tick")
        return
    print(f"numba kernels: {'compiled' if physics.HAVE_JIT else 'not available (numpy only)'}")
    for hz in a.hz:
        for n in a.vehicles:
            figs = []
            for label, fn, comp in (("physics compiled", bench_physics, True),
                                    ("physics numpy", bench_physics, False),
                                    ("inner compiled", bench_inner, True),
                                    ("inner numpy", bench_inner, False)):
                if comp and not physics.HAVE_JIT:
                    continue
                sim = a.sim_s if comp else min(a.sim_s, 5.0)
                wall, cpu = fn(n, hz, sim, comp)
                figs.append(f"{label} {wall:7.1f}x (cpu {cpu:7.1f}x)")
            print(f"{hz:5.0f} Hz, {n} vehicle(s): " + " | ".join(figs))


if __name__ == "__main__":
    main()

"""The vehicle's inner loop over one control tick: attitude -> rate -> mixer -> physics.

``run_inner_loop`` advances N vehicles by ``substeps`` physics steps holding the tick's
setpoints (attitude + thrust, or body rates + thrust, or a motor override such as
disarmed = 0 / armed idle), wind and disturbances. The attitude loop runs every
``att_every`` physics steps (PX4 runs mc_att_control at ~250 Hz: att_every = 2 at
500 Hz), the rate loop and mixer every step.

``InnerLoop`` holds the constants of one airframe (built once, e.g. per world) and runs
ticks; ``run_inner_loop`` is the one-call form. Two implementations of the same
computation, chosen by the ``compiled`` parameter: the compiled kernels
(``kernels.inner_loop_kernel``, the default when numba is installed: one call per tick, no
Python per step) and the vectorized numpy reference (``flight_control`` +
``physics.step_numpy``), tested to agree to 1e-12. Inputs are never modified.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl_mock.base import kernels
from sitl_mock.base.arrays import as_c
from sitl_mock.base.jit import use_compiled
from sitl_mock.fcu import position_control as fc
from sitl_mock.plant import physics
from sitl_mock.plant.airframe import PhysicsConfig


@dataclass(frozen=True)
class InnerLoopCommand:
    """Setpoints of N vehicles held over a tick.

    quat_sp_wxyz (N, 4) attitude setpoint (body -> NED); thrust_n (N,) collective thrust
    [N] (``flight_control.thrust_norm_to_n`` of the normalized thrust); rate_ff_frd_rad_s
    (N, 3) body-rate feed-forward; rate_sp_frd_rad_s (N, 3) body-rate setpoint used instead
    of the attitude loop where use_rate_sp (N,) is true; motor_override (N,) true to send
    motor_override_cmd (N,) to every rotor (0 disarmed, idle when armed on the ground).
    """

    quat_sp_wxyz: np.ndarray
    thrust_n: np.ndarray
    rate_ff_frd_rad_s: np.ndarray
    rate_sp_frd_rad_s: np.ndarray
    use_rate_sp: np.ndarray
    motor_override: np.ndarray
    motor_override_cmd: np.ndarray

    @classmethod
    def attitude(cls, quat_sp_wxyz: np.ndarray, thrust_n: np.ndarray,
                 rate_ff_frd_rad_s: np.ndarray | None = None) -> "InnerLoopCommand":
        """Attitude + thrust for every vehicle (no overrides)."""
        q = np.asarray(quat_sp_wxyz, dtype=float)
        n = q.shape[0]
        ff = np.zeros((n, 3)) if rate_ff_frd_rad_s is None else np.asarray(rate_ff_frd_rad_s, float)
        return cls(q, np.asarray(thrust_n, float).reshape(n), ff, np.zeros((n, 3)),
                   np.zeros(n, dtype=bool), np.zeros(n, dtype=bool), np.zeros(n))


@dataclass(frozen=True)
class InnerLoopResult:
    """After the tick: states, rate-loop memory, the last step's specific force (N, 3)
    FRD [m/s^2] (the accelerometer truth) and the last body-rate setpoint (N, 3)."""

    states: physics.BodyStates
    rate_state: fc.RateControlState
    specific_force_frd_m_s2: np.ndarray
    rate_sp_frd_rad_s: np.ndarray


class InnerLoop:
    """The inner loop of vehicles flying one airframe, its constants built once.

    ``physics_cfg`` and ``gains`` at physics step ``dt_s`` [s], ``substeps`` steps per
    tick, the attitude loop every ``att_every`` steps. ``compiled``: True the compiled
    kernels, False the numpy reference, None the default (``sitl_mock.base.jit.use_compiled``:
    compiled when numba is installed; True without numba runs the kernels as plain Python).
    """

    def __init__(self, physics_cfg: PhysicsConfig, gains: fc.FlightControlConfig, dt_s: float,
                 substeps: int, att_every: int = 1, compiled: bool | None = None) -> None:
        if substeps < 1 or att_every < 1:
            raise ValueError("substeps and att_every must be >= 1")
        af = physics_cfg.airframe
        self.physics_cfg = physics_cfg
        self.gains = gains
        self.dt_s = float(dt_s)
        self.substeps = int(substeps)
        self.att_every = int(att_every)
        self.compiled = use_compiled(compiled)
        self.plant = physics.plant_constants(physics_cfg, dt_s)
        self.inner = fc.inner_constants(gains, af, dt_s)
        self.rate = fc.rate_constants(gains.rate, af, dt_s)
        self.mix = fc.mix_constants(af)
        self._kernel = kernels.specialize(kernels.inner_loop_kernel, *self._example_args()) \
            if self.compiled else None

    def _example_args(self) -> tuple:
        """Arguments of ``kernels.inner_loop_kernel`` of the types ``_run_kernel`` passes."""
        v3, v4, v1, b1 = np.zeros((1, 3)), np.zeros((1, 4)), np.zeros(1), np.zeros(1, np.bool_)
        return (self.substeps, self.att_every, v3, v3, v4, v3, v4, b1, v3, v3, v3, v3, v4, v3, v3,
                b1, v1, b1, v1, v3, v3, v3, self.inner, self.plant.kernel, self.dt_s)

    def run(self, states: physics.BodyStates, rate_state: fc.RateControlState,
            command: InnerLoopCommand, wind_ned_m_s: np.ndarray, fdist_ned_n: np.ndarray,
            tdist_frd_nm: np.ndarray) -> InnerLoopResult:
        """Advance one tick under ``command`` (held); wind_ned_m_s, fdist_ned_n,
        tdist_frd_nm (N, 3) or (3,), held over the tick. Inputs are not modified."""
        if self.compiled:
            return self._run_kernel(states, rate_state, command, wind_ned_m_s, fdist_ned_n,
                                    tdist_frd_nm)
        return self._run_numpy(states, rate_state, command, wind_ned_m_s, fdist_ned_n, tdist_frd_nm)

    def _run_kernel(self, states, rate_state, command, wind, fdist, tdist) -> InnerLoopResult:
        n = states.n
        f64, c = np.float64, "C"  # fresh C-contiguous copies: the kernel works in place
        pos, vel = np.array(states.pos_ned_m, f64, order=c), np.array(states.vel_ned_m_s, f64, order=c)
        quat, omega = np.array(states.quat_wxyz, f64, order=c), np.array(states.omega_frd_rad_s, f64, order=c)
        thrust = np.array(states.rotor_thrust_n, f64, order=c)
        ground = np.array(states.on_ground, np.bool_, order=c)
        sf = np.zeros((n, 3))
        integral = np.array(rate_state.integral_rad_s2, f64, order=c)
        omega_prev = np.array(rate_state.omega_prev_frd_rad_s, f64, order=c)
        rate_sp = np.zeros((n, 3))
        n3, n4, n1 = (n, 3), (n, 4), (n,)
        self._kernel(self.substeps, self.att_every, pos, vel, quat, omega, thrust, ground, sf,
                     as_c(wind, n3), as_c(fdist, n3), as_c(tdist, n3),
                     as_c(command.quat_sp_wxyz, n4), as_c(command.rate_ff_frd_rad_s, n3),
                     as_c(command.rate_sp_frd_rad_s, n3), as_c(command.use_rate_sp, n1, np.bool_),
                     as_c(command.thrust_n, n1), as_c(command.motor_override, n1, np.bool_),
                     as_c(command.motor_override_cmd, n1),
                     integral, omega_prev, rate_sp, self.inner, self.plant.kernel, self.dt_s)
        return InnerLoopResult(physics.BodyStates(pos, vel, quat, omega, thrust, ground),
                               fc.RateControlState(integral, omega_prev), sf, rate_sp)

    def _run_numpy(self, states, rate_state, command, wind, fdist, tdist) -> InnerLoopResult:
        af, gains, dt_s = self.physics_cfg.airframe, self.gains, self.dt_s
        override = np.asarray(command.motor_override, bool)
        use_direct = np.asarray(command.use_rate_sp, bool)
        sf = np.zeros((states.n, 3))
        rate_sp = np.zeros((states.n, 3))
        for k in range(self.substeps):
            if k % self.att_every == 0:
                rate_sp = fc.attitude_control(states.quat_wxyz, command.quat_sp_wxyz, gains.attitude,
                                              command.rate_ff_frd_rad_s)
                rate_sp = np.where(use_direct[:, None], command.rate_sp_frd_rad_s, rate_sp)
            torque, rate_state = fc.rate_control(rate_state, states.omega_frd_rad_s, rate_sp,
                                                 gains.rate, af, dt_s, constants=self.rate)
            cmd = fc.mix(np.asarray(command.thrust_n, float), torque, af, constants=self.mix)
            cmd = np.where(override[:, None], np.asarray(command.motor_override_cmd, float)[:, None], cmd)
            states, sf = physics.step_numpy(states, cmd, wind, fdist, tdist, self.physics_cfg, dt_s,
                                            constants=self.plant)
        return InnerLoopResult(states, rate_state, sf, rate_sp)


def run_inner_loop(
    states: physics.BodyStates,
    rate_state: fc.RateControlState,
    command: InnerLoopCommand,
    wind_ned_m_s: np.ndarray,
    fdist_ned_n: np.ndarray,
    tdist_frd_nm: np.ndarray,
    physics_cfg: PhysicsConfig,
    gains: fc.FlightControlConfig,
    dt_s: float,
    substeps: int,
    att_every: int = 1,
    compiled: bool | None = None,
) -> InnerLoopResult:
    """Advance ``substeps`` physics steps of ``dt_s`` under ``command`` (held): one
    ``InnerLoop(...).run(...)``, its constants built for this call (a caller that steps
    every tick keeps an ``InnerLoop``).

    wind_ned_m_s, fdist_ned_n, tdist_frd_nm: (N, 3) or (3,), held over the tick.
    ``compiled`` None = the compiled kernels when numba is available; True / False forces
    one implementation (True without numba runs the kernels as plain Python)."""
    loop = InnerLoop(physics_cfg, gains, dt_s, substeps, att_every, compiled)
    return loop.run(states, rate_state, command, wind_ned_m_s, fdist_ned_n, tdist_frd_nm)

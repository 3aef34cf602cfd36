"""The vehicle's inner loop over one control tick: attitude -> rate -> mixer -> physics.

``run_inner_loop`` advances N vehicles by ``substeps`` physics steps holding the tick's
setpoints (attitude + thrust, or body rates + thrust, or a motor override such as
disarmed = 0 / armed idle), wind and disturbances. The attitude loop runs every
``att_every`` physics steps (PX4 runs mc_att_control at ~250 Hz: att_every = 2 at
500 Hz), the rate loop and mixer every step.

Two implementations of the same computation: the compiled kernels
(``kernels.inner_loop_kernel``, used when numba is installed: one call per tick, no Python
per step) and the vectorized numpy reference (``flight_control`` + ``physics.step_numpy``),
tested to agree to 1e-12. Inputs are never modified.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl_mock import flight_control as fc
from sitl_mock import kernels, physics
from sitl_mock._jit import HAVE_JIT
from sitl_mock.params import PhysicsConfig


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


def _c(a: np.ndarray, n: int, shape: tuple, dtype=np.float64) -> np.ndarray:
    """C-contiguous (n, *shape) array of ``dtype`` from ``a``, copying only if needed."""
    full = (n, *shape)
    if type(a) is np.ndarray and a.shape == full and a.dtype == dtype and a.flags.c_contiguous:
        return a
    out = np.empty(full, dtype=dtype)
    out[...] = a
    return out


def _control_consts(gains: fc.FlightControlConfig, physics_cfg: PhysicsConfig, dt_s: float) -> tuple:
    af = physics_cfg.airframe
    att = gains.attitude
    rc = fc._rate_const(gains.rate, af, dt_s)  # noqa: SLF001 - same package, shared constants
    mc = fc._mix_const(af)  # noqa: SLF001
    yaw_w = min(max(att.yaw_p_1_s / att.roll_p_1_s, 0.0), 1.0)
    return (att.roll_p_1_s, yaw_w, fc._rate_limits(att), rc.p, rc.i_dt, rc.d_dt, rc.ff,  # noqa: SLF001
            rc.lim, rc.inertia, np.ascontiguousarray(mc.b_inv), mc.t_max)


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
    """Advance ``substeps`` physics steps of ``dt_s`` under ``command`` (held).

    wind_ned_m_s, fdist_ned_n, tdist_frd_nm: (N, 3) or (3,), held over the tick.
    ``compiled`` None = the compiled kernels when numba is available; True / False forces
    one implementation (True without numba runs the kernels as plain Python)."""
    if substeps < 1 or att_every < 1:
        raise ValueError("substeps and att_every must be >= 1")
    use_kernel = HAVE_JIT if compiled is None else compiled
    if use_kernel:
        return _run_kernel(states, rate_state, command, wind_ned_m_s, fdist_ned_n, tdist_frd_nm,
                           physics_cfg, gains, dt_s, substeps, att_every)
    return _run_numpy(states, rate_state, command, wind_ned_m_s, fdist_ned_n, tdist_frd_nm,
                      physics_cfg, gains, dt_s, substeps, att_every)


def _run_kernel(states, rate_state, command, wind, fdist, tdist, physics_cfg, gains, dt_s,
                substeps, att_every) -> InnerLoopResult:
    n = states.n
    pos, vel = states.pos_ned_m.copy(), states.vel_ned_m_s.copy()
    quat, omega = states.quat_wxyz.copy(), states.omega_frd_rad_s.copy()
    thrust, ground = states.rotor_thrust_n.copy(), states.on_ground.copy()
    sf = np.zeros((n, 3))
    integral = rate_state.integral_rad_s2.copy()
    omega_prev = rate_state.omega_prev_frd_rad_s.copy()
    rate_sp = np.zeros((n, 3))
    pc = physics._compiled(physics_cfg, dt_s)  # noqa: SLF001 - same package
    kernels.inner_loop_kernel(
        substeps, att_every, pos, vel, quat, omega, thrust, ground, sf,
        _c(wind, n, (3,)), _c(fdist, n, (3,)), _c(tdist, n, (3,)),
        _c(command.quat_sp_wxyz, n, (4,)), _c(command.rate_ff_frd_rad_s, n, (3,)),
        _c(command.rate_sp_frd_rad_s, n, (3,)), _c(command.use_rate_sp, n, (), np.bool_),
        _c(command.thrust_n, n, ()), _c(command.motor_override, n, (), np.bool_),
        _c(command.motor_override_cmd, n, ()),
        integral, omega_prev, rate_sp,
        *_control_consts(gains, physics_cfg, dt_s), *pc.kernel, dt_s)
    return InnerLoopResult(physics.BodyStates(pos, vel, quat, omega, thrust, ground),
                           fc.RateControlState(integral, omega_prev), sf, rate_sp)


def _run_numpy(states, rate_state, command, wind, fdist, tdist, physics_cfg, gains, dt_s,
               substeps, att_every) -> InnerLoopResult:
    af = physics_cfg.airframe
    override = np.asarray(command.motor_override, bool)
    use_direct = np.asarray(command.use_rate_sp, bool)
    sf = np.zeros((states.n, 3))
    rate_sp = np.zeros((states.n, 3))
    for k in range(substeps):
        if k % att_every == 0:
            rate_sp = fc.attitude_control(states.quat_wxyz, command.quat_sp_wxyz, gains.attitude,
                                          command.rate_ff_frd_rad_s)
            rate_sp = np.where(use_direct[:, None], command.rate_sp_frd_rad_s, rate_sp)
        torque, rate_state = fc.rate_control(rate_state, states.omega_frd_rad_s, rate_sp,
                                             gains.rate, af, dt_s)
        cmd = fc.mix(np.asarray(command.thrust_n, float), torque, af)
        cmd = np.where(override[:, None], np.asarray(command.motor_override_cmd, float)[:, None], cmd)
        states, sf = physics.step_numpy(states, cmd, wind, fdist, tdist, physics_cfg, dt_s)
    return InnerLoopResult(states, rate_state, sf, rate_sp)

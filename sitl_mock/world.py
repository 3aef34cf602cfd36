"""The world of N vehicles: one vectorized physics state, flight control, sensors, truth.

Pure (no sockets, no wall clock): ``World.tick(commands)`` advances every vehicle by one
20 ms control tick (``TickPlan.substeps`` physics steps), ``World.samples()`` gives what
each vehicle publishes (its estimator output with the sensor noise of COMMON.md),
``World.truth_rows()`` the truth log rows (DESIGN §7).

Frames: the world, its truth log and every sample's ``pos_ned`` are in the mission frame
(NED about ``origin_lla``, DESIGN §7). Each vehicle's estimator origin is its spawn point
(:meth:`WorldConfig.estimator_origins`; PX4 SITL: every instance's EKF takes its origin
where it booted), and its links publish local positions about it (sitl_mock.px4.telemetry).

The autopilots' setpoints (``ControlCommand`` per vehicle) are turned into rotor
commands by the vectorized flight controller; the world owns wind, disturbances and
truth collision detection between vehicles, and the one simulated UTC of all its
vehicles (``utc_epoch_us + t_us``, clock.py).

Airframes: every vehicle flies its own :class:`~sitl_mock.plant.airframe.Airframe`
(``WorldConfig.airframes``, default ``physics.airframe`` for all). Vehicles that share an
airframe are stepped together by one call of the compiled inner loop; a world with
several airframes makes one call per airframe on its vehicles' rows, so mass, inertia,
rotor geometry and the rate loop's inertia scaling are each vehicle's own.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pymap3d

from sitl_mock.base.clock import TICK_US, TickPlan
from sitl_mock.base import kernels
from sitl_mock.base.geodesy import NedToGeodetic
from sitl_mock.fcu import inner_loop
from sitl_mock.fcu import position_control as fcl
from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
from sitl_mock.plant import collision, physics
from sitl_mock.plant.airframe import Airframe, PhysicsConfig
from sitl_mock.plant.disturbance import DisturbanceEvent, DisturbanceSchedule
from sitl_mock.plant.sensors import SensorNoise, SensorSuite
from sitl_mock.plant.wind import WindConfig, WindField
from sitl_mock.samples import EstimatorOrigin, SampleBlock, TelemetrySample

DEFAULT_ORIGIN_LLA = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich, lat deg, lon deg, alt m AMSL), used without a mission."""

TAKEOFF_INTEGRATOR_HOLD_M = 0.3
"""A position-controlled vehicle climbing away within this height of the ground keeps its
position integrators reset, as PX4's position controller does until its takeoff ramp is
done (mc_pos_control: reset while not taken off); the land detector has already called it
airborne on its thrust by then."""
GRID_SPACING_M = 2.0
"""Default start grid spacing on the ground [m] (> 0.5 m contact distance, PX4 multi-vehicle
SITL spreads instances a few metres apart)."""

IDLE_MOTOR_CMD = 0.05
"""Rotor command of an armed vehicle on the ground (PX4 spins motors at idle, PWM_MIN ~ 5 %)."""

CONTACT_DISTANCE_M = 0.5
"""Truth collision distance between vehicle centres [m] (issue 3: 450 mm frame + props)."""


class WorldError(ValueError):
    """Invalid world configuration."""


@dataclass(frozen=True)
class WorldConfig:
    """Vehicles, start poses, rates and seeds of one world."""

    n_vehicles: int
    start_ned: tuple[tuple[float, float, float], ...] = ()
    start_yaw_deg: tuple[float, ...] = ()
    physics_hz: int = 500
    attitude_hz: int = 250
    """Attitude-loop rate [Hz] (PX4 runs mc_att_control at ~250 Hz); it runs every
    max(1, physics_hz // attitude_hz) physics steps, the rate loop and mixer every step."""
    seed: int = 0
    noise: SensorNoise = field(default_factory=SensorNoise)
    origin_lla: tuple[float, float, float] = DEFAULT_ORIGIN_LLA
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    contact_distance_m: float = CONTACT_DISTANCE_M
    wind: WindConfig = field(default_factory=WindConfig)
    disturbances: tuple[DisturbanceEvent, ...] = ()
    flight_control: fcl.FlightControlConfig = field(default_factory=fcl.FlightControlConfig)
    airframes: tuple[Airframe, ...] = ()
    """Airframe of each vehicle (N entries), or empty: ``physics.airframe`` for all."""
    utc_epoch_us: int = 0
    """Simulated UTC at sim time 0 [us since 1970-01-01] (``sitl-mock --utc-epoch``);
    every vehicle publishes ``utc_epoch_us + t_us`` in SYSTEM_TIME."""

    def __post_init__(self) -> None:
        if self.n_vehicles < 1:
            raise WorldError("need at least one vehicle")
        if self.start_ned and len(self.start_ned) != self.n_vehicles:
            raise WorldError(f"{len(self.start_ned)} start poses for {self.n_vehicles} vehicles")
        if self.airframes and len(self.airframes) != self.n_vehicles:
            raise WorldError(f"{len(self.airframes)} airframes for {self.n_vehicles} vehicles")
        if self.utc_epoch_us < 0:
            raise WorldError(f"utc_epoch_us must be >= 0, got {self.utc_epoch_us}")
        TickPlan(self.physics_hz)
        if self.attitude_hz <= 0:
            raise WorldError(f"attitude rate must be positive, got {self.attitude_hz} Hz")

    def vehicle_airframes(self) -> tuple[Airframe, ...]:
        """(N,) the airframe each vehicle flies."""
        return self.airframes or (self.physics.airframe,) * self.n_vehicles

    def start_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) start positions NED [m] and (N,) yaw [rad]; default a ground grid."""
        n = self.n_vehicles
        if self.start_ned:
            pos = np.array(self.start_ned, dtype=float)
        else:
            cols = math.ceil(math.sqrt(n))
            pos = np.array([[GRID_SPACING_M * (i // cols), GRID_SPACING_M * (i % cols), 0.0]
                            for i in range(n)])
        yaw = np.radians(np.array(self.start_yaw_deg, dtype=float)) if self.start_yaw_deg \
            else np.zeros(n)
        return pos, yaw

    def estimator_origins(self) -> tuple[EstimatorOrigin, ...]:
        """(N,) each vehicle's estimator origin: its spawn point, in the world frame and
        geodetic (pymap3d about ``origin_lla``). PX4 SITL multi-vehicle: each instance's EKF
        sets its origin from its first GPS fix, where the vehicle booted."""
        pos, _ = self.start_positions()
        lat, lon, alt = pymap3d.ned2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], *self.origin_lla)
        lat, lon, alt = np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)
        return tuple(EstimatorOrigin(tuple(float(v) for v in pos[i]),  # type: ignore[arg-type]
                                     (float(lat[i]), float(lon[i]), float(alt[i])))
                     for i in range(self.n_vehicles))


def grid_start(i: int, n: int) -> tuple[float, float, float]:
    """Default start of vehicle ``i`` of ``n`` (the grid of :meth:`WorldConfig.start_positions`)."""
    cols = math.ceil(math.sqrt(n))
    return (GRID_SPACING_M * (i // cols), GRID_SPACING_M * (i % cols), 0.0)


@dataclass(frozen=True)
class _AirframeGroup:
    """The vehicles flying one airframe: their row indices and the physics they step."""

    index: np.ndarray
    physics: PhysicsConfig


def _airframe_groups(cfg: WorldConfig) -> tuple[_AirframeGroup, ...]:
    """Vehicles grouped by (equal) airframe, in order of first appearance."""
    rows: dict[Airframe, list[int]] = {}
    for i, af in enumerate(cfg.vehicle_airframes()):
        rows.setdefault(af, []).append(i)
    return tuple(
        _AirframeGroup(np.array(idx), cfg.physics if af == cfg.physics.airframe
                       else dataclasses.replace(cfg.physics, airframe=af))
        for af, idx in rows.items())


def _rows(states: physics.BodyStates, idx: np.ndarray) -> physics.BodyStates:
    return physics.BodyStates(states.pos_ned_m[idx], states.vel_ned_m_s[idx], states.quat_wxyz[idx],
                              states.omega_frd_rad_s[idx], states.rotor_thrust_n[idx],
                              states.on_ground[idx])


def _command_rows(c: inner_loop.InnerLoopCommand, idx: np.ndarray) -> inner_loop.InnerLoopCommand:
    return inner_loop.InnerLoopCommand(
        c.quat_sp_wxyz[idx], c.thrust_n[idx], c.rate_ff_frd_rad_s[idx], c.rate_sp_frd_rad_s[idx],
        c.use_rate_sp[idx], c.motor_override[idx], c.motor_override_cmd[idx])


class World:
    """N vehicles stepped together; deterministic for a seed."""

    def __init__(self, cfg: WorldConfig, hover_thrust: Sequence[float]) -> None:
        self.cfg = cfg
        self._geodetic = NedToGeodetic(cfg.origin_lla)
        self.plan = TickPlan(cfg.physics_hz)
        self.n = cfg.n_vehicles
        self.airframes = cfg.vehicle_airframes()
        self._groups = _airframe_groups(cfg)
        pos, yaw = cfg.start_positions()
        self.ground_z = np.zeros(self.n)  # ground plane z = 0 under every vehicle (physics.step)
        self.states = physics.BodyStates.at_rest(pos, yaw)
        self.specific_force_frd = np.tile([0.0, 0.0, -cfg.physics.gravity_m_s2], (self.n, 1))
        self.t_us = 0
        self.sensors = SensorSuite(self.n, cfg.noise, np.random.default_rng([cfg.seed, 1]))
        self.wind = WindField(cfg.wind, np.random.default_rng([cfg.seed, 2]))
        self.schedule = DisturbanceSchedule(cfg.disturbances, self.n)
        self.collision_cfg = collision.CollisionConfig(cfg.contact_distance_m)
        self.collisions = collision.CollisionState.initial(self.n)
        self.control = _FlightControl(self.airframes, cfg.flight_control, TICK_US / 1e6)
        att_every = max(1, cfg.physics_hz // cfg.attitude_hz)
        self._inner = tuple(inner_loop.InnerLoop(g.physics, cfg.flight_control, self.plan.dt_s,
                                                 self.plan.substeps, att_every) for g in self._groups)
        k0, z3, z4 = self._inner[0].plant.kernel, np.zeros((1, 3)), np.zeros((1, 4))
        self._aero_kernel = kernels.specialize(  # skips numba's per-call type dispatch
            kernels.aero_force_kernel, z3, z4, z4, z3, k0.drag_c, k0.par_k, k0.ratio_c,
            np.zeros(1, dtype=np.bool_), z3.copy())
        self.hover_thrust = np.asarray(hover_thrust, dtype=float)
        self.fdist_ned_n = np.zeros((self.n, 3))
        self.tdist_frd_nm = np.zeros((self.n, 3))
        self.wind_ned_m_s = np.zeros(3)
        self._environment()
        self.collisions, _ = collision.update(self.collisions, self.states.pos_ned_m, 0.0,
                                              self.collision_cfg)

    @property
    def utc_us(self) -> int:
        """The world's simulated UTC now [us since 1970]: utc_epoch_us + sim time."""
        return self.cfg.utc_epoch_us + self.t_us

    @property
    def contacts(self) -> tuple[collision.ContactEvent, ...]:
        """Truth contacts so far (pairs entering the contact distance)."""
        return self.collisions.contacts

    def _environment(self) -> None:
        """Wind and disturbance wrench for the interval starting now (held over the tick;
        the turbulence updates at 50 Hz and gusts build up over seconds)."""
        t_s = self.t_us / 1e6
        self.wind_ned_m_s = self.wind.at(t_s)
        self.fdist_ned_n, self.tdist_frd_nm = self.schedule.at(t_s)

    # ------------------------------------------------------------------ stepping
    def tick(self, commands: Sequence[ControlCommand], landed: np.ndarray | None = None) -> None:
        """Advance all vehicles by one control tick holding ``commands``.

        ``landed`` (N,) is each commander's landed state (integrators reset while landed).
        """
        if landed is None:
            landed = self.states.on_ground
        self.control.set_commands(commands, self.states, self.hover_thrust, np.asarray(landed, bool))
        ctl = self.control
        command = ctl.inner_command()
        if len(self._groups) == 1:
            res = self._inner[0].run(self.states, ctl.rate_state, command, self.wind_ned_m_s,
                                     self.fdist_ned_n, self.tdist_frd_nm)
            self.states, ctl.rate_state = res.states, res.rate_state
            self.specific_force_frd = res.specific_force_frd_m_s2
        else:
            self._tick_groups(command)
        self.t_us += TICK_US
        if self.n > 1:
            self.collisions, _ = collision.update(self.collisions, self.states.pos_ned_m,
                                                  self.t_us / 1e6, self.collision_cfg)
        self._environment()

    def _tick_groups(self, command: inner_loop.InnerLoopCommand) -> None:
        """One inner-loop call per airframe on its vehicles' rows, results written back."""
        ctl = self.control
        s = self.states
        new = [np.empty_like(a) for a in (s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s,
                                          s.rotor_thrust_n, s.on_ground)]
        integral = np.empty_like(ctl.rate_state.integral_rad_s2)
        omega_prev = np.empty_like(ctl.rate_state.omega_prev_frd_rad_s)
        sf = np.empty_like(self.specific_force_frd)
        for g, loop in zip(self._groups, self._inner):
            idx = g.index
            rate = fcl.RateControlState(ctl.rate_state.integral_rad_s2[idx],
                                        ctl.rate_state.omega_prev_frd_rad_s[idx])
            res = loop.run(_rows(s, idx), rate, _command_rows(command, idx), self.wind_ned_m_s,
                           self.fdist_ned_n[idx], self.tdist_frd_nm[idx])
            r = res.states
            for out, part in zip(new, (r.pos_ned_m, r.vel_ned_m_s, r.quat_wxyz, r.omega_frd_rad_s,
                                       r.rotor_thrust_n, r.on_ground)):
                out[idx] = part
            integral[idx] = res.rate_state.integral_rad_s2
            omega_prev[idx] = res.rate_state.omega_prev_frd_rad_s
            sf[idx] = res.specific_force_frd_m_s2
        self.states = physics.BodyStates(*new)
        ctl.rate_state = fcl.RateControlState(integral, omega_prev)
        self.specific_force_frd = sf

    # ------------------------------------------------------------------ outputs
    def samples(self, home_alt_amsl_m: Sequence[float] | None = None) -> list[TelemetrySample]:
        """What every vehicle publishes at this tick (noisy unless noise is off), one record
        per vehicle: :meth:`sample_block`'s rows (the same draws)."""
        return self.sample_block(home_alt_amsl_m).samples()

    def sample_block(self, home_alt_amsl_m: Sequence[float] | None = None, *,
                     compiled: bool | None = None) -> SampleBlock:
        """What every vehicle publishes at this tick, as columns (noisy unless noise is off).

        ``home_alt_amsl_m`` (N,) gives the relative altitude of GLOBAL_POSITION_INT.
        ``compiled``: the sensor models through their kernel or in numpy (SensorSuite.publish).
        """
        s = self.states
        n = self.n
        pub = self.sensors.publish(s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s,
                                   self.specific_force_frd, TICK_US / 1e6, compiled=compiled)
        pos = pub.pos_ned_m
        h0 = self.cfg.origin_lla[2]
        lat, lon, alt = self._geodetic(pos[:, 0], pos[:, 1], pos[:, 2])
        home = np.full(n, h0) if home_alt_amsl_m is None else np.asarray(home_alt_amsl_m, dtype=float)
        att_on, q_sp, rates_sp, thrust, pos_on, p_sp, v_ff, yaw = self.control.setpoint_arrays()
        return SampleBlock(
            self.t_us, self.utc_us, pos, pub.vel_ned_m_s, pub.quat_wxyz, pub.rates_frd_rad_s,
            pub.accel_frd_m_s2, pub.gyro_frd_rad_s, lat, lon, alt, alt - home, pub.vel_frd_m_s,
            att_on, q_sp, rates_sp, thrust, pos_on, p_sp, v_ff, yaw, pub.estimator)

    def commanded_thrust_norm(self) -> np.ndarray:
        """(N,) collective thrust the flight controller commanded on the last tick (0..1)."""
        return self.control.commanded_thrust_norm()

    def aero_force_ned_n(self, compiled: bool | None = None) -> np.ndarray:
        """(N, 3) aerodynamic force on each vehicle now [N, NED] (``physics.aero_force_ned_n``:
        rotor and parasitic drag at the present state, rotor thrusts and wind; zero on the
        ground). What the wind does to a vehicle acts through this force, so it is logged
        beside the injected wrench: a disturbance model is judged against their sum. Ground
        effect, a thrust factor, is not in it (1 to within 0.1 % above one metre).
        ``compiled``: the compiled kernel or the numpy form (None: the default)."""
        s = self.states
        wind = np.broadcast_to(self.wind_ned_m_s, (self.n, 3))
        if len(self._groups) == 1:
            return physics.aero_force_ned_n(s, wind, self._inner[0].plant, compiled=compiled,
                                            kernel=self._aero_kernel)
        out = np.empty((self.n, 3))
        for g, loop in zip(self._groups, self._inner):
            i = g.index  # fancy indexing: contiguous copies of the group's rows
            out[i] = physics.aero_force_ned_n(s.take(i), wind[i], loop.plant, compiled=compiled,
                                              kernel=self._aero_kernel)
        return out

    def truth_rows(self, armed: Sequence[bool], landed: Sequence[bool]) -> list[list[float]]:
        """Truth log rows (DESIGN §7 column order, then the aerodynamic force) for this
        tick, one per vehicle."""
        s = self.states
        fd = self.fdist_ned_n
        td = self.tdist_frd_nm
        t_s = self.t_us / 1e6
        block = np.hstack([s.pos_ned_m, s.quat_wxyz, s.vel_ned_m_s, s.omega_frd_rad_s]).tolist()
        fdl, tdl, fal = fd.tolist(), td.tolist(), self.aero_force_ned_n().tolist()
        return [[t_s, i + 1, *block[i], int(armed[i]), int(landed[i]), *fdl[i], *tdl[i], *fal[i]]
                for i in range(self.n)]


# ---------------------------------------------------------------------- flight control
_KIND_OFF, _KIND_IDLE = int(ControlKind.OFF), int(ControlKind.IDLE)
_KIND_RATES, _KIND_POSITION = int(ControlKind.RATES), int(ControlKind.POSITION)
"""Plain ints: numpy compares an int array with an IntEnum member several times slower."""

class _FlightControl:
    """Per-vehicle setpoints -> rotor commands through sitl_mock.fcu.position_control (vectorized).

    The position loop runs once per control tick (PX4's mc_pos_control runs at the
    estimator rate, ~50-100 Hz); attitude, rate control and mixing run inside
    sitl_mock.fcu.inner_loop (attitude every ``att_every`` physics steps, rate loop and mixer
    every step). Integrators are reset while a vehicle is landed or its motors are off
    (PX4 does).
    """

    def __init__(self, airframes: Sequence[Airframe], fc: fcl.FlightControlConfig, tick_dt_s: float) -> None:
        n = len(airframes)
        self.max_thrust_n = np.array([4.0 * af.rotor_max_thrust_n for af in airframes])
        """(N,) collective thrust of each vehicle at full throttle [N] (thrust_norm = 1)."""
        self.fc = fc
        self.n = n
        self.tick_dt_s = tick_dt_s
        self.kind = np.zeros(n, dtype=int)
        self.q_sp = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.rates_sp = np.zeros((n, 3))
        self.rates_ff = np.zeros((n, 3))
        self.thrust_norm = np.zeros(n)
        self.rates_mode = np.zeros(n, dtype=bool)
        self.off = np.ones(n, dtype=bool)
        self.idle = np.zeros(n, dtype=bool)
        self.rate_state = fcl.RateControlState.zeros(n)
        self.pos_state = fcl.PositionControlState.zeros(n)
        self._position = fcl.PositionController(fc.position, tick_dt_s)
        self._pos_sp = np.zeros((n, 3))
        self._vel_ff = np.zeros((n, 3))
        self._yaw = np.zeros(n)
        self._weight = np.ones((n, 3))

    def set_commands(self, commands: Sequence[ControlCommand], s: physics.BodyStates,
                     hover: np.ndarray, landed: np.ndarray) -> None:
        """Latch this tick's setpoints; position setpoints become attitude + thrust here."""
        # grouped by kind: one fancy-indexed write per array instead of one per vehicle
        att_idx: list[int] = []
        rate_idx: list[int] = []
        pos_idx: list[int] = []
        groups = {ControlKind.ATTITUDE: att_idx, ControlKind.RATES: rate_idx,
                  ControlKind.POSITION: pos_idx}
        for i, c in enumerate(commands):
            g = groups.get(c.kind)
            if g is not None:
                g.append(i)
        self.kind[:] = [int(c.kind) for c in commands]
        if att_idx:
            cs = [commands[i] for i in att_idx]
            self.q_sp[att_idx] = [c.q_wxyz for c in cs]
            self.rates_ff[att_idx] = [c.rates_frd for c in cs]
            self.thrust_norm[att_idx] = [c.thrust_norm for c in cs]
        if rate_idx:
            cs = [commands[i] for i in rate_idx]
            self.rates_sp[rate_idx] = [c.rates_frd for c in cs]
            self.thrust_norm[rate_idx] = [c.thrust_norm for c in cs]
        if pos_idx:
            cs = [commands[i] for i in pos_idx]
            self._pos_sp[pos_idx] = [c.pos_ned for c in cs]
            self._vel_ff[pos_idx] = [c.vel_ned for c in cs]
            self._yaw[pos_idx] = [c.yaw_rad for c in cs]
            self._weight[pos_idx] = [c.pos_weight for c in cs]
            self.rates_ff[pos_idx] = 0.0
        kind = self.kind
        self.rates_mode = kind == _KIND_RATES
        self.off = kind == _KIND_OFF
        self.idle = kind == _KIND_IDLE
        taking_off = ((-s.pos_ned_m[:, 2] < TAKEOFF_INTEGRATOR_HOLD_M) & (self._vel_ff[:, 2] < 0.0)
                      & (kind == _KIND_POSITION))
        reset_pos = (kind != _KIND_POSITION) | landed | taking_off
        if reset_pos.any():  # zeroing nowhere would leave the integral as it is
            self.pos_state = fcl.reset_position_integral(self.pos_state, reset_pos)
        grounded = self.off | self.idle | landed
        if grounded.any():
            self.rate_state = fcl.reset_rate_integral(self.rate_state, grounded)
        if pos_idx:
            sp = fcl.PositionSetpoint(self._pos_sp, self._vel_ff, self._yaw, self._weight)
            q, thrust, self.pos_state = self._position.run(self.pos_state, s.pos_ned_m, s.vel_ned_m_s,
                                                           sp, hover)
            self.q_sp[pos_idx] = q[pos_idx]
            self.thrust_norm[pos_idx] = thrust[pos_idx]

    def commanded_thrust_norm(self) -> np.ndarray:
        """(N,) collective thrust commanded on the last tick, normalized (0 with the motors
        off or at idle)."""
        return np.where(self.off | self.idle, 0.0, self.thrust_norm)

    def setpoint_arrays(self) -> tuple[np.ndarray, ...]:
        """What the attitude loop and the position loop were given on the last tick (world
        NED), per vehicle: (att_on (N,), q (N, 4), rates (N, 3), thrust (N,), pos_on (N,),
        position (N, 3) NaN on an axis flown by velocity, velocity feed-forward (N, 3), yaw
        (N,)). ``att_on`` is False where the motors are off, ``pos_on`` where no position
        setpoint is flown. Rates: the target's in rate mode, else the feed-forward."""
        thrust = self.commanded_thrust_norm()
        rates = np.where(self.rates_mode[:, None], self.rates_sp, self.rates_ff)
        pos_on = self.kind == _KIND_POSITION
        p_sp = np.where(self._weight > 0.0, self._pos_sp, np.nan)
        return (self.kind != _KIND_OFF, self.q_sp.copy(), rates, thrust, pos_on, p_sp,
                self._vel_ff.copy(), self._yaw.copy())

    def inner_command(self) -> inner_loop.InnerLoopCommand:
        """This tick's setpoints for the compiled inner loop (attitude -> rate -> mixer)."""
        override = self.off | self.idle
        override_cmd = np.where(self.idle, IDLE_MOTOR_CMD, 0.0)
        return inner_loop.InnerLoopCommand(
            self.q_sp, fcl.collective_thrust_n(self.thrust_norm, self.max_thrust_n), self.rates_ff,
            self.rates_sp, self.rates_mode, override, override_cmd)

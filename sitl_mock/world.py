"""The world of N vehicles: one vectorized physics state, flight control, sensors, truth.

Pure (no sockets, no wall clock): ``World.tick(commands)`` advances every vehicle by one
20 ms control tick (``TickPlan.substeps`` physics steps), ``World.samples()`` gives what
each vehicle publishes (its estimator output with the sensor noise of COMMON.md),
``World.truth_rows()`` the truth log rows (DESIGN §7).

The autopilots' setpoints (``ControlCommand`` per vehicle) are turned into rotor
commands by the vectorized flight controller; the world owns wind, disturbances and
truth collision detection between vehicles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pymap3d

from sitl_mock import physics
from sitl_mock.autopilot import ControlCommand, ControlKind
from sitl_mock.clock import TICK_US, TickPlan
from sitl_mock.params import PhysicsConfig
from sitl_mock.telemetry import TelemetrySample

DEFAULT_ORIGIN_LLA = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich, lat deg, lon deg, alt m AMSL), used without a mission."""

GRID_SPACING_M = 2.0
"""Default start grid spacing on the ground [m] (> 0.5 m contact distance, PX4 multi-vehicle
SITL spreads instances a few metres apart)."""

CONTACT_DISTANCE_M = 0.5
"""Truth collision distance between vehicle centres [m] (issue 3: 450 mm frame + props)."""


class WorldError(ValueError):
    """Invalid world configuration."""


@dataclass(frozen=True)
class NoiseConfig:
    """Published-sensor noise (COMMON.md "Sensors published"); ``enabled`` False = truth."""

    enabled: bool = True
    pos_sigma_m: float = 1.0
    """LOCAL_POSITION_NED position white noise per axis [m] (paper's figure)."""
    vel_sigma_m_s: float = 0.1
    """LOCAL_POSITION_NED velocity white noise per axis [m/s] (COMMON.md)."""
    att_sigma_deg: float = 0.5
    """ATTITUDE_QUATERNION attitude noise, a random rotation vector per axis [deg] (paper)."""
    gyro_noise_density: float = 1.8665e-4
    """Gyro noise density [rad/s/sqrt(Hz)] (PX4 SITL iris, PX4_NOTES)."""
    gyro_bias_walk: float = 3.8785e-5
    """Gyro bias random walk [rad/s^2/sqrt(Hz)] (PX4 SITL iris, PX4_NOTES)."""
    accel_noise_density: float = 1.86e-3
    """Accelerometer noise density [m/s^2/sqrt(Hz)] (PX4 SITL iris, PX4_NOTES)."""
    accel_bias_walk: float = 0.006
    """Accelerometer bias random walk [m/s^3/sqrt(Hz)] (PX4 SITL iris, PX4_NOTES)."""
    imu_rate_hz: float = 250.0
    """IMU sample rate the densities are integrated over [Hz] (PX4 SITL IMU 250 Hz)."""


@dataclass(frozen=True)
class WorldConfig:
    """Vehicles, start poses, rates and seeds of one world."""

    n_vehicles: int
    start_ned: tuple[tuple[float, float, float], ...] = ()
    start_yaw_deg: tuple[float, ...] = ()
    physics_hz: int = 500
    seed: int = 0
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    origin_lla: tuple[float, float, float] = DEFAULT_ORIGIN_LLA
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    contact_distance_m: float = CONTACT_DISTANCE_M

    def __post_init__(self) -> None:
        if self.n_vehicles < 1:
            raise WorldError("need at least one vehicle")
        if self.start_ned and len(self.start_ned) != self.n_vehicles:
            raise WorldError(f"{len(self.start_ned)} start poses for {self.n_vehicles} vehicles")
        TickPlan(self.physics_hz)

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


def grid_start(i: int, n: int) -> tuple[float, float, float]:
    """Default start of vehicle ``i`` of ``n`` (the grid of :meth:`WorldConfig.start_positions`)."""
    cols = math.ceil(math.sqrt(n))
    return (GRID_SPACING_M * (i // cols), GRID_SPACING_M * (i % cols), 0.0)


class World:
    """N vehicles stepped together; deterministic for a seed."""

    def __init__(self, cfg: WorldConfig, hover_thrust: Sequence[float]) -> None:
        self.cfg = cfg
        self.plan = TickPlan(cfg.physics_hz)
        self.n = cfg.n_vehicles
        pos, yaw = cfg.start_positions()
        self.ground_z = np.where(pos[:, 2] > 0.0, 0.0, 0.0)
        self.states = physics.BodyStates.at_rest(pos, yaw)
        self.specific_force_frd = np.tile([0.0, 0.0, -cfg.physics.gravity_m_s2], (self.n, 1))
        self.t_us = 0
        self.rng = np.random.default_rng(cfg.seed)
        self._noise_rng = np.random.default_rng([cfg.seed, 1])
        self.control = _FlightControl(cfg.physics, self.n)
        self.hover_thrust = np.asarray(hover_thrust, dtype=float)
        self.fdist_ned_n = np.zeros((self.n, 3))
        self.tdist_frd_nm = np.zeros((self.n, 3))
        self.wind_ned_m_s = np.zeros((self.n, 3))
        self._gyro_bias = np.zeros((self.n, 3))
        self._accel_bias = np.zeros((self.n, 3))
        self.contacts: list[tuple[float, int, int, float]] = []
        self._in_contact: set[tuple[int, int]] = set()

    # ------------------------------------------------------------------ stepping
    def tick(self, commands: Sequence[ControlCommand]) -> None:
        """Advance all vehicles by one control tick holding ``commands``."""
        self.control.set_commands(commands, self.states, self.hover_thrust)
        dt = self.plan.dt_s
        cfg = self.cfg.physics
        for _ in range(self.plan.substeps):
            motor_cmd = self.control.motor_commands(self.states)
            self.states, self.specific_force_frd = physics.step(
                self.states, motor_cmd, self.wind_ned_m_s, self.fdist_ned_n, self.tdist_frd_nm,
                cfg, dt)
        self.t_us += TICK_US
        self._bias_walk()
        self._detect_contacts()

    def _bias_walk(self) -> None:
        nz = self.cfg.noise
        if not nz.enabled:
            return
        sq = math.sqrt(TICK_US / 1e6)
        self._gyro_bias += self._noise_rng.standard_normal((self.n, 3)) * (nz.gyro_bias_walk * sq)
        self._accel_bias += self._noise_rng.standard_normal((self.n, 3)) * (nz.accel_bias_walk * sq)

    def _detect_contacts(self) -> None:
        if self.n < 2:
            return
        p = self.states.pos_ned_m
        d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
        close = np.argwhere(np.triu(d < self.cfg.contact_distance_m, 1))
        now = {(int(i), int(j)) for i, j in close}
        for pair in now - self._in_contact:
            self.contacts.append((self.t_us / 1e6, pair[0] + 1, pair[1] + 1, float(d[pair])))
        self._in_contact = now

    # ------------------------------------------------------------------ outputs
    def samples(self) -> list[TelemetrySample]:
        """What every vehicle publishes at this tick (noisy unless noise is off)."""
        s = self.states
        n = self.n
        pos, vel, q, omega = s.pos_ned_m, s.vel_ned_m_s, s.quat_wxyz, s.omega_frd_rad_s
        acc = self.specific_force_frd
        gyro = omega
        nz = self.cfg.noise
        if nz.enabled:
            r = self._noise_rng
            pos = pos + r.standard_normal((n, 3)) * nz.pos_sigma_m
            vel = vel + r.standard_normal((n, 3)) * nz.vel_sigma_m_s
            dq = physics.quat_exp(r.standard_normal((n, 3)) * math.radians(nz.att_sigma_deg))
            q = physics.quat_mul(q, dq)
            sq_rate = math.sqrt(nz.imu_rate_hz)
            gyro = omega + self._gyro_bias + r.standard_normal((n, 3)) * (nz.gyro_noise_density * sq_rate)
            acc = acc + self._accel_bias + r.standard_normal((n, 3)) * (nz.accel_noise_density * sq_rate)
        lat0, lon0, h0 = self.cfg.origin_lla
        lat, lon, alt = pymap3d.ned2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], lat0, lon0, h0)
        lat, lon, alt = np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)
        out = []
        pl, vl, ql, gl, al = pos.tolist(), vel.tolist(), q.tolist(), gyro.tolist(), acc.tolist()
        for i in range(n):
            out.append(TelemetrySample(
                self.t_us, tuple(pl[i]), tuple(vl[i]), tuple(ql[i]), tuple(gl[i]), tuple(al[i]),
                tuple(gl[i]), float(lat[i]), float(lon[i]), float(alt[i]), 0.0))
        return out

    def truth_rows(self, armed: Sequence[bool], landed: Sequence[bool]) -> list[list[float]]:
        """Truth log rows (DESIGN §7 column order) for this tick, one per vehicle."""
        s = self.states
        fd = self.fdist_ned_n
        td = self.tdist_frd_nm
        t_s = self.t_us / 1e6
        block = np.hstack([s.pos_ned_m, s.quat_wxyz, s.vel_ned_m_s, s.omega_frd_rad_s]).tolist()
        fdl, tdl = fd.tolist(), td.tolist()
        return [[t_s, i + 1, *block[i], int(armed[i]), int(landed[i]), *fdl[i], *tdl[i]]
                for i in range(self.n)]


# ---------------------------------------------------------------------- flight control
class _FlightControl:
    """Vectorized position -> attitude -> rate control and mixer (interim, see module doc)."""

    def __init__(self, cfg: PhysicsConfig, n: int) -> None:
        af = cfg.airframe
        self.n = n
        self.g = cfg.gravity_m_s2
        self.mass = af.mass_kg
        self.J = np.asarray(af.inertia_diag_kg_m2, dtype=float)
        self.alloc_inv = np.linalg.inv(af.allocation_matrix)
        self.rotor_max = af.rotor_max_thrust_n
        self.kind = np.zeros(n, dtype=int)
        self.q_sp = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.rates_sp = np.zeros((n, 3))
        self.rates_ff = np.zeros((n, 3))
        self.thrust_norm = np.zeros(n)
        # gains (PX4 defaults: MC_ROLL_P 6.5, MPC_XY_P 0.95, MPC_Z_P 1; rate P ~ 0.15*J-scaled)
        self.k_att = np.array([6.5, 6.5, 2.8])
        self.k_rate = np.array([20.0, 20.0, 10.0])
        self.k_pos = np.array([0.95, 0.95, 1.0])
        self.k_vel = np.array([1.8, 1.8, 4.0])
        self.tilt_max = math.radians(45.0)

    def set_commands(self, commands: Sequence[ControlCommand], s: physics.BodyStates,
                     hover: np.ndarray) -> None:
        """Latch this tick's setpoints; position setpoints become attitude + thrust here."""
        for i, c in enumerate(commands):
            self.kind[i] = int(c.kind)
            if c.kind is ControlKind.ATTITUDE:
                self.q_sp[i] = c.q_wxyz
                self.rates_ff[i] = c.rates_frd
                self.thrust_norm[i] = c.thrust_norm
            elif c.kind is ControlKind.RATES:
                self.rates_sp[i] = c.rates_frd
                self.thrust_norm[i] = c.thrust_norm
            elif c.kind is ControlKind.POSITION:
                q, t = self._position(i, c, s, float(hover[i]))
                self.q_sp[i] = q
                self.rates_ff[i] = 0.0
                self.thrust_norm[i] = t

    def _position(self, i: int, c: ControlCommand, s: physics.BodyStates, hover: float) -> tuple[np.ndarray, float]:
        err_p = np.asarray(c.pos_ned) - s.pos_ned_m[i]
        err_v = np.asarray(c.vel_ned) + self.k_pos * err_p - s.vel_ned_m_s[i]
        acc = self.k_vel * err_v
        acc[2] -= self.g
        horiz = math.hypot(acc[0], acc[1])
        max_h = -acc[2] * math.tan(self.tilt_max)
        if horiz > max_h > 0:
            acc[:2] *= max_h / horiz
        z_b = -acc / np.linalg.norm(acc)
        yaw = c.yaw_rad
        x_c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        y_b = np.cross(z_b, x_c)
        y_b /= np.linalg.norm(y_b)
        x_b = np.cross(y_b, z_b)
        R = np.column_stack([x_b, y_b, z_b])
        from scipy.spatial.transform import Rotation
        q = physics.rotation_to_quat_wxyz(Rotation.from_matrix(R))[0]
        thrust = float(-acc @ z_b) / self.g * hover
        return q, min(1.0, max(0.05, thrust))

    def motor_commands(self, s: physics.BodyStates) -> np.ndarray:
        """(N, 4) normalized rotor commands for the current state."""
        q = s.quat_wxyz
        qe = physics.quat_mul(physics.quat_conj(q), self.q_sp)
        sign = np.where(qe[:, :1] < 0.0, -1.0, 1.0)
        rate_att = 2.0 * sign * qe[:, 1:] * self.k_att + self.rates_ff
        rates = np.where((self.kind == ControlKind.RATES)[:, None], self.rates_sp, rate_att)
        w = s.omega_frd_rad_s
        tau = self.J * (self.k_rate * (rates - w)) + np.cross(w, self.J * w)
        total = self.thrust_norm * 4.0 * self.rotor_max
        wrench = np.column_stack([total, tau])
        rotor = wrench @ self.alloc_inv.T
        cmd = np.clip(rotor / self.rotor_max, 0.0, 1.0)
        off = self.kind == ControlKind.OFF
        idle = self.kind == ControlKind.IDLE
        cmd[off] = 0.0
        cmd[idle] = 0.05
        return cmd

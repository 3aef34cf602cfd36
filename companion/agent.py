"""One UAV's flight logic as a pure object: observations + vehicle time -> setpoint + status.

``Agent.step(obs, t_s)`` is called once per vehicle control tick (ATTITUDE_QUATERNION,
50 Hz on PX4's onboard link) with everything decoded since the previous tick. It does no
I/O and reads no clock: the link side (companion.app) decodes MAVLink into
``Observations``, calls ``step`` and encodes what comes back. Its parts, each behind a
small contract:

- estimator (companion.core.ekf.NavEkf): ``predict_imu``/``update_attitude``/
  ``update_position`` on vehicle timestamps, ``estimate() -> NavEstimate``;
- reference (companion.reference_source): the take-off ``Leg`` to the start pose, the
  ``ScheduleReference`` downloaded from the vehicle, the final descent ``Leg``;
- controller: companion.core.control.control_law (the paper's law, the fully actuated
  form) and companion.core.quad_mapping.law_to_quad (what a quadrotor can fly of it);
- learner (companion.learner.Learner): residuals in, mean and sigma out, refits aside;
- neighbours (companion.neighbours.NeighbourTable): the swarm bus's reports, predicted.

Frames. The EKF runs in the vehicle's own local NED (LOCAL_POSITION_NED, about its
estimator origin). The law, the neighbours and the bus use the mission frame (the mission
origin's NED). The offset comes from HOME_POSITION, which carries home both as geodetic
and in the vehicle's local frame: offset = NED(home geodetic about the mission origin) -
home local (pymap3d). Until HOME_POSITION arrives the agent does not fly.

Mission time. SYSTEM_TIME gives UTC beside the vehicle's boot time; mission time is
UTC - t0. t0 is the operator's (``MissionFlightConfig.start_utc_s``) or agreed over the
bus: a companion that holds its start pose proposes ceil(UTC now + start_lead_s) once and
keeps repeating that same number; when it has the proposal of every vehicle of the
mission, t0 is the largest. Each proposal is fixed once made, so every companion computes
the same t0 and departs hop 0 on the same control tick.

Sequence (phases): PREFLIGHT (streaming idle setpoints, the FlightSequence gets OFFBOARD
and arms) -> TAKEOFF (the law flies a min-jerk leg from the ground to the start pose,
avoidance on) -> READY (holding the start pose, start agreement) -> MISSION (the
schedule) -> DESCENT (after the last hold: down to land_height_m above the ground under
the final target, avoidance on) -> LANDING (AUTO.LAND requested from the vehicle) -> DONE.
A vehicle left disarmed on the ground by its land detector between hops (PX4 disarms
after COM_DISARM_LAND) is re-armed in OFFBOARD, retried every second on vehicle time.

Faults. A vehicle that leaves OFFBOARD (its offboard-loss failsafe, a GCS switching it)
puts the agent in YIELDED: no command goes out, the estimate keeps going out on the swarm
bus (the others avoid a vehicle they still see), and the setpoints stream on as a hold
where the vehicle is, so that an operator who switches it back to OFFBOARD hands over a
vehicle that holds still. Back in OFFBOARD (and armed) the agent resumes the phase it
left (a take-off or descent leg starts again from where the vehicle is). It ends when
the vehicle is disarmed or on a stop request, never asking for OFFBOARD by itself. No
LOCAL_POSITION_NED for ``position_timeout_s``: the EKF dead-reckons on the IMU and the
reference is frozen where the estimate was (a hold), until fixes return; no learning on
a dead-reckoned or yielded tick.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
import pymap3d

from companion.config import FlightConfig
from companion.core import control as ctl
from companion.core.ekf import EkfConfig, NavEkf
from companion.core.quad_mapping import (
    attitude_from_force,
    law_to_quad,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    thrust_to_normalized,
)
from companion.core.se3 import so3_exp
from companion.learner import Learner, Prediction
from companion.link.offboard import FlightSequence, Phase, SendCommand, SequenceConfig, VehicleStatus, arm_command
from companion.neighbours import NeighbourReport, NeighbourTable
from companion.reference_source import Leg, RefPoint, ScheduleReference
from companion.units import G0_M_S2

E3 = np.array([0.0, 0.0, 1.0])


class MissionPhase(enum.Enum):
    PREFLIGHT = "preflight"
    TAKEOFF = "take-off"
    READY = "ready"
    MISSION = "mission"
    DESCENT = "descent"
    LANDING = "landing"
    DONE = "done"
    YIELDED = "yielded"
    FAILED = "failed"


@dataclass
class Observations:
    """What the link decoded since the previous tick (vehicle timestamps in s)."""

    imu: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)  # t, gyro FRD, accel FRD
    attitude: list[tuple[float, np.ndarray]] = field(default_factory=list)  # t, q wxyz body -> NED
    position: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)  # t, pos, vel local NED
    home: tuple[np.ndarray, tuple[float, float, float]] | None = None  # local NED, (lat, lon, alt AMSL)
    system_time: tuple[float, float] | None = None  # (boot s, UTC s)
    status: VehicleStatus | None = None
    acks: list[tuple[int, int]] = field(default_factory=list)
    neighbours: list[NeighbourReport] = field(default_factory=list)
    proposals: dict[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class AttitudeTarget:
    """SET_ATTITUDE_TARGET content."""

    quat_wxyz: np.ndarray
    thrust_norm: float
    body_rates_frd_rad_s: np.ndarray | None  # None: type_mask ignores rates


@dataclass(frozen=True)
class BusOut:
    """What to publish on the swarm bus this tick."""

    odometry: bool
    proposal_utc_s: int | None


@dataclass(frozen=True)
class Status:
    """One line of the agent's state: the live screen and the internals CSV."""

    t_s: float
    t_mission_s: float | None
    phase: str
    vehicle_mode: str
    armed: bool
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    yaw_deg: float
    pos_std_m: float
    ref_ned_m: np.ndarray
    goal_ned_m: np.ndarray
    hop: int
    next_depart_s: float | None
    psi: float
    G: float
    camera_cost: float  # the camera term c_i of psi's numerator (companion.core.camera)
    gamma: float
    n_neighbours: int
    nearest_sysid: int
    nearest_m: float
    stale_neighbours: int
    thrust_norm: float
    quat_sp: np.ndarray  # sent to the vehicle (GP attitude compensation included)
    quat_law: np.ndarray  # the law's attitude setpoint before the GP's pre-rotation
    yaw_sp_deg: float
    tilt_limited: bool
    gp_on: bool
    gp_mean: np.ndarray
    gp_std: np.ndarray
    gp_points: int
    gp_bound_cg: float
    start_utc_s: float | None
    note: str
    rejected_input: int = 0  # vehicle messages refused before the agent (link + companion.link.plausibility)
    rejected_measurements: int = 0  # EKF inputs rejected or gated (companion.core.ekf.EkfCounters.rejected_total)


@dataclass(frozen=True)
class StepResult:
    target: AttitudeTarget
    commands: list[SendCommand]
    bus: BusOut
    status: Status
    done: bool
    exit_failed: bool


class Agent:
    """The pure per-UAV agent (module docstring)."""

    def __init__(self, sysid: int, schedule, mission_sysids: tuple[int, ...], mission_origin_lla: tuple[float, float, float] | None,  # type: ignore[no-untyped-def]
                 hover_throttle: float, config: FlightConfig, ekf_config: EkfConfig | None = None,
                 sequence: SequenceConfig | None = None) -> None:
        self.sysid = sysid
        self.cfg = config
        self.hover = hover_throttle
        self.origin_lla = mission_origin_lla
        self.peers = tuple(s for s in mission_sysids if s != sysid)
        self.schedule = ScheduleReference(schedule)
        self.ekf = NavEkf(ekf_config or EkfConfig())
        self.learner = Learner(config.learner)
        self.table = NeighbourTable(sysid)
        self.seq = FlightSequence(sequence or SequenceConfig())
        self.status = VehicleStatus(mode=None, armed=False)
        self.phase = MissionPhase.PREFLIGHT
        self.offset_ned_m: np.ndarray | None = None
        self.home_local_ned_m: np.ndarray | None = None
        self.utc_offset_s: float | None = None
        self.start_utc_s = config.mission.start_utc_s
        self.own_proposal: int | None = None
        self.proposals: dict[int, int] = {}
        self.leg: Leg | None = None
        self._last_bus: float | None = None
        self._last_proposal_sent: float | None = None
        self._ready_since: float | None = None
        self._rearm_sent: float | None = None
        self._prev_R_sp: np.ndarray | None = None
        self._prev_thrust_acc_m_s2: float | None = None
        self.note = ""
        self._last_fix_s: float | None = None
        self._hold_ref: RefPoint | None = None  # the reference while yielded or dead-reckoning
        self._dead_reckoning = False
        self._before_yield: MissionPhase | None = None

    # ------------------------------------------------------------------ inputs
    def _ingest(self, obs: Observations) -> None:
        if obs.status is not None:
            self.status = obs.status
        for cmd, result in obs.acks:
            self.seq.on_command_ack(cmd, result)
        if obs.system_time is not None:
            boot_s, utc_s = obs.system_time
            self.utc_offset_s = utc_s - boot_s
        if obs.home is not None:
            local, lla = obs.home
            if self.origin_lla is None or lla is None:  # no mission origin: fly in the vehicle's own frame
                self.offset_ned_m = np.zeros(3)
            else:
                n, e, d = pymap3d.geodetic2ned(*lla, *self.origin_lla)
                self.offset_ned_m = np.array([n, e, d]) - np.asarray(local, float)
            self.home_local_ned_m = np.asarray(local, float)
        for rep in obs.neighbours:
            self.table.update(rep)
        for sid, p in obs.proposals.items():
            if sid in self.peers:
                self.proposals[sid] = p
        events: list[tuple[float, int, tuple]] = []
        events += [(t, 0, ("imu", g, a)) for t, g, a in obs.imu]
        events += [(t, 1, ("att", q)) for t, q in obs.attitude]
        events += [(t, 2, ("pos", p, v)) for t, p, v in obs.position]
        events.sort(key=lambda e: (e[0], e[1]))
        if obs.position:
            self._last_fix_s = max(t for t, _, _ in obs.position)
        for t, _, ev in events:
            if ev[0] == "imu":
                self.ekf.predict_imu(t, ev[1], ev[2])
            elif ev[0] == "att":
                self.ekf.update_attitude(t, ev[1])
            else:
                self.ekf.update_position(t, ev[1], ev[2])

    def utc(self, t_s: float) -> float | None:
        return None if self.utc_offset_s is None else t_s + self.utc_offset_s

    def mission_time(self, t_s: float) -> float | None:
        u = self.utc(t_s)
        return None if u is None or self.start_utc_s is None else u - self.start_utc_s

    def request_stop(self) -> None:
        """Ctrl-C: hand the vehicle to AUTO.LAND now (as the walking skeleton did)."""
        self.seq.request_stop()

    # ------------------------------------------------------------------ the tick
    def step(self, obs: Observations, t_s: float) -> StepResult:
        self._ingest(obs)
        commands = list(self.seq.step(t_s, self.status))
        ready_to_fly = self.ekf.initialized and self.offset_ned_m is not None
        est = self.ekf.estimate() if self.ekf.initialized else None
        self._advance_phase(t_s, est)
        if self.seq.phase is Phase.FAILED:
            self.phase = MissionPhase.FAILED
        elif self.seq.phase is Phase.YIELDED:
            if self.phase is not MissionPhase.YIELDED:
                self._before_yield, self.phase = self.phase, MissionPhase.YIELDED
                self.note = ""  # the sequence's reason says why
        elif self.seq.phase is Phase.DONE:
            self.phase = MissionPhase.DONE
        elif self.phase is MissionPhase.YIELDED and est is not None and self.offset_ned_m is not None:
            self._resume(t_s, est)
        flying = self.seq.commanding and ready_to_fly and est is not None and self.phase in (
            MissionPhase.TAKEOFF, MissionPhase.READY, MissionPhase.MISSION, MissionPhase.DESCENT, MissionPhase.LANDING)
        holding = (self.phase is MissionPhase.YIELDED and ready_to_fly and est is not None and self.status.armed)
        if flying and self.seq.phase is Phase.FLYING and not self.status.armed and self._rearm_due(t_s):
            commands.append(arm_command(True))
        law = None
        if flying or holding:
            assert est is not None
            learn = flying and not self._hold_for_dead_reckoning(t_s, est)
            if holding:
                self._hold_ref = self._hold_at(t_s, est)
            target, law = self._fly(t_s, est, learn)
        else:
            yaw = 0.0 if est is None else math.atan2(est.R_ned_frd[1, 0], est.R_ned_frd[0, 0])
            q, _ = attitude_from_force(np.array([0.0, 0.0, -1.0]), yaw)
            target = AttitudeTarget(q, 0.0, None)
            self._prev_R_sp = None
            self._prev_thrust_acc_m_s2 = None
        bus = self._bus(t_s, est)
        status = self._status(t_s, est, target, law)
        done = self.phase in (MissionPhase.DONE, MissionPhase.FAILED)
        return StepResult(target, commands, bus, status, done, self.phase is MissionPhase.FAILED)

    def _hold_at(self, t_s: float, est) -> RefPoint:  # type: ignore[no-untyped-def]
        """A hold where the estimate is now, heading as the reference had it."""
        ref = self._reference(t_s) if self._hold_ref is None else self._hold_ref
        z = np.zeros(3)
        return RefPoint(self._pos_mission(est), z, z.copy(), ref.yaw_rad, ref.hop, ref.next_depart_s, ref.goal_ned_m)

    def _hold_for_dead_reckoning(self, t_s: float, est) -> bool:  # type: ignore[no-untyped-def]
        """True while no position fix came for position_timeout_s (the reference frozen in a hold)."""
        lost = self._last_fix_s is not None and t_s - self._last_fix_s > self.cfg.mission.position_timeout_s
        if lost and not self._dead_reckoning:
            self._dead_reckoning = True
            self._hold_ref = self._hold_at(t_s, est)
            self.note = f"no position fix for {t_s - self._last_fix_s:.1f} s: dead reckoning, holding"
        elif not lost and self._dead_reckoning:
            self._dead_reckoning = False
            self._hold_ref = None
            self.note = "position fixes back: resuming"
        return self._dead_reckoning

    def _resume(self, t_s: float, est) -> None:  # type: ignore[no-untyped-def]
        """Back in OFFBOARD after a yield: the phase left, its leg restarted from here."""
        mc = self.cfg.mission
        prev = self._before_yield or MissionPhase.PREFLIGHT
        pos = self._pos_mission(est)
        self._hold_ref = None
        self._dead_reckoning = False
        if prev in (MissionPhase.PREFLIGHT, MissionPhase.TAKEOFF):
            self.phase = MissionPhase.TAKEOFF
            self.leg = Leg.between(pos, self.schedule.start, t_s, mc.takeoff_speed_m_s, mc.min_leg_s,
                                   self.schedule.start_yaw_rad)
        elif prev in (MissionPhase.DESCENT, MissionPhase.LANDING):
            p_end, yaw_end = self.schedule.final_pose
            ground = np.array([p_end[0], p_end[1], -mc.land_height_m])
            self.phase = MissionPhase.DESCENT
            self.leg = Leg.between(pos, ground, t_s, mc.takeoff_speed_m_s, mc.min_leg_s, yaw_end)
        else:
            self.phase = prev
        self.note = f"re-engaged in {self.phase.value}"

    def _rearm_due(self, t_s: float) -> bool:
        if self._rearm_sent is not None and t_s - self._rearm_sent < 1.0:
            return False
        self._rearm_sent = t_s
        self.note = "re-arming after the land detector disarmed"
        return True

    def _pos_mission(self, est) -> np.ndarray:  # type: ignore[no-untyped-def]
        assert self.offset_ned_m is not None
        return est.pos_ned_m + self.offset_ned_m

    def _advance_phase(self, t_s: float, est) -> None:  # type: ignore[no-untyped-def]
        mc = self.cfg.mission
        if est is None or self.offset_ned_m is None:
            return
        pos = self._pos_mission(est)
        if self.phase is MissionPhase.PREFLIGHT and self.seq.phase is Phase.FLYING:
            self.phase = MissionPhase.TAKEOFF
            self.leg = Leg.between(pos, self.schedule.start, t_s, mc.takeoff_speed_m_s, mc.min_leg_s,
                                   self.schedule.start_yaw_rad)
        if self.phase is MissionPhase.TAKEOFF and self.leg is not None and self.leg.done(t_s):
            if np.linalg.norm(pos - self.schedule.start) <= mc.ready_radius_m:
                self.phase = MissionPhase.READY
                self._ready_since = t_s
        if self.phase is MissionPhase.READY:
            utc = self.utc(t_s)
            if self.start_utc_s is None and utc is not None and self.own_proposal is None:
                self.own_proposal = int(math.ceil(utc + mc.start_lead_s))
            if self.start_utc_s is None and self.own_proposal is not None and all(p in self.proposals for p in self.peers):
                self.start_utc_s = float(max([self.own_proposal, *self.proposals.values()]))
            if self.start_utc_s is not None and utc is not None:
                self.phase = MissionPhase.MISSION
        if self.phase is MissionPhase.MISSION:
            tm = self.mission_time(t_s)
            if tm is not None and tm >= self.schedule.end_s:
                p_end, yaw_end = self.schedule.final_pose
                ground = np.array([p_end[0], p_end[1], -mc.land_height_m])
                if -p_end[2] <= mc.land_height_m:
                    self.phase = MissionPhase.LANDING
                    self.seq.request_stop()
                else:
                    self.phase = MissionPhase.DESCENT
                    self.leg = Leg.between(p_end, ground, t_s, mc.takeoff_speed_m_s, mc.min_leg_s, yaw_end)
        if self.phase is MissionPhase.DESCENT and self.leg is not None and self.leg.done(t_s):
            self.phase = MissionPhase.LANDING
            self.seq.request_stop()

    def _reference(self, t_s: float) -> RefPoint:
        if self._hold_ref is not None:
            return self._hold_ref
        if self.phase in (MissionPhase.TAKEOFF, MissionPhase.DESCENT, MissionPhase.LANDING) and self.leg is not None:
            return self.leg.at(t_s)
        tm = self.mission_time(t_s)
        if self.phase is MissionPhase.MISSION and tm is not None:
            return self.schedule.at(tm)
        z = np.zeros(3)
        return RefPoint(self.schedule.start.copy(), z, z.copy(), self.schedule.start_yaw_rad, -1,
                        None if not self.schedule.hops else self.schedule.hops[0].depart_s, self.schedule.start.copy())

    def _fly(self, t_s: float, est, learn: bool = True):  # type: ignore[no-untyped-def]
        cfg = self.cfg
        ref = self._reference(t_s)
        R = est.R_ned_frd
        pos = self._pos_mission(est)
        vel = est.vel_ned_m_s
        omega = est.omega_frd_rad_s
        v_body = R.T @ vel
        view = self.table.view(self.utc(t_s) or 0.0)
        n = len(view.sysids)
        nbr_pos = view.pos_ned_m.reshape(1, n, 3)
        nbr_vel = view.vel_ned_m_s.reshape(1, n, 3)
        radius = (cfg.nav.radius_m + view.radius_growth_m).reshape(1, n)
        cy, sy = math.cos(ref.yaw_rad), math.sin(ref.yaw_rad)
        R_d = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        x = self.learner.features(R, pos, omega, vel)
        tm = self.mission_time(t_s)
        pred: Prediction | None = self.learner.predict(x) if self.learner.cfg.learn else None
        gp_on = pred is not None and self.learner.compensating(tm)
        mu = pred.mean.copy() if (gp_on and pred is not None) else None
        mu_law = None
        if mu is not None:
            mu_law = mu.copy()
            mu_law[:3] = 0.0  # rotation is compensated through the attitude setpoint (companion.learner)
        out = ctl.control_law(R[None], pos[None], omega[None], v_body[None], R_d[None], ref.pos_ned_m[None],
                              nbr_pos, nbr_vel, cfg.nav, cfg.ctrl, mu_gp=None if mu_law is None else mu_law[None],
                              ref_vel_ned=ref.vel_ned_m_s[None], ref_acc_ned=ref.acc_ned_m_s2[None],
                              nbr_radius_m=radius)
        J = cfg.ctrl.inertia_kg_m2
        yaw_gain = cfg.ctrl.gain_K / (J[2] * cfg.ctrl.damping_rot_1_s)
        sp = law_to_quad(R, out.u[0, 3:], out.nav.dpsi[0, :3], cfg.ctrl.mass_kg, yaw_gain, cfg.quad)
        R_sp = matrix_from_quat_wxyz(sp.quat_wxyz)
        if mu is not None and cfg.learner.compensate_rotation:
            R_sp = R_sp @ so3_exp(-mu[:3] / cfg.learner.attitude_p_1_s**2)
        quat = quat_wxyz_from_matrix(R_sp)
        thrust = thrust_to_normalized(sp.thrust_n, cfg.ctrl.mass_kg, self.hover)
        # learn from the previous tick's applied command (what the vehicle has been flying)
        if learn and self._prev_R_sp is not None and self._prev_thrust_acc_m_s2 is not None and -pos[2] > 1.0:
            f_meas = R.T @ (est.accel_ned_m_s2 - G0_M_S2 * E3)
            E = self._prev_R_sp.T @ R - R.T @ self._prev_R_sp
            att_err = 0.5 * np.array([E[2, 1], E[0, 2], E[1, 0]])
            # the rotors push along body -z whatever the attitude reached: the commanded thrust
            # there is what the vehicle was asked for (a lagging attitude is not a residual)
            self.learner.observe(t_s, x, f_meas, np.array([0.0, 0.0, -self._prev_thrust_acc_m_s2]), att_err)
        t_applied = thrust * cfg.ctrl.mass_kg * G0_M_S2 / self.hover
        self._prev_R_sp = R_sp
        self._prev_thrust_acc_m_s2 = t_applied / cfg.ctrl.mass_kg
        rates = None  # the heading rides on the setpoint's lead (quad_mapping.law_to_quad), no rate feed-forward
        law = dict(ref=ref, out=out, view=view, sp=sp, pred=pred, gp_on=gp_on, quat=quat, thrust=thrust,
                   quat_law=sp.quat_wxyz)
        return AttitudeTarget(quat, thrust, rates), law

    # ------------------------------------------------------------------ outputs
    def _bus(self, t_s: float, est) -> BusOut:  # type: ignore[no-untyped-def]
        odo = False
        if est is not None and self.offset_ned_m is not None and self.utc_offset_s is not None:
            if self._last_bus is None or t_s - self._last_bus >= 1.0 / self.cfg.mission.bus_rate_hz - 1e-6:
                self._last_bus = t_s
                odo = True
        prop = None
        if self.own_proposal is not None and (self._last_proposal_sent is None or t_s - self._last_proposal_sent >= 0.5):
            self._last_proposal_sent = t_s
            prop = self.own_proposal
        return BusOut(odo, prop)

    def own_state(self, t_s: float):  # type: ignore[no-untyped-def]
        """The estimate to publish (companion.link.swarm_bus.OwnState), mission frame, UTC-stamped."""
        from companion.link.swarm_bus import OwnState  # the bus's record; the agent itself opens no socket
        est = self.ekf.estimate()
        return OwnState(t_utc_s=self.utc(t_s) or 0.0, pos_ned_m=self._pos_mission(est), vel_ned_m_s=est.vel_ned_m_s,
                        q_wxyz=est.q_wxyz, pos_var_m2=est.pos_std_m**2, vel_var_m2_s2=est.vel_std_m_s**2)

    def _status(self, t_s: float, est, target: AttitudeTarget, law) -> Status:  # type: ignore[no-untyped-def]
        nan3 = np.full(3, np.nan)
        pos = self._pos_mission(est) if (est is not None and self.offset_ned_m is not None) else nan3
        vel = est.vel_ned_m_s if est is not None else nan3
        yaw = math.degrees(math.atan2(est.R_ned_frd[1, 0], est.R_ned_frd[0, 0])) if est is not None else math.nan
        std = float(np.linalg.norm(est.pos_std_m)) if est is not None else math.nan
        ref = law["ref"] if law else self._reference(t_s)
        psi = G = lgc = gam = math.nan
        nearest_id, nearest_d, n_nb, stale = 0, math.inf, 0, 0
        yaw_sp, tilt = math.nan, False
        gp_mean, gp_std, gp_on, bound = np.full(6, np.nan), np.full(6, np.nan), False, math.nan
        if law:
            nav = law["out"].nav
            psi, G, gam = float(nav.psi[0]), float(nav.G[0]), float(nav.gamma[0])
            lgc = float(nav.camera_cost[0])
            yaw_sp, tilt = math.degrees(law["sp"].yaw_sp_rad), law["sp"].tilt_limited
            if law["pred"] is not None:
                gp_mean, gp_std, bound = law["pred"].mean, law["pred"].std, law["pred"].bound_cg
            gp_on = law["gp_on"]
        if est is not None and self.offset_ned_m is not None:
            view = law["view"] if law else self.table.view(self.utc(t_s) or 0.0)
            n_nb, stale = len(view.sysids), int(np.sum(view.stale))
            if n_nb:
                d = np.linalg.norm(view.pos_ned_m - pos, axis=1)
                k = int(np.argmin(d))
                nearest_id, nearest_d = view.sysids[k], float(d[k])
        mode = self.status.mode.name if self.status.mode is not None else "?"
        return Status(t_s=t_s, t_mission_s=self.mission_time(t_s), phase=self.phase.value, vehicle_mode=mode,
                      armed=self.status.armed, pos_ned_m=pos, vel_ned_m_s=vel, yaw_deg=yaw, pos_std_m=std,
                      ref_ned_m=ref.pos_ned_m, goal_ned_m=ref.goal_ned_m, hop=ref.hop, next_depart_s=ref.next_depart_s,
                      psi=psi, G=G, camera_cost=lgc, gamma=gam, n_neighbours=n_nb, nearest_sysid=nearest_id,
                      nearest_m=nearest_d, stale_neighbours=stale, thrust_norm=target.thrust_norm,
                      quat_sp=target.quat_wxyz, quat_law=law["quat_law"] if law else target.quat_wxyz,
                      yaw_sp_deg=yaw_sp, tilt_limited=tilt, gp_on=gp_on, gp_mean=gp_mean,
                      gp_std=gp_std, gp_points=self.learner.gp.n_points, gp_bound_cg=bound,
                      start_utc_s=self.start_utc_s, note=self.note or self.seq.reason,
                      rejected_measurements=self.ekf.counters.rejected_total)

    def close(self) -> None:
        self.learner.close()

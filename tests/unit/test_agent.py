"""The pure agent on a fake clock, no sockets: take-off, start agreement, a hop, landing.

The plant is written here and shares nothing with the companion's math: a quadrotor whose
attitude loop is perfect (its attitude is the setpoint one tick later, scipy Rotation) and
whose rotors give the commanded thrust, a = -(T/m) R e3 + g e3, integrated at 500 Hz.
It publishes exact sensors (the agent's EKF is tested against noisy truth elsewhere), and a
HEARTBEAT-style status that follows the agent's mode and arm commands the way PX4 does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from companion.agent import Agent, MissionPhase, Observations
from companion.config import FlightConfig
from companion.link.offboard import MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE, VehicleStatus
from companion.link.wire import MODE_LAND, MODE_OFFBOARD, Px4Mode
from companion.neighbours import NeighbourReport
from mission.items import Schedule
from mission.model import Hop, Pose

G = 9.80665
HOVER = 0.45
MASS = 1.3
TICK = 0.02


class FakeVehicle:
    """Point-mass quadrotor with a perfect attitude loop; PX4-like mode and arming."""

    def __init__(self, pos_ned: np.ndarray, yaw_rad: float) -> None:
        self.p = np.array(pos_ned, float)
        self.v = np.zeros(3)
        self.R = Rotation.from_euler("z", yaw_rad)
        self.mode: Px4Mode = Px4Mode.from_custom_mode(50593792)  # AUTO.LOITER, PX4's boot mode
        self.armed = False
        self.t = 0.0
        self.acks: list[tuple[int, int]] = []
        self.T = 0.0
        self.omega = np.zeros(3)

    def command(self, cmd) -> None:  # type: ignore[no-untyped-def]
        if cmd.command == MAV_CMD_DO_SET_MODE:
            self.mode = Px4Mode.from_custom_mode((int(cmd.params[1]) << 16) | (int(cmd.params[2]) << 24))
        elif cmd.command == MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = cmd.params[0] == 1.0
        self.acks.append((cmd.command, 0))

    def step(self, quat_wxyz: np.ndarray, thrust_norm: float) -> None:
        w, x, y, z = quat_wxyz
        R_sp = Rotation.from_quat([x, y, z, w])
        T = thrust_norm / HOVER * MASS * G if self.armed else 0.0
        self.T = T
        if self.mode == MODE_LAND:  # PX4's AUTO.LAND ignores offboard setpoints: descend at 0.7 m/s
            self.v = np.array([0.0, 0.0, 0.7])
            self.p = self.p + self.v * TICK
            if self.p[2] >= 0.0:
                self.p[2], self.v[:], self.armed, self.T = 0.0, 0.0, False, 0.0
            self.t += TICK
            return
        for _ in range(10):
            a = -(T / MASS) * self.R.apply([0.0, 0.0, 1.0]) + np.array([0.0, 0.0, G])
            self.v += a * TICK / 10
            self.p += self.v * TICK / 10
            if self.p[2] > 0.0:  # ground
                self.p[2], self.v[:] = 0.0, 0.0
        self.omega = (self.R.inv() * R_sp).as_rotvec() / TICK  # body rate that turns R into R_sp
        self.R = R_sp
        self.t += TICK

    def observations(self) -> Observations:
        q = self.R.as_quat()
        q_wxyz = np.array([q[3], q[0], q[1], q[2]])
        on_ground = self.p[2] >= 0.0 and self.T < MASS * G
        # specific force: the ground's reaction when resting, the rotors' thrust in the air
        f_frd = self.R.inv().apply([0.0, 0.0, -G]) if on_ground else np.array([0.0, 0.0, -self.T / MASS])
        acks, self.acks = self.acks, []
        return Observations(
            imu=[(self.t, self.omega.copy(), f_frd)],
            attitude=[(self.t, q_wxyz)],
            position=[(self.t, self.p.copy(), self.v.copy())],
            home=(np.zeros(3), None), system_time=(self.t, 1.8e9 + self.t),
            status=VehicleStatus(self.mode, self.armed), acks=acks)


def one_hop_schedule(start: np.ndarray, target: np.ndarray, depart_s: float = 2.0, hop_s: float = 8.0) -> Schedule:
    s, g = Pose(tuple(start), 90.0), Pose(tuple(target), 90.0)
    return Schedule(start=s, hops=(Hop(0, depart_s, depart_s + hop_s, s, g, 2.0, "test"),))


def fly(agent: Agent, veh: FakeVehicle, seconds: float, peers_proposal: dict[int, int] | None = None,
        neighbours: list[NeighbourReport] | None = None) -> list:
    log = []
    for _ in range(int(seconds / TICK)):
        obs = veh.observations()
        if peers_proposal:
            obs.proposals.update(peers_proposal)
        if neighbours:
            obs.neighbours.extend(neighbours)
        res = agent.step(obs, veh.t)
        for c in res.commands:
            veh.command(c)
        veh.step(res.target.quat_wxyz, res.target.thrust_norm)
        log.append((veh.t, veh.p.copy(), res.status, res.bus))
        if res.done:
            break
    return log


def test_takeoff_agreement_hop_and_landing_on_the_fake_vehicle():
    start = np.array([0.0, 0.0, -5.0])
    target = np.array([6.0, 0.0, -5.0])
    veh = FakeVehicle(np.zeros(3), math.radians(90))
    agent = Agent(1, one_hop_schedule(start, target), (1, 2), None, HOVER, FlightConfig())
    log = fly(agent, veh, 60.0, peers_proposal={2: int(1.8e9 + 5)})
    phases = [s.phase for _, _, s, _ in log]
    for p in ("take-off", "mission", "descent", "landing"):  # "ready" lasts one tick when the peer proposed first
        assert p in phases, phases[-1]
    assert agent.phase is MissionPhase.DONE
    # t0 is the larger of the two proposals: ours is ceil(UTC at ready + start_lead_s)
    assert agent.start_utc_s == max(agent.own_proposal, int(1.8e9 + 5))
    # the hop: within 0.3 m of the target by the end of its hold (truth of the fake plant)
    hold_end = [p for t, p, s, _ in log if s.t_mission_s is not None and 11.5 <= s.t_mission_s <= 12.0]
    assert hold_end and np.linalg.norm(hold_end[-1] - target) < 0.3
    assert log[-1][1][2] == pytest.approx(0.0, abs=0.05)  # on the ground at the end
    # the law flew it: psi and G are in the status while flying
    flying = [s for _, _, s, _ in log if s.phase == "mission"]
    assert all(math.isfinite(s.psi) and s.G == pytest.approx(1.0) for s in flying)


def test_two_agents_agree_on_t0_and_depart_on_the_same_tick():
    """Proposals are exchanged as the bus would carry them; both depart hop 0 together."""
    vehs = [FakeVehicle(np.array([0.0, 0.0, 0.0]), 0.0), FakeVehicle(np.array([0.0, 20.0, 0.0]), 0.0)]
    scheds = [one_hop_schedule(np.array([0.0, 0.0, -5.0]), np.array([0.0, 5.0, -5.0])),
              one_hop_schedule(np.array([0.0, 20.0, -8.0]), np.array([0.0, 15.0, -8.0]))]
    agents = [Agent(i + 1, scheds[i], (1, 2), None, HOVER, FlightConfig()) for i in range(2)]
    proposals: dict[int, int] = {}
    depart: dict[int, float] = {}
    for _ in range(int(30 / TICK)):
        for i, (a, v) in enumerate(zip(agents, vehs)):
            obs = v.observations()
            obs.proposals.update({k: p for k, p in proposals.items() if k != i + 1})
            res = a.step(obs, v.t)
            if res.bus.proposal_utc_s is not None:
                proposals[i + 1] = res.bus.proposal_utc_s
            for c in res.commands:
                v.command(c)
            v.step(res.target.quat_wxyz, res.target.thrust_norm)
            if res.status.hop == 0 and i not in depart:
                depart[i] = v.t
    assert agents[0].start_utc_s == agents[1].start_utc_s == max(proposals.values())
    assert abs(depart[0] - depart[1]) <= TICK + 1e-9


def test_silent_neighbour_stays_an_obstacle():
    """A neighbour parked on the path and silent after one report is still avoided."""
    start, target = np.array([0.0, 0.0, -5.0]), np.array([12.0, 0.0, -5.0])
    veh = FakeVehicle(np.zeros(3), 0.0)
    agent = Agent(1, one_hop_schedule(start, target, depart_s=1.0, hop_s=10.0), (1, 2), None, HOVER, FlightConfig())
    obstacle = NeighbourReport(2, 1.8e9 + 0.0, np.array([6.0, 0.0, -5.0]), np.zeros(3), np.full(3, 0.01))
    fly(agent, veh, 0.04, neighbours=[obstacle])  # heard once, at the start, then silent
    log = fly(agent, veh, 40.0, peers_proposal={2: 0})
    d = min(np.linalg.norm(p - obstacle.pos_ned_m) for _, p, s, _ in log if s.phase == "mission")
    assert d >= 1.5  # the safety distance the potential keeps (r_i + r_j)
    assert any(s.stale_neighbours == 1 for _, _, s, _ in log)

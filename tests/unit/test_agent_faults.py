"""The pure agent under faults, on the fake plant and clock of test_agent.py: a GCS taking the
vehicle out of OFFBOARD (yield, no fight, still on the bus, re-engage only when switched
back), a stop or a disarm while yielded, and a position dropout (hold while dead-reckoning).

Reference: PX4's mode ownership (PX4_NOTES: a client that leaves OFFBOARD to its failsafe
or a GCS does not switch back; the operator hands control back by selecting OFFBOARD) and
the fake plant's truth. Tolerances are stated where they are used.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np

from companion.agent import Agent, MissionPhase
from companion.config import FlightConfig
from companion.link.offboard import MAV_CMD_DO_SET_MODE
from companion.link.wire import MODE_LOITER, MODE_OFFBOARD

_spec = importlib.util.spec_from_file_location("agent_plant", Path(__file__).with_name("test_agent.py"))
assert _spec is not None and _spec.loader is not None
plant = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(plant)
TICK, HOVER = plant.TICK, plant.HOVER


class HoldingVehicle(plant.FakeVehicle):
    """The fake plant, plus PX4's AUTO.LOITER: outside OFFBOARD it holds where it is and
    ignores the setpoints (a brake to rest, then still)."""

    def step(self, quat_wxyz, thrust_norm):  # type: ignore[no-untyped-def]
        if self.armed and self.mode == MODE_LOITER:
            self.v *= 0.9
            self.p = self.p + self.v * TICK
            self.t += TICK
            return
        super().step(quat_wxyz, thrust_norm)


def _agent_in_mission():  # type: ignore[no-untyped-def]
    """Mid-hop: a 30 s hop of 10 m, so it is still under way after a fault of a few seconds."""
    start, target = np.array([0.0, 0.0, -5.0]), np.array([10.0, 0.0, -5.0])
    veh = HoldingVehicle(np.zeros(3), 0.0)
    agent = Agent(1, plant.one_hop_schedule(start, target, depart_s=2.0, hop_s=30.0), (1, 2), None, HOVER, FlightConfig())
    log = plant.fly(agent, veh, 12.0, peers_proposal={2: 0})
    assert log[-1][2].phase == "mission", log[-1][2].phase
    return agent, veh, target


def _run(agent: Agent, veh, seconds: float, drop_position: bool = False):  # type: ignore[no-untyped-def]
    out = []
    for _ in range(int(round(seconds / TICK))):
        obs = veh.observations()
        if drop_position:
            obs.position = []
        res = agent.step(obs, veh.t)
        for c in res.commands:
            veh.command(c)
        veh.step(res.target.quat_wxyz, res.target.thrust_norm)
        out.append((veh.t, veh.p.copy(), res))
        if res.done:
            break
    return out


def test_gcs_switch_yields_without_a_fight_and_reengages_only_when_switched_back():
    agent, veh, target = _agent_in_mission()
    veh.mode = MODE_LOITER  # the GCS takes the vehicle
    held = _run(agent, veh, 8.0)
    sent = [c for _, _, r in held for c in r.commands]
    assert sent == [], [c.label for c in sent]  # no DO_SET_MODE, no arm: the companion does not fight
    assert agent.phase is MissionPhase.YIELDED and not any(r.done for _, _, r in held)
    assert "LOITER" in held[-1][2].status.note
    # still on the swarm bus at its rate (25 Hz: 200 in 8 s), so the others keep seeing it
    assert sum(r.bus.odometry for _, _, r in held) >= 190
    # the setpoint stream is a hold where the vehicle is (the reference follows the estimate)
    r_last = held[-1][2]
    assert np.linalg.norm(r_last.status.ref_ned_m - veh.p) < 0.1
    assert abs(r_last.target.thrust_norm - HOVER) < 0.05  # hover thrust, not idle
    veh.mode = MODE_OFFBOARD  # the operator hands it back
    back = _run(agent, veh, 40.0)
    phases = [r.status.phase for _, _, r in back]
    assert "mission" in phases and agent.seq.reengaged == 1
    assert "landing" in phases or agent.phase is MissionPhase.DONE
    # it resumed the hop: at the target (0.3 m, as test_agent's hop) before the descent
    at_target = [p for _, p, r in back if r.status.phase == "mission"]
    assert np.linalg.norm(at_target[-1] - target) < 0.3


def test_stop_or_disarm_while_yielded_ends_without_a_command():
    for how in ("stop", "disarm"):
        agent, veh, _ = _agent_in_mission()
        veh.mode = MODE_LOITER
        _run(agent, veh, 1.0)
        if how == "stop":
            agent.request_stop()
        else:
            veh.armed = False
        out = _run(agent, veh, 2.0)
        assert out[-1][2].done and agent.phase is MissionPhase.DONE, how
        assert not any(c.command == MAV_CMD_DO_SET_MODE for _, _, r in out for c in r.commands), how


def test_position_dropout_holds_on_dead_reckoning_then_resumes():
    agent, veh, target = _agent_in_mission()
    _run(agent, veh, 10.0)  # mid-hop, the schedule's point moving at ~0.5 m/s
    out = _run(agent, veh, 3.0, drop_position=True)
    timeout = agent.cfg.mission.position_timeout_s
    holding = [(t, p, r) for t, p, r in out if "dead reckoning" in r.status.note]
    assert holding, [r.status.note for _, _, r in out][-1]
    # the hold starts once position_timeout_s passed without a fix (one tick of slack)
    t_first = holding[0][0] - out[0][0]
    assert timeout - TICK <= t_first <= timeout + 2 * TICK
    refs = np.array([r.status.ref_ned_m for _, _, r in holding])
    assert np.ptp(refs, axis=0).max() < 1e-9  # frozen
    moving = agent.schedule.at(agent.mission_time(veh.t)).pos_ned_m
    assert np.linalg.norm(refs[0] - moving) > 0.5  # not the schedule's point, which moved on
    # the fake plant's exact IMU keeps the dead reckoning right: truth within 0.5 m of the hold
    # (what braking from the hop's cruise speed at the law's damping overshoots by)
    assert max(np.linalg.norm(p - refs[0]) for _, p, _ in holding[-25:]) < 0.5
    back = _run(agent, veh, 40.0)
    assert "resuming" in back[0][2].status.note
    # the schedule's reference again from the first tick with a fix
    t1, _, r1 = back[0]
    np.testing.assert_allclose(r1.status.ref_ned_m, agent.schedule.at(r1.status.t_mission_s).pos_ned_m, atol=1e-9)
    assert all(math.isfinite(r.status.psi) for _, _, r in back if r.status.phase == "mission")
    # and it gets there: the fake plant's instant attitude turns the catch-up of the 1.6 m the
    # schedule moved on into gyro readings beyond full scale (rejected by the EKF), so it
    # arrives wobbling; 1.0 m is the wobble's amplitude at the end of the hold here (the
    # SITL test judges the real recovery)
    at_target = [p for _, p, r in back if r.status.phase == "mission"]
    assert np.linalg.norm(at_target[-1] - target) < 1.0

"""Navigation methods flown side by side by the harness, through one seam.

``METHODS`` names what ``bench/bench_methods.py`` compares:

- ``ours``: the companion's agent as it flies (the paper's law, companion.core.control);
- ``ours_gp``: the same agent; the run switches GP compensation on from the start
  (``run_mission(gp_mode="on")``, harness.compare);
- ``tracking``: reference tracking with no avoidance, the floor (harness.methods.tracking);
- ``orca``: ORCA-3D feeding a velocity tracker (harness.methods.orca);
- ``cbf``: a CBF-QP safety filter over the tracking law (harness.methods.cbf).

``agent_factory(name)`` gives ``harness.run.run_mission`` its ``agent_factory``: each
baseline's parameters come from the agent's own ``FlightConfig`` (the mission's safety
distance, sensing radius, the airframe's acceleration limit), so every method reads the
same mission file. ``created`` collects the agents built, for their records.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from companion.agent import Agent
from companion.config import FlightConfig
from companion.units import G0_M_S2
from harness.methods.base import Method, MethodAgent, MethodCommand, OursAgent, StepRecord
from harness.methods.cbf import Cbf, CbfParams
from harness.methods.orca import Orca, OrcaParams
from harness.methods.tracking import Tracking, TrackingGains

METHODS = ("ours", "ours_gp", "tracking", "orca", "cbf")


class UnknownMethod(ValueError):
    """A method name not in ``METHODS``."""


def build_method(name: str, cfg: FlightConfig) -> Method:
    """The baseline ``name`` with the mission's distances and the airframe's limits."""
    a_max = cfg.ctrl.max_lin_accel_m_s2 - G0_M_S2  # companion.config: g + the airframe's max_accel_m_s2
    r = cfg.nav.radius_m  # safety_distance_m / 2
    d_c = cfg.nav.sensing_radius_m
    gains = TrackingGains(max_accel_m_s2=a_max)
    if name == "tracking":
        return Tracking(gains)
    if name == "orca":
        return Orca(OrcaParams(radius_m=r, neighbour_dist_m=d_c, max_speed_m_s=cfg.ctrl.max_speed_m_s), gains)
    if name == "cbf":
        return Cbf(CbfParams(radius_m=r, max_accel_m_s2=a_max, sensing_radius_m=d_c), gains)
    raise UnknownMethod(f"method {name!r}: expected one of {METHODS}")


@dataclass
class AgentFactory:
    """Builds each agent of a run for one method; keeps them in ``created``."""

    name: str
    created: list[Agent] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.name not in METHODS:
            raise UnknownMethod(f"method {self.name!r}: expected one of {METHODS}")

    def __call__(self, sysid: int, schedule: Any, mission_sysids: tuple[int, ...], origin_lla: Any,
                 hover_throttle: float, config: FlightConfig, **kwargs: Any) -> Agent:
        if self.name in ("ours", "ours_gp"):
            agent: Agent = OursAgent(sysid, schedule, mission_sysids, origin_lla, hover_throttle, config, **kwargs)
        else:
            agent = MethodAgent(sysid, schedule, mission_sysids, origin_lla, hover_throttle, config,
                                method=build_method(self.name, config), **kwargs)
        self.created.append(agent)
        return agent


def agent_factory(name: str) -> AgentFactory:
    """The ``run_mission(agent_factory=...)`` for method ``name``."""
    return AgentFactory(name)


__all__ = ["METHODS", "AgentFactory", "Cbf", "CbfParams", "Method", "MethodAgent", "MethodCommand", "Orca",
           "OrcaParams", "OursAgent", "StepRecord", "Tracking", "TrackingGains", "UnknownMethod", "agent_factory",
           "build_method"]

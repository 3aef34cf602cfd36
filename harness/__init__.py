"""The fast in-process harness: missions flown by our agents on the mock's world, no MAVLink.

``run_mission(mission, seed, ...) -> HarnessResult`` steps ``sitl_mock.world.World`` (the
mock's physics, rotors, inner loop, wind, disturbances and sensor models) at its 20 ms tick,
with the mock's own commander per vehicle (``harness.vehicle``) and one
``companion.agent.Agent`` per vehicle, and writes a run directory in the SITL layout
(``harness.runlog``) from which ``mission.report`` computes the same report.json as from a
``mission fly --sitl`` run. ``harness.run`` lists what differs from the SITL path.
"""

from harness.run import HarnessError, HarnessResult, MissionTiming, mission_timing, run_mission

__all__ = ["HarnessError", "HarnessResult", "MissionTiming", "mission_timing", "run_mission"]

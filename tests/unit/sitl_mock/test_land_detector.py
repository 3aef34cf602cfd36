"""The mock's multicopter land detector against PX4's rules, on a fake 20 ms tick.

Reference: PX4 src/modules/land_detector/MulticopterLandDetector.cpp (ground contact: low
thrust, no vertical or horizontal motion, commanded descent where the climb rate is
controlled; maybe landed: minimal thrust, no rotation; landed: maybe landed held; each
stage LNDMC_TRIG_TIME / 3) and land_detector_params_mc.yaml (LNDMC_Z_VEL_MAX 0.25 m/s,
LNDMC_XY_VEL_MAX 1.5 m/s, LNDMC_ROT_MAX 20 deg/s). PX4 defaults below: LNDMC_TRIG_TIME
1 s, MPC_THR_MIN 0.12, MPC_MANTHR_MIN 0.08, hover 0.5. A stage is held for a third of a
second, 0.34 s on the 20 ms tick (the first tick at or past 1/3 s), so three stages land
at 1.02 s: the landing times are checked to one tick.
"""

from __future__ import annotations

import numpy as np
import pytest

from companion.link.wire import MODE_OFFBOARD
from sitl_mock.px4.autopilot import Autopilot, VehicleView
from sitl_mock.fcu.setpoint import ControlKind
from sitl_mock.px4.land_detector import LandInput, MulticopterLandDetector
from sitl_mock.io.link import MAV, Codec
from sitl_mock.px4.navigator import Navigator
from sitl_mock.world import DEFAULT_ORIGIN_LLA

TICK_S = 0.02
PARAMS = {"LNDMC_TRIG_TIME": 1.0, "MPC_THR_MIN": 0.12, "MPC_MANTHR_MIN": 0.08, "MPC_THR_HOVER": 0.5,
          "COM_DISARM_LAND": 2.0, "COM_OF_LOSS_T": 1.0}


def get(name: str, default: float) -> float:
    return float(PARAMS.get(name, default))


def still(thrust: float, armed: bool = True, climb: bool = False, descent: bool = False,
          vel=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)) -> LandInput:
    return LandInput(armed, thrust, climb, descent, vel, rates)


def landed_after_s(det: MulticopterLandDetector, inp: LandInput, max_s: float = 5.0) -> float | None:
    """Seconds of ticks with ``inp`` until landed, None if not within max_s."""
    for k in range(int(max_s / TICK_S) + 1):
        if det.update(k * TICK_S, inp):
            return k * TICK_S
    return None


def airborne(det: MulticopterLandDetector) -> None:
    assert not det.update(-TICK_S, still(0.5, climb=True)), "hover thrust must leave landed at once"


def test_disarmed_is_landed_at_once():
    det = MulticopterLandDetector(get)
    airborne(det)
    assert det.update(0.0, still(0.5, armed=False))


def test_low_thrust_attitude_landing_is_detected_in_three_stages():
    """Offboard attitude + thrust 0.05 (below MPC_MANTHR_MIN + 0.01 = 0.09), still: ground
    contact, maybe landed, landed after three thirds of LNDMC_TRIG_TIME."""
    det = MulticopterLandDetector(get)
    airborne(det)
    t = landed_after_s(det, still(0.05))
    assert t is not None and t == pytest.approx(1.0, abs=TICK_S + 1e-9)


@pytest.mark.parametrize("thrust", [0.45, 0.2])
def test_thrust_held_up_is_never_landed(thrust: float):
    """0.45 is far above the ground-contact limit (0.12 + 0.3 x 0.38 = 0.234); 0.2 gives
    ground contact but stays above the maybe-landed limit 0.09 without climb-rate control."""
    det = MulticopterLandDetector(get)
    airborne(det)
    assert landed_after_s(det, still(thrust)) is None


@pytest.mark.parametrize("vel,rates", [((0.0, 0.0, 0.3), (0.0, 0.0, 0.0)),   # sinking > 0.25 m/s
                                       ((1.6, 0.0, 0.0), (0.0, 0.0, 0.0)),   # sliding > 1.5 m/s
                                       ((0.0, 0.0, 0.0), (0.4, 0.0, 0.0))])  # rolling > 20 deg/s
def test_motion_prevents_landed(vel, rates):
    det = MulticopterLandDetector(get)
    airborne(det)
    assert landed_after_s(det, still(0.0, vel=vel, rates=rates)) is None


def test_climb_rate_controlled_needs_a_commanded_descent():
    """In position modes ground contact needs a descent setpoint ("ground contact requires
    commanded descent until landed"): the same low thrust without it is never landed."""
    det = MulticopterLandDetector(get)
    airborne(det)
    assert landed_after_s(det, still(0.0, climb=True, descent=False)) is None
    det = MulticopterLandDetector(get)
    airborne(det)
    assert landed_after_s(det, still(0.0, climb=True, descent=True)) is not None


def _from(msg, sysid: int = 1, compid: int = 191):  # type: ignore[no-untyped-def]
    (decoded,) = Codec(1).parse_datagram(msg.pack(MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)))
    return decoded


@pytest.mark.parametrize("thrust,landed", [(0.05, True), (0.45, False)])
def test_offboard_attitude_on_the_ground_lands_and_disarms_only_on_low_thrust(thrust: float, landed: bool):
    """Through the commander: an offboard attitude stream sitting on the ground (the thrust
    the world flies is the setpoint's) is landed on 0.05, then auto-disarmed COM_DISARM_LAND
    after the landing; on 0.45 it stays armed and in the air as far as PX4 can tell."""
    ap = Autopilot(1, get, Navigator(get, lambda: (), DEFAULT_ORIGIN_LLA))
    ground = VehicleView(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    ap.update(0.0, ground)

    def setpoint(t_s: float, thrust_norm: float):  # type: ignore[no-untyped-def]
        return _from(MAV.MAVLink_set_attitude_target_message(int(t_s * 1000), 1, 1, 7, [1.0, 0.0, 0.0, 0.0],
                                                             0.0, 0.0, 0.0, thrust_norm))

    ap.handle(setpoint(0.0, 0.6), 0.0)
    ap.handle(_from(MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)), 0.0)
    ap.handle(_from(MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)), 0.0)
    assert ap.armed and ap.mode == MODE_OFFBOARD
    up = VehicleView(np.array([0.0, 0.0, -0.05]), np.array([0.0, 0.0, -0.5]), np.array([1.0, 0.0, 0.0, 0.0]))
    ap.update(0.02, up.__class__(up.pos_ned, up.vel_ned, up.q_wxyz, thrust_norm=0.6))
    assert not ap.landed, "climbing on 0.6 is a takeoff"
    t = 0.04
    for k in range(250):  # 5 s on the ground at the given thrust
        t = 0.04 + k * TICK_S
        ap.handle(setpoint(t, thrust), t)
        cmd = ap.update(t, VehicleView(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]),
                                       thrust_norm=thrust if ap.armed else 0.0))
        if not ap.armed:
            break
    if landed:
        assert not ap.armed and cmd.kind is ControlKind.OFF
        assert t == pytest.approx(0.04 + 1.0 + 2.0, abs=TICK_S + 1e-9)  # landed after 1 s, +COM_DISARM_LAND
    else:
        assert ap.armed and not ap.landed

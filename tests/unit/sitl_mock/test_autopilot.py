"""The mock's commander as a pure state machine, driven with a fake clock.

Reference for every expectation: PX4_NOTES.md (offboard signal = a setpoint within
COM_OF_LOSS_T, PX4 commander HealthAndArmingChecks/checks/offboardCheck.cpp; PR 27627
thrust rule, COM_OF_LOSS_T / COM_OBL_RC_ACT, COMMAND_ACK results, MAVSDK's
NaN params and 4x resends) and PX4 Commander (arming denied -> TEMPORARILY_REJECTED,
param2 21196 forces). Times are exact multiples of the 20 ms tick, so the thresholds are
tested one tick either side.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.link.wire import (
    MODE_ALTCTL,
    MODE_LAND,
    MODE_LOITER,
    MODE_MISSION,
    MODE_OFFBOARD,
    MODE_POSCTL,
    MODE_RTL,
    MODE_STABILIZED,
    MODE_TAKEOFF,
    Px4Mode,
)
from sitl_mock.px4.autopilot import ARM_DENIED_TEXT, Autopilot, LandedState, VehicleView
from sitl_mock.fcu.setpoint import ControlKind
from sitl_mock.io.link import MAV, Codec
from sitl_mock.px4.navigator import Navigator, land_speed_m_s, return_height_m
from sitl_mock.world import DEFAULT_ORIGIN_LLA

NAN = float("nan")
ACCEPTED = MAV.MAV_RESULT_ACCEPTED
REJECTED = MAV.MAV_RESULT_TEMPORARILY_REJECTED
GROUND = VehicleView(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
AIR = VehicleView(np.array([0.0, 0.0, -5.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
TILTED = VehicleView(np.zeros(3), np.zeros(3), np.array([math.cos(math.radians(35.0)), math.sin(math.radians(35.0)), 0.0, 0.0]))
"""On the ground rolled 70 deg: beyond MAX_ARM_TILT_DEG."""


def from_client(msg, sysid: int = 245, compid: int = 190):
    """Pack ``msg`` as a client would and decode it as the vehicle does (real header)."""
    sender = MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    (decoded,) = Codec(1).parse_datagram(msg.pack(sender))
    return decoded


def make(params: dict[str, float] | None = None) -> Autopilot:
    table = {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 0, "NAV_RCL_ACT": 2, "MIS_TAKEOFF_ALT": 2.5,
             "MPC_THR_HOVER": 0.5, **(params or {})}  # PX4 defaults

    def get(name: str, default: float) -> float:
        return float(table.get(name, default))

    ap = Autopilot(1, get, Navigator(get, lambda: (), DEFAULT_ORIGIN_LLA))
    ap.update(0.0, GROUND)
    return ap


def command(cmd: int, *params: float, compid: int = 1):
    p = list(params) + [NAN] * (7 - len(params))
    return from_client(MAV.MAVLink_command_long_message(1, compid, cmd, 0, *p))


def set_mode(mode: Px4Mode):
    return command(MAV.MAV_CMD_DO_SET_MODE, 1.0, float(mode.main), float(mode.sub))


def arm(flag: float = 1.0, force: float = NAN):
    return command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, flag, force)


def setpoint(t_s: float, mask: int = 7, thrust: float = 0.5, target=(1, 1)):
    return from_client(MAV.MAVLink_set_attitude_target_message(
        int(t_s * 1000), target[0], target[1], mask, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, thrust),
        sysid=1, compid=191)


def result(replies) -> int:
    (ack,) = [m for m in replies if m.get_type() == "COMMAND_ACK"]
    return ack.result


def stream(ap: Autopilot, t0: float, t1: float, rate_hz: float = 50.0, view=GROUND, **kw) -> float:
    """Setpoints from t0 up to (not including) t1 at rate_hz, with ticks between; returns last t."""
    t = t0
    n = 0
    while t < t1 - 1e-9:
        ap.handle(setpoint(t, **kw), t)
        ap.update(t, view)
        n += 1
        t = t0 + n / rate_hz
    return t0 + (n - 1) / rate_hz


def texts(ap: Autopilot) -> list[str]:
    """The STATUSTEXT lines the commander queued since the last call (drained)."""
    out = [text for _, text in ap.statustexts]
    ap.statustexts.clear()
    return out


def test_boots_in_hold():
    """PX4 boots in Hold: commander UserModeIntention starts at NAVIGATION_STATE_AUTO_LOITER."""
    ap = make()
    assert ap.mode == MODE_LOITER and not ap.armed


def test_offboard_without_setpoints_selected_disarmed_but_not_armable():
    """UserModeIntention::change allows any mode while disarmed; arming then runs the mode's
    checks (modeCheck.cpp "No offboard signal") and says why (Commander arm())."""
    ap = make()
    assert result(ap.handle(set_mode(MODE_OFFBOARD), 5.0)) == ACCEPTED
    assert ap.mode == MODE_OFFBOARD
    texts(ap)
    assert result(ap.handle(arm(), 5.0)) == REJECTED and not ap.armed
    assert texts(ap) == ["Preflight Fail: No offboard signal", ARM_DENIED_TEXT]
    assert not ap.prearm_ok(5.0)
    ap.handle(setpoint(5.02), 5.02)
    assert ap.prearm_ok(5.02)
    assert result(ap.handle(arm(), 5.02)) == ACCEPTED


def _airborne_in_hold() -> Autopilot:
    ap = make()
    assert result(ap.handle(arm(), 0.0)) == ACCEPTED
    ap.handle(command(MAV.MAV_CMD_NAV_TAKEOFF), 0.0)
    at_takeoff_alt = VehicleView(np.array([0.0, 0.0, -2.5]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    ap.update(0.02, at_takeoff_alt)
    ap.update(10.0, at_takeoff_alt)  # MIS_TAKEOFF_ALT 2.5 m reached: AUTO.TAKEOFF -> Hold
    assert ap.mode == MODE_LOITER and ap.armed and not ap.landed
    texts(ap)
    return ap


def test_offboard_refused_in_flight_without_a_fresh_setpoint():
    """Armed, a mode must be able to run (UserModeIntention::change -> canRun); the refusal
    is TEMPORARILY_REJECTED and, for a GCS (compid 190), Commander::printRejectMode's line."""
    ap = _airborne_in_hold()
    assert result(ap.handle(set_mode(MODE_OFFBOARD), 10.0)) == REJECTED
    assert ap.mode == MODE_LOITER
    assert texts(ap) == ["Switching to Offboard is currently not available"]
    ap.handle(setpoint(8.9), 8.9)  # 1.1 s old: beyond COM_OF_LOSS_T
    assert result(ap.handle(set_mode(MODE_OFFBOARD), 11.5)) == REJECTED
    ap.handle(setpoint(11.6), 11.6)
    assert result(ap.handle(set_mode(MODE_OFFBOARD), 11.6)) == ACCEPTED


def test_mode_refusal_text_only_for_a_gcs_and_once_a_second():
    """Commander.cpp DO_SET_MODE: printRejectMode only when the source component is 190
    (MAV_COMP_ID_MISSIONPLANNER); printRejectMode itself prints at most once a second."""
    ap = _airborne_in_hold()
    companion = from_client(MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_DO_SET_MODE, 0, 1.0,
                                                             6.0, 0.0, NAN, NAN, NAN, NAN), compid=191)
    assert result(ap.handle(companion, 10.0)) == REJECTED and texts(ap) == []
    ap.handle(set_mode(MODE_OFFBOARD), 10.0)
    ap.handle(set_mode(MODE_OFFBOARD), 10.5)
    assert len(texts(ap)) == 1
    ap.handle(set_mode(MODE_OFFBOARD), 11.1)
    assert len(texts(ap)) == 1


@pytest.mark.parametrize("mode,name", [(MODE_POSCTL, "Position"), (MODE_ALTCTL, "Altitude"),
                                       (MODE_STABILIZED, "Stabilized")])
def test_stick_modes_need_manual_control(mode: Px4Mode, name: str):
    """No RC in the mock: the stick modes cannot run (mode_req_manual_control;
    rcAndDataLinkCheck.cpp "No manual control input"). Disarmed they may be selected
    (UserModeIntention) but not armed in; armed they are refused."""
    ap = make()
    assert result(ap.handle(set_mode(mode), 0.0)) == ACCEPTED
    texts(ap)
    assert result(ap.handle(arm(), 0.0)) == REJECTED
    assert texts(ap) == ["Preflight Fail: No manual control input", ARM_DENIED_TEXT]
    assert not ap.prearm_ok(0.0)
    ap = _airborne_in_hold()
    assert result(ap.handle(set_mode(mode), 10.0)) == REJECTED and ap.mode == MODE_LOITER
    assert texts(ap) == [f"Switching to {name} is currently not available"]


def test_one_fresh_setpoint_is_enough_for_offboard():
    """offboardCheck.cpp: the signal is present when the last setpoint is at most
    COM_OF_LOSS_T old; nothing is required of the stream before it (MAVSDK's examples
    set one setpoint and call start() at once)."""
    ap = make()
    ap.handle(setpoint(0.5), 0.5)
    assert result(ap.handle(set_mode(MODE_OFFBOARD), 0.5)) == ACCEPTED
    assert ap.mode == MODE_OFFBOARD


@pytest.mark.parametrize("loss_s", [1.0, 2.5])
def test_setpoint_older_than_com_of_loss_t_is_no_signal(loss_s: float):
    """offboardCheck.cpp: ``data_is_recent`` = now < timestamp + COM_OF_LOSS_T; one 20 ms
    tick either side of the limit."""
    ap = make({"COM_OF_LOSS_T": loss_s})
    ap.handle(setpoint(0.0), 0.0)
    assert ap.offboard_signal(loss_s - 0.02)
    assert not ap.offboard_signal(loss_s + 0.02)


def test_attitude_without_thrust_is_no_proof_of_life():
    ap = make()
    last = stream(ap, 0.0, 2.0, mask=7 | 64)  # THROTTLE_IGNORE: PX4 PR 27627
    assert not ap.offboard_signal(last)


def test_rates_and_thrust_count_and_fly_rates():
    ap = make()
    last = stream(ap, 0.0, 1.1, mask=128)  # type_mask 128: body rates + thrust
    assert result(ap.handle(set_mode(MODE_OFFBOARD), last)) == ACCEPTED
    assert result(ap.handle(arm(), last)) == ACCEPTED
    assert ap.update(last, GROUND).kind is ControlKind.RATES


def test_setpoint_for_another_component_is_ignored():
    ap = make()
    last = stream(ap, 0.0, 2.0, target=(1, 2))
    assert not ap.offboard_signal(last)
    ap2 = make()
    last = stream(ap2, 0.0, 2.0, target=(0, 0))  # 0/0 = broadcast, accepted as PX4
    assert ap2.offboard_signal(last)


def _flying_offboard(params: dict[str, float] | None = None) -> tuple[Autopilot, float]:
    ap = make(params)
    last = stream(ap, 0.0, 1.1)
    assert result(ap.handle(set_mode(MODE_OFFBOARD), last)) == ACCEPTED
    assert result(ap.handle(arm(), last)) == ACCEPTED
    last = stream(ap, last + 0.02, last + 3.0, view=AIR)  # airborne
    assert not ap.landed and ap.armed and ap.mode == MODE_OFFBOARD
    return ap, last


@pytest.mark.parametrize("loss_s", [1.0, 2.5])
def test_failsafe_after_com_of_loss_t(loss_s: float):
    """PX4 defaults COM_OBL_RC_ACT 0 (Position) and NAV_RCL_ACT 2 (Return): with no
    manual control PX4 does not enter Position but takes NAV_RCL_ACT (failsafe.cpp
    checkModeFallback, PX4 PR 26289), with no COM_FAIL_ACT_T hold (mode fallback)."""
    ap, last = _flying_offboard({"COM_OF_LOSS_T": loss_s})
    ap.update(last + loss_s - 0.02, AIR)
    assert ap.mode == MODE_OFFBOARD, "failsafe fired before COM_OF_LOSS_T"
    ap.update(last + loss_s + 0.02, AIR)
    assert ap.mode == MODE_RTL
    assert ap.update(last + loss_s + 0.04, AIR).kind is ControlKind.POSITION


@pytest.mark.parametrize("action,mode", [(3, MODE_RTL), (4, MODE_LAND), (5, MODE_LOITER)])
def test_failsafe_action_from_com_obl_rc_act(action: int, mode: Px4Mode):
    """Auto-mode choices are entered as set: 3 Return, 4 Land, 5 Hold (PX4 parameter
    reference, COM_OBL_RC_ACT); NAV_RCL_ACT plays no part (here 3 Land, to tell apart)."""
    ap, last = _flying_offboard({"COM_OBL_RC_ACT": action, "NAV_RCL_ACT": 3 if action != 4 else 1})
    ap.update(last + 1.1, AIR)
    assert ap.mode == mode
    assert ap.armed and ap.update(last + 1.12, AIR).kind is ControlKind.POSITION


@pytest.mark.parametrize("action", [0, 1, 2])  # Position, Altitude, Stabilized
@pytest.mark.parametrize("rcl,mode", [(1, MODE_LOITER), (2, MODE_RTL), (3, MODE_LAND)])
def test_stick_mode_choice_without_rc_takes_nav_rcl_act(action: int, rcl: int, mode: Px4Mode):
    """PX4 (PR 26289 "Prevent Offboard to Position without RC", failsafe.cpp
    checkModeFallback): when COM_OBL_RC_ACT names a manual mode (0 Position, 1 Altitude,
    2 Stabilized) and manual control is lost, the manual-control-loss action NAV_RCL_ACT
    (1 Hold, 2 Return, 3 Land) is taken instead; the mock never has RC. The safety docs
    say the same for position loss: "If manual control is lost as well ... Return mode"."""
    ap, last = _flying_offboard({"COM_OBL_RC_ACT": action, "NAV_RCL_ACT": rcl})
    ap.update(last + 1.1, AIR)
    assert ap.mode == mode and ap.mode not in (MODE_POSCTL, MODE_ALTCTL, MODE_STABILIZED)
    assert ap.armed and ap.update(last + 1.12, AIR).kind is ControlKind.POSITION
    assert f"NAV_RCL_ACT {rcl}" in ap.failsafe_events[-1][1]


@pytest.mark.parametrize("rcl", [5, 6])  # NAV_RCL_ACT 5 Terminate, 6 Disarm
def test_stick_mode_choice_without_rc_can_terminate_or_disarm(rcl: int):
    ap, last = _flying_offboard({"COM_OBL_RC_ACT": 1, "NAV_RCL_ACT": rcl})
    ap.update(last + 1.1, AIR)
    assert not ap.armed and ap.update(last + 1.12, AIR).kind is ControlKind.OFF
    assert ap.terminated is (rcl == 5)


def test_return_failsafe_climbs_flies_home_and_lands():
    """COM_OBL_RC_ACT 3: PX4 Return mode (docs, flight_modes_mc/return): climb to the
    return height at MPC_Z_V_AUTO_UP, fly home, land. RTL_CONE_ANG 0 makes that height
    RTL_RETURN_ALT wherever the vehicle is (rtl.cpp). Home is the arming point (0, 0, 0),
    the vehicle 5 m straight above it, RTL_RETURN_ALT 8 m: the climb to -8 m takes
    3 m / 3 m/s = 1 s; then the way home is 0 m and the landing follows."""
    ap, last = _flying_offboard({"COM_OBL_RC_ACT": 3, "RTL_RETURN_ALT": 8.0, "MPC_Z_V_AUTO_UP": 3.0,
                                 "RTL_CONE_ANG": 0})
    t_fail = last + 1.1
    ap.update(t_fail, AIR)
    assert ap.mode == MODE_RTL
    sp = ap.update(t_fail + 0.5, AIR)
    assert sp.vel_ned[2] == pytest.approx(-3.0) and sp.pos_ned[2] == pytest.approx(-6.5)
    assert ap.landed_state == LandedState.IN_AIR
    top = VehicleView(np.array([0.0, 0.0, -8.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    for k in range(1, 6):  # climb done at t_fail + 1 s; return leg (0 m), then descend
        sp = ap.update(t_fail + 1.0 + 0.02 * k, top)
    assert ap.nav.descending() and sp.vel_ned[2] > 0.0  # descending (NED z down)
    assert sp.pos_ned[:2] == pytest.approx((0.0, 0.0))
    ap.update(t_fail + 1.2, top)
    assert ap.landed_state == LandedState.LANDING


def test_return_straight_above_home_does_not_climb():
    """With PX4's default cone (RTL_CONE_ANG 45) a vehicle within NAV_ACC_RAD of home returns
    at twice its distance, never below where it is (rtl.cpp,
    calculate_return_alt_from_cone_half_angle): 5 m straight above home it does not climb
    to RTL_RETURN_ALT but descends there at once."""
    ap, last = _flying_offboard({"COM_OBL_RC_ACT": 3, "RTL_RETURN_ALT": 8.0})
    t_fail = last + 1.1
    ap.update(t_fail, AIR)
    assert ap.mode == MODE_RTL
    sp = ap.update(t_fail + 0.5, AIR)
    assert sp.vel_ned[2] >= 0.0 and sp.pos_ned[2] >= AIR.pos_ned[2] - 1e-9  # no climb


# Return heights worked by hand from rtl.cpp's rule with PX4's defaults (RTL_RETURN_ALT 60,
# RTL_CONE_ANG 45, RTL_MIN_DIST 10, NAV_ACC_RAD 10) unless the case sets its own.
@pytest.mark.parametrize("dist_m,height_m,params,expected_m", [
    (3.0, 2.0, {}, 6.0),           # within NAV_ACC_RAD: 2 x 3 m
    (3.0, 9.0, {}, 9.0),           # ... never below the height now
    (15.0, 5.0, {}, 60.0),         # beyond RTL_MIN_DIST: RTL_RETURN_ALT
    (15.0, 80.0, {}, 80.0),        # ... or higher if already higher
    (15.0, 5.0, {"RTL_MIN_DIST": 20.0, "NAV_ACC_RAD": 2.0}, 15.0),  # cone: 15 / tan 45
    (15.0, 5.0, {"RTL_MIN_DIST": 20.0, "NAV_ACC_RAD": 2.0, "RTL_CONE_ANG": 65}, 15.0 / math.tan(math.radians(65))),
    (15.0, 1.0, {"RTL_MIN_DIST": 20.0, "NAV_ACC_RAD": 9.0, "RTL_CONE_ANG": 80}, 18.0),  # floor 2 NAV_ACC_RAD
    (3.0, 2.0, {"RTL_CONE_ANG": 0}, 60.0),  # no cone: always RTL_RETURN_ALT
])
def test_return_height_follows_px4s_cone(dist_m, height_m, params, expected_m):
    defaults = {"RTL_RETURN_ALT": 60.0, "RTL_CONE_ANG": 45.0, "RTL_MIN_DIST": 10.0, "NAV_ACC_RAD": 10.0}
    got = return_height_m(dist_m, height_m, lambda name, d: {**defaults, **params}.get(name, d))
    assert got == pytest.approx(expected_m, rel=1e-12)


# PX4's defaults MPC_LAND_SPEED 0.7, MPC_Z_VEL_MAX_DN 1.5, MPC_LAND_ALT1 10, MPC_LAND_ALT2 5;
# speeds worked by hand from FlightTaskAuto::_prepareLandSetpoints' math::interpolate.
@pytest.mark.parametrize("height_m,params,expected", [
    (0.5, {}, 0.7), (5.0, {}, 0.7), (7.5, {}, 1.1), (10.0, {}, 1.5), (40.0, {}, 1.5),
    (6.0, {"MPC_LAND_SPEED": 0.9, "MPC_Z_VEL_MAX_DN": 2.9}, 0.9 + 2.0 / 5.0),
    (6.0, {"MPC_LAND_ALT1": 3.0}, 1.5),  # ALT1 below ALT2 is raised to it: a step at 5 m
    (4.0, {"MPC_LAND_ALT1": 3.0}, 0.7),
])
def test_land_speed_follows_px4s_height_schedule(height_m, params, expected):
    assert land_speed_m_s(height_m, lambda n, d: params.get(n, d)) == pytest.approx(expected, rel=1e-12)


def _fly_perfectly(nav: Navigator, mode, p0: np.ndarray, t_end: float) -> list[tuple[float, float, str]]:
    """(t, height, phase) of a vehicle that is where its setpoint is, every 20 ms tick."""
    pos, out = p0.copy(), []
    nav.enter(mode, pos, 0.0, 0.0)
    for k in range(1, int(t_end / 0.02)):
        t = k * 0.02
        landed = pos[2] >= 0.0
        sp = nav.setpoint(mode, t, pos, np.zeros(3), landed)
        if sp is None:
            break
        pos = np.minimum(np.array(sp.pos_ned), [np.inf, np.inf, 0.0])  # the ground
        out.append((t, -float(pos[2]), nav._phase))  # noqa: SLF001 - the phase is what is tested
    return out


def test_auto_land_from_15_m_takes_px4s_scheduled_time():
    """AUTO.LAND from 15 m above home on a vehicle that tracks perfectly. Closed form with
    PX4's defaults: 15 -> 10 m at 1.5 m/s (3.333 s); 10 -> 5 m at v(h) = 0.7 + 0.16 (h - 5),
    dh/dt = -v, so t = ln(1.5 / 0.7) / 0.16 (4.763 s); 5 -> 0 m at 0.7 m/s (7.143 s); 15.24 s
    in all. Tolerance 0.05 s: the navigator advances in 20 ms steps (explicit Euler on the
    middle leg errs by under a tick)."""
    nav = Navigator(lambda n, d: d, lambda: (), (47.0, 8.0, 400.0))
    nav.set_home(np.zeros(3), 0.0)
    track = _fly_perfectly(nav, MODE_LAND, np.array([0.0, 0.0, -15.0]), 40.0)
    t_at = {h: next(t for t, z, _ in track if z <= h + 1e-9) for h in (10.0, 5.0, 0.0)}
    assert t_at[10.0] == pytest.approx(5 / 1.5, abs=0.05)
    assert t_at[5.0] - t_at[10.0] == pytest.approx(math.log(1.5 / 0.7) / 0.16, abs=0.05)
    assert t_at[0.0] - t_at[5.0] == pytest.approx(5 / 0.7, abs=0.05)


def test_return_from_high_descends_to_rtl_descend_alt_then_lands():
    """RTL_CONE_ANG 0, RTL_RETURN_ALT 60: climb to 60 m, fly home, descend to RTL_DESCEND_ALT
    (30 m) at MPC_Z_V_AUTO_DN, then land at the scheduled speed (rtl_direct.cpp: the land
    approach at home + RTL_DESCEND_ALT when the return altitude is above it). Reference: the
    phase order and the 30 m switch height, and the descent leg's 30 m / 1.5 m/s = 20 s."""
    table = {"RTL_CONE_ANG": 0, "RTL_RETURN_ALT": 60.0}
    nav = Navigator(lambda n, d: table.get(n, d), lambda: (), (47.0, 8.0, 400.0))
    nav.set_home(np.zeros(3), 0.0)
    track = _fly_perfectly(nav, MODE_RTL, np.array([30.0, 0.0, -20.0]), 200.0)
    phases = [ph for i, (_, _, ph) in enumerate(track) if i == 0 or ph != track[i - 1][2]]
    assert phases == ["climb", "return", "descend", "land"]
    start = next(t for t, _, ph in track if ph == "descend")
    end, h_switch = next((t, z) for t, z, ph in track if ph == "land")
    assert h_switch == pytest.approx(30.0, abs=1e-6)
    assert end - start == pytest.approx(30.0 / 1.5, abs=0.05)
    assert track[-1][1] == pytest.approx(0.0, abs=1e-9)


def test_return_below_rtl_descend_alt_lands_at_once():
    """The default cone close to home returns at 10 m, below RTL_DESCEND_ALT: no descent
    phase, the landing starts over home (PX4: loiter altitude min(return, descend) is the
    return altitude itself)."""
    nav = Navigator(lambda n, d: d, lambda: (), (47.0, 8.0, 400.0))
    nav.set_home(np.zeros(3), 0.0)
    track = _fly_perfectly(nav, MODE_RTL, np.array([4.0, 3.0, -3.0]), 100.0)
    phases = [ph for i, (_, _, ph) in enumerate(track) if i == 0 or ph != track[i - 1][2]]
    assert phases == ["climb", "return", "land"]


def test_terminate_failsafe_cuts_motors_for_good():
    """COM_OBL_RC_ACT 6 Terminate: PX4 flight termination turns off all controllers and
    sets the outputs to their failsafe values (docs config/safety "Flight termination");
    it never clears (framework.cpp: "Terminate never clears", ClearCondition::Never), so
    arming stays refused even back on the ground, and HEARTBEAT reports
    MAV_STATE_FLIGHT_TERMINATION."""
    ap, last = _flying_offboard({"COM_OBL_RC_ACT": 6})
    ap.update(last + 1.1, AIR)
    assert ap.terminated and not ap.armed
    assert ap.system_status == MAV.MAV_STATE_FLIGHT_TERMINATION
    assert ap.update(last + 1.12, AIR).kind is ControlKind.OFF
    for k in range(60):  # fell and lies on the ground for 1.2 s
        ap.update(last + 2.0 + 0.02 * k, GROUND)
    assert ap.landed
    assert result(ap.handle(arm(), last + 3.3)) == REJECTED
    assert ap.arming_check(last + 3.3) == "Flight termination active" and not ap.armed


def test_failsafe_disarm_action():
    ap, last = _flying_offboard({"COM_OBL_RC_ACT": 7})
    ap.update(last + 1.1, AIR)
    assert not ap.armed
    assert ap.update(last + 1.12, AIR).kind is ControlKind.OFF


def test_force_arm_still_runs_the_preflight_checks():
    """A MAVLink arm with param2 21196 still runs the preflight checks (Commander.cpp:
    arm(reason, cmd.from_external || !forced)); only the forced disarm skips the landed
    check ("Disarming denied: not landed" otherwise)."""
    ap = make()
    ap.update(0.02, TILTED)
    assert result(ap.handle(arm(), 0.02)) == REJECTED
    assert result(ap.handle(arm(1.0, 21196.0), 0.04)) == REJECTED and not ap.armed
    assert texts(ap)[-2:] == ["Preflight Fail: Attitude failure (roll)", ARM_DENIED_TEXT]
    ap = _airborne_in_hold()
    assert result(ap.handle(arm(0.0), 10.0)) == REJECTED and ap.armed
    assert texts(ap) == ["Disarming denied: not landed"]
    assert result(ap.handle(arm(0.0, 21196.0), 10.0)) == ACCEPTED and not ap.armed


def test_tilted_vehicle_refuses_to_arm_and_clears_the_prearm_bit():
    """estimatorCheck-style attitude check: beyond MAX_ARM_TILT_DEG of roll the vehicle is not
    armable, and SYS_STATUS's PREARM_CHECK health bit (prearm_ok) says so."""
    ap = make()
    ap.update(0.02, TILTED)
    assert ap.arming_check(0.02) == "Attitude failure (roll)" and not ap.prearm_ok(0.02)
    assert result(ap.handle(arm(), 0.02)) == REJECTED
    ap.update(0.04, GROUND)
    assert ap.prearm_ok(0.04)


def test_arming_in_offboard_needs_the_stream():
    ap = make()
    last = stream(ap, 0.0, 1.1)
    assert result(ap.handle(set_mode(MODE_OFFBOARD), last)) == ACCEPTED
    ap.update(last + 1.02, GROUND)  # the last setpoint is older than COM_OF_LOSS_T (1 s)
    assert result(ap.handle(arm(), last + 1.02)) == REJECTED


def test_commands_are_idempotent():
    ap = make()
    for _ in range(4):  # MAVSDK resends up to 4 times
        assert result(ap.handle(arm(), 0.1)) == ACCEPTED
    armed_at = ap._armed_at  # noqa: SLF001
    for _ in range(4):
        assert result(ap.handle(command(MAV.MAV_CMD_NAV_TAKEOFF), 0.2)) == ACCEPTED
    assert ap.mode == MODE_TAKEOFF and ap._armed_at == armed_at  # noqa: SLF001
    first = ap.update(0.3, GROUND)
    ap.handle(command(MAV.MAV_CMD_NAV_TAKEOFF), 0.3)
    again = ap.update(0.3, GROUND)
    assert first == again, "a resent takeoff restarted the climb"
    for _ in range(3):
        assert result(ap.handle(set_mode(MODE_TAKEOFF), 0.3)) == ACCEPTED


def test_nan_params_are_handled():
    ap = make({"MIS_TAKEOFF_ALT": 7.0})
    assert result(ap.handle(arm(NAN), 0.0)) == MAV.MAV_RESULT_DENIED
    assert result(ap.handle(command(MAV.MAV_CMD_DO_SET_MODE), 0.0)) == MAV.MAV_RESULT_DENIED
    assert result(ap.handle(arm(), 0.0)) == ACCEPTED
    assert result(ap.handle(command(MAV.MAV_CMD_NAV_TAKEOFF), 0.0)) == ACCEPTED  # all NaN
    assert ap.nav.takeoff_height_m() == 7.0  # NaN param7 -> MIS_TAKEOFF_ALT
    assert result(ap.handle(command(MAV.MAV_CMD_NAV_LAND), 0.0)) == ACCEPTED


def test_unknown_command_is_unsupported_and_acked_to_sender():
    ap = make()
    (ack,) = ap.handle(command(31000), 0.0)
    assert ack.result == MAV.MAV_RESULT_UNSUPPORTED
    assert (ack.target_system, ack.target_component) == (245, 190)


def test_takeoff_climbs_to_mis_takeoff_alt_then_loiters():
    ap = make({"MIS_TAKEOFF_ALT": 5.0, "MPC_TKO_SPEED": 1.5})
    ap.handle(arm(), 0.0)
    ap.handle(command(MAV.MAV_CMD_NAV_TAKEOFF), 0.0)
    cmd = ap.update(0.02, GROUND)
    assert cmd.kind is ControlKind.POSITION and cmd.vel_ned[2] == pytest.approx(-1.5)
    # 5 m at 1.5 m/s = 3.33 s of ramp; the setpoint ends at -5 m (NED)
    assert ap.update(4.0, AIR).pos_ned[2] == pytest.approx(-5.0)
    assert ap.mode == MODE_LOITER


def test_landing_detected_then_auto_disarm():
    """AUTO.LAND: descent commanded; touchdown with the position loop's thrust at 0.2 (below
    MPC_THR_MIN + 30 % of the way to hover = 0.234) gives ground contact after
    LNDMC_TRIG_TIME / 3; the commander then cuts the thrust (PX4
    limit_thrust_during_landing) and maybe landed, then landed, follow a third of a second
    each (MulticopterLandDetector.cpp staged hysteresis); COM_DISARM_LAND 2 s later it
    disarms. Times are on the 20 ms tick, one tick either side."""
    ap, last = _flying_offboard({"COM_DISARM_LAND": 2.0, "LNDMC_TRIG_TIME": 0.9, "MPC_THR_MIN": 0.12})
    ap.handle(command(MAV.MAV_CMD_NAV_LAND), last)
    assert ap.mode == MODE_LAND
    ap.update(last + 0.02, AIR)
    assert ap.landed_state == LandedState.LANDING

    on_ground = VehicleView(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    t0 = last + 0.04
    thrust = 0.2  # the position loop's thrust at touchdown, until the commander cuts it
    seen: dict[str, float] = {}
    for k in range(200):
        t = round(t0 + 0.02 * k, 6)
        cmd = ap.update(t, replace(on_ground, thrust_norm=thrust))
        if cmd.kind is ControlKind.IDLE and "cut" not in seen:
            seen["cut"] = t
        thrust = 0.0 if cmd.kind is ControlKind.IDLE else 0.2  # what the world flies next tick
        if ap.landed and "landed" not in seen:
            seen["landed"] = t
            assert ap.landed_state == LandedState.ON_GROUND
        if not ap.armed:
            seen["disarmed"] = t
            break
        if "landed" not in seen:
            assert ap.landed_state == LandedState.LANDING
    stage_s = 0.9 / 3
    assert seen["cut"] == pytest.approx(t0 + stage_s, abs=1e-6)  # ground contact
    # maybe landed: the zero thrust is flown from the tick after the cut, then two stages
    assert seen["landed"] == pytest.approx(seen["cut"] + 0.02 + 2 * stage_s, abs=1e-6)
    assert seen["disarmed"] == pytest.approx(seen["landed"] + 2.0, abs=1e-6)


def test_preflight_auto_disarm_without_takeoff():
    ap = make({"COM_DISARM_PRFLT": 10.0})
    ap.handle(arm(), 1.0)
    ap.update(10.98, GROUND)
    assert ap.armed
    ap.update(11.0, GROUND)
    assert not ap.armed


def test_nan_quaternion_setpoint_is_ignored():
    ap = make()
    bad = from_client(MAV.MAVLink_set_attitude_target_message(
        0, 1, 1, 7, [NAN, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5), sysid=1, compid=191)
    for k in range(60):
        ap.handle(bad, k * 0.02)
    assert not ap.offboard_signal(1.2)
    assert math.isfinite(ap.offboard.thrust_norm)


def position_setpoint(t_s: float, mask: int, pos=(0.0, 0.0, -5.0), vel=(0.0, 0.0, 0.0), frame=1):
    return from_client(MAV.MAVLink_set_position_target_local_ned_message(
        int(t_s * 1000), 1, 1, frame, mask, *pos, *vel, 0.0, 0.0, 0.0, 0.5, 0.0))


def test_position_setpoints_count_and_are_flown():
    ap = make()
    pos_only = 0x9F8  # MAVSDK set_position_ned: ignore velocity (0x38), acceleration (0x1C0), yaw rate (0x800)
    t = 0.0
    for k in range(60):
        t = k * 0.02
        ap.handle(position_setpoint(t, pos_only), t)
        ap.update(t, GROUND)
    assert result(ap.handle(set_mode(MODE_OFFBOARD), t)) == ACCEPTED
    assert result(ap.handle(arm(), t)) == ACCEPTED
    cmd = ap.update(t, GROUND)
    assert cmd.kind is ControlKind.POSITION and cmd.pos_ned == (0.0, 0.0, -5.0)
    assert cmd.yaw_rad == 0.5 and cmd.pos_weight == (1.0, 1.0, 1.0)


def test_velocity_setpoint_flies_velocity_only():
    ap = make()
    vel_only = 0x9C7  # ignore position (0x7), acceleration (0x1C0), yaw rate (0x800)
    for k in range(60):
        ap.handle(position_setpoint(k * 0.02, vel_only, pos=(NAN, NAN, NAN), vel=(1.0, 0.0, -0.5)), k * 0.02)
    ap.handle(set_mode(MODE_OFFBOARD), 1.18)
    ap.handle(arm(), 1.18)
    cmd = ap.update(1.18, AIR)
    assert cmd.kind is ControlKind.POSITION and cmd.pos_weight == (0.0, 0.0, 0.0)
    assert cmd.vel_ned == (1.0, 0.0, -0.5)


@pytest.mark.parametrize("frame", [7, 9, 0, 12])  # LOCAL_OFFSET_NED, BODY_OFFSET_NED, GLOBAL, ENU
def test_position_setpoint_in_unsupported_frame_is_refused_with_px4_text(frame: int):
    """mavlink_receiver.cpp handle_message_set_position_target_local_ned takes LOCAL_NED and
    BODY_NED only; any other frame gets "SET_POSITION_TARGET_LOCAL_NED coordinate frame N
    unsupported" (mavlink_log_critical) and is no proof of life. Repeats are said once a
    second (the stream is 50 Hz here)."""
    ap = make()
    for k in range(60):  # 0 .. 1.18 s: said at 0 s and again at 1.02 s
        ap.handle(position_setpoint(k * 0.02, 0x9F8, frame=frame), k * 0.02)
    assert not ap.offboard_signal(1.18)
    assert texts(ap) == [f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {frame} unsupported"] * 2


def test_body_ned_velocity_is_rotated_by_the_attitude():
    """BODY_NED (MAVSDK set_velocity_body): the velocity is in body axes and PX4 rotates it
    by the vehicle attitude into NED; with the vehicle heading east (yaw 90 deg), 1 m/s
    forward is 1 m/s east. Yaw rate 0.5 rad/s with yaw ignored turns the heading
    setpoint 0.5 rad per second from the heading held when it came."""
    ap = make()
    yaw = math.pi / 2
    east = VehicleView(np.array([0.0, 0.0, -5.0]), np.zeros(3), np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]))
    ap.update(0.02, east)
    vel_yawrate = 0x5C7  # ignore position (0x7), acceleration (0x1C0), yaw (0x400): MAVSDK's mask
    msg = from_client(MAV.MAVLink_set_position_target_local_ned_message(
        20, 1, 1, MAV.MAV_FRAME_BODY_NED, vel_yawrate, 0, 0, 0, 1.0, 0.0, 0.0, 0, 0, 0, 0.0, 0.5))
    ap.handle(msg, 0.02)
    assert texts(ap) == [] and ap.offboard_signal(0.02)
    assert result(ap.handle(set_mode(MODE_OFFBOARD), 0.02)) == ACCEPTED
    ap.armed = True  # in the air (the arming checks are tested elsewhere)
    cmd = ap.update(1.02, east)
    assert cmd.kind is ControlKind.POSITION and cmd.pos_weight == (0.0, 0.0, 0.0)
    assert cmd.vel_ned == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    assert cmd.yaw_rad == pytest.approx(yaw + 0.5, abs=1e-9)


def test_mixed_axes_velocity_in_xy_position_in_z():
    """Per-axis type_mask bits (POSITION_TARGET_TYPEMASK): x, y fly velocity, z holds -3 m."""
    ap = make()
    mask = 0x1 | 0x2 | 0x20 | 0x1C0 | 0x800  # ignore x, y position, vz, acceleration, yaw rate
    ap.handle(position_setpoint(0.0, mask, pos=(NAN, NAN, -3.0), vel=(1.0, -1.0, NAN)), 0.0)
    ap.handle(set_mode(MODE_OFFBOARD), 0.0)
    ap.armed = True
    cmd = ap.update(0.02, AIR)
    assert cmd.pos_weight == (0.0, 0.0, 1.0) and cmd.pos_ned[2] == -3.0
    assert cmd.vel_ned == (1.0, -1.0, 0.0)


@pytest.mark.parametrize("mask,text", [
    (0xC3F, "SET_POSITION_TARGET_LOCAL_NED acceleration-only target not supported by sitl-mock"),
    (0xC3F | 0x200, "SET_POSITION_TARGET_LOCAL_NED force not supported"),
    (0xFFF, "SET_POSITION_TARGET_LOCAL_NED invalid"),
])
def test_setpoints_without_position_or_velocity_are_refused_with_text(mask: int, text: str):
    """PX4 refuses the force flag and an empty target with these lines; it flies an
    acceleration-only target, which the mock's position loop cannot (no acceleration input),
    so the mock refuses it aloud instead of dropping it."""
    ap = make()
    ap.handle(position_setpoint(0.0, mask), 0.0)
    assert not ap.offboard_signal(0.0)
    assert texts(ap) == [text]


def global_setpoint(t_s: float, frame: int, lat_deg: float, lon_deg: float, alt_m: float, mask: int = 0xDF8):
    return from_client(MAV.MAVLink_set_position_target_global_int_message(
        int(t_s * 1000), 1, 1, frame, mask, round(lat_deg * 1e7), round(lon_deg * 1e7), alt_m,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("frame", [MAV.MAV_FRAME_GLOBAL_INT, MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT])
def test_global_position_target_is_flown_in_local_ned(frame: int):
    """SET_POSITION_TARGET_GLOBAL_INT (MAVSDK set_position_global): lat/lon degE7, altitude
    AMSL or above home. Reference point from pymap3d: 10 m north, 5 m up of the origin
    (home). degE7 rounding is ~1 cm, hence abs 0.02 m."""
    import pymap3d

    lat0, lon0, h0 = DEFAULT_ORIGIN_LLA
    lat, lon, _ = pymap3d.ned2geodetic(10.0, 0.0, -5.0, lat0, lon0, h0)
    alt = h0 + 5.0 if frame == MAV.MAV_FRAME_GLOBAL_INT else 5.0
    ap = make()
    ap.handle(global_setpoint(0.0, frame, float(lat), float(lon), alt), 0.0)
    assert texts(ap) == [] and ap.offboard_signal(0.0)
    ap.handle(set_mode(MODE_OFFBOARD), 0.0)
    ap.armed = True
    cmd = ap.update(0.02, AIR)
    assert cmd.pos_ned == pytest.approx((10.0, 0.0, -5.0), abs=0.02) and cmd.pos_weight == (1.0, 1.0, 1.0)


def test_global_position_target_in_terrain_frame_is_refused_with_text():
    ap = make()
    ap.handle(global_setpoint(0.0, MAV.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 47.0, 8.0, 5.0), 0.0)
    assert not ap.offboard_signal(0.0)
    assert texts(ap) == ["SET_POSITION_TARGET_GLOBAL_INT invalid coordinate frame 11"]


def test_reposition_flies_to_the_point_and_holds():
    """DO_REPOSITION as COMMAND_INT (degE7): PX4 flies there in Hold (AUTO.LOITER).
    Reference point: 10 m north of the origin, from pymap3d."""
    import pymap3d

    ap, last = _flying_offboard()
    lat, lon, alt = pymap3d.ned2geodetic(10.0, 0.0, -5.0, *DEFAULT_ORIGIN_LLA)
    cmd = from_client(MAV.MAVLink_command_int_message(
        1, 1, 0, MAV.MAV_CMD_DO_REPOSITION, 0, 0, -1.0, 1.0, 0.0, NAN,
        round(float(lat) * 1e7), round(float(lon) * 1e7), float(alt)))
    assert result(ap.handle(cmd, last)) == ACCEPTED
    assert ap.mode == MODE_LOITER
    sp = ap.update(last + 30.0, AIR)  # 10 m at MPC_XY_CRUISE 5 m/s: long done
    assert sp.kind is ControlKind.POSITION
    assert sp.pos_ned == pytest.approx((10.0, 0.0, -5.0), abs=0.02)  # degE7 rounding ~1 cm


def test_reposition_refused_on_the_ground():
    ap = make()
    cmd = command(MAV.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, NAN, 47.0, 8.0, 500.0)
    assert result(ap.handle(cmd, 0.1)) == REJECTED


_COMMANDS = [MAV.MAV_CMD_COMPONENT_ARM_DISARM, MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_CMD_NAV_TAKEOFF,
             MAV.MAV_CMD_NAV_LAND, MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV.MAV_CMD_MISSION_START,
             MAV.MAV_CMD_DO_SET_MISSION_CURRENT, MAV.MAV_CMD_REQUEST_MESSAGE,
             MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAV_CMD_DO_REPOSITION,
             MAV.MAV_CMD_DO_FLIGHTTERMINATION, MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 65535]


def test_any_command_params_never_raise():
    """Property test (hypothesis): every command the commander knows, with any float32
    params (NaN, inf, huge, negative), is answered with exactly one COMMAND_ACK or,
    for REQUEST_MESSAGE and SET_MESSAGE_INTERVAL, queued for the shell — never an exception."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)

    @settings(max_examples=400, deadline=None)
    @given(st.sampled_from(_COMMANDS), st.lists(f32, min_size=7, max_size=7), st.booleans())
    def run(cmd: int, params: list[float], airborne: bool) -> None:
        ap = make()
        ap.update(0.02, AIR if airborne else GROUND)
        replies = ap.handle(command(cmd, *params), 0.04)
        acks = [m for m in replies if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 or (not acks and (ap.requests or ap.intervals))
        ap.update(0.06, AIR if airborne else GROUND)

    run()


def test_commander_modules_do_no_io():
    """STYLE "pure core, thin shells": the commander, navigator, offboard input, lockstep
    bookkeeping, telemetry builder and world import nothing that does I/O or reads the
    wall clock (sockets, select, time, threads, processes); sockets and pacing live in
    io/link.py, io/runner.py and base/clock.py."""
    import ast
    from pathlib import Path

    import sitl_mock

    forbidden = {"socket", "select", "selectors", "time", "threading", "subprocess", "asyncio",
                 "multiprocessing", "signal"}
    root = Path(sitl_mock.__file__).parent
    for name in ("px4/autopilot", "px4/navigator", "px4/offboard_input", "io/lockstep", "px4/telemetry", "world"):
        tree = ast.parse((root / f"{name}.py").read_text())
        imported = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                imported |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module.split(".")[0])
                if node.module in ("sitl_mock.io.runner", "sitl_mock.cli"):
                    imported.add("shell")
        bad = imported & (forbidden | {"shell"})
        assert not bad, f"sitl_mock/{name}.py imports {sorted(bad)}"


def test_navigator_flies_mission_items_in_order_with_hold():
    """AUTO.MISSION sequencing on a perfectly tracking vehicle (position = setpoint).
    Reference: the plan (takeoff 5 m, waypoint 10 m north holding 2 s, land) and PX4's
    speeds MPC_TKO_SPEED 1.5, MPC_XY_CRUISE 5, MPC_LAND_SPEED 0.7 m/s: the waypoint is
    reached 5/1.5 + 10/5 s after start, left 2 s later, the landing takes 5/0.7 s."""
    import pymap3d

    from companion.link.wire import MODE_MISSION
    from sitl_mock.px4.mission_items import MissionItem as Item  # what the mission server stores

    lat0, lon0, h0 = DEFAULT_ORIGIN_LLA
    lat1, lon1, _ = pymap3d.ned2geodetic(10.0, 0.0, -5.0, lat0, lon0, h0)
    rel = 6  # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    x0, y0, x1, y1 = round(lat0 * 1e7), round(lon0 * 1e7), round(float(lat1) * 1e7), round(float(lon1) * 1e7)
    items = (Item(0, rel, 22, 1, 1, 0.0, 0.0, 0.0, NAN, x0, y0, 5.0),
             Item(1, rel, 16, 0, 1, 2.0, 0.5, 0.0, NAN, x1, y1, 5.0),
             Item(2, rel, 21, 0, 1, 0.0, 0.0, 0.0, NAN, x1, y1, 0.0))
    table = {"MPC_TKO_SPEED": 1.5, "MPC_XY_CRUISE": 5.0, "MPC_LAND_SPEED": 0.7}
    nav = Navigator(lambda n, d: table.get(n, d), lambda: items, DEFAULT_ORIGIN_LLA)
    pos = np.zeros(3)
    nav.set_home(pos, 0.0)
    nav.enter(MODE_MISSION, pos, 0.0, 0.0)
    reached_at: dict[int, float] = {}
    left_wp_at = None
    for k in range(1, 2000):
        t = k * 0.02
        landed = pos[2] >= 0.0 and t > 1.0
        sp = nav.setpoint(MODE_MISSION, t, pos, np.zeros(3), landed)
        for seq in nav.reached:
            reached_at.setdefault(seq, t)
        nav.reached.clear()
        if left_wp_at is None and nav.current_seq == 2:
            left_wp_at = t
        if sp is None:
            break
        pos = np.array(sp.pos_ned)
        pos[2] = min(pos[2], 0.0)  # the ground
    assert sorted(reached_at) == [0, 1, 2] and nav.mission_finished
    assert reached_at[1] == pytest.approx(5 / 1.5 + 10 / 5, abs=0.1)
    assert left_wp_at - reached_at[1] == pytest.approx(2.0, abs=0.05)
    assert reached_at[2] - left_wp_at == pytest.approx(5 / 0.7, abs=0.1)
    assert pos == pytest.approx([10.0, 0.0, 0.0], abs=0.02)


def _command_to(target_system: int, target_component: int, cmd: int, *params: float):
    p = list(params) + [NAN] * (7 - len(params))
    return from_client(MAV.MAVLink_command_long_message(target_system, target_component, cmd, 0, *p))


@pytest.mark.parametrize("target", [(2, 1), (1, 100), (0, 1), (0, 0)])
def test_commands_for_others_or_broadcast_are_answered_failed(target: tuple[int, int]):
    """mavlink_receiver.cpp evaluate_target_ok: a command must name this sysid exactly and
    its compid or 0, else handle_message_command_both answers MAV_RESULT_FAILED to the
    sender; so an arm broadcast to system 0 never arms a vehicle."""
    ap = make()
    (ack,) = ap.handle(_command_to(*target, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), 0.1)
    assert ack.result == MAV.MAV_RESULT_FAILED and not ap.armed
    assert (ack.target_system, ack.target_component) == (245, 190)


def test_autopilot_capabilities_may_be_broadcast():
    """evaluate_target_ok: REQUEST_AUTOPILOT_CAPABILITIES is taken for system 0, any component."""
    ap = make()
    assert ap.handle(_command_to(0, 0, MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0), 0.1) == []
    assert [mid for mid, _ in ap.requests] == [MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION]


def _with_mission(n_items: int = 2) -> Autopilot:
    from sitl_mock.px4.mission_items import MissionItem as Item

    items = tuple(Item(k, 6, 16, int(k == 0), 1, 0.0, 1.0, 0.0, NAN, 473_977_420, 85_455_940, 5.0)
                  for k in range(n_items))
    table = {"COM_OF_LOSS_T": 1.0, "MIS_TAKEOFF_ALT": 2.5}

    def get(name: str, default: float) -> float:
        return float(table.get(name, default))

    ap = Autopilot(1, get, Navigator(get, lambda: items, DEFAULT_ORIGIN_LLA))
    ap.update(0.0, GROUND)
    return ap


def test_mission_start_without_mission_is_denied_with_px4_text():
    """Commander.cpp VEHICLE_CMD_MISSION_START: DENIED and "Mission start denied! No valid mission"."""
    ap = make()
    assert result(ap.handle(command(MAV.MAV_CMD_MISSION_START, 0.0, 0.0), 0.1)) == MAV.MAV_RESULT_DENIED
    assert texts(ap) == ["Mission start denied! No valid mission"]


def test_mission_start_arms_and_starts():
    """Commander.cpp: MISSION_START switches to AUTO.MISSION and arms (preflight checks run);
    param1 must be finite and in [-1, items)."""
    ap = _with_mission(2)
    assert result(ap.handle(command(MAV.MAV_CMD_MISSION_START, 5.0, 0.0), 0.1)) == MAV.MAV_RESULT_DENIED
    assert result(ap.handle(command(MAV.MAV_CMD_MISSION_START), 0.1)) == MAV.MAV_RESULT_DENIED  # NaN
    assert not ap.armed
    assert result(ap.handle(command(MAV.MAV_CMD_MISSION_START, 1.0, 1.0), 0.1)) == ACCEPTED
    assert ap.armed and ap.mode == MODE_MISSION and ap.nav.current_seq == 1


def test_mission_start_refused_when_arming_fails():
    ap = _with_mission(1)
    ap.update(0.02, TILTED)  # the preflight checks fail
    assert result(ap.handle(command(MAV.MAV_CMD_MISSION_START, 0.0, 0.0), 0.04)) == REJECTED
    assert not ap.armed
    assert texts(ap)[-1] == "Switching to Mission is currently not available"


def test_collision_stops_the_motors_for_good_and_says_so():
    """A collision (the world's truth contact) damages the vehicle as a crash would: motors
    off for good (it falls), disarmed, MAV_STATE_FLIGHT_TERMINATION in HEARTBEAT, an
    EMERGENCY STATUSTEXT, and no arming afterwards even back on the ground."""
    ap = _airborne_in_hold()
    ap.collide(10.0, 2)
    assert not ap.armed and ap.damaged
    assert ap.update(10.02, AIR).kind is ControlKind.OFF
    assert ap.system_status == MAV.MAV_STATE_FLIGHT_TERMINATION
    assert (MAV.MAV_SEVERITY_EMERGENCY, "Collision with vehicle 2: motors stopped") in ap.statustexts
    ap.update(12.0, GROUND)
    assert result(ap.handle(arm(), 12.0)) == REJECTED
    assert ap.arming_check(12.0) == "Vehicle damaged in a collision" and not ap.prearm_ok(12.0)

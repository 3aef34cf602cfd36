"""Offboard rules of the real ``sitl-mock`` process, with pymavlink as the client.

Reference: PX4_NOTES "Offboard" and PX4 commander's offboardCheck.cpp — offboard is
accepted once a setpoint arrived within COM_OF_LOSS_T (one is enough); in OFFBOARD, no setpoint for COM_OF_LOSS_T triggers
COM_OBL_RC_ACT; its default 0 (Position) is a stick mode and the mock has no RC, so PX4
takes the manual-control-loss action NAV_RCL_ACT instead (PX4 PR 26289), set here to
1 (Hold: AUTO.LOITER, the vehicle holds where it is). Denied mode switches are
acked TEMPORARILY_REJECTED (PX4 Commander). Times are the vehicle's own (time_boot_ms):
HEARTBEAT is raised to 50 Hz with SET_MESSAGE_INTERVAL so the mode switch is seen to
the tick. The failsafe must come COM_OF_LOSS_T after the last setpoint: not earlier than
one tick of stamping skew (-0.05 s), not later than +0.3 s, which allows for the client
and the vehicle being scheduled late on a loaded machine (the last setpoint is stamped
when the vehicle reads it) and still separates 2 s from PX4's 1 s default.
The same client also checks the services around offboard flight (TIMESYNC,
AUTOPILOT_VERSION, HOME_POSITION, EXTENDED_SYS_STATE); references in that test.
"""

from __future__ import annotations

import csv
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from companion.link.wire import MODE_LOITER, MODE_OFFBOARD, Px4Mode

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

M = mavutil.mavlink
LOSS_S = 2.0  # COM_OF_LOSS_T set on the command line (PX4 default is 1.0 s)


class Client:
    """pymavlink on the vehicle's API port; tracks the vehicle's mode and sim time."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245,
                                               source_component=190)
        self.t_ms = 0
        self.mode: Px4Mode | None = None
        self.armed = False
        self.mode_log: list[tuple[int, Px4Mode]] = []
        self.last_setpoint_ms = 0

    def pump(self, duration_s: float, until=None):  # type: ignore[no-untyped-def]
        """Read messages for at most duration_s (bounded count); stop early when until(msg)."""
        end = time.monotonic() + duration_s
        for _ in range(100_000):
            if time.monotonic() > end:
                return None
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_srcSystem() != 1 or msg.get_srcComponent() != 1:
                continue
            if hasattr(msg, "time_boot_ms"):
                self.t_ms = msg.time_boot_ms
            if msg.get_type() == "HEARTBEAT":
                self.mode = Px4Mode.from_custom_mode(msg.custom_mode)
                self.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                self.mode_log.append((self.t_ms, self.mode))
            if until is not None and until(msg):
                return msg
        return None

    def command(self, cmd: int, *params: float) -> int:
        p = list(params) + [float("nan")] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = self.pump(3.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
        assert ack is not None, f"no COMMAND_ACK for command {cmd}"
        return ack.result

    def set_mode(self, mode: Px4Mode) -> int:
        return self.command(M.MAV_CMD_DO_SET_MODE, 1, float(mode.main), float(mode.sub))

    def setpoint(self, thrust: float) -> None:
        self.conn.mav.set_attitude_target_send(self.t_ms, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, thrust)
        self.last_setpoint_ms = self.t_ms

    def stream(self, thrust: float, duration_s: float, rate_hz: float = 20.0) -> None:
        for _ in range(int(duration_s * rate_hz)):
            self.setpoint(thrust)
            self.pump(1.0 / rate_hz)

    def close(self) -> None:
        self.conn.close()


def start(procs, free_udp_ports, tmp_path: Path, *extra: str):  # type: ignore[no-untyped-def]
    api, gcs = free_udp_ports(2)
    truth = tmp_path / "truth.csv"
    mock = procs.start("sitl-mock", "--vehicles", "1", "--noise", "off", "--duration-s", "120",
                       "--api-port-base", str(api), "--api-local-port-base", "0",
                       "--gcs-port", str(gcs), "--gcs-local-port-base", "0",
                       "--truth-log", str(truth), *extra)
    client = Client(api)
    assert client.pump(10.0, lambda m: m.get_type() == "HEARTBEAT") is not None, "no heartbeat"
    return mock, client, truth


def test_offboard_needs_one_fresh_setpoint_and_says_why(procs, free_udp_ports, tmp_path):
    """Disarmed, PX4 lets any mode be selected (UserModeIntention::change) and refuses to arm
    in OFFBOARD without a setpoint within COM_OF_LOSS_T, saying why in STATUSTEXT
    ("Preflight Fail: No offboard signal"); SYS_STATUS's PREARM_CHECK health bit is clear
    meanwhile. One setpoint, then the arm command at once, is accepted."""
    mock, c, _ = start(procs, free_udp_ports, tmp_path)
    try:
        c.pump(1.5, lambda m: m.get_type() == "HEARTBEAT")
        assert c.mode == MODE_LOITER, f"PX4 boots in Hold, the mock in {c.mode}"
        assert c.set_mode(MODE_OFFBOARD) == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_TEMPORARILY_REJECTED
        text = c.pump(2.0, lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("Preflight Fail"))
        assert text is not None and text.text == "Preflight Fail: No offboard signal"
        sys_status = c.pump(2.0, lambda m: m.get_type() == "SYS_STATUS")
        assert sys_status is not None
        assert not sys_status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
        c.setpoint(0.0)  # one setpoint, then the arm command at once (MAVSDK's examples)
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        c.stream(0.0, 1.2)
        assert c.mode == MODE_OFFBOARD and c.armed
    finally:
        c.close()


def test_failsafe_when_setpoints_stop(procs, free_udp_ports, tmp_path):
    mock, c, truth = start(procs, free_udp_ports, tmp_path, "--param", f"COM_OF_LOSS_T={LOSS_S}",
                           "--param", "NAV_RCL_ACT=1")
    try:
        assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 20_000) \
            == M.MAV_RESULT_ACCEPTED
        c.stream(0.0, 2.0)
        assert c.set_mode(MODE_OFFBOARD) == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        c.stream(0.65, 2.0)  # climb
        c.stream(0.5, 1.0)   # about hover thrust
        assert c.mode == MODE_OFFBOARD and c.armed
        t_stop_ms = c.last_setpoint_ms  # vehicle time when the last setpoint was sent
        c.pump(LOSS_S + 1.5, lambda m: m.get_type() == "HEARTBEAT" and c.mode != MODE_OFFBOARD)
        assert c.mode == MODE_LOITER, f"expected the Hold failsafe, mode is {c.mode}"
        t_fail_ms = next(t for t, mode in c.mode_log if t > t_stop_ms and mode != MODE_OFFBOARD)
        dt_s = (t_fail_ms - t_stop_ms) / 1000.0
        assert LOSS_S - 0.05 <= dt_s <= LOSS_S + 0.3, f"failsafe {dt_s:.2f} s after the last setpoint"
        assert c.armed
        c.pump(3.0)
    finally:
        c.close()
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    with truth.open() as f:
        rows = [r for r in csv.DictReader(f)]
    t = np.array([float(r["t_s"]) for r in rows])
    alt = -np.array([float(r["z_m"]) for r in rows])
    after = t >= t_fail_ms / 1000.0 + 2.0  # the hold has settled
    assert alt.max() > 1.0, "the vehicle never climbed"
    assert np.ptp(alt[after]) < 0.3, "Hold failsafe did not hold the altitude"


def test_timesync_version_home_and_landed_state(procs, free_udp_ports, tmp_path):
    """Vehicle services a MAVSDK-like client relies on, through the real process.

    References: PX4_NOTES "Timesync" (a request has tc1 = 0; the reply mirrors ts1 and
    carries the vehicle's time in ns in tc1) — the reply must lie, in vehicle time,
    between the last stamp the client saw before asking and the first stamp after the
    reply (causality, no tolerance); a TIMESYNC with tc1 != 0 is a reply and is not
    answered. MAVLink REQUEST_MESSAGE: COMMAND_ACK ACCEPTED to the requester, then the
    message; AUTOPILOT_VERSION capabilities must include MISSION_INT (PX4_NOTES, MAVSDK).
    HOME_POSITION: PX4 sets home at the arming point; the vehicle starts at NED (3, -4, 0)
    and takes off straight up, so home is that point converted with pymap3d from the
    world origin, before and after the takeoff (one degE7 / one mm of rounding); its x/y/z
    are in the vehicle's own local frame, whose origin is where it booted (PX4 SITL: each
    instance's EKF origin, GPS_GLOBAL_ORIGIN), so they are (0, 0, 0).
    EXTENDED_SYS_STATE: PX4's stream reports ON_GROUND, TAKEOFF while the takeoff
    setpoint is active, IN_AIR, LANDING under a land setpoint, ON_GROUND (MAV_LANDED_STATE);
    at 20 Hz of sim time every state lasts several samples."""
    import pymap3d

    from sitl_mock.world import DEFAULT_ORIGIN_LLA

    mock, c, _ = start(procs, free_udp_ports, tmp_path, "--start-ned", "3,-4,0", "--speed", "4",
                       "--param", "MIS_TAKEOFF_ALT=3")
    try:
        # --- TIMESYNC
        c.pump(0.5)
        ts1 = 1_234_567_890_123
        before_ms = c.t_ms
        c.conn.mav.timesync_send(0, ts1)
        reply = c.pump(3.0, lambda m: m.get_type() == "TIMESYNC" and m.ts1 == ts1)
        assert reply is not None, "no TIMESYNC reply"
        after = c.pump(1.0, lambda m: hasattr(m, "time_boot_ms"))
        assert after is not None
        assert before_ms > 0 and before_ms <= reply.tc1 / 1e6 <= after.time_boot_ms, \
            f"tc1 {reply.tc1} ns outside the vehicle's clock {before_ms}..{after.time_boot_ms} ms"
        c.conn.mav.timesync_send(5_000, ts1 + 1)  # tc1 != 0: a reply, not a request
        assert c.pump(1.0, lambda m: m.get_type() == "TIMESYNC" and m.ts1 == ts1 + 1) is None

        # --- AUTOPILOT_VERSION, on REQUEST_MESSAGE and on the legacy capabilities request
        for cmd, params in ((M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)),
                            (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,))):
            p = list(params) + [float("nan")] * (7 - len(params))
            c.conn.mav.command_long_send(1, 1, cmd, 0, *p)
            ack = c.pump(3.0, lambda m, cmd=cmd: m.get_type() == "COMMAND_ACK" and m.command == cmd)
            assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
            assert (ack.target_system, ack.target_component) == (245, 190)
            ver = c.pump(2.0, lambda m: m.get_type() == "AUTOPILOT_VERSION")
            assert ver is not None, f"no AUTOPILOT_VERSION after command {cmd}"
            assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2

        # --- HOME_POSITION at the start point
        lat, lon, alt = (float(v) for v in pymap3d.ned2geodetic(3.0, -4.0, 0.0, *DEFAULT_ORIGIN_LLA))

        def home():
            assert c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
            h = c.pump(2.0, lambda m: m.get_type() == "HOME_POSITION")
            assert h is not None, "no HOME_POSITION"
            assert abs(h.latitude - round(lat * 1e7)) <= 1 and abs(h.longitude - round(lon * 1e7)) <= 1
            assert abs(h.altitude - round(alt * 1000)) <= 1
            assert (h.x, h.y, h.z) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)

        home()

        # --- EXTENDED_SYS_STATE through takeoff and landing
        assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 50_000) \
            == M.MAV_RESULT_ACCEPTED
        states: list[int] = []

        def watch(m, until_state: int) -> bool:
            if m.get_type() == "EXTENDED_SYS_STATE":
                if not states or states[-1] != m.landed_state:
                    states.append(m.landed_state)
                return m.landed_state == until_state
            return False

        assert c.pump(3.0, lambda m: watch(m, M.MAV_LANDED_STATE_ON_GROUND)) is not None
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_ACCEPTED  # NaN: MIS_TAKEOFF_ALT
        assert c.pump(15.0, lambda m: watch(m, M.MAV_LANDED_STATE_IN_AIR)) is not None
        c.pump(15.0, lambda m: m.get_type() == "HEARTBEAT" and c.mode == MODE_LOITER)
        assert c.mode == MODE_LOITER, "takeoff did not finish in Hold"
        home()  # home stays at the arming point (ground), not at the vehicle's 3 m
        assert c.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
        assert c.pump(20.0, lambda m: watch(m, M.MAV_LANDED_STATE_ON_GROUND)) is not None
        assert states == [M.MAV_LANDED_STATE_ON_GROUND, M.MAV_LANDED_STATE_TAKEOFF,
                          M.MAV_LANDED_STATE_IN_AIR, M.MAV_LANDED_STATE_LANDING,
                          M.MAV_LANDED_STATE_ON_GROUND], f"landed states {states}"
    finally:
        c.close()


def test_attitude_offboard_landing_is_judged_by_thrust(procs, free_udp_ports, tmp_path):
    """PX4's multicopter land detector (MulticopterLandDetector.cpp) judges from thrust and
    motion, not height: a vehicle put down in attitude offboard on thrust 0.35 (below hover
    0.5, above the ground-contact limit MPC_THR_MIN + 30 % of the way to hover = 0.234) is
    not landed though it sits on the ground; on thrust 0.05 (below MPC_MANTHR_MIN + 0.01)
    EXTENDED_SYS_STATE turns ON_GROUND after the three LNDMC_TRIG_TIME / 3 stages (1 s) and
    the vehicle disarms COM_DISARM_LAND (2 s) later. Times are the vehicle's; the bounds
    allow a tick of stamping skew (-0.05 s), the 20 Hz sampling of EXTENDED_SYS_STATE and
    HEARTBEAT (+0.1 s) and a late client on a loaded machine (+0.3 s)."""
    mock, c, truth = start(procs, free_udp_ports, tmp_path, "--speed", "2")
    try:
        for msgid in (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, M.MAVLINK_MSG_ID_HEARTBEAT):
            assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 50_000) == M.MAV_RESULT_ACCEPTED
        landed: list[tuple[int, int]] = []
        disarmed_ms: list[int] = []

        def watch(m) -> bool:  # type: ignore[no-untyped-def]
            if m.get_type() == "EXTENDED_SYS_STATE" and (not landed or landed[-1][1] != m.landed_state):
                landed.append((c.t_ms, m.landed_state))
            if m.get_type() == "HEARTBEAT" and not c.armed and not disarmed_ms:
                disarmed_ms.append(c.t_ms)
            return False

        def fly(thrust: float, seconds: float) -> None:
            for _ in range(int(seconds * 20)):  # 20 Hz wall = 10 Hz of sim time
                c.setpoint(thrust)
                c.pump(0.05, watch)

        c.setpoint(0.6)
        assert c.set_mode(MODE_OFFBOARD) == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        fly(0.6, 0.5)   # 1 s of sim time climbing
        fly(0.35, 2.5)  # back down, then sitting on the ground on 0.35
        assert c.armed and landed and landed[-1][1] == M.MAV_LANDED_STATE_IN_AIR, landed
        t_low_ms = c.t_ms
        fly(0.05, 2.5)  # landed after 1 s, disarmed 2 s later
        assert disarmed_ms, "no auto-disarm after landing on low thrust"
        t_ground_ms = next(t for t, state in landed if state == M.MAV_LANDED_STATE_ON_GROUND and t >= t_low_ms)
        assert 1.0 - 0.05 <= (t_ground_ms - t_low_ms) / 1000 <= 1.0 + 0.1 + 0.3, landed
        assert 2.0 - 0.05 <= (disarmed_ms[0] - t_ground_ms) / 1000 <= 2.0 + 0.1 + 0.3
    finally:
        c.close()
    mock.send_signal(signal.SIGINT)
    mock.wait(timeout=10)
    with truth.open() as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t_s"]) for r in rows])
    alt = np.array([-float(r["z_m"]) for r in rows])
    assert alt.max() > 0.5, "the vehicle never left the ground"
    sitting = (t >= t_low_ms / 1000 - 0.5) & (t <= t_low_ms / 1000)
    assert sitting.any() and np.all(alt[sitting] < 0.05), "it was not on the ground on thrust 0.35"

"""NavEkf on real flights of the mock, against the mock's own truth log.

Two flights, both real processes over UDP on 127.0.0.1:
- the hover job, ``python -m mission.sitl hover`` (sitl-mock and the current companion in
  lockstep); its companion.tlog holds every message the vehicle sent;
- a moving flight: the mock flies an AUTO mission on its own (take-off, a 20 m square at
  cruise speed with turns, land) while a pymavlink client on the API port records the
  streams (``python -m mission.sitl`` flies only the hover job so far).
The vehicle's HIGHRES_IMU, ATTITUDE_QUATERNION and LOCAL_POSITION_NED (source sysid 1,
compid 1) are replayed through NavEkf in arrival order with their own timestamps:
time_usec and time_boot_ms are both the mock's sim time (sitl_mock/px4/telemetry.py stamps
every message of a tick from World.t_us), and the truth log's t_s is the same World.t_us
(sitl_mock/world.py ``truth_rows``), so truth is interpolated at the estimate times
(np.interp for position and velocity, scipy's Slerp for attitude).

Window: from 3 s after initialization to the last truth sample more than 0.1 m above the
ground before touchdown. The mock's touchdown is perfectly inelastic: the vehicle stops
within one 2 ms physics step and its IMU shows no impact, so no IMU-driven filter can
predict it; what follows is checked apart (the filter must follow within 1 s).

Assertions, the issue's figures with the paper's noise: RMS position <= 0.3 m, velocity
<= 0.2 m/s, attitude <= 0.5 deg. NEES per block (3 dof) in its two-sided 95 % band,
chi2(3K)/K. The samples are correlated in time, so K is not the sample count: the NEES
is taken at 10 Hz and K = 2 * 3 / Var(mean NEES), that variance computed from the
filter's own steady-state error dynamics at hover (closed-loop transition A over one
0.1 s cycle of 5 IMU/attitude ticks and 3 position ticks; for a stationary linear-Gaussian
error, Cov(NEES_0, NEES_L) = 2 tr(P^-1 C_L P^-1 C_L^T) with C_L = (A^L P) of the block).
For a 35 s hover this gives K ~ 4 (position, correlation time ~10 s), ~20 (velocity),
~8 (attitude): the position test is weak by nature and says so in its band.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pymavlink import mavutil
from scipy.spatial.transform import Rotation, Slerp
from scipy.stats import chi2

from companion.core.ekf import EkfConfig, NavEkf, NavEstimate
from companion.core.ekf_model import GRAVITY_NED_M_S2, NominalState, quat_log, quat_mul, step
from mission.sitl import free_udp_ports
from sitl_mock.world import DEFAULT_ORIGIN_LLA

pytestmark = [pytest.mark.integration, pytest.mark.slow,
              pytest.mark.filterwarnings("ignore::ResourceWarning")]

REPO = Path(__file__).resolve().parents[2]
CFG = EkfConfig()
SETTLE_S = 3.0
ABOVE_GROUND_M = 0.1
SAMPLE_EVERY = 5  # estimates at 50 Hz, NEES taken at 10 Hz
BLOCKS = {"position": slice(0, 3), "velocity": slice(3, 6), "attitude": slice(6, 9)}
LIMITS = {"position": 0.3, "velocity": 0.2, "attitude": math.radians(0.5)}
STREAMS = ["HIGHRES_IMU", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"]


# ---------------------------------------------------------------- replay and truth


def replay(msgs: list) -> tuple[NavEkf, list[NavEstimate]]:
    """Vehicle messages in arrival order -> the filter and its estimate after each
    ATTITUDE_QUATERNION (the last message of every tick)."""
    ekf = NavEkf(CFG)
    out = []
    seen: set[tuple[str, int]] = set()
    for m in msgs:
        kind = m.get_type()
        # the mock's start-up hold (sim time at 0 until the companion answers) sends the t = 0
        # tick more than once; each vehicle sample is fed once, as a filter on the vehicle sees it
        stamp = (kind, m.time_usec if kind == "HIGHRES_IMU" else m.time_boot_ms)
        if stamp in seen:
            continue
        seen.add(stamp)
        if kind == "HIGHRES_IMU":
            ekf.predict_imu(m.time_usec / 1e6, [m.xgyro, m.ygyro, m.zgyro], [m.xacc, m.yacc, m.zacc])
        elif kind == "LOCAL_POSITION_NED":
            ekf.update_position(m.time_boot_ms / 1e3, [m.x, m.y, m.z], [m.vx, m.vy, m.vz])
        elif kind == "ATTITUDE_QUATERNION":
            ekf.update_attitude(m.time_boot_ms / 1e3, [m.q1, m.q2, m.q3, m.q4])
            if ekf.initialized:
                out.append(ekf.estimate())
    return ekf, out


def read_tlog(path: Path, sysid: int = 1) -> list:
    log = mavutil.mavlink_connection(str(path))
    msgs = []
    try:
        for _ in range(2_000_000):  # bounded: a 45 s hover holds ~30k records
            m = log.recv_match(type=STREAMS)
            if m is None:
                break
            if m.get_srcSystem() == sysid and m.get_srcComponent() == 1:
                msgs.append(m)
    finally:
        log.close()
    return msgs


@dataclass(frozen=True)
class Errors:
    t_s: np.ndarray
    err: np.ndarray      # (n, 9) truth (-) estimate: position, velocity, body attitude
    P: np.ndarray        # (n, 9, 9)
    z_m: np.ndarray      # truth height (NED z)


def against_truth(estimates: list[NavEstimate], truth_csv: Path, sysid: int = 1) -> Errors:
    with truth_csv.open() as f:
        rows = [r for r in csv.DictReader(f) if int(r["sysid"]) == sysid]
    col = {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "sysid"}
    t = np.array([e.t_s for e in estimates])
    assert col["t_s"][0] <= t[0] and t[-1] <= col["t_s"][-1], "estimates outside the truth log"
    at = {k: np.interp(t, col["t_s"], col[k]) for k in ("x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s")}
    q_true = Slerp(col["t_s"], Rotation.from_quat(np.c_[col["qx"], col["qy"], col["qz"], col["qw"]]))(t).as_quat()
    err = np.empty((len(t), 9))
    err[:, 0:3] = np.c_[at["x_m"], at["y_m"], at["z_m"]] - [e.pos_ned_m for e in estimates]
    err[:, 3:6] = np.c_[at["vx_m_s"], at["vy_m_s"], at["vz_m_s"]] - [e.vel_ned_m_s for e in estimates]
    conj = np.array([1.0, -1.0, -1.0, -1.0])
    err[:, 6:9] = [quat_log(quat_mul(e.q_wxyz * conj, q[[3, 0, 1, 2]])) for e, q in zip(estimates, q_true)]
    return Errors(t, err, np.array([e.P[:9, :9] for e in estimates]), at["z_m"])


def flight_window(e: Errors) -> tuple[np.ndarray, float]:
    """(mask of the evaluation window, touchdown time)."""
    high = np.flatnonzero(e.z_m < -ABOVE_GROUND_M)
    assert high.size, "the vehicle never left the ground"
    on_ground_after = np.flatnonzero((e.z_m >= 0.0) & (np.arange(e.z_m.size) > high[-1]))
    t_down = e.t_s[on_ground_after[0]] if on_ground_after.size else math.inf
    return (e.t_s >= e.t_s[0] + SETTLE_S) & (e.t_s <= e.t_s[high[-1]]), t_down


# ---------------------------------------------------------------- the filter's correlation time


def hover_cycle(cfg: EkfConfig, settle_s: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """(A, P): the filter's closed-loop error transition over one 0.1 s cycle of a level
    hover fed as the mock feeds it, and the covariance at the cycle's end. Each update's
    transition is I - K H = P+ (P-)^-1 (exact for the optimal gain), each prediction's
    is ``step``'s F; the gains of a linear filter do not depend on the data, so exact
    inputs stand for noisy ones."""
    ekf = NavEkf(cfg)
    gyro, accel, q = np.zeros(3), -GRAVITY_NED_M_S2, np.array([1.0, 0.0, 0.0, 0.0])
    n_ticks, next_us = int(round(settle_s / 0.02)), 0
    A = np.eye(15)

    def through(call, A_tick):  # type: ignore[no-untyped-def]
        P0 = ekf.estimate().P if ekf.initialized else None
        call()
        return A_tick if P0 is None else ekf.estimate().P @ np.linalg.inv(P0) @ A_tick

    for k in range(n_ticks + SAMPLE_EVERY + 1):
        t, t_us, A_tick = k * 0.02, k * 20_000, np.eye(15)
        if t_us >= next_us:
            A_tick = through(lambda: ekf.update_position(t, np.zeros(3), np.zeros(3)), A_tick)
            next_us += 33_333  # 30 Hz on the 50 Hz ticks, as the mock schedules it
        if ekf.initialized and k > 0:
            e = ekf.estimate()
            x = NominalState(e.pos_ned_m, e.vel_ned_m_s, e.q_wxyz, e.gyro_bias_rad_s, e.accel_bias_m_s2)
            A_tick = step(x, gyro, accel, t - e.t_s)[1] @ A_tick
        ekf.predict_imu(t, gyro, accel)
        A_tick = through(lambda: ekf.update_attitude(t, q), A_tick)
        if k > n_ticks:
            A = A_tick @ A
    return A, ekf.estimate().P


def effective_samples(A: np.ndarray, P: np.ndarray, blk: slice, n: int) -> float:
    """K with chi2(dof K)/K of the variance of the mean of n consecutive NEES samples."""
    dof = blk.stop - blk.start
    Pi = np.linalg.inv(P[blk, blk])
    gamma, C = [2.0 * dof], P.copy()
    for _ in range(1, n):
        C = A @ C
        g = 2.0 * np.trace(Pi @ C[blk, blk] @ Pi @ C[blk, blk].T)
        gamma.append(g)
        if g < 1e-6 * gamma[0]:
            break
    lag = np.arange(len(gamma))
    var = (gamma[0] + 2.0 * np.sum((1.0 - lag[1:] / n) * np.array(gamma[1:]))) / n
    return 2.0 * dof / var


@pytest.fixture(scope="module")
def cycle() -> tuple[np.ndarray, np.ndarray]:
    return hover_cycle(CFG)


def check_flight(e: Errors, ekf: NavEkf, cycle: tuple[np.ndarray, np.ndarray], label: str) -> dict[str, float]:
    win, _ = flight_window(e)
    idx = np.flatnonzero(win)
    assert idx.size > 500, f"{label}: only {idx.size} estimates in the window"
    sub = idx[::SAMPLE_EVERY]
    figures: dict[str, float] = {}
    problems = []
    for name, blk in BLOCKS.items():
        rms = float(np.sqrt(np.mean(np.sum(e.err[idx, blk] ** 2, axis=1))))
        nees = np.array([x @ np.linalg.solve(P[blk, blk], x) for x, P in zip(e.err[sub, blk], e.P[sub])])
        K = effective_samples(*cycle, blk, sub.size)
        lo, hi = chi2.ppf([0.025, 0.975], 3 * K) / K
        figures.update({f"{name}_rms": rms, f"{name}_nees": float(nees.mean()), f"{name}_K": float(K)})
        if rms > LIMITS[name]:
            problems.append(f"{name} RMS {rms:.4g} > {LIMITS[name]:.4g}")
        if not lo <= nees.mean() <= hi:
            problems.append(f"{name} mean NEES {nees.mean():.2f} outside [{lo:.2f}, {hi:.2f}] (K = {K:.1f})")
    c = ekf.counters
    assert c.rejected_non_finite == c.rejected_bad_quaternion == c.rejected_time_backwards == 0, c
    assert c.rejected_implausible == c.restarts == 0, c
    assert not problems, f"{label}: " + "; ".join(problems) + f"; figures {figures}; {c}"
    return figures


# ---------------------------------------------------------------- the hover job


def run_job(args: list[str], wall_limit_s: float) -> subprocess.CompletedProcess:
    """A real process in its own session, interrupted (SIGINT, its own cleanup) if late."""
    proc = subprocess.Popen([sys.executable, *args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        out, _ = proc.communicate(timeout=wall_limit_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        pytest.fail(f"{args} still running after {wall_limit_s:g} s wall:\n{out[-3000:]}")
    return subprocess.CompletedProcess(args, proc.returncode, out, "")


@pytest.fixture(scope="module")
def hover(tmp_path_factory: pytest.TempPathFactory) -> tuple[NavEkf, Errors]:
    out = tmp_path_factory.mktemp("hover")
    job = run_job(["-m", "mission.sitl", "hover", "--out", str(out), "--seed", "1", "--wall-limit-s", "150"], 200)
    assert (out / "companion.tlog").exists() and (out / "truth.csv").exists(), job.stdout[-3000:]
    msgs = read_tlog(out / "companion.tlog")
    assert sum(m.get_type() == "HIGHRES_IMU" for m in msgs) > 1000, job.stdout[-3000:]
    ekf, estimates = replay(msgs)
    e = against_truth(estimates, out / "truth.csv")
    assert e.z_m.min() < -4.0, f"the job did not fly (max height {-e.z_m.min():.2f} m):\n{job.stdout[-3000:]}"
    return ekf, e


def test_hover_rms_and_nees_against_the_mocks_truth(hover, cycle):
    ekf, e = hover
    figures = check_flight(e, ekf, cycle, "hover")
    print("hover:", {k: round(v, 4) for k, v in figures.items()})


def test_hover_touchdown_is_followed_within_a_second(hover):
    """The inelastic touchdown (0.5-0.8 m/s to rest in one physics step, invisible to the
    IMU) is gated at first; the velocity block is reset after gate_reset_s (0.5 s). From
    1 s after touchdown on the velocity error must be below the 0.1 m/s measurement sigma."""
    _, e = hover
    _, t_down = flight_window(e)
    assert math.isfinite(t_down), "no touchdown in the log"
    after = e.t_s >= t_down + 1.0
    assert after.sum() > 25, "the log ends too soon after touchdown"
    speed_err = np.linalg.norm(e.err[after, 3:6], axis=1)
    assert speed_err.max() < CFG.velocity_sigma_m_s, f"velocity error {speed_err.max():.3f} m/s after touchdown"


# ---------------------------------------------------------------- a moving flight (the mock's AUTO mission)

SQUARE_M = 20.0
ALT_M = 5.0
SEED = 1


def square_plan() -> list[tuple[int, tuple[float, float, float, float], int, int, float]]:
    M = mavutil.mavlink
    lat0, lon0, h0 = DEFAULT_ORIGIN_LLA
    nan = float("nan")
    items = [(M.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, nan), round(lat0 * 1e7), round(lon0 * 1e7), ALT_M)]
    for north, east in ((SQUARE_M, 0.0), (SQUARE_M, SQUARE_M), (0.0, SQUARE_M), (0.0, 0.0)):
        lat, lon, _ = pymap3d.ned2geodetic(north, east, -ALT_M, lat0, lon0, h0)
        items.append((M.MAV_CMD_NAV_WAYPOINT, (0.0, 1.0, 0.0, nan),
                      round(float(lat) * 1e7), round(float(lon) * 1e7), ALT_M))
    items.append((M.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan), items[-1][2], items[-1][3], 0.0))
    return items


class Recorder:
    """A pymavlink client on the vehicle's API port that keeps every stream message while
    it waits for the replies it needs."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        self.streams: list = []

    def recv(self, types: list[str], timeout_s: float):  # type: ignore[no-untyped-def]
        end = time.monotonic() + timeout_s
        for _ in range(1_000_000):
            left = end - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.2))
            if m is None or m.get_srcSystem() != 1 or m.get_srcComponent() != 1:
                continue
            if m.get_type() in STREAMS:
                self.streams.append(m)
            if m.get_type() in types:
                return m
        return None

    def command(self, cmd: int, *params: float) -> int:
        p = list(params) + [float("nan")] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
        for _ in range(20):
            ack = self.recv(["COMMAND_ACK"], 3.0)
            assert ack is not None, f"no COMMAND_ACK for {cmd}"
            if ack.command == cmd:
                return int(ack.result)
        raise AssertionError(f"no COMMAND_ACK for {cmd}")

    def upload(self, items: list) -> None:
        M = mavutil.mavlink
        self.conn.mav.mission_count_send(1, 1, len(items), 0)
        for _ in range(50):
            m = self.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 3.0)
            assert m is not None, "no MISSION_REQUEST_INT / MISSION_ACK"
            if m.get_type() == "MISSION_ACK":
                assert m.type == M.MAV_MISSION_ACCEPTED, m
                return
            cmd, p, x, y, z = items[m.seq]
            self.conn.mav.mission_item_int_send(1, 1, m.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd,
                                                int(m.seq == 0), 1, *p, x, y, z, 0)
        raise AssertionError("mission upload did not finish")


@pytest.fixture(scope="module")
def square(tmp_path_factory: pytest.TempPathFactory) -> tuple[NavEkf, Errors]:
    out = tmp_path_factory.mktemp("square")
    api, gcs = free_udp_ports(2)
    truth = out / "truth.csv"
    mock = subprocess.Popen(
        [sys.executable, "-m", "sitl_mock.cli", "--vehicles", "1", "--speed", "3", "--noise", "on", "--seed", str(SEED),
         "--duration-s", "90", "--api-port-base", str(api), "--api-local-port-base", "0", "--gcs-port", str(gcs),
         "--gcs-local-port-base", "0", "--truth-log", str(truth)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    rec = Recorder(api)
    M = mavutil.mavlink
    try:
        assert rec.recv(["HEARTBEAT"], 20.0) is not None, "no HEARTBEAT from sitl-mock"
        rec.upload(square_plan())
        assert rec.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert rec.command(M.MAV_CMD_MISSION_START, 0, len(square_plan()) - 1) == M.MAV_RESULT_ACCEPTED
        armed, end = True, time.monotonic() + 60.0  # ~70 s of sim time at --speed 3
        while armed and time.monotonic() < end:
            hb = rec.recv(["HEARTBEAT"], 2.0)
            armed = hb is None or bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        rec.recv(["NONE"], 3.0)  # keep recording the ground for the touchdown check
        assert not armed, "the AUTO mission did not end in a landing within 60 s wall"
    finally:
        rec.conn.close()
        if mock.poll() is None:
            os.killpg(mock.pid, signal.SIGINT)
        mock.communicate(timeout=20)
    ekf, estimates = replay(rec.streams)
    return ekf, against_truth(estimates, truth)


def test_square_flight_rms_and_nees_against_the_mocks_truth(square, cycle):
    """The same figures on a flight at up to ~7 m/s with tilts up to ~30 deg and a 90 deg
    change of course at each corner (the mock holds its heading): accelerations excite the
    attitude and bias coupling as the hover cannot. The band's K comes from the hover
    cycle (the covariance barely depends on the motion) over the window's sample count."""
    ekf, e = square
    figures = check_flight(e, ekf, cycle, "square")
    print("square:", {k: round(v, 4) for k, v in figures.items()})

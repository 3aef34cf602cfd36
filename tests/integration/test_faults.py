"""Faults in flight: real processes in lockstep, faults injected from outside, judged from truth.

Every test flies missions/headon_2.yaml (two UAVs swap places head-on at 10 m, 20 m apart:
hop 0 over mission t = 0..16 s, a 4 s hold, hop 1 back over 20..36 s, another 4 s hold)
with ``mission.fly.fly_sitl``: sitl-mock and one companion per vehicle as real processes
over real UDP, lockstep, the paper's noise. The two pass each other near mission t = 8 s;
each fault starts at mission t = 4-5 s, on the approach, so it is in force when they pass.

Faults come from outside the processes under test, as a bad radio or an operator would:
- tests/faults/faultproxy.py, a UDP proxy put on the vehicle link of one UAV (``--pipe``,
  between the mock's API port and the companion) or on every link of the swarm bus (the
  companions on ``fanout:HOST:BASE:SEND_BASE``, one ``--relay`` per vehicle), its schedule
  in the traffic's own clock (the vehicle's time_boot_ms, the bus's UTC stamps: sim time
  in lockstep, so a schedule means the same flight on a fast or a slow machine);
- a GCS: a pymavlink connection to one vehicle's GCS link (the mock's GCS end on a fixed
  port, ``--gcs-local-port-base``) that records the HEARTBEAT modes and switches modes
  with MAV_CMD_DO_SET_MODE, as QGroundControl does;
- SIGKILL of a companion process (``FlyOptions.kill_at_sim_s``).

References: the mock's truth log (positions, armed, landed: what really happened), the
vehicle's own telemetry to the GCS (its mode), the mock's event log (lockstep client
dropped, offboard lost), the companions' internals CSV for what they believed, the
mission file for the schedule. Tolerances:
- SAFETY_M = 1.5 m, the separation the potential keeps (r_i + r_j, PAPER_NOTES 6); contact
  is at 0.5 m (the mock counts contacts; none allowed);
- offboard loss declared within COM_OF_LOSS_T (1.0 s, PX4's default, the mock's too) plus
  one 20 ms tick of the last setpoint's arrival;
- "at rest at the target": 0.5 m and 0.3 m/s, as test_swarm_flight (3 sigma of the EKF's
  error with 1 m position noise);
- the offboard-loss action: COM_OBL_RC_ACT = 5 (Hold) on every vehicle but in (h). PX4's
  default 0 (Position) needs sticks; without them PX4 (and the mock) returns home
  (NAV_RCL_ACT 2) and lands there, through the swarm. A swarm is flown with the failed
  vehicle stopping where the others last saw it: the neighbour table's stale-obstacle
  model (companion.neighbours) is built for that. (h) flies the default and checks it
  against PX4's source (failsafe.cpp, rtl.cpp).

(g) cuts a vehicle link for longer than the companion's link timeout (it must keep
listening); (h) kills a companion with the mock's default parameters.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import re
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink's first import, as the companion does

from companion.link.wire import MODE_LAND, MODE_LOITER, MODE_OFFBOARD, MODE_RTL, Px4Mode  # noqa: E402
from mission.fly import START_MARGIN_S, TAKEOFF_SPEED_M_S, FlyOptions, consecutive_free_ports, fly_sitl  # noqa: E402
from mission.model import load_mission  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
MISSION = REPO / "missions" / "headon_2.yaml"
PROXY = REPO / "tests" / "faults" / "faultproxy.py"
SAFETY_M = 1.5
COM_OF_LOSS_T_S = 1.0
TICK_S = 0.02
AT_TARGET_M = 0.5
AT_REST_M_S = 0.3
HOLD_ON_LOSS = ("--param", "COM_OBL_RC_ACT=5")
WALL_LIMIT_S = 240.0
GCS_STAMP_S = 0.1 + TICK_S
"""How far a GCS-side stamp may lag the vehicle's time: messages without a time (HEARTBEAT,
COMMAND_ACK) take the time_boot_ms of the last one with it, the fastest such stream on the
mock's GCS link being ATTITUDE_QUATERNION at 10 Hz."""


def _load(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(f"faults_{name}", REPO / "tests" / "integration" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


flight = _load("test_swarm_flight")  # its truth readers: load_truth, min_separation, check_hops_at_rest


def mission_t0_sim_s() -> float:
    """Sim time of mission t = 0 as fly_sitl sets it (operator start), from the mission file."""
    highest = max(-v.start_ned[2] for v in load_mission(MISSION).vehicles)
    return float(math.ceil(START_MARGIN_S + highest / TAKEOFF_SPEED_M_S))


# ---------------------------------------------------------------------------- the GCS
class Gcs:
    """A GCS on one vehicle's GCS link (sysid 255, compid 190): records the vehicle's mode
    from its HEARTBEATs, stamped with the vehicle's time, and switches modes on request."""

    def __init__(self, port: int, sysid: int) -> None:
        from pymavlink import mavutil

        self.sysid = sysid
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
        self.modes: list[tuple[float, str, bool]] = []  # (vehicle time s, mode name, armed)
        self.acks: list[tuple[float, int, int]] = []
        self.t_s = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        last_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now - last_hb >= 0.5:  # the mock answers the last peer heard: keep talking
                self.conn.mav.heartbeat_send(6, 8, 0, 0, 4)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID
                last_hb = now
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != 1:
                continue
            if hasattr(msg, "time_boot_ms"):
                self.t_s = msg.time_boot_ms / 1e3
            mtype = msg.get_type()
            if mtype == "HEARTBEAT":
                try:
                    name = Px4Mode.from_custom_mode(msg.custom_mode).name
                except ValueError:
                    name = f"custom {msg.custom_mode}"
                self.modes.append((self.t_s, name, bool(msg.base_mode & 128)))
            elif mtype == "COMMAND_ACK":
                self.acks.append((self.t_s, msg.command, msg.result))

    def set_mode(self, mode: Px4Mode) -> None:
        self.conn.mav.command_long_send(self.sysid, 1, 176, 0, 1.0, float(int(mode.main)), float(int(mode.sub)),
                                        math.nan, math.nan, math.nan, math.nan)

    def acked_at(self, command: int, after_s: float) -> float:
        """Vehicle time of the first ACCEPTED ack of ``command`` at or after ``after_s``: when
        the vehicle acted on it (the truth log a test follows lags the sim by up to its
        0.5 s wall flush, so the sim time an action was sent at is only a lower bound)."""
        for t, cmd, result in self.acks:
            if cmd == command and result == 0 and t >= after_s - GCS_STAMP_S:
                return t
        raise AssertionError(f"no accepted ack of command {command} after t={after_s:.2f} s: {self.acks[-5:]}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()


@dataclass
class Action:
    """At mission time ``t_mission_s`` (sim, read from the truth log as it grows) call
    ``fn(gcs)`` with the GCS connections by sysid."""

    t_mission_s: float
    fn: Callable[[dict[int, "Gcs"]], None]
    done_at_sim_s: float | None = None


@dataclass
class Run:
    out: Path
    result: object
    t0_sim_s: float
    truth: tuple[np.ndarray, dict[int, np.ndarray], dict[int, np.ndarray]] = field(init=False)
    log: str = field(init=False)

    def __post_init__(self) -> None:
        self.truth = flight.load_truth(self.out / "truth.csv")
        self.log = (self.out / "sitl-mock.log").read_text(errors="replace")

    def event_s(self, pattern: str) -> float | None:
        m = re.search(r"t=([0-9.]+) s: " + pattern, self.log)
        return float(m.group(1)) if m else None

    def contacts(self) -> int:
        m = re.search(r"contacts (\d+)", self.result.mock_summary)  # type: ignore[attr-defined]
        assert m, self.result.mock_summary  # type: ignore[attr-defined]
        return int(m.group(1))

    def companion_csv(self, sysid: int) -> dict[str, np.ndarray | list[str]]:
        with (self.out / f"companion_{sysid}.csv").open() as f:
            rows = list(csv.DictReader(f))
        num = ("t_s", "x_m", "y_m", "z_m", "ref_x_m", "ref_y_m", "ref_z_m", "pos_std_m", "stale_neighbours",
               "n_neighbours", "nearest_m")
        out: dict[str, np.ndarray | list[str]] = {k: np.array([float(r[k]) if r[k] else math.nan for r in rows]) for k in num}
        out["phase"] = [r["phase"] for r in rows]
        return out

    def separation(self, a: int, b: int) -> np.ndarray:
        _, pos, _ = self.truth
        return np.linalg.norm(pos[a] - pos[b], axis=1)


def fly(tmp_path: Path, *, companion_args: dict[int, list[str]] | None = None, mock_args: tuple[str, ...] = (),
        actions: list[Action] | None = None, gcs_for: tuple[int, ...] = (), kill: tuple[int, float] | None = None,
        epoch: int | None = None, duration_s: float | None = None, run_to_limit: bool = False) -> tuple[Run, dict[int, Gcs]]:
    """Fly headon_2 (seed 1) with the given extra arguments; GCS connections to ``gcs_for``."""
    t0 = mission_t0_sim_s()
    n = len(load_mission(MISSION).vehicles)
    gcs_base = consecutive_free_ports(n)
    gcs: dict[int, Gcs] = {}
    pending = list(actions or [])

    def progress(p: dict) -> None:
        if not gcs and gcs_for:
            for s in gcs_for:
                gcs[s] = Gcs(gcs_base + s - 1, s)
        sim = p.get("sim_t")
        for a in pending:
            if a.done_at_sim_s is None and sim is not None and sim >= t0 + a.t_mission_s:
                a.fn(gcs)
                a.done_at_sim_s = sim

    opt = FlyOptions(MISSION, tmp_path / "run", seed=1, wall_limit_s=WALL_LIMIT_S, companion_args=companion_args or {},
                     mock_args=(*mock_args, "--gcs-local-port-base", str(gcs_base)),
                     kill_at_sim_s=None if kill is None else (kill[0], t0 + kill[1]), utc_epoch_s=epoch,
                     duration_s=duration_s, run_to_limit=run_to_limit)
    try:
        res = fly_sitl(opt, progress)
    finally:
        for g in gcs.values():
            g.close()
    assert not res.died, (res.died, res.mock_summary)
    run = Run(tmp_path / "run", res, t0)
    assert f"mission t=0 at sim {t0:.6f} s" in run.log, run.log[:500]
    for a in pending:
        assert a.done_at_sim_s is not None, f"action at mission t={a.t_mission_s} never ran"
    return run, gcs


class Proxy:
    """tests/faults/faultproxy.py as a real process; ``stats()`` stops it and reads its counts."""

    def __init__(self, procs, tmp_path: Path, *args: str) -> None:  # type: ignore[no-untyped-def]
        self.stats_path = tmp_path / f"proxy-{len(list(tmp_path.glob('proxy-*.json')))}.json"
        self.proc = procs.start("python", str(PROXY), "--stats", str(self.stats_path), "--max-wall-s", str(WALL_LIMIT_S),
                                *args)
        time.sleep(0.3)
        assert self.proc.poll() is None, procs.output(self.proc)

    def stats(self) -> dict:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        return json.loads(self.stats_path.read_text())


def bus_through_proxy(procs, tmp_path: Path, faults: list[str], epoch: int, seed: int = 1):  # type: ignore[no-untyped-def]
    """Every link of the swarm bus through one proxy on the bus's UTC clock."""
    sysids = [v.sysid for v in load_mission(MISSION).vehicles]
    base, send = consecutive_free_ports(max(sysids) + 1), consecutive_free_ports(max(sysids) + 1)
    relays = [a for s in sysids for a in ("--relay", f"{send + s}:{base + s}")]
    proxy = Proxy(procs, tmp_path, "--clock", "utc", "--seed", str(seed), *relays, *(a for f in faults for a in ("--fault", f)))
    return proxy, {s: ["--swarm", f"fanout:127.0.0.1:{base}:{send}"] for s in sysids}


def vehicle_link_through_proxy(procs, tmp_path: Path, sysid: int, faults: list[str]):  # type: ignore[no-untyped-def]
    """Vehicle ``sysid``'s API link through a proxy on the vehicle's clock; the others direct."""
    sysids = [v.sysid for v in load_mission(MISSION).vehicles]
    api = consecutive_free_ports(len(sysids))
    comp_port = consecutive_free_ports(1)
    proxy = Proxy(procs, tmp_path, "--clock", "boot", "--pipe", f"{api + sysid - 1}:{comp_port}",
                  *(a for f in faults for a in ("--fault", f)))
    args = {s: ["--connect", f"udpin:127.0.0.1:{comp_port if s == sysid else api + s - 1}"] for s in sysids}
    return proxy, args, ("--api-port-base", str(api))


def assert_safe(run: Run) -> float:
    """No contact and >= SAFETY_M between the vehicles while both are in the air; returns the minimum."""
    _, pos, _ = run.truth
    airborne = (pos[1][:, 2] < -0.3) & (pos[2][:, 2] < -0.3)
    d = run.separation(1, 2)[airborne]
    assert run.contacts() == 0, run.result.mock_summary  # type: ignore[attr-defined]
    assert d.min() >= SAFETY_M, f"min separation {d.min():.2f} m"
    return float(d.min())


def _print(name: str, **figures: object) -> None:
    print(f"\n{name}: " + ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in figures.items()))


# ---------------------------------------------------------------------------- (a)
def test_killed_companion_vehicle_fails_safe_and_stays_avoided(tmp_path):
    """Companion 2 is SIGKILLed at mission t = 4 s, on the approach. Its vehicle's offboard-
    loss failsafe (Hold) takes it within COM_OF_LOSS_T; it stays in the air holding near
    where it was; vehicle 1 passes it at >= 1.5 m and still flies its schedule."""
    kill_tm = 4.0
    run, gcs = fly(tmp_path, mock_args=HOLD_ON_LOSS, gcs_for=(2,), kill=(2, kill_tm),
                   duration_s=mission_t0_sim_s() + 42.0 + 12.0)
    dropped, lost = run.event_s("lockstep client of sysid 2 dropped"), run.event_s("sysid 2: offboard lost")
    assert dropped is not None and lost is not None, run.log[-2000:]
    # the kill is sent once the truth log, as flushed (0.5 s wall) and polled (0.2 s wall), shows
    # the kill time: some sim seconds late at ~3x real time, never early
    assert run.t0_sim_s + kill_tm <= dropped <= run.t0_sim_s + kill_tm + 4.0
    assert 0.0 <= lost - dropped <= COM_OF_LOSS_T_S + TICK_S
    # the vehicle says so: AUTO.LOITER (Hold) on its GCS link from then on, never OFFBOARD again
    g = gcs[2]
    after = [m for t, m, _ in g.modes if t > lost + 1.0]
    assert after and set(after) == {MODE_LOITER.name}, g.modes[-5:]
    t, pos, vel = run.truth
    held = (t > lost + 3.0) & (t < run.t0_sim_s + 42.0)
    drift = float(np.linalg.norm(pos[2][held] - pos[2][held][0], axis=1).max())
    assert pos[2][held, 2].max() < -5.0 and drift < 1.0, f"vehicle 2 moved {drift:.2f} m in Hold"  # PX4 Hold: in place
    d = run.separation(1, 2)
    assert run.contacts() == 0 and d.min() >= SAFETY_M, f"vehicle 1 came {d.min():.2f} m from the failed vehicle"
    # vehicle 1 keeps flying its schedule: the east end is blocked by the failed vehicle (held
    # a few metres from it, a stale obstacle whose radius grows by up to 1.5 m), so hop 0 is
    # not judged; back west it is at rest at its hop-1 target on time
    east = np.array(load_mission(MISSION).vehicle(1).hops[0].target.pos_ned_m)
    k = int(np.searchsorted(t, run.t0_sim_s + 36.0))
    closest_east = float(np.linalg.norm(pos[1][:k] - east, axis=1).min())
    failed_from_east = float(np.linalg.norm(pos[2][held][0] - east))
    bad = [b for b in flight.check_hops_at_rest(run.out, MISSION) if b.startswith("vehicle 1 hop 1")]
    assert not bad, bad
    _print("killed companion", min_separation_m=float(d.min()), offboard_lost_after_kill_s=lost - dropped,
           hold_drift_m=drift, vehicle1_closest_to_east_m=closest_east, failed_vehicle_from_east_m=failed_from_east)


# ---------------------------------------------------------------------------- (b)
def test_swarm_bus_losing_30_percent_with_200_ms_delay(procs, tmp_path):
    """Every bus frame goes through the proxy: 30 % lost, the rest 200 ms late (bus UTC),
    the whole flight. The swap is still flown safely and on time."""
    epoch = int(time.time())
    proxy, args = bus_through_proxy(procs, tmp_path, ["drop=0.3,delay=0.2,dir=relay"], epoch)
    run, _ = fly(tmp_path, companion_args=args, epoch=epoch)
    st = proxy.stats()["faults"][0]
    n, lost = st["seen"], st["dropped"]
    # binomial: 30 % of n within 4 sigma
    assert n > 1000 and abs(lost - 0.3 * n) <= 4 * math.sqrt(n * 0.3 * 0.7), st
    assert st["delayed"] == n - lost
    sep = assert_safe(run)
    bad = flight.check_hops_at_rest(run.out, MISSION)
    assert not bad, bad
    # what the companions saw: the neighbour never went stale for long (0.5 s stale_after)
    c1 = run.companion_csv(1)
    mission_rows = np.array([p == "mission" for p in c1["phase"]])
    stale_frac = float(np.mean(c1["stale_neighbours"][mission_rows] > 0))
    _print("bus 30 % loss + 200 ms", min_separation_m=sep, frames=n, lost_frac=lost / n, stale_fraction=stale_frac)


# ---------------------------------------------------------------------------- (c)
def test_neighbour_silent_for_5_s_is_a_stale_obstacle_then_rejoins(procs, tmp_path):
    """Vehicle 2's bus frames are lost for 5 s of mission time from t = 4 s (it still hears
    vehicle 1). Vehicle 1 keeps it as a stale obstacle (never dropped), takes it fresh again
    when it is heard, and the pair keeps >= 1.5 m."""
    epoch = int(time.time())
    t0_utc = epoch + mission_t0_sim_s()
    t_from, t_to = 4.0, 9.0
    proxy, args = bus_through_proxy(procs, tmp_path, [f"drop=1,sysid=2,from={t0_utc + t_from},to={t0_utc + t_to}"], epoch)
    run, _ = fly(tmp_path, companion_args=args, epoch=epoch)
    st = proxy.stats()["faults"][0]
    # the proxy's clock is the bus's UTC: the window it saw is the one asked for (one 40 ms bus period)
    assert st["dropped"] > 0 and st["first_s"] - t0_utc == pytest.approx(t_from, abs=0.1)
    assert st["last_s"] - t0_utc == pytest.approx(t_to, abs=0.1)
    sep = assert_safe(run)
    c1 = run.companion_csv(1)
    tm = c1["t_s"] - run.t0_sim_s
    stale = c1["stale_neighbours"]
    # stale after stale_after_s (0.5 s, companion.neighbours) of silence, plus the 2-tick bus and a tick
    silent = (tm > t_from + 0.5 + 0.1) & (tm < t_to)
    assert np.all(stale[silent] == 1), f"fresh during the silence at {tm[silent][stale[silent] != 1][:3]}"
    assert np.all(c1["n_neighbours"][silent] == 1)  # never dropped
    rejoined = (tm > t_to + 0.2) & (tm < t_to + 10.0)
    assert np.all(stale[rejoined] == 0), "still stale after vehicle 2 was heard again"
    bad = flight.check_hops_at_rest(run.out, MISSION)
    assert not bad, bad
    _print("neighbour silent 5 s", min_separation_m=sep, frames_lost=st["dropped"], stale_ticks=int(np.sum(stale == 1)))


# ---------------------------------------------------------------------------- (d)
def test_position_dropout_5_s_holds_on_dead_reckoning_then_recovers(procs, tmp_path):
    """LOCAL_POSITION_NED (msg 32) from vehicle 1 to its companion is lost for 5 s of vehicle
    time from mission t = 4 s. The companion's EKF dead-reckons on the IMU, it holds (its
    reference frozen), then takes the schedule up again and rests at the final target."""
    t0 = mission_t0_sim_s()
    t_from, t_to = t0 + 4.0, t0 + 9.0
    proxy, args, mock_args = vehicle_link_through_proxy(procs, tmp_path, 1, [f"drop=1,msgid=32,dir=down,from={t_from},to={t_to}"])
    run, _ = fly(tmp_path, companion_args=args, mock_args=mock_args)
    st = proxy.stats()["faults"][0]
    # LOCAL_POSITION_NED at 30 Hz for 5 s: ~150 frames, the window in vehicle time
    assert 140 <= st["dropped"] <= 160 and st["first_s"] == pytest.approx(t_from, abs=0.05), st
    assert "offboard lost" not in run.log  # the vehicle link itself stayed up
    c1 = run.companion_csv(1)
    t = c1["t_s"]
    hold = (t > t_from + 0.5 + 0.1) & (t < t_to)  # position_timeout_s 0.5 s (companion.config) and a tick
    ref = np.column_stack([c1["ref_x_m"], c1["ref_y_m"], c1["ref_z_m"]])
    assert np.ptp(ref[hold], axis=0).max() < 1e-3, "the reference moved during the dropout"
    # the truth: slowed to a hold. Braking from the hop's ~1.9 m/s peak at the law's damping
    # (2.5 1/s) takes ~1.5 s; from then the vehicle is held within the dead reckoning's drift
    tt, pos, vel = run.truth
    late = (tt > t_from + 2.5) & (tt < t_to)
    speed = np.linalg.norm(vel[1][late], axis=1)
    truth_drift = float(np.linalg.norm(pos[1][late] - ref[hold][-1], axis=1).max())
    assert speed.max() < 0.5, f"vehicle 1 at {speed.max():.2f} m/s during the hold"
    # dead reckoning error: IMU-only for 5 s; 1.0 m is what an accelerometer bias of the
    # mock's grade (PX4_NOTES: random walk 0.006 m/s^2/sqrt(Hz)) and a 0.5 deg attitude
    # error integrate to over 5 s (0.5 * 0.086 m/s^2 * 5^2 = 1.1 m)
    assert truth_drift < 1.2, f"vehicle 1 held {truth_drift:.2f} m from its frozen reference"
    std = c1["pos_std_m"]
    assert std[hold].max() > 2 * np.nanmedian(std[t < t_from]), "the EKF's uncertainty did not grow"
    # recovered: the estimate back within 0.5 m of the truth 2 s after the fixes return
    k_est = (t > t_to + 2.0) & (t < t_to + 20.0)
    k_tr = np.searchsorted(tt, t[k_est])
    est_err = np.linalg.norm(np.column_stack([c1["x_m"], c1["y_m"], c1["z_m"]])[k_est] - pos[1][k_tr], axis=1)
    assert est_err.max() < AT_TARGET_M + 0.3, f"estimate {est_err.max():.2f} m off after recovery"
    sep = assert_safe(run)
    bad = [b for b in flight.check_hops_at_rest(run.out, MISSION) if "hop 1" in b]
    assert not bad, bad
    _print("position dropout 5 s", min_separation_m=sep, max_speed_in_hold_m_s=float(speed.max()),
           hold_truth_drift_m=truth_drift, est_err_after_m=float(est_err.max()))


# ---------------------------------------------------------------------------- (e)
def test_vehicle_link_lost_3_s_failsafe_then_reengages_only_when_told(procs, tmp_path):
    """Vehicle 2's API link is cut both ways for 3 s of vehicle time from mission t = 4 s.
    The vehicle's offboard-loss failsafe (Hold) acts after COM_OF_LOSS_T; the link comes
    back and the companion does not take the vehicle back: it stays in Hold until the GCS
    switches it to OFFBOARD at mission t = 12 s; then the companion flies it again and
    both rest at their hop-1 targets."""
    t0 = mission_t0_sim_s()
    t_from, t_to, t_told = t0 + 4.0, t0 + 7.0, 12.0
    proxy, args, mock_args = vehicle_link_through_proxy(procs, tmp_path, 2, [f"drop=1,from={t_from},to={t_to}"])
    actions = [Action(t_told, lambda gcs: gcs[2].set_mode(MODE_OFFBOARD))]
    run, gcs = fly(tmp_path, companion_args=args, mock_args=(*mock_args, *HOLD_ON_LOSS), gcs_for=(2,), actions=actions)
    st = proxy.stats()["faults"][0]
    assert st["dropped"] > 0 and st["first_s"] == pytest.approx(t_from, abs=0.05), st
    lost = run.event_s("sysid 2: offboard lost")
    assert lost is not None, run.log[-2000:]
    # the last setpoint arrived before t_from (one tick), loss declared COM_OF_LOSS_T later
    assert t_from - TICK_S <= lost <= t_from + COM_OF_LOSS_T_S + 2 * TICK_S
    g = gcs[2]
    assert actions[0].done_at_sim_s is not None
    told_at = g.acked_at(176, actions[0].done_at_sim_s)
    between = [m for t, m, _ in g.modes if lost + 0.5 < t < told_at - 0.1]
    assert between and set(between) == {MODE_LOITER.name}, f"modes between loss and the GCS's switch: {set(between)}"
    # the link was back for (told_at - t_to) s of that: the companion had every chance to fight
    assert told_at - t_to > 3.0
    after = [m for t, m, _ in g.modes if t > told_at + 1.5]
    assert after and after[0] == MODE_OFFBOARD.name, g.modes[-8:]
    c2 = run.companion_csv(2)
    phases = c2["phase"]
    assert "yielded" in phases and phases.index("yielded") < len(phases) - 1
    t = c2["t_s"]
    yielded_t = t[[p == "yielded" for p in phases]]
    assert yielded_t.max() <= told_at + GCS_STAMP_S + 1.0 + TICK_S  # re-engaged at the next HEARTBEAT (1 Hz)
    sep = assert_safe(run)
    bad = [b for b in flight.check_hops_at_rest(run.out, MISSION) if "hop 1" in b]
    assert not bad, bad
    _print("vehicle link lost 3 s", min_separation_m=sep, offboard_lost_after_cut_s=lost - t_from,
           held_until_told_s=told_at - lost, yielded_ticks=len(yielded_t))


# ---------------------------------------------------------------------------- (f)
def test_gcs_switches_a_vehicle_out_of_offboard(tmp_path):
    """At mission t = 5 s the GCS switches vehicle 2 to Hold (AUTO.LOITER). Its companion
    yields: no mode request back, so the vehicle stays in Hold until the GCS lands it at
    t = 30 s; it keeps publishing its state, so vehicle 1 sees it fresh (not stale) and
    passes it at >= 1.5 m (late: a vehicle that does not give way takes longer to pass than
    the 16 s hop) and rests at its hop-1 target on time."""
    actions = [Action(5.0, lambda gcs: gcs[2].set_mode(MODE_LOITER)), Action(30.0, lambda gcs: gcs[2].set_mode(MODE_LAND))]
    run, gcs = fly(tmp_path, gcs_for=(2,), actions=actions)
    g = gcs[2]
    assert actions[0].done_at_sim_s is not None and actions[1].done_at_sim_s is not None
    t_hold = g.acked_at(176, actions[0].done_at_sim_s)
    t_land = g.acked_at(176, actions[1].done_at_sim_s)
    held = [m for t, m, _ in g.modes if t_hold + 1.5 < t < t_land]
    assert held and set(held) == {MODE_LOITER.name}, f"modes while the GCS held it: {set(held)}"
    landing = [m for t, m, _ in g.modes if t > t_land + 1.5]
    assert landing and landing[0] == MODE_LAND.name, landing[:3]
    assert MODE_OFFBOARD.name not in [m for t, m, _ in g.modes if t > t_hold + 1.5]  # never taken back
    assert "offboard lost" not in run.log  # the companion kept streaming while yielded
    c1 = run.companion_csv(1)
    during = (c1["t_s"] > t_hold + 1.5) & (c1["t_s"] < t_land)
    assert np.all(c1["stale_neighbours"][during] == 0), "vehicle 2 went stale while its companion yielded"
    c2 = run.companion_csv(2)
    assert "yielded" in c2["phase"]
    sep = assert_safe(run)
    _, pos, _ = run.truth
    assert pos[2][-1, 2] > -0.3, f"vehicle 2 still at {-pos[2][-1, 2]:.1f} m"
    bad = [b for b in flight.check_hops_at_rest(run.out, MISSION) if b.startswith("vehicle 1 hop 1")]
    assert not bad, bad
    _print("GCS takes a vehicle", min_separation_m=sep, hold_s=t_land - t_hold)


# ---------------------------------------------------------------------------- (g)
LINK_TIMEOUT_S = 5.0
"""The companion's link_timeout_s (companion.app.CompanionConfig): wall time without a vehicle
message before it reports the link lost."""


def test_vehicle_link_lost_20_s_companion_keeps_listening(procs, tmp_path):
    """Vehicle 2's API link is cut both ways for 20 s of vehicle time from mission t = 4 s,
    longer in wall time than the companion's 5 s link timeout (lockstep runs on with vehicle
    1's companion alone, at 0.5-3x real time here). The companion says the link is lost,
    once, and keeps listening: its process lives through the cut, it says when the vehicle
    is heard again, and it finds the vehicle in Hold (its offboard-loss failsafe) and yields;
    only the GCS's OFFBOARD at mission t = 28 s gives it the vehicle back, which it then
    flies to the end of the mission and lands. No contact, >= 1.5 m throughout."""
    t0 = mission_t0_sim_s()
    cut_s, t_told = 20.0, 28.0
    t_from, t_to = t0 + 4.0, t0 + 4.0 + cut_s
    proxy, args, mock_args = vehicle_link_through_proxy(procs, tmp_path, 2, [f"drop=1,from={t_from},to={t_to}"])
    actions = [Action(t_told, lambda gcs: gcs[2].set_mode(MODE_OFFBOARD))]
    run, gcs = fly(tmp_path, companion_args=args, mock_args=(*mock_args, *HOLD_ON_LOSS), gcs_for=(2,), actions=actions)
    st = proxy.stats()["faults"][0]
    # the window in vehicle time as asked for (the proxy's clock advances on arrival: a 20 ms tick)
    assert st["dropped"] > 0 and st["first_s"] == pytest.approx(t_from, abs=0.05), st
    assert st["last_s"] == pytest.approx(t_to, abs=0.05), st
    # the companion lived through it: exited 0 at the end of its mission (fly() already
    # asserts that no process died), and logged ticks again after the cut
    assert run.result.returncodes["companion 2"] == 0, run.result.returncodes  # type: ignore[attr-defined]
    log = (run.out / "companion_2.log").read_text(errors="replace")
    lost = re.findall(r"vehicle link LOST: no message for ([0-9.]+) s; listening", log)
    back = [float(x) for x in re.findall(r"vehicle link BACK after ([0-9.]+) s without a message", log)]
    assert len(lost) == 1 and len(back) == 1, log[-3000:]
    assert float(lost[0]) == LINK_TIMEOUT_S and back[0] > LINK_TIMEOUT_S
    c2 = run.companion_csv(2)
    t, phases = c2["t_s"], c2["phase"]
    assert np.any(t > t_to + 1.0), "no tick of companion 2 after the link came back"
    # the vehicle's failsafe had it (Hold) from the loss until the GCS's switch, never OFFBOARD
    lost_at = run.event_s("sysid 2: offboard lost")
    assert lost_at is not None and t_from - TICK_S <= lost_at <= t_from + COM_OF_LOSS_T_S + 2 * TICK_S, run.log[-2000:]
    g = gcs[2]
    assert actions[0].done_at_sim_s is not None
    told_at = g.acked_at(176, actions[0].done_at_sim_s)
    between = [m for tm, m, _ in g.modes if lost_at + 0.5 < tm < told_at - 0.1]
    assert between and set(between) == {MODE_LOITER.name}, f"modes between loss and the GCS's switch: {set(between)}"
    assert told_at - t_to > 2.0  # the link was back for that long: time to fight, and it did not
    after = [m for tm, m, _ in g.modes if tm > told_at + 1.5]
    assert after and after[0] == MODE_OFFBOARD.name, g.modes[-8:]
    back_rows = [p for tm, p in zip(t, phases) if t_to + 0.5 < tm < told_at - 0.1]
    assert back_rows and set(back_rows) == {"yielded"}, f"companion 2 between the return and the switch: {set(back_rows)}"
    flown = [p for tm, p in zip(t, phases) if tm > told_at + 1.5]
    assert flown and flown[0] != "yielded", flown[:3]
    sep = assert_safe(run)
    _, pos, _ = run.truth
    assert pos[2][-1, 2] > -0.3, f"vehicle 2 still at {-pos[2][-1, 2]:.1f} m: its companion did not land it"
    _print("vehicle link lost 20 s", min_separation_m=sep, silent_wall_s=back[0], held_until_told_s=told_at - lost_at,
           yielded_after_return_ticks=len(back_rows))


# ---------------------------------------------------------------------------- (h)
PX4_RTL_DEFAULTS = {"RTL_RETURN_ALT": 60.0, "RTL_MIN_DIST": 10.0, "RTL_CONE_ANG": 45.0, "NAV_ACC_RAD": 10.0,
                    "COM_DISARM_LAND": 2.0}
"""PX4's defaults (src/modules/navigator/rtl_params.yaml, navigator_params.yaml,
commander_params.yaml); the mock's NAV_ACC_RAD, RTL_RETURN_ALT and COM_DISARM_LAND are
the same (sitl_mock/px4/params.py); it has no RTL_MIN_DIST or RTL_CONE_ANG."""


def px4_return_altitude_m(dist_m: float, alt_now_m: float, p: dict[str, float] = PX4_RTL_DEFAULTS) -> float:
    """Height above home a multicopter returns at: PX4's RTL::computeReturnAltitude
    (src/modules/navigator/rtl.cpp) with home as the destination, heights above it."""
    if p["RTL_CONE_ANG"] <= 0:
        return max(alt_now_m, p["RTL_RETURN_ALT"])
    ret = p["RTL_RETURN_ALT"]
    if dist_m <= p["NAV_ACC_RAD"]:
        ret = 2.0 * dist_m
    else:
        if dist_m <= p["RTL_MIN_DIST"]:
            cone = math.radians(min(max(p["RTL_CONE_ANG"], 1.0), 89.0))
            ret = min(dist_m / math.tan(cone), ret)
        ret = max(ret, 2.0 * p["NAV_ACC_RAD"])
    return alt_now_m if ret < alt_now_m else min(ret, p["RTL_RETURN_ALT"])  # PX4's constrain(ret, now, max)


@dataclass
class DefaultLoss:
    run: Run
    gcs: "Gcs"
    dropped_s: float
    lost_s: float
    t: np.ndarray
    pos: np.ndarray  # vehicle 2, truth NED [m]
    armed: np.ndarray
    landed: np.ndarray
    home: np.ndarray  # where vehicle 2 armed (PX4 sets home there)


@pytest.fixture(scope="module")
def default_loss(tmp_path_factory) -> DefaultLoss:
    """Headon_2 with the mock's default parameters (no COM_OBL_RC_ACT override): companion
    2 SIGKILLed at mission t = 4 s, the run followed to 150 s after mission t = 0 (past
    vehicle 1's landing and its companion's exit) so the failsafe is seen to its end."""
    tmp = tmp_path_factory.mktemp("default_loss")
    run, gcs = fly(tmp, gcs_for=(2,), kill=(2, 4.0), duration_s=mission_t0_sim_s() + 150.0, run_to_limit=True)
    dropped, lost = run.event_s("lockstep client of sysid 2 dropped"), run.event_s("sysid 2: offboard lost")
    assert dropped is not None and lost is not None, run.log[-2000:]
    with (run.out / "truth.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["sysid"] == "2"]
    t = np.array([float(r["t_s"]) for r in rows])
    pos = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in rows])
    armed = np.array([r["armed"] == "1" for r in rows])
    landed = np.array([r["landed"] == "1" for r in rows])
    home = pos[int(np.argmax(armed))]
    return DefaultLoss(run, gcs[2], dropped, lost, t, pos, armed, landed, home)


def test_default_offboard_loss_returns_home_and_lands_as_px4(default_loss):
    """PX4's default offboard-loss action, no RC: COM_OBL_RC_ACT 0 (Position) cannot run
    without manual control, nor can Altitude or Stabilized, so the manual-control-loss action
    NAV_RCL_ACT (default 2, Return) is taken (failsafe.cpp checkModeFallback and
    manualControlLossFallbackAction), at once (a mode fallback allows user takeover
    ``Always``, so COM_FAIL_ACT_T's Hold delay does not apply: framework.cpp checkFailsafe).
    From truth and the vehicle's own mode: AUTO.RTL within COM_OF_LOSS_T of the companion's
    last setpoint and never another mode while armed; landed within 1 m of where it armed
    (home; the mock's position controller settles within decimetres, 1 m is PX4's landing
    accuracy without precision landing, NAV_ACC_RAD aside); disarmed COM_DISARM_LAND after
    touchdown; vehicle 1 never within 1.5 m of it and no contact."""
    d = default_loss
    assert 0.0 <= d.lost_s - d.dropped_s <= COM_OF_LOSS_T_S + TICK_S
    after = [m for tm, m, armed in d.gcs.modes if tm > d.lost_s + 1.0 and armed]
    assert after and set(after) == {MODE_RTL.name}, sorted(set(after))
    assert d.landed[-1] and not d.armed[-1], "vehicle 2 not landed and disarmed at the end of the run"
    touchdown = d.t[int(np.argmax(d.landed & (d.t > d.lost_s)))]
    disarmed = d.t[int(np.argmax(~d.armed & (d.t > d.lost_s)))]
    assert 0.0 <= disarmed - touchdown <= PX4_RTL_DEFAULTS["COM_DISARM_LAND"] + 1.0  # the land detector's stages
    off_home = float(np.linalg.norm(d.pos[-1, :2] - d.home[:2]))
    assert off_home < 1.0, f"vehicle 2 landed {off_home:.2f} m from home"
    sep = assert_safe(d.run)
    _print("default offboard loss (RTL)", offboard_lost_after_kill_s=d.lost_s - d.dropped_s, landed_off_home_m=off_home,
           min_separation_m=sep, peak_alt_m=float(-d.pos[d.t > d.lost_s, 2].min()))


def test_default_offboard_loss_returns_at_px4s_cone_altitude(default_loss):
    """The height of the return, from truth: PX4 climbs in place to
    ``px4_return_altitude_m(distance to home, height now)`` at the moment of RTL and returns
    at it (never lower than where it was). Vehicle 2 is killed a few metres into its first
    hop, so home is within NAV_ACC_RAD: PX4's return height is max(now, 2 x distance), 10-20 m,
    not 60 m. Tolerance 1 m: the position controller's overshoot of a 3 m/s climb
    (MPC_Z_V_AUTO_UP) is decimetres."""
    d = default_loss
    k = int(np.searchsorted(d.t, d.lost_s))
    dist = float(np.linalg.norm(d.pos[k, :2] - d.home[:2]))
    alt_now = float(d.home[2] - d.pos[k, 2])
    expected = px4_return_altitude_m(dist, alt_now)
    peak = float((d.home[2] - d.pos[k:, 2]).max())
    _print("RTL return height", distance_to_home_m=dist, height_at_loss_m=alt_now, px4_return_height_m=expected,
           peak_height_m=peak)
    assert abs(peak - expected) <= 1.0, f"returned at {peak:.1f} m above home; PX4 would at {expected:.1f} m"

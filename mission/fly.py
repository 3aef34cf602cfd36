"""Fly a mission in SITL: sitl-mock + one companion per vehicle as real processes (lockstep).

``fly_sitl(FlyOptions(...)) -> FlyResult`` starts ``sitl-mock --mission FILE`` (vehicles
parked on the ground under their start poses, lockstep held until every companion answers),
uploads the mission over the GCS link with ``mission upload``, starts ``companion
--connect udpin:127.0.0.1:PORT --sysid S --mission FILE --log-dir OUT`` per vehicle (each
downloads its own schedule from its vehicle; the companions agree on t = 0 over the
swarm bus), and waits, bounded in wall time, until every companion has exited (each lands
its vehicle at the end of its schedule) or the mock's sim-time limit ends the run.
Everything stops cleanly on return, on Ctrl-C and when a process dies (named, with its
last lines). ``kill_at_sim_s`` kills one companion at a sim time (the fault tests);
``run_to_limit`` goes on to the mock's sim-time limit after every companion has exited (to
watch a vehicle's failsafe to its end). With ``signing_key`` every process reads the key
from a descriptor it inherits (companion.link.signing.InheritedKey): no key file exists,
so none survives a SIGKILL of the runner. A run's companions exit after
COMPANION_GIVE_UP_S without their vehicle, so a run whose runner was killed ends by itself.

Only loopback addresses; every loop is bounded in count and wall time.
"""

from __future__ import annotations

import math
import os
import random
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from mission.sitl import script_command

START_MARGIN_S = 12.0
"""Sim time for the companions to connect, download their schedules, arm and settle [s]."""
LANDING_MARGIN_S = 40.0
"""Sim time after the schedule's end for the final descents and landings [s]."""
TAKEOFF_SPEED_M_S = 1.5
"""The companions' mean climb speed to their start poses (companion.config.MissionFlightConfig)."""
UPLOAD_WAIT_S = 120.0
"""Wall time the upload waits for the vehicles' heartbeats: the mock's first start after its
kernels changed compiles them (numba), which took over 20 s here on a loaded machine; a
mock already compiled answers within a second, so the wait costs nothing then."""
COMPANION_GIVE_UP_S = 120.0
"""Wall time without a vehicle message after which a companion of a run exits
(``companion --exit-on-link-loss-s``). A field companion never gives up; here the mock is
the run's own process, and a run whose runner was killed must still end by itself: the
mock at its sim-time limit, then its companions this long after. Far above any link fault
a test injects (a cut of 20 s of sim time lasts under a minute of wall time here)."""


class FlyError(Exception):
    """The run could not be set up or a process failed."""


@dataclass(frozen=True)
class FlyOptions:
    mission_file: Path
    out_dir: Path
    seed: int = 1
    noise: str = "on"
    gp: str | None = None  # None: the mission's switch_on_s
    camera: bool = True
    duration_s: float | None = None  # sim time limit; None = schedule end + margin
    wall_limit_s: float = 1800.0
    companion_args: dict[int, list[str]] = field(default_factory=dict)  # extra args per sysid
    mock_args: tuple[str, ...] = ()
    kill_at_sim_s: tuple[int, float] | None = None  # (sysid, sim time)
    sync_refit: bool = True
    start: str = "operator"  # "operator": t0 given to every companion and the mock; "agree": over the swarm bus
    utc_epoch_s: int | None = None  # the mock's simulated UTC at sim time 0 (None: now, whole seconds)
    clock: str = "lockstep"  # or "realtime"
    signing_key_file: Path | None = None  # MAVLink 2 signing of every link: each process reads this file
    signing_key: object | None = None
    """A companion.link.signing.SigningKey for every link instead of a file: the processes
    read it from an inherited descriptor (InheritedKey), so no key file exists at any time."""
    run_to_limit: bool = False  # go on to the mock's sim-time limit after every companion has exited


@dataclass
class FlyResult:
    returncodes: dict[str, int | None]
    truth_csv: Path
    wall_time_s: float
    mock_summary: str
    out_dir: Path
    died: list[str] = field(default_factory=list)


def consecutive_free_ports(n: int, attempts: int = 200) -> int:
    """A base port with ``n`` consecutive UDP ports free on 127.0.0.1 right now."""
    rng = random.Random()
    for _ in range(attempts):
        base = rng.randrange(20000, 60000 - n)
        socks = []
        try:
            for p in range(base, base + n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", p))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise FlyError(f"no {n} consecutive free UDP ports found")


class _Proc:
    def __init__(self, name: str, args: list[str], log: Path, pass_fds: tuple[int, ...] = ()) -> None:
        self.name, self.log_path = name, log
        self._f = log.open("wb")
        self.p = subprocess.Popen(args, stdout=self._f, stderr=subprocess.STDOUT, start_new_session=True,
                                  env={**os.environ, "PYTHONUNBUFFERED": "1"}, pass_fds=pass_fds)

    def tail(self, n: int = 8) -> str:
        lines = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(lines[-n:])

    def stop(self, grace_s: float = 5.0) -> None:
        if self.p.poll() is None:
            try:
                os.killpg(self.p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                self.p.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.p.wait(timeout=5)
        self._f.close()


def fly_sitl(opt: FlyOptions, progress: Callable[[dict], None] | None = None) -> FlyResult:
    if opt.signing_key is None:
        return _fly_sitl(opt, progress, None, ())
    from companion.link.signing import InheritedKey

    with InheritedKey(opt.signing_key) as key:  # type: ignore[arg-type]
        return _fly_sitl(opt, progress, key.path, key.pass_fds)


def _fly_sitl(opt: FlyOptions, progress: Callable[[dict], None] | None, key_path: Path | None,
              pass_fds: tuple[int, ...]) -> FlyResult:
    from mission.model import load_mission

    mission = load_mission(opt.mission_file)
    out = opt.out_dir
    out.mkdir(parents=True, exist_ok=True)
    n = len(mission.vehicles)
    api = consecutive_free_ports(n)
    gcs = consecutive_free_ports(1)
    bus = consecutive_free_ports(1)
    end = max((v.hops[-1].arrive_s + v.hops[-1].hold_s) for v in mission.vehicles if v.hops)
    truth = out / "truth.csv"
    epoch = opt.utc_epoch_s if opt.utc_epoch_s is not None else int(time.time())
    # operator start: late enough for every vehicle to arm and climb to its start pose
    highest = max(-v.start_ned[2] for v in mission.vehicles)
    t0_sim = math.ceil(START_MARGIN_S + highest / TAKEOFF_SPEED_M_S)
    duration = opt.duration_s if opt.duration_s is not None else t0_sim + end + LANDING_MARGIN_S
    timing = ["--utc-epoch", str(epoch)]
    if opt.start == "operator":
        timing += ["--mission-start-s", str(t0_sim)]
    starts = []
    for v in sorted(mission.vehicles, key=lambda v: v.sysid):
        x, y, _ = v.start_ned
        starts.append(f"--start-ned={x:.3f},{y:.3f},0,{v.start_yaw_deg:.2f}")  # '=': values may start with '-' 
    clock = ["--clock", "lockstep", "--lockstep-wait-clients", str(n)] if opt.clock == "lockstep" else ["--clock", "realtime"]
    key_path = key_path or opt.signing_key_file
    signing = [] if key_path is None else ["--signing-key", str(key_path)]
    mock_cmd = [*script_command("sitl-mock"), "--mission", str(opt.mission_file), *clock, "--seed", str(opt.seed), "--noise", opt.noise,
                "--api-port-base", str(api), "--api-local-port-base", "0", "--gcs-port", str(gcs),
                "--gcs-local-port-base", "0", "--truth-log", str(truth), "--duration-s", f"{duration:g}",
                *starts, *timing, *signing, *opt.mock_args]
    procs: dict[str, _Proc] = {}
    t_wall0 = time.monotonic()
    died: list[str] = []
    try:
        procs["sitl-mock"] = _Proc("sitl-mock", mock_cmd, out / "sitl-mock.log", pass_fds)
        time.sleep(0.5)
        up = subprocess.run([*script_command("mission"), "upload", str(opt.mission_file), "--connect",
                             f"udpin:127.0.0.1:{gcs}", "--wait-s", f"{UPLOAD_WAIT_S:g}", *signing], capture_output=True,
                            text=True, timeout=UPLOAD_WAIT_S + 120.0, pass_fds=pass_fds)
        (out / "upload.log").write_text(up.stdout + up.stderr)
        if up.returncode != 0:
            raise FlyError(f"mission upload failed (exit {up.returncode}): {(up.stdout + up.stderr).strip()[-500:]}")
        for v in sorted(mission.vehicles, key=lambda v: v.sysid):
            s = v.sysid
            args = [*script_command("companion"), "--connect", f"udpin:127.0.0.1:{api + s - 1}", "--sysid", str(s),
                    "--mission", str(opt.mission_file), "--swarm", f"mcast:239.255.76.67:{bus}",
                    "--log-dir", str(out), "--plain", "--exit-on-link-loss-s", f"{COMPANION_GIVE_UP_S:g}", *signing]
            if opt.gp is not None:
                args += ["--gp", opt.gp]
            if not opt.camera:
                args.append("--no-camera-term")
            if opt.sync_refit:
                args.append("--gp-sync-refit")
            if opt.start == "operator":
                args += ["--start-utc", str(epoch + t0_sim)]
            args += opt.companion_args.get(s, [])
            procs[f"companion {s}"] = _Proc(f"companion {s}", args, out / f"companion_{s}.log", pass_fds)
        killed = False
        follower = TruthFollower(truth)
        deadline = t_wall0 + opt.wall_limit_s
        mock = procs["sitl-mock"].p
        while time.monotonic() < deadline:
            if mock.poll() is not None:
                break
            comps = [p for k, p in procs.items() if k.startswith("companion")]
            for p in comps:
                rc = p.p.poll()
                if rc not in (None, 0) and p.name not in died and not (opt.kill_at_sim_s and p.name == f"companion {opt.kill_at_sim_s[0]}"):
                    died.append(p.name)
            if died:
                break
            if all(p.p.poll() is not None for p in comps) and not opt.run_to_limit:
                break
            follower.poll()
            sim_t = follower.sim_t
            if opt.kill_at_sim_s is not None and not killed and sim_t is not None and sim_t >= opt.kill_at_sim_s[1]:
                victim = procs[f"companion {opt.kill_at_sim_s[0]}"]
                os.killpg(victim.p.pid, signal.SIGKILL)
                killed = True
            if progress is not None:
                progress({"sim_t": sim_t, "wall_s": time.monotonic() - t_wall0, "in_air": follower.in_air,
                          "min_sep_m": follower.min_sep_m, "duration_s": duration,
                          "companions": sum(p.p.poll() is None for p in comps)})
            time.sleep(0.2)
        else:
            died.append("wall-time limit")
    finally:
        for k in list(procs):
            if k != "sitl-mock":
                procs[k].stop()
        if "sitl-mock" in procs:
            procs["sitl-mock"].stop()
    wall = time.monotonic() - t_wall0
    summary = procs["sitl-mock"].tail(2) if "sitl-mock" in procs else ""
    result = FlyResult({k: p.p.returncode for k, p in procs.items()}, truth, wall, summary, out, died)
    for name in died:
        if name in procs:
            sys.stderr.write(f"{name} exited with {procs[name].p.returncode}; its last lines:\n{procs[name].tail()}\n")
    return result


class TruthFollower:
    """Reads the truth log as the mock writes it: vehicles in the air, minimum separation so far."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._pos = 0
        self._rest = ""
        self._t: float | None = None
        self._rows: dict[int, tuple[float, float, float, bool]] = {}
        self.min_sep_m = float("inf")
        self.in_air = 0
        self.sim_t = 0.0

    def poll(self) -> None:
        if not self.path.exists():
            return
        with self.path.open() as f:
            f.seek(self._pos)
            chunk = f.read(4_000_000)
            self._pos = f.tell()
        lines = (self._rest + chunk).split("\n")
        self._rest = lines.pop()
        for line in lines:
            parts = line.split(",")
            if len(parts) < 18 or parts[0] == "t_s":
                continue
            try:
                t, sid = float(parts[0]), int(parts[1])
                x, y, z = float(parts[2]), float(parts[3]), float(parts[4])
                landed = parts[17] == "1"
            except ValueError:
                continue
            if self._t is not None and t != self._t:
                self._close_sample()
            self._t = t
            self._rows[sid] = (x, y, z, landed)
        self.sim_t = self._t or 0.0

    def _close_sample(self) -> None:
        pts = list(self._rows.values())
        self.in_air = sum(not p[3] for p in pts)
        for i in range(len(pts)):
            for j in range(i + 1, len(pts)):
                d = ((pts[i][0] - pts[j][0]) ** 2 + (pts[i][1] - pts[j][1]) ** 2 + (pts[i][2] - pts[j][2]) ** 2) ** 0.5
                if d < self.min_sep_m:
                    self.min_sep_m = d

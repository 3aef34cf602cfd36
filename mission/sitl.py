"""Fly in SITL: start sitl-mock and companions as real processes, collect logs, summarize.

    python -m mission.sitl hover [--altitude-m 5] [--hold-s 20] [--noise on|off] [--out DIR]

The hover job is the walking skeleton's main job: one vehicle, lockstep clock, the
companion takes off to the target height, holds, lands; the summary comes from the mock's
truth log (what really happened), not from the companion's belief.
"""

from __future__ import annotations

import argparse
import csv
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np


def free_udp_ports(count: int) -> list[int]:
    """Ports the OS reports free on 127.0.0.1 right now (held open together so they differ)."""
    socks = []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def script_command(name: str) -> list[str]:
    """Console script ``name`` of the running environment, else its ``python -m`` form."""
    exe = Path(sys.executable).parent / name
    if exe.exists():
        return [str(exe)]
    module = {"sitl-mock": "sitl_mock.cli", "companion": "companion.cli", "mission": "mission.cli"}[name]
    return [sys.executable, "-m", module]


def _pump(proc: subprocess.Popen, prefix: str, sink) -> None:  # type: ignore[no-untyped-def]
    assert proc.stdout is not None
    for raw in proc.stdout:
        line = raw.decode(errors="replace").rstrip()
        sink.write(f"[{prefix}] {line}\n")
        sink.flush()


class ProcessGroup:
    """Real child processes, each in its own session, all stopped on exit."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []
        self.threads: list[threading.Thread] = []

    def start(self, name: str, args: list[str], prefix: str, sink) -> subprocess.Popen:  # type: ignore[no-untyped-def]
        proc = subprocess.Popen(
            [*script_command(name), *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"}, start_new_session=True,
        )
        th = threading.Thread(target=_pump, args=(proc, prefix, sink), daemon=True)
        th.start()
        self.procs.append(proc)
        self.threads.append(th)
        return proc

    def stop(self, grace_s: float = 5.0) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        for p in self.procs:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)
        for th in self.threads:
            th.join(timeout=2)


def hold_start_s(companion_csv: Path) -> float | None:
    """Vehicle time of the companion's first hold tick (its take-off leg done), if any."""
    with companion_csv.open() as f:
        for r in csv.DictReader(f):
            if r["phase"] == "mission":
                return float(r["t_s"])
    return None


def summarize_hover(truth_csv: Path, companion_csv: Path, altitude_m: float, hold_s: float) -> dict[str, float]:
    """Metrics from the truth log over the hold: from the companion's end of take-off (not
    from the vehicle's first entry into a band) for ``hold_s`` of sim time."""
    with truth_csv.open() as f:
        rows = [r for r in csv.DictReader(f) if int(r["sysid"]) == 1]
    if not rows:
        raise RuntimeError(f"truth log {truth_csv} has no rows for vehicle 1")
    t = np.array([float(r["t_s"]) for r in rows])
    alt = -np.array([float(r["z_m"]) for r in rows])
    out: dict[str, float] = {"sim_time_s": float(t[-1]), "max_altitude_m": float(alt.max())}
    t0 = hold_start_s(companion_csv)
    if t0 is not None:
        win = (t >= t0) & (t <= t0 + hold_s)
        err = alt[win] - altitude_m
        out.update(
            hold_from_s=float(t0), hold_window_s=float(t[win][-1] - t0),
            hold_rms_error_m=float(np.sqrt(np.mean(err**2))), hold_max_error_m=float(np.max(np.abs(err))),
        )
    return out


def run_hover(altitude_m: float, hold_s: float, noise: str, out_dir: Path, seed: int, wall_limit_s: float) -> int:
    out_dir.mkdir(parents=True, exist_ok=True)
    api, gcs = free_udp_ports(2)
    truth = out_dir / "truth.csv"
    duration = altitude_m / 1.0 + hold_s + 20.0
    group = ProcessGroup()
    sink = sys.stdout
    try:
        mock = group.start("sitl-mock", [
            "--vehicles", "1", "--clock", "lockstep", "--noise", noise, "--seed", str(seed),
            "--lockstep-wait-clients", "1",  # sim time waits for the companion (a cold start imports for seconds)
            "--api-port-base", str(api), "--api-local-port-base", "0", "--gcs-port", str(gcs),
            "--gcs-local-port-base", "0", "--truth-log", str(truth), "--duration-s", f"{duration:g}",
            # whole seconds: the companion's start proposal (a whole UTC second) then falls on the
            # same sim instant every run, so a seed reproduces the flight
            "--utc-epoch", str(int(time.time())),
        ], "sitl-mock", sink)
        comp = group.start("companion", [
            "--connect", f"udpin:127.0.0.1:{api}", "--altitude-m", f"{altitude_m:g}",
            "--hold-s", f"{hold_s + 5:g}", "--log-csv", str(out_dir / "companion.csv"),
            "--tlog", str(out_dir / "companion.tlog"),
            # a first start of the mock compiles its numba kernels (tens of seconds on a loaded
            # machine, cached afterwards): wait for its heartbeat longer than the field default
            "--heartbeat-timeout-s", "120",
            # the run ends when the mock's --duration-s does: its silence is the end, not a
            # radio loss to wait out as a field companion would
            "--exit-on-link-loss-s", "3",
        ], "companion", sink)
        deadline = time.monotonic() + wall_limit_s
        while time.monotonic() < deadline and mock.poll() is None:
            time.sleep(0.2)
        if mock.poll() is None:
            print(f"hover: the simulation did not finish within {wall_limit_s:g} s wall time", file=sys.stderr)
            return 1
        comp.wait(timeout=10)
    except KeyboardInterrupt:
        print("hover: interrupted", file=sys.stderr)
        return 130
    finally:
        group.stop()
    if mock.returncode != 0:
        print(f"hover: sitl-mock exited with {mock.returncode}", file=sys.stderr)
        return 1
    s = summarize_hover(truth, out_dir / "companion.csv", altitude_m, hold_s)
    print(f"\nhover summary (from the mock's truth log {truth}):")
    for k, v in s.items():
        print(f"  {k:20s} {v:8.3f}")
    ok = s.get("hold_window_s", 0.0) >= hold_s - 0.05 and s.get("hold_max_error_m", 1e9) <= (0.3 if noise == "off" else 0.5)
    print("  result               " + ("PASS" if ok else "FAIL"))
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mission.sitl", description="fly a job in SITL (sitl-mock + companions)")
    sub = p.add_subparsers(dest="job", required=True)
    h = sub.add_parser("hover", help="one UAV: take off, hover at --altitude-m for --hold-s, land")
    h.add_argument("--altitude-m", type=float, default=5.0)
    h.add_argument("--hold-s", type=float, default=20.0)
    h.add_argument("--noise", choices=("on", "off"), default="on", help="the paper's sensor noise (default on)")
    h.add_argument("--seed", type=int, default=1)
    h.add_argument("--out", type=Path, default=Path("out/hover"))
    h.add_argument("--wall-limit-s", type=float, default=300.0)
    args = p.parse_args(argv)
    return run_hover(args.altitude_m, args.hold_s, args.noise, args.out, args.seed, args.wall_limit_s)


if __name__ == "__main__":
    sys.exit(main())

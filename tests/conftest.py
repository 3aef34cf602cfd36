"""Shared fixtures: free loopback ports and real subprocesses cleaned up even on failure."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

import pytest

from mission.sitl import free_udp_ports as _free_udp_ports
from mission.sitl import script_command

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def free_udp_ports() -> Callable[[int], list[int]]:
    return _free_udp_ports


class Procs:
    """Starts real processes in their own process group; stops them all at teardown."""

    def __init__(self, tmp_path: Path) -> None:
        self._procs: list[tuple[subprocess.Popen, Path, Path]] = []
        self._tmp = tmp_path

    def start(self, script: str, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen:
        idx = len(self._procs)
        out = self._tmp / f"{idx}-{script}.stdout"
        err = self._tmp / f"{idx}-{script}.stderr"
        full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        with out.open("wb") as out_f, err.open("wb") as err_f:  # the child keeps its own copies
            proc = subprocess.Popen(
                [*script_command(script), *args],
                stdout=out_f,
                stderr=err_f,
                cwd=REPO,
                env=full_env,
                start_new_session=True,
            )
        self._procs.append((proc, out, err))
        return proc

    def output(self, proc: subprocess.Popen) -> tuple[str, str]:
        for p, out, err in self._procs:
            if p is proc:
                return out.read_text(errors="replace"), err.read_text(errors="replace")
        raise KeyError(proc)

    def run(self, script: str, *args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
        """Run a command to completion (bounded), capturing its output."""
        return subprocess.run(
            [*script_command(script), *args], capture_output=True, text=True, cwd=REPO, timeout=timeout_s
        )

    def stop_all(self, grace_s: float = 3.0) -> None:
        for proc, _, _ in self._procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        for proc, _, _ in self._procs:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                proc.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=5)


@pytest.fixture
def procs(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Procs]:
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            for proc, out, err in p._procs:
                sys.stderr.write(f"\n--- {proc.args} rc={proc.returncode}\n")
                sys.stderr.write(out.read_text(errors="replace")[-3000:])
                sys.stderr.write(err.read_text(errors="replace")[-3000:])


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):  # type: ignore[no-untyped-def]
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@contextmanager
def _mavsdk_autopilot(port: int, timeout_s: float = 15.0) -> Iterator[object]:
    """MAVSDK's native library as a GCS listening on UDP ``port`` (udpin, as with PX4 SITL):
    yields the discovered autopilot System; the library instance is destroyed on exit."""
    from mavsdk import ComponentType, Configuration, Mavsdk

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = sdk.first_autopilot(timeout_s)
        assert system is not None, f"MAVSDK did not discover an autopilot on UDP {port} within {timeout_s:g} s"
        yield system
    finally:
        sdk.destroy()


@pytest.fixture
def mavsdk_autopilot() -> Callable[..., object]:
    """``with mavsdk_autopilot(port) as system:`` — a real MAVSDK client on a vehicle's port."""
    return _mavsdk_autopilot

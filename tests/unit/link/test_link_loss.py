"""The companion's pump when its vehicle falls silent: report once, keep listening, report the return.

``companion.app.Pump`` against a fake vehicle link (no sockets): ``recv`` returns what a
script says for each wall-time window, the pump's own clock is the real monotonic one,
kept short (link timeout 0.1-0.3 s). The real-process version, a vehicle link cut for
20 s of flight, is tests/integration/test_faults.py (g).
"""

from __future__ import annotations

import os
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mav  # noqa: E402

from companion.app import EXIT_NO_VEHICLE, EXIT_OK, CompanionConfig, Pump  # noqa: E402
from companion.config import FlightConfig  # noqa: E402
from companion.link.vehicle_link import LinkCounters  # noqa: E402
from companion.link.wire import MODE_LOITER  # noqa: E402


def heartbeat() -> mav.MAVLink_heartbeat_message:
    return mav.MAVLink_heartbeat_message(type=2, autopilot=12, base_mode=1 | 128, custom_mode=MODE_LOITER.custom_mode,
                                         system_status=4, mavlink_version=3)


class FakeLink:
    """A vehicle link that is silent except in the wall-time windows ``talk`` [(from, to)]
    (seconds since it was made), where each ``recv`` returns a HEARTBEAT."""

    sysid = 1

    def __init__(self, talk: list[tuple[float, float]]) -> None:
        self.t0 = time.monotonic()
        self.talk = talk
        self.counters = LinkCounters()
        self.heartbeats_sent = 0
        self.recv_calls = 0

    def send_heartbeat(self) -> None:
        self.heartbeats_sent += 1

    def recv(self, timeout_s: float):  # type: ignore[no-untyped-def]
        self.recv_calls += 1
        now = time.monotonic() - self.t0
        if any(a <= now < b for a, b in self.talk):
            return heartbeat()
        if timeout_s > 0:
            time.sleep(timeout_s)
        return None


class FakeCompanion:
    def __init__(self, cfg: CompanionConfig) -> None:
        self.cfg = cfg
        self.lines: list[str] = []
        self.stop_event = threading.Event()
        self.on_status = None

    def report(self, line: str) -> None:
        self.lines.append(line)


def run_pump(cfg: CompanionConfig, link: FakeLink, stop_after_s: float | None) -> tuple[int, list[str], float, int]:
    """Run the pump; returns its exit code, its lines, its wall time and how many times it
    polled the link after the stop request (-1 without one)."""
    comp = FakeCompanion(cfg)
    polls_at_stop = [-1]

    def stop() -> None:
        polls_at_stop[0] = link.recv_calls
        comp.stop_event.set()

    if stop_after_s is not None:
        threading.Timer(stop_after_s, stop).start()
    t0 = time.monotonic()
    code = Pump(comp, link, None, None, None, 0.5, FlightConfig()).run()  # type: ignore[arg-type]
    wall = time.monotonic() - t0
    return code, comp.lines, wall, (link.recv_calls - polls_at_stop[0] if polls_at_stop[0] >= 0 else -1)


def test_silent_vehicle_is_reported_once_and_the_pump_keeps_listening_until_stopped():
    """Silent for 1 s with a 0.1 s timeout: one LOST line, still listening (heartbeats out
    at 1 Hz, recv polled) until the stop request, which ends it at once (no agent yet)."""
    link = FakeLink(talk=[])
    code, lines, wall, polls_after_stop = run_pump(CompanionConfig(link_timeout_s=0.1), link, stop_after_s=1.0)
    assert code == EXIT_OK
    lost = [ln for ln in lines if "vehicle link LOST" in ln]
    assert len(lost) == 1 and "listening" in lost[0], lines
    assert not any("BACK" in ln for ln in lines)
    # it kept polling: recv(0.05) about 20 times in 1 s (at least 10 on a loaded machine)
    assert link.recv_calls >= 10 and link.heartbeats_sent >= 1
    assert wall >= 1.0  # it did not return before the stop request
    # ... and returned at once after it: at most the poll already under way, counted, not timed
    assert 0 <= polls_after_stop <= 1
    assert any("lost 1 time(s)" in ln and "still lost" in ln for ln in lines), lines


def test_vehicle_heard_again_is_reported_back_and_a_second_loss_again():
    """Talk 0-0.2 s, silent 0.2-0.8 s, talk 0.8-1.0 s, silent after: LOST, BACK, LOST, each
    once per loss; BACK gives the silence, at least the timeout."""
    link = FakeLink(talk=[(0.0, 0.2), (0.8, 1.0)])
    code, lines, _, _ = run_pump(CompanionConfig(link_timeout_s=0.2), link, stop_after_s=1.6)
    assert code == EXIT_OK
    kinds = [("LOST" if "LOST" in ln else "BACK") for ln in lines if "vehicle link LOST" in ln or "vehicle link BACK" in ln]
    assert kinds == ["LOST", "BACK", "LOST"], lines
    back = next(ln for ln in lines if "vehicle link BACK" in ln)
    silent = float(back.split("after ")[1].split(" s")[0])
    assert 0.2 <= silent <= 0.8 + 0.2, back  # 0.6 s of silence, give or take a 50 ms poll and load


def test_exit_on_link_loss_restores_giving_up():
    """``exit_on_link_loss_s`` (``--exit-on-link-loss-s``): exit 3 after that long, without a stop request."""
    link = FakeLink(talk=[])
    code, lines, wall, _ = run_pump(CompanionConfig(link_timeout_s=0.1, exit_on_link_loss_s=0.3), link, stop_after_s=None)
    assert code == EXIT_NO_VEHICLE
    assert wall >= 0.3  # not before the limit
    # ... and on the first poll past it: each poll waits >= 0.05 s, so at most 0.3 / 0.05 = 6
    # polls fit before the limit and the 7th sees it passed (counted, not timed)
    assert link.recv_calls <= 7
    assert any("exiting after 0.3 s" in ln for ln in lines) and any("companion exiting" in ln for ln in lines), lines

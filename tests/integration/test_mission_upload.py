"""`mission upload` / `mission download` against the real ``sitl-mock`` over UDP on 127.0.0.1.

Reference for what the vehicles must hold: ``mission.items.mission_items`` of the same
file (the encoding is tested on its own in tests/unit/mission/test_items.py); equality
is on the wire (float32 params, degE7). The lossy case puts a seeded UDP relay that
drops and reorders datagrams between the vehicles' GCS link and the CLI; with 15 % loss
each way a round trip fails with p = 1 - 0.85^2 = 0.28, and with 20 retries of 100 ms
a step fails only with p = 0.28^21 < 1e-11, so the upload must succeed; a relay that cuts the vehicle off mid-upload must make the
CLI fail naming the vehicle and the item, and leave the previous mission intact.
"""

from __future__ import annotations

import select
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink2

from mission.items import mission_items
from mission.messages import MissionItemInt, items_wire_equal
from mission.model import load_mission

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "missions" / "aerial_filming.yaml"
HEADON = REPO / "missions" / "headon_2.yaml"


def start_mock(procs, free_udp_ports, mission: Path, gcs_port: int | None = None) -> tuple[int, int]:
    api, gcs = free_udp_ports(2)
    gcs = gcs_port or gcs
    procs.start("sitl-mock", "--mission", str(mission), "--duration-s", "600", "--noise", "off",
                "--api-port-base", str(api), "--api-local-port-base", "0",
                "--gcs-port", str(gcs), "--gcs-local-port-base", "0")
    return api, gcs


def read_saved(path: Path) -> list[MissionItemInt]:
    doc = yaml.safe_load(path.read_text())
    return [MissionItemInt(**row) for row in doc["items"]]


def download(procs, port: int, sysid: int, out: Path) -> list[MissionItemInt]:
    r = procs.run("mission", "download", "--connect", f"udpin:127.0.0.1:{port}", "--vehicle", str(sysid),
                  "--out", str(out), "--retry-timeout-s", "0.25", "--retries", "10", "--wait-s", "30", timeout_s=60)
    assert r.returncode == 0, r.stderr
    return read_saved(out)


def test_upload_paper_mission_to_seven_vehicles(procs, free_udp_ports, tmp_path):
    _, gcs = start_mock(procs, free_udp_ports, PAPER)
    r = procs.run("mission", "upload", str(PAPER), "--connect", f"udpin:127.0.0.1:{gcs}", "--wait-s", "30",
                  timeout_s=120)
    assert r.returncode == 0, r.stderr
    assert [ln for ln in r.stdout.splitlines() if "verified by download" in ln] == [
        f"vehicle {s}: uploaded 43 items, verified by download" for s in range(1, 8)]
    m = load_mission(PAPER)
    for sysid in (1, 7):                     # an independent download per vehicle
        assert items_wire_equal(download(procs, gcs, sysid, tmp_path / f"v{sysid}.yaml"), mission_items(m, sysid))
    r = procs.run("mission", "download", "--connect", f"udpin:127.0.0.1:{gcs}", "--vehicle", "4", "--mission",
                  str(PAPER), "--out", str(tmp_path / "v4.yaml"), "--wait-s", "30", timeout_s=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "vehicle 4 holds its schedule of mission 'aerial_filming' (21 hops)"


def test_download_without_out_prints_what_the_vehicle_holds(procs, free_udp_ports):
    """`mission download --vehicle N` with no --out: stdout is the saved-download YAML
    (sysid and the MISSION_ITEM_INT fields) of exactly what vehicle N holds, nothing else."""
    _, gcs = start_mock(procs, free_udp_ports, HEADON)
    r = procs.run("mission", "upload", str(HEADON), "--connect", f"udpin:127.0.0.1:{gcs}", "--wait-s", "30",
                  timeout_s=60)
    assert r.returncode == 0, r.stderr
    r = procs.run("mission", "download", "--connect", f"udpin:127.0.0.1:{gcs}", "--vehicle", "2", "--wait-s", "30",
                  timeout_s=60)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    doc = yaml.safe_load(r.stdout)
    assert set(doc) == {"sysid", "items"} and doc["sysid"] == 2
    printed = [MissionItemInt(**row) for row in doc["items"]]
    want = mission_items(load_mission(HEADON), 2)
    assert len(printed) == len(want) and items_wire_equal(printed, want)
    assert not items_wire_equal(printed, mission_items(load_mission(HEADON), 1))   # vehicle 2's own items


def test_upload_without_vehicle_fails_in_one_line(procs, free_udp_ports):
    (port,) = free_udp_ports(1)
    r = procs.run("mission", "upload", str(HEADON), "--connect", f"udpin:127.0.0.1:{port}", "--wait-s", "1",
                  timeout_s=60)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        f"mission: vehicle 1, 2 not heard on udpin:127.0.0.1:{port} within 1 s; is sitl-mock (or the vehicle) "
        "running and sending there?"]


class Relay:
    """UDP relay between the vehicles' GCS link (they send to ``vehicle_port``) and a GCS at ``gcs_port``.

    ``drop(direction, msg_types, rng) -> bool`` decides per datagram ('down' = vehicle -> GCS);
    ``reorder`` is the probability that a datagram is held back and sent after the next one.
    """

    def __init__(self, vehicle_port: int, gcs_port: int, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.drop = lambda direction, types, rng: False
        self.reorder = 0.0
        self.gcs_addr = ("127.0.0.1", gcs_port)
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.a.bind(("127.0.0.1", vehicle_port))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.b.bind(("127.0.0.1", 0))
        self.vehicles: set[tuple[str, int]] = set()
        self.parser = mavlink2.MAVLink(None)
        self.counts = {"down": 0, "up": 0, "dropped": 0}
        self._held: dict[str, bytes | None] = {"down": None, "up": None}
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _types(self, data: bytes) -> list[str]:
        try:
            return [m.get_type() for m in (self.parser.parse_buffer(data) or [])]
        except Exception:   # noqa: BLE001 - a datagram the test parser cannot read is just forwarded
            return []

    def _send(self, direction: str, data: bytes) -> None:
        if direction == "down":
            self.b.sendto(data, self.gcs_addr)
        else:
            for addr in list(self.vehicles):
                self.a.sendto(data, addr)

    def _forward(self, direction: str, data: bytes) -> None:
        self.counts[direction] += 1
        if self.drop(direction, self._types(data), self.rng):
            self.counts["dropped"] += 1
            return
        held = self._held[direction]
        if held is None and self.rng.random() < self.reorder:
            self._held[direction] = data              # goes out after the next one
            return
        self._send(direction, data)
        if held is not None:
            self._held[direction] = None
            self._send(direction, held)

    def _run(self) -> None:
        deadline = time.monotonic() + 600.0           # bounded even if stop() is never called
        while not self._stop.is_set() and time.monotonic() < deadline:
            ready, _, _ = select.select([self.a, self.b], [], [], 0.05)
            for s in ready:
                data, addr = s.recvfrom(65535)
                with self._lock:
                    if s is self.a:
                        self.vehicles.add(addr)
                        self._forward("down", data)
                    else:
                        self._forward("up", data)

    def heal(self) -> None:
        """A clean link from now on; datagrams held back for reordering are dropped, not
        released later (a stale MISSION_ACK of a finished process would otherwise reach
        the vehicle in the middle of the next transfer)."""
        with self._lock:
            self.drop = lambda direction, types, rng: False
            self.reorder = 0.0
            self._held = {"down": None, "up": None}
        time.sleep(0.2)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.a.close()
        self.b.close()


@pytest.fixture
def relayed(procs, free_udp_ports):
    vehicle_side, gcs_side = free_udp_ports(2)
    relay = Relay(vehicle_side, gcs_side, seed=7)
    start_mock(procs, free_udp_ports, HEADON, gcs_port=vehicle_side)
    try:
        yield relay, gcs_side
    finally:
        relay.stop()


def upload(procs, port: int, path: Path, retry_s: float = 0.25, retries: int = 10):
    return procs.run("mission", "upload", str(path), "--connect", f"udpin:127.0.0.1:{port}", "--vehicle", "1",
                     "--retry-timeout-s", str(retry_s), "--retries", str(retries), "--wait-s", "30", timeout_s=120)


def test_upload_through_lossy_reordering_relay(procs, relayed, tmp_path):
    relay, port = relayed
    relay.drop = lambda direction, types, rng: bool(rng.random() < 0.15)
    relay.reorder = 0.2
    r = upload(procs, port, PAPER, retry_s=0.1, retries=20)
    assert r.returncode == 0, r.stderr
    assert "vehicle 1: uploaded 43 items, verified by download" in r.stdout
    assert relay.counts["dropped"] > 10                 # the relay really lost traffic
    relay.heal()
    assert items_wire_equal(download(procs, port, 1, tmp_path / "v1.yaml"), mission_items(load_mission(PAPER), 1))


def test_cut_link_mid_upload_fails_clearly_and_keeps_old_mission(procs, relayed, tmp_path):
    relay, port = relayed
    r = upload(procs, port, HEADON)
    assert r.returncode == 0, r.stderr
    old = mission_items(load_mission(HEADON), 1)
    requests = {"n": 0}

    def cut(direction, types, rng):
        if direction == "down" and "MISSION_REQUEST_INT" in types:
            requests["n"] += 1
            return requests["n"] > 6                    # the vehicle is heard asking for 6 items, then never
        return False
    relay.drop = cut
    r = upload(procs, port, PAPER)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("mission upload: vehicle 1: upload failed at item 5 of 43: Timeout: "
                               "no MISSION_REQUEST_INT for item 6 after item 5 after 10 retries")
    assert lines[0].endswith("the vehicle keeps its previous mission")
    relay.heal()
    assert items_wire_equal(download(procs, port, 1, tmp_path / "after.yaml"), old)


def test_companion_downloads_its_schedule_on_the_api_link(procs, free_udp_ports):
    """As the companion will: its own identity (vehicle sysid, compid 191) on the vehicle's
    API link, the protocol state machine over pymavlink, items decoded into the schedule."""
    from mission.protocol import PX4_TIMING
    from mission.transfer import download_schedule, open_gcs, wait_vehicles

    api, gcs = start_mock(procs, free_udp_ports, HEADON)
    r = procs.run("mission", "upload", str(HEADON), "--connect", f"udpin:127.0.0.1:{gcs}", "--wait-s", "30",
                  timeout_s=60)
    assert r.returncode == 0, r.stderr
    conn = open_gcs(f"udpin:127.0.0.1:{api}", sysid=1, compid=191)     # vehicle 1's API link
    try:
        assert wait_vehicles(conn, {1}, timeout_s=30) == {1}
        sched = download_schedule(conn, 1, load_mission(HEADON).origin, PX4_TIMING)
    finally:
        conn.close()
    want = load_mission(HEADON).vehicle(1)
    assert len(sched.hops) == len(want.hops) == 2
    for a, b in zip(want.hops, sched.hops):
        assert (b.depart_s, b.arrive_s, b.hold_s) == (a.depart_s, a.arrive_s, a.hold_s)
        assert max(abs(x - y) for x, y in zip(a.target.pos_ned_m, b.target.pos_ned_m)) < 0.01   # degE7

"""Interop with a real client: MAVSDK's native library (mavsdk 4.x wheel, mission_raw plugin).

Both ways through the real ``sitl-mock``: a mission written by ``mission upload`` (GCS
link) reads back identically through MAVSDK's download on the vehicle's API link, and
one written by MAVSDK reads back identically through ``mission download``. Identical
means every MISSION_ITEM_INT field, floats at float32 (what the wire carries), so
nothing but the wire format can round.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.mission_raw.mission_raw import MissionItem as SdkItem

from mission.items import mission_items
from mission.messages import MissionItemInt, f32, items_wire_equal
from mission.model import load_mission

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

REPO = Path(__file__).resolve().parents[2]
FIELDS = tuple(MissionItemInt.__dataclass_fields__)
DISCOVERY_TIMEOUT_S = 15.0


def from_sdk(item: SdkItem) -> MissionItemInt:
    return MissionItemInt(**{f: getattr(item, f) for f in FIELDS})


def to_sdk(item: MissionItemInt) -> SdkItem:
    return SdkItem(**{f: (f32(getattr(item, f)) if isinstance(getattr(item, f), float) else int(getattr(item, f)))
                      for f in FIELDS})


@pytest.fixture
def world(procs, free_udp_ports, mavsdk_autopilot):
    """(MAVSDK MissionRaw on vehicle 1's API link, GCS port) of a fresh 2-vehicle mock."""
    api, gcs = free_udp_ports(2)
    procs.start("sitl-mock", "--mission", str(REPO / "missions" / "headon_2.yaml"), "--duration-s", "600",
                "--noise", "off", "--api-port-base", str(api), "--api-local-port-base", "0",
                "--gcs-port", str(gcs), "--gcs-local-port-base", "0")
    with mavsdk_autopilot(api, DISCOVERY_TIMEOUT_S) as system:
        yield MissionRaw(system), gcs


def test_mission_upload_reads_back_identically_through_mavsdk(procs, world):
    raw, gcs = world
    path = REPO / "missions" / "aerial_filming.yaml"        # vehicle 1's 43 paper items
    r = procs.run("mission", "upload", str(path), "--connect", f"udpin:127.0.0.1:{gcs}", "--vehicle", "1",
                  "--wait-s", "30", timeout_s=60)
    assert r.returncode == 0, r.stderr
    got = [from_sdk(i) for i in raw.download_mission()]
    assert items_wire_equal(got, mission_items(load_mission(path), 1))


def test_mavsdk_upload_reads_back_identically_through_mission_download(procs, world, tmp_path):
    raw, gcs = world
    items = mission_items(load_mission(REPO / "missions" / "aerial_filming.yaml"), 7)   # takeoff and landing
    raw.upload_mission([to_sdk(i) for i in items])
    out = tmp_path / "v1.yaml"
    r = procs.run("mission", "download", "--connect", f"udpin:127.0.0.1:{gcs}", "--vehicle", "1", "--out",
                  str(out), "--wait-s", "30", timeout_s=60)
    assert r.returncode == 0, r.stderr
    doc = yaml.safe_load(out.read_text())
    assert doc["sysid"] == 1
    assert items_wire_equal([MissionItemInt(**row) for row in doc["items"]], items)

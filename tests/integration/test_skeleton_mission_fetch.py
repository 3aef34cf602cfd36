"""The companion reads its schedule from its own vehicle over the onboard link.

Real processes: sitl-mock with the 2-vehicle head-on mission world, `mission upload`
over the GCS link, then a companion per vehicle on its API port. Reference: the mission
file itself (the downloaded schedule must match the file's entry for that sysid).
"""

from __future__ import annotations

import signal
import time

import pytest

pytestmark = pytest.mark.integration

MISSION = "missions/headon_2.yaml"


def wait_for(procs, proc, text: str, wall_s: float) -> str:
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        out, err = procs.output(proc)
        if text in out or proc.poll() is not None:
            return out + err
        time.sleep(0.1)
    return "".join(procs.output(proc))


def start_world(procs, free_udp_ports, *world_args: str) -> tuple[int, int]:
    api, gcs = free_udp_ports(2)
    procs.start(
        "sitl-mock", *world_args, "--noise", "off", "--duration-s", "300",
        "--api-port-base", str(api), "--api-local-port-base", "0",
        "--gcs-port", str(gcs), "--gcs-local-port-base", "0",
    )
    return api, gcs


def test_companion_downloads_its_uploaded_mission(procs, free_udp_ports):
    api, gcs = start_world(procs, free_udp_ports, "--mission", MISSION)
    up = procs.run("mission", "upload", MISSION, "--connect", f"udpin:127.0.0.1:{gcs}", timeout_s=60)
    assert up.returncode == 0, up.stdout + up.stderr
    for sysid in (1, 2):
        comp = procs.start("companion", "--connect", f"udpin:127.0.0.1:{api + sysid - 1}",
                           "--sysid", str(sysid), "--mission", MISSION)
        text = wait_for(procs, comp, "mission:", 30.0)
        assert f"downloaded from vehicle {sysid}" in text and f"matches {MISSION}" in text, text
        comp.send_signal(signal.SIGINT)
        assert comp.wait(timeout=15) == 0
        assert "Traceback" not in procs.output(comp)[1]


def test_vehicle_without_mission_is_one_clear_line(procs, free_udp_ports):
    api, _ = start_world(procs, free_udp_ports, "--vehicles", "1")
    r = procs.run("companion", "--connect", f"udpin:127.0.0.1:{api}", "--mission", MISSION, timeout_s=60)
    assert r.returncode == 1
    assert r.stderr.strip() == f"companion: vehicle 1 holds no mission; upload one first: mission upload {MISSION}"

"""SYSTEM_TIME of the real ``sitl-mock`` process, read with pymavlink over UDP.

References: MAVLink SYSTEM_TIME (#2) and PX4's 1 Hz SYSTEM_TIME stream on the onboard
and normal (GCS) links (PX4_NOTES "Streams"); DESIGN §2: one simulated UTC for every
vehicle of the world, time_unix_usec = utc epoch + sim time and time_boot_ms = the
vehicle's sim time, advancing with sim time in lockstep, not with the wall clock. The
epoch is read back from the describe() line the mock prints at start. All comparisons
are exact integers (sim time moves in whole 20 ms ticks). The default epoch (wall-clock
UTC at start) is checked in test_mock_mission_world.py.
"""

from __future__ import annotations

import re
import select
import socket
import time
from decimal import Decimal

import pytest
from pymavlink.dialects.v20 import common as mav2

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

EPOCH_TEXT = "1700000000.5"
EPOCH_US = 1_700_000_000_500_000
CLIENT_DELAY_S = 0.03
"""The lockstep client answers each 20 ms tick after this much wall time, so sim time runs
slower than the wall clock (at most 20/30 of it). The mock holds sim time at 0 until the
client registered (--lockstep-wait-clients 1), resending the t = 0 streams meanwhile."""
PORT_ARGS = ("--api-local-port-base", "0", "--gcs-local-port-base", "0")
EPOCH_RE = re.compile(r"utc epoch (-?\d+\.\d{6}) s")


def _sock(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    return s


def test_system_time_on_every_link_follows_sim_time_in_lockstep(procs, free_udp_ports):
    api, gcs = free_udp_ports(2)
    # vehicle 2's API link sends to api + 1 (not reserved by free_udp_ports; a taken port fails the bind)
    socks = {("api", 1): _sock(api), ("api", 2): _sock(api + 1), ("gcs", 0): _sock(gcs)}
    mock = procs.start("sitl-mock", "--vehicles", "2", "--clock", "lockstep", "--lockstep-timeout-s", "5",
                       "--lockstep-wait-clients", "1",
                       "--duration-s", "2.1", "--utc-epoch", EPOCH_TEXT, "--noise", "off",
                       "--api-port-base", str(api), "--gcs-port", str(gcs), *PORT_ARGS)
    parsers = {key: mav2.MAVLink(None, srcSystem=1, srcComponent=191) for key in socks}
    for p in parsers.values():
        p.robust_parsing = True
    seen: list[tuple[str, int, int, int, float]] = []  # link, sysid, time_boot_ms, time_unix_usec, wall
    answered = 0
    end = time.monotonic() + 90.0
    try:
        while time.monotonic() < end:
            running = mock.poll() is None
            ready, _, _ = select.select(list(socks.values()), [], [], 0.5 if running else 0.0)
            if not ready and not running:
                break  # the mock finished and every datagram it sent was read
            for key, s in socks.items():
                if s not in ready:
                    continue
                data, addr = s.recvfrom(65535)
                for msg in parsers[key].parse_buffer(data) or []:
                    mtype = msg.get_type()
                    if mtype == "SYSTEM_TIME":
                        seen.append((key[0], msg.get_srcSystem(), msg.time_boot_ms, msg.time_unix_usec,
                                     time.monotonic()))
                    elif mtype == "ATTITUDE_QUATERNION" and key == ("api", 1):
                        if msg.time_boot_ms > 0:  # registered: the mock now waits for each answer
                            time.sleep(CLIENT_DELAY_S)
                        reply = mav2.MAVLink_set_attitude_target_message(
                            msg.time_boot_ms, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0)
                        s.sendto(reply.pack(parsers[key]), addr)
                        answered += 1
        mock.wait(timeout=20)
    finally:
        for s in socks.values():
            s.close()
    out, err = procs.output(mock)
    assert mock.returncode == 0, err
    (epoch_text,) = EPOCH_RE.findall(out.splitlines()[0])
    assert int(Decimal(epoch_text) * 1_000_000) == EPOCH_US
    assert answered >= 90  # the client held the clock for most of the run

    for link in ("api", "gcs"):
        for sysid in (1, 2):
            got = [(b, u) for lk, sid, b, u, _ in seen if lk == link and sid == sysid]
            boots = [b for b, _ in got]
            assert boots == sorted(boots), (link, sysid, boots)
            # the start-up hold resends the t = 0 streams, and every stream is sent once more
            # on the first tick after it (the runner restarts the schedules); then 1 Hz
            assert set(b for b in boots if b < 1000) <= {0, 20}, (link, sysid, boots)
            assert [b for b in boots if b >= 1000] == [1000, 2000], (link, sysid, boots)
            assert all(u == EPOCH_US + 1000 * b for b, u in got), (link, sysid, got)
    # one UTC for the whole world: both vehicles say the same UTC at the same boot time
    per_boot = {}
    for _, _, b, u, _ in seen:
        per_boot.setdefault(b, set()).add(u)
    assert all(len(us) == 1 for us in per_boot.values())
    # lockstep held sim time below wall time, and the UTC kept to sim time
    v1 = {b: (u, wall) for lk, sid, b, u, wall in seen if lk == "api" and sid == 1 and b > 0}
    (u1, w1), (u2, w2) = v1[1000], v1[2000]
    assert u2 - u1 == 1_000_000
    assert w2 - w1 >= 1.0 * CLIENT_DELAY_S / 0.020  # >= 1.5 s of wall time for 1 s of sim


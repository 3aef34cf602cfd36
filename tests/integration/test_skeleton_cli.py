"""Bad input to the companion gives one clear line and a non-zero exit, never a traceback."""

import pytest

pytestmark = pytest.mark.integration


def test_wrong_connection_string(procs):
    r = procs.run("companion", "--connect", "udpin:0.0.0.0", timeout_s=30)
    assert r.returncode == 2
    assert "invalid connection string 'udpin:0.0.0.0'" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_unreachable_vehicle(procs, free_udp_ports):
    (port,) = free_udp_ports(1)
    r = procs.run("companion", "--connect", f"udpin:127.0.0.1:{port}", "--heartbeat-timeout-s", "1.5", timeout_s=30)
    assert r.returncode == 3
    assert "no heartbeat from a vehicle within 1.5 s" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_port_in_use_is_one_line(procs, free_udp_ports):
    import socket

    (port,) = free_udp_ports(1)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    try:
        r = procs.run("companion", "--connect", f"udpin:127.0.0.1:{port}", "--heartbeat-timeout-s", "1", timeout_s=30)
    finally:
        s.close()
    assert r.returncode != 0
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1

"""MAVProxy, a real ground station, against the real ``sitl-mock`` process on the GCS link.

MAVProxy fetches parameters over MAVLink FTP first (``@PARAM/param.pck``) and falls back to
the parameter protocol only after a NAK, or after ten unanswered retries ending in "FTP:
request timed out". PX4 runs an FTP server (mavlink_ftp.cpp), so a real PX4 answers; the
mock answers every FTP request with a NAK (sitl_mock.px4.ftp_server). The test reads
MAVProxy's console output: it must report every parameter of the vehicle ("Received N
parameters", N from the mock's own parameter table), with no FTP timeout and no alarm
that is not real (a fence breach: no fence is configured).

Bounds: the fallback after a NAK is immediate, so 20 s of wall time is ample (MAVProxy's
own ten FTP retries would take longer than the parameter fetch itself); the output is
polled every 0.1 s, at most 200 times.
"""

from __future__ import annotations

import re
import time

import pytest

from sitl_mock.px4.param_server import ParamServer

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::ResourceWarning")]

FETCH_WALL_S = 20.0
FALSE_ALARMS = ("FTP: request timed out", "fence breach", "ftp open failed", "timed out")


def test_mavproxy_fetches_all_parameters_without_ftp_timeout(procs, free_udp_ports, tmp_path):
    gcs, api = free_udp_ports(2)
    procs.start("sitl-mock", "--vehicles", "1", "--noise", "off", "--duration-s", "120",
                "--api-port-base", str(api), "--api-local-port-base", "0",
                "--gcs-port", str(gcs), "--gcs-local-port-base", "0")
    mavproxy = procs.start("mavproxy.py", f"--master=udpin:127.0.0.1:{gcs}", "--non-interactive",
                           f"--state-basedir={tmp_path}", f"--logfile={tmp_path / 'mavproxy.tlog'}")
    n_params = ParamServer(sysid=1, compid=1).count
    received = None
    out = ""
    deadline = time.monotonic() + FETCH_WALL_S
    for _ in range(int(FETCH_WALL_S / 0.1)):
        out, _ = procs.output(mavproxy)
        received = re.search(r"Received (\d+) parameters", out)
        if received or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert received is not None, f"MAVProxy fetched no parameters within {FETCH_WALL_S} s:\n{out}"
    assert int(received.group(1)) == n_params, out
    for alarm in FALSE_ALARMS:
        assert alarm not in out, f"MAVProxy said {alarm!r}:\n{out}"

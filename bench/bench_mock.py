"""Real-time factor of the sitl-mock world: physics + flight control + sensors + MAVLink.

Two figures per vehicle count (1 and 7 vehicles hovering at 5 m in AUTO.LOITER):
- ``world``: the full Sim loop (physics, flight control, noisy samples, telemetry encoded
  and sent over UDP to a sink, truth log) with no clock waiting (--speed very large);
- ``lockstep``: the same with ``--clock lockstep`` and one lockstep client per vehicle in
  a second process (answers every ATTITUDE_QUATERNION with a SET_ATTITUDE_TARGET stamped
  with its time_boot_ms, parsing with pymavlink), i.e. what a swarm run pays for the clock.

Run: python bench/bench_mock.py [--sim-s 20] [--vehicles 1 7]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import socket
import tempfile
import time
from pathlib import Path

from companion.link.wire import MODE_LOITER, MODE_TAKEOFF
from sitl_mock.cli import parse_args
from sitl_mock.runner import Sim


def _free_ports(k: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(k)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def _client(ports: list[int], stop_after_s: float, ready: "mp.Event") -> None:  # type: ignore[name-defined]
    """Lockstep clients for every vehicle: answer each ATTITUDE_QUATERNION once."""
    import select

    from pymavlink.dialects.v20 import common as mav2

    socks, mavs = [], []
    for i, port in enumerate(ports):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.setblocking(False)
        socks.append(s)
        m = mav2.MAVLink(None, srcSystem=i + 1, srcComponent=191)
        m.robust_parsing = True
        mavs.append(m)
    ready.set()
    end = time.monotonic() + stop_after_s
    while time.monotonic() < end:
        r, _, _ = select.select(socks, [], [], 0.5)
        for s in r:
            i = socks.index(s)
            try:
                data, addr = s.recvfrom(65535)
            except BlockingIOError:
                continue
            for msg in mavs[i].parse_buffer(data) or []:
                if msg.get_type() == "ATTITUDE_QUATERNION":
                    sp = mav2.MAVLink_set_attitude_target_message(
                        msg.time_boot_ms, i + 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5)
                    s.sendto(sp.pack(mavs[i]), addr)


def _hovering_sim(n: int, lockstep: bool, ports: list[int], gcs: int, truth: Path) -> Sim:
    args = ["--vehicles", str(n), "--api-port-base", str(ports[0]), "--api-local-port-base", "0",
            "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth),
            "--param", "MIS_TAKEOFF_ALT=5.0"]
    args += ["--clock", "lockstep"] if lockstep else ["--speed", "1e9"]
    sim = Sim(parse_args(args))
    return sim


def _run(sim: Sim, sim_s: float) -> tuple[float, float]:
    """(sim/wall, sim/CPU of this process) over ``sim_s`` of sim time."""
    end_us = sim.world.t_us + int(sim_s * 1e6)
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(lambda: sim.world.t_us >= end_us)
    return sim_s / (time.perf_counter() - t0), sim_s / (time.process_time() - c0)


def bench(n: int, sim_s: float, lockstep: bool) -> tuple[float, float]:
    """Real-time factor for n vehicles hovering (after a takeoff that is not timed)."""
    ports = _free_ports(n + 1)
    api, gcs = ports[:n], ports[n]
    api = list(range(api[0], api[0] + n)) if n == 1 else api
    with tempfile.TemporaryDirectory() as tmp:
        # fresh consecutive ports for the api base
        base = _free_ports(1)[0]
        api = [base + i for i in range(n)]
        sim = _hovering_sim(n, False, api, gcs, Path(tmp) / "truth.csv")
        t = 0.0
        for ap in sim.autopilots:
            ap.update(t, _view(sim, sim.autopilots.index(ap)))
            assert ap.arm(t), ap.arming_check(t)
            ap._request_mode(MODE_TAKEOFF, t)  # noqa: SLF001 - bench drives the commander directly
        _run(sim, 8.0)  # take off to 5 m (untimed; also compiles any JIT kernels)
        for ap in sim.autopilots:
            assert ap.mode == MODE_LOITER, ap.mode
        proc = None
        if lockstep:
            sim.cfg = type(sim.cfg)(**{**sim.cfg.__dict__, "clock": "lockstep"})
            ready = mp.Event()
            proc = mp.Process(target=_client, args=(api, sim_s * 10 + 30, ready), daemon=True)
            proc.start()
            ready.wait(10)
            _run(sim, 1.0)  # clients register
        rtf = _run(sim, sim_s)
        if lockstep:
            waiting = sum(sim.lockstep.is_active(i) for i in range(n))
            assert waiting == n, f"only {waiting}/{n} lockstep clients active"
        if proc is not None:
            proc.terminate()
            proc.join(5)
        sim.close()
    return rtf


def _view(sim: Sim, i: int):  # type: ignore[no-untyped-def]
    from sitl_mock.autopilot import VehicleView

    s = sim.world.states
    return VehicleView(s.pos_ned_m[i], s.vel_ned_m_s[i], s.quat_wxyz[i], 0.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sim-s", type=float, default=20.0)
    p.add_argument("--vehicles", type=int, nargs="+", default=[1, 7])
    a = p.parse_args()
    print("real-time factor = sim time / wall time (and / CPU time of the mock process; "
          "the CPU figure does not depend on other load on the machine)")
    for n in a.vehicles:
        free = bench(n, a.sim_s, lockstep=False)
        lock = bench(n, a.sim_s, lockstep=True)
        print(f"{n} vehicle(s) hovering, {a.sim_s:g} s sim: "
              f"world {free[0]:5.1f}x wall ({free[1]:5.1f}x CPU); "
              f"lockstep with {n} client(s) {lock[0]:5.1f}x wall ({lock[1]:5.1f}x CPU)")


if __name__ == "__main__":
    main()

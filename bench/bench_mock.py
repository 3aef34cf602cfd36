"""Real-time factor of the sitl-mock world: physics + flight control + sensors + MAVLink.

Two figures per vehicle count (1 and 7 vehicles hovering at 5 m in AUTO.LOITER):
- ``world``: the full Sim loop (physics, flight control, noisy samples, telemetry encoded
  and sent over UDP to a sink, truth log) with no clock waiting (--speed very large);
- ``lockstep``: the same with ``--clock lockstep`` and one lockstep client per vehicle in
  a second process (answers every ATTITUDE_QUATERNION with a SET_ATTITUDE_TARGET stamped
  with its time_boot_ms), i.e. what a swarm run pays for the clock. The default client reads
  only the ATTITUDE_QUATERNION stamp (message id and CRC checked) with struct; ``--client
  pymavlink`` parses every message with pymavlink (a generic, slower client). Printed
  with it: the share of wall time the mock spends waiting for the clients' answers, and
  how much of that it is blocked in select (the rest is decoding and handling them): a
  small blocked share means the mock, not the client, sets the pace.

``--breakdown``: instead, where one tick's CPU goes (no clients, the tick's stages called
one by one as ``Sim.run`` calls them, this process's CPU clock): the commanders, the world
tick (flight control, physics, contacts), the truth log row, the samples (sensor models,
geodetic conversion, setpoints) and the streams (building, framing and sending both
links' messages).

Run: python bench/bench_mock.py [--sim-s 20] [--vehicles 1 7] [--client fast|pymavlink|both]
[--world-only] [--breakdown]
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
from sitl_mock.io.runner import Sim


def _free_ports(k: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(k)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


_ATT_Q_ID = 31  # ATTITUDE_QUATERNION
_ATT_Q_CRC_EXTRA = 246


def _last_att_q_ms(data: bytes) -> int | None:
    """time_boot_ms of the last ATTITUDE_QUATERNION frame in a datagram (CRC checked), else None.

    Walks the MAVLink 2 frames by their header lengths; only the frame whose message id is
    ATTITUDE_QUATERNION is checked and read (its time_boot_ms is the first payload field)."""
    import struct

    from sitl_mock.io.link import crc_mcrf4xx

    i, n, found = 0, len(data), None
    while i + 12 <= n and data[i] == 0xFD:
        plen = data[i + 1]
        end = i + 12 + plen + (13 if data[i + 2] & 1 else 0)
        msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
        if msgid == _ATT_Q_ID and end <= n:
            body = data[i + 1 : i + 10 + plen]
            crc = struct.unpack_from("<H", data, i + 10 + plen)[0]
            if crc == crc_mcrf4xx(body + bytes((_ATT_Q_CRC_EXTRA,))):
                payload = data[i + 10 : i + 10 + plen] + bytes(max(0, 4 - plen))
                found = struct.unpack_from("<I", payload)[0]
        i = end
    return found


def _client(ports: list[int], stop_after_s: float, ready: "mp.Event", fast: bool) -> None:  # type: ignore[name-defined]
    """Lockstep clients for every vehicle: answer each ATTITUDE_QUATERNION once.

    ``fast``: read only the ATTITUDE_QUATERNION stamp with struct (:func:`_last_att_q_ms`)
    and encode the reply with the mock's encoder (byte-identical to pymavlink, tested);
    otherwise parse every message of every datagram with pymavlink as a generic client."""
    import select

    from pymavlink.dialects.v20 import common as mav2

    from sitl_mock.io.link import encode_frame

    assert mav2.MAVLink_attitude_quaternion_message.crc_extra == _ATT_Q_CRC_EXTRA
    socks, mavs = [], []
    for i, port in enumerate(ports):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.setblocking(False)
        socks.append(s)
        m = mav2.MAVLink(None, srcSystem=i + 1, srcComponent=191)
        m.robust_parsing = True
        mavs.append(m)
    index = {s.fileno(): i for i, s in enumerate(socks)}
    ready.set()
    end = time.monotonic() + stop_after_s

    def answer(i: int, s: socket.socket, ms: int, addr: tuple) -> None:
        sp = mav2.MAVLink_set_attitude_target_message(ms, i + 1, 1, 7, [1.0, 0.0, 0.0, 0.0],
                                                      0.0, 0.0, 0.0, 0.5)
        mav = mavs[i]
        frame = encode_frame(sp, mav.seq, i + 1, 191) if fast else sp.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        s.sendto(frame, addr)

    while time.monotonic() < end:
        r, _, _ = select.select(socks, [], [], 0.5)
        for s in r:
            i = index[s.fileno()]
            while True:
                try:
                    data, addr = s.recvfrom(65535)
                except BlockingIOError:
                    break
                if fast:
                    ms = _last_att_q_ms(data)
                    if ms is not None:
                        answer(i, s, ms, addr)
                    continue
                for msg in mavs[i].parse_buffer(data) or []:
                    if msg.get_type() == "ATTITUDE_QUATERNION":
                        answer(i, s, msg.time_boot_ms, addr)


def _hovering_sim(n: int, lockstep: bool, ports: list[int], gcs: int, truth: Path) -> Sim:
    args = ["--vehicles", str(n), "--api-port-base", str(ports[0]), "--api-local-port-base", "0",
            "--gcs-port", str(gcs), "--gcs-local-port-base", "0", "--truth-log", str(truth),
            "--param", "MIS_TAKEOFF_ALT=5.0"]
    args += ["--clock", "lockstep"] if lockstep else ["--speed", "1e9"]
    sim = Sim(parse_args(args))
    return sim


def _run(sim: Sim, sim_s: float) -> dict[str, float]:
    """Figures over ``sim_s`` of sim time: sim/wall, sim/CPU of this process, and the share
    of wall time the mock spent waiting for lockstep clients."""
    end_us = sim.world.t_us + int(sim_s * 1e6)
    w0, b0 = sim.lockstep_wait_s, sim.blocked_s
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(lambda: sim.world.t_us >= end_us)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    wait = sim.lockstep_wait_s - w0
    return {"wall": sim_s / wall, "cpu": sim_s / cpu, "wait": wait / wall,
            "blocked": (sim.blocked_s - b0) / wall}


def _airborne_sim(n: int, tmp: Path) -> tuple[Sim, list[int]]:
    """n vehicles armed, taken off and hovering at 5 m (untimed; also compiles any JIT
    kernels), and their API ports (consecutive from a free base)."""
    gcs = _free_ports(1)[0]
    base = _free_ports(1)[0]
    api = [base + i for i in range(n)]
    sim = _hovering_sim(n, False, api, gcs, tmp / "truth.csv")
    for i, ap in enumerate(sim.autopilots):
        ap.update(0.0, _view(sim, i))
        assert ap.arm(0.0), ap.arming_check(0.0)
        ap._request_mode(MODE_TAKEOFF, 0.0)  # noqa: SLF001 - bench drives the commander directly
    _run(sim, 8.0)
    return sim, api


def bench(n: int, sim_s: float, lockstep: bool, fast_client: bool = True) -> dict[str, float]:
    """Real-time factor for n vehicles hovering (after a takeoff that is not timed)."""
    with tempfile.TemporaryDirectory() as tmp:
        sim, api = _airborne_sim(n, Path(tmp))
        for ap in sim.autopilots:
            assert ap.mode == MODE_LOITER, ap.mode
        proc = None
        if lockstep:
            sim.cfg = type(sim.cfg)(**{**sim.cfg.__dict__, "clock": "lockstep"})
            ready = mp.Event()
            proc = mp.Process(target=_client, args=(api, sim_s * 10 + 30, ready, fast_client),
                              daemon=True)
            proc.start()
            ready.wait(10)
            _run(sim, 1.0)  # clients register
        out = _run(sim, sim_s)
        if lockstep:
            waiting = sum(sim.lockstep.is_active(i) for i in range(n))
            assert waiting == n, f"only {waiting}/{n} lockstep clients active"
            assert sim.lockstep.drops == 0, f"{sim.lockstep.drops} lockstep drops"
        if proc is not None:
            proc.terminate()
            proc.join(5)
        sim.close()
    return out


def breakdown(n: int, ticks: int) -> dict[str, float]:
    """CPU per tick [us] of each stage of Sim.run's tick, n vehicles hovering, no clients."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        sim, _ = _airborne_sim(n, Path(tmp))
        stages = ("commanders", "world tick", "truth log", "samples", "streams")
        cpu = dict.fromkeys(stages, 0.0)
        clock = time.process_time
        world = sim.world
        for _ in range(ticks):
            t0 = clock()
            cmds = sim._update_autopilots()  # noqa: SLF001 - the tick's stages one by one
            t1 = clock()
            world.tick(cmds, np.array([a.landed for a in sim.autopilots]))
            t2 = clock()
            sim._log_truth()  # noqa: SLF001
            t3 = clock()
            block = sim._sample_block()  # noqa: SLF001
            t4 = clock()
            sim._send_block(block)  # noqa: SLF001
            t5 = clock()
            for k, (a, b) in zip(stages, ((t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5))):
                cpu[k] += b - a
        sim.close()
    return {k: v / ticks * 1e6 for k, v in cpu.items()}


def _view(sim: Sim, i: int):  # type: ignore[no-untyped-def]
    from sitl_mock.px4.autopilot import VehicleView

    s = sim.world.states
    return VehicleView(s.pos_ned_m[i], s.vel_ned_m_s[i], s.quat_wxyz[i], 0.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sim-s", type=float, default=20.0)
    p.add_argument("--vehicles", type=int, nargs="+", default=[1, 7])
    p.add_argument("--client", choices=["fast", "pymavlink", "both"], default="fast",
                   help="lockstep client: struct stamp reader (fast) or full pymavlink parsing")
    p.add_argument("--world-only", action="store_true",
                   help="only the world figure (no lockstep clients), e.g. for 50 vehicles")
    p.add_argument("--breakdown", action="store_true",
                   help="CPU per tick of each stage of the tick instead (module docstring)")
    a = p.parse_args()
    if a.breakdown:
        ticks = int(round(a.sim_s * 50))
        for n in a.vehicles:
            b = breakdown(n, ticks)
            total = sum(b.values())
            print(f"{n} vehicle(s), CPU per 20 ms tick over {ticks} ticks: "
                  + ", ".join(f"{k} {v:.0f} us" for k, v in b.items())
                  + f"; total {total:.0f} us = {2e4 / total:.1f}x real time", flush=True)
        return
    print("real-time factor = sim time / wall time (and / CPU time of the mock process; "
          "the CPU figure does not depend on other load on the machine)")
    clients = ["fast", "pymavlink"] if a.client == "both" else [a.client]
    for n in a.vehicles:
        free = bench(n, a.sim_s, lockstep=False)
        print(f"{n} vehicle(s) hovering, {a.sim_s:g} s sim: "
              f"world {free['wall']:5.1f}x wall ({free['cpu']:5.1f}x CPU)", flush=True)
        for c in ([] if a.world_only else clients):
            lock = bench(n, a.sim_s, lockstep=True, fast_client=c == "fast")
            print(f"{n} vehicle(s) hovering, {a.sim_s:g} s sim: lockstep with {n} {c} "
                  f"client(s) {lock['wall']:5.1f}x wall ({lock['cpu']:5.1f}x CPU); wall time "
                  f"waiting for the answers {100 * lock['wait']:4.1f} % = blocked in select "
                  f"{100 * lock['blocked']:4.1f} % + decoding and handling them", flush=True)


if __name__ == "__main__":
    main()

"""Companion per-tick CPU time and memory, replaying a flown mission (prints figures, asserts nothing).

    python bench/bench_companion.py RUN_DIR --mission FILE [--sysid 1]

RUN_DIR is a ``mission fly`` / ``mission.fly.fly_sitl`` output directory: the vehicle-link
traffic of one companion (companion_<sysid>.tlog) is decoded with pymavlink and fed to a
fresh ``companion.agent.Agent`` tick by tick, exactly as the pump does, with the other
vehicles' truth positions (truth.csv) arriving as swarm-bus reports at 25 Hz. Each tick's
CPU time (time.process_time) runs from decoding the tick's messages to the encoded
SET_ATTITUDE_TARGET and ODOMETRY: estimator, law, GP (window updates and predictions;
refits run in their worker thread, which process_time also counts while it runs) and bus
encoding. Peak RSS is this process's high-water mark (resource.getrusage), the same code
and libraries as a companion process.
"""

from __future__ import annotations

import argparse
import csv
import resource
import sys
import time
from pathlib import Path

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from companion.agent import Agent, Observations
from companion.app import decode_into
from companion.config import from_mission
from companion.link.swarm_bus import SwarmBus
from companion.neighbours import NeighbourReport
from mission.model import load_mission


def _truth_by_time(path: Path) -> dict[float, list[tuple[int, np.ndarray, np.ndarray]]]:
    out: dict[float, list] = {}
    with path.open() as f:
        for r in csv.DictReader(f):
            t = round(float(r["t_s"]), 3)
            out.setdefault(t, []).append((int(r["sysid"]), np.array([float(r["x_m"]), float(r["y_m"]), float(r["z_m"])]),
                                          np.array([float(r["vx_m_s"]), float(r["vy_m_s"]), float(r["vz_m_s"])])))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--mission", type=Path, required=True)
    ap.add_argument("--sysid", type=int, default=1)
    a = ap.parse_args()
    mission = load_mission(a.mission)
    sysid = a.sysid
    tlog = a.run_dir / f"companion_{sysid}.tlog"
    m = mavutil.mavlink_connection(str(tlog))
    raw = []
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        if msg.get_srcSystem() == sysid and msg.get_srcComponent() == 1:
            raw.append(msg.get_msgbuf())
    truth = _truth_by_time(a.run_dir / "truth.csv")
    veh = mission.vehicle(sysid)
    from mission.items import Schedule
    schedule = Schedule(start=veh.start, hops=veh.hops)
    fc = from_mission(mission, sysid)
    o = mission.origin
    parser = mavlink.MAVLink(None)
    enc = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=191)
    agent = None
    obs = Observations()
    ticks, rss0 = [], resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t_start = None
    pending: list[bytes] = []
    last_bus = -1.0
    for buf in raw:
        pending.append(buf)
        msg = parser.parse_char(buf)
        if msg is None or msg.get_type() != "ATTITUDE_QUATERNION":
            continue
        c0 = time.process_time()
        for b in pending:  # decode every message of this tick (the pump's work)
            x = parser.parse_char(b) if b is not buf else msg
            if x is None or x.get_type() == "ATTITUDE_QUATERNION":
                continue
            decode_into(obs, x)
            if x.get_type() == "HOME_POSITION" and agent is None:
                agent = Agent(sysid, schedule, mission.sysids, (o.lat_deg, o.lon_deg, o.alt_m), 0.5, fc)
        pending = []
        t_s = msg.time_boot_ms / 1e3
        obs.attitude.append((t_s, np.array([msg.q1, msg.q2, msg.q3, msg.q4])))
        if agent is None:
            obs = Observations(home=obs.home, system_time=obs.system_time, status=obs.status)
            continue
        if t_s - last_bus >= 0.04 and agent.utc_offset_s is not None:
            last_bus = t_s
            for sid, p, v in truth.get(round(t_s, 3), []):
                if sid != sysid:
                    obs.neighbours.append(NeighbourReport(sid, t_s + agent.utc_offset_s, p, v, np.full(3, 0.01)))
        res = agent.step(obs, t_s)
        tgt = res.target
        mavlink.MAVLink_set_attitude_target_message(msg.time_boot_ms, sysid, 1, 0, list(tgt.quat_wxyz), 0, 0, 0,
                                                    tgt.thrust_norm).pack(enc)
        if res.bus.odometry:
            st = agent.own_state(t_s)
            SwarmBus.encode_odometry(enc, st)
        dt = time.process_time() - c0
        if res.status.phase in ("mission", "take-off", "ready", "descent"):
            ticks.append(dt)
            if t_start is None:
                t_start = t_s
        obs = Observations()
    if agent is not None:
        agent.close()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    x = np.array(ticks) * 1e3
    print(f"companion per-tick CPU, sysid {sysid} of {a.mission.name}, {len(x)} ticks in flight "
          f"(receive to setpoint: decode, EKF, law, GP, bus encode)")
    print(f"  median {np.median(x):.2f} ms   p90 {np.percentile(x, 90):.2f} ms   p99 {np.percentile(x, 99):.2f} ms   "
          f"max {x.max():.2f} ms")
    print(f"  peak RSS {rss / 1024:.0f} MB (before replay {rss0 / 1024:.0f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

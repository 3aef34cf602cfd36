"""mission.report against closed forms on synthetic run directories.

Each test writes a run directory the way a run does (truth.csv with DESIGN §7's header at
20 ms, companion_<sysid>.csv, sitl-mock.log) from trajectories whose minimum distance, time
in a camera cone, departure times, tracking errors and GP coverage are known in closed
form, then checks report.json against them. Tolerances: positions are written with 6
decimals (1e-5 m); a time measured by counting 20 ms truth rows is exact to one row
(0.02 s); RMS values built from constant offsets are exact up to the CSV's 4 (position)
and 5 (quaternion) decimals.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mission.model import load_mission
from mission.report_runs import summarize
from mission.report import ReportError, compute_report, hop_kinds, load_run, write_report
from mission.report_rotations import angle_between_quats_deg, quat_to_euler_deg, quat_to_matrix

DT_S = 0.02          # truth and companion row period (DESIGN §7: one row per vehicle per 20 ms)
ROW_S = DT_S + 1e-9  # one row: the resolution of any time measured by counting rows
TRUTH_HEADER = ("t_s,sysid,x_m,y_m,z_m,qw,qx,qy,qz,vx_m_s,vy_m_s,vz_m_s,p_rad_s,q_rad_s,r_rad_s,armed,landed,"
                "fdist_x_n,fdist_y_n,fdist_z_n,tdist_x_nm,tdist_y_nm,tdist_z_nm")
COMPANION_HEADER = (
    "t_s,t_mission_s,phase,mode,armed,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,yaw_deg,pos_std_m,ref_x_m,ref_y_m,ref_z_m,"
    "goal_x_m,goal_y_m,goal_z_m,hop,psi,G,camera_cost,gamma,n_neighbours,nearest_sysid,nearest_m,"
    "stale_neighbours,thrust_norm,qw_sp,qx_sp,qy_sp,qz_sp,qw_law,qx_law,qy_law,qz_law,yaw_sp_deg,tilt_limited,"
    "gp_on,gp_points,gp_mu_wx,gp_mu_wy,gp_mu_wz,gp_mu_ax,gp_mu_ay,gp_mu_az,gp_sigma_wx,gp_sigma_wy,gp_sigma_wz,"
    "gp_sigma_ax,gp_sigma_ay,gp_sigma_az,gp_bound_cg").split(",")
GP = ("wx", "wy", "wz", "ax", "ay", "az")
MASS_KG, INERTIA = 1.3, (0.02, 0.02, 0.04)


def yaw_quat(yaw_deg: float) -> np.ndarray:
    """[w, x, y, z] of a level attitude with heading yaw_deg (body x along the heading)."""
    h = math.radians(yaw_deg) / 2
    return np.array([math.cos(h), 0.0, 0.0, math.sin(h)])


def tilt(q: np.ndarray, angle_deg: float) -> np.ndarray:
    """q followed by a rotation of angle_deg about body x (so angle(q, tilt(q, a)) = a)."""
    h = math.radians(angle_deg) / 2
    w1, x1, y1, z1 = q
    w2, x2 = math.cos(h), math.sin(h)
    return np.array([w1 * w2 - x1 * x2, w1 * x2 + x1 * w2, y1 * w2 + z1 * x2, z1 * w2 - y1 * x2])


def mission_text(vehicles: str, end_s: float, start_s: float = 1.0, hop_time_s: float = 8.0, hold_s: float = 3.0,
                 disturbances: str = "", gp_switch: str = "null") -> str:
    return f"""
format_version: 1
name: synthetic
origin: {{lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}}
airframes:
  quad: {{mass_kg: {MASS_KG}, diagonal_m: 0.45, inertia_kg_m2: [{INERTIA[0]}, {INERTIA[1]}, {INERTIA[2]}],
         max_speed_m_s: 8.0, max_accel_m_s2: 4.0}}
schedule: {{start_s: {start_s}, hop_time_s: {hop_time_s}, hold_s: {hold_s}, end_s: {end_s}}}
vehicles:
{vehicles}
controller:
  k: 1
  X: 0.3
  a0: 1.0
  lambda: 0.1
  sigma: 2.0
  safety_distance_m: 1.5
  sensing_radius_m: 8.0
  max_neighbours: 1
  attitude_weight: 0.0075
  attitude_axis_weights: [1.0, 0.9, 0.8]
  position_scale_m: 6.0
  gain_K: 80.0
  gain_c: 100.0
  damping_linear_1_s: 2.5
  damping_angular_1_s: 15.0
  theta_floor: 0.05
  camera: {{half_angle_deg: 45.0, range_m: 15.0, enabled: true}}
  gp: {{enabled: true, switch_on_s: {gp_switch}, window_n: 250, sample_hz: 10.0, kernel: se_iso,
       forgetting_factor: 1.0, confidence_delta: 0.95, refit_period_s: 5.0}}
{disturbances}
safety: {{contact_distance_m: 0.5, ground_tolerance_m: 0.1}}
"""


State = Callable[[float], dict]
"""sim time -> {"pos": NED, "q": [w,x,y,z], "f": force NED, "tau": torque FRD}"""


def write_run(d: Path, text: str, truth: dict[int, State], t0: dict[int, float], end_sim_s: float,
              companion: Callable[[int, float, float, dict], dict] | None = None) -> Path:
    """Write mission.yaml, truth.csv, companion_<s>.csv and sitl-mock.log for vehicles ``truth``.

    Companion rows: t_mission empty before sim 2 s, phase 'mission' from there; ref = truth
    position and q*_law = truth attitude unless ``companion(sysid, t_s, t_m, state)`` overrides.
    """
    d.mkdir(parents=True, exist_ok=True)
    (d / "mission.yaml").write_text(text)
    mission = load_mission(d / "mission.yaml")
    n = int(round(end_sim_s / DT_S))
    with (d / "truth.csv").open("w") as f:
        f.write(TRUTH_HEADER + "\n")
        for k in range(n + 1):
            t = round(k * DT_S, 3)
            for s in sorted(truth):
                st = truth[s](t)
                p, q = st["pos"], st["q"]
                fo, tq, vel = st.get("f", (0, 0, 0)), st.get("tau", (0, 0, 0)), st.get("v", (0, 0, 0))
                f.write(f"{t:.3f},{s},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{q[0]:.8f},{q[1]:.8f},{q[2]:.8f},{q[3]:.8f},"
                        f"{vel[0]:.6f},{vel[1]:.6f},{vel[2]:.6f},0,0,0,1,0,{fo[0]:.6f},{fo[1]:.6f},{fo[2]:.6f},"
                        f"{tq[0]:.6f},{tq[1]:.6f},{tq[2]:.6f}\n")
    for s in sorted(truth):
        v = mission.vehicle(s)
        with (d / f"companion_{s}.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COMPANION_HEADER)
            for k in range(1, n + 1):
                t = round(k * DT_S, 3)
                tm = round(t - t0[s], 3)
                st = truth[s](t)
                row = dict.fromkeys(COMPANION_HEADER, "")
                hop = max([h.index for h in v.hops if tm >= h.depart_s - 1e-9], default=-1)
                row.update(t_s=f"{t:.3f}", phase="mission" if t >= 2.0 else "take-off", mode="OFFBOARD", armed="1",
                           hop=str(hop if t >= 2.0 else -1), G="1.0", camera_cost="0.0", gp_on="0")
                if t >= 2.0:
                    row["t_mission_s"] = f"{tm:.3f}"
                ref, q_law = st["pos"], st["q"]
                extra = companion(s, t, tm, st) if companion is not None else {}
                ref, q_law = extra.pop("ref", ref), extra.pop("q_law", q_law)
                for a, val in zip("xyz", ref):
                    row[f"ref_{a}_m"] = f"{val:.4f}"
                    row[f"{a}_m"] = f"{val:.4f}"
                for a, val in zip("wxyz", q_law):
                    row[f"q{a}_law"] = f"{val:.5f}"
                    row[f"q{a}_sp"] = f"{val:.5f}"
                row.update(extra)
                w.writerow([row[c] for c in COMPANION_HEADER])
    (d / "sitl-mock.log").write_text(
        f"sitl-mock: {len(truth)} vehicle(s) sysid 1..{len(truth)}, clock lockstep (timeout 0.5 s), physics 500 Hz, "
        f"noise off, seed 7, utc epoch 1797501510.313300 s, mission t=0 at sim 0.000000 s (utc 1797501510.3 s), "
        f"truth log {d / 'truth.csv'}\n"
        f"sitl-mock: stopped at t={end_sim_s:.2f} s sim after 12.34 s wall (2.0x), contacts 0, lockstep drops 0\n")
    return d


# ---------------------------------------------------------------------------------------------
# Scenario "pass": UAV 1 flies east at U_M_S along y from (0, 0, -10) to (0, 20, -10), camera
# east; UAV 2 hovers at (D_M, 10, -10), camera west. Closed forms:
#   min distance D_M when UAV 1 is at y = 10 (mission 1 + 10/U);
#   closer than 1.5 m while |y - 10| < sqrt(1.5^2 - D^2): 2 sqrt(1.5^2 - D^2) / U;
#   each sees the other while 10 - y >= D (tan 45 deg = 1): from mission 0 until 1 + (10 - D)/U.

U_M_S, D_M, T0_1, T0_2 = 2.5, 1.2, 4.0, 4.04
VEHICLES_PASS = """
  - {sysid: 1, airframe: quad, start: {ned_m: [0, 0, -10], yaw_deg: 90},
     route: [{ned_m: [0, 20, -10], yaw_deg: 90}]}
  - {sysid: 2, airframe: quad, start: {ned_m: [%g, 10, -10], yaw_deg: 270},
     route: [{ned_m: [%g, 10, -20], yaw_deg: 270}]}"""


def _pass_truth(d_m: float, back: bool = False) -> dict[int, State]:
    def uav1(t: float) -> dict:
        tm = t - T0_1
        y = min(max(U_M_S * (tm - 1.0), 0.0), 20.0)
        if back and tm > 9.0:
            y = max(20.0 - U_M_S * (tm - 9.0), 0.0)
        return {"pos": (0.0, y, -10.0), "q": yaw_quat(90)}

    return {1: uav1, 2: lambda t: {"pos": (d_m, 10.0, -10.0), "q": yaw_quat(270)}}


@pytest.fixture(scope="module")
def pass_report(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = write_run(tmp_path_factory.mktemp("pass"), mission_text(VEHICLES_PASS % (D_M, D_M), end_s=12.0),
                  _pass_truth(D_M), {1: T0_1, 2: T0_2}, end_sim_s=20.0)
    return compute_report(load_run(d, load_mission(d / "mission.yaml")))


def test_min_separation_of_a_pass_at_known_distance_and_time(pass_report):
    assert_allclose(pass_report["min_separation_m"], D_M, atol=1e-5)
    assert pass_report["min_separation_pair"] == [1, 2]
    assert_allclose(pass_report["min_separation_t_s"], T0_1 + 1.0 + 10.0 / U_M_S, atol=1e-9)
    assert_allclose(pass_report["min_separation_interp_m"], D_M, atol=1e-5)
    assert pass_report["contacts"] == 0


def test_safety_violation_time_of_a_pass(pass_report):
    expected = 2 * math.sqrt(1.5 ** 2 - D_M ** 2) / U_M_S
    assert_allclose(pass_report["safety_violations_s"], expected, atol=ROW_S)
    assert len(pass_report["safety_violation_events"]) == 1


def test_camera_occupancy_of_a_pass(pass_report):
    in_view_until_sim = T0_1 + 1.0 + (10.0 - D_M) / U_M_S
    occ = pass_report["camera_occupancy_s"]
    assert_allclose(occ["1"], in_view_until_sim - T0_1, atol=ROW_S)   # UAV 1's mission window starts at its t0
    assert_allclose(occ["2"], in_view_until_sim - T0_2, atol=ROW_S)
    assert pass_report["camera_in_view_at_start"] == {"1": [2], "2": [1]}
    assert pass_report["cycle_period_s"] is None                       # a route that does not repeat


def test_mission_start_and_start_skew_from_the_companion_logs(pass_report):
    assert_allclose(pass_report["mission_start_sim_s_per_uav"]["1"], T0_1, atol=1e-9)
    assert_allclose(pass_report["mission_start_sim_s_per_uav"]["2"], T0_2, atol=1e-9)
    assert_allclose(pass_report["mission_start_spread_s"], T0_2 - T0_1, atol=1e-9)
    assert_allclose(pass_report["start_skew_s"], T0_2 - T0_1, atol=1e-9)   # hop index 0 at each one's t0 + 1 s
    assert any("differ by" in w for w in pass_report["warnings"])          # 40 ms > one 20 ms control period


def test_hops_on_time_from_truth(pass_report):
    # UAV 1 reaches its target (within 1 m from mission 8.6 s) before its window ends (12 s); UAV 2 never climbs.
    assert pass_report["hops_total"] == 2
    assert pass_report["hops_on_time"] == 1
    h1 = pass_report["hops"]["1"][0]
    assert h1["on_time"] and h1["reached_s"] == pytest.approx(1.0 + 19.0 / U_M_S, abs=ROW_S)
    assert pass_report["hops"]["2"][0]["min_dist_m"] == pytest.approx(10.0, abs=1e-5)


def test_touchdowns_with_their_speed(tmp_path):
    """UAV 1 glides into the ground at (1.5, 0, 2.0) m/s (2.5 m/s: hard), UAV 2 settles at
    0.5 m/s: one touchdown each, at the row where the height reaches the 0.1 m tolerance,
    with the truth speed of that row (closed form: 2.5 and 0.5 m/s)."""
    def glide(v: tuple[float, float, float], x0: float) -> State:
        def st(t: float) -> dict:
            tm = max(t - 1.0, 0.0)
            z = min(-10.0 + v[2] * tm, 0.0)
            moving = z < 0.0
            return {"pos": (x0 + v[0] * tm if moving else x0 + v[0] * 10.0 / v[2], 0.0, z), "q": yaw_quat(0),
                    "v": v if moving else (0.0, 0.0, 0.0)}
        return st

    vehicles = """
  - {sysid: 1, airframe: quad, start: {ned_m: [0, 0, -10], yaw_deg: 0}, route: [{ned_m: [7.5, 0, 0], yaw_deg: 0}]}
  - {sysid: 2, airframe: quad, start: {ned_m: [0, 30, -10], yaw_deg: 0}, route: [{ned_m: [0, 30, 0], yaw_deg: 0}]}"""
    d = write_run(tmp_path, mission_text(vehicles, end_s=25.0), {1: glide((1.5, 0.0, 2.0), 0.0),
                                                                 2: glide((0.0, 0.0, 0.5), 0.0)},
                  {1: 1.0, 2: 1.0}, end_sim_s=24.0)
    rep = compute_report(load_run(d, load_mission(d / "mission.yaml")))
    assert [len(rep["touchdowns"][s]) for s in ("1", "2")] == [1, 1]
    assert_allclose(rep["touchdowns"]["1"][0]["speed_m_s"], 2.5, atol=1e-5)
    assert_allclose(rep["touchdowns"]["2"][0]["speed_m_s"], 0.5, atol=1e-5)
    assert_allclose(rep["touchdowns"]["1"][0]["t_s"], (10.0 - 0.1) / 2.0, atol=ROW_S)
    assert rep["hard_touchdowns"] == 1
    assert_allclose(rep["max_touchdown_speed_m_s"], 2.5, atol=1e-5)


def test_contacts_are_counted_per_entry(tmp_path):
    d_contact = 0.3
    d = write_run(tmp_path, mission_text(VEHICLES_PASS % (d_contact, d_contact), end_s=20.0),
                  _pass_truth(d_contact, back=True), {1: T0_1, 2: T0_1}, end_sim_s=26.0)
    rep = compute_report(load_run(d, load_mission(d / "mission.yaml")))
    assert rep["contacts"] == 2                                    # there and back: two entries of one pair
    assert [e["pair"] for e in rep["contact_events"]] == [[1, 2], [1, 2]]
    assert_allclose(rep["min_separation_m"], d_contact, atol=1e-5)
    assert any("the mock counted 0 contacts" in w for w in rep["warnings"])


# ---------------------------------------------------------------------------------------------
# Scenario "departures": both climb 5 m at 1 m/s, UAV 2 LATE_S later; 20 m apart.

LATE_S = 0.3


def test_start_skew_from_truth_departures(tmp_path):
    vehicles = """
  - {sysid: 1, airframe: quad, start: {ned_m: [0, 0, -10], yaw_deg: 0}, route: [{ned_m: [0, 0, -15], yaw_deg: 0}]}
  - {sysid: 2, airframe: quad, start: {ned_m: [0, 20, -10], yaw_deg: 0}, route: [{ned_m: [0, 20, -15], yaw_deg: 0}]}"""

    def climber(east: float, late: float) -> State:
        return lambda t: {"pos": (0.0, east, -10.0 - min(max(t - T0_1 - 1.0 - late, 0.0), 5.0)), "q": yaw_quat(0)}

    d = write_run(tmp_path, mission_text(vehicles, end_s=12.0, hop_time_s=5.0),
                  {1: climber(0.0, 0.0), 2: climber(20.0, LATE_S)}, {1: T0_1, 2: T0_1}, end_sim_s=18.0)
    rep = compute_report(load_run(d, load_mission(d / "mission.yaml")))
    assert rep["start_skew_s"] == pytest.approx(0.0, abs=1e-9)       # both companions start hop 0 together
    # Departure = leaving 0.2 m along the hop (0.2 s after the start at 1 m/s for both): the spread is LATE_S.
    assert_allclose(rep["start_skew_truth_s"], LATE_S, atol=ROW_S)
    assert_allclose(rep["hop0_departure_truth_sim_s"]["1"], T0_1 + 1.0 + 0.2, atol=ROW_S)
    assert rep["hops_on_time"] == 2


# ---------------------------------------------------------------------------------------------
# Scenario "disturbed": one hovering UAV heading east; a wrench from mission 5 s (force 1.3 N
# towards east, torque 0.01 N m about body x), GP compensation from mission 8 s.
# Position error is a constant offset per phase, attitude error a constant tilt per phase.

OFFSETS_M = {"undisturbed": 0.1, "disturbed_no_gp": 0.5, "disturbed_gp": 0.2}
TILTS_DEG = {"undisturbed": 2.0, "disturbed_no_gp": 6.0, "disturbed_gp": 3.0}
DIST_S, GP_S = 5.0, 8.0
FORCE_NED_N, TORQUE_FRD_NM = (0.0, 1.3, 0.0), (0.01, 0.0, 0.0)


def _phase(tm: float) -> str:
    return "undisturbed" if tm < DIST_S else ("disturbed_no_gp" if tm < GP_S else "disturbed_gp")


@pytest.fixture(scope="module")
def disturbed_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    vehicles = """
  - {sysid: 1, airframe: quad, start: {ned_m: [0, 0, -10], yaw_deg: 90}, route: [{ned_m: [0, 0, -11], yaw_deg: 90}]}"""
    dist = f"""disturbances:
  wrenches:
    - {{start_s: {DIST_S}, duration_s: null, sysids: all,
       force_ned_n: [{FORCE_NED_N[0]}, {FORCE_NED_N[1]}, {FORCE_NED_N[2]}],
       torque_frd_nm: [{TORQUE_FRD_NM[0]}, {TORQUE_FRD_NM[1]}, {TORQUE_FRD_NM[2]}]}}"""

    def truth(t: float) -> dict:
        on = t - T0_1 >= DIST_S - 1e-9
        return {"pos": (0.0, 0.0, -10.0), "q": yaw_quat(90), "f": FORCE_NED_N if on else (0, 0, 0),
                "tau": TORQUE_FRD_NM if on else (0, 0, 0)}

    def companion(s: int, t: float, tm: float, st: dict) -> dict:
        ph = _phase(tm)
        p = st["pos"]
        out = {"ref": (p[0] + OFFSETS_M[ph], p[1], p[2]), "q_law": tilt(st["q"], TILTS_DEG[ph]),
               "gp_on": "1" if tm >= GP_S - 1e-9 else "0"}
        if tm >= 0:
            # True value in GP units: torque / Ixx = 0.5 rad/s^2 about x; force east = body forward (heading
            # east) / mass = 1.0 m/s^2 along x. mu is exact except on odd rows of ax, off by 3 sigma there.
            on = tm >= DIST_S - 1e-9
            true = {"wx": 0.5 if on else 0.0, "ax": 1.0 if on else 0.0}
            odd = int(round(t / DT_S)) % 2 == 1
            for o in GP:
                mu = true.get(o, 0.0) + (0.3 if (o == "ax" and odd) else 0.0)
                out[f"gp_mu_{o}"], out[f"gp_sigma_{o}"] = f"{mu:.6f}", "0.1"
            out["gp_bound_cg"] = "0.25"
        return out

    return write_run(tmp_path_factory.mktemp("dist"), mission_text(vehicles, end_s=12.0, disturbances=dist,
                                                                     gp_switch=str(GP_S)),
                     {1: truth}, {1: T0_1}, end_sim_s=17.0, companion=companion)


def test_rms_errors_per_phase(disturbed_run):
    rep = compute_report(load_run(disturbed_run, load_mission(disturbed_run / "mission.yaml")))
    assert rep["phases"]["disturbance_start_s"] == pytest.approx(DIST_S, abs=1e-9)
    assert rep["phases"]["gp_on_s"]["1"] == pytest.approx(GP_S, abs=1e-9)
    for p in OFFSETS_M:
        assert_allclose(rep["rms_pos_err_m"][p], OFFSETS_M[p], atol=1e-4)      # CSV: 4 decimals
        assert_allclose(rep["rms_att_err_deg"][p], TILTS_DEG[p], atol=0.01)    # quaternion: 5 decimals
    assert rep["rms_att_err_reference"].startswith("q*_law")
    # the ablations' window: from the later of disturbance start and the file's GP switch-on, the
    # GP phase here, with its constant offset as RMS and median alike
    assert rep["rms_compare_window_s"] == [pytest.approx(max(DIST_S, GP_S)), 12.0]
    assert_allclose(rep["rms_pos_err_m_compare"], OFFSETS_M["disturbed_gp"], atol=1e-4)
    assert_allclose(rep["median_pos_err_m_compare"], OFFSETS_M["disturbed_gp"], atol=1e-4)
    # its one hop is in the air: all the window's rows are cruise
    assert_allclose(rep["rms_pos_err_m_compare_by_hop"]["cruise"], OFFSETS_M["disturbed_gp"], atol=1e-4)
    assert_allclose(rep["rms_att_err_deg_compare_by_hop"]["cruise"], TILTS_DEG["disturbed_gp"], atol=0.01)
    assert rep["rms_pos_err_m_compare_by_hop"]["takeoff"] is None and rep["rms_pos_err_m_compare_by_hop"]["landing"] is None


def test_summary_lines_show_the_hop_split(disturbed_run):
    from mission.report import summary_lines
    rep = compute_report(load_run(disturbed_run, load_mission(disturbed_run / "mission.yaml")))
    line = next(x for x in summary_lines(rep) if "by hop" in x)
    assert line.startswith("over mission time 8-12 s, by hop: RMS position [m] cruise 0.20, takeoff n/a, landing n/a")
    assert "RMS attitude [deg] cruise 3.00" in line


def test_hop_kinds_of_the_paper_mission():
    # missions/aerial_filming.yaml: q7 is on the ground. UAV 6 starts at q6, route q7, q1, ..., q6:
    # hop 0 lands at q7, hop 1 takes off from it, the other five are in the air.
    mission = load_mission(Path(__file__).resolve().parents[3] / "missions" / "aerial_filming.yaml")
    idx = np.array([-1.0, 0, 1, 2, 6, 7, 8, 13, np.nan, 99])
    assert hop_kinds(mission, 6, idx).tolist() == ["", "landing", "takeoff", "cruise", "cruise", "landing",
                                                    "takeoff", "cruise", "", ""]


def test_gp_coverage_against_the_true_wrench_in_body_units(disturbed_run):
    rep = compute_report(load_run(disturbed_run, load_mission(disturbed_run / "mission.yaml")))
    cov = rep["gp_coverage_2sigma"]
    # mu is exact on every output but ax, where every other row is off by 0.3 = 3 sigma: a wrong
    # rotation into body axes (force east read as y) or force/inertia mix-up would break the ones.
    assert {o: cov[o] for o in GP if o != "ax"} == dict.fromkeys([o for o in GP if o != "ax"], 1.0)
    assert_allclose(cov["ax"], 0.5, atol=1.0 / rep["gp_samples"])
    assert_allclose(rep["gp_rmse"]["ax"], 0.3 / math.sqrt(2), rtol=1e-3)
    assert rep["gp_bound_coverage"] == pytest.approx(0.5, abs=1.0 / rep["gp_samples"])   # 0.3 > 0.25 >= 0


def test_mock_log_and_versions(disturbed_run):
    rep = compute_report(load_run(disturbed_run, load_mission(disturbed_run / "mission.yaml")))
    assert (rep["seed"], rep["noise"], rep["wall_time_s"], rep["sim_time_s"]) == (7, "off", 12.34, 17.0)
    assert {"swarmnav", "numpy", "scipy", "pymavlink", "python"} <= set(rep["versions"])
    # The mock scheduled the disturbances from sim 0 while the companion's t = 0 is sim 4: said.
    assert any("schedules the mission's disturbances from sim 0.000 s" in w for w in rep["warnings"])


def test_write_report_files_and_html(disturbed_run):
    rep = write_report(disturbed_run, disturbed_run / "mission.yaml")
    on_disk = json.loads((disturbed_run / "report.json").read_text())
    assert on_disk["min_separation_m"] is None and on_disk["hops_total"] == 1   # one UAV: no pair
    for name, fname in rep["figures"].items():
        assert fname is not None, name
        assert (disturbed_run / fname).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (disturbed_run / "report.html").read_text()
    assert "Where the paper's claims cannot be reproduced" in page
    assert all(f"src='{f}'" in page for f in rep["figures"].values())


# ---------------------------------------------------------------------------------------------
# Helpers, summary and errors


def test_rotation_helpers_against_scipy():
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(3)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = Rotation.from_quat(q[:, [1, 2, 3, 0]])       # scipy: scalar last
    assert_allclose(quat_to_matrix(q), r.as_matrix(), atol=1e-12)
    assert_allclose(quat_to_euler_deg(q), r.as_euler("ZYX", degrees=True)[:, ::-1], atol=1e-9)  # yaw-pitch-roll
    q2 = rng.normal(size=(50, 4))
    expected = np.degrees((Rotation.from_quat(q2[:, [1, 2, 3, 0]]) * r.inv()).magnitude())
    assert_allclose(angle_between_quats_deg(q, q2), expected, atol=1e-6)


def test_summarize_min_median_max():
    reps = [{"seed": s, "min_separation_m": x, "contacts": c, "rms_pos_err_m": {"disturbed_gp": g},
             "start_skew_s": None, "hops": {"1": [{"on_time": True}]}}
            for s, x, c, g in ((1, 2.0, 0, 0.3), (2, 1.0, 1, None), (3, 4.0, 0, 0.1))]
    s = summarize(reps)
    assert s["n_runs"] == 3 and s["seeds"] == [1, 2, 3]
    assert s["metrics"]["min_separation_m"] == {"min": 1.0, "median": 2.0, "max": 4.0, "n": 3}
    assert s["metrics"]["contacts"] == {"min": 0.0, "median": 0.0, "max": 1.0, "n": 3}
    assert s["metrics"]["rms_pos_err_m.disturbed_gp"]["n"] == 2                # null in one run
    assert "start_skew_s" not in s["metrics"] and not any(k.startswith("hops") for k in s["metrics"])


def test_summary_and_comparison_pages(disturbed_run, tmp_path):
    from mission.report_html import write_comparison_html, write_summary_html
    rep = compute_report(load_run(disturbed_run, load_mission(disturbed_run / "mission.yaml")))
    page = write_summary_html(summarize([rep, rep]), tmp_path / "summary.html", ["a/report.html"]).read_text()
    assert "rms_pos_err_m.disturbed_gp" in page and "a/report.html" in page
    page = write_comparison_html([("GP off", rep, "off/report.html"), ("GP on", rep, "on/report.html")],
                                 tmp_path / "comparison.html").read_text()
    assert "<th>GP off</th>" in page and "rms_att_err_deg.disturbed_no_gp" in page


def test_runner_cross_checks(disturbed_run):
    rep = write_report(disturbed_run, disturbed_run / "mission.yaml", figures=False, seed=8, wall_time_s=30.5)
    assert rep["seed"] == 7 and rep["runner_wall_time_s"] == 30.5       # the log's seed; the runner's time beside
    assert any("the runner asked for seed 8, the mock logged seed 7" in w for w in rep["warnings"])
    with pytest.raises(ReportError, match="--uav 5"):
        write_report(disturbed_run, disturbed_run / "mission.yaml", uav=5)


def test_missing_companion_log_is_named(tmp_path):
    d = write_run(tmp_path, mission_text(VEHICLES_PASS % (D_M, D_M), end_s=12.0), _pass_truth(D_M),
                  {1: T0_1, 2: T0_1}, end_sim_s=2.0)
    (d / "companion_2.csv").unlink()
    with pytest.raises(ReportError, match="companion_2.csv: missing"):
        load_run(d, load_mission(d / "mission.yaml"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ReportError, match="truth.csv: missing"):
        load_run(tmp_path / "empty", load_mission(d / "mission.yaml"))


# ---------------------------------------------------------------------------------------------
# A real run (real processes): report.json's minimum separation against a brute force on truth.csv


@pytest.mark.integration
def test_real_run_min_separation_matches_brute_force(tmp_path):
    from mission.fly import FlyOptions, fly_sitl
    repo = Path(__file__).resolve().parents[3]
    mission_file = repo / "missions" / "headon_2.yaml"
    res = fly_sitl(FlyOptions(mission_file, tmp_path, wall_limit_s=240.0))
    assert not res.died, res.died
    rep = write_report(tmp_path, mission_file, figures=False)
    # Independent recomputation: csv module, one dict per time stamp, every pair.
    by_t: dict[str, dict[int, tuple[float, float, float]]] = {}
    with (tmp_path / "truth.csv").open() as f:
        for row in csv.DictReader(f):
            by_t.setdefault(row["t_s"], {})[int(row["sysid"])] = (float(row["x_m"]), float(row["y_m"]),
                                                                  float(row["z_m"]))
    best = (math.inf, "", ())
    for t, pos in by_t.items():
        ids = sorted(pos)
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                dist = math.dist(pos[a], pos[b])
                if dist < best[0]:
                    best = (dist, t, (a, b))
    assert rep["min_separation_m"] == pytest.approx(best[0], abs=1e-9)   # same rows, same arithmetic up to rounding
    assert rep["min_separation_t_s"] == pytest.approx(float(best[1]), abs=1e-9)
    assert tuple(rep["min_separation_pair"]) == best[2]
    # Camera occupancy (headon_2 flies with the camera term off, so each films the other on the way in):
    # scipy's Rotation for the boresight (body +x), mission time from companion 1's first mission row,
    # each row counting its interval to the next, as the report defines it.
    from scipy.spatial.transform import Rotation
    with (tmp_path / "companion_1.csv").open() as f:
        row = next(r for r in csv.DictReader(f) if r["t_mission_s"])
    t0 = float(row["t_s"]) - float(row["t_mission_s"])
    mission = load_mission(mission_file)
    cam = mission.controller.camera
    times = sorted(by_t, key=float)
    quat: dict[str, dict[int, list[float]]] = {}
    with (tmp_path / "truth.csv").open() as f:
        for r in csv.DictReader(f):
            quat.setdefault(r["t_s"], {})[int(r["sysid"])] = [float(r[k]) for k in ("qx", "qy", "qz", "qw")]
    for obs, other in ((1, 2), (2, 1)):
        seen = 0.0
        for t, t_next in zip(times, times[1:]):
            tm = float(t) - t0
            if not 0.0 <= tm <= mission.end_s:
                continue
            d = np.subtract(by_t[t][other], by_t[t][obs])
            dist = float(np.linalg.norm(d))
            bore = Rotation.from_quat(quat[t][obs]).apply([1.0, 0.0, 0.0])
            if 0 < dist <= cam.range_m and math.degrees(math.acos(np.clip(bore @ d / dist, -1, 1))) <= cam.half_angle_deg:
                seen += float(t_next) - float(t)
        assert seen > 1.0                                               # a head-on: each sees the other
        assert rep["camera_occupancy_s"][str(obs)] == pytest.approx(seen, abs=1e-6)


def test_gp_truth_adds_the_logged_aero_force(disturbed_run, tmp_path):
    """truth.csv with the faero_* columns: the GP is judged against wrench + aerodynamic
    force. The same run with a constant 0.13 N east of drag added: heading east, that is
    body forward, so on ax the error grows by a = 0.13 / m on every row (the odd rows'
    +0.3 offset in mu stays), RMS sqrt((a^2 + (a - 0.3)^2) / 2) over equally many even and
    odd rows (closed form, to one row's weight); the other outputs stay exact."""
    import shutil

    base = compute_report(load_run(disturbed_run, load_mission(disturbed_run / "mission.yaml")))
    assert base["gp_truth"].startswith("injected wrench only")
    d = tmp_path / "aero"
    shutil.copytree(disturbed_run, d)
    lines = (d / "truth.csv").read_text().splitlines()
    out = [lines[0] + ",faero_x_n,faero_y_n,faero_z_n"] + [ln + ",0.000000,0.130000,0.000000" for ln in lines[1:]]
    (d / "truth.csv").write_text("\n".join(out) + "\n")
    mission = load_mission(d / "mission.yaml")
    rep = compute_report(load_run(d, mission))
    assert rep["gp_truth"] == "injected wrench + aerodynamic force"
    a = 0.13 / mission.vehicle(1).airframe.mass_kg
    assert_allclose(rep["gp_rmse"]["ax"], math.sqrt((a * a + (a - 0.3) ** 2) / 2), atol=2.0 / rep["gp_samples"])
    for o in GP:
        if o != "ax":
            assert rep["gp_rmse"][o] == pytest.approx(base["gp_rmse"][o], abs=1e-9)

"""Meaning checks: hop feasibility, G_i > X through companion.core.navfn, the plug-in seam.

References: the minimum time of a rest-to-rest move under speed and acceleration limits
checked against linear programs over discretized velocity profiles (scipy); G_i against a direct
call of navfn.G_value with the same inputs (the check must only plumb, never recompute);
the paper §III ("all desired positions satisfy G_i > X").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from companion.core import navfn
from mission import validate as V
from mission.model import load_mission, parse_mission

REPO = Path(__file__).resolve().parents[3]
HEADON = (REPO / "missions" / "headon_2.yaml").read_text()


def lp_min_time(d, v, a, n=200):
    """Shortest T such that a discretized rest-to-rest velocity profile (|v_k| <= v,
    |v_k+1 - v_k| <= a T/n, v_0 = v_n = 0) covers d: bisection on T over scipy LPs."""
    def reach(T):
        dt = T / n
        A = np.zeros((2 * n, n + 1))
        for k in range(n):
            A[2 * k, k + 1], A[2 * k, k] = 1, -1
            A[2 * k + 1, k + 1], A[2 * k + 1, k] = -1, 1
        res = linprog(-np.full(n + 1, dt), A_ub=A, b_ub=np.full(2 * n, a * dt),
                      bounds=[(0, 0)] + [(0, v)] * (n - 1) + [(0, 0)], method="highs")
        return -res.fun
    lo, hi = 0.0, 2 * (d / v + v / a) + 1
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if reach(mid) >= d else (mid, hi)
    return hi


@pytest.mark.parametrize("d,v,a", [(0.5, 8, 4), (10, 8, 4), (33.5, 8, 4), (20, 1, 4), (16, 4, 1)])
def test_min_hop_time_matches_simulation(d, v, a):
    # the discrete profile loses about one step at each end: agreement to ~2/n = 1 %
    assert V.min_hop_time_s(d, v, a) == pytest.approx(lp_min_time(d, v, a), rel=1e-2)


def test_paper_mission_is_valid_and_g_is_free_space():
    m = load_mission(REPO / "missions" / "aerial_filming.yaml")
    report = V.validate(m)
    assert report.ok
    # the camera notes name exactly the paper's q5, q6 and q1 (their cameras along x film the
    # next point: 26.6 deg off the boresight at q5/q6, 0 deg at q1, inside the 45 deg cone)
    filmed = sorted(n.split(" with ")[0] for n in report.notes)
    assert filmed == ["target NED (-40.0, 130.0, -10.0)", "target NED (-50.0, 130.0, -15.0)",
                      "target NED (-60.0, 130.0, -15.0)"]
    g = V.navfn_g_function(m)
    # nearest target neighbour is 10 m away, beyond d_c = 8 m: G is exactly its free-space value 1
    for t in m.configuration_times_s():
        poses = [v.target_at(t) for v in m.vehicles]
        for i in range(7):
            assert g(i, poses, m) == pytest.approx(1.0, abs=1e-12)


def test_g_check_is_navfn_g_value_with_the_same_inputs():
    m = parse_mission(HEADON.replace("east: {enu_m: [20, 0, 10]", "east: {enu_m: [2.5, 0, 10]"))
    report = V.validate(m)
    g_issues = [i for i in report.issues if "<= X" in i.message]
    assert len(g_issues) == 2                                    # both vehicles, once each
    c = m.controller
    p = navfn.NavParams(k=c.k, x_threshold=c.X, a0=c.a0, lambda_rvf=c.lambda_, sigma_rvf=c.sigma,
                        radius_m=c.radius_m, sensing_radius_m=c.sensing_radius_m, max_neighbours=c.max_neighbours,
                        w_rot=c.attitude_weight, g_hat=c.attitude_axis_weights, length_m=c.position_scale_m,
                        camera=None)
    direct = navfn.G_value(V.yaw_rotation_ned(90.0), np.array([0.0, 0.0, -10.0]), np.array([[0.0, 2.5, -10.0]]), p,
                           include_camera=False)
    assert f"G_1 = {direct:.3g} <= X" in g_issues[0].message and direct <= c.X


def test_g_function_is_pluggable():
    m = load_mission(REPO / "missions" / "headon_2.yaml")
    calls = []

    def fake(i, poses, mission):
        calls.append(i)
        return 0.05 if i == 1 else 1.0
    report = V.validate(m, g_function=fake)
    assert calls and [i.field for i in report.issues] == ["vehicles[1].start"]
    assert "G_2 = 0.05 <= X = 0.3" in report.issues[0].message


def _raise_type_error(*args, **kwargs):
    raise TypeError("G_value() got an unexpected keyword argument 'include_camera'")


@pytest.mark.parametrize("broken", [
    pytest.param(lambda mp: mp.setattr(navfn, "G_value", _raise_type_error), id="signature-changed"),
    pytest.param(lambda mp: mp.delattr(navfn, "G_value"), id="G_value-missing"),
    pytest.param(lambda mp: mp.setattr(navfn, "G_value", lambda *a, **k: float("nan")), id="returns-nan"),
])
def test_g_check_that_cannot_run_is_an_error_not_a_pass(monkeypatch, broken):
    """An incompatible navfn must make the mission invalid: the G_i > X requirement (paper
    §III) was not verified, so the file cannot be called valid."""
    broken(monkeypatch)
    report = V.validate(load_mission(REPO / "missions" / "headon_2.yaml"))
    assert not report.ok and report.notes == ()
    assert [i.field for i in report.issues] == ["controller"]
    assert report.issues[0].message.startswith("G_i > X could not be checked: ")


def test_g_check_that_cannot_run_exits_2_in_one_line(monkeypatch, capsys):
    from mission.cli import main
    monkeypatch.setattr(navfn, "G_value", _raise_type_error)
    path = str(REPO / "missions" / "headon_2.yaml")
    assert main(["validate", path]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"{path}:")
    assert (": controller: G_i > X could not be checked: companion.core.navfn.G_value failed (TypeError: "
            "G_value() got an unexpected keyword argument 'include_camera')") in lines[0]


def test_yaw_rotation_is_body_to_ned():
    R = V.yaw_rotation_ned(90.0)
    assert R @ np.array([1.0, 0.0, 0.0]) == pytest.approx([0.0, 1.0, 0.0])   # camera (body +x) points east


def test_navfn_params_carry_the_mission_values():
    m = load_mission(REPO / "missions" / "aerial_filming.yaml")
    p = V.navfn_params(m.controller)
    c = m.controller
    assert (p.k, p.x_threshold, p.a0, p.lambda_rvf, p.sigma_rvf) == (c.k, c.X, c.a0, c.lambda_, c.sigma)
    assert (p.radius_m, p.sensing_radius_m, p.max_neighbours) == (0.75, c.sensing_radius_m, c.max_neighbours)
    assert (p.w_rot, p.g_hat, p.length_m) == (c.attitude_weight, c.attitude_axis_weights, c.position_scale_m)
    assert p.camera.half_angle_rad == pytest.approx(np.radians(45.0)) and p.camera.range_m == 15.0
    assert V.navfn_params(m.controller, camera=False).camera is None


def test_paper_head_on_encounter_is_found_where_paper_notes_7_put_it():
    """PAPER_NOTES 7: the landing (q6 -> q7) and the take-off (q7 -> q1) straight hops meet at
    paper (130, -32, 6), i.e. NED (-32, 130, -6), 4.8 s into the hop; it recurs every hop."""
    from mission.paths import close_passes
    m = load_mission(REPO / "missions" / "aerial_filming.yaml")
    passes = close_passes(m, dt_s=0.02)
    assert len(passes) == 21                                 # one per 8 s hop over 168 s
    first = passes[0]
    assert (first.sysid_a, first.sysid_b) == (6, 7)          # vehicle 6 lands, vehicle 7 takes off
    assert first.t_s == pytest.approx(4.8, abs=0.02) and first.distance_m < 1e-9
    assert first.midpoint_ned_m == pytest.approx((-32.0, 130.0, -6.0), abs=1e-9)
    assert [p.t_s for p in passes] == pytest.approx([4.8 + 8 * k for k in range(21)], abs=0.02)
    assert V.validate(m).close_passes == tuple(passes)


def test_g_is_not_checked_where_targets_break_the_safety_distance():
    """Targets 1 m apart (safety distance 1.5 m): the separation error is the one issue;
    G there is ~0 by construction, so a G error would only repeat it unreadably."""
    m = parse_mission(HEADON.replace("east: {enu_m: [20, 0, 10]", "east: {enu_m: [1, 0, 10]"))
    report = V.validate(m)
    assert [i.message for i in report.issues] == ["targets of sysid 1 and 2 are 1.00 m apart at t = 0 s"]


def test_tiny_g_reads_as_about_zero_with_its_log10():
    m = load_mission(REPO / "missions" / "headon_2.yaml")
    report = V.validate(m, g_function=lambda i, poses, mission: 1.1e-300 if i == 0 else 1.0)
    assert [i.message for i in report.issues] == [
        "G_1 ≈ 0 (log10 G = -300.0) <= X = 0.3 at the target configuration of t = 0 s"]

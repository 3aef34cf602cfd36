"""The comparison's metrics on hand-built trajectories whose values are known in closed form.

Sampling at 100 Hz (dt = 0.01 s): quantities integrated or thresholded on the samples are
exact to one sample (tolerance dt, or dt times the speed for lengths); path lengths of
straight or polygonal paths are exact to rounding (1e-9).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.methods.base import StepRecord
from harness.metrics import (HopWindow, MetricParams, arrival_time, contact_events, effort, hop_reached_time,
                             mission_metrics, run_metrics, stalled)

DT = 0.01


def _t(T: float) -> np.ndarray:
    return np.arange(0.0, T + DT / 2, DT)


def test_head_on_pass_closed_form() -> None:
    """A at (-5 + t, 0.3, 0), B at (5 - t, -0.3, 0) for 10 s: separation sqrt((10 - 2t)^2 + 0.36),
    smallest 0.6 m at t = 5, below 1.5 m while |10 - 2t| < sqrt(1.5^2 - 0.36), no contact at
    0.5 m (0.6 > 0.5) and one at 0.7 m, path ratio 1, arrival at t = 10 - goal_tol."""
    t = _t(10.0)
    a = np.column_stack([-5 + t, np.full_like(t, 0.3), 0 * t])
    b = np.column_stack([5 - t, np.full_like(t, -0.3), 0 * t])
    pos = np.stack([a, b], axis=1)
    starts, goals = pos[0], pos[-1]
    m = run_metrics(t, pos, starts, goals, 0.0, 10.0, [[], []])
    assert m.min_sep_m == pytest.approx(0.6, abs=1e-9)
    assert m.contacts == 0
    assert m.time_below_s == pytest.approx(math.sqrt(1.5**2 - 0.36), abs=2 * DT)  # |10 - 2t| < 1.375: 1.375 s
    assert m.path_ratio == pytest.approx(1.0, abs=1e-9)
    assert m.time_to_goal_s == pytest.approx(10.0 - 1.0, abs=DT)  # within goal_tol = 1 m from t = 9 s
    assert m.success and m.arrived == 2 and m.deadlocks == 0
    closer = run_metrics(t, pos, starts, goals, 0.0, 10.0, [[], []], MetricParams(contact_m=0.7))
    assert closer.contacts == 1 and not closer.success


def test_contacts_count_entries() -> None:
    d = np.array([[1.0], [0.4], [0.3], [0.6], [0.2], [0.9]])
    assert contact_events(d, 0.5) == 2
    assert contact_events(np.array([[0.1], [0.2]]), 0.5) == 1


def test_detour_path_ratio_and_stall() -> None:
    """Goal 10 m east; the UAV flies a square detour 5 north, 10 east, 5 south at 2 m/s: ratio 2.
    A second UAV hovers 6 m from its goal for the whole window: a deadlock; the mover is not."""
    seg = [np.array([0, 5.0, 0]), np.array([10.0, 5, 0]), np.array([10.0, 0, 0])]
    pts = [np.zeros(3)]
    for s in seg:
        p0 = pts[-1]
        n = int(round(np.linalg.norm(s - p0) / (2.0 * DT)))
        pts += [p0 + (s - p0) * k / n for k in range(1, n + 1)]
    mover = np.array(pts)
    t = np.arange(len(mover)) * DT
    hover = np.tile(np.array([50.0, 0, 0]), (len(t), 1))
    pos = np.stack([mover, hover], axis=1)
    goals = np.array([[10.0, 0, 0], [56.0, 0, 0]])
    m = run_metrics(t, pos, pos[0], goals, 0.0, 0.0, [[], []])
    assert m.path_ratio == pytest.approx(2.0, abs=1e-9)  # the mover's; the hover never arrives and is left out
    assert m.deadlocks == 1 and m.arrived == 1 and not m.success
    p = MetricParams()
    assert not stalled(t, np.linalg.norm(mover - goals[0], axis=1), 0.0, p)
    assert stalled(t, np.linalg.norm(hover - goals[1], axis=1), 0.0, p)


def test_path_ratio_of_detour() -> None:
    """Square detour of the test above alone: 20 m flown for 10 m straight."""
    t = np.array([0.0, 1.0, 2.0, 3.0])
    pos = np.array([[0, 0, 0], [0, 5.0, 0], [10.0, 5, 0], [10.0, 0, 0]])[:, None, :]
    m = run_metrics(t, pos, pos[0], pos[-1], 0.0, 3.0, [[]])
    assert m.path_ratio == pytest.approx(2.0, abs=1e-9)


def test_orbit_at_goal_detected() -> None:
    """Circling the goal at radius 0.5 m, 0.5 m/s: mean speed 0.5 > 0.3 m/s, one orbiting UAV;
    at rest at the goal: none."""
    t = _t(20.0)
    w = 0.5 / 0.5
    circ = np.column_stack([0.5 * np.cos(w * t), 0.5 * np.sin(w * t), 0 * t])
    rest = np.tile(np.array([20.0, 0, 0]), (len(t), 1))
    pos = np.stack([circ, rest], axis=1)
    goals = np.array([[0.0, 0, 0], [20.0, 0, 0]])
    m = run_metrics(t, pos, np.array([[0.5, 0, 0], [0.0, 0, 0]]), goals, 0.0, 0.0, [[], []])
    assert m.orbiting == 1
    assert m.goal_speed_m_s == pytest.approx(0.5, rel=1e-3)  # chord vs arc at 0.01 rad steps: 4e-6


def test_effort_constant_acceleration() -> None:
    """|u| = 2 m/s^2 for 3 s (records every 20 ms): integral 4 x 3 = 12 m^2/s^3, exact for the
    rectangle rule on a constant."""
    tr = np.arange(0.0, 3.0, 0.02)
    assert effort(tr, np.tile([0.0, 2.0, 0.0], (len(tr), 1))) == pytest.approx(12.0, rel=1e-9)
    recs = [StepRecord(float(x), np.array([0.0, 2.0, 0.0]), 1e-4) for x in tr]
    t = _t(3.0)
    pos = np.column_stack([0 * t, 0 * t, 0 * t])[:, None, :]
    m = run_metrics(t, pos, pos[0], pos[0], 0.0, 0.0, [recs])
    assert m.effort_m2_s3 == pytest.approx(12.0, rel=1e-9)
    assert m.compute_us == pytest.approx(100.0, rel=1e-9)


def test_arrival_time_needs_to_stay() -> None:
    t = np.arange(6.0)
    d = np.array([5.0, 0.5, 2.0, 0.8, 0.2, 0.1])
    assert arrival_time(t, d, 1.0) == 3.0
    assert math.isnan(arrival_time(t, np.append(d[:-1], 3.0), 1.0))


def _legs(points: list, speed: float) -> np.ndarray:
    """A polyline flown at constant speed, sampled every DT (the points' distances multiples of speed DT)."""
    pts = [np.asarray(points[0], float)]
    for q in points[1:]:
        p0, q = pts[-1], np.asarray(q, float)
        n = int(round(np.linalg.norm(q - p0) / (speed * DT)))
        pts += [p0 + (q - p0) * k / n for k in range(1, n + 1)]
    return np.array(pts)


def test_mission_metrics_hand_worked() -> None:
    """Two hops of 5 s per UAV, no hold (as the paper's mission). A flies (0,0,0) -> (10,0,0)
    -> (10,10,0) at 2 m/s: each target within 1 m from 0.5 s before it, so hops reached at
    4.5 s and 9.5 s, 4.5 s after each departure; its path is the route, ratio 1. B, 50 m away,
    flies its first leg at 1 m/s: within 1 m of (10,50,0) only from 9 s, after that hop's window
    ends at the next departure (5 s), and never at (10,60,0): 0 of 2 hops. So 2 of 4 hops, 1 of
    2 UAVs with every hop, no success; the ratio only over A; deadlocks and orbits not
    applicable. Tolerances: crossing times exact to one sample (DT), lengths to rounding."""
    t = _t(10.0)
    a = _legs([(0, 0, 0), (10, 0, 0), (10, 10, 0)], 2.0)
    b = _legs([(0, 50, 0), (10, 50, 0)], 1.0)
    pos = np.stack([a, b], axis=1)
    assert pos.shape == (len(t), 2, 3)
    hops = [[HopWindow(0.0, 5.0, (0, 0, 0), (10, 0, 0)), HopWindow(5.0, 10.0, (10, 0, 0), (10, 10, 0))],
            [HopWindow(0.0, 5.0, (0, 50, 0), (10, 50, 0)), HopWindow(5.0, 10.0, (10, 50, 0), (10, 60, 0))]]
    m = mission_metrics(t, pos, hops, [[], []])
    assert (m.hops_reached, m.hops_total, m.arrived, m.n) == (2, 4, 1, 2)
    assert m.time_to_goal_s == pytest.approx(4.5, abs=DT)
    assert m.path_ratio == pytest.approx(1.0, abs=1e-9)
    assert not m.success and m.contacts == 0
    assert m.deadlocks is None and m.orbiting is None and math.isnan(m.goal_speed_m_s)
    assert m.min_sep_m == pytest.approx(50.0 - 10.0, abs=1e-9)  # A at (10, 10), B at (10, 50) at the end
    assert math.isnan(hop_reached_time(t, b, hops[1][0], 1.0))  # the same target, a window to 10 s: reached at 9 s
    assert hop_reached_time(t, b, HopWindow(0.0, 10.0, (0, 50, 0), (10, 50, 0)), 1.0) == pytest.approx(9.0, abs=DT)


def test_mission_metrics_every_hop_and_a_contact() -> None:
    """Both UAVs fly their two 10 m hops at 2 m/s, B 0.3 m beside A's path (y = 0.3): every hop
    reached (4 of 4) but the pair stays 0.3 m apart, one contact entry (it starts inside 0.5 m),
    so no success; the separation below 1.5 m the whole 10 s (to one sample)."""
    t = _t(10.0)
    a = _legs([(0, 0, 0), (10, 0, 0), (0, 0, 0)], 2.0)
    b = a + np.array([0.0, 0.3, 0.0])
    pos = np.stack([a, b], axis=1)
    hops = [[HopWindow(0.0, 5.0, tuple(o), tuple(g)), HopWindow(5.0, 10.0, tuple(g), tuple(o))]
            for o, g in (((0, 0, 0), (10, 0, 0)), ((0, 0.3, 0), (10, 0.3, 0)))]
    m = mission_metrics(t, pos, hops, [[], []])
    assert (m.hops_reached, m.hops_total, m.arrived) == (4, 4, 2)
    assert m.contacts == 1 and not m.success
    assert m.time_below_s == pytest.approx(10.0, abs=2 * DT)
    assert m.path_ratio == pytest.approx(1.0, abs=1e-9)


def test_hop_tolerance_is_the_mission_reports() -> None:
    """The multi-hop form counts a hop as the SITL report does (mission.report_flight): the same
    1 m, exactly."""
    from mission.report_flight import HOP_REACHED_M

    assert MetricParams().goal_tol_m == HOP_REACHED_M

"""Minimum-jerk reference: closed-form endpoints and peaks, derivatives by differences.

References: the quintic's closed form (s(0) = 0, s(1) = 1, s'(0) = s'(1) = s''(0) =
s''(1) = 0; peak speed 15/8 |d|/T at tau = 1/2; peak acceleration 10/sqrt(3) |d|/T^2 at
tau = 1/2 -/+ sqrt(3)/6), and central differences of the position (h = 1e-5 s: error
~h^2 |p'''| ~ 1e-8 for the hops used; we assert 1e-6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core import reference as ref


def _schedule():
    P = np.array([[[0.0, 0.0, -10.0], [5.0, 5.0, -10.0]],
                  [[10.0, 0.0, -10.0], [5.0, -15.0, -12.0]],
                  [[10.0, 10.0, -5.0], [5.0, -15.0, -12.0]]])
    return ref.MinJerkSchedule(np.array([0.0, 8.0, 16.0]), P)


def test_endpoints_hold_and_rest():
    """At the waypoint times the reference is at the waypoint at rest; before/after it holds."""
    sch = _schedule()
    for k, t in enumerate(sch.times_s):
        s = ref.sample(sch, float(t))
        np.testing.assert_allclose(s.pos_ned, sch.pos_ned[k], atol=1e-12)
        np.testing.assert_allclose(s.vel_ned, 0.0, atol=1e-12)
        np.testing.assert_allclose(s.acc_ned, 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.sample(sch, -3.0).pos_ned, sch.pos_ned[0])
    np.testing.assert_allclose(ref.sample(sch, 99.0).pos_ned, sch.pos_ned[-1])


def test_peak_speed_and_acceleration():
    """Closed-form peaks of the quintic for a 10 m, 8 s hop."""
    sch = _schedule()
    mid = ref.sample(sch, 4.0)
    assert abs(np.linalg.norm(mid.vel_ned[0]) - 15 / 8 * 10 / 8) < 1e-12
    t_acc = 8.0 * (0.5 - math.sqrt(3) / 6)
    assert abs(np.linalg.norm(ref.sample(sch, t_acc).acc_ned[0]) - 10 / math.sqrt(3) * 10 / 64) < 1e-12


def test_derivatives_by_differences():
    """vel = d pos/dt and acc = d vel/dt by central differences on a grid of times."""
    sch = _schedule()
    h = 1e-5
    for t in np.linspace(0.3, 15.7, 40):
        if abs(t - 8.0) < 1e-3:
            continue
        s = ref.sample(sch, t)
        sp, sm = ref.sample(sch, t + h), ref.sample(sch, t - h)
        np.testing.assert_allclose(s.vel_ned, (sp.pos_ned - sm.pos_ned) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(s.acc_ned, (sp.vel_ned - sm.vel_ned) / (2 * h), atol=1e-6)


def test_bad_schedules_raise():
    """Typed errors for non-increasing times and wrong shapes."""
    with pytest.raises(ref.ReferenceError):
        ref.MinJerkSchedule(np.array([0.0, 0.0]), np.zeros((2, 1, 3)))
    with pytest.raises(ref.ReferenceError):
        ref.MinJerkSchedule(np.array([0.0, 1.0]), np.zeros((3, 1, 3)))

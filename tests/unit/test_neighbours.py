"""Neighbour table: prediction to now, staleness and growth (closed forms), echoes, order."""

from __future__ import annotations

import numpy as np
import pytest

from companion.neighbours import NeighbourConfig, NeighbourReport, NeighbourTable


def rep(sid, t, p, v=(0, 0, 0)):  # type: ignore[no-untyped-def]
    return NeighbourReport(sid, t, np.array(p, float), np.array(v, float), np.full(3, 0.01))


def test_prediction_staleness_and_growth():
    c = NeighbourConfig(predict_horizon_s=0.5, stale_after_s=0.5, accel_bound_m_s2=4.0, max_radius_growth_m=1.5)
    t = NeighbourTable(1, c)
    assert t.update(rep(2, 100.0, (1, 2, 3), (1, 0, 0)))
    v = t.view(100.2)
    np.testing.assert_allclose(v.pos_ned_m[0], [1.2, 2, 3])  # constant velocity, 0.2 s
    assert not v.stale[0] and v.radius_growth_m[0] == 0.0
    v = t.view(101.0)  # 1 s: prediction capped at 0.5 s, held there, stale
    np.testing.assert_allclose(v.pos_ned_m[0], [1.5, 2, 3])
    assert v.stale[0]
    assert v.radius_growth_m[0] == pytest.approx(0.5 * 4.0 * 0.5**2)  # 1/2 a (age - stale_after)^2
    assert t.view(200.0).radius_growth_m[0] == 1.5  # capped, never dropped
    assert t.view(200.0).sysids == (2,)


def test_own_echo_old_and_nonfinite_reports_are_refused():
    t = NeighbourTable(1)
    assert not t.update(rep(1, 1.0, (0, 0, 0)))
    assert t.update(rep(3, 2.0, (0, 0, 0)))
    assert not t.update(rep(3, 1.5, (9, 9, 9)))  # older than what we hold
    assert not t.update(rep(3, 3.0, (np.nan, 0, 0)))
    assert (t.own_echoes, t.out_of_order, t.rejected) == (1, 1, 1)
    np.testing.assert_allclose(t.view(2.0).pos_ned_m[0], 0.0)

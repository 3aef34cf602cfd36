"""sitl_mock.plant.collision: pairwise distances (scipy), closest approach between samples
(closed form), contact events and minimum separation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from sitl_mock.plant import collision as col


def test_pairwise_distances_match_scipy() -> None:
    pos = np.random.default_rng(0).normal(size=(7, 3)) * 5
    np.testing.assert_allclose(col.pairwise_distances(pos), cdist(pos, pos), atol=1e-12)


def test_head_on_pass_between_samples_is_caught() -> None:
    """Two vehicles 3 m apart closing at 7.5 m/s along x, offset 0.3 m in y, sampled at
    50 Hz with the crossing between samples: the true minimum is 0.3 m (closed form of the
    straight-line passage), a contact at 0.5 m, and exactly one contact event."""
    cfg = col.CollisionConfig()
    state = col.CollisionState.initial(2)
    events = []
    for k in range(41):
        t = k * 0.02 + 0.007  # crossing at t = 0.4 s falls between samples
        x = 1.5 - 3.75 * t
        pos = np.array([[x, 0.0, -5.0], [-x, 0.3, -5.0]])
        state, new = col.update(state, pos, t, cfg)
        events.extend(new)
    assert state.min_separation_m == pytest.approx(0.3, abs=1e-12)
    assert state.min_time_s == pytest.approx(0.4, abs=1e-12)
    assert state.min_pair == (0, 1)
    assert len(events) == 1 and (events[0].i, events[0].j) == (0, 1)
    assert events[0].distance_m < 0.5
    assert not state.in_contact.any()  # apart again at the end


def test_contact_counted_once_while_it_lasts_and_again_after_separation() -> None:
    cfg = col.CollisionConfig(contact_distance_m=0.5)
    state = col.CollisionState.initial(3)
    seps = [2.0, 0.4, 0.3, 0.4, 2.0, 2.0, 0.2]
    count = 0
    for k, d in enumerate(seps):
        pos = np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0], [50.0, 0.0, 0.0]])
        # jump positions (no interpolation across the big gaps matters for counting)
        state, new = col.update(state, pos, float(k), cfg)
        count += len(new)
    assert count == 2
    assert len(state.contacts) == 2
    assert state.min_separation_m <= 0.2 + 1e-12


def test_minimum_separation_matches_dense_brute_force() -> None:
    """Reference: scipy cdist on 2001 points of each straight-line interval. The exact
    closest approach can only be smaller than the sampled one, by at most half a
    sub-interval of relative motion (pair displacement per interval < 4 m here, so
    < 4 m / 2000 / 2 = 1 mm): bound 1e-3 m."""
    rng = np.random.default_rng(7)
    cfg = col.CollisionConfig()
    state = col.CollisionState.initial(5)
    p_prev = rng.normal(size=(5, 3)) * 3
    state, _ = col.update(state, p_prev, 0.0, cfg)
    brute = np.inf
    for k in range(1, 30):
        p = p_prev + rng.normal(size=(5, 3)) * 0.5
        for s in np.linspace(0.0, 1.0, 2001):
            q = p_prev + s * (p - p_prev)
            d = cdist(q, q) + np.eye(5) * 1e9
            brute = min(brute, d.min())
        state, _ = col.update(state, p, 0.02 * k, cfg)
        p_prev = p
    assert state.min_separation_m <= brute + 1e-12
    assert brute - state.min_separation_m < 1e-3


def test_closest_approach_matrix_closed_form() -> None:
    """A flies (-1, 0, 0) -> (1, 0, 0), B (0, -1, 0.3) -> (0, 1, 0.3): relative position
    (-1 + 2s, 1 - 2s, -0.3), closest at s = 1/2 with distance 0.3 (closed form)."""
    p0 = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.3]])
    p1 = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.3]])
    d, s = col.closest_approach(p0, p1)
    assert d[0, 1] == pytest.approx(0.3, abs=1e-12) and s[0, 1] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(d, d.T, atol=1e-15)

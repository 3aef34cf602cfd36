"""sitl_mock.plant.wind: 1-cos gust closed form and peak; Dryden variance, correlation and
reproducibility."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_mock.plant.wind import DrydenTurbulence, Gust, WindConfig, WindField, shaping_filter


def test_gust_has_configured_peak_and_one_minus_cos_shape() -> None:
    """Closed form V_m/2 (1 - cos(pi t/d_m)): 0 before start, V_m/2 at d_m/2, V_m exactly at
    d_m and through the hold, mirror decay, 0 after; direction normalized."""
    g = Gust(start_s=50.0, build_up_s=2.0, peak_m_s=5.0, direction_ned=(0.0, 2.0, 0.0), hold_s=3.0, decay_s=1.0)
    assert g.speed_m_s(49.999) == 0.0
    assert g.speed_m_s(51.0) == pytest.approx(2.5, abs=1e-12)
    assert g.speed_m_s(50.5) == pytest.approx(2.5 * (1 - math.cos(math.pi / 4)), abs=1e-12)
    assert g.speed_m_s(52.0) == pytest.approx(5.0, abs=1e-12)
    assert g.speed_m_s(55.0) == 5.0
    assert g.speed_m_s(55.5) == pytest.approx(2.5, abs=1e-12)
    assert g.speed_m_s(56.0) == 0.0
    ts = np.linspace(40.0, 60.0, 20001)
    speeds = np.array([g.speed_m_s(t) for t in ts])
    assert speeds.max() == pytest.approx(5.0, abs=1e-12)
    assert np.all(speeds >= 0.0)
    np.testing.assert_allclose(g.velocity_ned_m_s(53.0), [0.0, 5.0, 0.0], atol=1e-12)


def test_wind_field_sums_mean_and_gusts() -> None:
    cfg = WindConfig(mean_ned_m_s=(1.0, 0.0, 0.0),
                     gusts=(Gust(10.0, 1.0, 5.0, (1.0, 0.0, 0.0)), Gust(10.0, 1.0, 3.0, (0.0, 1.0, 0.0))))
    field = WindField(cfg, np.random.default_rng(0))
    np.testing.assert_allclose(field.at(0.0), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(field.at(20.0), [6.0, 3.0, 0.0], atol=1e-12)
    with pytest.raises(ValueError):
        field.at(5.0)  # backwards


def test_dryden_scales_follow_mil_f_8785c() -> None:
    """MIL-F-8785C low altitude at h = 100 ft, W20 = 10 m/s: L_w = 100 ft,
    L_u = 100/(0.177 + 0.0823)^1.2 ft, sigma_w = 1 m/s, sigma_u = 1/(0.2593)^0.4 m/s."""
    t = DrydenTurbulence(wind_speed_20ft_m_s=10.0, altitude_m=100 * 0.3048)
    base = 0.177 + 0.000823 * 100.0
    np.testing.assert_allclose(t.scales_m(), np.array([100 / base**1.2] * 2 + [100.0]) * 0.3048, rtol=1e-12)
    np.testing.assert_allclose(t.sigmas_m_s(), [1 / base**0.4, 1 / base**0.4, 1.0], rtol=1e-12)


@pytest.mark.parametrize("second_order", [False, True])
def test_shaping_filter_stationary_variance_and_u_correlation(second_order: bool) -> None:
    """The discrete filter's stationary output variance is sigma^2 (discrete Lyapunov);
    first order: autocorrelation at lag k dt is exp(-V k dt / L) (Dryden u), exactly."""
    f = shaping_filter(scale_m=40.0, sigma_m_s=1.3, speed_m_s=5.0, dt_s=0.02, second_order=second_order)
    var = (f.c @ f.p_stationary @ f.c.T).item()
    assert var == pytest.approx(1.3**2, rel=1e-10)
    if not second_order:
        for k in (1, 10, 100):
            corr = (f.c @ np.linalg.matrix_power(f.a, k) @ f.p_stationary @ f.c.T).item() / var
            assert corr == pytest.approx(math.exp(-5.0 * k * 0.02 / 40.0), rel=1e-10)


def test_dryden_sample_sigma_and_reproducibility() -> None:
    """Long run (4000 s at 50 Hz): the sample sigma of each axis matches the configured sigma.
    Samples are correlated over ~L/V (< 9 s here), so the effective sample size is about
    T V / (2 L) >= 200 and the relative standard error of sigma is <= 1/sqrt(2 n_eff) = 5 %;
    the bound is 4 standard errors (20 %). Same seed, same field; another seed differs."""
    turb = DrydenTurbulence(wind_speed_20ft_m_s=8.0, altitude_m=10.0, airspeed_m_s=10.0)
    cfg = WindConfig(mean_ned_m_s=(3.0, 0.0, 0.0), turbulence=turb)

    def run(seed, steps=200000):
        f = WindField(cfg, np.random.default_rng(seed))
        return np.array([f.at(k * 0.02) for k in range(steps)])

    a = run(7)
    sig = turb.sigmas_m_s()
    assert (turb.scales_m() / turb.speed_m_s()).max() < 9.0
    np.testing.assert_allclose(a.std(axis=0), sig, rtol=0.2)
    np.testing.assert_allclose(a.mean(axis=0), [3.0, 0.0, 0.0], atol=4 * sig.max() * math.sqrt(2 * 9.0 / 4000.0))
    np.testing.assert_array_equal(run(7, 500), a[:500])
    assert not np.array_equal(run(8, 500), a[:500])


def test_turbulence_independent_of_query_rate() -> None:
    """Turbulence advances on its own grid: sampling every 2 ms or every 20 ms gives the
    same values at common times (reproducibility whatever the world's physics rate)."""
    cfg = WindConfig(turbulence=DrydenTurbulence(wind_speed_20ft_m_s=5.0))
    fast = WindField(cfg, np.random.default_rng(3))
    slow = WindField(cfg, np.random.default_rng(3))
    fast_vals = {k: fast.at(k * 0.002) for k in range(5001)}
    for k in range(0, 5001, 10):
        np.testing.assert_array_equal(slow.at(k * 0.002), fast_vals[k])

"""The world's per-tick NED -> geodetic conversion (PROJ) against pymap3d, an independent
implementation of the same exact conversion (Bowring/You's iteration on the WGS-84
ellipsoid, not PROJ).

Tolerance: both are exact to well below a millimetre; 1e-9 deg is 0.1 mm of latitude
and 1e-4 m of height, far below the 1e-7 deg (1 cm) resolution of GLOBAL_POSITION_INT's
lat/lon and its 1 mm altitude, so a disagreement here would show on the wire."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from sitl_mock.base.geodesy import NedToGeodetic

ORIGINS = [(47.397742, 8.545594, 488.0), (-33.8688, 151.2093, 10.0), (0.0, 0.0, 0.0),
           (78.2232, 15.6267, -25.0), (37.4, -122.1, 1500.0)]


@pytest.mark.parametrize("origin", ORIGINS)
def test_matches_pymap3d_over_a_swarm_sized_area(origin: tuple[float, float, float]) -> None:
    rng = np.random.default_rng(3)
    ned = rng.uniform([-2000, -2000, -300], [2000, 2000, 5], size=(200, 3))
    lat, lon, h = NedToGeodetic(origin)(ned[:, 0], ned[:, 1], ned[:, 2])
    lat_r, lon_r, h_r = pymap3d.ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], *origin)
    np.testing.assert_allclose(lat, lat_r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lon, lon_r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(h, h_r, rtol=0, atol=1e-4)


def test_the_origin_maps_to_itself_and_north_is_north() -> None:
    """Closed forms: NED (0,0,0) is the origin; 1 km north raises latitude by 1000 m over
    the meridian radius M = a(1-e^2)/(1-e^2 sin^2 lat)^1.5 (WGS-84), to first order."""
    origin = (47.397742, 8.545594, 488.0)
    conv = NedToGeodetic(origin)
    lat, lon, h = conv(np.zeros(1), np.zeros(1), np.zeros(1))
    np.testing.assert_allclose([lat[0], lon[0]], origin[:2], rtol=0, atol=1e-9)
    assert abs(h[0] - origin[2]) < 1e-6  # a geocentric round trip at 6.4e6 m: ~1e-9 m of rounding
    a, e2 = 6378137.0, 6.69437999014e-3
    s = np.sin(np.radians(origin[0]))
    m = a * (1 - e2) / (1 - e2 * s * s) ** 1.5
    lat, lon, _ = conv(np.array([1000.0]), np.zeros(1), np.zeros(1))
    assert abs(lat[0] - origin[0] - np.degrees(1000.0 / m)) < 1e-6  # second order: ~1e-7 deg
    assert abs(lon[0] - origin[1]) < 1e-9

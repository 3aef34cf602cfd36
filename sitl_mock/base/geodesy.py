"""Local NED about a geodetic origin to WGS-84 latitude, longitude and ellipsoid height,
for many points per call, through PROJ (pyproj).

The world converts every vehicle's published position each 20 ms tick. PROJ's pipeline
(NED -> ENU axes, inverse topocentric about the origin to geocentric, inverse geocentric
to geodetic) does that for seven vehicles in about 10 us, where pymap3d's numpy path takes
about 250 us of per-call overhead; both are exact conversions, and the tests hold them to
each other (tests/unit/sitl_mock/test_geodesy.py)."""

from __future__ import annotations

import numpy as np
from pyproj import Transformer


class NedToGeodetic:
    """NED [m] about ``origin_lla`` (lat deg, lon deg, height m) to (lat deg, lon deg, h m)."""

    def __init__(self, origin_lla: tuple[float, float, float]) -> None:
        lat0, lon0, h0 = (float(v) for v in origin_lla)
        self.origin_lla = (lat0, lon0, h0)
        self._t = Transformer.from_pipeline(
            "+proj=pipeline"
            " +step +proj=axisswap +order=2,1,-3"  # NED -> ENU
            f" +step +inv +proj=topocentric +ellps=WGS84 +lat_0={lat0!r} +lon_0={lon0!r} +h_0={h0!r}"
            " +step +inv +proj=cart +ellps=WGS84"  # geocentric -> geodetic (lon, lat rad, h)
            " +step +proj=unitconvert +xy_in=rad +xy_out=deg"
            " +step +proj=axisswap +order=2,1")  # (lon, lat) -> (lat, lon)

    def __call__(self, north_m: np.ndarray, east_m: np.ndarray,
                 down_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lat, lon, h = self._t.transform(np.asarray(north_m, dtype=float), np.asarray(east_m, dtype=float),
                                        np.asarray(down_m, dtype=float))
        return np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(h)

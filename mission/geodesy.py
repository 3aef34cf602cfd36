"""Geodetic <-> local NED conversions for missions, through pymap3d (WGS84).

The local frame is NED at the mission origin (DESIGN §3). Altitudes are AMSL as in
MAVLink's global frames; pymap3d works with ellipsoidal heights, so the origin's AMSL
altitude is used as its height and the geoid undulation is taken as constant over the
mission area (it varies by centimetres over kilometres), which makes local "down"
exact relative to the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import pymap3d

_WGS84 = pymap3d.Ellipsoid.from_name("wgs84")


@dataclass(frozen=True)
class Origin:
    """The mission origin: local NED (0, 0, 0) is here, on the ground."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    """Altitude above mean sea level [m] (MAVLink global frames are AMSL)."""


def ned_to_geodetic(origin: Origin, pos_ned_m: tuple[float, float, float]) -> tuple[float, float, float]:
    """Local NED [m] -> (lat_deg, lon_deg, alt_m AMSL)."""
    n, e, d = pos_ned_m
    lat, lon, alt = pymap3d.ned2geodetic(n, e, d, origin.lat_deg, origin.lon_deg, origin.alt_m, ell=_WGS84)
    return float(lat), float(lon), float(alt)


def geodetic_to_ned(origin: Origin, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) -> local NED [m] relative to the origin."""
    n, e, d = pymap3d.geodetic2ned(lat_deg, lon_deg, alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m, ell=_WGS84)
    return float(n), float(e), float(d)


def enu_to_ned(pos_enu: tuple[float, float, float]) -> tuple[float, float, float]:
    """Local ENU -> local NED (an axis relabelling at the same origin: n = y_enu, e = x_enu, d = -z_enu)."""
    e, n, u = pos_enu
    return (float(n), float(e), 0.0 - float(u) if u else 0.0)

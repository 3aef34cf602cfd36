"""Physical constants and unit conversions, each defined once.

SI inside the stack; degrees, degE7, mm, cm/s and ms appear only at the MAVLink codec
and the YAML edge, converted here. ``sitl_mock`` may import this module (unit
constants are wire-level conventions, not the companion's math).
"""

from __future__ import annotations

import math

G0_M_S2 = 9.80665
"""Standard gravity [m/s^2] (ISO 80000-3; the value PX4 uses as CONSTANTS_ONE_G)."""

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0
DEGE7_PER_DEG = 1e7
MM_PER_M = 1000.0
CM_PER_M = 100.0
MS_PER_S = 1000.0
US_PER_S = 1_000_000.0


def deg_to_degE7(deg: float) -> int:
    """Degrees -> MAVLink degE7 integer (rounded, not truncated)."""
    return int(round(deg * DEGE7_PER_DEG))


def degE7_to_deg(value: int) -> float:
    """MAVLink degE7 integer -> degrees."""
    return value / DEGE7_PER_DEG


def s_to_ms(t_s: float) -> int:
    """Seconds -> integer milliseconds (rounded), as in time_boot_ms."""
    return int(round(t_s * MS_PER_S))


def s_to_us(t_s: float) -> int:
    """Seconds -> integer microseconds (rounded), as in time_usec."""
    return int(round(t_s * US_PER_S))

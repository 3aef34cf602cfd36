"""The world's simulated UTC and SYSTEM_TIME (DESIGN §2 "Mission time").

References: MAVLink SYSTEM_TIME (#2: time_unix_usec [us since 1970], time_boot_ms [ms]);
PX4's onboard and normal stream profiles send it at 1 Hz (PX4_NOTES "Streams"); the
contract that one UTC serves every vehicle of a world, utc = epoch + sim time, so it
follows sim time whatever the wall clock does. Everything here is integer arithmetic,
so comparisons are exact.
"""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest

from sitl_mock.fcu.setpoint import ControlCommand, ControlKind
from sitl_mock.base.clock import (
    TICK_US,
    UTC_EPOCH_MAX_S,
    ClockError,
    parse_seconds_us,
    parse_utc_epoch,
    us_to_seconds_text,
)
from sitl_mock.io.link import MAV, Codec
from sitl_mock.px4.telemetry import GCS_RATES_HZ, ONBOARD_RATES_HZ, Telemetry, VehicleStatus
from sitl_mock.plant.sensors import SensorNoise
from sitl_mock.world import World, WorldConfig, WorldError

SYSTEM_TIME = MAV.MAVLINK_MSG_ID_SYSTEM_TIME
EPOCH_US = 1_700_000_000_250_000


def test_now_is_wall_clock_utc_rounded_to_the_microsecond():
    assert parse_utc_epoch("now", wall_ns=lambda: 1_700_000_000_123_456_499) == 1_700_000_000_123_456
    assert parse_utc_epoch("NOW", wall_ns=lambda: 1_700_000_000_123_456_500) == 1_700_000_000_123_457


@pytest.mark.parametrize("text,us", [
    ("1700000000", 1_700_000_000_000_000),
    ("1700000000.000001", 1_700_000_000_000_001),   # read as a decimal: no float rounding
    ("1.7e9", 1_700_000_000_000_000),
    (str(UTC_EPOCH_MAX_S), UTC_EPOCH_MAX_S * 1_000_000),
])
def test_fixed_epoch_is_read_exactly(text, us):
    assert parse_utc_epoch(text) == us


@pytest.mark.parametrize("text", ["0", "-1", "nan", "inf", "yesterday", "", str(UTC_EPOCH_MAX_S + 1)])
def test_bad_epoch_is_refused(text):
    with pytest.raises(ClockError, match="--utc-epoch"):
        parse_utc_epoch(text)


def test_seconds_text_is_exact_and_round_trips():
    for us in (0, 1, -1, 999_999, -1_500_000, EPOCH_US, 2**52 + 1):
        text = us_to_seconds_text(us)
        assert int(Decimal(text) * 1_000_000) == us
        assert len(text.split(".")[1]) == 6
    assert us_to_seconds_text(-1_500_000) == "-1.500000"
    assert parse_seconds_us("-2.5", "--x") == -2_500_000
    with pytest.raises(ClockError, match="--x"):
        parse_seconds_us("soon", "--x")


@pytest.mark.parametrize("rates", [ONBOARD_RATES_HZ, GCS_RATES_HZ], ids=["onboard", "gcs"])
def test_system_time_is_sent_at_one_hz_on_both_links(rates):
    """One SYSTEM_TIME per simulated second, on the whole seconds (the 20 ms tick grid)."""
    tel = Telemetry(rates)
    when = [k * TICK_US for k in range(10_000_000 // TICK_US) if SYSTEM_TIME in tel.due(k * TICK_US)]
    assert when == [s * 1_000_000 for s in range(10)]


def world(n: int = 3, epoch_us: int = EPOCH_US) -> World:
    return World(WorldConfig(n, utc_epoch_us=epoch_us, noise=SensorNoise(enabled=False)), [0.5] * n)


def test_every_vehicle_publishes_the_same_utc_advancing_with_sim_time():
    w = world()
    off = [ControlCommand(ControlKind.OFF)] * 3
    for k in range(130):  # 2.6 s of sim time, however long it takes on the wall
        samples = w.samples()
        assert {s.time_unix_us for s in samples} == {EPOCH_US + k * TICK_US}
        assert all(s.t_us == k * TICK_US for s in samples)
        w.tick(off, np.array([True] * 3))
    assert w.utc_us == EPOCH_US + 130 * TICK_US


def test_system_time_fields_on_the_wire():
    """time_unix_usec = epoch + sim time, time_boot_ms = sim time (the vehicle's boot clock)."""
    w = world(1)
    for _ in range(61):
        w.tick([ControlCommand(ControlKind.OFF)], np.array([True]))
    (s,) = w.samples()
    st = VehicleStatus(base_mode=0, custom_mode=0, system_status=3, landed_state=1,
                       home_lla=(0.0, 0.0, 0.0), home_ned=(0.0, 0.0, 0.0))
    msg = Telemetry(ONBOARD_RATES_HZ).build(SYSTEM_TIME, s, st)
    (decoded,) = Codec(245).parse_datagram(Codec(1).encode(msg))
    assert decoded.get_type() == "SYSTEM_TIME"
    assert decoded.time_boot_ms == 1220
    assert decoded.time_unix_usec == EPOCH_US + 1_220_000


def test_negative_epoch_is_refused_by_the_world():
    with pytest.raises(WorldError):
        WorldConfig(1, utc_epoch_us=-1)

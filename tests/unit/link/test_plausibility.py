"""The companion's input gate (companion.link.plausibility) and decode_into with it.

Each class of implausible vehicle input named in the gate's docstring is refused, counted
under its reason and leaves the Observations unchanged; plausible input passes. Messages
are pymavlink's own objects, built as the vehicle (PX4, quadrotor) sends them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as m

from companion.agent import Observations
from companion.app import decode_into
from companion.core.ekf import EkfConfig, NavEkf
from companion.link.plausibility import InputGate, InputGateConfig

PX4, QUAD = m.MAV_AUTOPILOT_PX4, m.MAV_TYPE_QUADROTOR
OFFBOARD = 6 << 16


def att(t_ms: int, q=(1.0, 0.0, 0.0, 0.0)):  # type: ignore[no-untyped-def]
    return m.MAVLink_attitude_quaternion_message(t_ms, *q, 0.0, 0.0, 0.0)


def imu(t_us: int, acc=(0.0, 0.0, -9.81), gyro=(0.0, 0.0, 0.0)):  # type: ignore[no-untyped-def]
    return m.MAVLink_highres_imu_message(t_us, *acc, *gyro, 0, 0, 0, 0, 0, 0, 20.0, 0xFFFF)


def pos(t_ms: int, p=(0.0, 0.0, -5.0), v=(0.0, 0.0, 0.0)):  # type: ignore[no-untyped-def]
    return m.MAVLink_local_position_ned_message(t_ms, *p, *v)


def hb(custom_mode: int = OFFBOARD, autopilot: int = PX4, vtype: int = QUAD, base_mode: int = 129, version: int = 3):  # type: ignore[no-untyped-def]
    return m.MAVLink_heartbeat_message(vtype, autopilot, base_mode, custom_mode, 4, version)


def home(x: float = 0.0, lat_e7: int = 473977420, alt_mm: int = 488000):  # type: ignore[no-untyped-def]
    return m.MAVLink_home_position_message(lat_e7, 85455940, alt_mm, x, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0)


@pytest.fixture
def gate() -> InputGate:
    return InputGate(autopilot=PX4, vehicle_type=QUAD)


def test_plausible_stream_passes(gate):
    o = Observations()
    msgs = [hb(), home(), m.MAVLink_system_time_message(1_700_000_000_000_000, 1000)]
    for k in range(10):
        msgs += [imu(1_000_000 + 20_000 * k), att(1000 + 20 * k), pos(1000 + 20 * k)]
    assert all(decode_into(o, x, gate) for x in msgs)
    assert gate.rejected == 0 and len(o.imu) == len(o.attitude) == len(o.position) == 10
    assert o.status is not None and o.home is not None and o.system_time is not None


@pytest.mark.parametrize("msg, reason", [
    (imu(1_000_000, acc=(math.nan, 0.0, -9.81)), "non_finite"),
    (imu(1_000_000, gyro=(0.0, math.inf, 0.0)), "non_finite"),
    (att(1000, q=(0.0, 0.0, 0.0, 0.0)), "bad_quaternion"),
    (att(1000, q=(2.0, 0.0, 0.0, 0.0)), "bad_quaternion"),
    (att(1000, q=(math.nan, 0.0, 0.0, 1.0)), "non_finite"),
    (pos(1000, p=(math.inf, 0.0, 0.0)), "non_finite"),
    (pos(1000, p=(3.0e38, 0.0, 0.0)), "implausible"),
    (pos(1000, v=(0.0, 500.0, 0.0)), "implausible"),
    (home(x=math.nan), "non_finite"),
    (home(lat_e7=2_000_000_000), "implausible"),
    (home(alt_mm=-2_000_000_000), "implausible"),
    (hb(custom_mode=0xFF << 16), "implausible"),       # no such PX4 main mode
    (hb(custom_mode=OFFBOARD | 7), "implausible"),     # PX4 leaves the low 16 bits zero
    (hb(autopilot=m.MAV_AUTOPILOT_ARDUPILOTMEGA), "implausible"),
    (hb(vtype=m.MAV_TYPE_ONBOARD_CONTROLLER), "implausible"),
    (hb(base_mode=128), "implausible"),                # custom mode flag missing
    (hb(version=0), "implausible"),
    (m.MAVLink_system_time_message(10**18 * 9, 1000), "implausible"),  # UTC after 2100
    (m.MAVLink_command_ack_message(400, 200, 0, 0, 1, 191), "implausible"),
])
def test_implausible_message_refused_and_counted(gate, msg, reason):
    o = Observations()
    assert not decode_into(o, msg, gate)
    assert gate.counts == {reason: 1}
    assert o == Observations()


def test_time_backwards_and_jump_refused_then_rejoined(gate):
    o = Observations()
    assert decode_into(o, att(10_000), gate)
    assert not decode_into(o, att(9_000), gate)                # backwards
    assert not decode_into(o, att(4_000_000_000), gate)        # ~46 days ahead
    assert decode_into(o, att(10_000), gate)                   # equal: the start-up hold's repeated tick
    assert decode_into(o, att(10_020), gate)
    assert gate.counts == {"time_backwards": 1, "time_jump": 1}
    # the vehicle's clock really moved on (a 3 s link gap): a consistent run re-anchors it
    n = gate.cfg.rejoin_samples
    results = [decode_into(o, att(13_000 + 20 * k), gate) for k in range(n)]
    assert results == [False] * (n - 1) + [True]
    assert decode_into(o, att(13_000 + 20 * n), gate)


def test_random_times_never_rejoin(gate):
    rng = np.random.default_rng(3)
    assert decode_into(Observations(), att(10_000), gate)
    t = rng.integers(2_000_000, 2**32, 2000)
    assert not any(decode_into(Observations(), att(int(x)), gate) for x in t)


def test_home_shift_and_utc_shift_refused(gate):
    o = Observations()
    assert decode_into(o, home(), gate)
    assert decode_into(o, home(x=0.5), gate)                      # re-set at arming, on the spot
    assert not decode_into(o, home(x=50.0), gate)
    assert decode_into(o, m.MAVLink_system_time_message(1_700_000_000_000_000, 1000), gate)
    assert decode_into(o, m.MAVLink_system_time_message(1_700_000_001_000_000, 2000), gate)
    assert not decode_into(o, m.MAVLink_system_time_message(1_700_000_900_000_000, 3000), gate)
    assert gate.counts == {"implausible": 1, "time_jump": 1}


def test_config_rejects_nonsense():
    with pytest.raises(ValueError, match="max_speed_m_s"):
        InputGateConfig(max_speed_m_s=math.nan)


def test_ekf_rejects_jumps_no_airframe_makes():
    """A spoofed position 1 km away or a 500 m/s velocity is implausible (counted), not gated:
    a run of them cannot trigger the gate reset that follows a genuine estimator reset."""
    ekf = NavEkf(EkfConfig())
    q = np.array([1.0, 0.0, 0.0, 0.0])
    ekf.update_attitude(0.0, q)
    ekf.update_position(0.0, np.array([0.0, 0.0, -5.0]), np.zeros(3))
    assert ekf.initialized
    g = np.zeros(3)
    a = np.array([0.0, 0.0, -9.80665])
    for k in range(1, 60):
        t = 0.02 * k
        ekf.predict_imu(t, g, a)
        ekf.update_attitude(t, q)
        ekf.update_position(t, np.array([1000.0, 0.0, -5.0]), np.zeros(3))
        ekf.update_position(t + 1e-3, np.zeros(3) - [0, 0, 5.0], np.array([500.0, 0.0, 0.0]))
    c = ekf.counters
    assert c.rejected_implausible == 2 * 59 and c.gate_resets == 0 and c.position_gated == 0
    assert c.rejected_total >= 2 * 59
    np.testing.assert_allclose(ekf.estimate().pos_ned_m, [0.0, 0.0, -5.0], atol=0.05)

"""The mock's estimator-like outputs: the optional Gauss-Markov position error, the local
frame about each vehicle's spawn point, and how both are chosen.

References:
- A first-order Gauss-Markov process e' = -e / tau + w of stationary std sigma has
  variance sigma^2 and autocorrelation exp(-|lag| / tau) (its exact discretisation,
  sitl_mock.plant.sensors); checked on the statistics of a long run, not on the formula.
- PX4 SITL multi-vehicle: each instance's EKF origin is where it booted (GPS_GLOBAL_ORIGIN,
  PX4 src/modules/mavlink/streams/GPS_GLOBAL_ORIGIN.hpp sends ref_lat/ref_lon/ref_alt
  of vehicle_local_position); LOCAL_POSITION_NED, HOME_POSITION's x/y/z and POSITION_TARGET_
  LOCAL_NED are local to it.
- Mission files name file, line and field in every error (mission.source).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest

from companion.app import UNUSED_STREAMS
from harness.vehicle import DECODED_IDS
from mission.model import parse_mission
from mission.source import MissionError
from sitl_mock.cli import CliError, parse_args
from sitl_mock.io.link import MAV
from sitl_mock.plant.sensors import SensorNoise, SensorSuite
from sitl_mock.px4.telemetry import ONBOARD_RATES_HZ, Telemetry, VehicleStatus
from sitl_mock.samples import EstimatorOrigin, PositionSetpointSample, TelemetrySample
from sitl_mock.world import World, WorldConfig

REPO = Path(__file__).resolve().parents[3]
HEADON = REPO / "missions" / "headon_2.yaml"


def _gm_run(tau_s: float, n_vehicles: int, steps: int, seed: int = 7) -> np.ndarray:
    noise = SensorNoise(position_model="gauss_markov", position_tau_s=tau_s)
    suite = SensorSuite(n_vehicles, noise, np.random.default_rng(seed))
    zero = np.zeros((n_vehicles, 3))
    return np.stack([suite.position(zero, 0.02) for _ in range(steps)])  # (steps, N, 3) errors


def test_gauss_markov_error_has_its_sigma_and_correlation_time():
    """tau = 1 s sampled every 20 ms for 1000 s, 10 vehicles x 3 axes: 30 independent
    series of 1000 s / (2 tau) = 500 effective samples each, 15000 in all, so the sample
    std is within 1/sqrt(2 * 15000) = 0.6 % of sigma (1 sigma): checked to 3 %; the
    autocorrelation at lag tau (exp(-1) = 0.368) has a standard error of about
    sqrt(1/15000) = 0.008: checked to 0.04."""
    err = _gm_run(1.0, 10, 50_000)
    assert err.std() == pytest.approx(1.0, rel=0.03)
    x = err.reshape(err.shape[0], -1)
    x = x - x.mean(axis=0)
    lag = 50  # 1 s
    rho = float((x[:-lag] * x[lag:]).mean() / (x * x).mean())
    assert rho == pytest.approx(math.exp(-1.0), abs=0.04)
    # smooth: one-tick steps are far smaller than white noise's sqrt(2) sigma
    step = np.diff(err, axis=0).std()
    assert step == pytest.approx(math.sqrt(2.0 * (1.0 - math.exp(-0.02))), rel=0.03)


def test_gauss_markov_starts_stationary_and_white_is_unchanged():
    """The first sample already has the stationary spread (no warm-up transient); the
    default model is the paper's white noise and draws exactly what it drew before (the
    same numbers as sensors.noisy_position with the same generator)."""
    first = np.stack([_gm_run(60.0, 200, 1, seed=s)[0] for s in range(20)])
    assert first.std() == pytest.approx(1.0, rel=0.05)  # 12000 draws: 0.6 % std error
    white = SensorSuite(4, SensorNoise(), np.random.default_rng(3))
    ref = np.random.default_rng(3)
    x = np.ones((4, 3))
    np.testing.assert_array_equal(white.position(x), x + ref.normal(0.0, 1.0, (4, 3)))


@pytest.mark.parametrize("model,tau", [("pink", None), ("gauss_markov", -1.0), ("gauss_markov", math.inf)])
def test_bad_noise_settings_are_refused(model: str, tau: float | None):
    kwargs = {} if tau is None else {"position_tau_s": tau}
    with pytest.raises(ValueError, match="position noise"):
        SensorNoise(position_model=model, **kwargs)


def _mission_with(sensors_yaml: str) -> str:
    return HEADON.read_text() + "\n" + sensors_yaml


def test_mission_sensors_field_reaches_the_mock(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(_mission_with("sensors:\n  position_noise: gauss_markov\n  position_noise_tau_s: 20\n"))
    noise = parse_args(["--mission", str(path)]).world.noise
    assert (noise.position_model, noise.position_tau_s) == ("gauss_markov", 20.0)
    # the command line wins over the file
    noise = parse_args(["--mission", str(path), "--position-noise", "gauss_markov",
                        "--position-noise-tau-s", "5"]).world.noise
    assert noise.position_tau_s == 5.0
    assert parse_args(["--mission", str(HEADON)]).world.noise.position_model == "white"  # default


@pytest.mark.parametrize("block,field,expected", [
    ("sensors:\n  position_noise: pink\n", "sensors.position_noise", "one of white, gauss_markov"),
    ("sensors:\n  position_noise: gauss_markov\n  position_noise_tau_s: -3\n", "sensors.position_noise_tau_s",
     "> 0"),
    ("sensors:\n  position_noise_tau_s: 30\n", "sensors.position_noise_tau_s", "gauss_markov"),
    ("sensors:\n  position_nois: white\n", "sensors.position_nois", "position_noise"),
])
def test_bad_sensors_field_names_file_line_and_field(block: str, field: str, expected: str):
    text = _mission_with(block)
    with pytest.raises(MissionError) as exc:
        parse_mission(text, "m.yaml")
    issue = exc.value.first
    key = field.rsplit(".", 1)[1]
    row = next(i for i, t in enumerate(text.splitlines(), 1) if t.strip().startswith(key + ":"))
    assert (issue.file, issue.field, issue.line) == ("m.yaml", field, row)
    assert expected in str(issue)


def test_cli_refuses_tau_without_the_model():
    with pytest.raises(CliError, match="needs --position-noise gauss_markov"):
        parse_args(["--position-noise-tau-s", "10"])


def test_estimator_origin_is_the_spawn_point_and_local_frames_follow_it():
    """Vehicle 2 spawned at (6, -3, 0): its origin's geodetic position is that point about
    the world origin (pymap3d, independent of the mock's own conversion path); its local
    position, home and position target are world minus spawn; GPS_GLOBAL_ORIGIN carries the
    origin in degE7 and mm."""
    cfg = WorldConfig(2, start_ned=((0.0, 0.0, 0.0), (6.0, -3.0, 0.0)))
    origins = cfg.estimator_origins()
    assert origins[1].ned_m == (6.0, -3.0, 0.0)
    assert origins[1].lla == pytest.approx(pymap3d.ned2geodetic(6.0, -3.0, 0.0, *cfg.origin_lla), abs=1e-12)
    tel = Telemetry(ONBOARD_RATES_HZ, origin=origins[1])
    s = TelemetrySample(0, (7.0, -1.0, -2.0), (0.5, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3,
                        (0.0,) * 3, 0.0, 0.0, 490.0, 2.0,
                        pos_sp=PositionSetpointSample((8.0, -3.0, math.nan), (0.0, 0.0, 0.5), 0.3))
    st = VehicleStatus(0, 0, 3, 1, origins[1].lla, (6.0, -3.0, 0.0))  # type: ignore[arg-type]
    lpn = tel.build(MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED, s, st)
    assert (lpn.x, lpn.y, lpn.z) == (1.0, 2.0, -2.0)
    home = tel.build(MAV.MAVLINK_MSG_ID_HOME_POSITION, s, st)
    assert (home.x, home.y, home.z) == (0.0, 0.0, 0.0)
    pt = tel.build(MAV.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, s, st)
    assert (pt.x, pt.y) == (2.0, 0.0) and math.isnan(pt.z)
    assert pt.type_mask & MAV.POSITION_TARGET_TYPEMASK_Z_IGNORE and not pt.type_mask & 0x3
    alt = tel.build(MAV.MAVLINK_MSG_ID_ALTITUDE, s, st)
    assert alt.altitude_local == 2.0
    o = tel.build(MAV.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, s, st)
    lat, lon, h = origins[1].lla  # type: ignore[misc]
    assert (o.latitude, o.longitude, o.altitude) == (round(lat * 1e7), round(lon * 1e7), round(h * 1000))
    assert tel.build(MAV.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, s, st) is None  # PX4: only when it changes
    assert tel.build(MAV.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, s, st, requested=True) is not None


def test_offboard_local_target_is_about_the_vehicles_origin():
    """A LOCAL_NED position target (1, 2, -3) sent to the vehicle spawned at (6, -3, 0) is
    flown at world (7, -1, -3) (PX4: the setpoint is in the vehicle's local frame)."""
    from sitl_mock.px4.offboard_input import OffboardInput

    off = OffboardInput(2, 1, (6.0, -3.0, 0.0))
    msg = MAV.MAVLink_set_position_target_local_ned_message(0, 2, 1, MAV.MAV_FRAME_LOCAL_NED, 0x0DF8,
                                                            1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.0, 0.0)
    assert off.on_position_target(msg, 0.0, (1.0, 0.0, 0.0, 0.0)) is None
    assert off.command(False, -1.0).pos_ned == (7.0, -1.0, -3.0)


def test_world_samples_carry_the_setpoints_only_while_their_loops_run():
    w = World(WorldConfig(1, noise=SensorNoise(enabled=False)), [0.5])
    (s,) = w.samples()
    assert s.att_sp is None and s.pos_sp is None  # motors off: neither loop runs
    assert s.estimator.pos_horiz_ratio == 0.0 and s.estimator.pos_horiz_accuracy_m == 0.0  # exact truth


def test_companion_switches_off_every_fast_onboard_stream_it_does_not_read():
    """PX4's onboard streams at 10 Hz or more that the companion does not decode (the
    harness lists what companion.app.decode_into reads) are switched off at connect."""
    fast_unread = {mid for mid, hz in ONBOARD_RATES_HZ.items() if hz >= 10 and mid not in DECODED_IDS}
    assert fast_unread == set(UNUSED_STREAMS)

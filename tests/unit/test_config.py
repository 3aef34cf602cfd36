"""The one mapping of a mission file onto the companion's FlightConfig: every controller
key reaches the code that flies. Reference: the values written in the mission files."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from companion.config import ConfigError, from_mission, parse_gp_mode
from mission.model import load_mission

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["aerial_filming", "headon_2"])
def test_every_controller_key_reaches_the_flight_config(name):
    path = REPO / "missions" / f"{name}.yaml"
    raw = yaml.safe_load(path.read_text())
    c, air = raw["controller"], next(iter(raw["airframes"].values()))
    fc = from_mission(load_mission(path), 1)
    n, k = fc.nav, fc.ctrl
    assert (n.k, n.x_threshold, n.a0, n.lambda_rvf, n.sigma_rvf) == (c["k"], c["X"], c["a0"], c["lambda"], c["sigma"])
    assert n.radius_m == c["safety_distance_m"] / 2
    assert (n.sensing_radius_m, n.max_neighbours) == (c["sensing_radius_m"], c["max_neighbours"])
    assert (n.w_rot, list(n.g_hat), n.length_m) == (c["attitude_weight"], c["attitude_axis_weights"], c["position_scale_m"])
    assert (k.gain_K, k.theta_c) == (c["gain_K"], c["gain_c"])
    assert (k.damping_lin_1_s, k.damping_rot_1_s, k.theta_floor) == (
        c["damping_linear_1_s"], c["damping_angular_1_s"], c["theta_floor"])
    assert (k.mass_kg, list(k.inertia_kg_m2)) == (air["mass_kg"], air["inertia_kg_m2"])
    assert k.max_lin_accel_m_s2 == pytest.approx(9.80665 + air["max_accel_m_s2"])
    cam = c["camera"]
    if cam["enabled"]:
        assert n.camera.half_angle_rad == pytest.approx(math.radians(cam["half_angle_deg"]))
        assert n.camera.range_m == cam["range_m"]
    else:
        assert n.camera is None
    g, L = c["gp"], fc.learner
    assert (L.window_n, L.sample_hz, L.confidence_delta, L.refit_period_s, L.ard) == (
        g["window_n"], g["sample_hz"], g["confidence_delta"], g["refit_period_s"], g["kernel"] == "se_ard")
    assert L.learn == g["enabled"]
    assert L.switch_on_s == (g["switch_on_s"] if g["enabled"] else None)


def test_overrides_and_refusals(tmp_path):
    m = load_mission(REPO / "missions" / "aerial_filming.yaml")
    assert from_mission(m, 3, camera=False).nav.camera is None
    assert from_mission(m, 3, gp_mode="off").learner.switch_on_s is None
    assert from_mission(m, 3, gp_mode="on").learner.switch_on_s == -math.inf
    assert from_mission(m, 3, gp_mode="at=12.5").learner.switch_on_s == 12.5
    assert from_mission(m, 3, mass_kg=1.5).ctrl.mass_kg == 1.5
    with pytest.raises(ConfigError, match="sysid 9"):
        from_mission(m, 9)
    for bad in ("maybe", "at=x", "at=inf"):
        with pytest.raises(ConfigError, match="--gp"):
            parse_gp_mode(bad)
    text = (REPO / "missions" / "aerial_filming.yaml").read_text().replace("forgetting_factor: 1.0", "forgetting_factor: 0.9")
    assert "forgetting_factor: 0.9" in text
    p = tmp_path / "ff.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match="forgetting_factor"):
        from_mission(load_mission(p), 1)

"""The companion's one controller configuration, and the one place a mission file maps onto it.

``FlightConfig`` bundles every typed parameter the agent flies with:

- ``nav``: the navigation function (companion.core.navfn.NavParams, camera term inside),
- ``ctrl``: the control law (companion.core.control.ControlParams; its mass and inertia
  are the companion's *model* of the airframe, which may differ from the truth the mock
  simulates: that difference is what the GP learns),
- ``quad``: the quadrotor mapping (companion.core.quad_mapping.QuadParams),
- ``learner``: the online GP (companion.learner.LearnerConfig),
- ``mission``: take-off, start agreement and landing (MissionFlightConfig).

``from_mission(mission, sysid)`` is the mapping of a mission YAML onto it. Every key of the
file's ``controller`` section reaches the code that flies:

| mission key | becomes |
|---|---|
| k, X, a0, lambda, sigma | nav.k, nav.x_threshold, nav.a0, nav.lambda_rvf, nav.sigma_rvf |
| safety_distance_m | nav.radius_m = safety_distance_m / 2 |
| sensing_radius_m, max_neighbours | nav.sensing_radius_m, nav.max_neighbours |
| attitude_weight, attitude_axis_weights, position_scale_m | nav.w_rot, nav.g_hat, nav.length_m |
| gain_K, gain_c | ctrl.gain_K, ctrl.theta_c |
| damping_linear_1_s, damping_angular_1_s, theta_floor | ctrl.damping_lin_1_s, ctrl.damping_rot_1_s, ctrl.theta_floor |
| camera.{half_angle_deg, range_m, enabled} | nav.camera (None when disabled) |
| gp.{enabled, switch_on_s, window_n, sample_hz, kernel, forgetting_factor, confidence_delta, refit_period_s} | learner.* |
| airframes[vehicle].mass_kg, inertia_kg_m2 | ctrl.mass_kg, ctrl.inertia_kg_m2 (the model) |
| airframes[vehicle].max_accel_m_s2 | ctrl.max_lin_accel_m_s2 = g + max_accel_m_s2 |

``forgetting_factor`` other than 1 is refused (the window slides, it does not decay), so
no key is parsed and then ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from companion.core import control as ctl
from companion.core import navfn
from companion.core.camera import CameraParams
from companion.core.quad_mapping import QuadParams
from companion.learner import LearnerConfig


class ConfigError(ValueError):
    """A mission or option that the companion cannot fly with."""


@dataclass(frozen=True)
class MissionFlightConfig:
    """Take-off to the start pose, start agreement, landing (units in names)."""

    takeoff_speed_m_s: float = 1.5
    """Mean speed of the climb from the ground to the start pose (min-jerk profile)."""
    min_leg_s: float = 3.0
    """Shortest take-off or landing leg [s]."""
    start_lead_s: float = 3.0
    """A ready companion proposes the mission start this far ahead of its UTC now."""
    land_height_m: float = 0.4
    """At the end, the law flies down to this height above the ground, then AUTO.LAND takes over."""
    ready_radius_m: float = 1.0
    """Within this of the start pose (estimate) a vehicle counts as ready."""
    bus_rate_hz: float = 25.0
    """ODOMETRY on the swarm bus (PX4 publishes ODOMETRY at 30 Hz on its onboard link)."""
    position_timeout_s: float = 0.5
    """No LOCAL_POSITION_NED for this long (15 samples of PX4's 30 Hz stream): the EKF dead-
    reckons on the IMU and the companion holds where its estimate is until fixes return."""
    start_utc_s: float | None = None
    """Mission t = 0 as UTC [s since the Unix epoch]; None = agreed over the swarm bus."""


@dataclass(frozen=True)
class FlightConfig:
    """Everything the agent flies with (module docstring)."""

    nav: navfn.NavParams = field(default_factory=navfn.NavParams)
    ctrl: ctl.ControlParams = field(default_factory=ctl.ControlParams)
    quad: QuadParams = field(default_factory=QuadParams)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    mission: MissionFlightConfig = field(default_factory=MissionFlightConfig)


def from_mission(mission, sysid: int, *, camera: bool | None = None, gp_mode: str | None = None,  # type: ignore[no-untyped-def]
                 mass_kg: float | None = None) -> FlightConfig:
    """The FlightConfig of vehicle ``sysid`` in a loaded ``mission.model.Mission``.

    ``camera`` False removes the camera term (an ablation); ``gp_mode`` 'off', 'on' or
    'at=SECONDS' overrides the file's ``gp.switch_on_s``; ``mass_kg`` overrides the model
    mass (to fly with a deliberate model error).
    """
    c = mission.controller
    try:
        vehicle = mission.vehicle(sysid)
    except KeyError as exc:
        raise ConfigError(str(exc).strip("'\"")) from None
    air = vehicle.airframe
    cam = None
    if c.camera.enabled and camera is not False:
        defaults = CameraParams()
        cam = CameraParams(half_angle_rad=math.radians(c.camera.half_angle_deg), range_m=c.camera.range_m,
                           fade_start_m=min(defaults.fade_start_m, 0.5 * c.camera.range_m))
    try:
        nav = navfn.NavParams(
            k=c.k, x_threshold=c.X, a0=c.a0, lambda_rvf=c.lambda_, sigma_rvf=c.sigma, radius_m=c.radius_m,
            sensing_radius_m=c.sensing_radius_m, max_neighbours=c.max_neighbours, w_rot=c.attitude_weight,
            g_hat=tuple(c.attitude_axis_weights), length_m=c.position_scale_m, camera=cam)
        base = ctl.ControlParams()
        ctrl = replace(base, mass_kg=float(mass_kg if mass_kg is not None else air.mass_kg),
                       inertia_kg_m2=tuple(air.inertia_kg_m2), gain_K=c.gain_K, theta_c=c.gain_c,
                       damping_lin_1_s=c.damping_linear_1_s, damping_rot_1_s=c.damping_angular_1_s,
                       theta_floor=c.theta_floor, max_lin_accel_m_s2=base.gravity_m_s2 + air.max_accel_m_s2,
                       max_speed_m_s=air.max_speed_m_s)
    except ValueError as exc:
        raise ConfigError(f"controller parameters: {exc}") from None
    g = c.gp
    if g.forgetting_factor != 1.0:
        raise ConfigError(f"gp.forgetting_factor {g.forgetting_factor}: only 1.0 (a sliding window) is flown")
    switch_on = g.switch_on_s if g.enabled else None
    if gp_mode is not None:
        switch_on = parse_gp_mode(gp_mode)
    learner = LearnerConfig(learn=g.enabled or gp_mode not in (None, "off"), switch_on_s=switch_on,
                            window_n=g.window_n, sample_hz=g.sample_hz, ard=g.kernel == "se_ard",
                            confidence_delta=g.confidence_delta, refit_period_s=g.refit_period_s)
    return FlightConfig(nav=nav, ctrl=ctrl, learner=learner)


def parse_gp_mode(text: str) -> float | None:
    """'off' -> None (never compensate), 'on' -> -inf (from the start), 'at=S' -> S [mission s]."""
    if text == "off":
        return None
    if text == "on":
        return -math.inf
    if text.startswith("at="):
        try:
            value = float(text[3:])
        except ValueError:
            raise ConfigError(f"--gp {text!r}: expected at=SECONDS") from None
        if not math.isfinite(value):
            raise ConfigError(f"--gp {text!r}: the time must be finite")
        return value
    raise ConfigError(f"--gp {text!r}: expected off, on or at=SECONDS")

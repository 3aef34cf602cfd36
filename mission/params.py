"""Controller parameters and simulated disturbances of a mission (frozen dataclasses + readers).

Names follow DESIGN §4 and the paper (k, X, a0, lambda, sigma, r_i); units are in the
key names. The YAML keys are the field names, except ``lambda`` (``lambda_`` here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mission.geodesy import enu_to_ned
from mission.source import Mapping, Node

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class CameraParams:
    half_angle_deg: float
    """Half-angle of the camera cone around body +x [deg] (PAPER_NOTES 5: 45 deg default)."""
    range_m: float
    """Neighbours farther than this are not filmed [m]."""
    enabled: bool = True
    """Camera-occlusion relation in the potential on/off."""


@dataclass(frozen=True)
class GpParams:
    enabled: bool
    switch_on_s: float | None
    """Mission time at which GP compensation starts [s]; None: learn but never compensate."""
    window_n: int
    """Training points kept (the paper's n = 250)."""
    sample_hz: float
    """Rate at which residuals enter the window [Hz] (PAPER_NOTES 14: ~10 Hz)."""
    kernel: str
    """'se_iso' (the paper) or 'se_ard'."""
    forgetting_factor: float
    """Weight kept per new sample for old data, in (0, 1]; 1 = plain sliding window."""
    confidence_delta: float
    """Lemma 1's delta (paper §IV): the bound holds with probability >= delta, e.g. 0.95."""
    refit_period_s: float
    """Hyperparameters re-optimized (marginal likelihood) this often [s], off the hot path."""


@dataclass(frozen=True)
class ControllerParams:
    """The navigation-function controller (DESIGN §4) and its learning part."""

    k: float
    X: float
    """G threshold of f_i; the paper requires G_i > X at every target configuration."""
    a0: float
    lambda_: float
    sigma: float
    safety_distance_m: float
    """r_i + r_j, the distance the potential keeps (the paper's 1.5 m; PAPER_NOTES 6)."""
    sensing_radius_m: float
    """d_c: neighbours inside take part in the relations; beta saturates beyond (PAPER_NOTES 2)."""
    max_neighbours: int
    attitude_weight: float
    """w_R on the attitude distance."""
    attitude_axis_weights: Vec3
    """Diagonal of G-hat, distinct entries (PAPER_NOTES 1)."""
    position_scale_m: float
    """l: gamma's position term is ||q - q_d||^2 / l^2."""
    gain_K: float
    gain_c: float
    """theta's c, must exceed K (Theorem 1)."""
    damping_linear_1_s: float
    damping_angular_1_s: float
    theta_floor: float
    """Floor of tanh(<xi, xi>) in theta's denominator (PAPER_NOTES 8), dimensionless."""
    camera: CameraParams
    gp: GpParams

    @property
    def radius_m(self) -> float:
        """r_i, equal for every agent: half the safety distance."""
        return self.safety_distance_m / 2.0


@dataclass(frozen=True)
class Gust:
    """A 1 - cos discrete gust as the mission file states it: rising over build_up_s to
    peak_m_s, held hold_s, then the mirror image back to 0 (MIL-F-8785C discrete gust
    shape). The profile itself is computed where the air is simulated, sitl_mock.plant.wind.Gust."""

    start_s: float
    build_up_s: float
    hold_s: float
    peak_m_s: float
    direction_ned: Vec3
    """Unit vector the air moves towards, NED."""



@dataclass(frozen=True)
class Turbulence:
    model: str
    """'dryden'."""
    intensity_m_s: float
    length_scale_m: float


@dataclass(frozen=True)
class Wind:
    mean_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    gusts: tuple[Gust, ...] = ()
    turbulence: Turbulence | None = None


@dataclass(frozen=True)
class Wrench:
    """A force/torque step applied to some vehicles from start_s for duration_s (None: to the end)."""

    start_s: float
    duration_s: float | None
    sysids: tuple[int, ...]
    """Vehicles affected; empty means all."""
    force_ned_n: Vec3
    torque_frd_nm: Vec3


@dataclass(frozen=True)
class Disturbances:
    wind: Wind = Wind()
    wrenches: tuple[Wrench, ...] = ()


_CONTROLLER = {
    "k": "the potential's exponent k > 0", "X": "G threshold X > 0", "a0": "f_i(0) = a0 > 0",
    "lambda": "lambda > 0", "sigma": "sigma > 0",
    "safety_distance_m": "r_i + r_j in metres", "sensing_radius_m": "d_c in metres",
    "max_neighbours": "an integer >= 1", "attitude_weight": "w_R >= 0",
    "attitude_axis_weights": "[g1, g2, g3], distinct, > 0", "position_scale_m": "l in metres",
    "gain_K": "K > 0", "gain_c": "c > K", "damping_linear_1_s": "linear damping in 1/s",
    "damping_angular_1_s": "angular damping in 1/s", "theta_floor": "a number in (0, 1]",
    "camera": "a mapping with half_angle_deg, range_m, enabled", "gp": "the GP settings",
}
_CAMERA = {"half_angle_deg": "cone half-angle in degrees (0, 90)", "range_m": "range in metres",
           "enabled": "true or false"}
_GP = {"enabled": "true or false", "switch_on_s": "mission time in seconds, or null for never",
       "window_n": "an integer >= 2", "sample_hz": "Hz", "kernel": "se_iso or se_ard",
       "forgetting_factor": "a number in (0, 1]", "confidence_delta": "probability the GP bound holds, in (0, 1)",
       "refit_period_s": "seconds"}
_DIST = {"wind": "a mapping with mean_enu_m_s or mean_ned_m_s, gusts, turbulence",
         "wrenches": "a list of force/torque steps"}
_WIND = {"mean_enu_m_s": "[east, north, up] in m/s", "mean_ned_m_s": "[north, east, down] in m/s",
         "gusts": "a list of 1-cos gusts", "turbulence": "a mapping with model, intensity_m_s, length_scale_m"}
_GUST = {"start_s": "seconds", "build_up_s": "seconds", "hold_s": "seconds", "peak_m_s": "m/s",
         "direction_enu": "[east, north, up] unit vector", "direction_ned": "[north, east, down] unit vector"}
_TURB = {"model": "dryden", "intensity_m_s": "m/s", "length_scale_m": "metres"}
_WRENCH = {"start_s": "seconds", "duration_s": "seconds or null (until the end)",
           "sysids": "a list of sysids or 'all'", "force_ned_n": "[north, east, down] in newtons",
           "force_enu_n": "[east, north, up] in newtons", "torque_frd_nm": "[x, y, z] body FRD in N m"}


def _pos(node: Node, unit: str) -> float:
    return node.as_float(unit, min_value=0, min_inclusive=False)


def read_controller(node: Node) -> ControllerParams:
    m = node.as_mapping(_CONTROLLER, required=tuple(k for k in _CONTROLLER if k not in ("camera", "gp")) + (
        "camera", "gp"))
    axis = m["attitude_axis_weights"].as_vector(3, "dimensionless weights")
    for i, w in enumerate(axis):
        if w <= 0:
            raise m["attitude_axis_weights"].error(f"weight {i} is {w:g}", "three weights > 0")
    if len(set(axis)) != 3:
        raise m["attitude_axis_weights"].error(
            "weights are not distinct", "three distinct weights (isolated critical points on SO(3), PAPER_NOTES 1)")
    cam = m["camera"].as_mapping(_CAMERA, required=("half_angle_deg", "range_m"))
    camera = CameraParams(
        half_angle_deg=cam["half_angle_deg"].as_float("degrees", min_value=0, max_value=90, min_inclusive=False,
                                                      max_inclusive=False),
        range_m=_pos(cam["range_m"], "metres"),
        enabled=cam["enabled"].as_bool("camera term") if "enabled" in cam else True,
    )
    return ControllerParams(
        k=_pos(m["k"], "dimensionless units"), X=_pos(m["X"], "dimensionless units (normalized G)"),
        a0=_pos(m["a0"], "dimensionless units"), lambda_=_pos(m["lambda"], "dimensionless units"),
        sigma=_pos(m["sigma"], "dimensionless units"),
        safety_distance_m=_pos(m["safety_distance_m"], "metres"),
        sensing_radius_m=_pos(m["sensing_radius_m"], "metres"),
        max_neighbours=m["max_neighbours"].as_int("neighbours taking part in the relations (2^m - 1 of them)",
                                                  min_value=1, max_value=10),
        attitude_weight=m["attitude_weight"].as_float("dimensionless units", min_value=0),
        attitude_axis_weights=(axis[0], axis[1], axis[2]),
        position_scale_m=_pos(m["position_scale_m"], "metres"),
        gain_K=_pos(m["gain_K"], "dimensionless units"), gain_c=_pos(m["gain_c"], "dimensionless units"),
        damping_linear_1_s=_pos(m["damping_linear_1_s"], "1/s"),
        damping_angular_1_s=_pos(m["damping_angular_1_s"], "1/s"),
        theta_floor=m["theta_floor"].as_float("dimensionless units", min_value=0, max_value=1, min_inclusive=False),
        camera=camera, gp=_read_gp(m["gp"]),
    )


def _read_gp(node: Node) -> GpParams:
    g = node.as_mapping(_GP, required=tuple(_GP))
    switch = None if g["switch_on_s"].is_null() else g["switch_on_s"].as_float("seconds", min_value=0)
    return GpParams(
        enabled=g["enabled"].as_bool("GP on/off"), switch_on_s=switch,
        window_n=g["window_n"].as_int("training points", min_value=2),
        sample_hz=_pos(g["sample_hz"], "Hz"),
        kernel=g["kernel"].as_str("kernel", choices=("se_iso", "se_ard")),
        forgetting_factor=g["forgetting_factor"].as_float("dimensionless units", min_value=0, max_value=1,
                                                          min_inclusive=False),
        confidence_delta=g["confidence_delta"].as_float("dimensionless units (a probability)", min_value=0,
                                                        max_value=1, min_inclusive=False, max_inclusive=False),
        refit_period_s=_pos(g["refit_period_s"], "seconds"),
    )


def _vector_in(m: Mapping, enu_key: str, ned_key: str, unit: str, default: Vec3 | None) -> Vec3 | None:
    if enu_key not in m and ned_key not in m:
        return default
    key, node = m.exactly_one((enu_key, ned_key), "vector")
    vec = node.as_vector(3, unit)
    v = (vec[0], vec[1], vec[2])
    return enu_to_ned(v) if key == enu_key else v


def _unit(node: Node, vec: Vec3) -> Vec3:
    norm = math.sqrt(sum(c * c for c in vec))
    if norm < 1e-9:
        raise node.error("direction is the zero vector", "a non-zero direction")
    return (vec[0] / norm, vec[1] / norm, vec[2] / norm)


def read_disturbances(node: Node) -> Disturbances:
    d = node.as_mapping(_DIST)
    wind = Wind()
    if "wind" in d:
        w = d["wind"].as_mapping(_WIND)
        mean = _vector_in(w, "mean_enu_m_s", "mean_ned_m_s", "m/s", (0.0, 0.0, 0.0))
        gusts = []
        for gn in (w["gusts"].as_list("gusts") if "gusts" in w else []):
            g = gn.as_mapping(_GUST, required=("start_s", "build_up_s", "peak_m_s"))
            direction = _vector_in(g, "direction_enu", "direction_ned", "dimensionless", None)
            if direction is None:
                raise gn.error("missing field 'direction_enu' or 'direction_ned'", "the gust's direction")
            gusts.append(Gust(
                start_s=g["start_s"].as_float("seconds", min_value=0),
                build_up_s=_pos(g["build_up_s"], "seconds"),
                hold_s=g["hold_s"].as_float("seconds", min_value=0) if "hold_s" in g else 0.0,
                peak_m_s=g["peak_m_s"].as_float("m/s", min_value=0, max_value=30),
                direction_ned=_unit(g["direction_enu"] if "direction_enu" in g else g["direction_ned"], direction)))
        turb = None
        if "turbulence" in w and not w["turbulence"].is_null():
            t = w["turbulence"].as_mapping(_TURB, required=tuple(_TURB))
            turb = Turbulence(model=t["model"].as_str("model", choices=("dryden",)),
                              intensity_m_s=t["intensity_m_s"].as_float("m/s", min_value=0, max_value=30),
                              length_scale_m=_pos(t["length_scale_m"], "metres"))
        assert mean is not None
        wind = Wind(mean_ned_m_s=mean, gusts=tuple(gusts), turbulence=turb)
    wrenches = []
    for wn in (d["wrenches"].as_list("wrenches") if "wrenches" in d else []):
        w = wn.as_mapping(_WRENCH, required=("start_s",))
        duration = None
        if "duration_s" in w and not w["duration_s"].is_null():
            duration = _pos(w["duration_s"], "seconds")
        sysids: tuple[int, ...] = ()
        if "sysids" in w and not (w["sysids"].node.tag.endswith(":str") and w["sysids"].as_str(
                "all", choices=("all",)) == "all"):
            sysids = tuple(s.as_int("sysid", min_value=1, max_value=254)
                           for s in w["sysids"].as_list("sysids", min_len=1))
        force = _vector_in(w, "force_enu_n", "force_ned_n", "newtons", (0.0, 0.0, 0.0))
        torque = w["torque_frd_nm"].as_vector(3, "N m") if "torque_frd_nm" in w else (0.0, 0.0, 0.0)
        assert force is not None
        wrenches.append(Wrench(start_s=w["start_s"].as_float("seconds", min_value=0), duration_s=duration,
                               sysids=sysids, force_ned_n=force,
                               torque_frd_nm=(torque[0], torque[1], torque[2])))
    return Disturbances(wind=wind, wrenches=tuple(wrenches))

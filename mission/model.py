"""The swarm mission: frozen dataclasses and ``load_mission(path) -> Mission``.

A mission YAML (format in README.md, "Missions") gives the origin, the airframes, the
vehicles with start poses and routes of target poses, the schedule (hop and hold
times), the controller's parameters and the disturbances to simulate. Loading checks
the schema: types, units (in the key names), ranges, unknown or duplicate keys,
missing fields and references; every problem raises :class:`MissionError` with file,
line, column and field path. Checks of meaning across fields (duplicate sysids,
feasible hops, separations, G_i > X) are in :mod:`mission.validate`.

Positions are stored as local NED [m] at the origin; YAML may give ``enu_m``, ``ned_m``
or ``geodetic`` (lat/lon/alt AMSL, converted with pymap3d). ``yaw_deg`` is the camera
heading, clockwise from north (NED yaw). This module must not import ``companion``: the
mock vehicle reads vehicles, start poses and disturbances through it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from mission.geodesy import Origin, enu_to_ned, geodetic_to_ned, ned_to_geodetic
from mission.params import ControllerParams, Disturbances, read_controller, read_disturbances
from mission.source import Issue, Mapping, MissionError, Node, SourceMap, compose_file, read_source

__all__ = [
    "Airframe", "ControllerParams", "Disturbances", "Hop", "Issue", "Mission", "MissionError", "Origin",
    "Pose", "Vehicle", "load_mission", "parse_mission",
]

FORMAT_VERSION = 1

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Pose:
    """A target pose: position in local NED [m] and camera heading [deg, clockwise from north]."""

    pos_ned_m: Vec3
    yaw_deg: float


@dataclass(frozen=True)
class Airframe:
    name: str
    mass_kg: float
    diagonal_m: float
    inertia_kg_m2: Vec3
    """Principal moments (Ixx, Iyy, Izz) in body FRD."""
    max_speed_m_s: float
    max_accel_m_s2: float


@dataclass(frozen=True)
class Hop:
    """Fly from ``origin`` to ``target`` departing at ``depart_s``, arriving at ``arrive_s``, then hold."""

    index: int
    depart_s: float
    arrive_s: float
    origin: Pose
    target: Pose
    hold_s: float
    source: str
    """Field path of the route entry that made this hop (for error messages)."""

    @property
    def duration_s(self) -> float:
        return self.arrive_s - self.depart_s

    @property
    def distance_m(self) -> float:
        return math.dist(self.origin.pos_ned_m, self.target.pos_ned_m)


@dataclass(frozen=True)
class Vehicle:
    sysid: int
    name: str
    airframe: Airframe
    start: Pose
    hops: tuple[Hop, ...]
    connection: str | None = None
    """Companion-side connection string for this vehicle's API link, if given."""

    @property
    def start_ned(self) -> Vec3:
        """Start position, local NED [m] (what the mock vehicle spawns at)."""
        return self.start.pos_ned_m

    @property
    def start_yaw_deg(self) -> float:
        return self.start.yaw_deg

    def target_at(self, t_s: float) -> Pose:
        """The pose the vehicle is heading to or holding at mission time ``t_s``."""
        pose = self.start
        for hop in self.hops:
            if hop.depart_s <= t_s:
                pose = hop.target
            else:
                break
        return pose


POSITION_NOISE_MODELS = ("white", "gauss_markov")
"""The mock's published position error (sitl_mock.plant.sensors): the paper's white noise, or an
estimator-like first-order Gauss-Markov error."""


@dataclass(frozen=True)
class SensorOptions:
    """How the mock vehicle publishes its estimate (``sensors:`` in the file)."""

    position_noise: str = "white"
    """'white' (the paper's) or 'gauss_markov' (smooth, correlated, as PX4's EKF output)."""
    position_noise_tau_s: float | None = None
    """Correlation time of the Gauss-Markov error [s]; None: the mock's default."""


@dataclass(frozen=True)
class Mission:
    name: str
    description: str
    path: str
    origin: Origin
    start_s: float
    end_s: float
    """Mission duration [s]: schedules end here."""
    vehicles: tuple[Vehicle, ...]
    controller: ControllerParams
    disturbances: Disturbances
    contact_distance_m: float
    """Distance at which two airframes physically touch (truth collision in the mock)."""
    ground_tolerance_m: float
    """A pose at most this high above the origin's ground is on the ground (takeoff/land)."""
    sensors: SensorOptions = field(default_factory=SensorOptions)
    source: SourceMap = field(compare=False, repr=False, hash=False, default_factory=lambda: SourceMap(""))

    def vehicle(self, sysid: int) -> Vehicle:
        for v in self.vehicles:
            if v.sysid == sysid:
                return v
        raise KeyError(f"mission {self.name} has no vehicle with sysid {sysid}")

    @property
    def sysids(self) -> tuple[int, ...]:
        return tuple(v.sysid for v in self.vehicles)

    def configuration_times_s(self) -> tuple[float, ...]:
        """Times at which some vehicle's target changes, and 0."""
        return tuple(sorted({0.0, *(h.depart_s for v in self.vehicles for h in v.hops)}))

    def targets_at(self, t_s: float) -> dict[int, Pose]:
        """Every vehicle's target pose at mission time ``t_s`` (sysid -> pose)."""
        return {v.sysid: v.target_at(t_s) for v in self.vehicles}

    def on_ground(self, pose: Pose) -> bool:
        return -pose.pos_ned_m[2] <= self.ground_tolerance_m

    def geodetic(self, pos_ned_m: Vec3) -> Vec3:
        """(lat_deg, lon_deg, alt_m AMSL) of a local NED position."""
        return ned_to_geodetic(self.origin, pos_ned_m)

    def issue(self, path: str, message: str, expected: str) -> Issue:
        """An :class:`Issue` positioned at the field ``path`` of this mission's file."""
        return self.source.issue(path, message, expected)


# ---------------------------------------------------------------------------------------------
# Loading

_TOP = {
    "format_version": f"the integer {FORMAT_VERSION}",
    "name": "a short mission name",
    "description": "free text",
    "origin": "a mapping with lat_deg, lon_deg, alt_m",
    "airframes": "a mapping of airframe name -> airframe",
    "points": "a mapping of point name -> pose",
    "schedule": "a mapping with start_s, hop_time_s, hold_s, end_s",
    "vehicles": "a list of vehicles",
    "controller": "the controller parameters",
    "disturbances": "a mapping with wind and wrenches",
    "safety": "a mapping with contact_distance_m, ground_tolerance_m",
    "sensors": "a mapping with position_noise, position_noise_tau_s",
}
_ORIGIN = {"lat_deg": "latitude in degrees [-90, 90]", "lon_deg": "longitude in degrees [-180, 180]",
           "alt_m": "altitude of the local ground (z = 0) above mean sea level in metres"}
_AIRFRAME = {"mass_kg": "mass in kg", "diagonal_m": "motor-to-motor diagonal in metres",
             "inertia_kg_m2": "[Ixx, Iyy, Izz] in kg m^2", "max_speed_m_s": "top speed in m/s",
             "max_accel_m_s2": "maximum acceleration in m/s^2"}
_POSE = {"enu_m": "[east, north, up] in metres from the origin",
         "ned_m": "[north, east, down] in metres from the origin",
         "geodetic": "a mapping with lat_deg, lon_deg, alt_m (AMSL)",
         "yaw_deg": "camera heading in degrees clockwise from north"}
_POSITION_KEYS = ("enu_m", "ned_m", "geodetic")
_TARGET = {"point": "the name of an entry of points", **_POSE,
           "hop_time_s": "flight time of this hop in seconds", "hold_s": "hold after arrival in seconds"}
_SCHEDULE = {"start_s": "mission time of the first departure in seconds",
             "hop_time_s": "default flight time per hop in seconds",
             "hold_s": "default hold after each arrival in seconds",
             "end_s": "mission duration in seconds"}
_VEHICLE = {"sysid": "MAVLink system id 1..254", "name": "a label", "airframe": "an airframe name",
            "start": "a pose or a point name", "route": "a list of targets (point names or poses)",
            "repeat": "true to fly the route again and again until schedule.end_s",
            "connection": "the companion's connection string, e.g. udpin:0.0.0.0:14540"}
_SENSORS = {"position_noise": "the mock's position error: white or gauss_markov",
            "position_noise_tau_s": "correlation time of the gauss_markov error in seconds"}
_SAFETY = {"contact_distance_m": "distance at which airframes touch, metres",
           "ground_tolerance_m": "height below which a pose is on the ground, metres"}


def load_mission(path: str | Path) -> Mission:
    """Read and schema-check the mission file at ``path``; raise :class:`MissionError` if invalid."""
    p = str(path)
    return parse_mission(read_source(p), p)


def parse_mission(text: str, path: str = "<string>") -> Mission:
    """Schema-check mission YAML ``text`` (``path`` names it in errors)."""
    root, smap = compose_file(path, text)
    top = root.as_mapping(_TOP, required=("format_version", "name", "origin", "airframes", "schedule",
                                          "vehicles", "controller"))
    version = top["format_version"].as_int("mission format version")
    if version != FORMAT_VERSION:
        raise top["format_version"].error(f"unsupported format_version {version}", f"{FORMAT_VERSION}")
    name = top["name"].as_str("mission name")
    description = top["description"].as_str("description") if "description" in top else ""

    o = top["origin"].as_mapping(_ORIGIN, required=tuple(_ORIGIN))
    origin = Origin(
        lat_deg=o["lat_deg"].as_float("degrees", min_value=-90, max_value=90),
        lon_deg=o["lon_deg"].as_float("degrees", min_value=-180, max_value=180),
        alt_m=o["alt_m"].as_float("metres AMSL", min_value=-500, max_value=9000),
    )
    airframes = _read_airframes(top["airframes"])
    points = _read_points(top["points"], origin) if "points" in top else {}

    s = top["schedule"].as_mapping(_SCHEDULE, required=("start_s", "hop_time_s", "end_s"))
    start_s = s["start_s"].as_float("seconds", min_value=0)
    hop_time_s = s["hop_time_s"].as_float("seconds", min_value=0, min_inclusive=False, example="hop_time_s: 8.0")
    hold_s = s["hold_s"].as_float("seconds", min_value=0) if "hold_s" in s else 0.0
    end_s = s["end_s"].as_float("seconds", min_value=0, min_inclusive=False)
    if end_s <= start_s:
        raise s["end_s"].error(f"end_s {end_s:g} is not after start_s {start_s:g}", f"a number > {start_s:g}")

    vehicle_nodes = top["vehicles"].as_list("vehicles", min_len=1)
    vehicles = tuple(
        _read_vehicle(n, airframes, points, origin, start_s, hop_time_s, hold_s, end_s) for n in vehicle_nodes)

    controller = read_controller(top["controller"])
    disturbances = read_disturbances(top["disturbances"]) if "disturbances" in top else Disturbances()
    contact_m, ground_m = 0.5, 0.1   # defaults: 450 mm frame plus props (DESIGN §4); 10 cm
    if "safety" in top:
        sf = top["safety"].as_mapping(_SAFETY)
        if "contact_distance_m" in sf:
            contact_m = sf["contact_distance_m"].as_float("metres", min_value=0, min_inclusive=False)
        if "ground_tolerance_m" in sf:
            ground_m = sf["ground_tolerance_m"].as_float("metres", min_value=0)
    sensors = _read_sensors(top["sensors"]) if "sensors" in top else SensorOptions()
    return Mission(name=name, description=description, path=path, origin=origin, start_s=start_s,
                   end_s=end_s, vehicles=vehicles, controller=controller, disturbances=disturbances,
                   contact_distance_m=contact_m, ground_tolerance_m=ground_m, sensors=sensors, source=smap)


def _read_sensors(node: Node) -> SensorOptions:
    m = node.as_mapping(_SENSORS)
    model = m["position_noise"].as_str("position noise model", choices=POSITION_NOISE_MODELS) \
        if "position_noise" in m else "white"
    tau = None
    if "position_noise_tau_s" in m:
        if model != "gauss_markov":
            raise m["position_noise_tau_s"].error("position_noise_tau_s needs position_noise: gauss_markov",
                                                  "position_noise: gauss_markov beside it, or no tau")
        tau = m["position_noise_tau_s"].as_float("seconds", min_value=0, min_inclusive=False,
                                                 example="position_noise_tau_s: 60")
    return SensorOptions(position_noise=model, position_noise_tau_s=tau)


def _read_airframes(node: Node) -> dict[str, Airframe]:
    frames = node.as_named("airframe")
    out: dict[str, Airframe] = {}
    for name, frame in frames.items():
        a = frame.as_mapping(_AIRFRAME, required=tuple(_AIRFRAME))
        out[name] = Airframe(
            name=name,
            mass_kg=a["mass_kg"].as_float("kg", min_value=0, min_inclusive=False),
            diagonal_m=a["diagonal_m"].as_float("metres", min_value=0, min_inclusive=False),
            inertia_kg_m2=_positive3(a["inertia_kg_m2"], "kg m^2"),
            max_speed_m_s=a["max_speed_m_s"].as_float("m/s", min_value=0, min_inclusive=False),
            max_accel_m_s2=a["max_accel_m_s2"].as_float("m/s^2", min_value=0, min_inclusive=False),
        )
    return out


def _positive3(node: Node, unit: str) -> Vec3:
    vec = node.as_vector(3, unit)
    for i, value in enumerate(vec):
        if value <= 0:
            raise Node(node.node.value[i], f"{node.path}[{i}]", node.smap).error(
                f"value {value:g} out of range", f"a number > 0 in {unit}")
    return (vec[0], vec[1], vec[2])


def _read_points(node: Node, origin: Origin) -> dict[str, Pose]:
    return {name: _read_pose(n, origin) for name, n in node.as_named("pose").items()}


def _position(m: Mapping, origin: Origin) -> Vec3:
    key, node = m.exactly_one(_POSITION_KEYS, "position")
    if key == "enu_m":
        return enu_to_ned(node.as_vector(3, "metres (east, north, up)"))  # type: ignore[arg-type]
    if key == "ned_m":
        n, e, d = node.as_vector(3, "metres (north, east, down)")
        return (n, e, d)
    g = node.as_mapping(_ORIGIN, required=tuple(_ORIGIN))
    lat = g["lat_deg"].as_float("degrees", min_value=-90, max_value=90)
    lon = g["lon_deg"].as_float("degrees", min_value=-180, max_value=180)
    alt = g["alt_m"].as_float("metres AMSL", min_value=-500, max_value=9000)
    return geodetic_to_ned(origin, lat, lon, alt)


def _yaw(node: Node) -> float:
    return node.as_float("degrees clockwise from north", min_value=-360, max_value=360)


def _read_pose(node: Node, origin: Origin) -> Pose:
    m = node.as_mapping(_POSE, required=("yaw_deg",))
    return Pose(pos_ned_m=_position(m, origin), yaw_deg=_yaw(m["yaw_deg"]))


def _point_ref(node: Node, points: dict[str, Pose]) -> Pose:
    name = node.as_str("a point name")
    if name not in points:
        known = ", ".join(points) if points else "none defined"
        raise node.error(f"unknown point '{name}'", f"a name from points ({known})")
    return points[name]


def _read_vehicle(node: Node, airframes: dict[str, Airframe], points: dict[str, Pose], origin: Origin,
                  start_s: float, hop_time_s: float, hold_s: float, end_s: float) -> Vehicle:
    m = node.as_mapping(_VEHICLE, required=("sysid", "airframe", "start"))
    sysid = m["sysid"].as_int("MAVLink system id", min_value=1, max_value=254)
    frame_name = m["airframe"].as_str("airframe name")
    if frame_name not in airframes:
        raise m["airframe"].error(f"unknown airframe '{frame_name}'", f"one of {', '.join(airframes)}")
    start_node = m["start"]
    if start_node.node.tag.endswith(":str"):
        start = _point_ref(start_node, points)
    else:
        start = _read_pose(start_node, origin)
    route_nodes = m["route"].as_list("targets") if "route" in m else []
    repeat = m["repeat"].as_bool("repeat the route") if "repeat" in m else False
    if repeat and not route_nodes:
        raise m["repeat"].error("repeat is true but the route is empty", "a route with at least one target")
    targets = [_read_target(n, points, origin, hop_time_s, hold_s) for n in route_nodes]

    hops: list[Hop] = []
    t, here, i = start_s, start, 0
    while targets:
        k = i % len(targets)
        pose, dur_s, hold_here_s, src = targets[k]
        if repeat and t + dur_s > end_s + 1e-9:
            break
        hops.append(Hop(index=i, depart_s=t, arrive_s=t + dur_s, origin=here, target=pose, hold_s=hold_here_s,
                        source=src))
        t, here, i = t + dur_s + hold_here_s, pose, i + 1
        if not repeat and i == len(targets):
            break
        if i > 100_000:
            raise m["route"].error("the route makes more than 100000 hops before end_s", "fewer, longer hops")
    connection = m["connection"].as_str("connection string") if "connection" in m else None
    label = m["name"].as_str("vehicle label") if "name" in m else f"uav{sysid}"
    return Vehicle(sysid=sysid, name=label, airframe=airframes[frame_name], start=start, hops=tuple(hops),
                   connection=connection)


def _read_target(node: Node, points: dict[str, Pose], origin: Origin, hop_time_s: float,
                 hold_s: float) -> tuple[Pose, float, float, str]:
    if node.node.tag.endswith(":str"):
        return _point_ref(node, points), hop_time_s, hold_s, node.path
    m = node.as_mapping(_TARGET)
    if "point" in m:
        for key in _POSITION_KEYS:
            if key in m:
                raise m[key].error(f"both point and {key} given", "either point or a position")
        pose = _point_ref(m["point"], points)
        if "yaw_deg" in m:
            pose = Pose(pose.pos_ned_m, _yaw(m["yaw_deg"]))
    else:
        if "yaw_deg" not in m:
            raise node.error("missing field 'yaw_deg'", f"'yaw_deg': {_POSE['yaw_deg']}")
        pose = Pose(_position(m, origin), _yaw(m["yaw_deg"]))
    dur = m["hop_time_s"].as_float("seconds", min_value=0, min_inclusive=False) if "hop_time_s" in m else hop_time_s
    hold = m["hold_s"].as_float("seconds", min_value=0) if "hold_s" in m else hold_s
    return pose, dur, hold, node.path

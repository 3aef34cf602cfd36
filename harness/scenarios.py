"""Scenarios for the method comparison, each written as a mission file the harness flies.

A ``Scenario`` is a name, a mission document (the YAML schema of ``mission.model``) and how
long the comparison window lasts. ``write_mission(scenario, noise_gusts, directory)`` writes
it with or without the paper's disturbances and returns the path; the sensor noise is the
harness's ``noise`` switch (the mock's Pixhawk-grade models, DESIGN section 5).

- ``paper_hop``: hop 0 of the paper's mission (missions/aerial_filming.yaml): every UAV
  flies q_i -> q_{i+1} in 8 s, q7 takes off to q1, and q6 lands at q7 head-on against it
  along the collinear q7-q1-q6 (PAPER_NOTES 7), then holds.
- ``swap{N}_plane`` / ``swap{N}_offset``: N UAVs on a circle swap with the antipodal one,
  at one altitude or with altitudes staggered by ``offset_m`` (-1, 0, +1 times it by index).
- ``cross{N}``: two single-file streams of N/2 UAVs, north-bound and east-bound, crossing
  through one point.
- ``random{N}``: N UAVs at random points of a box, each flying to another's start (a
  random derangement), drawn from the run's seed (another layout per seed); points at least
  ``min_spacing_m`` apart, so targets lie inside each other's sensing radius.
- ``pairs{N}``: N UAVs at random points of a layer whose side grows as sqrt(N), so the
  density (one UAV per ``area_per_uav_m2``, 80 m^2: about 2.5 others inside d_c = 8 m, pi 8^2
  / 80; at 40 m^2 the points ``min_spacing_m`` = 6 m apart do not fit, and closer targets
  fail the paper's G_i > X) and the crowding stay the same whatever N; each
  flies to another's start, the derangement of least total distance (mostly pairs that swap,
  some short cycles), so every target is a near neighbour's start (hops of 8-10 m on
  average, about half inside d_c). For flights of 7-100 UAVs.
- ``paper_mission``: the paper's whole mission (missions/aerial_filming.yaml) as the file
  has it: its schedule (21 hops of 8 s per UAV with no hold, 168 s), its vehicles and
  routes, its disturbances at their own times (the gust and the force/torque step from
  50 s), its controller section with the camera term on; the GP as every scenario has it
  (below). The window is the whole mission, t = 0 to 168 s; the metrics take their
  multi-hop form (harness.metrics). Not in ``default_scenarios``: one run flies 168 s
  against the others' 20-30 s windows, about as long as every default scenario together,
  so it would make the default sweep (5 scenarios, 4 methods, noise on and off) about twice
  as long; ``all_scenarios`` (what ``bench/bench_methods.py --scenarios`` accepts) has it.

The paper's disturbances (aerial_filming.yaml's 5 m/s 1-cos gust across the cameras' axis
and its force/torque step) start at mission t = 0 instead of 50 s, so they act within the
window (``paper_mission`` keeps them at 50 s, its window covers them). Every scenario uses
the paper's controller section; the camera term is on only in ``paper_hop`` and
``paper_mission`` (the others have no filming target). The GP is off in every file: the
method switches it (harness.compare: ``ours`` flies ``gp_mode="off"``, ``ours_gp``
``gp_mode="on"``, learning and compensating from t = 0). In ``paper_mission`` this replaces
the file's switch-on at 80 s: ``ours`` never compensates, ``ours_gp`` from the start.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

PAPER_MISSION = Path(__file__).resolve().parent.parent / "missions" / "aerial_filming.yaml"


class ScenarioError(ValueError):
    """A scenario name or parameter that cannot be built."""


@dataclass(frozen=True)
class Scenario:
    """A mission document and its comparison window."""

    name: str
    doc: dict[str, Any]
    """The mission file's content (disturbances left out; ``write_mission`` adds them)."""
    n: int
    hop_s: float
    """Duration of the one hop [s] (departure at mission t = 0)."""
    hold_s: float
    """Hold at the target after arrival [s]; the window is hop_s + hold_s."""
    disturbances: dict[str, Any]
    """The paper's disturbances, shifted to t = 0 (``paper_mission``: at their own times)."""
    end_s: float | None = None
    """The window's end for a mission of several hops (its schedule's end) [s]; None: one hop."""

    @property
    def window_s(self) -> float:
        return self.end_s if self.end_s is not None else self.hop_s + self.hold_s


def _paper() -> dict[str, Any]:
    return yaml.safe_load(PAPER_MISSION.read_text())


def _paper_disturbances(doc: dict[str, Any]) -> dict[str, Any]:
    d = copy.deepcopy(doc["disturbances"])
    for g in d["wind"]["gusts"]:
        g["start_s"] = 0.0
    for w in d["wrenches"]:
        w["start_s"] = 0.0
    return d


def _controller(doc: dict[str, Any], n: int, camera: bool) -> dict[str, Any]:
    c = copy.deepcopy(doc["controller"])
    c["max_neighbours"] = min(max(n - 1, 1), c["max_neighbours"])
    c["camera"]["enabled"] = camera
    c["gp"]["enabled"] = False
    c["gp"]["switch_on_s"] = None
    return c


def _doc(name: str, description: str, starts_enu: np.ndarray, goals_enu: np.ndarray, hop_s: float, hold_s: float,
         base: dict[str, Any]) -> dict[str, Any]:
    points: dict[str, Any] = {}
    vehicles = []
    for i, (s, g) in enumerate(zip(starts_enu, goals_enu)):
        points[f"s{i + 1}"] = {"enu_m": [round(float(v), 3) for v in s], "yaw_deg": 0}
        points[f"g{i + 1}"] = {"enu_m": [round(float(v), 3) for v in g], "yaw_deg": 0}
        vehicles.append({"sysid": i + 1, "airframe": "paper_quad", "start": f"s{i + 1}", "route": [f"g{i + 1}"]})
    return {"format_version": 1, "name": name, "description": description, "origin": base["origin"],
            "airframes": base["airframes"], "points": points,
            "schedule": {"start_s": 0.0, "hop_time_s": hop_s, "hold_s": hold_s, "end_s": hop_s + hold_s},
            "vehicles": vehicles, "controller": _controller(base, len(starts_enu), camera=False),
            "safety": base["safety"]}


def paper_hop(hold_s: float = 12.0) -> Scenario:
    """Hop 0 of the paper's mission, then a hold (module docstring)."""
    base = _paper()
    doc = copy.deepcopy(base)
    hop_s = float(doc["schedule"]["hop_time_s"])
    for v in doc["vehicles"]:
        v["route"] = [v["route"][0]]
        v["repeat"] = False
    doc["name"] = "paper_hop"
    doc["description"] = "Hop 0 of the paper's mission (aerial_filming.yaml), then a hold."
    doc["schedule"] = {"start_s": 0.0, "hop_time_s": hop_s, "hold_s": hold_s, "end_s": hop_s + hold_s}
    doc["controller"] = _controller(base, len(doc["vehicles"]), camera=True)
    doc.pop("disturbances", None)
    return Scenario("paper_hop", doc, len(doc["vehicles"]), hop_s, hold_s, _paper_disturbances(base))


def paper_mission() -> Scenario:
    """The paper's whole mission as its file has it (module docstring)."""
    base = _paper()
    doc = copy.deepcopy(base)
    doc["name"] = "paper_mission"
    doc["description"] = "The paper's whole mission (aerial_filming.yaml): 21 hops of 8 s per UAV, 168 s."
    doc["controller"] = _controller(base, len(doc["vehicles"]), camera=True)
    disturbances = doc.pop("disturbances")
    sched = doc["schedule"]
    return Scenario("paper_mission", doc, len(doc["vehicles"]), float(sched["hop_time_s"]), float(sched["hold_s"]),
                    disturbances, end_s=float(sched["end_s"]))


def swap_circle(n: int, radius_m: float = 10.0, alt_m: float = 6.0, offset_m: float = 0.0, hop_s: float = 16.0,
                hold_s: float = 14.0) -> Scenario:
    """N UAVs on a circle swap with the antipodal one (module docstring)."""
    if n < 2:
        raise ScenarioError(f"a swap needs at least 2 UAVs, got {n}")
    base = _paper()
    ang = 2.0 * math.pi * np.arange(n) / n
    z = alt_m + offset_m * ((np.arange(n) % 3) - 1)
    starts = np.column_stack([radius_m * np.cos(ang), radius_m * np.sin(ang), z])
    goals = np.column_stack([-starts[:, 0], -starts[:, 1], z])
    kind = "offset" if offset_m else "plane"
    name = f"swap{n}_{kind}"
    doc = _doc(name, f"{n} UAVs on a {radius_m:g} m circle swap antipodally ({kind}).", starts, goals, hop_s, hold_s,
               base)
    return Scenario(name, doc, n, hop_s, hold_s, _paper_disturbances(base))


def crossing(n: int = 6, spacing_m: float = 6.0, alt_m: float = 6.0, hop_s: float = 16.0,
             hold_s: float = 14.0) -> Scenario:
    """Two single-file streams crossing through one point (module docstring)."""
    if n < 2 or n % 2:
        raise ScenarioError(f"crossing flows need an even number of UAVs >= 2, got {n}")
    base = _paper()
    k = n // 2
    lead = 2.0 * spacing_m  # the leader starts this far before the crossing point
    along = lead + spacing_m * np.arange(k)  # distance before the crossing point
    length = 2.0 * lead + spacing_m * (k - 1)  # each leaves the crossing as far behind as it came
    starts, goals = [], []
    for s in along:  # east-bound (ENU x), then north-bound (ENU y)
        starts.append([-s, 0.0, alt_m])
        goals.append([length - s, 0.0, alt_m])
    for s in along:
        starts.append([0.0, -s, alt_m])
        goals.append([0.0, length - s, alt_m])
    name = f"cross{n}"
    doc = _doc(name, f"Two streams of {k} UAVs cross through one point.", np.array(starts), np.array(goals), hop_s,
               hold_s, base)
    return Scenario(name, doc, n, hop_s, hold_s, _paper_disturbances(base))


def random_swap(n: int = 6, box_m: tuple[float, float, float] = (16.0, 16.0, 3.0), alt_m: float = 5.0,
                min_spacing_m: float = 6.0, seed: int = 0, hop_s: float = 14.0, hold_s: float = 14.0) -> Scenario:
    """Random goal swaps in a box (module docstring)."""
    rng = np.random.default_rng(seed)
    pts: list[np.ndarray] = []
    for _ in range(100_000):
        if len(pts) == n:
            break
        c = rng.uniform([-box_m[0] / 2, -box_m[1] / 2, alt_m], [box_m[0] / 2, box_m[1] / 2, alt_m + box_m[2]])
        if all(np.linalg.norm(c - p) >= min_spacing_m for p in pts):
            pts.append(c)
    if len(pts) < n:
        raise ScenarioError(f"cannot place {n} UAVs {min_spacing_m} m apart in a {box_m} m box")
    starts = np.array(pts)
    while True:
        perm = rng.permutation(n)
        if np.all(perm != np.arange(n)):
            break
    name = f"random{n}"
    doc = _doc(name, f"{n} UAVs swap to each other's start in a box (seed {seed}).", starts, starts[perm], hop_s,
               hold_s, _paper())
    return Scenario(name, doc, n, hop_s, hold_s, _paper_disturbances(_paper()))


def _pairing(pts: np.ndarray) -> np.ndarray:
    """A derangement of the points of least total distance (each UAV flies to another's start:
    pairs that swap, some short cycles; scipy's linear_sum_assignment with the diagonal barred)."""
    from scipy.optimize import linear_sum_assignment

    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    np.fill_diagonal(d, 1e9)
    _, perm = linear_sum_assignment(d)
    return perm


def pair_swap(n: int, area_per_uav_m2: float = 80.0, alt_m: float = 3.0, layer_m: float = 2.0,
              min_spacing_m: float = 6.0, seed: int = 0, hop_s: float = 10.0, hold_s: float = 4.0) -> Scenario:
    """Near neighbours swap in a layer of constant density (module docstring)."""
    if n < 2:
        raise ScenarioError(f"a swap needs at least 2 UAVs, got {n}")
    rng = np.random.default_rng(seed)
    side = math.sqrt(n * area_per_uav_m2)
    pts: list[np.ndarray] = []
    for _ in range(1_000_000):
        if len(pts) == n:
            break
        c = rng.uniform([-side / 2, -side / 2, alt_m], [side / 2, side / 2, alt_m + layer_m])
        if all(np.linalg.norm(c - p) >= min_spacing_m for p in pts):
            pts.append(c)
    if len(pts) < n:
        raise ScenarioError(f"cannot place {n} UAVs {min_spacing_m} m apart in a {side:.0f} m layer")
    starts = np.array(pts)
    name = f"pairs{n}"
    doc = _doc(name, f"{n} UAVs, one per {area_per_uav_m2:g} m^2, swap with their nearest (seed {seed}).", starts,
               starts[_pairing(starts)], hop_s, hold_s, _paper())
    return Scenario(name, doc, n, hop_s, hold_s, _paper_disturbances(_paper()))


def default_scenarios(seed: int = 0) -> dict[str, Scenario]:
    """The scenarios ``bench/bench_methods.py`` flies by default; ``seed`` draws random6's layout."""
    out = [paper_hop(), swap_circle(7), swap_circle(7, offset_m=0.5), crossing(6), random_swap(6, seed=seed)]
    return {s.name: s for s in out}


def all_scenarios(seed: int = 0) -> dict[str, Scenario]:
    """Every scenario ``bench/bench_methods.py --scenarios`` accepts: the defaults and ``paper_mission``."""
    return {**default_scenarios(seed), "paper_mission": paper_mission()}


def write_mission(scenario: Scenario, noise_gusts: bool, directory: str | Path) -> Path:
    """The scenario's mission file (with the paper's disturbances if ``noise_gusts``) in ``directory``."""
    doc = copy.deepcopy(scenario.doc)
    if noise_gusts:
        doc["disturbances"] = copy.deepcopy(scenario.disturbances)
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{scenario.name}{'_dist' if noise_gusts else ''}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path

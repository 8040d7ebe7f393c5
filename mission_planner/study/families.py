"""Scenario families: random scenarios drawn by seed, each proven solvable by a witness.

A family is a kind of problem (a long corridor of threats, a mountain crossing, a goal in
rings of threats, ...); an instance is the family's geometry drawn from
`numpy.random.default_rng([family index, seed])` at a difficulty in [0, 1]. Each instance
is built around a witness: a horizontal path of the planner's n interior waypoints, drawn
first, with the obstacles placed clear of it; its altitudes are the routes' lowest
profile (`planning.routes.lowest_profile`), and the whole witness is checked with the
planner's own cost and constraints (`Problem.evaluate_points`). An instance whose witness
is not feasible is discarded and the next attempt drawn, so every scenario handed out has
a feasible path of the planner's size (benchmarks in the COCO manner: families,
instances by seed, disjoint tuning and test instances; docs/scenarios.md).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from mission_planner.errors import InputError, ScenarioError
from mission_planner.fileio import write_text_atomic
from mission_planner.geo import GeoFrame
from mission_planner.geometry import point_segment_distance
from mission_planner.planning.cost import FEASIBLE_TOL, Problem
from mission_planner.planning.routes import lowest_profile, resample
from mission_planner.world.scenario import Scenario, VehicleSpec
from mission_planner.world.scenario_file import parse_scenario
from mission_planner.world.terrain import Terrain

Array = NDArray[np.float64]

ATTEMPTS = 200  # instances drawn before a family gives up (a bug, not an input)
METRES_PER_UNIT = 50.0
WITNESS_CLEARANCE_M = 60.0  # obstacles keep this much more than the margin off the witness
DEM_TILE = Path(__file__).resolve().parents[2] / "missions" / "data" / "white-mountains-srtm3.tif"
# KHIE, the bundled tile's airfield: the DEM family's home.
DEM_HOME = {"latitude_deg": 44.3675, "longitude_deg": -71.5447, "altitude_m": 318.0}
# The c172p the validation flies (docs/flightsim.md): R_min about 358 m.
VEHICLE: dict[str, float] = {
    "cruise_speed_m_s": 45,
    "max_bank_deg": 30,
    "max_turn_deg": 60,
    "max_climb_deg": 4,
    "max_dive_deg": 6,
    "min_agl_m": 100,
    "max_altitude_m": 2500,
    "threat_margin_m": 100,
}
R_MIN_M = VehicleSpec.model_validate(VEHICLE).turn_radius_min_m


@dataclass(frozen=True, kw_only=True, eq=False)
class Generated:
    """One instance: its YAML data, the scenario it parses to, and the witness."""

    family: str
    seed: int
    difficulty: float
    data: dict[str, Any]  # what the YAML file holds (DEM path absolute)
    scenario: Scenario
    witness_enu_m: Array  # (n + 2, 3) a feasible path, start to goal
    witness_cost: float
    attempts: int  # instances drawn until one was proven


@dataclass(frozen=True, kw_only=True, eq=False)
class _Draft:
    """A family's drawing: the scenario data and the witness's horizontal path."""

    data: dict[str, Any]
    witness_xy_m: Array  # (n + 2, 2)


# -- shared pieces -------------------------------------------------------------------------


def _rotation(theta: float) -> Array:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _smooth(anchors: Array, n: int, rounds: int = 3) -> Array:
    """n + 2 points along the anchors' polyline rounded by Chaikin's corner cutting, the
    ends kept: equally spaced by arc length."""
    pts = np.asarray(anchors, dtype=float)
    for _ in range(rounds):
        q = 0.75 * pts[:-1] + 0.25 * pts[1:]
        r = 0.25 * pts[:-1] + 0.75 * pts[1:]
        mid = np.empty((2 * len(q), 2))
        mid[0::2], mid[1::2] = q, r
        pts = np.vstack([pts[0], mid[1:-1], pts[-1]])
    return np.vstack([anchors[0], resample(pts, n), anchors[-1]])


def _clearance(points: Array, path: Array) -> Array:
    """Horizontal distance (m) from each point (k, 2) to the polyline (m, 2)."""
    d, _ = point_segment_distance(points[:, None, :], path[None, :-1], path[None, 1:])
    return np.asarray(d.min(axis=1))


def _threats(
    rng: np.random.Generator,
    count: int,
    *,
    lo: Array,
    hi: Array,
    radius_m: tuple[float, float],
    witness: Array,
    taken: list[tuple[Array, float]] | None = None,
    gap_m: float = 50.0,
) -> list[tuple[Array, float]]:
    """Up to `count` circles (centre m, radius m) in the box, each clear of the witness
    by its radius + margin + WITNESS_CLEARANCE_M and of the others by `gap_m`."""
    placed = list(taken or [])
    new: list[tuple[Array, float]] = []
    clear = VEHICLE["threat_margin_m"] + WITNESS_CLEARANCE_M
    for _ in range(60 * count):
        if len(new) >= count:
            break
        c = lo + rng.random(2) * (hi - lo)
        r = float(rng.uniform(*radius_m))
        if _clearance(c[None], witness)[0] < r + clear:
            continue
        if any(np.hypot(*(c - c2)) < r + r2 + gap_m for c2, r2 in placed):
            continue
        placed.append((c, r))
        new.append((c, r))
    return new


def _threat_data(circles: list[tuple[Array, float]], rng: np.random.Generator) -> list[Any]:
    s = METRES_PER_UNIT
    return [
        {
            "center": [round(float(c[0]) / s, 2), round(float(c[1]) / s, 2)],
            "radius": round(r / s, 2),
            "level": int(rng.integers(2, 9)),
        }
        for c, r in circles
    ]


def _base(
    name: str,
    *,
    start: Array,
    goal: Array,
    waypoints: int,
    lateral_m: float,
    budget: int,
    description: str,
) -> dict[str, Any]:
    s = METRES_PER_UNIT
    population = 60
    return {
        "name": name,
        "description": description,
        "frame": {
            "home": {"latitude_deg": 47.397742, "longitude_deg": 8.545594, "altitude_m": 400.0},
            "metres_per_unit": s,
        },
        "start": [round(float(v) / s, 3) for v in start],
        "goal": [round(float(v) / s, 3) for v in goal],
        "vehicle": dict(VEHICLE),
        "weights": {"length": 0.5, "height": 0.3, "threat": 0.2},
        "planner": {
            "algorithm": "default",
            "waypoints": waypoints,
            "population": population,
            "generations": budget // population - 1,
            "seed": 1,
            "lateral_range": round(lateral_m / s, 2),
        },
    }


def _rolling(rng: np.random.Generator) -> dict[str, Any]:
    """Zheng's base terrain, low and rolling (about 300 to 700 m)."""
    coeff = {k: round(float(rng.uniform(0.2, 1.0)), 2) for k in "abcdefg"}
    return {"base": {**coeff, "amplitude": 1.0, "offset": 9.0, "wavelength": 8.0}}


def _grid(func: Callable[[Array, Array], Array], lo: Array, hi: Array, spacing_m: float) -> Any:
    """A height grid (map units) of func(x, y) (metres) over the box."""
    s = METRES_PER_UNIT
    xs = np.arange(lo[0], hi[0] + spacing_m, spacing_m)
    ys = np.arange(lo[1], hi[1] + spacing_m, spacing_m)
    gx, gy = np.meshgrid(xs, ys)
    heights = np.round(func(gx, gy) / s, 2)
    return {
        "origin": [round(float(xs[0]) / s, 3), round(float(ys[0]) / s, 3)],
        "spacing": spacing_m / s,
        "heights": heights.tolist(),
    }


# -- the families ----------------------------------------------------------------------------


def corridor(rng: np.random.Generator, difficulty: float) -> _Draft:
    """A 20 km corridor, 16 to 34 threats over and beside the straight line."""
    n = 12
    length, half = 20_000.0, 2_000.0
    theta = rng.uniform(0, 2 * np.pi)
    rot = _rotation(theta)
    wiggle = rng.uniform(-0.6, 0.6, size=4) * half
    anchors = np.column_stack([np.linspace(0, length, 6), np.concatenate([[0], wiggle, [0]])])
    local = _smooth(anchors, n)
    count = int(16 + 18 * difficulty + rng.integers(0, 4))
    circles = _threats(
        rng,
        count,
        lo=np.array([1500.0, -half * 1.2]),
        hi=np.array([length - 1500.0, half * 1.2]),
        radius_m=(200.0, 500.0),
        witness=local,
    )
    return _assemble("corridor", rng, rot, local, circles, n=n, lateral_m=2.5 * half, budget=12060)


def _assemble(
    name: str,
    rng: np.random.Generator,
    rot: Array,
    local: Array,
    circles: list[tuple[Array, float]],
    *,
    n: int,
    lateral_m: float,
    budget: int,
    altitude_m: float = 1000.0,
    terrain: dict[str, Any] | None = None,
    description: str = "",
) -> _Draft:
    """A threat-field instance drawn in its own frame (start at 0, axis along x), turned
    by `rot`: the scenario data and the witness."""
    xy = local @ rot.T
    start = np.array([*xy[0], altitude_m])
    goal = np.array([*xy[-1], altitude_m])
    data = _base(
        name,
        start=start,
        goal=goal,
        waypoints=n,
        lateral_m=lateral_m,
        budget=budget,
        description=description or f"generated {name} instance",
    )
    data["terrain"] = terrain if terrain is not None else _rolling(rng)
    data["threats"] = _threat_data([(rot @ c, r) for c, r in circles], rng)
    return _Draft(data=data, witness_xy_m=xy)


def clutter(rng: np.random.Generator, difficulty: float) -> _Draft:
    """Dense clutter: 40 to 70 small threats packed round a 9 km crossing."""
    n = 12
    length, half = 9_000.0, 1_500.0
    rot = _rotation(rng.uniform(0, 2 * np.pi))
    wiggle = rng.uniform(-0.5, 0.5, size=3) * half
    anchors = np.column_stack([np.linspace(0, length, 5), np.concatenate([[0], wiggle, [0]])])
    local = _smooth(anchors, n)
    count = int(40 + 30 * difficulty + rng.integers(0, 5))
    circles = _threats(
        rng,
        count,
        lo=np.array([700.0, -half * 1.4]),
        hi=np.array([length - 700.0, half * 1.4]),
        radius_m=(80.0, 200.0),
        witness=local,
        gap_m=20.0,
    )
    return _assemble("clutter", rng, rot, local, circles, n=n, lateral_m=2 * half, budget=12060)


def wide(rng: np.random.Generator, difficulty: float) -> _Draft:
    """A 30 km x 12 km field of 20 to 35 threats crossed with 25 waypoints (D >= 50)."""
    n = 25
    length, half = 30_000.0, 6_000.0
    rot = _rotation(rng.uniform(0, 2 * np.pi))
    wiggle = rng.uniform(-0.3, 0.3, size=5) * half
    anchors = np.column_stack([np.linspace(0, length, 7), np.concatenate([[0], wiggle, [0]])])
    local = _smooth(anchors, n)
    count = int(20 + 15 * difficulty + rng.integers(0, 4))
    circles = _threats(
        rng,
        count,
        lo=np.array([2000.0, -half]),
        hi=np.array([length - 2000.0, half]),
        radius_m=(400.0, 900.0),
        witness=local,
        gap_m=300.0,
    )
    return _assemble("wide", rng, rot, local, circles, n=n, lateral_m=half, budget=24060)


def _ring(centre: Array, radius_m: float, threat_r: float, gap: tuple[float, float]) -> Any:
    """Threat circles round `centre`, touching (closer than twice the margin), leaving one
    gap (bearing rad, width m between the two circles' edges at its sides) open."""
    bearing, width = gap
    step = 2 * threat_r + VEHICLE["threat_margin_m"]  # centre to centre: closed to flight
    half = math.asin(min((width + 2 * threat_r) / (2 * radius_m), 1.0))
    arc = 2 * np.pi - 2 * half
    count = math.ceil(arc * radius_m / step) + 1
    phis = bearing + half + np.linspace(0.0, arc, count)
    return [(centre + radius_m * np.array([np.cos(f), np.sin(f)]), threat_r) for f in phis]


def _ringed(
    name: str,
    rng: np.random.Generator,
    *,
    bearings: list[float],
    widths: list[float],
    n: int,
) -> _Draft:
    """The goal inside concentric rings (innermost first), ring k open at bearings[k]
    (from the goal, 0 pointing back at the start) by widths[k]; the witness comes in
    through each gap in turn, radially."""
    length = 10_000.0
    goal = np.array([length, 0.0])
    radii = [1_300.0 + 1_400.0 * k for k in range(len(bearings))]
    threat_r = float(rng.uniform(220.0, 320.0))
    circles: list[tuple[Array, float]] = []

    # Bearings are measured from the goal, 0 towards the start (the -x direction).
    def at(bearing: float, radius: float) -> Array:
        return goal + radius * np.array([-np.cos(bearing), np.sin(bearing)])

    anchors = [goal]
    for k, (b, w) in enumerate(zip(bearings, widths, strict=True)):
        circles += _ring(goal, radii[k], threat_r, (np.pi - b, w))
        inner = radii[k] - 600.0 if k == 0 else 0.5 * (radii[k] + radii[k - 1])
        anchors += [at(b, inner), at(b, radii[k] + 700.0)]
    last = bearings[-1]
    out = radii[-1] + 2_500.0
    anchors += [at(last, out)]
    if abs(last) > np.pi / 2:  # behind the goal: round the rings' side first
        side = np.sign(last) or 1.0
        anchors += [at(side * np.pi / 2, out)]
    anchors.append(np.zeros(2))
    local = _smooth(np.array(anchors[::-1]), n)
    rot = _rotation(rng.uniform(0, 2 * np.pi))
    return _assemble(name, rng, rot, local, circles, n=n, lateral_m=5_000.0, budget=18060)


def rings(rng: np.random.Generator, difficulty: float) -> _Draft:
    """The goal inside one or two rings of threats, gaps of one to four turn radii."""
    count = 2 if rng.random() < 0.3 + 0.5 * difficulty else 1
    bearings = [float(rng.uniform(-1.0, 1.0)) for _ in range(count)]
    widths = [R_MIN_M * float(rng.uniform(1.0, 4.0 - 2.0 * difficulty)) for _ in range(count)]
    return _ringed("rings", rng, bearings=bearings, widths=widths, n=16)


def behind(rng: np.random.Generator, difficulty: float) -> _Draft:
    """The goal in a ring open only away from the start, 100 to 180 degrees round."""
    side = 1.0 if rng.random() < 0.5 else -1.0
    bearing = side * math.radians(float(rng.uniform(100.0, 180.0)))
    width = R_MIN_M * float(rng.uniform(2.0, 4.0 - 1.5 * difficulty))
    return _ringed("behind", rng, bearings=[bearing], widths=[width], n=18)


def mountain(rng: np.random.Generator, difficulty: float) -> _Draft:
    """A ridge above the ceiling across the way, cut by two to four cols, some defended by
    a threat; the clear col high enough that the climb (and the dive beyond) bind."""
    n = 12
    length, half = 16_000.0, 3_500.0
    ceiling = VEHICLE["max_altitude_m"]
    floor, top = 300.0, ceiling + 300.0
    ridge_x, plateau, flank = length / 2, 600.0, 1_500.0
    k = int(rng.integers(2, 5))
    slots = np.concatenate([-np.linspace(0.25, 0.75, 3), np.linspace(0.25, 0.75, 3)])
    cols_y = np.sort(rng.choice(slots * half, size=k, replace=False))
    clear = int(rng.integers(0, k))
    start_z = floor + 500.0
    edge = ridge_x - plateau / 2 - 300.0  # where the climb must be done by
    up = 0.88 * math.tan(math.radians(VEHICLE["max_climb_deg"]))
    bind = 0.6 + 0.3 * difficulty
    col_y = cols_y[clear]
    reach = float(np.hypot(edge, col_y))
    col_z = start_z + bind * up * reach - VEHICLE["min_agl_m"] - 20.0
    down = 0.88 * math.tan(math.radians(VEHICLE["max_dive_deg"]))
    far = float(np.hypot(length - edge - plateau - 600.0, col_y))
    goal_z = max(col_z + 120.0 - bind * down * far, floor + 250.0)
    col_floor = np.full(k, col_z)
    col_floor[np.arange(k) != clear] = col_z - rng.uniform(0, 250.0, size=k - 1)

    def height(x: Array, y: Array) -> Array:
        across = np.clip((np.abs(x - ridge_x) - plateau / 2) / flank, 0.0, 1.0)
        mask = 0.5 * (1 + np.cos(np.pi * across))
        ridge = np.full_like(x, top)
        for cy, cz in zip(cols_y, col_floor, strict=True):
            ridge -= (top - cz) * np.exp(-(((y - cy) / 700.0) ** 4))
        ridge = np.maximum(ridge, floor)
        return floor + 40 * np.sin(x / 900.0) * np.cos(y / 1100.0) + mask * (ridge - floor)

    anchors = np.array(
        [[0, 0], [edge - flank - 400, col_y], [length - edge + flank + 400, col_y], [length, 0]]
    )
    local = _smooth(anchors, n, rounds=2)
    defended = [i for i in range(k) if i != clear and rng.random() < 0.4 + 0.5 * difficulty]
    circles = [(np.array([ridge_x, cols_y[i]]), float(rng.uniform(500.0, 700.0))) for i in defended]
    circles = [c for c in circles if _clearance(c[0][None], local)[0] > c[1] + 200.0]
    lo, hi = np.array([-half, -3 * half]), np.array([length + half, 3 * half])
    terrain = {"grid": _grid(height, lo, hi, 250.0)}
    draft = _assemble(
        "mountain", rng, np.eye(2), local, circles, n=n, lateral_m=half, budget=12060,
        altitude_m=start_z, terrain=terrain,
    )  # fmt: skip
    draft.data["goal"][2] = round(goal_z / METRES_PER_UNIT, 3)
    return draft


def valley(rng: np.random.Generator, difficulty: float) -> _Draft:
    """A winding valley between walls above the ceiling, a threat beside its floor."""
    n = 16
    length = float(rng.uniform(11_000.0, 14_000.0))
    bends = int(rng.integers(1, 3))
    amp = float(rng.uniform(1.0, 1.3 + 0.5 * difficulty)) * 1_000.0 / bends**1.5
    phase = float(rng.uniform(0, 2 * np.pi))
    floor0, rise = 400.0, float(rng.uniform(-200.0, 300.0))
    half_floor = float(rng.uniform(450.0, 650.0)) - 150.0 * difficulty
    wall, top = 900.0, VEHICLE["max_altitude_m"] + 300.0

    def centre(x: Array) -> Array:
        t = np.clip(x / length, 0.0, 1.0)
        return amp * (np.sin(2 * np.pi * bends * t + phase) - np.sin(phase)) * np.sin(np.pi * t)

    def height(x: Array, y: Array) -> Array:
        floor = floor0 + rise * np.clip(x / length, 0.0, 1.0)
        side = np.clip((np.abs(y - centre(x)) - half_floor) / wall, 0.0, 1.0)
        return floor + (top - floor) * (0.5 - 0.5 * np.cos(np.pi * side))

    xs = np.linspace(0, length, 200)
    local = _smooth(np.column_stack([xs, centre(xs)]), n, rounds=0)
    x_t = float(rng.uniform(0.3, 0.7)) * length
    side = 1.0 if rng.random() < 0.5 else -1.0
    r_t = float(rng.uniform(200.0, 350.0))
    c_t = np.array([x_t, float(centre(np.array(x_t))) + side * (half_floor * 0.6 + r_t)])
    circles = [(c_t, r_t)] if _clearance(c_t[None], local)[0] > r_t + 160.0 else []
    lo = np.array([-2_000.0, -amp * 2 - 3_000.0])
    hi = np.array([length + 2_000.0, amp * 2 + 3_000.0])
    terrain = {"grid": _grid(height, lo, hi, 200.0)}
    draft = _assemble(
        "valley", rng, np.eye(2), local, circles, n=n, lateral_m=2 * amp + 1_000.0,
        budget=12060, altitude_m=floor0 + 250.0, terrain=terrain,
    )  # fmt: skip
    draft.data["goal"][2] = round((floor0 + rise + 250.0) / METRES_PER_UNIT, 3)
    return draft


def dem(rng: np.random.Generator, difficulty: float) -> _Draft:
    """Real SRTM terrain (the bundled White Mountains tile) and polygon no-fly zones
    across the way, the start and goal 300 m above the ground."""
    if not DEM_TILE.is_file():
        raise InputError(f"the bundled DEM tile {DEM_TILE} is missing", field="--family")
    n = 12
    start = np.array([rng.uniform(-1_000.0, 4_000.0), rng.uniform(-4_000.0, 5_000.0)])
    goal = np.array([rng.uniform(15_000.0, 20_000.0), rng.uniform(-4_000.0, 5_000.0)])
    axis = goal - start
    normal = np.array([-axis[1], axis[0]]) / np.hypot(*axis)
    bend = float(rng.uniform(1_200.0, 2_200.0)) * (1 if rng.random() < 0.5 else -1)
    anchors = np.array([start, start + 0.5 * axis + bend * normal, goal])
    xy = _smooth(anchors, n, rounds=2)
    zones = []
    geo = _dem_frame()
    for k in range(int(2 + 3 * difficulty + rng.integers(0, 2))):
        t = float(rng.uniform(0.2, 0.8))
        offset = float(rng.uniform(-1.2, 0.3)) * bend  # mostly across the straight line
        centre = start + t * axis + offset * normal
        room = _clearance(centre[None], xy)[0] - VEHICLE["threat_margin_m"] - 200.0
        size = min(float(rng.uniform(500.0, 1_100.0)), room)
        if size < 250.0:
            continue
        phis = np.sort(rng.uniform(0, 2 * np.pi, size=int(rng.integers(4, 8))))
        ring = centre + size * np.column_stack([np.cos(phis), np.sin(phis)])
        lat, lon = _to_geo(geo, ring)
        polygon = [[round(a, 6), round(b, 6)] for a, b in zip(lat, lon, strict=True)]
        zones.append({"name": f"no-fly {k}", "kind": "no_fly", "polygon": polygon})
    data = _base(
        "dem", start=np.array([*start, 0.0]), goal=np.array([*goal, 0.0]), waypoints=n,
        lateral_m=1_500.0, budget=12060, description="generated dem instance",
    )  # fmt: skip
    data["frame"]["home"] = dict(DEM_HOME)
    lat, lon = _to_geo(geo, np.vstack([start, goal]))
    data["start"] = {"latitude_deg": round(lat[0], 6), "longitude_deg": round(lon[0], 6),
                     "agl_m": 300}  # fmt: skip
    data["goal"] = {"latitude_deg": round(lat[1], 6), "longitude_deg": round(lon[1], 6),
                    "agl_m": 300}  # fmt: skip
    data["terrain"] = {"dem": str(DEM_TILE), "dem_margin_m": 500.0}
    if zones:
        data["zones"] = {"items": zones}
    return _Draft(data=data, witness_xy_m=xy)


def _dem_frame() -> GeoFrame:
    return GeoFrame(**DEM_HOME)


def _to_geo(geo: GeoFrame, xy: Array) -> tuple[list[float], list[float]]:
    enu = np.column_stack([xy, np.zeros(len(xy))])
    lla = geo.to_geodetic(enu)
    return [float(v) for v in lla[:, 0]], [float(v) for v in lla[:, 1]]


FAMILIES: dict[str, Callable[[np.random.Generator, float], _Draft]] = {
    "corridor": corridor,
    "mountain": mountain,
    "rings": rings,
    "behind": behind,
    "wide": wide,
    "clutter": clutter,
    "valley": valley,
    "dem": dem,
}


# -- the door ----------------------------------------------------------------------------


def generate(family: str, seed: int, *, difficulty: float = 0.5) -> Generated:
    """Instance `seed` of `family` at `difficulty` (0 easy .. 1 hard), proven solvable:
    the first of its draws whose witness path is feasible (InputError for an unknown
    family or a difficulty outside [0, 1])."""
    if family not in FAMILIES:
        raise InputError(
            f"unknown family {family!r}; expected one of {', '.join(FAMILIES)}", field="--family"
        )
    if not 0.0 <= difficulty <= 1.0 or not math.isfinite(difficulty):
        raise InputError(f"expected 0 to 1, got {difficulty!r}", field="--difficulty")
    if seed < 0:
        raise InputError(f"expected a seed >= 0, got {seed}", field="--seed")
    index = list(FAMILIES).index(family)
    rng = np.random.default_rng([index, seed])
    for attempt in range(1, ATTEMPTS + 1):
        draft = FAMILIES[family](rng, difficulty)
        draft.data["name"] = f"{family}-{seed}"
        proven = _prove(draft)
        if proven is not None:
            scenario, witness, cost = proven
            return Generated(
                family=family, seed=seed, difficulty=difficulty, data=draft.data,
                scenario=scenario, witness_enu_m=witness, witness_cost=cost, attempts=attempt,
            )  # fmt: skip
    raise RuntimeError(f"{family} seed {seed}: no instance proven in {ATTEMPTS} draws")


def _prove(draft: _Draft) -> tuple[Scenario, Array, float] | None:
    """The scenario and its feasible witness (n + 2, 3), or None: the draft is invalid
    (refused when loaded) or its witness breaks a constraint."""
    try:
        _home_on_the_ground(draft.data)
        scenario = parse_scenario(draft.data, source=f"<{draft.data['name']}>")
    except ScenarioError:
        return None
    problem = Problem.from_scenario(scenario)
    xy = draft.witness_xy_m
    z = lowest_profile(problem, xy)
    if z is None:
        return None
    witness = np.column_stack([xy, z])
    ev = problem.evaluate_points(witness[None])
    if float(ev.violation[0]) > FEASIBLE_TOL or _straight_feasible(problem, len(xy) - 2):
        return None
    return scenario, witness, float(ev.cost[0])


def _home_on_the_ground(data: dict[str, Any]) -> None:
    """Home (the runway the take-off rolls on) at the analytic terrain's height there,
    rounded up to 0.1 m (never under the ground the climb starts from); the DEM family's
    is its airfield's published elevation, within 1 m of the tile's. Where a home is does
    not change the planning problem."""
    if "dem" in data.get("terrain", {}):
        return
    airborne = {**data, "mission": {**data.get("mission", {}), "takeoff": {"enabled": False}}}
    terrain = Terrain.of(parse_scenario(airborne, source=f"<{data['name']}>"))
    if not terrain.flat:
        data["frame"]["home"]["altitude_m"] = math.ceil(terrain.height_at(0.0, 0.0) * 10) / 10


def _straight_feasible(problem: Problem, n: int) -> bool:
    """Whether the straight line, at its lowest profile, is already a feasible path (an
    instance no obstacle stands in the way of is discarded)."""
    start, goal = problem.encoding.start_m, problem.encoding.goal_m
    t = np.linspace(0.0, 1.0, n + 2)[:, None]
    xy = start[:2] + t * (goal[:2] - start[:2])
    z = lowest_profile(problem, xy)
    if z is None:
        return False
    ev = problem.evaluate_points(np.column_stack([xy, z])[None])
    return bool(ev.violation[0] <= FEASIBLE_TOL)


def witness_feasible(scenario: Scenario, witness_enu_m: Array) -> bool:
    """Whether a path is feasible under the planner's own constraints (every shortfall 0)."""
    ev = Problem.from_scenario(scenario).evaluate_points(np.asarray(witness_enu_m)[None])
    return bool(ev.violation[0] <= FEASIBLE_TOL)


def scenario_yaml(generated: Generated, path: str | os.PathLike[str]) -> str:
    """The instance as YAML, for a file at `path`: the DEM named relative to it, the
    witness (map units) in the header's comments."""
    data = dict(generated.data)
    terrain = data.get("terrain", {})
    if "dem" in terrain:
        where = Path(os.path.abspath(path)).parent
        data["terrain"] = {**terrain, "dem": os.path.relpath(terrain["dem"], where)}
    s = generated.scenario.scale
    lines = [
        f"# Generated by uavplan scenario generate --family {generated.family} "
        f"--seed {generated.seed} --difficulty {generated.difficulty:g}",
        f"# Witness (feasible under the planner's constraints, cost {generated.witness_cost:.1f}),",
        "# map units [x, y, z] from start to goal:",
    ]
    lines += [f"#   [{x / s:.2f}, {y / s:.2f}, {z / s:.2f}]" for x, y, z in generated.witness_enu_m]
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    return "\n".join(lines) + "\n" + body


def write_generated(generated: Generated, path: str | os.PathLike[str]) -> Path:
    """Write the instance's YAML to `path`, atomically."""
    return write_text_atomic(Path(path), scenario_yaml(generated, path))

"""The planning problem: the paper's cost (eqs. 1-4) and the hard constraints, vectorised.

Everything is evaluated for a whole population of waypoint paths at once, shaped
(NP, N, 3) in local metres. The cost terms are computed in map units, as the paper prints
them, so its weights mean what they meant there:

- length  f(l) = sum_i l_i^2, l_i the 3-D length of segment i (eq. 2);
- height  f(h) = sum_i h_i, h_i the mean altitude above sea level of segment i (eq. 3);
- threat  f(c) (eq. 4): segment i is charged for threat k when it comes within the threat's
  radius (R_ik <= R_k, R_ik read as the least horizontal distance between the segment and
  the threat centre), with L_i / 5 * t_k * sum over the points at 0.1, 0.3, 0.5, 0.7, 0.9 of
  the segment of 1 / d^4, d the horizontal distance of that point to the centre.
  `threat_term` is that equation in Python, the one the flight's scoring uses; the
  compiled kernel mirrors it (tests/test_kernel_agreement.py).

Hard constraints, each a non-negative shortfall (0 when met), in map units for distances
and radians for angles. Before they are added up, each is divided by a scale that means
something for it (`Problem.violation_scales`: the threat margin, the minimum height, the
turn and climb limits, R_min), so one unit of each is "as bad as" one unit of any other;
that normalised sum is the violation Deb's feasibility rules compare.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import maximum_filter

from mission_planner.geometry import point_segment_distance
from mission_planner.planning._kernels import (
    N_TERMS,
    N_VIOLATIONS,
    TERM_HEIGHT,
    TERM_LENGTH,
    TERM_THREAT,
    V_THREAT,
    evaluate_population,
    region_maxima,
    tile_maxima,
    weigh_population,
)
from mission_planner.planning.encoding import AxisEncoding, PlaneEncoding
from mission_planner.world._zones_kernel import zones_population
from mission_planner.world.dem import bilinear
from mission_planner.world.scenario import Scenario
from mission_planner.world.terrain import Terrain
from mission_planner.world.zones import THREAT_FRACTIONS
from mission_planner.world.zones import kernel_args as zone_kernel_args

CONSTRAINTS = ("threat", "terrain", "altitude", "turn", "climb", "turn_room")
# Terrain is read from a raster at a twelfth of its shortest feature, and sampled along
# every segment and chord at that spacing, never farther apart than this.
MAX_TERRAIN_SPACING_M = 50.0
FEASIBLE_TOL = 1e-9
# Floor of the vertical scale (terrain, altitude) when min_agl_m is 0.
MIN_VERTICAL_SCALE_M = 10.0

Array = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class Evaluation:
    cost: Array  # (NP,) weighted cost F
    violation: Array  # (NP,) summed constraint shortfall (normalised, for the path problem)

    @property
    def feasible(self) -> NDArray[np.bool_]:
        return self.violation <= FEASIBLE_TOL


@dataclass(frozen=True, kw_only=True, eq=False)
class CostTerms:
    """The unweighted terms of the paper's cost, map units, one per path (...,)."""

    length: Array  # f(l), eq. (2): the segments' squared 3-D lengths, summed
    height: Array  # f(h), eq. (3): the segments' mean altitudes above sea level, summed
    threat: Array  # f(c), eq. (4): over the threats

    def as_floats(self) -> dict[str, float]:
        """One path's terms by name, as plan.json's `cost_terms` holds them."""
        return {name: float(getattr(self, name)) for name in ("length", "height", "threat")}


@dataclass(frozen=True, kw_only=True, eq=False)
class TerrainRaster:
    """The terrain sampled on a fine grid over the searched corridor, for the planner's
    inner loop, which reads it bilinearly at samples `step_m` apart along each segment.

    `heights_m` are raised by `pad_m`, a bound on how much those two approximations can
    read the ground low: bilinear interpolation errs by at most h^2/8 of the concave
    curvature across a cell of side h (it reproduces the xy term exactly), and samples h
    apart along a segment miss at most h^2/8 of the concave curvature along it (bounded by
    the larger axis curvature plus the cross term). The curvatures are the grid's second
    differences, and half as much again covers curvature peaking between nodes. So the
    planner never sees the ground lower than it is; the checks use the exact terrain."""

    x0_m: float
    y0_m: float
    step_m: float
    heights_m: Array
    pad_m: float

    @classmethod
    def build(cls, terrain: Terrain, corners: Array, *, step_m: float) -> TerrainRaster:
        lo = corners.min(axis=0) - 2 * step_m
        hi = corners.max(axis=0) + 2 * step_m
        xs = np.arange(lo[0], hi[0] + step_m, step_m)
        ys = np.arange(lo[1], hi[1] + step_m, step_m)
        gx, gy = np.meshgrid(xs, ys)
        return cls.of_nodes(float(xs[0]), float(ys[0]), step_m, terrain(gx, gy))

    @classmethod
    def of_nodes(cls, x0_m: float, y0_m: float, step_m: float, nodes: Array) -> TerrainRaster:
        """The raster of given terrain nodes (a DEM's own: `Terrain.grid_nodes`), padded."""
        pad = _interpolation_pad(nodes)
        return cls(
            x0_m=x0_m,
            y0_m=y0_m,
            step_m=step_m,
            heights_m=nodes + pad,
            pad_m=float(pad.max()),
        )

    def interpolate(self, x_m: Array, y_m: Array) -> Array:
        """The raster read as the kernel reads it (`dem.bilinear`, mirrored there)."""
        return bilinear(self.heights_m, self.x0_m, self.y0_m, self.step_m, x_m, y_m)


@dataclass(frozen=True, eq=False)
class Problem:
    """A scenario turned into arrays: encoding, cost weights, threats and limits in metres."""

    scenario: Scenario
    encoding: AxisEncoding | PlaneEncoding  # the paper's (de, cde, lshade) or free (default)
    terrain: Terrain
    raster: TerrainRaster
    threat_centers_m: Array  # (K, 2)
    threat_radii_m: Array  # (K,)
    threat_levels: Array  # (K,)
    terrain_spacing_m: float
    # Deb's rules on the normalised sum (`violation_scales`); False: on the raw sum of map
    # units and radians, as the paper's DE and chaotic DE were tuned and reproduced with.
    normalised: bool = True

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Problem:
        s = scenario.scale
        p = scenario.planner
        v = scenario.vehicle
        terrain = Terrain.of(scenario)
        start = np.asarray(scenario.start, dtype=float) * s
        goal = np.asarray(scenario.goal, dtype=float) * s
        lateral = p.lateral_range * s
        corridor = _corridor_corners(start, goal, lateral)
        if p.min_altitude is not None:
            floor = p.min_altitude * s
        elif terrain.flat:
            floor = v.planned_agl_m
        else:
            floor = _lowest_terrain(terrain, start, goal, lateral) + v.planned_agl_m
        alt_min, alt_max = _reachable_altitudes(scenario, start, goal, floor)
        encoding = AxisEncoding(
            start_m=start,
            goal_m=goal,
            n_waypoints=p.waypoints,
            lateral_range_m=lateral,
            altitude_min_m=alt_min,
            altitude_max_m=alt_max,
        )
        spacing = MAX_TERRAIN_SPACING_M
        if terrain.flat:
            raster = TerrainRaster(x0_m=0, y0_m=0, step_m=1, heights_m=np.zeros((2, 2)), pad_m=0)
        elif (nodes := terrain.grid_nodes(corridor)) is not None:
            # A DEM alone: the raster is the DEM's own nodes, so the planner, the checks
            # and the flight read one grid (the pad covers sampling along segments).
            raster = TerrainRaster.of_nodes(*nodes)
            spacing = min(raster.step_m, MAX_TERRAIN_SPACING_M)
        else:
            feature = terrain.feature_size_m()
            step = float(np.clip(feature / 12, 2.0, MAX_TERRAIN_SPACING_M))
            # Keep the raster to a few million nodes whatever the corridor's size.
            area = np.prod(corridor.max(axis=0) - corridor.min(axis=0))
            step = max(step, float(np.sqrt(area / 4e6)))
            raster = TerrainRaster.build(terrain, corridor, step_m=step)
            spacing = step
        threats = scenario.threats
        return cls(
            scenario=scenario,
            encoding=encoding,
            terrain=terrain,
            raster=raster,
            threat_centers_m=np.array([t.center for t in threats], dtype=float).reshape(-1, 2) * s,
            threat_radii_m=np.array([t.radius for t in threats], dtype=float) * s,
            threat_levels=np.array([t.level for t in threats], dtype=float),
            terrain_spacing_m=spacing,
        )

    @property
    def dimension(self) -> int:
        return self.encoding.dimension

    def with_encoding(self, encoding: AxisEncoding | PlaneEncoding) -> Problem:
        """The same problem (cost, constraints, terrain) over another encoding."""
        return replace(self, encoding=encoding)

    def to_x(self, genes: Array) -> Array:
        """Genes (..., D) in [0, 1] -> waypoints (..., n + 2, 3), ENU metres (the
        optimizer's result in this problem's space)."""
        return self.encoding.decode(genes)

    @cached_property
    def _kernel_args(self) -> tuple[Any, ...]:
        v = self.scenario.vehicle
        r = self.raster
        blocks = tile_maxima(r.heights_m)
        return (
            float(self.scenario.scale),
            self.threat_centers_m,
            self.threat_radii_m,
            self.threat_levels,
            float(v.threat_margin_m),
            float(v.turn_radius_min_m),
            float(np.radians(v.max_turn_deg)),
            float(np.radians(v.max_climb_deg)),
            float(np.radians(v.max_dive_deg)),
            float(v.max_altitude_m),
            float(v.planned_agl_m),
            float(self.terrain_spacing_m),
            r.x0_m,
            r.y0_m,
            1.0 / r.step_m,
            r.heights_m,
            self.terrain.flat,
            blocks,
            region_maxima(blocks),
        )

    def _run(self, points: Array) -> tuple[Array, Array]:
        p = np.asarray(points, dtype=float)
        batch = p.shape[:-2]
        p = np.ascontiguousarray(p.reshape(-1, p.shape[-2], 3))
        terms, viol = evaluate_population(p, *self._kernel_args)
        if self._zone_args is not None:  # polygon and circle zones (docs/geography.md)
            zone_cost, zone_viol = zones_population(p, *self._zone_args)
            terms[:, TERM_THREAT] += zone_cost
            viol[:, V_THREAT] += zone_viol
        return terms.reshape(*batch, N_TERMS), viol.reshape(*batch, N_VIOLATIONS)

    @cached_property
    def _zone_args(self) -> tuple[Any, ...] | None:
        return zone_kernel_args(self.scenario)

    def cost_terms(self, points: Array) -> CostTerms:
        """Unweighted f(l), f(h), f(c) (map units) of paths (..., N, 3) in metres."""
        return self._terms(self._run(points)[0])

    @staticmethod
    def _terms(terms: Array) -> CostTerms:
        return CostTerms(
            length=terms[..., TERM_LENGTH],
            height=terms[..., TERM_HEIGHT],
            threat=terms[..., TERM_THREAT],
        )

    def constraint_violations(self, points: Array) -> dict[str, Array]:
        """Each constraint's shortfall for paths (..., N, 3), keyed by name (CONSTRAINTS).

        threat: metres inside (radius + margin), summed over segments, corner chords and
        threats; terrain: the worst shortfall below min AGL of each segment and chord,
        summed; altitude: metres above the ceiling at the waypoints; turn, climb: radians
        beyond the limits; turn_room: metres of leg missing for the fillets at its ends.
        Distances are then divided by metres_per_unit.
        """
        _, viol = self._run(points)
        return {name: viol[..., col] for col, name in enumerate(CONSTRAINTS)}

    @cached_property
    def violation_scales(self) -> Array:
        """What one unit of each constraint's normalised violation is, in the units of
        `constraint_violations` (CONSTRAINTS order): threat, the clearance margin (the
        smallest threat radius when the margin is 0); terrain and altitude, the minimum
        height above the terrain (at least MIN_VERTICAL_SCALE_M); turn, the turn limit;
        climb, the tighter of the climb and dive limits; turn_room, R_min."""
        v = self.scenario.vehicle
        s = float(self.scenario.scale)
        margin = v.threat_margin_m
        if margin <= 0:
            margin = float(self.threat_radii_m.min()) if len(self.threat_radii_m) else 1.0
        vertical = max(v.min_agl_m, MIN_VERTICAL_SCALE_M)
        return np.array(
            [
                margin / s,
                vertical / s,
                vertical / s,
                np.radians(v.max_turn_deg),
                np.radians(min(v.max_climb_deg, v.max_dive_deg)),
                v.turn_radius_min_m / s,
            ]
        )

    def normalised_violations(self, points: Array) -> dict[str, Array]:
        """`constraint_violations` divided by `violation_scales`: dimensionless."""
        _, viol = self._run(points)
        viol = viol / self.violation_scales
        return {name: viol[..., col] for col, name in enumerate(CONSTRAINTS)}

    def weighted(self, terms: CostTerms) -> Array:
        w = self.scenario.weights
        return w.length * terms.length + w.height * terms.height + w.threat * terms.threat

    @cached_property
    def _weigh_args(self) -> tuple[Array, Array]:
        """`weigh_population`'s weights (eq. 1) and the divisors of the shortfalls."""
        w = self.scenario.weights
        divisors = self.violation_scales if self.normalised else np.ones(N_VIOLATIONS)
        return np.array([w.length, w.height, w.threat]), divisors

    def evaluate_points(self, points: Array) -> Evaluation:
        terms, viol = self._run(points)
        batch = terms.shape[:-1]
        cost, violation = weigh_population(
            terms.reshape(-1, N_TERMS), viol.reshape(-1, N_VIOLATIONS), *self._weigh_args
        )
        return Evaluation(cost=cost.reshape(batch), violation=violation.reshape(batch))

    def evaluate(self, genes: Array) -> Evaluation:
        """Cost and violation of a population of gene vectors (NP, D) in [0, 1]."""
        return self.evaluate_points(self.encoding.decode(genes))


def lower_bound(problem: Problem, box: tuple[Array, Array]) -> float:
    """A cost no path from start to goal with n interior waypoints goes below (map units,
    weighted): the squared lengths of n + 1 legs sum to at least the straight 3-D
    distance squared over n + 1 (Cauchy-Schwarz), the height term to at least the ends'
    half altitudes plus n times the lowest altitude a waypoint may take (the ground
    sampled on a 100 x 100 grid of `box`, the (lower, upper) corners of the area searched,
    plus the planned height), and the threat term to 0."""
    s = problem.scenario.scale
    v = problem.scenario.vehicle
    start, goal = problem.encoding.start_m, problem.encoding.goal_m
    n = problem.scenario.planner.waypoints
    length = float(np.sum((goal - start) ** 2)) / s**2 / (n + 1)
    floor = v.planned_agl_m
    if not problem.terrain.flat:
        lo, hi = box
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 100), np.linspace(lo[1], hi[1], 100))
        floor += float(problem.terrain(gx, gy).min())
    floor = min(floor, float(start[2]), float(goal[2]))
    height = (0.5 * (start[2] + goal[2]) + n * floor) / s
    w = problem.scenario.weights
    return w.length * length + w.height * height


def threat_term(
    legs_m: Sequence[ArrayLike],
    *,
    centers_m: ArrayLike,
    radii_m: ArrayLike,
    levels: ArrayLike,
    metres_per_unit: float,
) -> float:
    """Eq. (4), f(c), summed over `legs_m`, in map units; each leg a polyline (K, 3) in
    metres, a straight segment being two points.

    A leg is charged for threat k (centre, radius in metres, level t_k) when its least
    horizontal distance to the centre is within the radius: L / 5 * t_k * sum of 1 / d^4
    over the points at 0.1, 0.3, ..., 0.9 of its horizontal length, L its 3-D length and
    d the points' horizontal distances to the centre, both in map units.
    """
    centers = np.asarray(centers_m, dtype=float).reshape(-1, 2)
    radii = np.asarray(radii_m, dtype=float).reshape(-1)
    level = np.asarray(levels, dtype=float).reshape(-1)
    inv_s = 1.0 / metres_per_unit
    fractions = np.asarray(THREAT_FRACTIONS)
    total = 0.0
    for leg in legs_m:
        q = np.asarray(leg, dtype=float).reshape(-1, 3)
        if len(q) < 2 or not len(radii):
            continue
        steps = np.diff(q, axis=0)
        length_u = float(np.linalg.norm(steps, axis=1).sum()) * inv_s
        stations = np.concatenate([[0.0], np.cumsum(np.hypot(steps[:, 0], steps[:, 1]))])
        if stations[-1] > 0:
            at = fractions * stations[-1]
            fx, fy = np.interp(at, stations, q[:, 0]), np.interp(at, stations, q[:, 1])
        else:  # a vertical leg: every point is its foot
            fx, fy = np.full(len(fractions), q[0, 0]), np.full(len(fractions), q[0, 1])
        reach = point_segment_distance(centers[:, None, :], q[None, :-1], q[None, 1:])[0]
        charged = reach.min(axis=1) <= radii
        for k in np.flatnonzero(charged):
            dx = (fx - centers[k, 0]) * inv_s
            dy = (fy - centers[k, 1]) * inv_s
            d2 = np.maximum(dx * dx + dy * dy, 1e-12)
            total += length_u / 5.0 * level[k] * float(np.sum(1.0 / (d2 * d2)))
    return total


def _interpolation_pad(nodes: Array) -> Array:
    """Per-node bound on how much bilinear reading and sampling at the node spacing can
    under-read the ground nearby (see TerrainRaster), from the grid's second differences
    (h^2 times the curvatures); only concavity reads the ground low (a convex kink, as where
    Zheng's max() joins a peak to the base, reads high). Taken over a 5 x 5 neighbourhood,
    so a sample between two nodes is covered by the curvature of every cell it can touch."""
    rows, cols = nodes.shape
    cxx = np.zeros((rows, cols))
    cyy = np.zeros((rows, cols))
    cxy = np.zeros((rows, cols))
    cxx[:, 1:-1] = np.maximum(-np.diff(nodes, n=2, axis=1), 0.0)
    cyy[1:-1, :] = np.maximum(-np.diff(nodes, n=2, axis=0), 0.0)
    cxy[:-1, :-1] = np.abs(np.diff(np.diff(nodes, axis=0), axis=1))
    interpolation = (cxx + cyy) / 8.0
    sampling = (np.maximum(cxx, cyy) + cxy) / 8.0
    local = maximum_filter(interpolation + sampling, size=5, mode="nearest")
    return 1.5 * local + 0.01


def _reachable_altitudes(
    scenario: Scenario, start: Array, goal: Array, floor_m: float
) -> tuple[Array, Array]:
    """Altitude bounds of each plane: what the climb and dive limits can reach from the
    start and still leave reachable at the goal, over a horizontal distance of
    `detour_factor` times the straight one; never below `floor_m` or above the ceiling."""
    p, v = scenario.planner, scenario.vehicle
    length = float(np.hypot(*(goal[:2] - start[:2])))
    a = np.arange(1, p.waypoints + 1) / (p.waypoints + 1) * length * p.detour_factor
    b = length * p.detour_factor - a
    up, down = np.tan(np.radians(v.max_climb_deg)), np.tan(np.radians(v.max_dive_deg))
    hi = np.minimum(start[2] + up * a, goal[2] + down * b)
    lo = np.maximum(start[2] - down * a, goal[2] - up * b)
    hi = np.minimum(hi, v.max_altitude_m)
    lo = np.maximum(lo, min(floor_m, start[2], goal[2]))
    # Keep a band to search even where the cone closes (start and goal far apart in height).
    hi = np.maximum(hi, lo + 1.0)
    return lo, hi


def _corridor_corners(start: Array, goal: Array, lateral_m: float) -> Array:
    axis = goal[:2] - start[:2]
    normal = np.array([-axis[1], axis[0]]) / float(np.hypot(*axis))
    return np.array(
        [
            start[:2] + lateral_m * normal,
            start[:2] - lateral_m * normal,
            goal[:2] + lateral_m * normal,
            goal[:2] - lateral_m * normal,
        ]
    )


def _lowest_terrain(terrain: Terrain, start: Array, goal: Array, lateral_m: float) -> float:
    """Lowest ground over the searched corridor (sampled on a grid finer than its features)."""
    if terrain.flat:
        return 0.0
    axis = goal[:2] - start[:2]
    length = float(np.hypot(*axis))
    along, normal = axis / length, np.array([-axis[1], axis[0]]) / length
    step = terrain.feature_size_m() / 4
    u = np.linspace(0.0, length, max(int(length / step), 2) + 1)
    w = np.linspace(-lateral_m, lateral_m, max(int(2 * lateral_m / step), 2) + 1)
    uu, ww = np.meshgrid(u, w)
    x = start[0] + uu * along[0] + ww * normal[0]
    y = start[1] + uu * along[1] + ww * normal[1]
    return float(terrain(x, y).min())

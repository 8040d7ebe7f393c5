"""Cheap routes for the default planner to start from: shortest paths on a coarse grid.

The search box (start and goal, widened by `planner.lateral_range` on every side) is cut
into about GRID_CELLS cells a side. A cell is blocked when it lies within a threat's
radius plus the clearance margin (plus most of a cell, so that the straight lines drawn
between cell centres stay out too), or where the ground plus the minimum height is above
the ceiling. Dijkstra over the free cells (16 neighbours: headings every 22.5 degrees)
gives the shortest route; routes through other gaps come from the penalty method (the
cells near each route found are made dearer, and the search run again), and one more
route is charged for the height the terrain forces. Each route is pulled straight
(greedy line of sight over the free cells, and over ground no higher than what it cuts
off), then resampled at n equally spaced waypoints whose altitudes a small linear
programme makes the lowest that clear the terrain and keep within the climb and dive
limits. The routes need not be feasible: they put the population in the right corridors,
and the optimizer does the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt
from scipy.optimize import linprog
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from mission_planner.planning.cost import Problem

Array = NDArray[np.float64]

GRID_CELLS = 90  # cells along the box's longer side
ROUTES = 4  # shortest-distance routes by the penalty method, plus one height-charged route
# A threat blocks cells out to radius + margin + this many cells, so that the lines drawn
# between cell centres stay out; finer grids (`FINE_GRIDS`) take less, to keep open the
# gaps a coarse one closes.
BUFFER_CELLS = 0.75
PENALTY = 4.0  # weight factor near a route already found
PENALTY_RADIUS_CELLS = 3
CLEARANCE_M = 5.0  # a route's legs are kept this far above the planner's terrain
CLIMB_SHARE = 0.88  # of the climb and dive limits a route's legs may use (fillet arcs)
SLACK_WEIGHT = 1e3  # of a metre of broken limit against a metre of altitude
# Offsets of the 16-neighbourhood (the 8 neighbours and the knight's moves).
_STEPS = np.array(
    [(dx, dy) for dx in range(-2, 3) for dy in range(-2, 3) if np.gcd(abs(dx), abs(dy)) == 1]
)


@dataclass(frozen=True, kw_only=True, eq=False)
class RouteGrid:
    """The blocked cells of the search box and each cell's lowest safe altitude."""

    x0_m: float
    y0_m: float
    cell_m: float
    blocked: NDArray[np.bool_]  # (rows, cols), rows go north
    need_m: Array  # (rows, cols) terrain + min AGL at the cell centre

    def centres(self) -> tuple[Array, Array]:
        rows, cols = self.blocked.shape
        xs = self.x0_m + (np.arange(cols) + 0.5) * self.cell_m
        ys = self.y0_m + (np.arange(rows) + 0.5) * self.cell_m
        return np.meshgrid(xs, ys)

    def cell_of(self, xy: Array) -> tuple[int, int]:
        rows, cols = self.blocked.shape
        i = int(np.clip((xy[0] - self.x0_m) // self.cell_m, 0, cols - 1))
        j = int(np.clip((xy[1] - self.y0_m) // self.cell_m, 0, rows - 1))
        return j, i

    def visible(self, a: Array, b: Array) -> bool:
        """Whether the straight line a-b crosses no blocked cell (sampled at 1/3 cell)."""
        return not bool(self.blocked[self.cells_on(a, b)].any())

    def cells_on(self, a: Array, b: Array) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(rows, columns) of the cells the line a-b crosses, sampled at 1/3 cell."""
        length = float(np.hypot(*(b - a)))
        t = np.linspace(0.0, 1.0, max(int(length / (self.cell_m / 3)), 1) + 1)
        pts = a[None, :] + t[:, None] * (b - a)[None, :]
        rows, cols = self.blocked.shape
        i = np.clip(((pts[:, 0] - self.x0_m) // self.cell_m).astype(int), 0, cols - 1)
        j = np.clip(((pts[:, 1] - self.y0_m) // self.cell_m).astype(int), 0, rows - 1)
        return j, i


def search_box(problem: Problem) -> tuple[Array, Array]:
    """(lower, upper) east-north corners: start and goal widened by the lateral range."""
    enc = problem.encoding
    ends = np.vstack([enc.start_m[:2], enc.goal_m[:2]])
    pad = problem.scenario.planner.lateral_range * problem.scenario.scale
    return ends.min(axis=0) - pad, ends.max(axis=0) + pad


def route_grid(
    problem: Problem, *, cells: int = GRID_CELLS, buffer_cells: float = BUFFER_CELLS
) -> RouteGrid:
    """The search box cut into `cells` cells along its longer side; a threat blocks out
    to its radius + margin + `buffer_cells` of a cell."""
    v = problem.scenario.vehicle
    lo, hi = search_box(problem)
    cell = float(max(hi - lo)) / cells
    cols = int(np.ceil((hi[0] - lo[0]) / cell))
    rows = int(np.ceil((hi[1] - lo[1]) / cell))
    grid = RouteGrid(
        x0_m=float(lo[0]),
        y0_m=float(lo[1]),
        cell_m=cell,
        blocked=np.zeros((rows, cols), dtype=bool),
        need_m=np.zeros((rows, cols)),
    )
    gx, gy = grid.centres()
    blocked = np.zeros((rows, cols), dtype=bool)
    buffer = v.threat_margin_m + buffer_cells * cell
    for (cx, cy), r in zip(problem.threat_centers_m, problem.threat_radii_m, strict=True):
        blocked |= np.hypot(gx - cx, gy - cy) < r + buffer
    if problem.terrain.flat:
        need = np.full((rows, cols), v.planned_agl_m)
    else:
        need = problem.terrain(gx, gy) + v.planned_agl_m + problem.raster.pad_m
        # What the climb and dive limits let the vehicle reach there, over a route
        # `detour_factor` times the straight distance from the start and to the goal (as
        # the axis encoding's altitude bands): higher ground cannot be flown over.
        detour = problem.scenario.planner.detour_factor
        start, goal = problem.encoding.start_m, problem.encoding.goal_m
        up, down = np.tan(np.radians(v.max_climb_deg)), np.tan(np.radians(v.max_dive_deg))
        reach = np.minimum(
            start[2] + up * detour * np.hypot(gx - start[0], gy - start[1]),
            goal[2] + down * detour * np.hypot(gx - goal[0], gy - goal[1]),
        )
        blocked |= need > np.minimum(reach, v.max_altitude_m)
    for end in (problem.encoding.start_m, problem.encoding.goal_m):
        blocked[grid.cell_of(end[:2])] = False  # the ends are checked at load
    return RouteGrid(x0_m=grid.x0_m, y0_m=grid.y0_m, cell_m=cell, blocked=blocked, need_m=need)


@dataclass(frozen=True, kw_only=True, eq=False)
class _Edges:
    """The grid's graph without its weights: the edges between free cells (16-neighbourhood)
    and where each lands in the CSR matrix, built once for the routes of one grid."""

    src: NDArray[np.intp]
    dst: NDArray[np.intp]
    half_step_m: Array  # half the edge's length: its weight is that times the ends' sum
    order: NDArray[np.intp]  # edge index of each stored CSR entry
    indices: NDArray[np.int32]
    indptr: NDArray[np.int32]
    nodes: int


def _edges(grid: RouteGrid) -> _Edges:
    rows, cols = grid.blocked.shape
    free = ~grid.blocked.ravel()
    jj, ii = np.divmod(np.arange(rows * cols), cols)
    heads, tails, halves = [], [], []
    for dx, dy in _STEPS:
        j2, i2 = jj + dy, ii + dx
        ok = free & (j2 >= 0) & (j2 < rows) & (i2 >= 0) & (i2 < cols)
        src = np.flatnonzero(ok)
        dst = j2[ok] * cols + i2[ok]
        keep = free[dst]
        # A long (knight's) step crosses two cells between its ends: both must be free.
        if abs(dx) + abs(dy) == 3:
            for mx, my in ((int(dx / 2), int(dy / 2)), (dx - int(dx / 2), dy - int(dy / 2))):
                keep &= free[(jj[src] + my) * cols + ii[src] + mx]
        src, dst = src[keep], dst[keep]
        heads.append(src)
        tails.append(dst)
        halves.append(np.full(len(src), grid.cell_m * float(np.hypot(dx, dy)) * 0.5))
    src, dst = np.concatenate(heads), np.concatenate(tails)
    # Each entry numbered (exactly, as a float) to learn where the conversion puts it.
    nodes = rows * cols
    numbered = np.arange(1, len(src) + 1, dtype=float)
    template = coo_matrix((numbered, (src, dst)), shape=(nodes, nodes)).tocsr()
    return _Edges(
        src=src,
        dst=dst,
        half_step_m=np.concatenate(halves),
        order=template.data.astype(np.intp) - 1,
        indices=template.indices,
        indptr=template.indptr,
        nodes=nodes,
    )


def _shortest(edges: _Edges, node_weight: Array, source: int, target: int) -> list[int] | None:
    """The cheapest path of cells, each edge charged its length times its ends' mean weight."""
    weights = edges.half_step_m * (node_weight[edges.src] + node_weight[edges.dst])
    graph = csr_matrix(
        (weights[edges.order], edges.indices, edges.indptr), shape=(edges.nodes, edges.nodes)
    )
    dist, pred = dijkstra(graph, indices=source, return_predecessors=True)
    if not np.isfinite(dist[target]):
        return None
    path = [target]
    while path[-1] != source:
        path.append(int(pred[path[-1]]))
    return path[::-1]


def _pull_straight(grid: RouteGrid, points: Array) -> Array:
    """Greedy line of sight: from each kept point, the farthest later one still visible
    over ground no higher than the stretch of route it cuts off (so that, in a valley, a
    shortcut does not climb the inside of a bend)."""
    need = grid.need_m[tuple(np.array([grid.cell_of(p) for p in points]).T)]
    kept = [0]
    i = 0
    while i < len(points) - 1:
        j = i + 1
        while j + 1 < len(points):
            cells = grid.cells_on(points[i], points[j + 1])
            if grid.blocked[cells].any() or grid.need_m[cells].max() > need[i : j + 2].max():
                break
            j += 1
        kept.append(j)
        i = j
    return points[kept]


def grid_routes(
    problem: Problem,
    *,
    cells: int = GRID_CELLS,
    buffer_cells: float = BUFFER_CELLS,
    count: int = ROUTES,
) -> list[Array]:
    """Distinct routes (each (m, 2) east-north metres, start to goal) through the grid:
    `count` by the penalty method and one charged for height."""
    grid = route_grid(problem, cells=cells, buffer_cells=buffer_cells)
    rows, cols = grid.blocked.shape
    start, goal = problem.encoding.start_m, problem.encoding.goal_m
    sj, si = grid.cell_of(start[:2])
    gj, gi = grid.cell_of(goal[:2])
    source, target = sj * cols + si, gj * cols + gi
    gx, gy = grid.centres()
    cx, cy = gx.ravel(), gy.ravel()
    # The cost of a route of length L at mean height h, cut into n + 1 equal legs, is
    # about w1 L^2 / (n + 1) + w2 (n + 1) h: near the straight distance L0, a metre flown
    # at height h costs in proportion to 1 + kappa h, kappa = w2 (n + 1)^2 / (2 w1 L0^2)
    # (map units), which is what the graph charges; one more route is charged ten times as
    # much, for the scenarios where the low way round is the better one.
    s = problem.scenario.scale
    w = problem.scenario.weights
    n = problem.scenario.planner.waypoints
    l0 = float(np.hypot(*(goal[:2] - start[:2]))) / s
    kappa = w.height * (n + 1) ** 2 / (2 * max(w.length, 1e-9) * l0**2)
    height = 1.0 + kappa * grid.need_m.ravel() / s
    weightings = [height] * count + [1.0 + 10.0 * (height - 1.0)]
    penalty = np.ones(rows * cols)
    edges = _edges(grid)
    routes: list[Array] = []
    seen: list[list[int]] = []
    for attempt, weight in enumerate(weightings):
        found = _shortest(edges, weight * (penalty if attempt < count else 1.0), source, target)
        if found is None:
            break
        if found not in seen:
            seen.append(found)
            pts = np.column_stack([cx[found], cy[found]])
            pts[0], pts[-1] = start[:2], goal[:2]
            routes.append(_pull_straight(grid, pts))
        on_route = np.ones(rows * cols, dtype=bool)
        on_route[found] = False
        near = distance_transform_edt(on_route.reshape(rows, cols)).ravel()
        penalty = np.where(near <= PENALTY_RADIUS_CELLS, penalty * PENALTY, penalty)
    return routes


# Finer grids the default planner also searches, (cells, buffer in cells, routes by the
# penalty method): at 90 cells a cell is about a hundredth of the box, and its buffer of
# 3/4 cell on each side closes gaps a turn radius wide that a path can fly through.
FINE_GRIDS = ((180, 0.25, 1),)


def route_set(problem: Problem) -> list[Array]:
    """The routes of the coarse grid and of each of FINE_GRIDS, one list."""
    routes = grid_routes(problem)
    for cells, buffer_cells, count in FINE_GRIDS:
        routes += grid_routes(problem, cells=cells, buffer_cells=buffer_cells, count=count)
    return routes


def resample(route: Array, n: int) -> Array:
    """n interior points equally spaced along a polyline (m, 2), ends excluded."""
    steps = np.hypot(*np.diff(route, axis=0).T)
    stations = np.concatenate([[0.0], np.cumsum(steps)])
    at = np.arange(1, n + 1) / (n + 1) * stations[-1]
    return np.column_stack(
        [np.interp(at, stations, route[:, 0]), np.interp(at, stations, route[:, 1])]
    )


def route_waypoints(problem: Problem, route: Array, n: int) -> Array:
    """A route as a waypoint path (n + 2, 3): equally spaced, at the altitudes of
    `lowest_profile` (or, should the solver fail, each waypoint as low as the terrain
    under its two legs allows, raised where the climb or dive limits need it)."""
    start, goal = problem.encoding.start_m, problem.encoding.goal_m
    xy = np.vstack([start[:2], resample(route, n), goal[:2]])
    z = lowest_profile(problem, xy)
    if z is None:
        z = _raised_profile(problem, xy)
    return np.column_stack([xy, z])


def lowest_profile(problem: Problem, xy: Array) -> Array | None:
    """The lowest altitudes (n + 2,) over the horizontal path `xy`, ends fixed, that keep
    every leg CLEARANCE_M above the planner's terrain (the padded raster, sampled at its
    own spacing) plus the minimum height, each leg within CLIMB_SHARE of the climb and
    dive limits (a fillet's arc climbs up to 2 tan(x/2) / x times as steeply as its legs,
    1.10 at a 60 degree turn) and under the ceiling: a linear programme, minimising the
    sum of the altitudes (the height term of the cost). Where no profile meets every
    limit, the one that breaks them least. None if the solver fails."""
    v = problem.scenario.vehicle
    start, goal = problem.encoding.start_m, problem.encoding.goal_m
    n = len(xy) - 2
    if n < 1:
        return None
    horiz = np.hypot(*np.diff(xy, axis=0).T)  # (n + 1,)
    up = CLIMB_SHARE * np.tan(np.radians(v.max_climb_deg))
    down = CLIMB_SHARE * np.tan(np.radians(v.max_dive_deg))
    # Rows of A z <= b over all n + 2 altitudes; the fixed ends go to the right-hand side.
    blocks: list[Array] = []
    rhs: list[Array] = []
    for k in range(n + 1):
        # Climb and dive: z_{k+1} - z_k <= up h_k, z_k - z_{k+1} <= down h_k.
        rows = np.zeros((2, n + 2))
        rows[0, k], rows[0, k + 1], rows[1, k], rows[1, k + 1] = -1.0, 1.0, 1.0, -1.0
        blocks.append(rows)
        rhs.append(np.array([up * horiz[k], down * horiz[k]]))
        if problem.terrain.flat:
            continue
        # Terrain along the leg: (1 - t) z_k + t z_{k+1} >= need(t).
        count = int(np.clip(horiz[k] / problem.terrain_spacing_m, 2, 200)) + 1
        t = np.linspace(0.0, 1.0, count)
        pts = xy[k] + t[:, None] * (xy[k + 1] - xy[k])
        need = problem.raster.interpolate(pts[:, 0], pts[:, 1]) + v.planned_agl_m + CLEARANCE_M
        rows = np.zeros((count, n + 2))
        rows[:, k], rows[:, k + 1] = -(1.0 - t), -t
        blocks.append(rows)
        rhs.append(-need)
    full = np.vstack(blocks)
    bounds = np.concatenate(rhs) - full[:, 0] * start[2] - full[:, -1] * goal[2]
    a = full[:, 1:-1]
    # Each limit may be broken, at SLACK_WEIGHT per metre, so the programme always has a
    # solution: the least violation first, then the lowest profile.
    m = len(a)
    floor = v.planned_agl_m if problem.terrain.flat else None
    result = linprog(
        np.concatenate([np.ones(n), np.full(m, SLACK_WEIGHT)]),
        A_ub=np.hstack([a, -np.eye(m)]),
        b_ub=bounds,
        bounds=[(floor, v.max_altitude_m)] * n + [(0.0, None)] * m,
        method="highs",
    )
    if result.status != 0:
        return None
    return np.concatenate([[start[2]], result.x[:n], [goal[2]]])


def _raised_profile(problem: Problem, xy: Array) -> Array:
    """Each waypoint as low as the terrain under its two legs allows, then raised where
    the climb or dive limits need it (the fallback of `lowest_profile`)."""
    v = problem.scenario.vehicle
    start, goal = problem.encoding.start_m, problem.encoding.goal_m
    n = len(xy) - 2
    need = np.full(n + 2, v.planned_agl_m)
    if not problem.terrain.flat:
        t = np.linspace(0.0, 1.0, 17)
        legs = xy[:-1, None, :] + t[None, :, None] * (xy[1:] - xy[:-1])[:, None, :]
        ground = problem.terrain(legs[..., 0], legs[..., 1]).max(axis=1)  # (n + 1,)
        need = np.maximum(np.concatenate([[ground[0]], ground]), np.concatenate([ground, [0]]))
        need = need + v.planned_agl_m + problem.raster.pad_m + 10.0
    z = need.copy()
    z[0], z[-1] = start[2], goal[2]
    z[1:-1] = np.maximum(z[1:-1], min(start[2], goal[2]))
    horiz = np.hypot(*np.diff(xy, axis=0).T)
    up, down = np.tan(np.radians(v.max_climb_deg)), np.tan(np.radians(v.max_dive_deg))
    for _ in range(2):
        for k in range(n, 0, -1):  # what must be climbed later raises the earlier points
            z[k] = max(z[k], z[k + 1] - up * horiz[k])
        for k in range(1, n + 1):  # a dive from a high point raises the later ones
            z[k] = max(z[k], z[k - 1] - down * horiz[k - 1])
    z[1:-1] = np.minimum(z[1:-1], v.max_altitude_m)
    return z

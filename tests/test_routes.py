"""The default planner's grid routes: blocked cells, distinct routes, the far-side approach."""

from __future__ import annotations

import numpy as np

from mission_planner.planning.cost import Problem
from mission_planner.planning.portfolio import seeded_problem
from mission_planner.planning.routes import (
    CLEARANCE_M,
    CLIMB_SHARE,
    grid_routes,
    lowest_profile,
    route_grid,
    route_set,
    route_waypoints,
)
from mission_planner.world.scenario_file import load_scenario

from helpers import MISSIONS


def problem_of(name: str) -> Problem:
    return Problem.from_scenario(load_scenario(MISSIONS / f"{name}.yaml"))


def test_threat_cells_are_blocked_with_their_margin() -> None:
    problem = problem_of("paper")
    grid = route_grid(problem)
    gx, gy = grid.centres()
    margin = problem.scenario.vehicle.threat_margin_m
    for (cx, cy), r in zip(problem.threat_centers_m, problem.threat_radii_m, strict=True):
        d = np.hypot(gx - cx, gy - cy)
        assert grid.blocked[d < r + margin].all()
    assert not grid.blocked[grid.cell_of(problem.encoding.start_m[:2])]


def test_routes_stay_out_of_threats_and_differ() -> None:
    problem = problem_of("dense")
    routes = grid_routes(problem)
    assert len(routes) >= 3
    n = problem.scenario.planner.waypoints
    paths = np.stack([route_waypoints(problem, r, n) for r in routes])
    assert paths.shape == (len(routes), n + 2, 3)
    # The shortest route is already feasible here; all are distinct.
    assert problem.evaluate_points(paths[:1]).feasible[0]
    assert len({tuple(np.round(p[1:-1, :2].ravel())) for p in paths}) == len(paths)


def test_the_ring_is_entered_from_its_far_side() -> None:
    problem = problem_of("ring")
    goal = problem.encoding.goal_m
    for route in grid_routes(problem):
        # Every route reaches the goal through the gap to its east.
        assert route[-2, 0] > goal[0]


def test_valley_ridges_above_the_ceiling_are_blocked() -> None:
    problem = problem_of("valley")
    grid = route_grid(problem)
    ceiling = problem.scenario.vehicle.max_altitude_m
    assert grid.blocked[grid.need_m > ceiling].all()
    seeded, seeds = seeded_problem(problem)
    assert seeds.shape == (len(route_set(problem)), seeded.dimension)
    assert np.all((seeds >= 0) & (seeds <= 1))


def test_the_valleys_shortest_route_is_feasible_at_its_lowest_profile() -> None:
    # Pulled straight over no higher ground than it cuts off, and at the altitudes of the
    # linear programme, the route along the valley floor is feasible as found (before,
    # it climbed the inside of the bend and broke the climb limit).
    problem = problem_of("valley")
    n = problem.scenario.planner.waypoints
    path = route_waypoints(problem, grid_routes(problem)[0], n)
    assert problem.evaluate_points(path[None]).feasible[0]


def test_the_lowest_profile_keeps_within_the_climb_limits_and_above_the_terrain() -> None:
    problem = problem_of("paper")
    v = problem.scenario.vehicle
    n = problem.scenario.planner.waypoints
    for route in grid_routes(problem):
        path = route_waypoints(problem, route, n)
        xy = path[:, :2]
        assert np.allclose(lowest_profile(problem, xy), path[:, 2])
        slope = np.diff(path[:, 2]) / np.hypot(*np.diff(xy, axis=0).T)
        assert np.all(slope <= CLIMB_SHARE * np.tan(np.radians(v.max_climb_deg)) + 1e-6)
        assert np.all(-slope <= CLIMB_SHARE * np.tan(np.radians(v.max_dive_deg)) + 1e-6)
        t = np.linspace(0.0, 1.0, 50)
        legs = path[:-1, None, :] + t[None, :, None] * np.diff(path, axis=0)[:, None, :]
        ground = problem.raster.interpolate(legs[..., 0], legs[..., 1])
        assert np.all(legs[..., 2] >= ground + v.min_agl_m + CLEARANCE_M - 1e-3)

"""The path stage's doors: smooth a planned path, plan its take-off and its ending, and
check it all, from a planner result or bare waypoints with their scenario (a plan.json read
back passes its own: `check(document.waypoints, document.scenario_spec)`; the path stage
sits beneath the mission stage that owns that document)."""

from __future__ import annotations

from types import EllipsisType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.path.climb import check_takeoff, plan_takeoff
from mission_planner.path.descent import check_descent, plan_descent
from mission_planner.path.ending import (
    Ending,
    check_ending,
    check_fence_failsafe,
    choose_ending,
)
from mission_planner.path.flyable import CheckReport, SmoothPath, check_path, check_smoothed
from mission_planner.path.flyable import smooth_path as _smooth_path
from mission_planner.path.takeoff import ClimbOut
from mission_planner.planning.planner import PlanResult
from mission_planner.world.scenario import Scenario


def _waypoints_and_scenario(
    plan: PlanResult | ArrayLike, scenario: Scenario | None
) -> tuple[NDArray[np.float64], Scenario]:
    if isinstance(plan, PlanResult):
        return plan.waypoints_enu_m, scenario or plan.scenario
    if scenario is None:
        raise TypeError("bare waypoints need their scenario")
    return np.asarray(plan, dtype=float), scenario


def smooth(plan: PlanResult | ArrayLike, scenario: Scenario | None = None) -> SmoothPath:
    """The path the aircraft flies: the waypoints' corners rounded at the turn radius.
    A leg with no horizontal extent raises ValueError (nothing to smooth)."""
    waypoints, scenario = _waypoints_and_scenario(plan, scenario)
    return _smooth_path(waypoints, scenario)


def takeoff(plan: PlanResult | ArrayLike, scenario: Scenario | None = None) -> ClimbOut | None:
    """The planned take-off: the runway heading (the scenario's, or chosen clear of the
    threats and the terrain) and the climb-out to the first waypoint, straight or in a
    spiral near home (`climb.plan_takeoff`); None without one."""
    waypoints, scenario = _waypoints_and_scenario(plan, scenario)
    return plan_takeoff(scenario, waypoints)


def ending(plan: PlanResult | ArrayLike, scenario: Scenario | None = None) -> Ending:
    """The ending the mission flies: the one asked for, or a loiter where an RTL's line
    home is not clear, and why."""
    waypoints, scenario = _waypoints_and_scenario(plan, scenario)
    return choose_ending(waypoints, scenario)


def check(
    plan: PlanResult | ArrayLike,
    scenario: Scenario | None = None,
    *,
    smoothed: SmoothPath | None = None,
    climb_out: ClimbOut | EllipsisType | None = ...,
) -> CheckReport:
    """Every check: the waypoints and segments against the vehicle's limits, the smoothed
    path's worst samples (smoothed here unless given), the take-off's climb-out (planned
    here unless given), the ending (the final loiter circle where it will be flown, the
    line home of an RTL, the land sequence), and the fence failsafe's line home (a note)."""
    waypoints, scenario = _waypoints_and_scenario(plan, scenario)
    path = smoothed if smoothed is not None else _smooth_path(waypoints, scenario)
    climb = plan_takeoff(scenario, waypoints) if climb_out is ... else climb_out
    descent = plan_descent(waypoints, scenario)
    return (
        check_path(waypoints, scenario)
        + check_smoothed(path, scenario)
        + check_takeoff(climb, scenario)
        + check_ending(waypoints, scenario, land_inbound=descent is None)
        + check_descent(descent, waypoints, scenario)
        + check_fence_failsafe(path.points_enu_m, scenario)
    )

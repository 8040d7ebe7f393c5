"""The path stage's two doors: smooth a planned path and check it, from a planner result,
a plan.json read back, or bare waypoints with their scenario."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.path.ending import check_ending
from mission_planner.path.flyable import CheckReport, SmoothPath, check_path, check_smoothed
from mission_planner.path.flyable import smooth_path as _smooth_path
from mission_planner.planning.planner import PlanResult
from mission_planner.planning.scenario import Scenario

if TYPE_CHECKING:
    from mission_planner.mission.plan_file import PlanDocument


def _waypoints_and_scenario(
    plan: PlanResult | PlanDocument | ArrayLike, scenario: Scenario | None
) -> tuple[NDArray[np.float64], Scenario]:
    from mission_planner.mission.plan_file import PlanDocument  # the later stage's type

    if isinstance(plan, PlanResult):
        return plan.waypoints_enu_m, scenario or plan.scenario
    if isinstance(plan, PlanDocument):
        return plan.waypoints, scenario or plan.scenario_spec
    if scenario is None:
        raise TypeError("bare waypoints need their scenario")
    return np.asarray(plan, dtype=float), scenario


def smooth(
    plan: PlanResult | PlanDocument | ArrayLike, scenario: Scenario | None = None
) -> SmoothPath:
    """The path the aircraft flies: the waypoints' corners rounded at the turn radius.
    A leg with no horizontal extent raises ValueError (nothing to smooth)."""
    waypoints, scenario = _waypoints_and_scenario(plan, scenario)
    return _smooth_path(waypoints, scenario)


def check(
    plan: PlanResult | PlanDocument | ArrayLike,
    scenario: Scenario | None = None,
    *,
    smoothed: SmoothPath | None = None,
) -> CheckReport:
    """Every check: the waypoints and segments against the vehicle's limits, the smoothed
    path's worst samples (smoothed here unless given), and the ending (the final loiter
    circle where it will be flown, or the line home of an RTL)."""
    waypoints, scenario = _waypoints_and_scenario(plan, scenario)
    path = smoothed if smoothed is not None else _smooth_path(waypoints, scenario)
    return (
        check_path(waypoints, scenario)
        + check_smoothed(path, scenario)
        + check_ending(waypoints, scenario)
    )

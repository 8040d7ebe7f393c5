"""Mission + Scenario -> fly -> score: the validation stage as one function."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flightsim.envelope import check_envelope
from flightsim.fly import FlightLog, fly
from flightsim.report import reference_path
from flightsim.route import route_from_mission
from flightsim.score import ValidationReport, score
from flightsim.settings import SimulationSpec
from mission_planner.mission.model import Mission
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.planning.scenario import Scenario


@dataclass(frozen=True, kw_only=True, eq=False)
class Validation:
    log: FlightLog
    report: ValidationReport
    reference_m: NDArray[np.float64]
    reference_source: str  # what the flown path was scored against, for people


def validate(
    mission: Mission,
    scenario: Scenario,
    spec: SimulationSpec,
    *,
    plan: PlanDocument | None = None,
) -> Validation:
    """Fly `mission` (the items as they will be uploaded) and score the flown trajectory
    against the plan's smoothed path (`plan.path_enu_m`), or, without one, against the
    mission's own waypoints smoothed to the turn radius."""
    route = route_from_mission(mission, scenario)
    heights = route.points_m[:, 2]
    check_envelope(scenario, spec.aircraft, (float(heights.min()), float(heights.max())))
    planned = plan.waypoints if plan is not None else route.points_m
    checked = plan.path if plan is not None else None
    if checked is not None:
        reference, source = checked, "plan.json path_enu_m"
    else:
        reference = reference_path(scenario, planned)
        source = "planned waypoints smoothed to R_min"
    log = fly(mission, scenario, spec)
    report = score(log, reference, scenario, planned_waypoints_m=planned)
    return Validation(log=log, report=report, reference_m=reference, reference_source=source)


def summary(v: Validation) -> str:
    log, report = v.log, v.report
    xte = report.cross_track
    crashed = f"CRASHED: {report.crash.describe()}; " if report.crash is not None else ""
    return crashed + (
        f"flew {log.sim_time_s:.0f} s ({log.realtime_factor:.0f}x real time); cross-track "
        f"mean {xte.mean:.1f} m, p95 {xte.p95:.1f} m, max {xte.max:.1f} m; altitude error "
        f"mean {report.altitude_error_mean_m:.1f} m; {report.waypoints_reached}/"
        f"{len(report.waypoints)} waypoints; min AGL {report.min_agl_m:.0f} m; "
        f"{report.seconds_inside_threats:.1f} s inside threats"
    )

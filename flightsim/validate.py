"""Mission + Scenario -> fly -> score: the validation stage as one function."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flightsim import runway
from flightsim.auto import flight_setup, fly_auto
from flightsim.fly import FlightLog, fly
from flightsim.report import reference_path
from flightsim.route import route_from_mission
from flightsim.score import Fence, ValidationReport, score
from flightsim.settings import SimulationSpec
from mission_planner.link.transfer import held_mission
from mission_planner.mission.model import Mission
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.world.scenario import Scenario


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
    refuse_crosswind: bool = True,
) -> Validation:
    """Fly `mission` (as its firmware will hold it once uploaded) and score the flown trajectory
    against the plan's smoothed path (`plan.path_enu_m`), or, without one, against the
    mission's own waypoints smoothed to the turn radius.

    By default the flight is ArduPlane's (`flightsim.auto`: from the runway when the
    mission takes off, on the plan's runway heading, to the end of its ending), on the
    airframe chosen for the vehicle; `simulation.guidance: fillet` flies the legs only,
    along the smoothed path, as the project's first flight model did.

    The items flown are the ones the firmware will hold (`held_mission`: 1e-7 degrees,
    ArduPilot's whole centimetres, the params it keeps), not the file's doubles: a flight's
    discrete moments turn a centimetre of waypoint into metres of track, and the vehicle
    flies what it stores.

    A take-off in a steady crosswind stronger than the airframe holds the runway in is
    refused (ScenarioError, `flightsim.runway`) unless `refuse_crosswind` is False (a
    Monte-Carlo flight flies its drawn wind, and fails if it leaves the runway)."""
    mission = held_mission(mission)
    setup = flight_setup(mission, scenario, spec, plan)
    if refuse_crosswind and setup.runway_heading_deg is not None and spec.guidance != "fillet":
        runway.refuse_crosswind(scenario, spec, setup.airframe, setup.runway_heading_deg)
    planned = plan.waypoints if plan is not None else route_from_mission(mission, scenario).points_m
    checked = plan.path if plan is not None else None
    if checked is not None:
        reference, source = checked, "plan.json path_enu_m"
    else:
        reference = reference_path(scenario, planned)
        source = "planned waypoints smoothed to R_min"
    climb_points = setup.climb_out_m
    if spec.guidance == "fillet":
        log = fly(mission, scenario, spec.model_copy(update={"aircraft": setup.airframe.model}))
    else:
        log = fly_auto(
            mission,
            scenario,
            spec,
            runway_heading_deg=setup.runway_heading_deg,
            course_error_deg=setup.course_error_deg,
            airframe=setup.airframe,
        )
    report = score(
        log,
        reference,
        scenario,
        planned_waypoints_m=planned,
        climb_out_m=climb_points if climb_points is not None and len(climb_points) >= 2 else None,
        fences=fences_m(mission, scenario),
    )
    return Validation(log=log, report=report, reference_m=reference, reference_source=source)


def fences_m(mission: Mission, scenario: Scenario) -> tuple[Fence, ...]:
    """The mission's fences in local metres: its polygons (exclusion and inclusion, the
    zones as exported) and its circles (the threats' exclusion circles, the zones')."""
    geo = scenario.frame.geo
    out = []
    for polygon in mission.fence_polygons:
        ring = geo.to_local([[lat, lon, 0.0] for lat, lon in polygon.vertices])
        vertices = np.asarray(ring, dtype=float).reshape(-1, 3)[:, :2]
        out.append(Fence(inclusion=polygon.inclusion, vertices_m=vertices))
    for circle in mission.fence_circles:
        x, y, _ = (float(c) for c in geo.to_local([circle.latitude_deg, circle.longitude_deg, 0.0]))
        out.append(Fence(inclusion=circle.inclusion, circle_m=(x, y, circle.radius_m)))
    return tuple(out)


def summary(v: Validation) -> str:
    log, report = v.log, v.report
    xte = report.cross_track
    crashed = f"CRASHED: {report.crash.describe()}; " if report.crash is not None else ""
    lines = [
        crashed
        + (
            f"flew {log.sim_time_s:.0f} s ({log.realtime_factor:.0f}x real time, {log.aircraft}, "
            f"{report.guidance}); legs cross-track mean {xte.mean:.1f} m, p95 {xte.p95:.1f} m, "
            f"max {xte.max:.1f} m; altitude error mean {report.altitude_error_mean_m:.1f} m; "
            f"{report.waypoints_reached}/{len(report.waypoints)} waypoints; min AGL "
            f"{report.min_agl_m:.0f} m; {report.seconds_inside_threats:.1f} s inside threats; "
            f"{report.seconds_inside_zones:.1f} s in no-fly zones (or out of inclusion zones); "
            f"{report.fence_breaches} fence breaches"
        )
    ]
    for zone in report.zone_exposure:
        lines.append(
            f"  zone {zone.label} ({zone.kind.replace('_', '-')}): {zone.seconds:.1f} s "
            f"{'outside' if zone.kind == 'inclusion' else 'inside'}, "
            f"{zone.max_penetration_m:.1f} m deep"
        )
    if report.takeoff_heading_deg is not None:
        lines.append(f"  took off on heading {report.takeoff_heading_deg:.0f} deg")
    landing = report.ending is not None and report.ending.kind == "land"
    for phase in report.phases:
        # Each figure with what it is measured against, and the limit it is held to.
        track = (
            f"XTE p95 {phase.cross_track.p95:.1f} / max {phase.cross_track.max:.1f} m from the "
            f"{phase.reference or 'reference'}"
            if phase.cross_track is not None
            else "XTE: no reference (flown direct to the next waypoint)"
        )
        held = phase.name != "takeoff" and not (landing and phase.name == "ending")
        agl = f"min AGL {phase.min_agl_m:.0f} m" + (
            f" (limit {report.required_min_agl_m:g})" if held else " (not held: from the ground)"
        )
        lines.append(
            f"  {phase.name:8s} {phase.start_s:6.0f}-{phase.end_s:4.0f} s  {track}; {agl}; "
            f"{phase.seconds_inside_threats:.1f} s in threats, "
            f"{phase.seconds_inside_zones:.1f} s in zones, {phase.fence_breaches} fence "
            "breaches (limit 0 each)"
        )
    ending = report.ending
    if ending is not None and ending.radius_flown_m is not None:
        checked = f"{ending.radius_checked_m:.0f}" if ending.radius_checked_m else "-"
        lines.append(
            f"  ending: {ending.kind}, radius flown {ending.radius_flown_m:.0f} m (checked "
            f"{checked} m), widest {ending.widest_m or 0:.0f} m from the centre"
        )
    return "\n".join(lines)

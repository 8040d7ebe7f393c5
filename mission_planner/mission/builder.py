"""Plan -> Mission: the MAVLink items an autopilot flies to follow a planned path.

Home, an optional NAV_TAKEOFF, DO_CHANGE_SPEED to the cruise speed, one NAV_WAYPOINT per
planned waypoint (start, interior waypoints, goal), then the scenario's end behaviour.
Each interior waypoint's acceptance radius is the fillet's tangent length R·tan(Δψ/2):
an ArduPlane-style autopilot then starts its turn where the smoothed path's arc starts.
PX4 ignores a fixed-wing waypoint's acceptance radius (it switches at its guidance's own
distance, about 100 m at 45 m/s), so a PX4 mission flies each fillet as waypoints on its
arc, no more than `PX4_ARC_STEP_DEG` of turn apart (`path.flyable.mission_waypoints_m`, which
the land ending's descent reads too: PX4 sinks in a loiter at the legs' FW_T_SINK_R_SP).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.atmosphere import eas_from_tas
from mission_planner.errors import MissionFileError, OutputError, ScenarioError
from mission_planner.fileio import file_set, json_text
from mission_planner.firmware import Firmware, FirmwareProfile, profile_of
from mission_planner.mission.formats import MissionFormat, format_mission, qgc_plan, wpl
from mission_planner.mission.model import (
    FenceCircle,
    FencePolygon,
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    home_item,
)
from mission_planner.mission.params import mission_params_text
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.path.climb import plan_takeoff
from mission_planner.path.descent import plan_descent
from mission_planner.path.ending import Ending, choose_ending, land_approach
from mission_planner.path.fillet import corners
from mission_planner.path.flyable import flies_arc_points, mission_waypoints_m
from mission_planner.path.takeoff import SpiralClimb, takeoff_height_m
from mission_planner.planning.planner import PlanResult
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import (
    AltitudeFrame,
    LandEnd,
    LoiterEnd,
    MissionSpec,
    RtlEnd,
    TakeoffSpec,
)
from mission_planner.world.terrain import Terrain

MAV_FRAME_OF: dict[str, MavFrame] = {
    "relative": MavFrame.GLOBAL_RELATIVE_ALT,
    "amsl": MavFrame.GLOBAL,
    "terrain": MavFrame.GLOBAL_TERRAIN_ALT,
}
# The acceptance radius leads the fillet by this much flight time: the roll into the turn
# and ArduPlane's L1 capture of the next leg (measured in the ArduPlane flight model on
# the paper plan: cross-track max 13.7 m with no lead, 9.4 m at 20 m, 6.0 m from 45 m on).
ROLL_IN_S = 1.0
SPEED_TYPE_AIRSPEED = 0.0
THROTTLE_NO_CHANGE = -1.0


def fillet_acceptance_radii_m(
    waypoints_enu_m: ArrayLike, turn_radius_m: float, *, firmware: Firmware, lead_m: float = 0.0
) -> list[float]:
    """Acceptance radius per waypoint: the fillet's tangent length at interior corners,
    R·tan(Δψ/2) (shrunk, as the smoothed path shrinks it, where a leg is too short for
    the fillets at both its ends), plus `lead_m`, in whole metres.

    The tangent length is where the fillet of `mission_planner.path.fillet` leaves the
    incoming leg. An autopilot that switches waypoints there still needs about a second to
    roll into the turn, and ArduPlane's L1 capture of the next leg then runs outside the
    fillet: `lead_m` (the builder's: a second of flight, `ROLL_IN_S`) switches that much
    earlier, no further than half the shorter leg at the corner, so the flown turn is
    centred on the fillet (docs/flightsim.md). Start and goal have no fillet: 0 leaves the
    autopilot's default. Interior radii are at least 1 m (0 would mean "default") and at
    most what the firmware stores (255 m for ArduPilot).
    """
    points = np.asarray(waypoints_enu_m, dtype=float)
    tangent = corners(points, turn_radius_m).tangent_m
    legs = np.hypot(*np.diff(points[:, :2], axis=0).T)
    largest = profile_of(firmware).max_acceptance_radius_m
    radii = [0.0] * len(tangent)
    for i in range(1, len(tangent) - 1):
        room = max(float(tangent[i]), 0.5 * float(min(legs[i - 1], legs[i])))
        radius = max(1.0, round(min(float(tangent[i]) + lead_m, room)))
        radii[i] = float(min(radius, largest))
    return radii


class _Altitudes:
    """AMSL altitude at a local point -> the number the chosen MAV_FRAME expects."""

    def __init__(self, scenario: Scenario, frame: AltitudeFrame):
        self.frame = frame
        self.home_m = scenario.frame.home.altitude_m
        self.terrain = Terrain.of(scenario)
        if frame == "terrain" and self.terrain.dem is None:
            # ArduPilot flies terrain altitudes above its own SRTM database: heights
            # above a synthetic terrain would be off by the difference between the two.
            raise ScenarioError(
                "the terrain altitude frame needs a DEM (terrain.dem): the autopilot flies "
                "terrain heights above its own SRTM terrain database, and this scenario's "
                "terrain is synthetic, so the heights would be off by the difference; use "
                "relative or amsl",
                path=scenario.source or "<scenario>",
                field="mission.altitude_frame",
            )

    def __call__(self, x_m: float, y_m: float, z_amsl_m: float) -> float:
        if self.frame == "relative":
            return z_amsl_m - self.home_m
        if self.frame == "amsl":
            return z_amsl_m
        return z_amsl_m - float(self.terrain(x_m, y_m))


Fields = dict[str, Any]  # a MissionItem's fields but seq and current


def build_mission_from(
    scenario: Scenario,
    waypoints_enu_m: ArrayLike,
    *,
    frame: AltitudeFrame | None = None,
    firmware: Firmware | str | None = None,
    fence: bool | None = None,
    turn_radius_min_m: float | None = None,
    takeoff_end_m: Sequence[float] | None = None,
    spiral: SpiralClimb | None = None,
) -> Mission:
    """The mission for a path given as waypoints [x, y, z_amsl] m, start through goal.

    `frame`, `firmware` and `fence` default to the scenario's `mission:` section.
    `takeoff_end_m` is where the planned climb-out reaches the take-off altitude (plan.json's
    `takeoff.takeoff_end_m`) and `spiral` its climb in a loiter near home (plan.json's
    `takeoff.spiral`); default: the take-off `climb.plan_takeoff` plans for the path.
    A spiral is flown as NAV_TAKEOFF to its entry height, then NAV_LOITER_TO_ALT round
    its centre up to the first waypoint's altitude, left on the tangent towards it.
    """
    spec = scenario.mission
    frame = frame or spec.altitude_frame
    if frame not in MAV_FRAME_OF:
        raise MissionFileError(
            f"unknown altitude frame {frame!r}: expected relative, amsl or terrain"
        )
    profile = profile_of(Firmware(firmware) if firmware is not None else spec.firmware)
    points = _waypoints(waypoints_enu_m)
    radius_m = turn_radius_min_m or scenario.vehicle.turn_radius_min_m
    geo = scenario.frame.geo
    home = HomePosition(
        latitude_deg=geo.latitude_deg, longitude_deg=geo.longitude_deg, altitude_m=geo.altitude_m
    )
    altitude = _Altitudes(scenario, frame)
    mav_frame = MAV_FRAME_OF[frame]

    def at(x: float, y: float, z: float) -> dict[str, float]:
        lat, lon, _ = geo.to_geodetic([x, y, z])
        return {"latitude_deg": lat, "longitude_deg": lon, "altitude_m": altitude(x, y, z)}

    body: list[Fields] = []
    if spec.takeoff.enabled:
        if takeoff_end_m is None:
            climb_out = plan_takeoff(scenario, points)
            assert climb_out is not None  # the take-off is enabled
            takeoff_end_m, spiral = climb_out.takeoff_end_m, climb_out.spiral
        x, y, z = _takeoff_point(scenario, points, profile, takeoff_end_m)
        if spiral is not None:
            z = spiral.entry_altitude_m - scenario.frame.home.altitude_m + geo.altitude_m
        command = {"frame": mav_frame, "command": MavCmd.NAV_TAKEOFF}
        body.append({**command, "param1": spec.takeoff.pitch_deg, **at(x, y, z)})
    body.append(_speed_item(scenario, points))
    if spec.takeoff.enabled and spiral is not None:
        body.append(_loiter_to_alt_item(spiral, profile, mav_frame, at))
    # The ending the checks passed (mission_planner.path.ending): the loiter placed clear
    # of the threats and the ground; an RTL only where the line home is clear.
    ending = choose_ending(points, scenario, turn_radius_m=radius_m)
    for (x, y, z), accept in zip(*_flown(scenario, points, radius_m, profile, ending), strict=True):
        # param2 the acceptance radius; param3 0 = fly through, no pass-by
        body.append({"frame": mav_frame, "command": MavCmd.NAV_WAYPOINT, "param2": accept,
                     **at(x, y, z)})  # fmt: skip
    body.extend(_end_items(scenario, spec, points, ending, mav_frame, at, profile))

    items = [home_item(home)] if profile.home_at_0 else []
    for fields in body:
        items.append(MissionItem(seq=len(items), current=not items, **fields))
    with_fence = spec.fence if fence is None else fence
    circles, polygons = _fences(scenario, points) if with_fence else ((), ())
    return Mission(
        items=tuple(items),
        planned_home=home,
        firmware=profile.firmware,
        fence_circles=circles,
        fence_polygons=polygons,
    )


def _waypoints(waypoints_enu_m: ArrayLike) -> NDArray[np.float64]:
    points = np.asarray(waypoints_enu_m, dtype=float)
    if (
        points.ndim != 2
        or points.shape[1] != 3
        or len(points) < 2
        or not np.all(np.isfinite(points))
    ):
        raise MissionFileError("waypoints must be at least two finite [x, y, z] points")
    return points


def _loiter_to_alt_item(
    spiral: SpiralClimb, profile: FirmwareProfile, mav_frame: MavFrame, at: Any
) -> Fields:
    """NAV_LOITER_TO_ALT round the spiral's centre up to its altitude: param1 1 (heading
    required: PX4 then leaves only on the course to the next waypoint; ArduPlane always
    does), param2 the radius (negative: anticlockwise), param4 1 (xtrack: the next leg
    starts at the exit, not at the centre)."""
    signed = spiral.radius_m if spiral.clockwise else -spiral.radius_m
    x, y = spiral.center_m
    return {
        "frame": mav_frame,
        "command": MavCmd.NAV_LOITER_TO_ALT,
        "param1": 1.0 if profile.loiter_exit_from_tangent else 0.0,
        "param2": signed,
        "param4": 1.0,
        **at(x, y, spiral.altitude_m),
    }


def _takeoff_point(
    scenario: Scenario,
    points: NDArray[np.float64],
    profile: FirmwareProfile,
    takeoff_end_m: Sequence[float],
) -> tuple[float, float, float]:
    """Where the NAV_TAKEOFF item stands (local x, y and AMSL z).

    ArduPlane's NAV_TAKEOFF holds the heading the aircraft had when it started rolling:
    the runway's (plan.json's takeoff.heading_deg), which the operator lines up on; it
    reads only the item's altitude, so the item stands over home. PX4 climbs along the
    line towards the item's position unless the item is exactly on the launch point: over
    home, the rounding of positions picks the line (PX4 SITL flew the paper climb on
    172 deg, not the runway's 245). So there the item stands where the planned climb
    reaches the take-off altitude."""
    z = scenario.frame.geo.altitude_m + takeoff_height_m(scenario, points)
    if not profile.takeoff_toward_item:
        return 0.0, 0.0, z
    return float(takeoff_end_m[0]), float(takeoff_end_m[1]), z


def _speed_item(scenario: Scenario, points: NDArray[np.float64]) -> Fields:
    # The autopilot holds equivalent airspeed; the plan's speed is a true one, so it is
    # sent as the EAS that means it at the mission's mean altitude (ISA).
    eas = eas_from_tas(scenario.vehicle.cruise_speed_m_s, float(points[:, 2].mean()))
    return {
        "frame": MavFrame.MISSION,
        "command": MavCmd.DO_CHANGE_SPEED,
        "param1": SPEED_TYPE_AIRSPEED,
        "param2": round(eas, 2),
        "param3": THROTTLE_NO_CHANGE,
    }


def _flown(
    scenario: Scenario,
    points: NDArray[np.float64],
    radius_m: float,
    profile: FirmwareProfile,
    ending: Ending,
) -> tuple[NDArray[np.float64], list[float]]:
    """The waypoints the mission flies and their acceptance radii."""
    spec = scenario.mission
    if flies_arc_points(scenario, profile):
        # param2 0: its default, which is all a fixed-wing PX4 reads of it.
        flown = mission_waypoints_m(scenario, points, radius_m, profile)
        return flown, [0.0] * len(flown)
    if spec.acceptance_radius_m is not None:
        return points, [spec.acceptance_radius_m] * len(points)
    radii = fillet_acceptance_radii_m(
        points,
        radius_m,
        firmware=profile.firmware,
        lead_m=ROLL_IN_S * scenario.vehicle.cruise_speed_m_s,
    )
    if ending.circle is not None and ending.circle.moved:
        # The goal lies on the loiter circle: fly to it (its finish line) before turning
        # onto the circle, not from the default turn distance before it.
        radii[-1] = 1.0
    return points, radii


def _fences(
    scenario: Scenario, points: NDArray[np.float64]
) -> tuple[tuple[FenceCircle, ...], tuple[FencePolygon, ...]]:
    """The threats and the zones as geofences."""
    threats = tuple(_fence(scenario, index) for index in range(len(scenario.threats)))
    zone_circles, polygons = zone_fences(scenario, points)
    return threats + zone_circles, polygons


def zone_fences(
    scenario: Scenario, points: NDArray[np.float64]
) -> tuple[tuple[FenceCircle, ...], tuple[FencePolygon, ...]]:
    """The zones as geofences: no-fly zones excluded, inclusion zones included (threat
    zones are a cost the path may pay, never a fence). A fence has no altitude band, so a
    no-fly zone with a floor or ceiling is fenced only where the path passes clear of it
    horizontally; one it flies over or under is left to the plan (docs/geography.md)."""
    from mission_planner.world.zones import scenario_zones, segment_clearance_m

    circles: list[FenceCircle] = []
    polygons: list[FencePolygon] = []
    for zone in scenario_zones(scenario):
        spec = zone.spec
        if spec.kind == "threat":
            continue
        banded = spec.floor_m is not None or spec.ceiling_m is not None
        crossed = float(segment_clearance_m(zone, points[:-1], points[1:]).min()) <= 0
        if spec.kind == "no_fly" and banded and crossed:
            continue
        inclusion = spec.kind == "inclusion"
        if spec.circle is not None:
            c = spec.circle
            circles.append(
                FenceCircle(
                    latitude_deg=c.latitude_deg,
                    longitude_deg=c.longitude_deg,
                    radius_m=c.radius_m,
                    inclusion=inclusion,
                )
            )
        elif spec.polygon is not None:
            polygons.append(FencePolygon(vertices=spec.polygon, inclusion=inclusion))
    return tuple(circles), tuple(polygons)


def _fence(scenario: Scenario, index: int) -> FenceCircle:
    # The fence is the threat circle itself: the clearance margin is the planner's
    # buffer inside which the aircraft may still stray in wind, not a no-fly zone.
    threat = scenario.threats[index]
    s = scenario.scale
    lat, lon, _ = scenario.frame.geo.to_geodetic([threat.center[0] * s, threat.center[1] * s, 0.0])
    return FenceCircle(latitude_deg=lat, longitude_deg=lon, radius_m=threat.radius * s)


def _end_items(
    scenario: Scenario,
    spec: MissionSpec,
    points: NDArray[np.float64],
    ending: Ending,
    mav_frame: MavFrame,
    at: Any,
    profile: FirmwareProfile,
) -> list[dict[str, Any]]:
    end = spec.end
    gz = points[-1, 2]
    if ending.circle is not None:
        circle = ending.circle
        loiter = end if isinstance(end, LoiterEnd) else LoiterEnd()
        cx, cy = circle.center_m
        signed = circle.radius_m if loiter.clockwise else -circle.radius_m
        if loiter.turns is None:
            return [
                {
                    "frame": mav_frame,
                    "command": MavCmd.NAV_LOITER_UNLIM,
                    "param3": signed,
                    **at(cx, cy, gz),
                }
            ]
        return [
            {
                "frame": mav_frame,
                "command": MavCmd.NAV_LOITER_TURNS,
                "param1": loiter.turns,
                "param3": signed,
                **at(cx, cy, gz),
            }
        ]
    if isinstance(end, RtlEnd):
        return [{"frame": MavFrame.MISSION, "command": MavCmd.NAV_RETURN_TO_LAUNCH}]
    landing = land_approach(points, scenario)
    glide_deg = landing.glide_deg
    if glide_deg > scenario.vehicle.max_dive_deg:
        raise ScenarioError(
            f"the approach descends at {glide_deg:.1f} deg, steeper than vehicle.max_dive_deg "
            f"({scenario.vehicle.max_dive_deg:g} deg): lower it or lengthen approach_distance_m",
            path=scenario.source or "<scenario>",
            field="mission.end.approach_altitude_m",
        )
    home_z = scenario.frame.home.altitude_m
    approach = at(*landing.approach_m)
    # Where the straight descent to the approach will not do, a descent in a loiter near
    # it (mission_planner.path.descent), after DO_LAND_START so an RTL landing flies it too.
    descent = plan_descent(points, scenario)
    spiral = [] if descent is None else [_loiter_to_alt_item(descent, profile, mav_frame, at)]
    return [
        {"frame": mav_frame, "command": MavCmd.DO_LAND_START, **approach},
        *spiral,
        {"frame": mav_frame, "command": MavCmd.NAV_WAYPOINT, **approach},
        {"frame": mav_frame, "command": MavCmd.NAV_LAND, **at(0.0, 0.0, home_z)},
    ]


def build_mission(
    plan: PlanResult | PlanDocument,
    *,
    frame: AltitudeFrame | None = None,
    firmware: Firmware | str | None = None,
    fence: bool | None = None,
) -> Mission:
    """The mission for a plan: a planner result in this process, or a plan.json read back.

    `frame`, `firmware` and `fence` default to the scenario's `mission:` section.
    """
    takeoff_end: Sequence[float] | None = None
    spiral: SpiralClimb | None = None
    if isinstance(plan, PlanResult):
        scenario, points, turn = plan.scenario, plan.waypoints_enu_m, None
    elif isinstance(plan, PlanDocument):
        scenario, points, turn = plan.scenario_spec, plan.waypoints, plan.turn_radius_min_m
        takeoff_end = plan.takeoff.takeoff_end_m if plan.takeoff is not None else None
        if plan.takeoff is not None and plan.takeoff.spiral is not None:
            spiral = plan.takeoff.spiral.spiral()
    else:
        raise TypeError(f"expected a PlanResult or a PlanDocument, got {type(plan).__name__}")
    return build_mission_from(
        scenario,
        points,
        frame=frame,
        firmware=firmware,
        fence=fence,
        turn_radius_min_m=turn,
        takeoff_end_m=takeoff_end,
        spiral=spiral,
    )


# What `plan` writes into its --out, plan.json last: a reader that sees it sees the rest.
MISSION_FILES = ("mission.plan", "mission.waypoints", "mission.param")
PLAN_FILES = (*MISSION_FILES, "plan.json")


def write_plan_outputs(
    plan: PlanDocument, out_dir: str | os.PathLike[str], *, field: str | None = None
) -> list[Path]:
    """Write DIR/plan.json, and DIR/mission.plan, DIR/mission.waypoints (with the
    scenario's mission settings) and DIR/mission.param (the vehicle parameters the mission
    relies on) when the plan is flyable; the paths written.

    The files are written as a set (fileio.file_set): every one of them checked first (a
    regular file or a new name), each written to a hidden temporary name, then renamed
    into place with plan.json last, so a refusal, a failure (a full disk) or a kill before
    that leaves the previous set whole. A mission file is what gets uploaded: none for a
    plan that is not flyable, and none left from an earlier run beside a plan.json that no
    longer matches. `field`: the option that named DIR, for the messages.
    """
    names = PLAN_FILES if plan.flyable else ("plan.json",)
    stale = () if plan.flyable else MISSION_FILES
    written: list[Path] = []
    with file_set(out_dir, names, remove=stale, field=field) as files:
        if plan.flyable:
            mission = build_mission(plan)
            written.append(files.stage("mission.plan", qgc_plan.format_plan(mission)))
            written.append(files.stage("mission.waypoints", wpl.format_waypoints(mission)))
            text = mission_params_text(mission, plan.scenario_spec)
            written.append(files.stage("mission.param", text))
        plan_json = files.stage("plan.json", json_text(plan.to_json()))
    return [plan_json, *written]


def mission_file_names(
    path: str | os.PathLike[str], *, field: str | None = None
) -> tuple[Path, Path]:
    """A mission file and its parameter file beside it (the suffix .param), as `export`
    writes them; refused when the two would be one file (a mission file named .param)."""
    mission_path = Path(path)
    params_path = mission_path.with_suffix(".param")
    if params_path.name == mission_path.name:
        raise OutputError(
            "the mission file would be its own .param file: name it .plan or .waypoints",
            path=str(mission_path),
            field=field,
        )
    return mission_path, params_path


def write_mission_files(
    mission: Mission,
    scenario: Scenario,
    path: str | os.PathLike[str],
    *,
    format: MissionFormat,
    field: str | None = None,
) -> tuple[Path, Path]:
    """FILE (the mission in `format`) and FILE with the suffix .param (the parameters it
    relies on), written as one set: both new, or both as they were."""
    mission_path, params_path = mission_file_names(path, field=field)
    names = (mission_path.name, params_path.name)
    with file_set(mission_path.parent, names, field=field) as files:
        files.stage(mission_path.name, format_mission(mission, format))
        files.stage(params_path.name, mission_params_text(mission, scenario))
    return mission_path, params_path


__all__: Sequence[str] = (
    "LandEnd",
    "LoiterEnd",
    "MissionSpec",
    "RtlEnd",
    "TakeoffSpec",
    "build_mission",
    "build_mission_from",
    "fillet_acceptance_radii_m",
    "mission_file_names",
    "write_mission_files",
    "write_plan_outputs",
)

"""Where the mission ends: the final loiter circle, placed clear of the threats and the
terrain at the radius the vehicle flies, and the line home of an RTL. Used by the checks
and by the mission builder, so the circle that was checked is the one exported."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.path.fillet import as_polyline
from mission_planner.path.flyable import (
    CheckEntry,
    CheckReport,
    entry,
    terrain_sample_spacing_m,
    threats_m,
)
from mission_planner.path.geometry import point_segment_distance
from mission_planner.planning.scenario import Scenario
from mission_planner.planning.sections import LOITER_RADIUS_FACTOR, LoiterEnd
from mission_planner.planning.terrain import Terrain

FloatArray = NDArray[np.float64]
PLACEMENT_DIRECTIONS = 36  # candidate centres every 10 degrees around the goal


@dataclass(frozen=True, kw_only=True)
class Circle:
    """A loiter circle (metres east and north of home; altitude AMSL) and how clear it is."""

    center_m: tuple[float, float]
    radius_m: float
    altitude_m: float
    threat_clearance_m: tuple[float, ...]  # edge to edge, per threat (negative: overlap)
    agl_min_m: float  # the altitude above the highest ground under the circle
    moved: bool  # the centre was moved off the goal to clear a threat or the terrain


def loiter_radius_m(scenario: Scenario, turn_radius_m: float | None = None) -> float:
    """The final loiter's radius as exported, in whole metres (the mission's radius_m, else
    1.2 R_min). The vehicle flies it exactly once its loiter bank limit is set (mission.param's
    NAVL1_LIM_BANK); at ArduPlane's default it would scale it by (TAS/EAS)^2."""
    end = scenario.mission.end
    radius = turn_radius_m or scenario.vehicle.turn_radius_min_m
    chosen = end.radius_m if isinstance(end, LoiterEnd) else None
    return float(round(chosen or LOITER_RADIUS_FACTOR * radius))


def circle_at(
    center_m: tuple[float, float],
    radius_m: float,
    altitude_m: float,
    scenario: Scenario,
    terrain: Terrain | None = None,
) -> Circle:
    """The circle with its clearances from every threat and from the ground (`terrain`:
    the scenario's, when the caller already built it)."""
    centers, radii = threats_m(scenario)
    cx, cy = center_m
    clearance = np.hypot(centers[:, 0] - cx, centers[:, 1] - cy) - radius_m - radii
    terrain = terrain or Terrain.of(scenario)
    step = terrain_sample_spacing_m(terrain)
    count = max(36, math.ceil(2 * math.pi * radius_m / step))
    angle = np.linspace(0.0, 2 * math.pi, count, endpoint=False)
    ground = terrain(cx + radius_m * np.cos(angle), cy + radius_m * np.sin(angle))
    return Circle(
        center_m=(float(cx), float(cy)),
        radius_m=radius_m,
        altitude_m=altitude_m,
        threat_clearance_m=tuple(float(c) for c in clearance),
        agl_min_m=altitude_m - float(np.max(ground)),
        moved=False,
    )


def _slack(circle: Circle, scenario: Scenario) -> float:
    """How far the circle is inside its limits (negative: by how much it breaks one)."""
    v = scenario.vehicle
    threat = min((c - v.threat_margin_m for c in circle.threat_clearance_m), default=math.inf)
    return min(threat, circle.agl_min_m - v.min_agl_m)


def place_loiter(
    waypoints_enu_m: ArrayLike, scenario: Scenario, *, turn_radius_m: float | None = None
) -> Circle:
    """The final loiter: around the goal when that circle is clear of every threat (by the
    margin) and of the terrain (by the minimum height); else around the centre, one radius
    from the goal (so the goal lies on the circle and the aircraft enters it there), that
    clears them best. If none clears them, the best is returned and the check says so."""
    p = as_polyline(waypoints_enu_m)
    gx, gy, gz = (float(v) for v in p[-1])
    radius = loiter_radius_m(scenario, turn_radius_m)
    terrain = Terrain.of(scenario)
    at_goal = circle_at((gx, gy), radius, gz, scenario, terrain)
    if _slack(at_goal, scenario) >= 0:
        return at_goal
    best = at_goal
    for k in range(PLACEMENT_DIRECTIONS):
        angle = 2 * math.pi * k / PLACEMENT_DIRECTIONS
        center = (gx + radius * math.cos(angle), gy + radius * math.sin(angle))
        candidate = circle_at(center, radius, gz, scenario, terrain)
        if _slack(candidate, scenario) > _slack(best, scenario):
            best = candidate
    if best is at_goal:
        return at_goal
    return Circle(**{**best.__dict__, "moved": True})


@dataclass(frozen=True, kw_only=True)
class LineHome:
    """An RTL: straight from the goal to home at the RTL altitude mission.param asks for."""

    start_m: tuple[float, float]
    altitude_m: float
    threat_clearance_m: tuple[float, ...]  # least distance from the line to each threat's edge
    agl_min_m: float


def line_home(waypoints_enu_m: ArrayLike, scenario: Scenario) -> LineHome:
    """The RTL as ArduPlane flies it: a straight line from where it is (the goal) to home,
    at RTL_ALTITUDE above home, which mission.param sets to the highest waypoint's height."""
    p = as_polyline(waypoints_enu_m)
    home_z = scenario.frame.home.altitude_m
    altitude = home_z + math.ceil(float(np.max(p[:, 2])) - home_z)
    gx, gy = float(p[-1, 0]), float(p[-1, 1])
    centers, radii = threats_m(scenario)
    distance, _ = point_segment_distance(centers, np.array([gx, gy]), np.array([0.0, 0.0]))
    terrain = Terrain.of(scenario)
    count = max(2, math.ceil(math.hypot(gx, gy) / terrain_sample_spacing_m(terrain)) + 1)
    t = np.linspace(0.0, 1.0, count)
    ground = terrain(gx * (1 - t), gy * (1 - t))
    return LineHome(
        start_m=(gx, gy),
        altitude_m=float(altitude),
        threat_clearance_m=tuple(float(d - r) for d, r in zip(distance, radii, strict=True)),
        agl_min_m=float(altitude - np.max(ground)),
    )


def check_ending(waypoints_enu_m: ArrayLike, scenario: Scenario) -> CheckReport:
    """The ending as the vehicle flies it after the goal, against the path's limits: the
    final loiter circle (where `place_loiter` puts it) or the RTL's line home, each threat
    by the margin and the ground by the minimum height. A land ending is not checked here
    (its approach is the builder's)."""
    goal = len(as_polyline(waypoints_enu_m)) - 1
    v = scenario.vehicle
    behaviour = scenario.mission.end.behaviour
    entries: list[CheckEntry] = []
    if behaviour == "loiter":
        circle = place_loiter(waypoints_enu_m, scenario)
        for j, clearance in enumerate(circle.threat_clearance_m):
            entries.append(
                entry("ending", goal, "loiter_threat_clearance", clearance, v.threat_margin_m, j)
            )
        entries.append(entry("ending", goal, "loiter_agl_min", circle.agl_min_m, v.min_agl_m))
    elif behaviour == "rtl":
        home = line_home(waypoints_enu_m, scenario)
        for j, clearance in enumerate(home.threat_clearance_m):
            entries.append(
                entry("ending", goal, "rtl_threat_clearance", clearance, v.threat_margin_m, j)
            )
        entries.append(entry("ending", goal, "rtl_agl_min", home.agl_min_m, v.min_agl_m))
    return CheckReport(entries=tuple(entries))

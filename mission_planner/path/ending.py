"""Where the mission ends: the final loiter circle, placed clear of the threats and the
terrain at the radius the vehicle flies; the line home of an RTL, flown only where it is
clear (else the loiter); the land sequence; and what the fence failsafe would fly. Used by
the checks and by the mission builder, so the ending that was checked is the one exported."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.path.fillet import as_polyline
from mission_planner.path.flyable import (
    CheckEntry,
    CheckReport,
    Severity,
    entry,
    terrain_sample_spacing_m,
    threats_m,
)
from mission_planner.path.geometry import point_segment_distance
from mission_planner.planning.scenario import Scenario
from mission_planner.planning.sections import LOITER_RADIUS_FACTOR, LandEnd, LoiterEnd, MissionSpec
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
    """The final loiter through the goal (its centre one radius from it, so the aircraft
    enters it there), clear of every threat (by the margin) and of the terrain (by the
    minimum height): of the clear ones, the nearest to tangent to the final leg on the
    side the loiter turns to; else around the goal if that is clear; else the one that
    clears them best, and the check says so."""
    p = as_polyline(waypoints_enu_m)
    gx, gy, gz = (float(v) for v in p[-1])
    radius = loiter_radius_m(scenario, turn_radius_m)
    terrain = Terrain.of(scenario)
    # The circle the final leg runs into tangentially at the goal, on the side the loiter
    # turns to, lets the aircraft roll straight onto it; the further a centre is round
    # from there, the harder the entry (centred on the goal, ArduPlane reaches it near the
    # centre and spirals out past the radius: 495 m from the centre of a 429 m circle on
    # the paper plan, measured in flightsim). So: the clear centre nearest that one.
    end = scenario.mission.end
    clockwise = end.clockwise if isinstance(end, LoiterEnd) else True
    dx, dy = gx - float(p[-2, 0]), gy - float(p[-2, 1])
    heading = math.atan2(dy, dx) if math.hypot(dx, dy) > 0 else 0.0
    ideal = heading - math.pi / 2 if clockwise else heading + math.pi / 2
    candidates: list[tuple[float, Circle]] = []
    for k in range(PLACEMENT_DIRECTIONS):
        angle = ideal + 2 * math.pi * k / PLACEMENT_DIRECTIONS
        centre = (gx + radius * math.cos(angle), gy + radius * math.sin(angle))
        off = abs((2 * math.pi * k / PLACEMENT_DIRECTIONS + math.pi) % (2 * math.pi) - math.pi)
        candidates.append((off, circle_at(centre, radius, gz, scenario, terrain)))
    clear = [(off, c) for off, c in candidates if _slack(c, scenario) >= 0]
    if clear:
        best = min(clear, key=lambda pair: pair[0])[1]
        return Circle(**{**best.__dict__, "moved": True})
    at_goal = circle_at((gx, gy), radius, gz, scenario, terrain)
    if _slack(at_goal, scenario) >= 0:
        return at_goal
    best = max((c for _, c in candidates), key=lambda c: _slack(c, scenario))
    if _slack(best, scenario) <= _slack(at_goal, scenario):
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


EndBehaviour = Literal["loiter", "rtl", "land"]


@dataclass(frozen=True, kw_only=True)
class Ending:
    """The ending the mission flies: the one asked for, or the safe one instead and why."""

    requested: EndBehaviour
    chosen: EndBehaviour
    reason: str
    circle: Circle | None = None  # the final loiter (chosen "loiter")
    home: LineHome | None = None  # the RTL's line home (requested "rtl")

    def describe(self) -> str:
        if self.chosen == self.requested:
            return f"end: {self.chosen} ({self.reason})"
        return f"end: {self.chosen} instead of the {self.requested} asked for: {self.reason}"


def _listed(numbers: list[int]) -> str:
    words = [str(k) for k in numbers]
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def choose_ending(
    waypoints_enu_m: ArrayLike, scenario: Scenario, *, turn_radius_m: float | None = None
) -> Ending:
    """The ending as planned: a loiter where `place_loiter` puts it; an RTL when its
    straight line home at the RTL altitude clears every threat (by the margin) and the
    terrain (by the minimum height), else a loiter at the goal instead (the default loiter,
    placed the same way), with the reason; a land ending as asked (`check_ending` checks
    its approach)."""
    v = scenario.vehicle
    behaviour = scenario.mission.end.behaviour
    if behaviour == "land":
        return Ending(requested="land", chosen="land", reason="as the scenario asks")
    if behaviour == "loiter":
        circle = place_loiter(waypoints_enu_m, scenario, turn_radius_m=turn_radius_m)
        where = (
            "moved one radius off the goal to clear the threats and the terrain"
            if circle.moved
            else "around the goal"
        )
        return Ending(
            requested="loiter", chosen="loiter", reason=f"{circle.radius_m:.0f} m, {where}",
            circle=circle,
        )  # fmt: skip
    home = line_home(waypoints_enu_m, scenario)
    crossed = [k for k, c in enumerate(home.threat_clearance_m) if c < 0]
    near = [k for k, c in enumerate(home.threat_clearance_m) if 0 <= c < v.threat_margin_m]
    low = home.agl_min_m < v.min_agl_m
    if not crossed and not near and not low:
        return Ending(
            requested="rtl",
            chosen="rtl",
            reason="the straight line home clears every threat and the terrain",
            home=home,
        )
    height = home.altitude_m - scenario.frame.home.altitude_m
    why = []
    if crossed:
        why.append(f"crosses threat{'s' if len(crossed) > 1 else ''} {_listed(crossed)}")
    if near:
        why.append(f"passes within the margin of threat{'s' if len(near) > 1 else ''} "
                   f"{_listed(near)}")  # fmt: skip
    if low:
        why.append(f"comes within {home.agl_min_m:.0f} m of the ground")
    circle = place_loiter(
        waypoints_enu_m, scenario.model_copy(update={"mission": _as_loiter(scenario)}),
        turn_radius_m=turn_radius_m,
    )  # fmt: skip
    return Ending(
        requested="rtl",
        chosen="loiter",
        reason=f"the straight line home at {height:.0f} m above home {' and '.join(why)}; "
        f"loitering at the goal instead ({circle.radius_m:.0f} m"
        + (", moved one radius off it to clear the threats)" if circle.moved else ")"),
        circle=circle,
        home=home,
    )


def _as_loiter(scenario: Scenario) -> MissionSpec:
    return scenario.mission.model_copy(update={"end": LoiterEnd()})


@dataclass(frozen=True, kw_only=True)
class Landing:
    """A land ending as flown: the goal, the approach waypoint, touchdown at home."""

    approach_m: tuple[float, float, float]  # x, y, altitude AMSL
    glide_deg: float  # the final approach's descent


def land_approach(waypoints_enu_m: ArrayLike, scenario: Scenario) -> Landing:
    """The approach waypoint: approach_distance_m from home on the side the aircraft comes
    from (or against the final course heading_deg), approach_altitude_m above home."""
    end = scenario.mission.end
    if not isinstance(end, LandEnd):
        raise ValueError("not a land ending")
    gx, gy = (float(c) for c in as_polyline(waypoints_enu_m)[-1, :2])
    if end.heading_deg is None:
        norm = math.hypot(gx, gy) or 1.0
        ux, uy = -gx / norm, -gy / norm  # from the goal towards home (the landing point)
    else:
        ux, uy = math.sin(math.radians(end.heading_deg)), math.cos(math.radians(end.heading_deg))
    home_z = scenario.frame.home.altitude_m
    return Landing(
        approach_m=(
            -ux * end.approach_distance_m,
            -uy * end.approach_distance_m,
            home_z + end.approach_altitude_m,
        ),
        glide_deg=math.degrees(math.atan2(end.approach_altitude_m, end.approach_distance_m)),
    )


def _check_land(waypoints_enu_m: ArrayLike, scenario: Scenario) -> list[CheckEntry]:
    """Goal -> approach waypoint -> home: each threat (both legs), the height above the
    ground on the way to the approach (min_agl_m) and on the final (the clearance that
    shrinks to 0 at touchdown as the climb-out's grows from it), and the descent to the
    approach point (max_dive_deg)."""
    from mission_planner.path.takeoff import CLIMB_CLEARANCE_FRACTION

    v = scenario.vehicle
    p = as_polyline(waypoints_enu_m)
    goal = len(p) - 1
    landing = land_approach(p, scenario)
    home = np.array([0.0, 0.0, scenario.frame.home.altitude_m])
    legs = (p[-1], np.array(landing.approach_m), home)
    centers, radii = threats_m(scenario)
    entries: list[CheckEntry] = []
    distance = np.minimum(
        point_segment_distance(centers, legs[0][:2], legs[1][:2])[0],
        point_segment_distance(centers, legs[1][:2], legs[2][:2])[0],
    )
    for j, (d, r) in enumerate(zip(distance, radii, strict=True)):
        entries.append(entry("ending", goal, "land_threat_clearance", d - r, v.threat_margin_m, j))
    terrain = Terrain.of(scenario)
    step = terrain_sample_spacing_m(terrain)

    def along(a: FloatArray, b: FloatArray) -> FloatArray:
        n = max(2, math.ceil(math.hypot(*(b[:2] - a[:2])) / step) + 1)
        return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)

    inbound = along(legs[0], legs[1])
    agl = inbound[:, 2] - terrain(inbound[:, 0], inbound[:, 1])
    entries.append(entry("ending", goal, "land_agl_min", float(np.min(agl)), v.min_agl_m))
    final = along(legs[1], legs[2])
    need = np.minimum(v.min_agl_m, CLIMB_CLEARANCE_FRACTION * (final[:, 2] - home[2]))
    clearance = final[:, 2] - terrain(final[:, 0], final[:, 1]) - need
    entries.append(entry("ending", goal, "land_final_clearance", float(np.min(clearance)), 0.0))
    drop = float(legs[0][2] - legs[1][2])
    run = math.hypot(*(legs[1][:2] - legs[0][:2]))
    dive = max(0.0, math.degrees(math.atan2(drop, run)))
    entries.append(entry("ending", goal, "land_dive_angle", dive, v.max_dive_deg))
    return entries


def check_ending(waypoints_enu_m: ArrayLike, scenario: Scenario) -> CheckReport:
    """The ending as the vehicle flies it after the goal, against the path's limits (kind
    "ending", at the goal's index): the final loiter circle where `choose_ending` puts it
    (`loiter_*`), an RTL's line home (`rtl_*`; notes, not checks, when the line home was
    refused and the loiter flown instead), or the land sequence (`land_*`)."""
    goal = len(as_polyline(waypoints_enu_m)) - 1
    v = scenario.vehicle
    ending = choose_ending(waypoints_enu_m, scenario)
    entries: list[CheckEntry] = []
    if ending.home is not None:
        severity: Severity = "check" if ending.chosen == "rtl" else "note"
        for j, clearance in enumerate(ending.home.threat_clearance_m):
            entries.append(
                entry(
                    "ending", goal, "rtl_threat_clearance", clearance, v.threat_margin_m, j,
                    severity=severity,
                )
            )  # fmt: skip
        entries.append(
            entry("ending", goal, "rtl_agl_min", ending.home.agl_min_m, v.min_agl_m,
                  severity=severity)
        )  # fmt: skip
    if ending.circle is not None:
        circle = ending.circle
        for j, clearance in enumerate(circle.threat_clearance_m):
            entries.append(
                entry("ending", goal, "loiter_threat_clearance", clearance, v.threat_margin_m, j)
            )
        entries.append(entry("ending", goal, "loiter_agl_min", circle.agl_min_m, v.min_agl_m))
    if ending.chosen == "land":
        entries.extend(_check_land(waypoints_enu_m, scenario))
    return CheckReport(entries=tuple(entries))


def check_fence_failsafe(path_enu_m: ArrayLike, scenario: Scenario) -> CheckReport:
    """A note, not a check: with the threats uploaded as exclusion fences (ArduPilot,
    FENCE_ENABLE 1 in mission.param), a breach triggers FENCE_ACTION, RTL by default,
    which flies straight home. From the path's point nearest a threat's edge (where a
    breach is likeliest), the clearance of that line home from every threat (kind
    "failsafe", severity "note"), so an operator knows what the failsafe would cross."""
    spec = scenario.mission
    if not (spec.fence and scenario.threats and spec.firmware == "ardupilot"):
        return CheckReport(entries=())
    p = as_polyline(path_enu_m)
    centers, radii = threats_m(scenario)
    gap = np.hypot(*(p[:, None, :2] - centers[None, :, :]).transpose(2, 0, 1)) - radii[None, :]
    worst = int(np.argmin(np.min(gap, axis=1)))  # the sample nearest a threat's edge
    start = p[worst, :2]
    home_line = point_segment_distance(centers, start, np.zeros(2))[0] - radii
    return CheckReport(
        entries=tuple(
            entry(
                "failsafe", worst, "fence_rtl_threat_clearance", float(c),
                scenario.vehicle.threat_margin_m, j, severity="note",
            )
            for j, c in enumerate(home_line)
        )
    )  # fmt: skip


def failsafe_summary(report: CheckReport) -> str:
    """What the fence failsafe's line home does, in words (from `check_fence_failsafe`)."""
    notes = [e for e in report.entries if e.kind == "failsafe"]
    if not notes:
        return ""
    crossed = [e.threat for e in notes if e.value < 0 and e.threat is not None]
    near = [e.threat for e in notes if e.value >= 0 and not e.passed and e.threat is not None]
    parts = []
    if crossed:
        parts.append(f"crosses threat(s) {_listed(crossed)}")
    if near:
        parts.append(f"passes within the margin of threat(s) {_listed(near)}")
    what = " and ".join(parts) if parts else "clears every threat by the margin"
    return (
        "a fence breach flies RTL (ArduPlane's default FENCE_ACTION) straight home: from the "
        f"path's nearest approach to a threat (sample {notes[0].index}) that line {what}"
    )

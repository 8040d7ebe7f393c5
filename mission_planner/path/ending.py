"""Where the mission ends: the final loiter circle, placed clear of the threats, the zones
and the terrain at the radius the vehicle flies; the line home of an RTL, flown only where
it is clear (else the loiter); the land sequence; and what the fence failsafe would fly.
Used by the checks and by the mission builder, so the ending that was checked is the one
exported; and the radius ArduPlane flies a loiter at (`loiter_radii`), which the checks
use and the flight reports as the one checked."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.atmosphere import eas_from_tas, tas_from_eas
from mission_planner.errors import ScenarioError
from mission_planner.firmware import ardupilot
from mission_planner.firmware.ardupilot import commanded_loiter_radius_m
from mission_planner.geometry import point_segment_distance
from mission_planner.limits import MAX_TERRAIN_SAMPLES
from mission_planner.path.fillet import as_polyline
from mission_planner.path.flyable import (
    CheckEntry,
    CheckReport,
    Severity,
    entry,
    terrain_sample_spacing_m,
    threats_m,
)
from mission_planner.path.takeoff import (
    CLIMB_CLEARANCE_FRACTION,
    polyline_zone_clearance_m,
    polyline_zones_clearance_m,
)
from mission_planner.world.scenario import Scenario, subject_name, threat_name, zone_name
from mission_planner.world.sections import LOITER_RADIUS_FACTOR, LandEnd, LoiterEnd, MissionSpec
from mission_planner.world.terrain import Terrain
from mission_planner.world.zones import LocalZone, in_band, scenario_zones, segment_clearance_m

FloatArray = NDArray[np.float64]
PLACEMENT_DIRECTIONS = 36  # candidate centres every 10 degrees around the goal
G = 9.80665

TURN_EFFICIENCY = 0.75
"""The share of the lateral acceleration its bank should give that the aircraft's turn
achieves (flightsim's airframes default to it). JSBSim's airframes turn coordinated; a real
one flown by ArduPlane without a tuned rudder mix slips: ArduPlane 4.7 SITL's `plane` model
held 30.1 deg of roll on a 110.7 m circle at 22 m/s, where a coordinated turn needs 24.0
deg (0.77), and the paper variant's corners need 0.75 (docs/flightsim.md, "Calibration
against the firmware"). The worst measured, so that the prediction is not optimistic."""

L1_PERIOD_S = ardupilot.DEFAULTS["NAVL1_PERIOD"]
"""ArduPlane's default NAVL1_PERIOD (mission.param leaves it as it is)."""


# ------------------------------------------------------------------ the radius flown


def flown_loiter_radius_m(
    commanded_m: float,
    *,
    speed_m_s: float,
    roll_limit_deg: float,
    l1_period_s: float = L1_PERIOD_S,
    turn_efficiency: float = TURN_EFFICIENCY,
) -> float:
    """Where L1's circle law settles for an aircraft that achieves only `turn_efficiency`
    (eta) of the lateral acceleration it is asked for. The demand is Kx e + Kv de/dt +
    V^2 / (R + e), Kx = omega^2, omega = 2 pi / NAVL1_PERIOD, e the radial error; steady
    (de/dt = 0) when eta (Kx e + V^2 / (R + e)) = V^2 / (R + e), that is Kx e (R + e) =
    (1 / eta - 1) V^2, so e = (-R + sqrt(R^2 + 4 (1 / eta - 1) V^2 / Kx)) / 2; and no
    tighter than the bank limit lets it turn, V^2 / (eta g tan(roll_limit))."""
    eta = min(max(turn_efficiency, 1e-3), 1.0)
    kx = (2.0 * math.pi / l1_period_s) ** 2
    v2 = speed_m_s**2
    r = commanded_m
    error = (-r + math.sqrt(r * r + 4.0 * (1.0 / eta - 1.0) * v2 / kx)) / 2.0
    bank = math.radians(min(max(roll_limit_deg, 1e-3), 89.0))
    return max(r + error, v2 / (eta * G * math.tan(bank)))


@dataclass(frozen=True, kw_only=True)
class LoiterRadii:
    """A loiter's radius as exported (the item's), as ArduPlane commands it, and as the
    aircraft flies it: the checks hold the whole annulus from the first to the last clear."""

    exported_m: float
    commanded_m: float
    flown_m: float


def loiter_radii(
    scenario: Scenario, radius_m: float, altitude_m: float, *, airspeed_eas_m_s: float | None = None
) -> LoiterRadii:
    """The radii of a loiter of `radius_m` at `altitude_m`, as the mission's vehicle flies
    it: the cruise speed held as the equivalent airspeed `airspeed_eas_m_s` (the mission's
    DO_CHANGE_SPEED; default: the cruise speed at that altitude), NAVL1_LIM_BANK and
    ROLL_LIMIT_DEG as mission.param sets them (vehicle.max_bank_deg and
    simulation.max_bank_deg; PX4 sets no loiter bank: ArduPlane's default 0), NAVL1_PERIOD
    its default, in calm air, turning at TURN_EFFICIENCY."""
    v = scenario.vehicle
    eas = airspeed_eas_m_s or eas_from_tas(v.cruise_speed_m_s, altitude_m)
    eas2tas = tas_from_eas(1.0, altitude_m)
    bank = v.max_bank_deg if scenario.mission.firmware == "ardupilot" else 0.0
    commanded = commanded_loiter_radius_m(
        radius_m, eas2tas=eas2tas, airspeed_eas_m_s=eas, loiter_bank_deg=bank
    )
    flown = flown_loiter_radius_m(
        commanded, speed_m_s=eas * eas2tas, roll_limit_deg=scenario.simulation.max_bank_deg
    )
    return LoiterRadii(exported_m=float(radius_m), commanded_m=commanded, flown_m=flown)


def _mission_eas_m_s(scenario: Scenario, points: FloatArray) -> float:
    """The cruise speed as the mission sends it: the EAS at the waypoints' mean altitude
    (mission_planner.mission.builder's DO_CHANGE_SPEED)."""
    return eas_from_tas(scenario.vehicle.cruise_speed_m_s, float(points[:, 2].mean()))


def _zone_names(zones: tuple[LocalZone, ...], which: list[int]) -> str:
    kinds = {zones[k].spec.kind.replace("_", "-") for k in which}
    kind = kinds.pop() + " " if len(kinds) == 1 else ""
    named = [
        f"{zone_name(k)} ({zones[k].spec.name})" if zones[k].spec.name else zone_name(k)
        for k in which
    ]
    return f"{kind}zone{'s' if len(which) > 1 else ''} {_listed_words(named)}"


def _listed_words(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


@dataclass(frozen=True, kw_only=True)
class Circle:
    """A loiter circle (metres east and north of home; altitude AMSL) and how clear it is.

    `radius_m` is the exported radius (the item's); the aircraft enters the circle there
    and settles at `flown_radius_m` (`loiter_radii`), so the clearances are the whole
    annulus between the two's."""

    center_m: tuple[float, float]
    radius_m: float
    altitude_m: float
    threat_clearance_m: tuple[float, ...]  # edge to edge, per threat (negative: overlap)
    agl_min_m: float  # the altitude above the highest ground under the annulus
    moved: bool  # the centre was moved off the goal to clear a threat, a zone or the terrain
    flown_radius_m: float = 0.0  # 0: the exported radius
    zone_clearance_m: tuple[float, ...] = ()  # per scenario zone (inf: out of its band)

    @property
    def outer_radius_m(self) -> float:
        return max(self.radius_m, self.flown_radius_m)


def loiter_radius_m(scenario: Scenario, turn_radius_m: float | None = None) -> float:
    """The final loiter's radius as exported, in whole metres (the mission's radius_m, else
    1.2 R_min). ArduPlane commands it as is once its loiter bank limit is set (mission.param's
    NAVL1_LIM_BANK; at the default it would scale it by (TAS/EAS)^2) and flies it a little
    wider (`loiter_radii`)."""
    end = scenario.mission.end
    radius = turn_radius_m or scenario.vehicle.turn_radius_min_m
    chosen = end.radius_m if isinstance(end, LoiterEnd) else None
    return float(round(chosen or LOITER_RADIUS_FACTOR * radius))


def _ring_sides(radius_m: float, step_m: float) -> int:
    return max(36, math.ceil(2 * math.pi * radius_m / step_m))


def _ring(center: tuple[float, float], radius_m: float, step_m: float) -> FloatArray:
    """A closed polygon (K + 1, 2) around the circle (its vertices at R / cos(pi / K)), so
    that keeping it clear keeps the circle clear; sides at most `step_m`."""
    count = _ring_sides(radius_m, step_m)
    angle = np.linspace(0.0, 2 * math.pi, count + 1)
    r = radius_m / math.cos(math.pi / count)
    return np.column_stack((center[0] + r * np.cos(angle), center[1] + r * np.sin(angle)))


def _annulus_radii(radius_m: float, outer_m: float, step_m: float) -> FloatArray:
    """The annulus from the exported circle out to the flown one, as rings at most a
    terrain step apart."""
    return np.linspace(radius_m, outer_m, max(2, math.ceil((outer_m - radius_m) / step_m) + 1))


def annulus_samples(radius_m: float, outer_m: float, step_m: float) -> int:
    """The terrain heights `circle_at` samples over one annulus (an upper bound)."""
    rings = len(_annulus_radii(radius_m, outer_m, step_m))
    return rings * (_ring_sides(max(radius_m, outer_m), step_m) + 1)


def _refuse_annulus(
    scenario: Scenario, radius_m: float, outer_m: float, step_m: float, circles: int
) -> ScenarioError:
    samples = circles * annulus_samples(radius_m, outer_m, step_m)
    return ScenarioError(
        f"the final loiter of {radius_m:.0f} m, flown at {outer_m:.0f} m, checked over "
        f"terrain sampled every {step_m:.3g} m ({circles} placement(s)) would take "
        f"{samples:.3g} heights, more than the {MAX_TERRAIN_SAMPLES:.3g} allowed: a smaller "
        "radius, or coarser terrain",
        path=scenario.source or "<scenario>",
        field="mission.end.radius_m",
    )


def circle_at(
    center_m: tuple[float, float],
    radius_m: float,
    altitude_m: float,
    scenario: Scenario,
    terrain: Terrain | None = None,
    *,
    airspeed_eas_m_s: float | None = None,
) -> Circle:
    """The circle with its clearances from every threat, every zone in whose band its
    altitude is and from the ground (`terrain`: the scenario's, when the caller already
    built it), over the annulus from `radius_m` to the radius it is flown at
    (`loiter_radii`, at `airspeed_eas_m_s`). The rings are measured one at a time, so
    memory holds one ring; a ScenarioError when they would take more than
    MAX_TERRAIN_SAMPLES heights."""
    flown = loiter_radii(scenario, radius_m, altitude_m, airspeed_eas_m_s=airspeed_eas_m_s)
    outer = max(radius_m, flown.flown_m)
    centers, radii = threats_m(scenario)
    cx, cy = center_m
    clearance = np.hypot(centers[:, 0] - cx, centers[:, 1] - cy) - outer - radii
    terrain = terrain or Terrain.of(scenario)
    step = terrain_sample_spacing_m(terrain)
    if annulus_samples(radius_m, outer, step) > MAX_TERRAIN_SAMPLES:
        raise _refuse_annulus(scenario, radius_m, outer, step, 1)
    local_zones = scenario_zones(scenario)
    ground = -math.inf
    zones = [math.inf] * len(local_zones)
    for r in _annulus_radii(radius_m, outer, step):
        ring = _ring((cx, cy), float(r), step)
        ground = max(ground, float(np.max(terrain(ring[:, 0], ring[:, 1]))))
        flat = np.column_stack((ring, np.full(len(ring), altitude_m)))
        for k, c in enumerate(polyline_zones_clearance_m(flat, local_zones)):
            zones[k] = min(zones[k], c)
    return Circle(
        center_m=(float(cx), float(cy)),
        radius_m=radius_m,
        altitude_m=altitude_m,
        threat_clearance_m=tuple(float(c) for c in clearance),
        agl_min_m=altitude_m - ground,
        moved=False,
        flown_radius_m=flown.flown_m,
        zone_clearance_m=tuple(zones),
    )


def _slack(circle: Circle, scenario: Scenario) -> float:
    """How far the circle is inside its limits (negative: by how much it breaks one)."""
    v = scenario.vehicle
    threat = min((c - v.threat_margin_m for c in circle.threat_clearance_m), default=math.inf)
    zone = min((c - v.threat_margin_m for c in circle.zone_clearance_m), default=math.inf)
    return min(threat, zone, circle.agl_min_m - v.planned_agl_m)


def place_loiter(
    waypoints_enu_m: ArrayLike, scenario: Scenario, *, turn_radius_m: float | None = None
) -> Circle:
    """The final loiter through the goal (its centre one radius from it, so the aircraft
    enters it there), clear of every threat and zone (by the margin) and of the terrain
    (by the minimum height) out to the radius it is flown at: of the clear ones, the
    nearest to tangent to the final leg on the side the loiter turns to; else around the
    goal if that is clear; else the one that clears them best, and the check says so."""
    p = as_polyline(waypoints_enu_m)
    gx, gy, gz = (float(v) for v in p[-1])
    radius = loiter_radius_m(scenario, turn_radius_m)
    eas = _mission_eas_m_s(scenario, p)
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
    # Up to every placement and the goal's own circle: the work is known before any is made.
    outer = max(radius, loiter_radii(scenario, radius, gz, airspeed_eas_m_s=eas).flown_m)
    step = terrain_sample_spacing_m(terrain)
    circles = PLACEMENT_DIRECTIONS + 1
    if circles * annulus_samples(radius, outer, step) > MAX_TERRAIN_SAMPLES:
        raise _refuse_annulus(scenario, radius, outer, step, circles)
    candidates: list[tuple[float, Circle]] = []
    for k in range(PLACEMENT_DIRECTIONS):
        angle = ideal + 2 * math.pi * k / PLACEMENT_DIRECTIONS
        centre = (gx + radius * math.cos(angle), gy + radius * math.sin(angle))
        off = abs((2 * math.pi * k / PLACEMENT_DIRECTIONS + math.pi) % (2 * math.pi) - math.pi)
        circle = circle_at(centre, radius, gz, scenario, terrain, airspeed_eas_m_s=eas)
        candidates.append((off, circle))
    clear = [(off, c) for off, c in candidates if _slack(c, scenario) >= 0]
    if clear:
        best = min(clear, key=lambda pair: pair[0])[1]
        return Circle(**{**best.__dict__, "moved": True})
    at_goal = circle_at((gx, gy), radius, gz, scenario, terrain, airspeed_eas_m_s=eas)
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
    zone_clearance_m: tuple[float, ...] = ()  # per scenario zone (inf: out of its band)


def _line_zone_clearance_m(
    a: FloatArray, b: FloatArray, zones: tuple[LocalZone, ...]
) -> tuple[float, ...]:
    """Each zone's clearance (`segment_clearance_m`) of the straight line from a to b
    (x, y, altitude: the altitude range flown), inf for a zone whose band it misses."""
    return tuple(
        float(segment_clearance_m(zone, a, b)[0]) if in_band(zone.spec, a[2], b[2]) else math.inf
        for zone in zones
    )


def line_home(waypoints_enu_m: ArrayLike, scenario: Scenario) -> LineHome:
    """The RTL as ArduPlane flies it: a straight line from where it is (the goal) to home,
    at RTL_ALTITUDE above home, which mission.param sets to the highest waypoint's height
    (the zones are measured over the heights between the goal's and that)."""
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
    zones = _line_zone_clearance_m(
        np.array([gx, gy, float(p[-1, 2])]), np.array([0.0, 0.0, altitude]),
        scenario_zones(scenario),
    )  # fmt: skip
    return LineHome(
        start_m=(gx, gy),
        altitude_m=float(altitude),
        threat_clearance_m=tuple(float(d - r) for d, r in zip(distance, radii, strict=True)),
        agl_min_m=float(altitude - np.max(ground)),
        zone_clearance_m=zones,
    )


def _zone_breaches(
    clearance_m: tuple[float, ...], zones: tuple[LocalZone, ...], margin_m: float
) -> list[str]:
    """What a line's zone clearances break, in words: the keep-out zones crossed, the
    inclusion zones left, and those passed within the margin."""
    crossed = [k for k, c in enumerate(clearance_m) if c < 0 and zones[k].spec.kind != "inclusion"]
    left = [k for k, c in enumerate(clearance_m) if c < 0 and zones[k].spec.kind == "inclusion"]
    near = [k for k, c in enumerate(clearance_m) if 0 <= c < margin_m]
    out = []
    if crossed:
        out.append(f"crosses {_zone_names(zones, crossed)}")
    if left:
        out.append(f"leaves {_zone_names(zones, left)}")
    if near:
        out.append(f"passes within the margin of {_zone_names(zones, near)}")
    return out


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


def _listed(threats: list[int]) -> str:
    return _listed_words([threat_name(k) for k in threats])


def choose_ending(
    waypoints_enu_m: ArrayLike, scenario: Scenario, *, turn_radius_m: float | None = None
) -> Ending:
    """The ending as planned: a loiter where `place_loiter` puts it; an RTL when its
    straight line home at the RTL altitude clears every threat and every zone in whose band
    it flies (by the margin) and the terrain (by the minimum height), else a loiter at the
    goal instead (the default loiter, placed the same way), with the reason naming what it
    crosses; a land ending as asked (`check_ending` checks its approach)."""
    v = scenario.vehicle
    behaviour = scenario.mission.end.behaviour
    if behaviour == "land":
        return Ending(requested="land", chosen="land", reason="as the scenario asks")
    if behaviour == "loiter":
        circle = place_loiter(waypoints_enu_m, scenario, turn_radius_m=turn_radius_m)
        where = (
            "moved one radius off the goal to clear the threats, the zones and the terrain"
            if circle.moved
            else "around the goal"
        )
        return Ending(
            requested="loiter", chosen="loiter", reason=f"{_radii(circle)}, {where}",
            circle=circle,
        )  # fmt: skip
    home = line_home(waypoints_enu_m, scenario)
    crossed = [k for k, c in enumerate(home.threat_clearance_m) if c < 0]
    near = [k for k, c in enumerate(home.threat_clearance_m) if 0 <= c < v.threat_margin_m]
    zones = _zone_breaches(home.zone_clearance_m, scenario_zones(scenario), v.threat_margin_m)
    low = home.agl_min_m < v.planned_agl_m
    if not crossed and not near and not zones and not low:
        return Ending(
            requested="rtl",
            chosen="rtl",
            reason="the straight line home clears every threat, every zone and the terrain",
            home=home,
        )
    height = home.altitude_m - scenario.frame.home.altitude_m
    why = []
    if crossed:
        why.append(f"crosses threat{'s' if len(crossed) > 1 else ''} {_listed(crossed)}")
    if near:
        why.append(f"passes within the margin of threat{'s' if len(near) > 1 else ''} "
                   f"{_listed(near)}")  # fmt: skip
    why.extend(zones)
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
        f"loitering at the goal instead ({_radii(circle)}"
        + (", moved one radius off it to clear the threats)" if circle.moved else ")"),
        circle=circle,
        home=home,
    )


def _radii(circle: Circle) -> str:
    """Both radii, as `uavplan plan` and `check` print them."""
    return f"{circle.radius_m:.0f} m exported, flown and checked at {circle.outer_radius_m:.0f} m"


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


def _check_land(
    waypoints_enu_m: ArrayLike, scenario: Scenario, *, inbound: bool = True
) -> list[CheckEntry]:
    """Goal -> approach waypoint -> home: each threat and each zone (both legs, a zone where
    a leg's heights meet its band), the height above the ground on the way to the approach
    (min_agl_m) and on the final (the clearance that shrinks to 0 at touchdown as the
    climb-out's grows from it), and the descent to the approach point (max_dive_deg).
    `inbound` False: the final alone (the descent to the approach is a spiral's,
    mission_planner.path.descent checks it)."""
    v = scenario.vehicle
    p = as_polyline(waypoints_enu_m)
    goal = len(p) - 1
    landing = land_approach(p, scenario)
    home = np.array([0.0, 0.0, scenario.frame.home.altitude_m])
    legs = (p[-1], np.array(landing.approach_m), home)
    centers, radii = threats_m(scenario)
    entries: list[CheckEntry] = []
    distance = point_segment_distance(centers, legs[1][:2], legs[2][:2])[0]
    if inbound:
        inbound_m = point_segment_distance(centers, legs[0][:2], legs[1][:2])[0]
        distance = np.minimum(distance, inbound_m)
    for j, (d, r) in enumerate(zip(distance, radii, strict=True)):
        entries.append(entry("ending", goal, "land_threat_clearance", d - r, v.threat_margin_m, j))
    approach = np.vstack(legs if inbound else legs[1:])
    for z, zone in enumerate(scenario_zones(scenario)):
        clearance = polyline_zone_clearance_m(approach, zone)
        if math.isfinite(clearance):
            entries.append(
                entry("ending", goal, "land_zone_clearance", clearance, v.threat_margin_m, z)
            )
    terrain = Terrain.of(scenario)
    step = terrain_sample_spacing_m(terrain)

    def along(a: FloatArray, b: FloatArray) -> FloatArray:
        n = max(2, math.ceil(math.hypot(*(b[:2] - a[:2])) / step) + 1)
        return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)

    final = along(legs[1], legs[2])
    need = np.minimum(v.min_agl_m, CLIMB_CLEARANCE_FRACTION * (final[:, 2] - home[2]))
    clearance = final[:, 2] - terrain(final[:, 0], final[:, 1]) - need
    entries.append(entry("ending", goal, "land_final_clearance", float(np.min(clearance)), 0.0))
    if not inbound:
        return entries
    inbound_line = along(legs[0], legs[1])
    agl = inbound_line[:, 2] - terrain(inbound_line[:, 0], inbound_line[:, 1])
    entries.append(entry("ending", goal, "land_agl_min", float(np.min(agl)), v.planned_agl_m))
    drop = float(legs[0][2] - legs[1][2])
    run = math.hypot(*(legs[1][:2] - legs[0][:2]))
    dive = max(0.0, math.degrees(math.atan2(drop, run)))
    entries.append(entry("ending", goal, "land_dive_angle", dive, v.max_dive_deg))
    return entries


def check_ending(
    waypoints_enu_m: ArrayLike, scenario: Scenario, *, land_inbound: bool = True
) -> CheckReport:
    """The ending as the vehicle flies it after the goal, against the path's limits (kind
    "ending", at the goal's index; the zone entries carry the zone's index in `threat`):
    the final loiter circle where `choose_ending` puts it, the annulus out to the radius it
    is flown at (`loiter_*`), an RTL's line home (`rtl_*`; notes, not checks, when the line home was
    refused and the loiter flown instead), or the land sequence (`land_*`; `land_inbound`
    False: its final alone, where the descent to the approach is a spiral's)."""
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
            entry("ending", goal, "rtl_agl_min", ending.home.agl_min_m, v.planned_agl_m,
                  severity=severity)
        )  # fmt: skip
        entries.extend(
            entry("ending", goal, "rtl_zone_clearance", c, v.threat_margin_m, z,
                  severity=severity)
            for z, c in enumerate(ending.home.zone_clearance_m)
            if math.isfinite(c)
        )  # fmt: skip
    if ending.circle is not None:
        circle = ending.circle
        for j, clearance in enumerate(circle.threat_clearance_m):
            entries.append(
                entry("ending", goal, "loiter_threat_clearance", clearance, v.threat_margin_m, j)
            )
        entries.append(entry("ending", goal, "loiter_agl_min", circle.agl_min_m, v.planned_agl_m))
        entries.extend(
            entry("ending", goal, "loiter_zone_clearance", c, v.threat_margin_m, z)
            for z, c in enumerate(circle.zone_clearance_m)
            if math.isfinite(c)
        )
    if ending.chosen == "land":
        entries.extend(_check_land(waypoints_enu_m, scenario, inbound=land_inbound))
    return CheckReport(entries=tuple(entries))


def check_fence_failsafe(path_enu_m: ArrayLike, scenario: Scenario) -> CheckReport:
    """A note, not a check: with the threats and the zones uploaded as fences (ArduPilot,
    FENCE_ENABLE 1 in mission.param), a breach triggers FENCE_ACTION, RTL by default,
    which flies straight home at RTL_ALTITUDE. From the path's point nearest a threat's
    edge or a no-fly or inclusion zone's boundary in its band (where a breach is
    likeliest), the clearance of that line home from every threat and every zone whose
    band it meets (kind "failsafe", severity "note"), so an operator knows what the
    failsafe would cross."""
    spec = scenario.mission
    zones = scenario_zones(scenario)
    fenced = [z for z in zones if z.spec.kind != "threat"]
    if not (spec.fence and (scenario.threats or fenced) and spec.firmware == "ardupilot"):
        return CheckReport(entries=())
    p = as_polyline(path_enu_m)
    centers, radii = threats_m(scenario)
    gap = np.hypot(*(p[:, None, :2] - centers[None, :, :]).transpose(2, 0, 1)) - radii[None, :]
    nearest = np.min(gap, axis=1) if len(radii) else np.full(len(p), np.inf)
    for zone in fenced:
        edge = np.where(
            in_band(zone.spec, p[:, 2], p[:, 2]), segment_clearance_m(zone, p, p), np.inf
        )
        nearest = np.minimum(nearest, edge)
    worst = int(np.argmin(nearest))  # the sample nearest a threat's edge or a fence
    start = p[worst, :2]
    home_line = point_segment_distance(centers, start, np.zeros(2))[0] - radii
    home_z = scenario.frame.home.altitude_m
    rtl = np.array([0.0, 0.0, home_z + math.ceil(float(np.max(p[:, 2])) - home_z)])
    margin = scenario.vehicle.threat_margin_m
    entries = [
        entry("failsafe", worst, "fence_rtl_threat_clearance", float(c), margin, j,
              severity="note")
        for j, c in enumerate(home_line)
    ]  # fmt: skip
    entries.extend(
        entry("failsafe", worst, "fence_rtl_zone_clearance", c, margin, z, severity="note")
        for z, c in enumerate(_line_zone_clearance_m(p[worst], rtl, zones))
        if math.isfinite(c)
    )
    return CheckReport(entries=tuple(entries))


def failsafe_summary(report: CheckReport) -> str:
    """What the fence failsafe's line home does, in words (from `check_fence_failsafe`)."""
    notes = [e for e in report.entries if e.kind == "failsafe"]
    if not notes:
        return ""
    parts = []
    for quantity, what in (
        ("fence_rtl_threat_clearance", "threat(s)"),
        ("fence_rtl_zone_clearance", "zone(s)"),
    ):
        crossed = [e.threat for e in notes if e.quantity == quantity and e.value < 0]
        near = [e.threat for e in notes if e.quantity == quantity and e.value >= 0 and not e.passed]
        if crossed:
            names = [subject_name(quantity, k) for k in crossed if k is not None]
            parts.append(f"crosses {what} {_listed_words(names)}")
        if near:
            names = [subject_name(quantity, k) for k in near if k is not None]
            parts.append(f"passes within the margin of {what} {_listed_words(names)}")
    what = " and ".join(parts) if parts else "clears every threat and zone by the margin"
    return (
        "a fence breach flies RTL (ArduPlane's default FENCE_ACTION) straight home: from the "
        f"path's nearest approach to a threat or a fence (sample {notes[0].index}) that line "
        f"{what}"
    )

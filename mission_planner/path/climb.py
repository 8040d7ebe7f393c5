"""The take-off as it is flown: the straight climb-out of `takeoff` where it is short and
clear, else a short straight climb and a climb to altitude in a loiter near home
(NAV_LOITER_TO_ALT), placed clear of the threats, the zones and the terrain at the radius
the firmware flies, and left on the tangent towards the first waypoint. Planned and
checked as flown: the cylinder of the flown circle, the terrain under the rising profile,
the exit line."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.atmosphere import eas_from_tas, tas_from_eas
from mission_planner.firmware import profile_of
from mission_planner.path.ending import loiter_radii
from mission_planner.path.fillet import as_polyline
from mission_planner.path.flyable import CheckEntry, CheckReport, entry
from mission_planner.path.takeoff import (
    CLIMB_CLEARANCE_FRACTION,
    COURSE_ERROR_DEG,
    HEADING_STEP_DEG,
    ClimbOut,
    SpiralClimb,
    _climb_clearance,
    _line,
    _Setting,
    _setting,
    _threat_clearance,
    _unit,
    check_climb_out,
    plan_climb_out,
    polyline_zones_clearance_m,
)
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import LOITER_RADIUS_FACTOR

FloatArray = NDArray[np.float64]

ENTRY_HEIGHT_FRACTIONS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05)
"""The take-off heights tried for a spiral, as fractions of the highest whose straight
climb fits mission.takeoff.max_straight_climb_m: a lower one turns nearer home."""

MIN_ENTRY_HEIGHT_M = 30.0
"""No spiral is entered lower above home than this (ArduPlane's TKOFF_ALT is 50 m by
default): below it the wings are held near level, and the ground is near."""

RATE_FRACTION = 0.9
"""The spiral is planned at this fraction of the firmware's loiter climb rate: TECS follows
its reference with a lag (PX4's model climbed at 2.95 to 3.0 m/s over 30 s windows on a
3.0 m/s FW_T_CLMB_R_SP, ArduPlane's at 4.87 to 4.91 m/s on a 5 m/s TECS_CLMB_MAX)."""

EXIT_MARGIN_CAP_DEG = 30.0  # an early exit checked no farther round than this
LENGTH_TOL_M = 1e-6


@dataclass(frozen=True)
class _Candidate:
    heading_deg: float
    clockwise: bool
    height_m: float  # the take-off height above home
    center: FloatArray  # (2,)
    end: FloatArray  # (3,) where NAV_TAKEOFF completes, on the flown circle


def plan_takeoff(scenario: Scenario, waypoints_enu_m: ArrayLike) -> ClimbOut | None:
    """The take-off the mission flies, None without one: the straight climb-out
    (`takeoff.plan_climb_out`) when it is no longer than mission.takeoff.max_straight_climb_m
    and passes its check; else a spiral climb (`plan_spiral`) if one fits; else the
    straight one, noted, which `check_takeoff` then fails."""
    straight = plan_climb_out(scenario, waypoints_enu_m)
    if straight is None:
        return None
    limit = scenario.mission.takeoff.max_straight_climb_m
    long = straight.takeoff_length_m > limit + LENGTH_TOL_M
    if not long and check_climb_out(straight, scenario).passed:
        return straight
    spiral = plan_spiral(scenario, waypoints_enu_m, straight)
    if spiral is not None:
        return spiral
    why = (
        f"longer than mission.takeoff.max_straight_climb_m ({limit:g} m)"
        if long
        else "not clear of every threat, zone and the terrain"
    )
    note = f"{straight.note}; the straight climb-out is {why}, and no spiral climb near home fits"
    return ClimbOut(**{**straight.__dict__, "note": note})


def _entry_heights(scenario: Scenario, straight: ClimbOut, target_m: float) -> list[float]:
    home_z = scenario.frame.home.altitude_m
    limit = scenario.mission.takeoff.max_straight_climb_m
    top = min(
        straight.takeoff_altitude_m - home_z,
        limit * math.tan(math.radians(straight.climb_deg)),
        target_m - home_z,
    )
    heights = sorted({top * f for f in ENTRY_HEIGHT_FRACTIONS if top * f >= MIN_ENTRY_HEIGHT_M})
    return heights[::-1] or ([top] if top > 0 else [])


def _candidates(
    scenario: Scenario, straight: ClimbOut, target_m: float, flown_m: float
) -> list[_Candidate]:
    """Every take-off heading (the runway's, else every HEADING_STEP_DEG), both turns and
    every entry height: the circle tangent to the climb where it ends, on the flown
    radius, so NAV_TAKEOFF completes on it with the course along it."""
    spec = scenario.mission.takeoff
    headings = (
        [spec.heading_deg]
        if spec.heading_deg is not None
        else list(np.arange(0.0, 360.0, HEADING_STEP_DEG))
    )
    home_z = scenario.frame.home.altitude_m
    out = []
    for height in _entry_heights(scenario, straight, target_m):
        length = height / math.tan(math.radians(straight.climb_deg))
        for heading in headings:
            u = _unit(float(heading))
            end = np.array([*(length * u), home_z + height])
            for clockwise in (True, False):
                normal = np.array([u[1], -u[0]]) if clockwise else np.array([-u[1], u[0]])
                out.append(
                    _Candidate(
                        heading_deg=float(heading),
                        clockwise=clockwise,
                        height_m=height,
                        center=end[:2] + flown_m * normal,
                        end=end,
                    )
                )
    return out


def _angle(c: FloatArray, p: FloatArray) -> float:
    return math.atan2(float(p[1] - c[1]), float(p[0] - c[0]))


def _exit_angle(center: FloatArray, radius_m: float, clockwise: bool, target: FloatArray) -> float:
    """The angle (math convention, from east) of the point on the circle whose tangent in
    the direction of flight passes through `target` (outside the circle)."""
    d = float(np.hypot(*(target - center)))
    phi = _angle(center, target)
    beta = math.acos(min(1.0, radius_m / d))
    return phi + beta if clockwise else phi - beta


def _arc(
    center: FloatArray, radius_m: float, a0: float, sweep: float, clockwise: bool, step_m: float
) -> FloatArray:
    n = max(1, math.ceil(radius_m * abs(sweep) / step_m))
    angles = a0 - (1 if clockwise else -1) * sweep * np.linspace(0.0, 1.0, n + 1)
    return center + radius_m * np.column_stack((np.cos(angles), np.sin(angles)))


@dataclass(frozen=True)
class _Geometry:
    """A candidate spiral as flown: the rising track (N, 3) at the flown radius from the
    entry to the tangent exit, its angles, the exit point and the exit line."""

    spiral: FloatArray
    angles: FloatArray
    exit: FloatArray  # (2,)
    early_exit: FloatArray  # (2,) where an exit at the firmware's margin would leave
    turns: float


def _geometry(
    st: _Setting, cand: _Candidate, flown_m: float, rate_m_s: float, speed_m_s: float
) -> _Geometry:
    target = float(st.first[2])
    climb_arc = (target - float(cand.end[2])) * speed_m_s / max(rate_m_s, 1e-6)
    a0 = _angle(cand.center, cand.end[:2])
    a_exit = _exit_angle(cand.center, flown_m, cand.clockwise, st.first[:2])
    climbed = climb_arc / flown_m
    # After the altitude: on round the circle to the exit, and one more turn there: an
    # aircraft that climbs faster, or enters the circle late, reaches its altitude past
    # the exit and circles once more before it is lined up (the flights do).
    to_exit = ((a0 - a_exit) if cand.clockwise else (a_exit - a0)) - climbed
    sweep = climbed + to_exit % (2 * math.pi) + 2 * math.pi
    track = _arc(cand.center, flown_m, a0, sweep, cand.clockwise, st.spacing_m)
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(track, axis=0).T))))
    z = np.minimum(float(cand.end[2]) + s * rate_m_s / speed_m_s, target)
    angles = a0 - (1 if cand.clockwise else -1) * sweep * np.linspace(0.0, 1.0, len(track))
    margin = math.radians(EXIT_MARGIN_CAP_DEG)
    early = a_exit + (margin if cand.clockwise else -margin)
    return _Geometry(
        spiral=np.column_stack((track, z)),
        angles=angles,
        exit=track[-1],
        early_exit=cand.center + flown_m * np.array([math.cos(early), math.sin(early)]),
        turns=climbed / (2 * math.pi),
    )


@dataclass(frozen=True, kw_only=True)
class _Measured:
    threat_clearance_m: tuple[float, ...]
    zone_clearance_m: tuple[float, ...]
    climb_clearance_m: float  # the straight climbs, less the climb's requirement
    spiral_clearance_m: float  # the rising profile above the annulus, less its requirement
    exit_agl_min_m: float

    def slack(self, scenario: Scenario) -> float:
        v = scenario.vehicle
        threat = min((c - v.threat_margin_m for c in self.threat_clearance_m), default=math.inf)
        zone = min((c - v.threat_margin_m for c in self.zone_clearance_m), default=math.inf)
        return min(
            threat,
            zone,
            self.climb_clearance_m,
            self.spiral_clearance_m,
            self.exit_agl_min_m - v.planned_agl_m,
        )


def _annulus_ground(st: _Setting, center: FloatArray, angles: FloatArray, inner_m: float,
                    outer_m: float) -> FloatArray:  # fmt: skip
    """The highest ground across the annulus at each angle."""
    radii = np.linspace(inner_m, outer_m, max(2, math.ceil((outer_m - inner_m) / st.spacing_m) + 1))
    ground = np.full(len(angles), -np.inf)
    for r in radii:
        x = center[0] + r * np.cos(angles)
        y = center[1] + r * np.sin(angles)
        ground = np.maximum(ground, st.terrain(x, y))
    return ground


def _measure_spiral(
    st: _Setting, cand: _Candidate, geo: _Geometry, radius_m: float, flown_m: float
) -> _Measured:
    """The candidate as flown: the straight climbs (held COURSE_ERROR_DEG off the heading
    on either side), the cylinder between the exported and the flown radius over the
    heights it climbs through, the terrain under the rising profile, the exit lines from
    the tangent point and from an early exit."""
    home = st.home
    climbs = [
        _line(home, np.array([*(np.hypot(*cand.end[:2]) * _unit(cand.heading_deg + off)),
                              cand.end[2]]), st.spacing_m)
        for off in (0.0, -COURSE_ERROR_DEG, COURSE_ERROR_DEG)
    ]  # fmt: skip
    inner = geo.spiral.copy()
    inner[:, :2] = cand.center + (inner[:, :2] - cand.center) * (radius_m / flown_m)
    target = float(st.first[2])
    exits = [_line(np.array([*p, target]), st.first, st.spacing_m)
             for p in (geo.exit, geo.early_exit)]  # fmt: skip
    tracks = [*climbs, geo.spiral, inner, *exits]
    threat = np.full(len(st.radii), np.inf)
    zone = [math.inf] * len(st.zones)
    for track in tracks:
        if len(st.radii):
            threat = np.minimum(threat, _threat_clearance(st, track))
        for k, c in enumerate(polyline_zones_clearance_m(track, st.zones)):
            zone[k] = min(zone[k], c)
    ground = _annulus_ground(st, cand.center, geo.angles, radius_m, flown_m)
    height = geo.spiral[:, 2] - home[2]
    need = np.minimum(st.scenario.vehicle.planned_agl_m, CLIMB_CLEARANCE_FRACTION * height)
    exit_agl = min(float(np.min(e[:, 2] - st.terrain(e[:, 0], e[:, 1]))) for e in exits)
    return _Measured(
        threat_clearance_m=tuple(float(c) for c in threat),
        zone_clearance_m=tuple(zone),
        climb_clearance_m=min(_climb_clearance(st, c) for c in climbs),
        spiral_clearance_m=float(np.min(geo.spiral[:, 2] - ground - need)),
        exit_agl_min_m=exit_agl,
    )


def spiral_rate_m_s(scenario: Scenario, climb_deg: float) -> float:
    """The climb the spiral is planned at: the firmware's loiter climb rate at its
    defaults (mission.param only ever raises it), no faster than the vehicle climbs at
    its cruise speed and climb gradient: the slower of the two, so the terrain under the
    profile is checked with the aircraft no higher than it will be."""
    profile = profile_of(scenario.mission.firmware)
    firmware = RATE_FRACTION * profile.loiter_climb_rate_m_s(profile.param_defaults)
    vehicle = scenario.vehicle.cruise_speed_m_s * math.sin(math.radians(climb_deg))
    return min(firmware, vehicle)


def _radii(scenario: Scenario, waypoints: FloatArray) -> tuple[float, float]:
    """The spiral's exported radius (LOITER_RADIUS_FACTOR x R_min, whole metres) and the
    radius it is flown at its top, at the mission's speed (`ending.loiter_radii`)."""
    radius = float(round(LOITER_RADIUS_FACTOR * scenario.vehicle.turn_radius_min_m))
    eas = eas_from_tas(scenario.vehicle.cruise_speed_m_s, float(waypoints[:, 2].mean()))
    flown = loiter_radii(scenario, radius, float(waypoints[0, 2]), airspeed_eas_m_s=eas)
    return radius, max(radius, flown.flown_m)


def plan_spiral(
    scenario: Scenario, waypoints_enu_m: ArrayLike, straight: ClimbOut
) -> ClimbOut | None:
    """The spiral climb-out: of the candidates (`_candidates`) whose first waypoint lies
    more than 1.2 flown radii from the centre (so the exit towards it is a tangent both
    firmwares fly), the first clear of every threat and zone by the margin and of the
    terrain, the nearest to home first; None when none is."""
    p = as_polyline(waypoints_enu_m)
    radius, flown = _radii(scenario, p)
    st = _setting(scenario, p[0], p[1, :2] - p[0, :2], 1.0, straight.climb_deg)
    rate = spiral_rate_m_s(scenario, straight.climb_deg)
    speed = tas_from_eas(
        eas_from_tas(scenario.vehicle.cruise_speed_m_s, float(p[:, 2].mean())), float(p[0, 2])
    )
    candidates = [
        c
        for c in _candidates(scenario, straight, float(p[0, 2]), flown)
        if np.hypot(*(st.first[:2] - c.center)) > 1.2 * flown
    ]
    candidates.sort(key=lambda c: (float(np.hypot(*c.center)), -c.height_m))
    for cand in candidates:
        geo = _geometry(st, cand, flown, rate, speed)
        if _measure_spiral(st, cand, geo, radius, flown).slack(scenario) >= 0:
            return _spiral_climb_out(st, straight, cand, geo, radius, flown, rate)
    return None


def _spiral_climb_out(
    st: _Setting, straight: ClimbOut, cand: _Candidate, geo: _Geometry, radius_m: float,
    flown_m: float, rate_m_s: float,
) -> ClimbOut:  # fmt: skip
    climb = _line(st.home, cand.end, st.spacing_m)
    target = float(st.first[2])
    exit_line = _line(np.array([*geo.exit, target]), st.first, st.spacing_m)
    points = np.concatenate((climb, geo.spiral[1:], exit_line[1:]))
    length = float(np.hypot(*cand.end[:2]))
    transit = float(np.sum(np.hypot(*np.diff(points[len(climb) - 1 :, :2], axis=0).T)))
    spiral = SpiralClimb(
        center_m=(float(cand.center[0]), float(cand.center[1])),
        radius_m=radius_m,
        flown_radius_m=flown_m,
        clockwise=cand.clockwise,
        entry_altitude_m=float(cand.end[2]),
        altitude_m=target,
        climb_rate_m_s=rate_m_s,
        exit_m=(float(geo.exit[0]), float(geo.exit[1])),
        turns=geo.turns,
    )
    chosen = straight.chosen
    note = (
        "given by the scenario: mission.takeoff.heading_deg"
        if not chosen
        else "chosen: the spiral climb nearest home clear of every threat, zone and the terrain"
    )
    return ClimbOut(
        heading_deg=cand.heading_deg,
        chosen=chosen,
        climb_deg=straight.climb_deg,
        home_m=straight.home_m,
        takeoff_altitude_m=float(cand.end[2]),
        takeoff_end_m=(float(cand.end[0]), float(cand.end[1]), float(cand.end[2])),
        points_m=points,
        climb_samples=len(climb),
        turn_left=not cand.clockwise,
        takeoff_length_m=length,
        transit_length_m=transit,
        arrival_turn_deg=straight.arrival_turn_deg,
        note=note,
        spiral=spiral,
    )


def check_takeoff(climb_out: ClimbOut | None, scenario: Scenario) -> CheckReport:
    """The take-off as flown (kind "takeoff"): a straight climb-out by `check_climb_out`,
    with its length against mission.takeoff.max_straight_climb_m; a spiral's straight
    climbs (the climb's requirement), its threats and zones over the straight climbs, the
    cylinder from the exported to the flown radius and the exit lines, the terrain under
    its rising profile (`takeoff_spiral_clearance`: the height above the highest ground
    of the annulus, less min(planned AGL, half the height above home)), and the exit
    lines' height above the ground."""
    if climb_out is None:
        return CheckReport(entries=())
    limit = scenario.mission.takeoff.max_straight_climb_m
    length = entry("takeoff", 0, "takeoff_straight_length", climb_out.takeoff_length_m, limit)
    if climb_out.spiral is None:
        return check_climb_out(climb_out, scenario) + CheckReport(entries=(length,))
    return CheckReport(entries=(*_spiral_entries(climb_out, scenario), length))


def _spiral_entries(climb_out: ClimbOut, scenario: Scenario) -> list[CheckEntry]:
    sp = climb_out.spiral
    assert sp is not None
    v = scenario.vehicle
    first = np.asarray(climb_out.points_m[-1], dtype=float)
    st = _setting(scenario, first, np.ones(2), 1.0, climb_out.climb_deg)
    cand = _Candidate(
        heading_deg=climb_out.heading_deg,
        clockwise=sp.clockwise,
        height_m=sp.entry_altitude_m - st.home[2],
        center=np.asarray(sp.center_m, dtype=float),
        end=np.asarray(climb_out.takeoff_end_m, dtype=float),
    )
    speed = sp.climb_rate_m_s  # the geometry needs only the gradient: rebuilt from the track
    spiral = climb_out.points_m[climb_out.climb_samples - 1 :]
    top = int(np.argmax(spiral[:, 2] >= sp.altitude_m - 1e-6))
    gradient = float(spiral[top, 2] - spiral[0, 2]) / max(
        float(np.sum(np.hypot(*np.diff(spiral[: top + 1, :2], axis=0).T))), 1e-6
    )
    geo = _geometry(st, cand, sp.flown_radius_m, speed, speed / max(gradient, 1e-9))
    m = _measure_spiral(st, cand, geo, sp.radius_m, sp.flown_radius_m)
    entries: list[CheckEntry] = [
        entry("takeoff", 0, "takeoff_threat_clearance", c, v.threat_margin_m, j)
        for j, c in enumerate(m.threat_clearance_m)
    ]
    entries.extend(
        entry("takeoff", 0, "takeoff_zone_clearance", c, v.threat_margin_m, z)
        for z, c in enumerate(m.zone_clearance_m)
        if math.isfinite(c)
    )
    entries.append(entry("takeoff", 0, "takeoff_climb_clearance", m.climb_clearance_m, 0.0))
    entries.append(entry("takeoff", 0, "takeoff_spiral_clearance", m.spiral_clearance_m, 0.0))
    entries.append(entry("takeoff", 0, "takeoff_agl_min", m.exit_agl_min_m, v.planned_agl_m))
    return entries

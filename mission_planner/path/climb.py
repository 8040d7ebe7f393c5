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
from mission_planner.errors import ScenarioError
from mission_planner.firmware import profile_of
from mission_planner.path.ending import loiter_radii
from mission_planner.path.fillet import as_polyline
from mission_planner.path.flyable import CheckEntry, CheckReport, entry
from mission_planner.path.takeoff import (
    CLIMB_CLEARANCE_FRACTION,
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
    climb_directions_deg,
    plan_climb_out,
    polyline_zones_clearance_m,
)
from mission_planner.path.wind import climb_track, crosswind_allowed, takeoff_wind
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import LOITER_RADIUS_FACTOR

FloatArray = NDArray[np.float64]

MIN_ENTRY_HEIGHT_M = 30.0
"""No spiral is entered lower above home than this (ArduPlane's TKOFF_ALT is 50 m by
default): below it the wings are held near level, and the ground is near."""

RATE_FRACTION = 0.9
"""The spiral is planned at this fraction of the firmware's loiter climb rate: TECS follows
its reference with a lag (PX4's model climbed at 2.95 to 3.0 m/s over 30 s windows on a
3.0 m/s FW_T_CLMB_R_SP, ArduPlane's at 4.87 to 4.91 m/s on a 5 m/s TECS_CLMB_MAX)."""

EXIT_MARGIN_CAP_DEG = 30.0  # an early exit checked no farther round than this
LENGTH_TOL_M = 1e-6

LEAD_IN_RADII = 2.0
"""The spiral is left on a tangent that runs into the first waypoint along the first leg
(or within ARRIVAL_ANGLES_DEG of it), at least this many flown radii before the waypoint:
room for the firmware, which leaves up to EXIT_MARGIN_CAP_DEG early, to settle on the
line before the first leg begins."""

ARRIVAL_ANGLES_DEG = (0.0, 5.0, -5.0, 10.0, -10.0, 15.0, -15.0, 20.0, -20.0, 30.0, -30.0,
                      45.0, -45.0, 60.0, -60.0, 90.0, -90.0)  # fmt: skip
"""The angles off the first leg the exit line may run into the first waypoint at, in the
order tried: along the leg first; the turn there onto the leg is checked against
vehicle.max_turn_deg (`takeoff_arrival_turn`), as every corner of the path is."""

CAPTURE_FRACTION = 0.98
"""NAV_TAKEOFF is planned so that its latest completion (the planned climb plus the roll
allowance) is inside the circle, no farther from its centre than this fraction of the
flown radius: the firmware's loiter then spirals out onto the circle instead of
capturing it from outside and overshooting. An earlier completion is on the runway line
before that, flying into the circle: captured from outside, no farther from the centre
than where it completed. The check covers both (`takeoff_capture_distance`, the disc and
the cylinder to the farthest of them)."""

CAPTURE_OFFSETS = (0.94, 0.92, 0.9)
"""The runway line passes the centre at one of these fractions of the flown radius, so
that the aircraft completing NAV_TAKEOFF inside the circle flies along it, not across it:
from near the centre the firmware's loiter law turns out at full bank and flies out
radially, overshooting the circle (the ArduPlane model, from 37 m off the centre of a
440 m circle, swung out to 585 m)."""

EARLY_COMPLETION_FRACTION = 0.5
"""An aircraft that climbs at twice the planned gradient and has no ground roll completes
NAV_TAKEOFF at this fraction of the planned climb."""

ROLL_ALLOWANCE_V2_G = 2.0
"""How much later than planned NAV_TAKEOFF may complete, in units of V_cruise^2 / g: the
straight climb is planned from home at its gradient, without the ground roll and the
rotation (V_lof^2 / 2a, some 0.85 V^2/g at V_lof 0.65 V and a g/4 roll) or a climb
shallower than planned. Measured: the c172p at 45 m/s completed 160 m (paper) to 250 m
(valley) late; this allows 413 m."""

CAPTURE_OVERSHOOT_FRACTION = 0.15
"""How far beyond the flown radius, as a fraction of it, the capture is checked to swing
(the cylinder checked reaches (1 + this) x the flown radius): the PX4 model, completing
NAV_TAKEOFF inside the paper's 440 m circle, swung out to 488 m (1.11); the ArduPlane
model no farther than where it completed."""


@dataclass(frozen=True)
class _Candidate:
    heading_deg: float
    course_deg: float  # the straight climb's track over the ground in the expected wind
    clockwise: bool
    height_m: float  # the take-off height above home
    center: FloatArray  # (2,)
    end: FloatArray  # (3,) where NAV_TAKEOFF completes as planned, inside the flown circle
    arrival_deg: float = 0.0  # the exit line's angle off the first leg, at the first waypoint


def roll_allowance_m(scenario: Scenario) -> float:
    """How much later than planned along the runway NAV_TAKEOFF may complete."""
    v = scenario.vehicle.cruise_speed_m_s
    return ROLL_ALLOWANCE_V2_G * v * v / 9.80665


def completion_span_m(scenario: Scenario, length_m: float) -> tuple[float, float]:
    """Where along the runway NAV_TAKEOFF may complete, for a climb planned `length_m`
    long: from EARLY_COMPLETION_FRACTION of it to it plus `roll_allowance_m`."""
    return EARLY_COMPLETION_FRACTION * length_m, length_m + roll_allowance_m(scenario)


def plan_takeoff(scenario: Scenario, waypoints_enu_m: ArrayLike) -> ClimbOut | None:
    """The take-off the mission flies, None without one: the straight climb-out
    (`takeoff.plan_climb_out`) when it is no longer than mission.takeoff.max_straight_climb_m
    and passes its check; else a spiral climb (`plan_spiral`) if one fits, unless it takes
    off downwind where the straight one need not and passes its check; else the straight
    one, noted, which `check_takeoff` fails unless it is only long."""
    straight = plan_climb_out(scenario, waypoints_enu_m)
    if straight is None:
        return None
    limit = scenario.mission.takeoff.straight_climb_limit_m
    long = straight.takeoff_length_m > limit + LENGTH_TOL_M
    if not long and check_climb_out(straight, scenario).passed:
        return straight
    spiral = plan_spiral(scenario, waypoints_enu_m, straight)
    if spiral is not None and not _downwind_for_nothing(scenario, spiral, straight):
        return spiral
    why = (
        f"longer than mission.takeoff.max_straight_climb_m ({limit:g} m)"
        if long
        else "not clear of every threat, zone and the terrain"
    )
    if spiral is None:
        rest = "and no spiral climb near home fits"
    else:
        tail = -takeoff_wind(scenario).components(spiral.heading_deg)[0]
        rest = (
            f"and the spiral climbs near home take off downwind ({tail:.1f} m/s of tailwind "
            f"on {spiral.heading_deg:03.0f}°), where this one need not"
        )
    note = f"{straight.note}; the straight climb-out is {why}, {rest}"
    return ClimbOut(**{**straight.__dict__, "note": note})


def _downwind_for_nothing(scenario: Scenario, spiral: ClimbOut, straight: ClimbOut) -> bool:
    """Whether the spiral takes off with a tailwind where the straight climb-out, whose
    runway has none, passes its check (under the default straight-climb limit, a long
    straight climb is a note): operators do not take off downwind when they need not."""
    wind = takeoff_wind(scenario)
    if wind.calm or wind.components(spiral.heading_deg)[0] >= 0.0:
        return False
    if wind.components(straight.heading_deg)[0] < 0.0:
        return False
    return check_takeoff(straight, scenario).passed


def _length_range(
    scenario: Scenario, straight: ClimbOut, target_m: float, tan: float
) -> tuple[float, float]:
    """The planned straight climbs a spiral may follow (horizontal, m) at the gradient
    over the ground `tan`: to at least MIN_ENTRY_HEIGHT_M above home (or the highest
    allowed, when lower), to at most the height whose climb fits
    mission.takeoff.max_straight_climb_m, NAV_TAKEOFF's and the first waypoint's."""
    home_z = scenario.frame.home.altitude_m
    top = min(
        straight.takeoff_altitude_m - home_z,
        scenario.mission.takeoff.straight_climb_limit_m * tan,
        target_m - home_z,
    )
    return min(MIN_ENTRY_HEIGHT_M, top) / tan, top / tan


def _lines(
    first: FloatArray, leg: FloatArray, flown_m: float
) -> list[tuple[float, bool, FloatArray, FloatArray]]:
    """(arrival angle, clockwise, p, u) for each of ARRIVAL_ANGLES_DEG and each turn: the
    circles whose tangent runs into the first waypoint at that angle off the first leg,
    with direction u, have their centres at p - d u, d the lead from the tangent point."""
    out = []
    heading = math.degrees(math.atan2(leg[0], leg[1]))
    for arrival in ARRIVAL_ANGLES_DEG:
        u = _unit(heading + arrival)
        for clockwise in (True, False):
            normal = np.array([u[1], -u[0]]) if clockwise else np.array([-u[1], u[0]])
            out.append((arrival, clockwise, first + flown_m * normal, u))
    return out


def _candidates(st: _Setting, straight: ClimbOut, flown_m: float) -> list[_Candidate]:
    """For each circle family of `_lines`, each take-off heading (the runway's, else every
    HEADING_STEP_DEG) and each of CAPTURE_OFFSETS: the circle, LEAD_IN_RADII flown radii
    or more before the first waypoint, whose centre the runway line passes at that
    fraction of the flown radius on the side the circle turns to, with the planned climb
    whose latest completion (`completion_span_m`) is where the line passes nearest the
    centre, when that climb is within the limits and its latest completions (in the
    directions the climb may hold, `takeoff.climb_directions_deg`) within CAPTURE_FRACTION
    of the flown radius of the centre: an earlier one is on the runway line before it,
    flying into the circle."""
    scenario = st.scenario
    spec = scenario.mission.takeoff
    headings = (
        [spec.heading_deg]
        if spec.heading_deg is not None
        else list(np.arange(0.0, 360.0, HEADING_STEP_DEG))
    )
    late = roll_allowance_m(scenario)
    tracks = {}
    for heading in headings:
        if not crosswind_allowed(scenario, float(heading)):
            continue
        try:
            track = climb_track(scenario, float(heading), straight.climb_deg)
        except ScenarioError:
            continue  # a headwind it cannot climb out against
        tan = math.tan(math.radians(track.ground_climb_deg))
        directions = climb_directions_deg(scenario, float(heading), straight.climb_deg)
        span = _length_range(scenario, straight, float(st.first[2]), tan)
        tracks[float(heading)] = (track, tan, directions, span)
    out = []
    for arrival, clockwise, p, u in _lines(st.first[:2], st.leg, flown_m):
        for heading, (track, tan, directions, (lo_len, hi_len)) in tracks.items():
            w = _unit(track.course_deg)
            side = np.array([w[1], -w[0]]) if clockwise else np.array([-w[1], w[0]])
            rate = float(u @ side)
            if abs(rate) < 1e-6:
                continue  # parallel: no lead gives another offset
            for fraction in CAPTURE_OFFSETS:
                lead = (float(p @ side) - fraction * flown_m) / rate
                centre = p - lead * u
                length = float(centre @ w) - late
                if lead < LEAD_IN_RADII * flown_m or not lo_len <= length <= hi_len:
                    continue
                lates = [(length + late) * _unit(d) for d in directions]
                if max(float(np.hypot(*(q - centre))) for q in lates) > CAPTURE_FRACTION * flown_m:
                    continue
                end = np.array([*(length * w), st.home[2] + length * tan])
                out.append(_Candidate(heading, track.course_deg, clockwise, length * tan, centre,
                                      end, arrival))  # fmt: skip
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
    a0 = _angle(cand.center, cand.end[:2])
    return spiral_track(
        cand.center, flown_m, cand.clockwise, a0, (float(cand.end[2]), float(st.first[2])),
        rate_m_s / speed_m_s, st.first[:2], st.spacing_m,
    )  # fmt: skip


def spiral_track(
    center: FloatArray, flown_m: float, clockwise: bool, a0: float,
    altitudes_m: tuple[float, float], gradient: float, target: FloatArray, spacing_m: float,
) -> _Geometry:  # fmt: skip
    """A spiral as flown, climbing or descending (the take-off's and the land ending's):
    from angle `a0` at the first of `altitudes_m` to the second at `gradient` (height per
    metre flown), on round the circle to the tangent towards `target`, and one more turn
    there: an aircraft that climbs (or sinks) faster, or enters the circle late, reaches
    its altitude past the exit and circles once more before it is lined up (the flights
    do)."""
    z0, z1 = altitudes_m
    turned = abs(z1 - z0) / max(gradient, 1e-9) / flown_m
    a_exit = _exit_angle(center, flown_m, clockwise, target)
    to_exit = ((a0 - a_exit) if clockwise else (a_exit - a0)) - turned
    sweep = turned + to_exit % (2 * math.pi) + 2 * math.pi
    track = _arc(center, flown_m, a0, sweep, clockwise, spacing_m)
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(track, axis=0).T))))
    z = (np.minimum if z1 >= z0 else np.maximum)(z0 + math.copysign(gradient, z1 - z0) * s, z1)
    angles = a0 - (1 if clockwise else -1) * sweep * np.linspace(0.0, 1.0, len(track))
    margin = math.radians(EXIT_MARGIN_CAP_DEG)
    early = a_exit + (margin if clockwise else -margin)
    return _Geometry(
        spiral=np.column_stack((track, z)),
        angles=angles,
        exit=track[-1],
        early_exit=center + flown_m * np.array([math.cos(early), math.sin(early)]),
        turns=turned / (2 * math.pi),
    )


@dataclass(frozen=True, kw_only=True)
class _Measured:
    threat_clearance_m: tuple[float, ...]
    zone_clearance_m: tuple[float, ...]
    climb_clearance_m: float  # the straight climbs, less the climb's requirement
    spiral_clearance_m: float  # the rising profile above the annulus, less its requirement
    exit_agl_min_m: float
    capture_m: float  # the farthest NAV_TAKEOFF may complete from the centre
    flown_radius_m: float
    arrival_turn_deg: float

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
            self.flown_radius_m - self.capture_m,
            v.max_turn_deg - self.arrival_turn_deg,
        )


def annulus_ground(st: _Setting, center: FloatArray, angles: FloatArray, inner_m: float,
                    outer_m: float) -> FloatArray:  # fmt: skip
    """The highest ground across the annulus at each angle."""
    radii = np.linspace(inner_m, outer_m, max(2, math.ceil((outer_m - inner_m) / st.spacing_m) + 1))
    ground = np.full(len(angles), -np.inf)
    for r in radii:
        x = center[0] + r * np.cos(angles)
        y = center[1] + r * np.sin(angles)
        ground = np.maximum(ground, st.terrain(x, y))
    return ground


def _completions(st: _Setting, cand: _Candidate) -> FloatArray:
    """Where NAV_TAKEOFF may complete (K, 2): along the runway over `completion_span_m`,
    in each of the directions the climb may hold (`takeoff.climb_directions_deg`), one
    run of points per direction."""
    lo, hi = completion_span_m(st.scenario, float(np.hypot(*cand.end[:2])))
    s = np.linspace(lo, hi, max(2, math.ceil((hi - lo) / st.spacing_m) + 1))
    return np.concatenate([
        s[:, None] * _unit(d)[None, :] for d in _directions(st, cand)
    ])  # fmt: skip


def _directions(st: _Setting, cand: _Candidate) -> tuple[float, ...]:
    return climb_directions_deg(st.scenario, cand.heading_deg, st.climb_deg)


def _capture_region(
    st: _Setting, cand: _Candidate, completions: FloatArray, radius_m: float
) -> tuple[FloatArray, FloatArray, float]:
    """Where the capture may fly: the convex hull of the points NAV_TAKEOFF may complete
    at and the circle of `radius_m`; (its boundary (K, 3) at the entry altitude, each
    threat's clearance from the whole region (negative: they overlap, a threat inside
    included), its least height above the ground at the entry altitude less the climb's
    requirement there)."""
    import shapely

    a = np.linspace(0.0, 2 * math.pi, 73)
    ring = cand.center + radius_m * np.column_stack((np.cos(a), np.sin(a)))
    hull = shapely.convex_hull(shapely.multipoints(np.concatenate((completions, ring))))
    boundary = np.asarray(shapely.get_coordinates(shapely.get_exterior_ring(hull)))
    z = float(cand.end[2])
    edge = np.column_stack((boundary, np.full(len(boundary), z)))
    threat = (
        shapely.distance(hull, shapely.points(st.centers)) - st.radii
        if len(st.radii)
        else np.zeros(0)
    )
    lo, hi = boundary.min(axis=0), boundary.max(axis=0)
    n = [max(2, math.ceil((hi[k] - lo[k]) / st.spacing_m) + 1) for k in (0, 1)]
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n[0]), np.linspace(lo[1], hi[1], n[1]))
    inside = shapely.contains_xy(hull, gx.ravel(), gy.ravel())
    ground = st.terrain(gx.ravel()[inside], gy.ravel()[inside]) if inside.any() else np.zeros(1)
    height = z - st.home[2]
    need = min(st.scenario.vehicle.planned_agl_m, CLIMB_CLEARANCE_FRACTION * height)
    return edge, np.asarray(threat, dtype=float), float(z - np.max(ground) - need)


def exit_lines(geo: _Geometry, target: FloatArray, spacing_m: float) -> list[FloatArray]:
    """A spiral's exit lines into `target` (3,), at its altitude: from the tangent point and
    from an exit EXIT_MARGIN_CAP_DEG early."""
    return [_line(np.array([*p, target[2]]), target, spacing_m) for p in (geo.exit, geo.early_exit)]


def tracks_clearance(
    st: _Setting, tracks: list[FloatArray], threat: FloatArray
) -> tuple[FloatArray, list[float]]:
    """Each threat's least clearance over `tracks` (and `threat`, already measured), and
    each zone's (inf: out of its band)."""
    zone = [math.inf] * len(st.zones)
    for track in tracks:
        if len(st.radii):
            threat = np.minimum(threat, _threat_clearance(st, track))
        for k, c in enumerate(polyline_zones_clearance_m(track, st.zones)):
            zone[k] = min(zone[k], c)
    return threat, zone


def _measure_spiral(
    st: _Setting, cand: _Candidate, geo: _Geometry, radius_m: float, flown_m: float
) -> _Measured:
    """The candidate as flown: the straight climbs to where NAV_TAKEOFF may complete last
    (in each direction it may hold, `takeoff.climb_directions_deg`); the region the capture may fly
    through (`_capture_region`: from wherever NAV_TAKEOFF completes onto the circle, to
    CAPTURE_OVERSHOOT_FRACTION beyond the flown radius) at the entry altitude; the
    cylinder from the nearest the take-off may complete to the centre (or the exported
    radius) out to that, over the heights the spiral climbs through, and the terrain
    under the rising profile across it; the exit lines from the tangent point and from
    an early exit."""
    home = st.home
    late = float(np.hypot(*cand.end[:2])) + roll_allowance_m(st.scenario)
    directions = _directions(st, cand)
    climbs = [
        _line(home, np.array([*(late * _unit(d)), cand.end[2]]), st.spacing_m) for d in directions
    ]
    completions = _completions(st, cand)
    reach = np.hypot(*(completions - cand.center).T)
    run = len(reach) // len(directions)  # the latest completion ends each direction's run
    late_index = np.arange(len(reach)) % run == run - 1
    cover = (1.0 + CAPTURE_OVERSHOOT_FRACTION) * flown_m
    inner_m = min(radius_m, float(reach.min()))
    rings = []
    for r in (inner_m, radius_m, cover):
        ring = geo.spiral.copy()
        ring[:, :2] = cand.center + (ring[:, :2] - cand.center) * (r / flown_m)
        rings.append(ring)
    exits = exit_lines(geo, st.first, st.spacing_m)
    edge, threat, capture_clearance = _capture_region(st, cand, completions, cover)
    threat, zone = tracks_clearance(st, [*climbs, geo.spiral, *rings, edge, *exits], threat)
    ground = annulus_ground(st, cand.center, geo.angles, inner_m, cover)
    height = geo.spiral[:, 2] - home[2]
    need = np.minimum(st.scenario.vehicle.planned_agl_m, CLIMB_CLEARANCE_FRACTION * height)
    exit_agl = min(float(np.min(e[:, 2] - st.terrain(e[:, 0], e[:, 1]))) for e in exits)
    return _Measured(
        threat_clearance_m=tuple(float(c) for c in threat),
        zone_clearance_m=tuple(zone),
        climb_clearance_m=min(_climb_clearance(st, c) for c in climbs),
        spiral_clearance_m=min(float(np.min(geo.spiral[:, 2] - ground - need)), capture_clearance),
        exit_agl_min_m=exit_agl,
        capture_m=float(reach[late_index].max()),
        flown_radius_m=flown_m,
        arrival_turn_deg=abs(cand.arrival_deg),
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


def spiral_radii(scenario: Scenario, waypoints: FloatArray, top_m: float) -> tuple[float, float]:
    """A spiral's exported radius (LOITER_RADIUS_FACTOR x R_min, whole metres) and the
    radius it is flown at its top `top_m` (AMSL), at the mission's speed
    (`ending.loiter_radii`): the take-off's and the descent's."""
    radius = float(round(LOITER_RADIUS_FACTOR * scenario.vehicle.turn_radius_min_m))
    eas = eas_from_tas(scenario.vehicle.cruise_speed_m_s, float(waypoints[:, 2].mean()))
    flown = loiter_radii(scenario, radius, top_m, airspeed_eas_m_s=eas)
    return radius, max(radius, flown.flown_m)


def plan_spiral(
    scenario: Scenario, waypoints_enu_m: ArrayLike, straight: ClimbOut
) -> ClimbOut | None:
    """The spiral climb-out: of the candidates (`_candidates`), those whose exit runs
    along the first leg first, then the nearest to home, the first clear of every threat
    and zone by the margin and of the terrain; None when none is."""
    p = as_polyline(waypoints_enu_m)
    radius, flown = spiral_radii(scenario, p, float(p[0, 2]))
    st = _setting(scenario, p[0], p[1, :2] - p[0, :2], 1.0, straight.climb_deg)
    rate = spiral_rate_m_s(scenario, straight.climb_deg)
    speed = tas_from_eas(
        eas_from_tas(scenario.vehicle.cruise_speed_m_s, float(p[:, 2].mean())), float(p[0, 2])
    )
    candidates = _candidates(st, straight, flown)
    wind = takeoff_wind(scenario)  # into the wind first, as operators take off

    def order(c: _Candidate) -> tuple[float, float, float, float]:
        into = wind.choice_off_wind_deg(c.heading_deg)
        return (into, abs(c.arrival_deg), float(np.hypot(*c.center)), -c.height_m)

    candidates.sort(key=order)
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
    wind = takeoff_wind(st.scenario)
    note = (
        "given by the scenario: mission.takeoff.heading_deg"
        if not chosen
        else "chosen: the spiral climb nearest home clear of every threat, zone and the terrain"
        if wind.calm
        else f"chosen: the spiral climb nearest into the {wind.speed_m_s:.1f} m/s wind from "
        f"{wind.from_deg:03.0f}° clear of every threat, zone and the terrain"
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
        arrival_turn_deg=abs(cand.arrival_deg),
        note=note,
        spiral=spiral,
        course_deg=cand.course_deg,
        ground_climb_deg=math.degrees(math.atan2(float(cand.end[2] - st.home[2]), length)),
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
    spec = scenario.mission.takeoff
    # The scenario's own limit is a check, the default one a note: a straight climb-out
    # that clears everything, where no spiral fits, is flown rather than refused.
    length = entry(
        "takeoff", 0, "takeoff_straight_length", climb_out.takeoff_length_m,
        spec.straight_climb_limit_m,
        severity="note" if spec.max_straight_climb_m is None else "check",
    )  # fmt: skip
    ends = (length, *_crosswind_entries(climb_out, scenario))
    if climb_out.spiral is None:
        return check_climb_out(climb_out, scenario) + CheckReport(entries=ends)
    return CheckReport(entries=(*_spiral_entries(climb_out, scenario), *ends))


def _crosswind_entries(climb_out: ClimbOut, scenario: Scenario) -> tuple[CheckEntry, ...]:
    """The expected wind's crosswind on the runway against mission.takeoff.max_crosswind_m_s
    (none without the field)."""
    limit = scenario.mission.takeoff.max_crosswind_m_s
    if limit is None:
        return ()
    cross = abs(takeoff_wind(scenario).components(climb_out.heading_deg)[1])
    return (entry("takeoff", 0, "takeoff_crosswind", cross, limit),)


def _spiral_entries(climb_out: ClimbOut, scenario: Scenario) -> list[CheckEntry]:
    sp = climb_out.spiral
    assert sp is not None
    v = scenario.vehicle
    first = np.asarray(climb_out.points_m[-1], dtype=float)
    st = _setting(scenario, first, np.ones(2), 1.0, climb_out.climb_deg)
    cand = _Candidate(
        heading_deg=climb_out.heading_deg,
        course_deg=climb_out.track_deg,
        clockwise=sp.clockwise,
        height_m=sp.entry_altitude_m - st.home[2],
        center=np.asarray(sp.center_m, dtype=float),
        end=np.asarray(climb_out.takeoff_end_m, dtype=float),
        arrival_deg=climb_out.arrival_turn_deg,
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
    entries.append(entry("takeoff", 0, "takeoff_capture_distance", m.capture_m, m.flown_radius_m))
    entries.append(entry("takeoff", 0, "takeoff_arrival_turn", m.arrival_turn_deg, v.max_turn_deg))
    return entries

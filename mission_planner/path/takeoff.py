"""The take-off and climb-out: from home on the ground, along the runway heading, to the
take-off altitude, then the turn and the straight line to the first waypoint, as ArduPlane
flies NAV_TAKEOFF and the leg after it. Planned (the heading chosen when the scenario gives
no runway) and checked against the threats, the zones and the terrain like the rest of the
path."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.errors import ScenarioError
from mission_planner.geometry import point_segment_distance
from mission_planner.limits import MAX_EARLY_TURNS, MAX_TERRAIN_SAMPLES
from mission_planner.path.fillet import as_polyline
from mission_planner.path.flyable import (
    CheckEntry,
    CheckReport,
    entry,
    terrain_sample_spacing_m,
    threats_m,
)
from mission_planner.path.wind import TakeoffWind, climb_track, crosswind_allowed, takeoff_wind
from mission_planner.world.scenario import Scenario
from mission_planner.world.terrain import Terrain
from mission_planner.world.zones import LocalZone, in_band, scenario_zones, segment_clearance_m

FloatArray = NDArray[np.float64]

HEADING_STEP_DEG = 5.0
"""Headings searched when the scenario gives no runway."""

CLIMB_CLEARANCE_FRACTION = 0.5
"""During the climb the aircraft must clear the ground by this fraction of its height above
home, until that reaches vehicle.min_agl_m (at twice min_agl_m above home): the ground may
rise under the climb at up to half its gradient. (PANS-OPS departures keep a clearance
that grows with distance too: 0.8 % under a 3.3 % climb, a quarter of the height.)"""

COURSE_ERROR_DEG = 0.55
"""How far off the runway heading the firmware may hold its climb: ArduPlane locks the
take-off course from the GPS ground course during the roll and holds the heading there;
its 4.7 SITL held its climb 0.55 deg off the runway (docs/flightsim.md, "Calibration
against the firmware"), where our flight model holds 0.1 deg. The check flies the
climb-out on both sides of the runway heading by this much as well."""

EARLY_TURN_STEP = 0.5
"""An aircraft that climbs faster than assumed turns back sooner: the turn and transit are
also checked from every EARLY_TURN_STEP x R_min along the climb, at the take-off altitude."""

SLACK_TOL_M = 1e-6  # rounding (the climb starts on the ground, at no clearance) is no excess

AMBIGUOUS_TURN_DEG = 30.0
"""A first waypoint within this angle of straight behind can be turned to either way (wind
or a small heading error decides): both turns are checked."""


@dataclass(frozen=True, kw_only=True)
class SpiralClimb:
    """The climb to altitude in a loiter near home (NAV_LOITER_TO_ALT) after a short
    straight climb: entered on the circle where NAV_TAKEOFF completes, flown up to the
    first waypoint's altitude and left on the tangent towards it (mission_planner.path.climb
    plans and checks it)."""

    center_m: tuple[float, float]
    radius_m: float  # as exported (the item's)
    flown_radius_m: float  # as the firmware flies it at the top (loiter_radii)
    clockwise: bool
    entry_altitude_m: float  # AMSL, NAV_TAKEOFF's: where the circling starts
    altitude_m: float  # AMSL, the item's: the first waypoint's
    climb_rate_m_s: float  # the climb assumed (the firmware's, no faster than the vehicle's)
    exit_m: tuple[float, float]  # the tangent point on the flown circle towards the start
    turns: float  # climbing turns at the assumed rate


@dataclass(frozen=True, kw_only=True)
class ClimbOut:
    """The planned take-off: the runway heading and the reference path from home.

    Positions are metres east and north of home, altitudes AMSL. `points_m` runs from home
    (on the ground) along the heading at `climb_deg` to `takeoff_end_m`, then turns at the
    vehicle's R_min towards the first waypoint and flies straight to it (altitude linear
    from the take-off altitude to the waypoint's over the turn and the straight).
    """

    heading_deg: float  # the runway heading, degrees clockwise from north
    chosen: bool  # True: the planner chose it; False: the scenario gave it
    climb_deg: float  # the climb gradient assumed
    home_m: tuple[float, float, float]  # x, y and the ground's altitude
    takeoff_altitude_m: float  # AMSL, where NAV_TAKEOFF completes
    takeoff_end_m: tuple[float, float, float]
    points_m: FloatArray  # (N, 3), at most the sample spacing apart
    climb_samples: int  # points_m[:climb_samples] is the climb, home to takeoff_end_m
    turn_left: bool  # the reference turn's direction
    takeoff_length_m: float  # horizontal, home to the end of the climb
    transit_length_m: float  # horizontal, the turn and the straight to the first waypoint
    arrival_turn_deg: float  # the turn at the first waypoint, onto the first planned leg
    note: str  # why this heading
    spiral: SpiralClimb | None = None  # the climb in a loiter near home, after the straight
    course_deg: float | None = None  # the climb's track over the ground (None: the heading)
    ground_climb_deg: float | None = None  # its gradient over the ground (None: climb_deg)

    @property
    def length_m(self) -> float:
        """Horizontal distance from home to the first waypoint."""
        return self.takeoff_length_m + self.transit_length_m

    @property
    def track_deg(self) -> float:
        """The straight climb's direction over the ground: `course_deg`, else the heading."""
        return self.heading_deg if self.course_deg is None else self.course_deg

    @property
    def drift_note(self) -> str:
        """How the expected wind moves the climb over the ground ("" in calm air)."""
        course = self.track_deg
        drift = (course - self.heading_deg + 180.0) % 360.0 - 180.0
        parts = []
        if abs(drift) >= 0.05:
            parts.append(f"drifting to {course:03.0f}° over the ground")
        if self.ground_climb_deg is not None and self.ground_climb_deg < self.climb_deg - 1e-3:
            parts.append(f"{self.ground_climb_deg:.2f}° over the ground")
        return f" ({', '.join(parts)})" if parts else ""

    def describe(self) -> str:
        if self.spiral is not None:
            sp = self.spiral
            return (
                f"take off on heading {self.heading_deg:03.0f}° ({self.note}); climb "
                f"{self.takeoff_length_m / 1000:.1f} km at {self.climb_deg:g}°{self.drift_note} "
                f"to {self.takeoff_altitude_m:.0f} m, then spiral up "
                f"{'clockwise' if sp.clockwise else 'anticlockwise'} round a {sp.radius_m:.0f} m "
                f"loiter (flown at {sp.flown_radius_m:.0f} m) "
                f"{math.hypot(*sp.center_m) / 1000:.1f} km from home to {sp.altitude_m:.0f} m "
                f"({sp.turns:.1f} turns at {sp.climb_rate_m_s:.1f} m/s), then "
                f"{math.hypot(*np.subtract(self.points_m[-1, :2], sp.exit_m)) / 1000:.1f} km to "
                "the first waypoint"
            )
        return (
            f"take off on heading {self.heading_deg:03.0f}° ({self.note}); climb "
            f"{self.takeoff_length_m / 1000:.1f} km at {self.climb_deg:g}°{self.drift_note} "
            f"to {self.takeoff_altitude_m:.0f} m, then {self.transit_length_m / 1000:.1f} km "
            f"to the first waypoint"
        )


def takeoff_height_m(scenario: Scenario, waypoints_enu_m: ArrayLike) -> float:
    """NAV_TAKEOFF's altitude above home: mission.takeoff.altitude_m, else the start's."""
    p = as_polyline(waypoints_enu_m)
    home_z = scenario.frame.home.altitude_m
    height = scenario.mission.takeoff.altitude_m or float(p[0, 2]) - home_z
    if height <= 0:
        raise ScenarioError(
            f"the start is not above home ({height:g} m): give the take-off height",
            path=scenario.source or "<scenario>",
            field="mission.takeoff.altitude_m",
        )
    return float(height)


def _unit(heading_deg: float) -> FloatArray:
    a = math.radians(heading_deg)
    return np.array([math.sin(a), math.cos(a)])


def _line(a: FloatArray, b: FloatArray, spacing_m: float) -> FloatArray:
    """Points from a to b (any dimension), both included, at most spacing_m apart
    horizontally."""
    n = max(1, math.ceil(float(np.hypot(*(b[:2] - a[:2]))) / spacing_m))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return np.asarray(a + t * (b - a), dtype=float)


def _turn_to(
    start: FloatArray, heading_deg: float, target: FloatArray, radius_m: float, left: bool,
    spacing_m: float,
) -> FloatArray:  # fmt: skip
    """The horizontal track from `start` on `heading_deg`: a turn of `radius_m` (left or
    right) until the target is dead ahead, then straight to it; (K, 2), starting at
    `start`. A target inside the turn's circle is reached by flying straight on until it
    is not (an aircraft cannot turn tighter)."""
    u = _unit(heading_deg)
    normal = np.array([-u[1], u[0]]) if left else np.array([u[1], -u[0]])
    prefix = start[None, :]
    w = start + radius_m * normal - target
    if float(w @ w) < radius_m**2 * (1 + 1e-9):
        along = -float(w @ u) + math.sqrt(max(0.0, float(w @ u) ** 2 - float(w @ w) + radius_m**2))
        along += 1.0  # off the circle's edge, so the tangent exists
        prefix = _line(start, start + along * u, spacing_m)[:-1]
        start = start + along * u
    center = start + radius_m * normal
    d = float(np.hypot(*(target - center)))
    beta = math.acos(min(1.0, radius_m / d))
    phi = math.atan2(target[1] - center[1], target[0] - center[0])
    a0 = math.atan2(start[1] - center[1], start[0] - center[0])
    a1 = phi - beta if left else phi + beta
    sweep = (a1 - a0) % (2 * math.pi) if left else (a0 - a1) % (2 * math.pi)
    if sweep > 2 * math.pi - 1e-9:
        sweep = 0.0
    n = max(1, math.ceil(radius_m * sweep / spacing_m))
    angles = a0 + (1 if left else -1) * sweep * np.linspace(0.0, 1.0, n + 1)
    arc = center + radius_m * np.column_stack((np.cos(angles), np.sin(angles)))
    straight = _line(arc[-1], target, spacing_m)
    return np.concatenate((prefix, arc, straight[1:]))


def _sides(start: FloatArray, heading_deg: float, target: FloatArray) -> tuple[bool, ...]:
    """The turn directions the aircraft may take: towards the side the target is on, or
    either when it is nearly straight behind."""
    u = _unit(heading_deg)
    to = target - start
    bearing = math.degrees(math.atan2(u[0] * to[1] - u[1] * to[0], float(u @ to)))
    if abs(bearing) >= 180.0 - AMBIGUOUS_TURN_DEG:
        return (True, False)
    return (bearing >= 0,)


def polyline_zone_clearance_m(points_m: ArrayLike, zone: LocalZone) -> float:
    """A polyline's (N, 3) clearance from a zone, `zones.segment_clearance_m` taken over
    the segments whose altitude range meets the zone's band: the least distance when all
    of them clear it, else minus the length of the polyline inside a keep-out zone (or
    outside an inclusion zone); inf when no segment is in the band."""
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    active = in_band(zone.spec, p[:-1, 2], p[1:, 2])
    if not active.any():
        return math.inf
    a, b = p[:-1][active], p[1:][active]
    if zone.spec.kind != "inclusion":
        # Exactly the same answer from fewer segments (1,000 zones are measured against
        # every candidate loiter): the one inside the zone, and the nearest, are among
        # those whose box is no farther from the zone's box than some segment's end is
        # from a point of the zone's boundary (a vertex, or a circle's edge).
        box = zone.box_m
        lo, hi = np.minimum(a[:, :2], b[:, :2]), np.maximum(a[:, :2], b[:, :2])
        gap = np.hypot(*np.maximum(np.maximum(box[:2] - hi, lo - box[2:]), 0.0).T)
        if zone.center_m is not None and zone.radius_m is not None:
            reach = np.abs(np.hypot(*(a[:, :2] - zone.center_m).T) - zone.radius_m)
        else:
            reach = np.hypot(*(a[:, :2] - zone.vertices_m[0]).T)
        near = gap <= float(reach.min())
        a, b = a[near], b[near]
    clearance = segment_clearance_m(zone, a, b)
    inside = clearance[clearance < 0]
    return float(inside.sum()) if inside.size else float(clearance.min())


def polyline_zones_clearance_m(points_m: ArrayLike, zones: Sequence[LocalZone]) -> list[float]:
    """`polyline_zone_clearance_m` for each of the zones: the keep-out zones whose band
    holds the whole polyline (every segment measured) and which it stays clear of, by
    their distance, measured against all the zones in one GEOS call (a file's 1,000
    zones against each candidate loiter and climb-out); the others one by one."""
    import shapely

    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    if not zones or len(p) < 2:
        return [polyline_zone_clearance_m(p, zone) for zone in zones]
    line = shapely.linestrings(p[:, :2])
    z_lo, z_hi = float(p[:, 2].min()), float(p[:, 2].max())
    polygons = [k for k, z in enumerate(zones) if z.center_m is None]
    circles = [k for k, z in enumerate(zones) if z.center_m is not None]
    clear = np.full(len(zones), -math.inf)  # -inf: measure it one by one
    if polygons:
        shapes = np.array([zones[k].shape for k in polygons])
        apart = ~shapely.intersects(shapes, line)  # the prepared shapes first
        clear[np.array(polygons)[apart]] = shapely.distance(shapes[apart], line)
    if circles:
        centres = shapely.points(np.array([zones[k].center_m for k in circles]))
        radii = np.array([zones[k].radius_m for k in circles], dtype=float)
        reach = shapely.distance(line, centres) - radii
        clear[np.array(circles)[reach > 0]] = reach[reach > 0]
    return [
        float(clear[k])
        if clear[k] > 0
        and zone.spec.kind != "inclusion"
        and zone.spec.band_m[0] <= z_lo
        and z_hi <= zone.spec.band_m[1]
        else polyline_zone_clearance_m(p, zone)
        for k, zone in enumerate(zones)
    ]


def _with_altitude(track: FloatArray, z0: float, z1: float) -> FloatArray:
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(track, axis=0).T))))
    z = z0 + (z1 - z0) * s / (s[-1] or 1.0)
    return np.column_stack((track, z))


@dataclass(frozen=True)
class _Setting:
    """What every candidate climb-out of one plan shares."""

    scenario: Scenario
    terrain: Terrain
    spacing_m: float
    home: FloatArray  # (3,)
    first: FloatArray  # (3,) the first waypoint
    leg: FloatArray  # (2,) the first planned leg's direction
    height_m: float
    climb_deg: float
    radius_m: float
    centers: FloatArray
    radii: FloatArray
    zones: tuple[LocalZone, ...]


def _setting(
    scenario: Scenario, first: FloatArray, leg: FloatArray, height_m: float, climb_deg: float
) -> _Setting:
    terrain = Terrain.of(scenario)
    centers, radii = threats_m(scenario)
    return _Setting(
        scenario=scenario,
        terrain=terrain,
        spacing_m=terrain_sample_spacing_m(terrain),
        home=np.array([0.0, 0.0, scenario.frame.home.altitude_m]),
        first=np.asarray(first, dtype=float),
        leg=leg / (np.hypot(*leg) or 1.0),
        height_m=height_m,
        climb_deg=climb_deg,
        radius_m=scenario.vehicle.turn_radius_min_m,
        centers=centers,
        radii=radii,
        zones=scenario_zones(scenario),
    )


def _climb_out(
    st: _Setting,
    heading_deg: float,
    *,
    chosen: bool,
    left: bool | None = None,
    off_deg: float = 0.0,
    calm: bool = False,
) -> ClimbOut:
    """The climb-out on the runway heading `heading_deg`: the climb along its track over
    the ground in the expected wind (`wind.climb_track`; along the heading itself with
    `calm`), turned `off_deg` more, then the turn and the straight to the first waypoint."""
    track = climb_track(st.scenario, heading_deg, st.climb_deg)
    course = (heading_deg if calm else track.course_deg) + off_deg
    u = _unit(course)
    length = st.height_m / math.tan(math.radians(track.ground_climb_deg))
    end = np.array([*(st.home[:2] + length * u), st.home[2] + st.height_m])
    climb = _line(st.home, end, st.spacing_m)
    sides = _sides(end[:2], course, st.first[:2])
    if left is None:
        left = sides[0]
    track_m = _turn_to(end[:2], course, st.first[:2], st.radius_m, left, st.spacing_m)
    transit = _with_altitude(track_m, float(end[2]), float(st.first[2]))
    arrive = track_m[-1] - track_m[-2]
    arrival = math.degrees(
        abs(math.atan2(arrive[0] * st.leg[1] - arrive[1] * st.leg[0], float(arrive @ st.leg)))
    )
    transit_length = float(np.sum(np.hypot(*np.diff(track_m, axis=0).T)))
    return ClimbOut(
        heading_deg=float(heading_deg),
        chosen=chosen,
        climb_deg=float(st.climb_deg),
        home_m=(0.0, 0.0, float(st.home[2])),
        takeoff_altitude_m=float(end[2]),
        takeoff_end_m=(float(end[0]), float(end[1]), float(end[2])),
        points_m=np.concatenate((climb, transit[1:])),
        climb_samples=len(climb),
        turn_left=left,
        takeoff_length_m=float(length),
        transit_length_m=transit_length,
        arrival_turn_deg=arrival,
        note="given by the scenario: mission.takeoff.heading_deg",
        course_deg=float(course % 360.0),
        ground_climb_deg=float(track.ground_climb_deg),
    )


def climb_directions_deg(
    scenario: Scenario, heading_deg: float, climb_deg: float
) -> tuple[float, ...]:
    """The directions over the ground a straight climb on `heading_deg` may hold: its
    track in the expected wind (first), then the `held_offsets_deg` climbs."""
    course = climb_track(scenario, heading_deg, climb_deg).course_deg
    held = held_offsets_deg(scenario, heading_deg, climb_deg)
    return (course, *((heading_deg if calm else course) + off for off, calm in held))


def held_offsets_deg(
    scenario: Scenario, heading_deg: float, climb_deg: float
) -> tuple[tuple[float, bool], ...]:
    """The climbs the check flies besides the reference, as (off the expected course,
    calm): COURSE_ERROR_DEG either side of the track in the expected wind and, where the
    wind drifts the climb, either side of the runway heading as well (the wind may drop)."""
    offs = tuple((o, False) for o in (-COURSE_ERROR_DEG, COURSE_ERROR_DEG))
    if climb_track(scenario, heading_deg, climb_deg).drift_deg:
        offs += tuple((o, True) for o in (-COURSE_ERROR_DEG, COURSE_ERROR_DEG))
    return offs


# ------------------------------------------------------------------------------- check


@dataclass(frozen=True, kw_only=True)
class _Worst:
    threat_clearance_m: tuple[float, ...]  # least, per threat, over every track checked
    zone_clearance_m: tuple[float, ...]  # least, per zone (inf: no track in its band)
    climb_clearance_m: float  # least height above the ground, less the climb's requirement
    agl_min_m: float  # lowest over the turns and transits
    grade_deg: float  # the reference transit's (signed: + climbs)

    def slack(self, scenario: Scenario) -> float:
        v = scenario.vehicle
        grade = (
            v.max_climb_deg - self.grade_deg
            if self.grade_deg >= 0
            else v.max_dive_deg + self.grade_deg
        )
        threat = min((c - v.threat_margin_m for c in self.threat_clearance_m), default=math.inf)
        zone = min((c - v.threat_margin_m for c in self.zone_clearance_m), default=math.inf)
        return min(threat, zone, self.climb_clearance_m, self.agl_min_m - v.planned_agl_m, grade)


def _threat_clearance(st: _Setting, points: FloatArray) -> FloatArray:
    if not len(st.radii):
        return np.zeros(0)
    a, b = points[:-1, None, :2], points[1:, None, :2]
    distance = point_segment_distance(st.centers[None, :, :], a, b)[0]
    return np.asarray(np.min(distance, axis=0) - st.radii, dtype=float)


def _climb_clearance(st: _Setting, climb: FloatArray) -> float:
    """Least height above the ground over a climb, less its growing requirement."""
    need = np.minimum(
        st.scenario.vehicle.min_agl_m, CLIMB_CLEARANCE_FRACTION * (climb[:, 2] - st.home[2])
    )
    return float(np.min(climb[:, 2] - st.terrain(climb[:, 0], climb[:, 1]) - need))


def _agl_min(st: _Setting, points: FloatArray) -> float:
    return float(np.min(points[:, 2] - st.terrain(points[:, 0], points[:, 1])))


def _samples_per_track(st: _Setting) -> int:
    """An upper bound on the samples of one track `_measure` flies: the climb (its length
    L), a turn of R_min (a full circle at most, after flying on up to 2 R_min) and the
    straight to the first waypoint (at most L + D, D from home to it)."""
    length = _longest_climb_m(st)
    far = float(np.hypot(*(st.first[:2] - st.home[:2])))
    return math.ceil((2 * length + far + (2 * math.pi + 2) * st.radius_m) / st.spacing_m) + 8


def _stations(st: _Setting, co: ClimbOut) -> FloatArray:
    """Where the early turns start along the climb: every EARLY_TURN_STEP x R_min, and
    no more than MAX_EARLY_TURNS of them (a climb of 50 km by a vehicle that turns on 1 m
    would be 100,000 turns): then evenly, MAX_EARLY_TURNS along the climb."""
    step = max(EARLY_TURN_STEP * st.radius_m, co.takeoff_length_m / MAX_EARLY_TURNS)
    return np.arange(0.0, co.takeoff_length_m, step)


def _longest_climb_m(st: _Setting) -> float:
    """The longest the straight climb may be over the ground: with the expected wind
    straight behind it."""
    tail = (takeoff_wind(st.scenario).from_deg + 180.0) % 360.0
    ground = climb_track(st.scenario, tail, st.climb_deg).ground_climb_deg
    return st.height_m / math.tan(math.radians(ground))


def _measure_cost(st: _Setting, *, early_turns: bool) -> int:
    """An upper bound on the terrain heights one `_measure` samples."""
    tracks = 1
    if early_turns:  # five climbs, and up to two turns from each station and the end
        length = _longest_climb_m(st)
        step = max(EARLY_TURN_STEP * st.radius_m, length / MAX_EARLY_TURNS)
        tracks = 5 + 2 * (math.ceil(length / step) + 1)
    return tracks * _samples_per_track(st)


def _refuse_work(st: _Setting, samples: float, what: str) -> ScenarioError:
    return ScenarioError(
        f"{what} would sample the terrain at {samples:.3g} points (every "
        f"{st.spacing_m:.3g} m along the climb, the turns and the way to the start, "
        f"{_longest_climb_m(st) / 1000:.3g} km of climb), "
        f"more than the {MAX_TERRAIN_SAMPLES:.3g} allowed: a shorter climb-out, a start "
        "nearer home, or coarser terrain",
        path=st.scenario.source or "<scenario>",
        field="mission.takeoff",
    )


def _measure(st: _Setting, co: ClimbOut, *, early_turns: bool) -> _Worst:
    """The climb-out's worst values: the reference, plus (with `early_turns`) every earlier
    turn, both turns when the first waypoint is nearly behind, and the climb held
    COURSE_ERROR_DEG off the runway on either side. Each track is measured as it is made
    and let go, so memory holds one track at a time."""
    cost = _measure_cost(st, early_turns=early_turns)
    if cost > MAX_TERRAIN_SAMPLES:
        raise _refuse_work(st, cost, "checking the take-off")
    climb_outs = [co]
    if early_turns:
        climb_outs += [
            _climb_out(st, co.heading_deg, chosen=co.chosen, left=co.turn_left, off_deg=off,
                       calm=calm)
            for off, calm in held_offsets_deg(st.scenario, co.heading_deg, st.climb_deg)
        ]  # fmt: skip
    transit = co.points_m[co.climb_samples - 1 :]
    dz = float(transit[-1, 2] - transit[0, 2])
    grade = math.degrees(math.atan2(dz, co.transit_length_m))

    course = co.track_deg
    u = _unit(course)
    stations = _stations(st, co) if early_turns else np.zeros(0)
    # The aircraft at the take-off altitude from the turn on; never above the first
    # waypoint when that is lower (it may descend as soon as it turns).
    z = min(co.takeoff_altitude_m, float(st.first[2]))
    tracks = [
        (station, left)
        for station in stations
        for left in _sides(station * u, course, st.first[:2])
    ]
    if early_turns and len(_sides(np.asarray(co.takeoff_end_m[:2]), course, st.first[:2])) == 2:
        tracks.append((co.takeoff_length_m, not co.turn_left))

    threat = np.full(len(st.radii), np.inf)
    zone = [math.inf] * len(st.zones)
    agl = math.inf

    def take(path: FloatArray) -> None:
        nonlocal threat
        if len(st.radii):
            threat = np.minimum(threat, _threat_clearance(st, path))
        for k, c in enumerate(polyline_zones_clearance_m(path, st.zones)):
            zone[k] = min(zone[k], c)

    for c in climb_outs:
        take(c.points_m)
        agl = min(agl, _agl_min(st, c.points_m[c.climb_samples - 1 :]))
    for station, left in tracks:
        track = _turn_to(station * u, course, st.first[:2], st.radius_m, left, st.spacing_m)
        turn = np.column_stack((track, np.full(len(track), z)))
        take(turn)
        agl = min(agl, _agl_min(st, turn))
    return _Worst(
        threat_clearance_m=tuple(float(c) for c in threat),
        zone_clearance_m=tuple(zone),
        climb_clearance_m=min(
            _climb_clearance(st, c.points_m[: c.climb_samples]) for c in climb_outs
        ),
        agl_min_m=agl,
        grade_deg=grade,
    )


def plan_climb_out(scenario: Scenario, waypoints_enu_m: ArrayLike) -> ClimbOut | None:
    """The take-off for a planned path, or None when the mission has no take-off.

    With mission.takeoff.heading_deg (a runway) that heading is used as is. Without it the
    heading is chosen: every HEADING_STEP_DEG, the climb-outs clear of every threat and
    every zone in whose band they fly (by the margin) and of the terrain (the climb's
    growing clearance, then min_agl_m), early turns included, and of those the one with
    the shortest way onto the planned path (the distance to the first waypoint plus the
    arc of the turn there onto the first leg). If none is clear, the least bad;
    `check_climb_out` then fails it, naming what it crosses.
    """
    spec = scenario.mission.takeoff
    if not spec.enabled:
        return None
    st = _planning_setting(scenario, waypoints_enu_m)
    if spec.heading_deg is not None:
        return _climb_out(st, spec.heading_deg, chosen=False)
    headings = np.arange(0.0, 360.0, HEADING_STEP_DEG)
    scan = len(headings) * _measure_cost(st, early_turns=False)
    if scan > MAX_TERRAIN_SAMPLES:
        raise _refuse_work(st, scan, "choosing the runway heading")
    wind = takeoff_wind(scenario)
    candidates = []
    allowed = [h for h in headings if crosswind_allowed(scenario, float(h))]
    for heading in allowed or headings:  # none allowed: the least bad, which the check fails
        try:
            co = _climb_out(st, float(heading), chosen=True)
        except ScenarioError:
            continue  # a headwind it cannot climb out against
        slack = _measure(st, co, early_turns=False).slack(scenario)
        score = co.length_m + st.radius_m * math.radians(co.arrival_turn_deg)
        # Into the wind first, as operators take off; in calm air the shortest way.
        candidates.append((slack, (wind.choice_off_wind_deg(float(heading)), score), co))
    clear = sorted((c for c in candidates if c[0] >= -SLACK_TOL_M), key=lambda c: c[1])
    # Each heading verified with its early turns costs a full check: as many as the
    # sampling budget holds, the best first; past that the best clear one goes to the check.
    verifiable = max(1, MAX_TERRAIN_SAMPLES // _measure_cost(st, early_turns=True))
    for _, _, co in clear[:verifiable]:
        if _measure(st, co, early_turns=True).slack(scenario) >= -SLACK_TOL_M:
            return _noted(co, _chosen_note(co, wind))
    if len(clear) > verifiable:
        return _noted(
            clear[verifiable][2],
            f"chosen: the shortest clear climb-out after the {verifiable} that the sampling "
            "budget could verify with their early turns (none cleared); the check decides",
        )
    best = max(candidates, key=lambda c: c[0])[2]
    return _noted(
        best, "chosen: no heading clears every threat, zone and the terrain; the least bad"
    )


def _planning_setting(scenario: Scenario, waypoints_enu_m: ArrayLike) -> _Setting:
    spec = scenario.mission.takeoff
    p = as_polyline(waypoints_enu_m)
    climb = spec.climb_deg if spec.climb_deg is not None else scenario.vehicle.max_climb_deg
    return _setting(scenario, p[0], p[1, :2] - p[0, :2], takeoff_height_m(scenario, p), climb)


def held_course_error_deg(
    scenario: Scenario, waypoints_enu_m: ArrayLike, heading_deg: float
) -> float:
    """The course error a flight prediction holds its climb with: COURSE_ERROR_DEG off the
    runway heading (clockwise +), on the side whose climb-out comes nearer a threat, a zone
    or the terrain, clockwise when both are as near; 0 when the mission has no take-off.
    The check flies both sides; the prediction flies the worse one, as the firmware may."""
    if not scenario.mission.takeoff.enabled:
        return 0.0
    st = _planning_setting(scenario, waypoints_enu_m)
    reference = _climb_out(st, heading_deg, chosen=False)
    slack = {
        off: _measure(
            st,
            _climb_out(st, heading_deg, chosen=False, left=reference.turn_left, off_deg=off),
            early_turns=False,
        ).slack(scenario)
        for off in (COURSE_ERROR_DEG, -COURSE_ERROR_DEG)
    }
    if slack[-COURSE_ERROR_DEG] < slack[COURSE_ERROR_DEG]:
        return -COURSE_ERROR_DEG
    return COURSE_ERROR_DEG


def _chosen_note(co: ClimbOut, wind: TakeoffWind) -> str:
    if wind.calm:
        return "chosen: the climb-out clears every threat, zone and the terrain"
    head, cross = wind.components(co.heading_deg)
    side = "right" if cross >= 0 else "left"
    return (
        f"chosen: the climb-out nearest into the {wind.speed_m_s:.1f} m/s wind from "
        f"{wind.from_deg:03.0f}° that clears every threat, zone and the terrain "
        f"(headwind {head:.1f} m/s, crosswind {abs(cross):.1f} m/s from the {side})"
    )


def _noted(co: ClimbOut, note: str) -> ClimbOut:
    return ClimbOut(**{**co.__dict__, "note": note})


def check_climb_out(climb_out: ClimbOut | None, scenario: Scenario) -> CheckReport:
    """The climb-out as flown (entries of kind "takeoff", at the first waypoint's index 0):
    the least distance to each threat's edge over the climb, the turn and the transit
    (early turns and both turn directions included where the aircraft may fly them), and
    to each zone whose band they meet (`polyline_zone_clearance_m`, the zone's index in
    `threat`);
    the climb's clearance above the ground less its requirement (min(min_agl_m, half the
    height above home)); the lowest height above the ground over the turns and transits;
    and the transit's climb or dive. No entries when the mission has no take-off."""
    if climb_out is None:
        return CheckReport(entries=())
    v = scenario.vehicle
    home_z = scenario.frame.home.altitude_m
    height = climb_out.takeoff_altitude_m - home_z
    # (the first leg's direction only scores candidate headings; the check needs none)
    st = _setting(scenario, climb_out.points_m[-1], np.ones(2), height, climb_out.climb_deg)
    worst = _measure(st, climb_out, early_turns=True)
    entries: list[CheckEntry] = [
        entry("takeoff", 0, "takeoff_threat_clearance", c, v.threat_margin_m, j)
        for j, c in enumerate(worst.threat_clearance_m)
    ]
    entries.extend(
        entry("takeoff", 0, "takeoff_zone_clearance", c, v.threat_margin_m, z)
        for z, c in enumerate(worst.zone_clearance_m)
        if math.isfinite(c)
    )
    entries.append(entry("takeoff", 0, "takeoff_climb_clearance", worst.climb_clearance_m, 0.0))
    entries.append(entry("takeoff", 0, "takeoff_agl_min", worst.agl_min_m, v.planned_agl_m))
    if worst.grade_deg >= 0:
        entries.append(entry("takeoff", 0, "takeoff_climb_angle", worst.grade_deg, v.max_climb_deg))
    else:
        entries.append(entry("takeoff", 0, "takeoff_dive_angle", -worst.grade_deg, v.max_dive_deg))
    return CheckReport(entries=tuple(entries))

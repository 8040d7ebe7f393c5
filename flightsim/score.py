"""Score a flight against the reference path: tracking, threat and zone exposure, the
geofence, terrain, timing.

The reference is a plain (N, 3) array (the smoothed planned path, x east, y north, z AMSL
metres: the samples `smooth_path` checked, which the guidance also follows); cross-track
error is the horizontal distance of each flown sample to that polyline, split into
straight legs and turns by the reference's own curvature. Threat cost is the planner's
equation (4) in map units, `mission_planner.planning.cost.threat_term` itself. A zone
(`mission_planner.world.zones`) is breached by a sample in its altitude band inside a
no-fly zone or outside an inclusion zone; a threat zone is reported, as the checks note it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from flightsim.autopilot import PHASES
from flightsim.fly import Crash, EndingFlown, FlightLog
from mission_planner.geometry import point_segment_distance
from mission_planner.mission.documents import (
    VALIDATION_FORMAT_VERSION,
    AltitudeErrorRecord,
    CrashRecord,
    CrossTrackRecord,
    ErrorStatsRecord,
    FlownEndingRecord,
    PhaseRecord,
    ThreatExposureRecord,
    ValidationDocument,
    WaypointRecord,
    ZoneExposureRecord,
    ZoneRecord,
)
from mission_planner.path.flyable import threats_m
from mission_planner.planning.cost import threat_term
from mission_planner.world.scenario import Scenario, threat_name, zone_name
from mission_planner.world.sections import SimulationSpec
from mission_planner.world.terrain import Terrain
from mission_planner.world.zones import LocalZone, in_band, scenario_zones

Array = NDArray[np.float64]
# The reference is resampled this finely before the nearest-point search.
REFERENCE_STEP_M = 2.0
# A reference point is in a turn when the heading changes faster than 1 / (3 R_min) on
# average over +-25 m: inside an R_min fillet it reads 1 / R_min.
TURN_WINDOW_M = 25.0


@dataclass(frozen=True, kw_only=True)
class ErrorStats:
    mean: float
    p95: float
    max: float
    samples: int

    @classmethod
    def of(cls, values: Array) -> ErrorStats:
        if values.size == 0:
            return cls(mean=0.0, p95=0.0, max=0.0, samples=0)
        return cls(
            mean=float(values.mean()),
            p95=float(np.percentile(values, 95)),
            max=float(values.max()),
            samples=int(values.size),
        )

    def record(self) -> ErrorStatsRecord:
        return ErrorStatsRecord(mean=self.mean, p95=self.p95, max=self.max, samples=self.samples)


@dataclass(frozen=True, kw_only=True)
class WaypointResult:
    index: int
    seq: int
    reached: bool
    time_s: float | None


@dataclass(frozen=True, kw_only=True)
class PhaseReport:
    """One phase of the flight (take-off, transit, legs, ending) and how it went."""

    name: str
    start_s: float
    end_s: float
    cross_track: ErrorStats | None  # None where no reference exists
    altitude_error_mean_m: float | None
    altitude_error_max_m: float | None
    min_agl_m: float
    seconds_inside_threats: float
    max_penetration_m: float
    fence_breaches: int
    reference: str | None  # what the errors were measured against
    threats_entered: tuple[int, ...] = ()  # indices into the scenario's threats
    seconds_inside_zones: float = 0.0  # in a no-fly zone or out of an inclusion zone
    max_zone_penetration_m: float = 0.0
    zones_entered: tuple[int, ...] = ()  # indices into the scenario's zones (no-fly, inclusion)

    def record(self) -> PhaseRecord:
        return PhaseRecord(
            name=self.name,
            start_s=self.start_s,
            end_s=self.end_s,
            cross_track_error_m=None if self.cross_track is None else self.cross_track.record(),
            altitude_error_m=None
            if self.altitude_error_mean_m is None or self.altitude_error_max_m is None
            else AltitudeErrorRecord(
                mean=self.altitude_error_mean_m, max=self.altitude_error_max_m
            ),
            min_agl_m=self.min_agl_m,
            seconds_inside_threats=self.seconds_inside_threats,
            max_penetration_m=self.max_penetration_m,
            fence_breaches=self.fence_breaches,
            threats_entered=self.threats_entered,
            seconds_inside_zones=self.seconds_inside_zones,
            max_zone_penetration_m=self.max_zone_penetration_m,
            zones_entered=self.zones_entered,
            reference=self.reference,
        )


@dataclass(frozen=True, kw_only=True)
class ZoneExposure:
    """How long the flight spent where a zone forbids it (inside a no-fly or threat zone,
    outside an inclusion zone) in its altitude band, and how deep it went."""

    index: int  # into the scenario's zones
    name: str
    kind: str
    seconds: float
    max_penetration_m: float

    @property
    def label(self) -> str:
        name = zone_name(self.index)
        return f"{name} ({self.name})" if self.name else name

    def record(self) -> ZoneRecord:
        return ZoneRecord(**asdict(self))


@dataclass(frozen=True, kw_only=True, eq=False)
class Fence:
    """A geofence the vehicle enforces, in local metres: a polygon (V, 2) or a circle
    (x, y, radius), keeping the vehicle out (exclusion) or in (inclusion)."""

    inclusion: bool
    vertices_m: Array | None = None
    circle_m: tuple[float, float, float] | None = None


@dataclass(frozen=True, kw_only=True, eq=False)
class ValidationReport:
    cross_track: ErrorStats
    cross_track_straight: ErrorStats
    cross_track_turns: ErrorStats
    altitude_error_mean_m: float
    altitude_error_max_m: float
    planned_threat_cost: float
    flown_threat_cost: float
    seconds_inside_threats: float
    max_penetration_m: float
    min_threat_clearance_m: float | None  # None without threats
    min_agl_m: float
    required_min_agl_m: float
    waypoints: tuple[WaypointResult, ...]
    completed: bool
    crash: Crash | None
    sim_time_s: float
    wall_time_s: float
    cross_track_m: Array  # per flown sample against its phase's reference (NaN: none)
    settings: dict[str, Any]
    phases: tuple[PhaseReport, ...] = ()
    threats_entered: tuple[int, ...] = ()
    fence_breaches: int = 0
    ending: EndingFlown | None = None
    takeoff_heading_deg: float | None = None
    guidance: str = "fillet"
    seconds_inside_zones: float = 0.0  # in a no-fly zone or out of an inclusion zone
    max_zone_penetration_m: float = 0.0
    zones_entered: tuple[int, ...] = ()  # the no-fly and inclusion zones breached
    zone_exposure: tuple[ZoneExposure, ...] = ()  # every zone breached, threat zones too
    # The farthest the take-off roll went from the runway's centre line on its wheels
    # (None: no take-off), and the half-width it must stay within.
    runway_excursion_m: float | None = None
    runway_half_width_m: float = 0.0

    @property
    def waypoints_reached(self) -> int:
        return sum(1 for w in self.waypoints if w.reached)

    @property
    def failures(self) -> list[str]:
        out = []
        if self.crash is not None:
            out.append(self.crash.describe())
        if self.seconds_inside_threats > 0:
            which = ", ".join(threat_name(k) for k in self.threats_entered)
            where = ", ".join(p.name for p in self.phases if p.seconds_inside_threats > 0)
            out.append(
                f"entered threat(s) {which}: {self.seconds_inside_threats:.1f} s inside, "
                f"{self.max_penetration_m:.1f} m deep" + (f" (in the {where})" if where else "")
            )
        if self.seconds_inside_zones > 0:
            which = ", ".join(
                f"{z.label}, {z.kind.replace('_', '-')}"
                for z in self.zone_exposure
                if z.index in self.zones_entered
            )
            where = ", ".join(p.name for p in self.phases if p.seconds_inside_zones > 0)
            out.append(
                f"entered zone(s) {which}: {self.seconds_inside_zones:.1f} s inside a no-fly "
                f"zone or outside an inclusion zone, {self.max_zone_penetration_m:.1f} m deep"
                + (f" (in the {where})" if where else "")
            )
        if self.fence_breaches:
            out.append(f"breached the fence {self.fence_breaches} time(s)")
        excursion = self.runway_excursion_m
        if excursion is not None and excursion > self.runway_half_width_m:
            out.append(
                f"left the runway on the take-off roll: {excursion:.1f} m off its "
                f"centre line, beyond its half-width of {self.runway_half_width_m:g} m "
                "(mission.takeoff.runway_width_m): a crosswind this airframe's steering cannot "
                "hold, or a runway sloping across"
            )
        if self.min_agl_m < self.required_min_agl_m:
            out.append(
                f"{self.min_agl_m:.1f} m above terrain, below the minimum "
                f"{self.required_min_agl_m:g} m (the autopilot's height control trails "
                "climbs: vehicle.agl_margin_m plans that much higher)"
            )
        if not self.completed:
            out.append(
                f"did not complete: {self.waypoints_reached} of {len(self.waypoints)} "
                "waypoints reached"
            )
        return out

    @property
    def passed(self) -> bool:
        return not self.failures

    def document(self, **added: Any) -> ValidationDocument:
        """validation.json's document of this report; `added`: what the command that flew
        it adds (mission_file, scenario_file, reference, monte_carlo, ...)."""
        return ValidationDocument(
            format_version=VALIDATION_FORMAT_VERSION,
            passed=self.passed,
            failures=tuple(self.failures),
            cross_track_error_m=CrossTrackRecord(
                **self.cross_track.record().model_dump(),
                straight=self.cross_track_straight.record(),
                turns=self.cross_track_turns.record(),
            ),
            altitude_error_m=AltitudeErrorRecord(
                mean=self.altitude_error_mean_m, max=self.altitude_error_max_m
            ),
            threat_exposure=ThreatExposureRecord(
                planned_cost=self.planned_threat_cost,
                flown_cost=self.flown_threat_cost,
                seconds_inside=self.seconds_inside_threats,
                max_penetration_m=self.max_penetration_m,
                min_clearance_m=self.min_threat_clearance_m,
            ),
            zone_exposure=ZoneExposureRecord(
                seconds_inside=self.seconds_inside_zones,
                max_penetration_m=self.max_zone_penetration_m,
                zones_entered=self.zones_entered,
                zones=tuple(z.record() for z in self.zone_exposure),
            ),
            min_agl_m=self.min_agl_m,
            required_min_agl_m=self.required_min_agl_m,
            fence_breaches=self.fence_breaches,
            guidance=self.guidance,
            takeoff_heading_deg=self.takeoff_heading_deg,
            runway_excursion_m=self.runway_excursion_m,
            phases=tuple(phase.record() for phase in self.phases),
            ending=None if self.ending is None else FlownEndingRecord(**asdict(self.ending)),
            waypoints_reached=self.waypoints_reached,
            waypoints_total=len(self.waypoints),
            waypoints=tuple(
                WaypointRecord(index=w.index, seq=w.seq, reached=w.reached, time_s=w.time_s)
                for w in self.waypoints
            ),
            completed=self.completed,
            crash=None if self.crash is None else CrashRecord(**asdict(self.crash)),
            sim_time_s=self.sim_time_s,
            wall_time_s=self.wall_time_s,
            realtime_factor=self.sim_time_s / max(self.wall_time_s, 1e-9),
            simulation=SimulationSpec.model_validate(self.settings),
            **added,
        )


def resample(points_m: Array, step_m: float) -> Array:
    """A polyline with extra vertices so that none are more than `step_m` apart: each
    segment cut into n = ceil(length / step_m) equal parts (at least one), its points at
    k / n of the way for k = 1..n, the last its end exactly (as np.linspace places them),
    all segments at once."""
    p = np.asarray(points_m, dtype=float)
    if len(p) < 2:
        return p[:1].copy()
    a, b = p[:-1], p[1:]
    length = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    n = np.maximum(np.ceil(length / step_m), 1.0).astype(np.intp)
    segment = np.repeat(np.arange(len(n)), n)
    k = np.arange(len(segment)) - np.repeat(np.cumsum(n) - n, n) + 1
    t = k * (1.0 / n)[segment]
    t[k == n[segment]] = 1.0
    inner = a[segment] + t[:, None] * (b - a)[segment]
    return np.vstack([p[:1], inner])


def nearest_on_polyline(
    reference_m: Array, points_m: Array
) -> tuple[Array, NDArray[np.intp], Array]:
    """Horizontal distance of each point to the polyline, the segment index and the
    parameter (0..1) of its nearest point on that segment."""
    ref = np.asarray(reference_m, dtype=float)
    pts = np.asarray(points_m, dtype=float)
    _, vertex = cKDTree(ref[:, :2]).query(pts[:, :2])
    best_d = np.full(len(pts), np.inf)
    best_seg = np.zeros(len(pts), dtype=np.intp)
    best_t = np.zeros(len(pts))
    last = len(ref) - 2
    # The nearest point of the curve lies on a segment touching the nearest vertex.
    for seg in (np.clip(vertex - 1, 0, last), np.clip(vertex, 0, last)):
        d, t = point_segment_distance(pts, ref[seg], ref[seg + 1])
        better = d < best_d
        best_d = np.where(better, d, best_d)
        best_seg = np.where(better, seg, best_seg)
        best_t = np.where(better, t, best_t)
    return best_d, best_seg, best_t


def nearest_with_height(
    reference_m: Array, points_m: Array
) -> tuple[Array, Array, NDArray[np.intp]]:
    """Horizontal distance of each point to the polyline `reference_m`, the reference's
    altitude at that nearest point, and its segment."""
    ref = np.asarray(reference_m, dtype=float)
    xte, seg, t = nearest_on_polyline(ref, np.asarray(points_m, dtype=float))
    return xte, ref[seg, 2] + t * (ref[seg + 1, 2] - ref[seg, 2]), seg


def track_errors(reference_m: Array, points_m: Array) -> tuple[Array, Array, NDArray[np.intp]]:
    """Cross-track error (horizontal distance to the polyline `reference_m`), altitude
    error (|z - z_ref| at that nearest point) and the reference segment, of each point.

    Before the reference's start or past its end, the cross-track error is the distance
    from the line of its first or last segment, not from its end point: an aircraft lined
    up on the first leg before reaching it (PX4 switches to it ~100 m early) is on track."""
    ref = np.asarray(reference_m, dtype=float)
    pts = np.asarray(points_m, dtype=float)
    xte, z_ref, seg = nearest_with_height(ref, pts)
    last = len(ref) - 2
    for k, end, outward in (
        (0, ref[0, :2], ref[0, :2] - ref[1, :2]),
        (last, ref[-1, :2], ref[-1, :2] - ref[-2, :2]),
    ):
        length = float(np.hypot(*outward))
        beyond = (seg == k) & ((pts[:, :2] - end) @ outward >= 0.0)
        if length > 0.0 and beyond.any():
            d = pts[beyond, :2] - end
            xte[beyond] = np.abs(outward[0] * d[:, 1] - outward[1] * d[:, 0]) / length
    return xte, np.abs(pts[:, 2] - z_ref), seg


def turn_mask(reference_m: Array, turn_radius_m: float) -> NDArray[np.bool_]:
    """Per reference segment: True where the reference turns tighter than 3 R_min."""
    ref = np.asarray(reference_m, dtype=float)
    seg = np.diff(ref[:, :2], axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    mid = np.concatenate([[0.0], np.cumsum(length)])[:-1] + 0.5 * length
    before = np.interp(mid - TURN_WINDOW_M, mid, heading)
    after = np.interp(mid + TURN_WINDOW_M, mid, heading)
    rate = np.abs(after - before) / (2 * TURN_WINDOW_M)
    return rate > 1.0 / (3.0 * turn_radius_m)


def threat_cost(segments: Sequence[Array], scenario: Scenario) -> float:
    """Eq. (4) summed over `segments`, each a polyline (K, 3) in metres (a straight segment
    is two points), over the scenario's threats, in map units (`cost.threat_term`)."""
    s = scenario.scale
    threats = scenario.threats
    return threat_term(
        segments,
        centers_m=np.array([t.center for t in threats], dtype=float).reshape(-1, 2) * s,
        radii_m=np.array([t.radius for t in threats], dtype=float) * s,
        levels=np.array([t.level for t in threats], dtype=float),
        metres_per_unit=s,
    )


def _threat_depths(pos: Array, scenario: Scenario) -> Array:
    """(N, K) how deep each sample is inside each threat circle (negative: outside)."""
    centres, radii = threats_m(scenario)
    d = np.hypot(pos[:, None, 0] - centres[None, :, 0], pos[:, None, 1] - centres[None, :, 1])
    return radii[None, :] - d


def zone_depths(pos: Array, zones: Sequence[LocalZone]) -> Array:
    """(N, Z) how far each sample is where each zone forbids it, in metres (negative:
    that far from it): inside a keep-out zone (no-fly, threat) or outside an inclusion
    zone, horizontally; -inf where the sample's altitude is outside the zone's band."""
    import shapely

    out = np.full((len(pos), len(zones)), -np.inf)
    if not len(pos):
        return out
    points = shapely.points(pos[:, :2])
    for k, zone in enumerate(zones):
        if zone.center_m is not None and zone.radius_m is not None:
            inside = zone.radius_m - np.hypot(*(pos[:, :2] - zone.center_m).T)
        else:
            shape = zone.shape
            edge = shapely.distance(points, shape.boundary)
            inside = np.where(shapely.contains(shape, points), edge, -edge)
        depth = -inside if zone.spec.kind == "inclusion" else inside
        out[:, k] = np.where(in_band(zone.spec, pos[:, 2], pos[:, 2]), depth, -np.inf)
    return out


def _entries(breached: NDArray[np.bool_]) -> NDArray[np.int_]:
    """Per sample: how many of the columns turned true there (from false, or at the
    first sample)."""
    if breached.size == 0:
        return np.zeros(len(breached), dtype=int)
    before = np.vstack([np.zeros((1, breached.shape[1]), dtype=bool), breached[:-1]])
    return np.asarray((breached & ~before).sum(axis=1), dtype=int)


def fence_entries(pos: Array, fences: Sequence[Fence]) -> NDArray[np.int_]:
    """Per sample: how many fences the track breaches there that it had not at the sample
    before: entering an exclusion polygon or circle, or leaving an inclusion one."""
    import shapely

    if len(pos) == 0:
        return np.zeros(0, dtype=int)
    columns = []
    points = shapely.points(pos[:, :2])
    for fence in fences:
        if fence.circle_m is not None:
            x, y, r = fence.circle_m
            inside = np.hypot(pos[:, 0] - x, pos[:, 1] - y) < r
        elif fence.vertices_m is not None:
            inside = shapely.contains(shapely.Polygon(fence.vertices_m), points)
        else:
            continue
        columns.append((~inside if fence.inclusion else inside)[:, None])
    if not columns:
        return np.zeros(len(pos), dtype=int)
    return _entries(np.hstack(columns))


def _circle_errors(
    pos: Array, centre: tuple[float, float], radius_m: float, z_m: float
) -> tuple[Array, Array]:
    d = np.hypot(pos[:, 0] - centre[0], pos[:, 1] - centre[1])
    return np.abs(d - radius_m), np.abs(pos[:, 2] - z_m)


def score(
    log: FlightLog,
    reference_path_m: Array,
    scenario: Scenario,
    *,
    planned_waypoints_m: Array | None = None,
    climb_out_m: Array | None = None,
    fences: Sequence[Fence] = (),
) -> ValidationReport:
    """Measure the flight `log` against `reference_path_m` (N, 3) over `scenario`.

    `planned_waypoints_m` (default: the mission's route) gives the planned threat cost;
    `climb_out_m` (the planned take-off and transit, from home) is the reference of those
    phases; `fences` the geofences the vehicle enforces (polygons and circles, exclusion
    and inclusion). The scenario's zones are measured on every sample (`zone_depths`).
    The headline tracking errors are the legs' (the whole flight for a log with no phases)."""
    ref = resample(np.asarray(reference_path_m, dtype=float), REFERENCE_STEP_M)
    pos = log.position_m
    xte, alt_err, seg = track_errors(ref, pos)
    turning = turn_mask(ref, scenario.vehicle.turn_radius_min_m)[seg]
    phase = log.phase_index if log.phase_index is not None else np.full(len(pos), 2, np.int8)
    legs = phase == PHASES.index("legs")

    dt = np.diff(log.time_s, append=log.time_s[-1])
    depth = _threat_depths(pos, scenario)
    inside_any: NDArray[np.bool_] = (
        np.asarray((depth > 0).any(axis=1)) if depth.size else np.zeros(len(pos), dtype=bool)
    )
    deepest = depth.max(axis=1) if depth.size else np.full(len(pos), -math.inf)
    entries = fence_entries(pos, fences)
    zones = scenario_zones(scenario)
    zone_depth = zone_depths(pos, zones)
    hard = np.array([z.spec.kind != "threat" for z in zones], dtype=bool)
    in_zone = zone_depth > 0
    agl = pos[:, 2] - Terrain.of(scenario)(pos[:, 0], pos[:, 1])

    planned = log.route.points_m if planned_waypoints_m is None else planned_waypoints_m
    planned_segments = [planned[i : i + 2] for i in range(len(planned) - 1)]
    inside = depth > 0
    hard_index = np.flatnonzero(hard)
    phases, per_sample_xte = _phase_reports(
        log, phase, pos, xte, alt_err, agl, dt, inside, deepest, entries, climb_out_m,
        zone_depth[:, hard], hard_index,
    )  # fmt: skip
    airborne = _airborne(log, phase)
    head = legs if legs.any() else np.ones(len(pos), dtype=bool)
    head_alt = alt_err[head]
    return ValidationReport(
        cross_track=ErrorStats.of(xte[head]),
        cross_track_straight=ErrorStats.of(xte[head & ~turning]),
        cross_track_turns=ErrorStats.of(xte[head & turning]),
        altitude_error_mean_m=float(head_alt.mean()) if head_alt.size else 0.0,
        altitude_error_max_m=float(head_alt.max()) if head_alt.size else 0.0,
        planned_threat_cost=threat_cost(planned_segments, scenario),
        flown_threat_cost=threat_cost(_flown_legs(log), scenario),
        seconds_inside_threats=float(dt[inside_any].sum()),
        max_penetration_m=max(float(deepest.max()) if len(pos) else 0.0, 0.0),
        min_threat_clearance_m=-float(deepest.max()) if depth.size else None,
        min_agl_m=float(agl[airborne].min()) if airborne.any() else float(agl.min()),
        required_min_agl_m=scenario.vehicle.min_agl_m,
        waypoints=_waypoint_results(log),
        completed=log.completed and log.crash is None,
        crash=log.crash,
        sim_time_s=log.sim_time_s,
        wall_time_s=log.wall_time_s,
        cross_track_m=per_sample_xte,
        settings={"aircraft": log.aircraft, **log.spec.model_dump()},
        phases=phases,
        threats_entered=_entered(inside),
        fence_breaches=int(entries.sum()),
        ending=log.ending,
        takeoff_heading_deg=log.takeoff_heading_deg,
        guidance=log.guidance,
        seconds_inside_zones=float(dt[in_zone[:, hard].any(axis=1)].sum()),
        max_zone_penetration_m=_deepest(zone_depth[:, hard]),
        zones_entered=tuple(int(hard_index[k]) for k in _entered(in_zone[:, hard])),
        zone_exposure=_zone_exposure(zones, zone_depth, dt),
        runway_excursion_m=_roll_excursion_m(log, agl),
        runway_half_width_m=scenario.mission.takeoff.runway_width_m / 2,
    )


ON_WHEELS_M = 1.0
"""A take-off sample no higher than this above the height above ground it started at is
on its wheels: the roll, where the runway's width is what counts."""


def _roll_excursion_m(log: FlightLog, agl: Array) -> float | None:
    """The flight's take-off roll's `runway_excursion_m`, from the line it started along:
    the runway's, or the heading a Monte-Carlo flight was drawn lined up on off it (the
    firmware holds the heading it rolls on)."""
    if log.takeoff_heading_deg is None or not len(agl):
        return None
    return runway_excursion_m(log.position_m, agl, float(log.yaw_deg[0]))


def runway_excursion_m(position_m: Array, agl_m: Array, heading_deg: float) -> float:
    """The farthest a take-off roll (samples from brake release on) went from the line it
    started along (from where it started, on `heading_deg`: the runway's centre line)
    before it first left the ground (rose ON_WHEELS_M above the height above ground it
    started at)."""
    lifted = np.flatnonzero(agl_m > agl_m[0] + ON_WHEELS_M)
    roll = slice(0, int(lifted[0]) if lifted.size else len(agl_m))
    a = math.radians(heading_deg)
    offset = position_m[roll, :2] - position_m[0, :2]
    return float(np.max(np.abs(offset[:, 0] * math.cos(a) - offset[:, 1] * math.sin(a))))


def _flown_legs(log: FlightLog) -> list[Array]:
    """The flown track cut where each waypoint was reached."""
    pos = log.position_m
    cuts = [0, *(int(np.searchsorted(log.time_s, e.time_s)) for e in log.events if e.index > 0)]
    flown = [pos[a : b + 1] for a, b in itertools.pairwise(cuts) if b > a]
    if cuts[-1] < len(pos) - 1:
        flown.append(pos[cuts[-1] :])
    return flown


def _waypoint_results(log: FlightLog) -> tuple[WaypointResult, ...]:
    """Each mission item of the route's waypoints, and when it was reached."""
    reached = {e.index: e.time_s for e in log.events}
    return tuple(
        WaypointResult(index=i, seq=seq, reached=i in reached, time_s=reached.get(i))
        for i, seqs in enumerate(log.route.seqs)
        for seq in seqs
    )


def _airborne(log: FlightLog, phase: NDArray[np.int8]) -> NDArray[np.bool_]:
    """The samples whose height above terrain counts: low on the runway and in the climb
    from it is the take-off (and the landing the landing), not a height failure."""
    airborne: NDArray[np.bool_] = phase != PHASES.index("takeoff")
    if log.ending is not None and log.ending.kind == "land":
        airborne &= phase != PHASES.index("ending")
    return airborne


def _zone_exposure(
    zones: Sequence[LocalZone], zone_depth: Array, dt: Array
) -> tuple[ZoneExposure, ...]:
    """Every zone the flight breached (threat zones too), how long and how deep."""
    in_zone = zone_depth > 0
    return tuple(
        ZoneExposure(
            index=k,
            name=zones[k].spec.name,
            kind=zones[k].spec.kind,
            seconds=float(dt[in_zone[:, k]].sum()),
            max_penetration_m=float(zone_depth[:, k].max()),
        )
        for k in _entered(in_zone)
    )


def _deepest(depth: Array) -> float:
    """The deepest breach (0 when none)."""
    return max(float(depth.max()), 0.0) if depth.size else 0.0


def _entered(inside: NDArray[np.bool_]) -> tuple[int, ...]:
    """The threats (indices) any sample is inside of."""
    if inside.size == 0:
        return ()
    return tuple(int(k) for k in np.flatnonzero(inside.any(axis=0)))


def _planned_climb(climb_out_m: Array | None) -> Array | None:
    """The climb of the planned climb-out (home to the take-off altitude), resampled."""
    if climb_out_m is None or len(climb_out_m) < 2:
        return None
    points = np.asarray(climb_out_m, dtype=float)
    top = max(int(np.argmax(points[:, 2] >= points[:, 2].max() - 0.5)), 1)
    return resample(points[: top + 1], REFERENCE_STEP_M)


def _phase_reports(
    log: FlightLog,
    phase: NDArray[np.int8],
    pos: Array,
    xte: Array,
    alt_err: Array,
    agl: Array,
    dt: Array,
    inside: NDArray[np.bool_],
    deepest: Array,
    entries: NDArray[np.int_],
    climb_out_m: Array | None,
    zone_depth: Array,
    zone_index: NDArray[np.intp],
) -> tuple[tuple[PhaseReport, ...], Array]:
    """Each phase's report, and each sample's cross-track error against its phase's
    reference (NaN where the phase has none); `zone_depth` (N, Z) the no-fly and
    inclusion zones' `zone_depths` (`zone_index` their indices in the scenario's)."""
    per_sample = np.full(len(pos), np.nan)
    inside_any = inside.any(axis=1) if inside.size else np.zeros(len(pos), dtype=bool)
    in_zone = zone_depth > 0
    if log.phase_index is None:
        return (), xte
    out: list[PhaseReport] = []
    climb = _planned_climb(climb_out_m)
    for k, name in enumerate(PHASES):
        sel = phase == k
        if not sel.any():
            continue
        e_xte: Array | None = None
        e_alt: Array | None = None
        reference: str | None = None
        if name == "legs":
            e_xte, e_alt, reference = xte[sel], alt_err[sel], "planned path"
        elif name == "takeoff" and climb is not None:
            # Below the planned climb is what matters: a steeper climb than planned is safe.
            e_xte, z_ref, _ = nearest_with_height(climb, pos[sel])
            e_alt = np.maximum(z_ref - pos[sel, 2], 0.0)
            reference = "planned climb (altitude: below it only)"
        # The transit has no line to measure against: ArduPlane flies it direct to the
        # first waypoint from wherever the climb ended (no cross-track), a homing curve.
        elif name == "ending" and log.ending is not None and log.ending.center_m is not None:
            radius = log.ending.radius_checked_m or log.ending.radius_commanded_m
            if radius is not None:
                # Measured from the last waypoint's altitude, the loiter's own.
                z = float(log.route.points_m[-1, 2])
                e_xte, e_alt = _circle_errors(pos[sel], log.ending.center_m, radius, z)
                reference = "loiter circle as checked"
        if e_xte is not None and len(e_xte) == int(sel.sum()):
            per_sample[sel] = e_xte
        times = log.time_s[sel]
        out.append(
            PhaseReport(
                name=name,
                start_s=float(times[0]),
                end_s=float(times[-1]),
                cross_track=None if e_xte is None else ErrorStats.of(e_xte),
                altitude_error_mean_m=None if e_alt is None else float(e_alt.mean()),
                altitude_error_max_m=None if e_alt is None else float(e_alt.max()),
                min_agl_m=float(agl[sel].min()),
                seconds_inside_threats=float(dt[sel & inside_any].sum()),
                max_penetration_m=max(float(deepest[sel].max()), 0.0),
                fence_breaches=int(entries[sel].sum()),
                reference=reference,
                threats_entered=_entered(inside[sel]),
                seconds_inside_zones=float(dt[sel & in_zone.any(axis=1)].sum()),
                max_zone_penetration_m=_deepest(zone_depth[sel]),
                zones_entered=tuple(int(zone_index[k]) for k in _entered(in_zone[sel])),
            )
        )
    return tuple(out), per_sample

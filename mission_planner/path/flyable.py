"""Is a waypoint path flyable? A constraint report per waypoint and per segment, and the
turn-radius-limited path (circular fillets at the corners) that the aircraft actually flies.

Conventions are in docs/flyable.md; the fillet geometry itself (turns, tangent lengths,
arcs, the altitude profile) lives in `mission_planner.path.fillet`, shared with the
mission builder and the flight. Everything here is a pure function on plain data: an
(N, 3) waypoint array in metres (x east, y north, z altitude AMSL) and the `Scenario`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.geometry import point_segment_distance
from mission_planner.path.fillet import (
    LIMIT_REL_TOL,
    SAMPLE_SPACING_M,
    AltitudeProfile,
    Section,
    SmoothPath,
    as_polyline,
    fillet_path,
    legs,
    tangent_lengths_m,
)
from mission_planner.world.scenario import Scenario, subject_name
from mission_planner.world.terrain import Terrain

if TYPE_CHECKING:
    from mission_planner.firmware import FirmwareProfile

FloatArray = NDArray[np.float64]

MAX_SAMPLE_SPACING_M = SAMPLE_SPACING_M
"""Largest spacing of the smoothed path's samples and of terrain samples along a segment."""

TERRAIN_SAMPLES_PER_FEATURE = 8
"""Terrain is sampled at most every `feature_size_m / 8` (and every 10 m): see docs."""

# Comparisons against limits forgive rounding, never a real excess.
_REL_TOL = LIMIT_REL_TOL

__all__ = (
    "MAX_SAMPLE_SPACING_M",
    "QUANTITIES",
    "TERRAIN_SAMPLES_PER_FEATURE",
    "AltitudeProfile",
    "CheckEntry",
    "CheckReport",
    "Section",
    "SmoothPath",
    "check_path",
    "check_smoothed",
    "smooth_path",
    "tangent_lengths_m",
    "terrain_sample_spacing_m",
)

Kind = Literal["waypoint", "segment", "path", "takeoff", "ending", "failsafe"]
Severity = Literal["check", "note"]

# quantity -> (unit, sense): "max" means value <= limit passes, "min" means value >= limit.
QUANTITIES: dict[str, tuple[str, Literal["max", "min"]]] = {
    "turn_angle": ("deg", "max"),
    "altitude": ("m", "max"),
    "climb_angle": ("deg", "max"),
    "dive_angle": ("deg", "max"),
    "agl_min": ("m", "min"),
    "leg_length": ("m", "min"),
    "threat_clearance": ("m", "min"),
    "curvature": ("1/m", "max"),
    "loiter_threat_clearance": ("m", "min"),
    "loiter_agl_min": ("m", "min"),
    "rtl_threat_clearance": ("m", "min"),
    "rtl_agl_min": ("m", "min"),
    "land_threat_clearance": ("m", "min"),
    "land_agl_min": ("m", "min"),
    "land_final_clearance": ("m", "min"),
    "land_dive_angle": ("deg", "max"),
    "land_straight_descent_length": ("m", "max"),
    "land_spiral_threat_clearance": ("m", "min"),
    "land_spiral_zone_clearance": ("m", "min"),
    "land_spiral_clearance": ("m", "min"),
    "land_spiral_exit_clearance": ("m", "min"),
    "land_spiral_dive_angle": ("deg", "max"),
    "land_spiral_arrival_turn": ("deg", "max"),
    "takeoff_threat_clearance": ("m", "min"),
    "takeoff_climb_clearance": ("m", "min"),
    "takeoff_agl_min": ("m", "min"),
    "takeoff_spiral_clearance": ("m", "min"),
    "takeoff_straight_length": ("m", "max"),
    "takeoff_crosswind": ("m/s", "max"),
    "takeoff_capture_distance": ("m", "max"),
    "takeoff_arrival_turn": ("deg", "max"),
    "takeoff_climb_angle": ("deg", "max"),
    "takeoff_dive_angle": ("deg", "max"),
    "fence_rtl_threat_clearance": ("m", "min"),
    "zone_clearance": ("m", "min"),
    "takeoff_zone_clearance": ("m", "min"),
    "loiter_zone_clearance": ("m", "min"),
    "rtl_zone_clearance": ("m", "min"),
    "land_zone_clearance": ("m", "min"),
    "fence_rtl_zone_clearance": ("m", "min"),
}


@dataclass(frozen=True, kw_only=True)
class CheckEntry:
    """One measured quantity against its limit, at a waypoint, a segment or on the path.

    `index` is the waypoint index (kind "waypoint"), the segment index k for the segment
    from waypoint k to k + 1 ("segment"), or the sample index of the worst sample of the
    smoothed path ("path"); take-off entries are at the first waypoint (0), ending
    entries at the goal. `threat` names the threat for the threat entries. A "note" is
    measured and shown like a check but never makes the plan fail (`CheckReport.passed`).
    """

    kind: Kind
    index: int
    quantity: str
    value: float
    limit: float
    unit: str
    passed: bool
    threat: int | None = None
    severity: Severity = "check"

    @property
    def blocking(self) -> bool:
        """A failure of this entry makes the plan not flyable (every entry but a note)."""
        return self.severity == "check"

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "kind": self.kind,
            "index": self.index,
            "quantity": self.quantity,
            "value": self.value,
            "limit": self.limit,
            "unit": self.unit,
            "passed": self.passed,
        }
        if self.threat is not None:
            out["threat"] = self.threat
        if self.severity != "check":
            out["severity"] = self.severity
        return out


def entry(
    kind: Kind,
    index: int,
    quantity: str,
    value: float,
    limit: float,
    threat: int | None = None,
    *,
    severity: Severity = "check",
) -> CheckEntry:
    unit, sense = QUANTITIES[quantity]
    slack = _REL_TOL * abs(limit) + 1e-12
    passed = value <= limit + slack if sense == "max" else value >= limit - slack
    return CheckEntry(
        kind=kind,
        index=index,
        quantity=quantity,
        value=float(value),
        limit=float(limit),
        unit=unit,
        passed=bool(passed),
        threat=threat,
        severity=severity,
    )


@dataclass(frozen=True, kw_only=True)
class CheckReport:
    """The entries of a check, in order: waypoints, then segments (or the path's worst)."""

    entries: tuple[CheckEntry, ...]

    @property
    def passed(self) -> bool:
        """Every check passes (notes aside)."""
        return all(e.passed or not e.blocking for e in self.entries)

    @property
    def failures(self) -> tuple[CheckEntry, ...]:
        """The checks that fail (notes are never failures)."""
        return tuple(e for e in self.entries if not e.passed and e.blocking)

    @property
    def notes(self) -> tuple[CheckEntry, ...]:
        return tuple(e for e in self.entries if not e.blocking)

    def of_kind(self, *kinds: Kind) -> CheckReport:
        return CheckReport(entries=tuple(e for e in self.entries if e.kind in kinds))

    def to_json(self) -> list[dict[str, Any]]:
        """The entries as plain dicts, as stored under `checks` in plan.json."""
        return [e.to_json() for e in self.entries]

    def __add__(self, other: CheckReport) -> CheckReport:
        return CheckReport(entries=self.entries + other.entries)

    def table(self, *, failures_only: bool = False) -> str:
        """A fixed-width text table, one line per entry (or per failing entry and note
        whose limit is broken)."""
        rows = tuple(e for e in self.entries if not (failures_only and e.passed))
        header = ("kind", "index", "quantity", "value", "", "limit", "unit", "result")
        lines = [header]
        for e in rows:
            quantity = (
                e.quantity
                if e.threat is None
                else f"{e.quantity} {subject_name(e.quantity, e.threat)}"
            )
            sense = "<=" if QUANTITIES[e.quantity][1] == "max" else ">="
            lines.append(
                (
                    e.kind,
                    str(e.index),
                    quantity,
                    _number(e.value),
                    sense,
                    _number(e.limit),
                    e.unit,
                    _result(e),
                )
            )
        widths = [max(len(row[c]) for row in lines) for c in range(len(header))]
        right = {1, 3, 5}
        out = []
        for row in lines:
            cells = [
                cell.rjust(w) if c in right else cell.ljust(w)
                for c, (cell, w) in enumerate(zip(row, widths, strict=True))
            ]
            out.append("  ".join(cells).rstrip())
        return "\n".join(out)


def _result(e: CheckEntry) -> str:
    if not e.blocking:
        return "note: clear" if e.passed else "note: breaks it"
    return "pass" if e.passed else "FAIL"


def _number(value: float) -> str:
    if value != 0 and abs(value) < 0.01:
        return f"{value:.3e}"
    return f"{value:.2f}"


# ---------------------------------------------------------------------------- geometry


def terrain_sample_spacing_m(terrain: Terrain) -> float:
    """Spacing of terrain samples along a segment: min(10 m, feature size / 8).

    Between two samples h apart a smooth bump of height H and spread sigma can rise at
    most about H h^2 / (4 sigma^2) above the sampled values: with h <= sigma / 8 that is
    under 0.4 % of H, and 10 m keeps it far below that for any terrain in our scenarios.
    """
    return float(min(MAX_SAMPLE_SPACING_M, terrain.feature_size_m() / TERRAIN_SAMPLES_PER_FEATURE))


def _sample_segments(
    p: FloatArray, spacing_m: float
) -> tuple[FloatArray, NDArray[np.intp], NDArray[np.intp]]:
    """Points along each segment of `p`, both ends included, at most `spacing_m` apart
    horizontally. Returns (points (K, 3), segment of each point, first point of each)."""
    delta = np.diff(p, axis=0)
    length_h = np.hypot(delta[:, 0], delta[:, 1])
    n = np.maximum(1, np.ceil(length_h / spacing_m)).astype(np.intp)
    counts = n + 1
    starts = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.intp)
    seg = np.repeat(np.arange(len(delta)), counts)
    t = (np.arange(int(counts.sum())) - starts[seg]) / n[seg]
    points = p[seg] + t[:, None] * delta[seg]
    return points, seg, starts


def _segment_point_distance(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Horizontal distance from each segment a[s]-b[s] to each point c[k]: (S, K)."""
    return point_segment_distance(c[None, :, :], a[:, None, :], b[:, None, :])[0]


def threats_m(scenario: Scenario) -> tuple[FloatArray, FloatArray]:
    s = scenario.scale
    centers = np.array([t.center for t in scenario.threats], dtype=float).reshape(-1, 2) * s
    radii = np.array([t.radius for t in scenario.threats], dtype=float) * s
    return centers, radii


# ------------------------------------------------------------------------------- check


def check_path(waypoints_enu_m: ArrayLike, scenario: Scenario) -> CheckReport:
    """Check a waypoint polyline against the vehicle's limits, point by point.

    Per waypoint: turn angle (interior waypoints) and altitude. Per segment: climb or dive
    angle, lowest height above terrain, leg length against the fillets at both ends
    (R_min tan(dpsi/2) each), and the distance to each threat's edge.
    """
    p = as_polyline(waypoints_enu_m)
    v = scenario.vehicle
    radius = v.turn_radius_min_m
    lg = legs(p)
    n = len(p)
    entries: list[CheckEntry] = []

    turn_deg = np.degrees(np.abs(lg.turn_rad))
    for i in range(n):
        if 0 < i < n - 1:
            entries.append(entry("waypoint", i, "turn_angle", turn_deg[i], v.max_turn_deg))
        entries.append(entry("waypoint", i, "altitude", p[i, 2], v.max_altitude_m))

    terrain = Terrain.of(scenario)
    samples, _, starts = _sample_segments(p, terrain_sample_spacing_m(terrain))
    agl = samples[:, 2] - terrain(samples[:, 0], samples[:, 1])
    agl_min = np.minimum.reduceat(agl, starts)

    climb_deg = np.degrees(np.arctan2(lg.delta_m[:, 2], lg.length_h_m))
    need = tangent_lengths_m(lg.turn_rad, radius)
    centers, radii = threats_m(scenario)
    clearance = _segment_point_distance(p[:-1], p[1:], centers) - radii[None, :]

    for k in range(n - 1):
        if climb_deg[k] >= 0:
            entries.append(entry("segment", k, "climb_angle", climb_deg[k], v.max_climb_deg))
        else:
            entries.append(entry("segment", k, "dive_angle", -climb_deg[k], v.max_dive_deg))
        entries.append(entry("segment", k, "agl_min", agl_min[k], v.planned_agl_m))
        entries.append(entry("segment", k, "leg_length", lg.length_h_m[k], need[k] + need[k + 1]))
        for j in range(len(radii)):
            entries.append(
                entry("segment", k, "threat_clearance", clearance[k, j], v.threat_margin_m, j)
            )
    entries.extend(_zone_entries(p, scenario, "segment"))
    return CheckReport(entries=tuple(entries))


def _zone_entries(p: FloatArray, scenario: Scenario, kind: Kind) -> list[CheckEntry]:
    """`zone_clearance` of each segment of `p` (kind "segment"), or of the worst chord
    between samples ("path"), per zone whose altitude band the segment meets; the zone's
    index goes in `threat`. No-fly and inclusion zones must be cleared by the threat
    margin (zones.segment_clearance_m: negative inside a no-fly zone or outside an
    inclusion zone); entering a threat zone is a note (it is a cost, not a limit)."""
    from mission_planner.world.zones import in_band, scenario_zones, segment_clearance_m

    out: list[CheckEntry] = []
    for z, zone in enumerate(scenario_zones(scenario)):
        active = in_band(zone.spec, p[:-1, 2], p[1:, 2])
        if not active.any():
            continue
        clear = np.where(active, segment_clearance_m(zone, p[:-1], p[1:]), np.inf)
        threat = zone.spec.kind == "threat"
        limit = 0.0 if threat else scenario.vehicle.threat_margin_m
        severity: Severity = "note" if threat else "check"
        rows = np.flatnonzero(active) if kind == "segment" else [int(np.argmin(clear))]
        for k in rows:
            out.append(entry(kind, int(k), "zone_clearance", clear[k], limit, z, severity=severity))
    return out


# ------------------------------------------------------------------------------ smooth


def smooth_path(
    waypoints_enu_m: ArrayLike,
    scenario: Scenario,
    *,
    spacing_m: float = MAX_SAMPLE_SPACING_M,
    turn_radius_m: float | None = None,
) -> SmoothPath:
    """Round every corner with a circular arc of radius R_min, sampled at <= spacing_m.

    The geometry is `mission_planner.path.fillet.fillet_path` with the scenario's turn
    radius (or `turn_radius_m`) and climb and dive limits: straights keep the polyline's
    altitude, arcs climb linearly between their tangent points, and where an arc is too
    steep the altitude is raised (or lowered) just enough. A leg too short for the
    fillets at both its ends shrinks both, which tightens their radius below R_min:
    `check_smoothed` then reports the curvature. A leg without horizontal extent raises
    ValueError.
    """
    v = scenario.vehicle
    return fillet_path(
        waypoints_enu_m,
        turn_radius_m=v.turn_radius_min_m if turn_radius_m is None else turn_radius_m,
        max_climb_deg=v.max_climb_deg,
        max_dive_deg=v.max_dive_deg,
        spacing_m=spacing_m,
    )


# Turn between the waypoints a PX4 mission flies a fillet's arc by: small enough that
# PX4's switch distance (NPFG: 0.32 x ground speed x period x damping) covers each corner's
# tangent length, so the flown turn follows the arc instead of overshooting it.
PX4_ARC_STEP_DEG = 15.0


def fillet_arc_waypoints_m(
    path: SmoothPath, *, step_deg: float = PX4_ARC_STEP_DEG
) -> NDArray[np.float64]:
    """The smoothed path as waypoints: its start, each arc's tangent points with points
    between them at most `step_deg` of turn apart, and its end; positions and heights are
    the path's own (the one the checks passed), the straights left to the legs between."""
    points, distance = path.points_enu_m, path.distance_m
    out: list[NDArray[np.float64]] = [points[0]]
    for section in path.sections:
        if section.kind != "arc":
            continue
        if section.length_h_m <= 0.0:  # a turn squeezed to a point: its one sample
            out.append(points[section.first])
            continue
        n = max(1, math.ceil(abs(section.turn_deg) / step_deg - 1e-9))
        along = np.linspace(0.0, section.length_h_m, n + 1)
        span = slice(section.first, section.last + 1)
        z = np.interp(distance[section.first] + along, distance[span], points[span, 2])
        out.extend(np.column_stack([section.xy_at(along), z]))
    out.append(points[-1])
    return np.asarray(out, dtype=float)


def flies_arc_points(scenario: Scenario, profile: FirmwareProfile) -> bool:
    """Whether the mission flies the fillets as points on their arcs: the firmware switches
    waypoints by a distance of its own (PX4's NPFG) and the scenario sets no acceptance
    radius."""
    return profile.own_switch_distance and scenario.mission.acceptance_radius_m is None


def mission_waypoints_m(
    scenario: Scenario, points: ArrayLike, radius_m: float, profile: FirmwareProfile
) -> FloatArray:
    """Where the mission's waypoints are (ENU metres): the path's own, or, where it flies
    the fillets as points on their arcs (`flies_arc_points`), `fillet_arc_waypoints_m` of
    the path smoothed at `radius_m`. What the firmware flies the legs between, and so what
    mission.param's climb and sink rates are set for."""
    p = np.asarray(points, dtype=float)
    if flies_arc_points(scenario, profile):
        return fillet_arc_waypoints_m(smooth_path(p, scenario, turn_radius_m=radius_m))
    return p


def check_smoothed(smooth: SmoothPath, scenario: Scenario) -> CheckReport:
    """Check the smoothed path's samples: the worst of each quantity over the whole path.

    Curvature against 1/R_min; climb and dive between samples (over the horizontal
    distance flown); the highest altitude; the lowest height above terrain (the chords
    between samples resampled as finely as the terrain needs); and each threat's edge
    against the margin (exact distance to the chords between samples).
    """
    v = scenario.vehicle
    xyz = smooth.points_enu_m
    entries: list[CheckEntry] = []

    i = int(np.argmax(smooth.curvature_1_m))
    entries.append(
        entry("path", i, "curvature", smooth.curvature_1_m[i], 1.0 / v.turn_radius_min_m)
    )
    slope_deg = np.degrees(np.arctan2(np.diff(xyz[:, 2]), np.diff(smooth.distance_m)))
    i = int(np.argmax(slope_deg))
    entries.append(entry("path", i, "climb_angle", max(0.0, slope_deg[i]), v.max_climb_deg))
    i = int(np.argmin(slope_deg))
    entries.append(entry("path", i, "dive_angle", max(0.0, -slope_deg[i]), v.max_dive_deg))
    i = int(np.argmax(xyz[:, 2]))
    entries.append(entry("path", i, "altitude", xyz[i, 2], v.max_altitude_m))

    terrain = Terrain.of(scenario)
    samples, seg, _ = _sample_segments(xyz, terrain_sample_spacing_m(terrain))
    agl = samples[:, 2] - terrain(samples[:, 0], samples[:, 1])
    j = int(np.argmin(agl))
    entries.append(entry("path", int(seg[j]), "agl_min", agl[j], v.planned_agl_m))

    centers, radii = threats_m(scenario)
    if len(radii):
        clearance = _segment_point_distance(xyz[:-1], xyz[1:], centers) - radii[None, :]
        worst = np.argmin(clearance, axis=0)
        for k in range(len(radii)):
            entries.append(
                entry(
                    "path",
                    int(worst[k]),
                    "threat_clearance",
                    clearance[worst[k], k],
                    v.threat_margin_m,
                    k,
                )
            )
    entries.extend(_zone_entries(xyz, scenario, "path"))
    return CheckReport(entries=tuple(entries))

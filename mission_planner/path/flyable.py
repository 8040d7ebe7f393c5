"""Is a waypoint path flyable? A constraint report per waypoint and per segment, and the
turn-radius-limited path (circular fillets at the corners) that the aircraft actually flies.

Geometry and conventions are in docs/flyable.md. Everything here is a pure function on
plain data: an (N, 3) waypoint array in metres (x east, y north, z altitude AMSL) and the
validated `Scenario`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.planning.scenario import Scenario
from mission_planner.planning.terrain import Terrain

FloatArray = NDArray[np.float64]

MAX_SAMPLE_SPACING_M = 10.0
"""Largest spacing of the smoothed path's samples and of terrain samples along a segment."""

TERRAIN_SAMPLES_PER_FEATURE = 8
"""Terrain is sampled at most every `feature_size_m / 8` (and every 10 m): see docs."""

# A leg shorter than this horizontally has no heading: the aircraft cannot fly it.
_MIN_LEG_M = 1e-6
# Comparisons against limits forgive rounding, never a real excess.
_REL_TOL = 1e-6

Kind = Literal["waypoint", "segment", "path"]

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
}


@dataclass(frozen=True, kw_only=True)
class CheckEntry:
    """One measured quantity against its limit, at a waypoint, a segment or on the path.

    `index` is the waypoint index (kind "waypoint"), the segment index k for the segment
    from waypoint k to k + 1 ("segment"), or the sample index of the worst sample of the
    smoothed path ("path"). `threat` names the threat for "threat_clearance" entries.
    """

    kind: Kind
    index: int
    quantity: str
    value: float
    limit: float
    unit: str
    passed: bool
    threat: int | None = None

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
        return out


def _entry(
    kind: Kind, index: int, quantity: str, value: float, limit: float, threat: int | None = None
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
    )


@dataclass(frozen=True, kw_only=True)
class CheckReport:
    """The entries of a check, in order: waypoints, then segments (or the path's worst)."""

    entries: tuple[CheckEntry, ...]

    @property
    def passed(self) -> bool:
        return all(e.passed for e in self.entries)

    @property
    def failures(self) -> tuple[CheckEntry, ...]:
        return tuple(e for e in self.entries if not e.passed)

    def to_json(self) -> list[dict[str, Any]]:
        """The entries as plain dicts, as stored under `checks` in plan.json."""
        return [e.to_json() for e in self.entries]

    def __add__(self, other: CheckReport) -> CheckReport:
        return CheckReport(entries=self.entries + other.entries)

    def table(self, *, failures_only: bool = False) -> str:
        """A fixed-width text table, one line per entry (or per failing entry)."""
        rows = self.failures if failures_only else self.entries
        header = ("kind", "index", "quantity", "value", "", "limit", "unit", "result")
        lines = [header]
        for e in rows:
            quantity = e.quantity if e.threat is None else f"{e.quantity}[{e.threat}]"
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
                    "pass" if e.passed else "FAIL",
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


def _number(value: float) -> str:
    if value != 0 and abs(value) < 0.01:
        return f"{value:.3e}"
    return f"{value:.2f}"


# ---------------------------------------------------------------------------- geometry


@dataclass(frozen=True, kw_only=True, eq=False)
class _Legs:
    """Horizontal geometry of a polyline's legs and corners."""

    delta: FloatArray  # (S, 3) leg vectors
    length_h: FloatArray  # (S,) horizontal lengths
    heading: FloatArray  # (S,) radians from east, counter-clockwise
    turn: FloatArray  # (N,) signed heading change at each waypoint, + left; 0 at the ends


def _as_polyline(waypoints_enu_m: ArrayLike) -> FloatArray:
    p = np.asarray(waypoints_enu_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise ValueError(f"expected an (N, 3) waypoint array with N >= 2, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError("waypoints must be finite numbers")
    return p


def _legs(p: FloatArray) -> _Legs:
    delta = np.diff(p, axis=0)
    length_h = np.hypot(delta[:, 0], delta[:, 1])
    heading = np.arctan2(delta[:, 1], delta[:, 0])
    # A leg without horizontal extent has no heading of its own: the turn is measured
    # between the flyable legs around it (forward fill, then back fill).
    ok = length_h > _MIN_LEG_M
    if ok.any() and not ok.all():
        idx = np.where(ok, np.arange(len(ok)), -1)
        idx = np.maximum.accumulate(idx)
        idx[idx < 0] = int(np.argmax(ok))
        heading = heading[idx]
    turn = np.zeros(len(p))
    turn[1:-1] = (np.diff(heading) + np.pi) % (2 * np.pi) - np.pi
    return _Legs(delta=delta, length_h=length_h, heading=heading, turn=turn)


def tangent_lengths_m(turn_rad: ArrayLike, radius_m: float) -> FloatArray:
    """R tan(|dpsi| / 2): the leg a fillet of radius R uses on each side of its corner."""
    return radius_m * np.tan(np.abs(np.asarray(turn_rad, dtype=float)) / 2)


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
    ab = (b - a)[:, None, :2]
    ac = c[None, :, :2] - a[:, None, :2]
    l2 = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum(ac * ab, axis=-1) / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
    return np.asarray(np.linalg.norm(ac - t[..., None] * ab, axis=-1), dtype=float)


def _threats_m(scenario: Scenario) -> tuple[FloatArray, FloatArray]:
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
    p = _as_polyline(waypoints_enu_m)
    v = scenario.vehicle
    radius = v.turn_radius_min_m
    legs = _legs(p)
    n = len(p)
    entries: list[CheckEntry] = []

    turn_deg = np.degrees(np.abs(legs.turn))
    for i in range(n):
        if 0 < i < n - 1:
            entries.append(_entry("waypoint", i, "turn_angle", turn_deg[i], v.max_turn_deg))
        entries.append(_entry("waypoint", i, "altitude", p[i, 2], v.max_altitude_m))

    terrain = Terrain.of(scenario)
    samples, _, starts = _sample_segments(p, terrain_sample_spacing_m(terrain))
    agl = samples[:, 2] - terrain(samples[:, 0], samples[:, 1])
    agl_min = np.minimum.reduceat(agl, starts)

    climb_deg = np.degrees(np.arctan2(legs.delta[:, 2], legs.length_h))
    need = tangent_lengths_m(legs.turn, radius)
    centers, radii = _threats_m(scenario)
    clearance = _segment_point_distance(p[:-1], p[1:], centers) - radii[None, :]

    for k in range(n - 1):
        if climb_deg[k] >= 0:
            entries.append(_entry("segment", k, "climb_angle", climb_deg[k], v.max_climb_deg))
        else:
            entries.append(_entry("segment", k, "dive_angle", -climb_deg[k], v.max_dive_deg))
        entries.append(_entry("segment", k, "agl_min", agl_min[k], v.min_agl_m))
        entries.append(_entry("segment", k, "leg_length", legs.length_h[k], need[k] + need[k + 1]))
        for j in range(len(radii)):
            entries.append(
                _entry("segment", k, "threat_clearance", clearance[k, j], v.threat_margin_m, j)
            )
    return CheckReport(entries=tuple(entries))


# ------------------------------------------------------------------------------ smooth


@dataclass(frozen=True, kw_only=True)
class Section:
    """A straight or a circular arc of the smoothed path.

    `first` and `last` are the indexes of its first and last samples (inclusive; a
    section shares its boundary sample with its neighbours). For an arc, `waypoint` is
    the corner it rounds; for a straight, `waypoint` is the segment it lies on.
    """

    kind: Literal["straight", "arc"]
    first: int
    last: int
    waypoint: int
    radius_m: float  # math.inf for a straight
    turn_deg: float  # signed heading change, + left (counter-clockwise); 0 for a straight
    length_h_m: float  # horizontal length


AltitudeProfile = Literal["polyline", "raised", "lowered", "unresolved"]


@dataclass(frozen=True, kw_only=True, eq=False)
class SmoothPath:
    """The path the aircraft flies: straights along the legs, arcs at the corners.

    `curvature_1_m` is the horizontal (plan-view) curvature magnitude at each sample, the
    one the bank angle limits; samples on an arc, its tangent points included, carry
    1/radius and `on_turn` True. `distance_m` is the horizontal distance flown from the
    start along the path (exact on arcs, not the chord between samples).
    `altitude_profile` says how the altitude was fitted to the climb and dive limits:
    "polyline" (the reference: the polyline's altitude on the straights, linear along
    each arc), "raised" or "lowered" (the reference moved as little as needed, in one
    direction only), or "unresolved" (the reference, which breaks a limit).
    """

    points_enu_m: FloatArray
    distance_m: FloatArray
    curvature_1_m: FloatArray
    on_turn: NDArray[np.bool_]
    turn_radius_min_m: float
    sections: tuple[Section, ...]
    altitude_profile: AltitudeProfile = "polyline"

    @property
    def length_m(self) -> float:
        """Length of the sampled path in 3-D."""
        return float(np.linalg.norm(np.diff(self.points_enu_m, axis=0), axis=1).sum())


def smooth_path(
    waypoints_enu_m: ArrayLike,
    scenario: Scenario,
    *,
    spacing_m: float = MAX_SAMPLE_SPACING_M,
) -> SmoothPath:
    """Round every corner with a circular arc of radius R_min, sampled at <= spacing_m.

    The tangent points lie R_min tan(dpsi/2) before and after the waypoint on its legs;
    straights keep the polyline's altitude exactly, and along an arc the altitude goes
    linearly (in arc length) from the polyline's altitude at one tangent point to the
    other. Where that makes an arc climb or dive too steeply, the altitude is raised
    just enough around it (see `_altitude_profile`). Where a leg is too short for the
    fillets at both its ends, both are shrunk in proportion so they meet, which tightens
    their radius below R_min: `check_smoothed` then reports the curvature. A leg without
    horizontal extent raises ValueError.
    """
    p = _as_polyline(waypoints_enu_m)
    if not spacing_m > 0:
        raise ValueError(f"spacing_m must be positive, got {spacing_m}")
    legs = _legs(p)
    short = np.flatnonzero(legs.length_h <= _MIN_LEG_M)
    if short.size:
        k = int(short[0])
        raise ValueError(f"segment {k} (waypoint {k} to {k + 1}) has no horizontal length")
    r_min = scenario.vehicle.turn_radius_min_m
    n = len(p)
    # Keep clear of the exact reversal, where tan(dpsi/2) has no finite value.
    turn = np.clip(legs.turn, -np.pi + 1e-9, np.pi - 1e-9)
    theta = np.abs(turn)
    need = tangent_lengths_m(turn, r_min)
    pair = need[:-1] + need[1:]
    fit = np.minimum(1.0, legs.length_h / np.where(pair > 0, pair, 1.0))
    scale = np.ones(n)
    scale[1:-1] = np.minimum(fit[:-1], fit[1:])
    d = need * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(theta > 0, d / np.tan(theta / 2), r_min)
    grade = legs.delta[:, 2] / legs.length_h
    u = np.stack([np.cos(legs.heading), np.sin(legs.heading)], axis=1)

    v = scenario.vehicle
    # Samples stay <= spacing_m apart in 3-D even where the altitude fit below steepens a
    # section up to the climb or dive limit.
    stretch = math.hypot(
        1.0, max(math.tan(math.radians(v.max_climb_deg)), math.tan(math.radians(v.max_dive_deg)))
    )

    def intervals(length_h: float, rise: float) -> int:
        return max(1, math.ceil(max(math.hypot(length_h, rise), length_h * stretch) / spacing_m))

    pieces: list[FloatArray] = []  # sampled points of each section, both ends included
    dist: list[FloatArray] = []
    sections: list[tuple[str, int, float, float, float]] = []

    def add(points: FloatArray, along_h: FloatArray) -> None:
        pieces.append(points)
        dist.append(along_h)

    for k in range(n - 1):
        # The straight along leg k, between the fillets at waypoints k and k + 1.
        a = np.append(p[k, :2] + d[k] * u[k], p[k, 2] + d[k] * grade[k])
        b = np.append(p[k + 1, :2] - d[k + 1] * u[k], p[k + 1, 2] - d[k + 1] * grade[k])
        length_h = max(0.0, float(legs.length_h[k] - d[k] - d[k + 1]))
        if length_h > _MIN_LEG_M:
            m = intervals(length_h, b[2] - a[2])
            t = np.linspace(0.0, 1.0, m + 1)
            add(a + t[:, None] * (b - a), t * length_h)
            sections.append(("straight", k, math.inf, 0.0, length_h))
        i = k + 1
        if i == n - 1:
            continue
        r = float(radius[i])
        if r * theta[i] <= _MIN_LEG_M:
            # No room for an arc: a negligible kink is left as it is, but a real turn
            # squeezed to a point (a reversal on a short leg) stays on record as one
            # sample of curvature 1/r, for the check to report.
            if r < r_min:
                add(b[None, :], np.zeros(1))
                sections.append(("arc", i, r, float(np.degrees(turn[i])), 0.0))
            continue
        # The arc at waypoint i: from tangent point b on leg k to the one on leg i.
        side = 1.0 if turn[i] > 0 else -1.0
        normal = np.array([-u[k, 1], u[k, 0]])  # left of the incoming heading
        centre = b[:2] + side * r * normal
        z_end = p[i, 2] + d[i] * grade[i]
        arc_h = r * float(theta[i])
        m = intervals(arc_h, z_end - b[2])
        phi = np.linspace(0.0, float(theta[i]), m + 1)
        angle = legs.heading[k] - side * np.pi / 2 + side * phi
        xy = centre + r * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        z = b[2] + (phi / theta[i]) * (z_end - b[2])
        add(np.column_stack([xy, z]), phi * r)
        sections.append(("arc", i, r, float(np.degrees(turn[i])), arc_h))

    if sum(len(piece) for piece in pieces) - len(pieces) + 1 < 2:
        raise ValueError("the path folds back onto itself: nothing is left to fly")
    # Join the sections, each sharing its first sample with the previous one's last.
    points = [pieces[0]]
    along = [dist[0]]
    bounds = [(0, len(pieces[0]) - 1)]
    offset_h = float(dist[0][-1])
    for piece, h in zip(pieces[1:], dist[1:], strict=True):
        first = bounds[-1][1]
        points.append(piece[1:])
        along.append(h[1:] + offset_h)
        offset_h += float(h[-1])
        bounds.append((first, first + len(piece) - 1))
    xyz = np.concatenate(points)
    # The polyline's ends are kept exactly (the sections reproduce them to rounding).
    xyz[0], xyz[-1] = p[0], p[-1]
    distance = np.concatenate(along)
    xyz[:, 2], profile = _altitude_profile(
        xyz[:, 2],
        distance,
        climb=math.tan(math.radians(v.max_climb_deg)),
        dive=math.tan(math.radians(v.max_dive_deg)),
    )
    curvature = np.zeros(len(xyz))
    on_turn = np.zeros(len(xyz), dtype=bool)
    out_sections = []
    for (kind, where, r, turn_deg, length_h), (first, last) in zip(sections, bounds, strict=True):
        if kind == "arc":
            curvature[first : last + 1] = 1.0 / r
            on_turn[first : last + 1] = True
        out_sections.append(
            Section(
                kind="arc" if kind == "arc" else "straight",
                first=first,
                last=last,
                waypoint=where,
                radius_m=r,
                turn_deg=turn_deg,
                length_h_m=length_h,
            )
        )
    return SmoothPath(
        points_enu_m=xyz,
        distance_m=distance,
        curvature_1_m=curvature,
        on_turn=on_turn,
        turn_radius_min_m=r_min,
        sections=tuple(out_sections),
        altitude_profile=profile,
    )


def _altitude_profile(
    z: FloatArray, distance_m: FloatArray, *, climb: float, dive: float
) -> tuple[FloatArray, AltitudeProfile]:
    """Make the altitude profile climb and dive within limits, keeping its ends.

    `z` is the reference: the polyline's altitude on the straights, linear over each arc.
    An arc is shorter than the two tangent lengths it replaces, so it climbs
    2 tan(theta/2) / theta times steeper than the legs around it. Where that breaks a
    limit, take the lowest profile at or above the reference that keeps the limits
    (climb earlier on the straight before): altitude only ever gained, so height above
    terrain never lost. If that would move the start or the goal, take the highest
    profile at or below the reference instead (finish the climb later); if neither
    keeps both ends, keep the reference, and `check_smoothed` reports its climb or dive.
    """
    s = distance_m

    def envelope(sign: float) -> FloatArray:
        # sign +1: the least profile >= z, max over j of z_j minus the dive from s_j
        # (forward) and the climb to s_j (backward); sign -1 mirrors it. The backward
        # pass keeps what the forward pass enforced, so one pass each way suffices.
        down, up = (dive, climb) if sign > 0 else (climb, dive)
        out = np.maximum.accumulate(sign * z + down * s) - down * s
        out = sign * (np.maximum.accumulate((out - up * s)[::-1])[::-1] + up * s)
        # Where nothing moved but rounding in the sums, keep the reference to the bit.
        return np.where(np.abs(out - z) <= 1e-12 * np.maximum(1.0, np.abs(z)), z, out)

    slack = _REL_TOL * max(climb, dive)

    def within(profile: FloatArray) -> bool:
        slope = np.diff(profile) / np.diff(s)
        return bool(slope.max() <= climb + slack and -slope.min() <= dive + slack)

    if within(z):
        return z, "polyline"
    fits: tuple[tuple[float, AltitudeProfile], ...] = ((1.0, "raised"), (-1.0, "lowered"))
    for sign, name in fits:
        candidate = envelope(sign)
        ends = max(abs(candidate[0] - z[0]), abs(candidate[-1] - z[-1]))
        if ends <= 1e-6:
            # Put the ends back to the bit; a move that small may still have been what
            # kept the limits, so check again.
            candidate[0], candidate[-1] = z[0], z[-1]
            if within(candidate):
                return candidate, name
    return z, "unresolved"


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
        _entry("path", i, "curvature", smooth.curvature_1_m[i], 1.0 / v.turn_radius_min_m)
    )
    slope_deg = np.degrees(np.arctan2(np.diff(xyz[:, 2]), np.diff(smooth.distance_m)))
    i = int(np.argmax(slope_deg))
    entries.append(_entry("path", i, "climb_angle", max(0.0, slope_deg[i]), v.max_climb_deg))
    i = int(np.argmin(slope_deg))
    entries.append(_entry("path", i, "dive_angle", max(0.0, -slope_deg[i]), v.max_dive_deg))
    i = int(np.argmax(xyz[:, 2]))
    entries.append(_entry("path", i, "altitude", xyz[i, 2], v.max_altitude_m))

    terrain = Terrain.of(scenario)
    samples, seg, _ = _sample_segments(xyz, terrain_sample_spacing_m(terrain))
    agl = samples[:, 2] - terrain(samples[:, 0], samples[:, 1])
    j = int(np.argmin(agl))
    entries.append(_entry("path", int(seg[j]), "agl_min", agl[j], v.min_agl_m))

    centers, radii = _threats_m(scenario)
    if len(radii):
        clearance = _segment_point_distance(xyz[:-1], xyz[1:], centers) - radii[None, :]
        worst = np.argmin(clearance, axis=0)
        for k in range(len(radii)):
            entries.append(
                _entry(
                    "path",
                    int(worst[k]),
                    "threat_clearance",
                    clearance[worst[k], k],
                    v.threat_margin_m,
                    k,
                )
            )
    return CheckReport(entries=tuple(entries))

"""The fillet geometry, once: straight legs joined at each corner by a circular arc of the
turn radius, and the altitude profile along that path.

The checks and smoothing (`flyable`), the mission builder's acceptance radii, the
flight's guidance reference and its scoring reference all take their geometry from
here; the planner's compiled kernel keeps a copy of the turn angle and tangent length
for speed, and tests/test_fillet.py checks that the two agree. Pure functions on numpy
arrays: (N, 3) waypoints in metres (x east, y north, z altitude AMSL), headings in
radians counter-clockwise from east, turns signed (+ left). See docs/flyable.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.errors import InputError

FloatArray = NDArray[np.float64]

SAMPLE_SPACING_M = 10.0
"""Default largest spacing, in 3-D, of the smoothed path's samples."""

MIN_LEG_M = 1e-6
"""A leg shorter than this horizontally has no heading: the aircraft cannot fly it."""

LIMIT_REL_TOL = 1e-6
"""Relative slack of every comparison against a limit: rounding never fails a check."""

# Keep clear of the exact reversal, where tan(dpsi/2) has no finite value.
_REVERSAL_MARGIN_RAD = 1e-9

AltitudeProfile = Literal["polyline", "raised", "lowered", "unresolved"]


def as_polyline(waypoints_enu_m: ArrayLike) -> FloatArray:
    """The waypoints as a finite (N, 3) float array, N >= 2; InputError otherwise."""
    p = np.asarray(waypoints_enu_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise InputError(
            f"expected an (N, 3) waypoint array with N >= 2, got shape {p.shape}",
            field="waypoints_enu_m",
        )
    if not np.isfinite(p).all():
        raise InputError("waypoints must be finite numbers", field="waypoints_enu_m")
    return p


# ------------------------------------------------------------------------- corners


@dataclass(frozen=True, kw_only=True, eq=False)
class Legs:
    """Horizontal geometry of a polyline's legs and corners."""

    delta_m: FloatArray  # (S, 3) leg vectors
    length_h_m: FloatArray  # (S,) horizontal lengths
    heading_rad: FloatArray  # (S,) from east, counter-clockwise
    turn_rad: FloatArray  # (N,) signed heading change at each waypoint, + left; 0 at the ends


def legs(waypoints_enu_m: ArrayLike) -> Legs:
    """Headings of the legs and the turn at each waypoint, wrapped to [-pi, pi).

    A leg without horizontal extent has no heading of its own: the turn is measured
    between the flyable legs around it (its heading is the previous leg's, or the next
    one's at the start).
    """
    p = as_polyline(waypoints_enu_m)
    delta = np.diff(p, axis=0)
    length_h = np.hypot(delta[:, 0], delta[:, 1])
    heading = np.arctan2(delta[:, 1], delta[:, 0])
    ok = length_h > MIN_LEG_M
    if ok.any() and not ok.all():
        idx = np.where(ok, np.arange(len(ok)), -1)
        idx = np.maximum.accumulate(idx)
        idx[idx < 0] = int(np.argmax(ok))
        heading = heading[idx]
    turn = np.zeros(len(p))
    turn[1:-1] = (np.diff(heading) + np.pi) % (2 * np.pi) - np.pi
    return Legs(delta_m=delta, length_h_m=length_h, heading_rad=heading, turn_rad=turn)


def turn_angles_rad(waypoints_enu_m: ArrayLike) -> FloatArray:
    """Signed horizontal heading change at each waypoint (+ left), 0 at start and goal."""
    return legs(waypoints_enu_m).turn_rad


def tangent_lengths_m(turn_rad: ArrayLike, radius_m: float) -> FloatArray:
    """R tan(|dpsi| / 2): the leg a fillet of radius R uses on each side of its corner."""
    return radius_m * np.tan(np.abs(np.asarray(turn_rad, dtype=float)) / 2)


@dataclass(frozen=True, kw_only=True, eq=False)
class Corners:
    """The fillet at each waypoint of a polyline (none at the start and the goal).

    Where a leg is too short for the fillets at both its ends, both are shrunk by the
    same factor so that they meet (a corner takes the smaller factor of its two legs):
    `tangent_m` and `radius_m` are then below R tan(theta/2) and R. The tangent points
    carry the polyline's own altitude there; at start and goal they are the waypoint.
    """

    legs: Legs
    turn_rad: FloatArray  # (N,) signed, + left, kept just short of +-pi
    tangent_m: FloatArray  # (N,) horizontal distance from the waypoint to each tangent point
    radius_m: FloatArray  # (N,) the arc's radius (the nominal radius where there is no turn)
    arc_start_m: FloatArray  # (N, 3) tangent point on the incoming leg
    arc_end_m: FloatArray  # (N, 3) tangent point on the outgoing leg
    centre_m: FloatArray  # (N, 2) arc centre (the waypoint itself at start and goal)

    @property
    def arc_length_h_m(self) -> FloatArray:
        """Horizontal length of each arc: radius times |turn|."""
        return np.asarray(self.radius_m * np.abs(self.turn_rad), dtype=float)


def corners(waypoints_enu_m: ArrayLike, turn_radius_m: float) -> Corners:
    """The fillets of radius `turn_radius_m` at the corners of a waypoint polyline.

    A leg without horizontal extent leaves no room for a fillet at either of its ends.
    """
    p = as_polyline(waypoints_enu_m)
    if not turn_radius_m > 0:
        raise InputError(f"expected a positive radius, got {turn_radius_m}", field="turn_radius_m")
    lg = legs(p)
    n = len(p)
    turn = np.clip(lg.turn_rad, -np.pi + _REVERSAL_MARGIN_RAD, np.pi - _REVERSAL_MARGIN_RAD)
    theta = np.abs(turn)
    need = tangent_lengths_m(turn, turn_radius_m)
    pair = need[:-1] + need[1:]
    fit = np.minimum(1.0, lg.length_h_m / np.where(pair > 0, pair, 1.0))
    scale = np.ones(n)
    scale[1:-1] = np.minimum(fit[:-1], fit[1:])
    d = need * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(theta > 0, d / np.tan(theta / 2), turn_radius_m)
        grade = np.where(lg.length_h_m > 0, lg.delta_m[:, 2] / lg.length_h_m, 0.0)
    u = np.stack([np.cos(lg.heading_rad), np.sin(lg.heading_rad)], axis=1)
    step = np.column_stack([u, grade])  # per leg: xyz change per horizontal metre
    start = p.copy()
    end = p.copy()
    start[1:] = p[1:] - d[1:, None] * step
    end[:-1] = p[:-1] + d[:-1, None] * step
    start[0], end[-1] = p[0], p[-1]
    centre = p[:, :2].copy()
    side = np.sign(turn[1:-1])
    normal = np.column_stack([-u[:-1, 1], u[:-1, 0]])  # left of the incoming heading
    centre[1:-1] = start[1:-1, :2] + (side * radius[1:-1])[:, None] * normal
    return Corners(
        legs=lg,
        turn_rad=turn,
        tangent_m=d,
        radius_m=radius,
        arc_start_m=start,
        arc_end_m=end,
        centre_m=centre,
    )


# -------------------------------------------------------------------- smoothed path


@dataclass(frozen=True, kw_only=True)
class Section:
    """A straight or a circular arc of the smoothed path, with its exact plan geometry.

    `first` and `last` are the indexes of its first and last samples (inclusive; a
    section shares its boundary sample with its neighbours). For an arc, `waypoint` is
    the corner it rounds; for a straight, `waypoint` is the segment it lies on.
    `start_enu_m` is where it begins (x, y), `heading_rad` the heading there, and
    `centre_enu_m` an arc's centre (None for a straight).
    """

    kind: Literal["straight", "arc"]
    first: int
    last: int
    waypoint: int
    radius_m: float  # math.inf for a straight
    turn_deg: float  # signed heading change, + left (counter-clockwise); 0 for a straight
    length_h_m: float  # horizontal length
    start_enu_m: tuple[float, float]
    heading_rad: float
    centre_enu_m: tuple[float, float] | None = None

    @property
    def side(self) -> float:
        """+1 for a left (counter-clockwise) arc, -1 for a right one, 0 for a straight."""
        return float(np.sign(self.turn_deg)) if self.kind == "arc" else 0.0

    @property
    def start_angle_rad(self) -> float:
        """An arc's polar angle of its start point about its centre."""
        return self.heading_rad - self.side * math.pi / 2

    def xy_at(self, along_h_m: ArrayLike) -> FloatArray:
        """Plan position (..., 2) at horizontal distances from the section's start."""
        u = np.asarray(along_h_m, dtype=float)
        if self.centre_enu_m is None:
            x0, y0 = self.start_enu_m
            return np.stack(
                [x0 + u * math.cos(self.heading_rad), y0 + u * math.sin(self.heading_rad)],
                axis=-1,
            )
        cx, cy = self.centre_enu_m
        angle = self.start_angle_rad + self.side * u / self.radius_m
        return np.stack(
            [cx + self.radius_m * np.cos(angle), cy + self.radius_m * np.sin(angle)], axis=-1
        )


@dataclass(frozen=True, kw_only=True, eq=False)
class SmoothPath:
    """The path the aircraft flies: straights along the legs, arcs at the corners.

    `curvature_1_m` is the horizontal (plan-view) curvature magnitude at each sample, the
    one the bank angle limits; samples on an arc, its tangent points included, carry
    1/radius and `on_turn` True. `distance_m` is the horizontal distance flown from the
    start along the path (exact on arcs, not the chord between samples);
    `waypoint_distance_m` is that distance at each waypoint's finish line (the start,
    each fillet's midpoint, the goal). `altitude_profile` says how the altitude was
    fitted to the climb and dive limits: "polyline" (the reference: the polyline's
    altitude on the straights, linear along each arc), "raised" or "lowered" (the
    reference moved as little as needed, in one direction only), or "unresolved" (the
    reference, which breaks a limit). Between samples the path is their chord in
    altitude, and the sections' exact plan geometry.
    """

    points_enu_m: FloatArray
    distance_m: FloatArray
    curvature_1_m: FloatArray
    on_turn: NDArray[np.bool_]
    turn_radius_min_m: float
    sections: tuple[Section, ...]
    waypoint_distance_m: FloatArray
    altitude_profile: AltitudeProfile = "polyline"

    @property
    def length_m(self) -> float:
        """Length of the sampled path in 3-D."""
        return float(np.linalg.norm(np.diff(self.points_enu_m, axis=0), axis=1).sum())


def fillet_path(
    waypoints_enu_m: ArrayLike,
    *,
    turn_radius_m: float,
    max_climb_deg: float | None = None,
    max_dive_deg: float | None = None,
    spacing_m: float = SAMPLE_SPACING_M,
) -> SmoothPath:
    """Round every corner with a circular arc of `turn_radius_m`, sampled at <= spacing_m.

    The tangent points lie R tan(dpsi/2) before and after the waypoint on its legs;
    straights keep the polyline's altitude exactly, and along an arc the altitude goes
    linearly (in arc length) from the polyline's altitude at one tangent point to the
    other. Where that makes an arc climb or dive beyond `max_climb_deg` / `max_dive_deg`,
    the altitude is fitted (`altitude_profile`); without them (give both or neither) it is
    the reference. A
    leg too short for its fillets shrinks them (`corners`); a leg without horizontal
    extent raises InputError.
    """
    p = as_polyline(waypoints_enu_m)
    if not spacing_m > 0:
        raise InputError(f"expected a positive spacing, got {spacing_m}", field="spacing_m")
    c = corners(p, turn_radius_m)
    short = np.flatnonzero(c.legs.length_h_m <= MIN_LEG_M)
    if short.size:
        k = int(short[0])
        raise InputError(f"segment {k} (waypoint {k} to {k + 1}) has no horizontal length")
    if (max_climb_deg is None) != (max_dive_deg is None):
        raise InputError(
            "give both the climb and the dive limit, or neither", field="max_climb_deg"
        )
    limited = max_climb_deg is not None and max_dive_deg is not None
    climb = math.tan(math.radians(max_climb_deg)) if max_climb_deg is not None else math.inf
    dive = math.tan(math.radians(max_dive_deg)) if max_dive_deg is not None else math.inf
    # Samples stay <= spacing_m apart in 3-D even where the altitude fit steepens a
    # section up to the climb or dive limit.
    stretch = math.hypot(1.0, max(climb, dive)) if limited else 1.0
    laid = _SectionSamples(spacing_m=spacing_m, stretch=stretch)
    waypoint_distance = _lay_sections(laid, c, turn_radius_m)
    xyz, distance, bounds = laid.joined()
    # The polyline's ends are kept exactly (the sections reproduce them to rounding).
    xyz[0], xyz[-1] = p[0], p[-1]
    waypoint_distance[-1] = distance[-1]
    profile: AltitudeProfile = "polyline"
    if limited:
        xyz[:, 2], profile = altitude_profile(xyz[:, 2], distance, climb=climb, dive=dive)
    curvature = np.zeros(len(xyz))
    on_turn = np.zeros(len(xyz), dtype=bool)
    placed = []
    for section, (first, last) in zip(laid.sections, bounds, strict=True):
        if section.kind == "arc":
            curvature[first : last + 1] = 1.0 / section.radius_m
            on_turn[first : last + 1] = True
        placed.append(replace(section, first=first, last=last))
    return SmoothPath(
        points_enu_m=xyz,
        distance_m=distance,
        curvature_1_m=curvature,
        on_turn=on_turn,
        turn_radius_min_m=float(turn_radius_m),
        sections=tuple(placed),
        waypoint_distance_m=waypoint_distance,
        altitude_profile=profile,
    )


@dataclass(kw_only=True)
class _SectionSamples:
    """The sections of a filleted path as they are laid end to end, each sampled (both
    ends included) no farther apart than `spacing_m` in 3-D, even where the altitude fit
    steepens it by up to `stretch`."""

    spacing_m: float
    stretch: float
    pieces: list[FloatArray] = field(default_factory=list)  # each section's points
    dist: list[FloatArray] = field(default_factory=list)  # and horizontal distances
    sections: list[Section] = field(default_factory=list)
    offset_m: float = 0.0  # horizontal distance flown to the start of the next section

    def add(self, section: Section, z0: float, z1: float) -> None:
        """The section, its altitude going linearly from z0 to z1."""
        length_h = section.length_h_m
        m = max(
            1,
            math.ceil(max(math.hypot(length_h, z1 - z0), length_h * self.stretch) / self.spacing_m),
        )
        along = np.linspace(0.0, length_h, m + 1)
        z = z0 + np.linspace(0.0, 1.0, m + 1) * (z1 - z0)
        self.pieces.append(np.column_stack([section.xy_at(along), z]))
        self.dist.append(along)
        self.sections.append(section)
        self.offset_m += length_h

    def add_point(self, section: Section, at: FloatArray) -> None:
        """A section squeezed to the one sample `at`."""
        self.pieces.append(at[None, :].copy())
        self.dist.append(np.zeros(1))
        self.sections.append(section)

    def joined(self) -> tuple[FloatArray, FloatArray, list[tuple[int, int]]]:
        """(points, horizontal distance, each section's first and last sample): the
        sections joined, each sharing its first sample with the previous one's last."""
        pieces, dist = self.pieces, self.dist
        if sum(len(piece) for piece in pieces) - len(pieces) + 1 < 2:
            raise InputError("the path folds back onto itself: nothing is left to fly")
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
        return np.concatenate(points), np.concatenate(along), bounds


def _lay_sections(laid: _SectionSamples, c: Corners, turn_radius_m: float) -> FloatArray:
    """Lay each leg's straight and each corner's arc into `laid`, in flying order; the
    horizontal distance along the path at each waypoint (the last one left 0)."""
    lg = c.legs
    n = len(c.turn_rad)
    theta = np.abs(c.turn_rad)
    waypoint_distance = np.zeros(n)
    for k in range(n - 1):
        # The straight along leg k, between the fillets at waypoints k and k + 1.
        a, b = c.arc_end_m[k], c.arc_start_m[k + 1]
        length_h = max(0.0, float(lg.length_h_m[k] - c.tangent_m[k] - c.tangent_m[k + 1]))
        if length_h > MIN_LEG_M:
            straight = Section(
                kind="straight",
                first=0,
                last=0,
                waypoint=k,
                radius_m=math.inf,
                turn_deg=0.0,
                length_h_m=length_h,
                start_enu_m=(float(a[0]), float(a[1])),
                heading_rad=float(lg.heading_rad[k]),
            )
            laid.add(straight, float(a[2]), float(b[2]))
        i = k + 1
        if i == n - 1:
            continue
        r = float(c.radius_m[i])
        arc_h = r * float(theta[i])
        squeezed = arc_h <= MIN_LEG_M
        if squeezed and not r < turn_radius_m:
            # A negligible kink is left as it is.
            waypoint_distance[i] = laid.offset_m
            continue
        # The arc at waypoint i: from tangent point b on leg k to the one on leg i. A
        # real turn squeezed to a point (a reversal on a short leg) stays on record as
        # one sample of curvature 1/r, for the check to report.
        arc = Section(
            kind="arc",
            first=0,
            last=0,
            waypoint=i,
            radius_m=r,
            turn_deg=float(np.degrees(c.turn_rad[i])),
            length_h_m=0.0 if squeezed else arc_h,
            start_enu_m=(float(b[0]), float(b[1])),
            heading_rad=float(lg.heading_rad[k]),
            centre_enu_m=(float(c.centre_m[i, 0]), float(c.centre_m[i, 1])),
        )
        waypoint_distance[i] = laid.offset_m + arc.length_h_m / 2
        if squeezed:
            laid.add_point(arc, b)
        else:
            laid.add(arc, float(b[2]), float(c.arc_end_m[i, 2]))
    return waypoint_distance


# ------------------------------------------------------------------ altitude profile


def altitude_profile(
    z: FloatArray, distance_m: FloatArray, *, climb: float, dive: float
) -> tuple[FloatArray, AltitudeProfile]:
    """Make the altitude profile climb and dive within limits (tangents), keeping its ends.

    `z` is the reference: the polyline's altitude on the straights, linear over each arc.
    An arc is shorter than the two tangent lengths it replaces, so it climbs
    2 tan(theta/2) / theta times steeper than the legs around it. Where that breaks a
    limit, take the lowest profile at or above the reference that keeps the limits
    (climb earlier on the straight before): altitude only ever gained, so height above
    terrain never lost. If that would move the start or the goal, take the highest
    profile at or below the reference instead (finish the climb later); if neither
    keeps both ends, keep the reference, and the check of the smoothed path reports it.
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

    slack = LIMIT_REL_TOL * max(climb, dive)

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

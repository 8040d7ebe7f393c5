"""The flown path of a route, as analytic lines and arcs, and a tracker on it.

The path is the smoothed path the checks verified (`mission_planner.path.fillet`, via
`mission_planner.path.flyable.smooth_path`): its sections become lines and arcs here so
the tracker's per-step work is a few float operations, and its altitude is the checked
samples' own profile (linear between samples), so the guidance follows, point for point,
the reference the flight is scored against.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.path.fillet import SmoothPath, fillet_path

_LINE, _ARC = 0, 1


@dataclass(frozen=True, slots=True)
class _Piece:
    kind: int
    s0: float  # station of its start, metres along the path
    length: float
    ax: float  # line: start point; arc: centre
    ay: float
    ux: float  # line: unit direction; arc: (start angle, 0)
    uy: float
    radius: float  # arc only
    turn: float  # arc: +1 counter-clockwise (left), -1 clockwise (right)


@dataclass(frozen=True, eq=False)
class FilletPath:
    """Lines and arcs with stations (horizontal metres along the path from its start).

    `stations_m` is the finish line of each route point (the start, each fillet's
    midpoint, the end); `reference_m` the smoothed path's samples, at stations
    `reference_station_m`, whose altitudes `altitude_at` interpolates.
    """

    pieces: tuple[_Piece, ...]
    stations_m: tuple[float, ...]
    reference_m: NDArray[np.float64]
    reference_station_m: tuple[float, ...]
    reference_altitude_m: tuple[float, ...]
    length_m: float

    @classmethod
    def of(cls, smooth: SmoothPath) -> FilletPath:
        """The smoothed path as the tracker follows it."""
        pieces: list[_Piece] = []
        distance = smooth.distance_m
        for section in smooth.sections:
            if section.length_h_m <= 0.0:
                continue  # a fillet squeezed to a point: the lines either side meet there
            s0 = float(distance[section.first])
            x0, y0 = section.start_enu_m
            if section.centre_enu_m is None:
                ux, uy = math.cos(section.heading_rad), math.sin(section.heading_rad)
                pieces.append(_Piece(_LINE, s0, section.length_h_m, x0, y0, ux, uy, 0.0, 0.0))
            else:
                cx, cy = section.centre_enu_m
                pieces.append(
                    _Piece(
                        _ARC,
                        s0,
                        section.length_h_m,
                        cx,
                        cy,
                        section.start_angle_rad,
                        0.0,
                        section.radius_m,
                        section.side,
                    )
                )
        if not pieces:
            raise ValueError("the path has no length to fly")
        return cls(
            pieces=tuple(pieces),
            stations_m=tuple(float(s) for s in smooth.waypoint_distance_m),
            reference_m=smooth.points_enu_m,
            reference_station_m=tuple(float(s) for s in distance),
            reference_altitude_m=tuple(float(z) for z in smooth.points_enu_m[:, 2]),
            length_m=float(distance[-1]),
        )

    @classmethod
    def build(
        cls,
        points_m: ArrayLike,
        turn_radius_m: float,
        *,
        max_climb_deg: float | None = None,
        max_dive_deg: float | None = None,
    ) -> FilletPath:
        """Fillet the polyline `points_m` (N, 3) with arcs of (at most) `turn_radius_m`.

        With the climb and dive limits the altitude is fitted as `smooth_path` fits it;
        without them it is the reference profile (the polyline's on the straights).
        """
        return cls.of(
            fillet_path(
                points_m,
                turn_radius_m=turn_radius_m,
                max_climb_deg=max_climb_deg,
                max_dive_deg=max_dive_deg,
            )
        )

    def point_at(self, station_m: float, hint: int = 0) -> tuple[float, float, int]:
        """(x, y) at a station (beyond the ends, on the end lines extended) and its piece."""
        k = hint
        last = len(self.pieces) - 1
        while k < last and station_m > self.pieces[k].s0 + self.pieces[k].length:
            k += 1
        piece = self.pieces[k]
        u = station_m - piece.s0
        if piece.kind == _LINE:
            return piece.ax + u * piece.ux, piece.ay + u * piece.uy, k
        a = piece.ux + piece.turn * u / piece.radius
        return piece.ax + piece.radius * math.cos(a), piece.ay + piece.radius * math.sin(a), k

    def altitude_at(self, station_m: float) -> tuple[float, float]:
        """Altitude AMSL and its slope dz/ds at a station (held beyond the ends)."""
        st, z = self.reference_station_m, self.reference_altitude_m
        i = bisect.bisect_right(st, station_m) - 1
        if i < 0:
            return z[0], 0.0
        if i >= len(st) - 1:
            return z[-1], 0.0
        z0, z1 = z[i], z[i + 1]
        slope = (z1 - z0) / (st[i + 1] - st[i])
        return z0 + slope * (station_m - st[i]), slope

    def points_at(self, stations_m: ArrayLike) -> NDArray[np.float64]:
        """(M, 3) points of the path at increasing stations."""
        out = []
        k = 0
        for s in np.asarray(stations_m, dtype=float):
            x, y, k = self.point_at(float(s), k)
            out.append((x, y, self.altitude_at(float(s))[0]))
        return np.array(out, dtype=float).reshape(-1, 3)

    def sample(self, step_m: float = 5.0) -> NDArray[np.float64]:
        """The path as (M, 3) points no more than `step_m` apart, both ends included."""
        count = max(math.ceil(self.length_m / step_m), 1)
        return self.points_at(np.linspace(0.0, self.length_m, count + 1))


class PathTracker:
    """Follows progress along a FilletPath: station, signed cross-track error, curvature."""

    def __init__(self, path: FilletPath) -> None:
        self.path = path
        self.piece = 0
        self.station_m = 0.0
        self.cross_track_m = 0.0  # positive: the aircraft is left of the path
        self.beyond_end_m = 0.0  # along-track distance past the path's end

    def update(self, x: float, y: float) -> None:
        pieces = self.path.pieces
        last = len(pieces) - 1
        while True:
            piece = pieces[self.piece]
            if piece.kind == _LINE:
                dx, dy = x - piece.ax, y - piece.ay
                u = dx * piece.ux + dy * piece.uy
                lateral = piece.ux * dy - piece.uy * dx
            else:
                dx, dy = x - piece.ax, y - piece.ay
                a = math.atan2(dy, dx)
                # Angle travelled along the arc, wrapped so points just before it read < 0.
                swept = ((a - piece.ux) * piece.turn + 0.5 * math.pi) % (2 * math.pi)
                u = (swept - 0.5 * math.pi) * piece.radius
                lateral = piece.turn * (piece.radius - math.hypot(dx, dy))
            if u > piece.length and self.piece < last:
                self.piece += 1
                continue
            break
        self.cross_track_m = lateral
        self.beyond_end_m = max(u - piece.length, 0.0) if self.piece == last else 0.0
        self.station_m = piece.s0 + min(max(u, 0.0), piece.length) + self.beyond_end_m

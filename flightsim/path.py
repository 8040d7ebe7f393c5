"""The flown path of a route: straight legs joined by circular fillets, and a tracker on it.

Each interior waypoint gets an arc of the turn radius tangent to both legs (shrunk where a
leg is too short to hold it), the smoothing the planner sizes its turns for. Altitude runs
linearly between the waypoints' stations (the arc midpoints). Geometry is kept as
analytic lines and arcs so the tracker's per-step work is a few float operations.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

_LINE, _ARC = 0, 1
# Heading changes below this are treated as straight through (no fillet).
_MIN_TURN_RAD = 1e-4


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
    pieces: tuple[_Piece, ...]
    stations_m: tuple[float, ...]  # station of each route point (waypoint)
    altitudes_m: tuple[float, ...]  # altitude AMSL of each route point
    length_m: float

    @classmethod
    def build(cls, points_m: NDArray[np.float64], turn_radius_m: float) -> FilletPath:
        """Fillet the polyline `points_m` (N, 3) with arcs of (at most) `turn_radius_m`."""
        p = np.asarray(points_m, dtype=float)
        n = len(p)
        if n < 2:
            raise ValueError("a path needs at least two points")
        legs = np.diff(p[:, :2], axis=0)
        leg_len = np.hypot(legs[:, 0], legs[:, 1])
        if np.any(leg_len < 1e-6):
            raise ValueError("two consecutive route points coincide horizontally")
        unit = legs / leg_len[:, None]
        tangent = np.zeros(n)
        angle = np.zeros(n)
        for i in range(1, n - 1):
            cross = unit[i - 1, 0] * unit[i, 1] - unit[i - 1, 1] * unit[i, 0]
            dot = float(np.clip(unit[i - 1] @ unit[i], -1.0, 1.0))
            angle[i] = math.copysign(math.acos(dot), cross)
            if abs(angle[i]) < _MIN_TURN_RAD:
                continue
            # A leg between two fillets lends each half its length; an end leg lends all.
            room_in = leg_len[i - 1] * (0.5 if i - 1 > 0 else 1.0)
            room_out = leg_len[i] * (0.5 if i + 1 < n - 1 else 1.0)
            half = min(abs(angle[i]) / 2, math.radians(89.0))
            tangent[i] = min(turn_radius_m * math.tan(half), room_in, room_out)
        pieces: list[_Piece] = []
        stations = [0.0]
        s = 0.0
        cursor = p[0, :2].copy()
        for i in range(1, n):
            end = p[i, :2] - tangent[i] * unit[i - 1] if i < n - 1 else p[i, :2]
            length = float(np.hypot(*(end - cursor)))
            if length > 1e-9:
                ux, uy = (float(v) for v in unit[i - 1])
                cx0, cy0 = (float(v) for v in cursor)
                pieces.append(_Piece(_LINE, s, length, cx0, cy0, ux, uy, 0.0, 0.0))
                s += length
            if i == n - 1:
                stations.append(s)
                break
            if tangent[i] == 0.0:
                stations.append(s)
                cursor = p[i, :2].copy()
                continue
            turn = 1.0 if angle[i] > 0 else -1.0
            radius = tangent[i] / math.tan(abs(angle[i]) / 2)
            ux, uy = unit[i - 1]
            cx, cy = end[0] - turn * uy * radius, end[1] + turn * ux * radius
            start_angle = math.atan2(end[1] - cy, end[0] - cx)
            arc = radius * abs(angle[i])
            pieces.append(_Piece(_ARC, s, arc, cx, cy, start_angle, 0.0, radius, turn))
            stations.append(s + arc / 2)
            s += arc
            cursor = p[i, :2] + tangent[i] * unit[i]
        return cls(tuple(pieces), tuple(stations), tuple(float(z) for z in p[:, 2]), s)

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
        st = self.stations_m
        i = bisect.bisect_right(st, station_m) - 1
        if i < 0:
            return self.altitudes_m[0], 0.0
        if i >= len(st) - 1:
            return self.altitudes_m[-1], 0.0
        z0, z1 = self.altitudes_m[i], self.altitudes_m[i + 1]
        slope = (z1 - z0) / max(st[i + 1] - st[i], 1e-9)
        return z0 + slope * (station_m - st[i]), slope

    def sample(self, step_m: float = 5.0) -> NDArray[np.float64]:
        """The path as (M, 3) points no more than `step_m` apart, both ends included."""
        count = max(math.ceil(self.length_m / step_m), 1)
        out = np.empty((count + 1, 3))
        k = 0
        for j, s in enumerate(np.linspace(0.0, self.length_m, count + 1)):
            x, y, k = self.point_at(float(s), k)
            out[j] = (x, y, self.altitude_at(float(s))[0])
        return out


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

"""Compiled polygon zones for the planner's inner loop: point in polygon, segment-polygon
clearance, and the zones' share of a population's cost and constraint violation.

The meaning of every number is `mission_planner.world.zones` (`segment_clearance_m`,
`zone_threat_term`), computed there with shapely; tests/test_zones.py checks that this
copy agrees with it on random polygons and segments. The corner chords are those of the
main kernel (`_kernels.evaluate_population`): between the fillet's tangent points.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mission_planner.world.zones import THREAT_FRACTIONS

KIND_NO_FLY, KIND_THREAT, KIND_INCLUSION = 0, 1, 2


@njit(cache=True, fastmath=False)
def point_in_polygon(px, py, verts, first, last):  # type: ignore[no-untyped-def]
    """Crossing-number test of p against the ring verts[first:last] (closed implicitly)."""
    inside = False
    n = last - first
    j = last - 1
    for k in range(first, last):
        xi, yi = verts[k, 0], verts[k, 1]
        xj, yj = verts[j, 0], verts[j, 1]
        if (yi > py) != (yj > py):
            x_cross = xi + (py - yi) * (xj - xi) / (yj - yi)
            if px < x_cross:
                inside = not inside
        j = k
    return inside and n >= 3


@njit(cache=True, inline="always")
def _point_segment(px, py, ax, ay, bx, by):  # type: ignore[no-untyped-def]
    abx, aby = bx - ax, by - ay
    denom = abx * abx + aby * aby
    t = 0.0
    if denom > 1e-24:
        t = min(max(((px - ax) * abx + (py - ay) * aby) / denom, 0.0), 1.0)
    dx, dy = px - (ax + t * abx), py - (ay + t * aby)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def point_boundary_distance(px, py, verts, first, last):  # type: ignore[no-untyped-def]
    best = 1e300
    j = last - 1
    for k in range(first, last):
        d = _point_segment(px, py, verts[j, 0], verts[j, 1], verts[k, 0], verts[k, 1])
        best = min(best, d)
        j = k
    return best


@njit(cache=True)
def segment_clearance(ax, ay, bx, by, verts, first, last, kind, scratch):  # type: ignore[no-untyped-def]
    """Signed clearance of segment a-b from a zone, as `zones.segment_clearance_m`:
    keep-out zones, the distance outside or minus the length inside; inclusion zones,
    the distance to the boundary inside or minus the length outside. `scratch` holds at
    least last - first + 2 floats (the crossing parameters)."""
    dx, dy = bx - ax, by - ay
    length = math.sqrt(dx * dx + dy * dy)
    m = 0
    nearest = 1e300
    j = last - 1
    for k in range(first, last):
        px, py = verts[j, 0], verts[j, 1]
        qx, qy = verts[k, 0], verts[k, 1]
        ex, ey = qx - px, qy - py
        denom = dx * ey - dy * ex
        crossed = False
        if denom != 0.0:
            t = ((px - ax) * ey - (py - ay) * ex) / denom
            u = ((px - ax) * dy - (py - ay) * dx) / denom
            if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                scratch[m] = t
                m += 1
                crossed = True
        if crossed:
            nearest = 0.0
        elif nearest > 0.0:
            d = min(
                _point_segment(ax, ay, px, py, qx, qy),
                _point_segment(bx, by, px, py, qx, qy),
                _point_segment(px, py, ax, ay, bx, by),
                _point_segment(qx, qy, ax, ay, bx, by),
            )
            nearest = min(nearest, d)
        j = k
    # Sort the crossings (few: insertion sort) and add up the pieces inside.
    for p in range(1, m):
        key = scratch[p]
        q = p - 1
        while q >= 0 and scratch[q] > key:
            scratch[q + 1] = scratch[q]
            q -= 1
        scratch[q + 1] = key
    inside_len = 0.0
    prev = 0.0
    for p in range(m + 1):
        nxt = scratch[p] if p < m else 1.0
        if nxt > prev:
            mid = 0.5 * (prev + nxt)
            if point_in_polygon(ax + mid * dx, ay + mid * dy, verts, first, last):
                inside_len += (nxt - prev) * length
        prev = max(prev, nxt)
    if kind == KIND_INCLUSION:
        outside_len = length - inside_len
        if outside_len > 1e-9 * max(length, 1.0):
            return -outside_len
        if length == 0.0 and not point_in_polygon(ax, ay, verts, first, last):
            return 0.0
        return nearest
    if inside_len > 0.0:
        return -inside_len
    if length == 0.0 and point_in_polygon(ax, ay, verts, first, last):
        return 0.0
    return nearest


@njit(cache=True)
def _threat_charge(ax, ay, bx, by, verts, first, last, req, inv_s):  # type: ignore[no-untyped-def]
    """Sum over eq. (4)'s points of 1 / d^4, d = (equivalent radius + signed distance to
    the boundary) in map units (zones.zone_threat_term)."""
    acc = 0.0
    for f in THREAT_FRACTIONS:
        x = ax + f * (bx - ax)
        y = ay + f * (by - ay)
        sd = point_boundary_distance(x, y, verts, first, last)
        if point_in_polygon(x, y, verts, first, last):
            sd = -sd
        d = (req + sd) * inv_s
        d2 = max(d * d, 1e-12)
        acc += 1.0 / (d2 * d2)
    return acc


@njit(cache=True, inline="always")
def _box_gap(ax, ay, bx, by, boxes, z):  # type: ignore[no-untyped-def]
    """The distance between segment a-b's bounding box and zone z's: at most the
    segment's distance to the zone."""
    gx = max(boxes[z, 0] - max(ax, bx), min(ax, bx) - boxes[z, 2], 0.0)
    gy = max(boxes[z, 1] - max(ay, by), min(ay, by) - boxes[z, 3], 0.0)
    return math.sqrt(gx * gx + gy * gy)


@njit(cache=True)
def _zone_boxes(verts, starts, n_zones):  # type: ignore[no-untyped-def]
    """Each zone's bounding box (x min, y min, x max, y max): a segment farther from it
    than the margin (than 0, for a threat) is clear of the zone by more than that, so the
    zone adds nothing and is passed over, exactly (the clearance is at least the boxes'
    distance)."""
    boxes = np.empty((n_zones, 4))
    for z in range(n_zones):
        boxes[z, 0], boxes[z, 1] = 1e300, 1e300
        boxes[z, 2], boxes[z, 3] = -1e300, -1e300
        for k in range(starts[z], starts[z + 1]):
            boxes[z, 0] = min(boxes[z, 0], verts[k, 0])
            boxes[z, 1] = min(boxes[z, 1], verts[k, 1])
            boxes[z, 2] = max(boxes[z, 2], verts[k, 0])
            boxes[z, 3] = max(boxes[z, 3], verts[k, 1])
    return boxes


@njit(cache=True)
def _crossing_scratch(starts, n_zones):  # type: ignore[no-untyped-def]
    """Room for the crossing parameters of the zone with the most vertices
    (segment_clearance's `scratch`)."""
    biggest = 0
    for z in range(n_zones):
        biggest = max(biggest, starts[z + 1] - starts[z])
    return np.empty(biggest + 2)


@njit(cache=True, inline="always")
def _add_leg(  # type: ignore[no-untyped-def]
    c, v, a, b, margin, verts, starts, kinds, levels, floors, ceilings, req, boxes, scratch, inv_s
):
    """(c, v) with leg a-b's share added: eq. (4)'s charge of every threat zone it enters,
    and its shortfall from the margin of every no-fly and inclusion zone, among the zones
    whose altitude band it meets."""
    ax, ay, az = a[0], a[1], a[2]
    bx, by, bz = b[0], b[1], b[2]
    lo, hi = min(az, bz), max(az, bz)
    for z in range(kinds.shape[0]):
        if hi < floors[z] or lo > ceilings[z]:
            continue
        if kinds[z] != KIND_INCLUSION and _box_gap(ax, ay, bx, by, boxes, z) > (
            0.0 if kinds[z] == KIND_THREAT else margin
        ):
            continue
        f0, f1 = starts[z], starts[z + 1]
        clear = segment_clearance(ax, ay, bx, by, verts, f0, f1, kinds[z], scratch)
        if kinds[z] == KIND_THREAT:
            if clear <= 0.0:
                length_u = math.sqrt((bx - ax) ** 2 + (by - ay) ** 2 + (bz - az) ** 2)
                charge = _threat_charge(ax, ay, bx, by, verts, f0, f1, req[z], inv_s)
                c += length_u * inv_s / 5.0 * levels[z] * charge
        elif clear < margin:
            v += margin - clear
    return c, v


@njit(cache=True, inline="always")
def _corner_chord(p, w, turn_radius):  # type: ignore[no-untyped-def]
    """The chord across corner w between the fillet's tangent points (_kernels' copy):
    its ends (ax, ay, az, bx, by, bz)."""
    inx, iny, inz = p[w, 0] - p[w - 1, 0], p[w, 1] - p[w - 1, 1], p[w, 2] - p[w - 1, 2]
    ox, oy, oz = p[w + 1, 0] - p[w, 0], p[w + 1, 1] - p[w, 1], p[w + 1, 2] - p[w, 2]
    h_in = math.sqrt(inx * inx + iny * iny)
    h_out = math.sqrt(ox * ox + oy * oy)
    change = abs(math.atan2(oy, ox) - math.atan2(iny, inx))
    if change > math.pi:
        change = 2 * math.pi - change
    tangent = turn_radius * math.tan(min(change, math.radians(179.0)) / 2.0)
    lb = min(tangent, h_in) / max(h_in, 1e-9)
    la = min(tangent, h_out) / max(h_out, 1e-9)
    ax, ay, az = p[w, 0] - lb * inx, p[w, 1] - lb * iny, p[w, 2] - lb * inz
    bx, by, bz = p[w, 0] + la * ox, p[w, 1] + la * oy, p[w, 2] + la * oz
    return ax, ay, az, bx, by, bz


@njit(cache=True, inline="always")
def _add_chord(  # type: ignore[no-untyped-def]
    v, p, w, turn_radius, margin, verts, starts, kinds, floors, ceilings, boxes, scratch
):
    """v with corner w's chord's shortfall from the margin of every no-fly and inclusion
    zone whose altitude band it meets added (threats charge the legs only)."""
    ax, ay, az, bx, by, bz = _corner_chord(p, w, turn_radius)
    lo, hi = min(az, bz), max(az, bz)
    for z in range(kinds.shape[0]):
        if kinds[z] == KIND_THREAT or hi < floors[z] or lo > ceilings[z]:
            continue
        if kinds[z] == KIND_NO_FLY and _box_gap(ax, ay, bx, by, boxes, z) > margin:
            continue
        clear = segment_clearance(
            ax, ay, bx, by, verts, starts[z], starts[z + 1], kinds[z], scratch
        )
        if clear < margin:
            v += margin - clear
    return v


@njit(cache=True)
def zones_population(  # type: ignore[no-untyped-def]
    points,  # (NP, N, 3) metres
    scale,  # metres per map unit
    margin,  # clearance kept from no-fly and inclusion boundaries, metres
    turn_radius,  # R_min, metres (the corner chords)
    verts,  # (V, 2) metres
    starts,  # (Z + 1,)
    kinds,  # (Z,)
    levels,  # (Z,)
    floors,  # (Z,) metres AMSL
    ceilings,  # (Z,)
    req,  # (Z,) equivalent radii, metres
):
    """(cost (NP,), violation (NP,)): the threat zones' eq. (4) charge on every segment,
    and the no-fly and inclusion shortfalls (margin - clearance, metres then map units)
    on every segment and corner chord whose altitude range meets the zone's band."""
    n_pop, n_pts = points.shape[0], points.shape[1]
    n_zones = kinds.shape[0]
    cost = np.zeros(n_pop)
    viol = np.zeros(n_pop)
    scratch = _crossing_scratch(starts, n_zones)
    inv_s = 1.0 / scale
    boxes = _zone_boxes(verts, starts, n_zones)
    for i in range(n_pop):
        p = points[i]
        v = 0.0
        c = 0.0
        for s in range(n_pts - 1):
            c, v = _add_leg(
                c, v, p[s], p[s + 1], margin, verts, starts, kinds, levels, floors, ceilings,
                req, boxes, scratch, inv_s,
            )  # fmt: skip
        for w in range(1, n_pts - 1):
            v = _add_chord(
                v, p, w, turn_radius, margin, verts, starts, kinds, floors, ceilings, boxes,
                scratch,
            )  # fmt: skip
        cost[i] = c
        viol[i] = v * inv_s
    return cost, viol

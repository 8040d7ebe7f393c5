"""Compiled inner loop of the cost: one pass over a population of waypoint paths.

numba keeps the paper's per-segment arithmetic readable as loops while evaluating a
population of 60 paths in a fraction of a millisecond (see bench/planner.py). `cost.py`
owns the meaning of every number; this module only computes them, with compiled copies
of the project's one implementations: the corner turn and fillet tangent length
(`mission_planner.path.fillet`), the point-segment distance (`mission_planner.
geometry`), bilinear reading of the raster (`dem.bilinear`) and equation (4)
(`cost.threat_term`). tests/test_kernel_agreement.py checks each copy against its original.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mission_planner.world.zones import THREAT_FRACTIONS

# Output columns of `evaluate_population`.
TERM_LENGTH, TERM_HEIGHT, TERM_THREAT = 0, 1, 2
V_THREAT, V_TERRAIN, V_ALTITUDE, V_TURN, V_CLIMB, V_TURN_ROOM = 0, 1, 2, 3, 4, 5
N_TERMS, N_VIOLATIONS = 3, 6

# Raster cells per side of the tiles whose maxima let a segment skip the terrain sampling.
BLOCK = 8


def tile_maxima(raster: np.ndarray) -> np.ndarray:
    """Highest node of each BLOCK x BLOCK tile of cells (tiles share their edge nodes)."""
    rows, cols = raster.shape
    tr, tc = -(-(rows - 1) // BLOCK), -(-(cols - 1) // BLOCK)
    out = np.empty((tr, tc))
    for j in range(tr):
        for i in range(tc):
            out[j, i] = raster[
                j * BLOCK : (j + 1) * BLOCK + 1, i * BLOCK : (i + 1) * BLOCK + 1
            ].max()
    return out


@njit(cache=True, inline="always", fastmath=True)
def _segment_distance(px, py, ax, ay, bx, by):  # type: ignore[no-untyped-def]
    """Horizontal distance from point p to segment a-b (geometry.point_segment_distance)."""
    abx, aby = bx - ax, by - ay
    denom = abx * abx + aby * aby
    t = 0.0
    if denom > 1e-12:
        t = ((px - ax) * abx + (py - ay) * aby) / denom
        t = min(max(t, 0.0), 1.0)
    dx, dy = px - (ax + t * abx), py - (ay + t * aby)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always", fastmath=True)
def _ground(x, y, r_x0, r_y0, r_step, raster):  # type: ignore[no-untyped-def]
    """Bilinear interpolation of the terrain raster (edge value held outside), as
    dem.bilinear; `r_step` is the inverse of the raster spacing."""
    rows, cols = raster.shape
    gx = min(max((x - r_x0) * r_step, 0.0), cols - 1.0)
    gy = min(max((y - r_y0) * r_step, 0.0), rows - 1.0)
    i = min(int(gx), cols - 2)
    j = min(int(gy), rows - 2)
    fx, fy = gx - i, gy - j
    return (raster[j, i] * (1 - fx) + raster[j, i + 1] * fx) * (1 - fy) + (
        raster[j + 1, i] * (1 - fx) + raster[j + 1, i + 1] * fx
    ) * fy


@njit(cache=True, inline="always", fastmath=True)
def _keep_out_shortfall(ax, ay, bx, by, centers, keep_out):  # type: ignore[no-untyped-def]
    total = 0.0
    for k in range(centers.shape[0]):
        d = _segment_distance(centers[k, 0], centers[k, 1], ax, ay, bx, by)
        if d < keep_out[k]:
            total += keep_out[k] - d
    return total


@njit(cache=True, inline="always", fastmath=True)
def _terrain_shortfall(a, b, spacing, min_agl, r_x0, r_y0, r_step, raster, flat, blocks):  # type: ignore[no-untyped-def]
    """Worst shortfall below min AGL along a-b, sampled no farther apart than `spacing`.

    `blocks` holds the highest raster node of each BLOCK x BLOCK tile: a segment that
    stays above the highest tile under its bounding box cannot be short anywhere on it.
    """
    if flat:
        return max(min_agl - min(a[2], b[2]), 0.0)
    rows, cols = blocks.shape
    i0 = int(min(max((min(a[0], b[0]) - r_x0) * r_step, 0.0), BLOCK * cols - 1.0)) // BLOCK
    i1 = int(min(max((max(a[0], b[0]) - r_x0) * r_step + 1.0, 0.0), BLOCK * cols - 1.0)) // BLOCK
    j0 = int(min(max((min(a[1], b[1]) - r_y0) * r_step, 0.0), BLOCK * rows - 1.0)) // BLOCK
    j1 = int(min(max((max(a[1], b[1]) - r_y0) * r_step + 1.0, 0.0), BLOCK * rows - 1.0)) // BLOCK
    highest = -1e300
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            highest = max(highest, blocks[j, i])
    if min(a[2], b[2]) - min_agl >= highest:
        return 0.0
    length = math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2)
    samples = max(math.ceil(length / spacing) + 1, 2)
    worst = 0.0
    for m in range(samples):
        t = m / (samples - 1)
        x = a[0] + t * (b[0] - a[0])
        y = a[1] + t * (b[1] - a[1])
        z = a[2] + t * (b[2] - a[2])
        ground = _ground(x, y, r_x0, r_y0, r_step, raster)
        short = ground + min_agl - z
        if short > worst:
            worst = short
    return worst


@njit(cache=True, inline="always", fastmath=True)
def _leg_threat(p, s, seg, inv_s, centers, k):  # type: ignore[no-untyped-def]
    """Eq. (4)'s sum of 1 / d^4 over leg s's sample points for threat k (before its
    level and the leg's length weight)."""
    acc = 0.0
    for f in THREAT_FRACTIONS:
        dx = (p[s, 0] + f * seg[s, 0] - centers[k, 0]) * inv_s
        dy = (p[s, 1] + f * seg[s, 1] - centers[k, 1]) * inv_s
        d2 = max(dx * dx + dy * dy, 1e-12)
        acc += 1.0 / (d2 * d2)
    return acc


@njit(cache=True, inline="always", fastmath=True)
def _legs(p, seg, horiz, inv_s, centers, radii, levels, keep_out, max_climb, max_dive):  # type: ignore[no-untyped-def]
    """One pass over the legs: (length, height and threat terms, keep-out shortfall,
    climb and dive excess). Fills `seg` (each leg's vector) and `horiz` (its horizontal
    length) for the corners' pass."""
    f_len = 0.0
    f_height = 0.0
    f_threat = 0.0
    v_climb = 0.0
    v_threat = 0.0
    for s in range(p.shape[0] - 1):
        for c in range(3):
            seg[s, c] = p[s + 1, c] - p[s, c]
        horiz[s] = math.sqrt(seg[s, 0] ** 2 + seg[s, 1] ** 2)
        length_u = math.sqrt(seg[s, 0] ** 2 + seg[s, 1] ** 2 + seg[s, 2] ** 2) * inv_s
        f_len += length_u * length_u
        f_height += 0.5 * (p[s, 2] + p[s + 1, 2]) * inv_s
        # Eq. (4): charged when the segment comes within the threat radius; the same
        # distance tells how far the segment cuts into the keep-out circle.
        seg_threat = 0.0
        for k in range(centers.shape[0]):
            reach = _segment_distance(
                centers[k, 0], centers[k, 1], p[s, 0], p[s, 1], p[s + 1, 0], p[s + 1, 1]
            )
            if reach < keep_out[k]:
                v_threat += keep_out[k] - reach
            if reach <= radii[k]:
                seg_threat += levels[k] * _leg_threat(p, s, seg, inv_s, centers, k)
        f_threat += length_u / 5.0 * seg_threat
        gamma = math.atan2(seg[s, 2], max(horiz[s], 1e-9))
        v_climb += max(gamma - max_climb, 0.0) + max(-gamma - max_dive, 0.0)
    return f_len, f_height, f_threat, v_threat, v_climb


@njit(cache=True, inline="always", fastmath=True)
def _corners(  # type: ignore[no-untyped-def]
    p, seg, horiz, tangent, before, after, v_threat, v_climb, centers, keep_out, turn_radius,
    max_turn, max_climb, max_dive, spacing, min_agl, r_x0, r_y0, r_step, raster, flat, blocks,
):  # fmt: skip
    """One pass over the inner vertices: (turn excess, and v_threat, v_climb with the
    fillet chords' keep-out shortfall and arcs' climb excess added, chords' terrain
    shortfall). Fills `tangent` (each vertex's fillet tangent length) for the legs' room."""
    v_turn = 0.0
    v_terrain = 0.0
    for w in range(1, p.shape[0] - 1):
        h_in = math.atan2(seg[w - 1, 1], seg[w - 1, 0])
        h_out = math.atan2(seg[w, 1], seg[w, 0])
        change = abs(h_out - h_in)
        if change > math.pi:
            change = 2 * math.pi - change
        v_turn += max(change - max_turn, 0.0)
        tangent[w] = turn_radius * math.tan(min(change, math.radians(179.0)) / 2.0)
        # Chord between the fillet's tangent points: with the two half-legs it bounds
        # the arc, so keeping it clear keeps the smoothed path clear.
        lb = min(tangent[w], horiz[w - 1])
        la = min(tangent[w], horiz[w])
        for c in range(3):
            before[c] = p[w, c] - lb * seg[w - 1, c] / max(horiz[w - 1], 1e-9)
            after[c] = p[w, c] + la * seg[w, c] / max(horiz[w], 1e-9)
        v_threat += _keep_out_shortfall(before[0], before[1], after[0], after[1], centers, keep_out)
        # The fillet's arc (R dpsi long) climbs what the two cut half-legs climbed,
        # so it is steeper than they are: keep its slope within the limits too.
        if change > 1e-9:
            arc_gamma = math.atan2(after[2] - before[2], turn_radius * change)
            v_climb += max(arc_gamma - max_climb, 0.0) + max(-arc_gamma - max_dive, 0.0)
        v_terrain += _terrain_shortfall(
            before, after, spacing, min_agl, r_x0, r_y0, r_step, raster, flat, blocks
        )
    return v_turn, v_threat, v_climb, v_terrain


@njit(cache=True, inline="always", fastmath=True)
def _leg_room_and_ground(  # type: ignore[no-untyped-def]
    p, horiz, tangent, v_terrain, spacing, min_agl, r_x0, r_y0, r_step, raster, flat, blocks
):
    """(how far the fillets at both ends of each leg overrun it, and v_terrain with the
    legs' terrain shortfall added)."""
    v_room = 0.0
    for s in range(p.shape[0] - 1):
        v_room += max(tangent[s] + tangent[s + 1] - horiz[s], 0.0)
        v_terrain += _terrain_shortfall(
            p[s], p[s + 1], spacing, min_agl, r_x0, r_y0, r_step, raster, flat, blocks
        )
    return v_room, v_terrain


@njit(cache=True, fastmath=True)
def evaluate_population(  # type: ignore[no-untyped-def]
    points,  # (NP, N, 3) metres
    scale,  # metres per map unit
    centers,  # (K, 2) metres
    radii,  # (K,) metres
    levels,  # (K,)
    margin,  # threat clearance margin, metres
    turn_radius,  # R_min, metres
    max_turn,  # radians
    max_climb,  # radians
    max_dive,  # radians
    max_altitude,  # metres
    min_agl,  # metres
    spacing,  # largest horizontal distance between terrain samples, metres
    r_x0,
    r_y0,
    r_step,  # 1 / raster spacing, 1/metres
    raster,  # (rows, cols) terrain heights, metres (already padded for its error)
    flat,  # True when there is no terrain
    blocks,  # highest raster node of each BLOCK x BLOCK tile (see tile_maxima)
):
    n_pop, n_pts = points.shape[0], points.shape[1]
    n_seg = n_pts - 1
    terms = np.zeros((n_pop, N_TERMS))
    viol = np.zeros((n_pop, N_VIOLATIONS))
    keep_out = radii + margin
    seg = np.empty((n_seg, 3))
    horiz = np.empty(n_seg)
    tangent = np.zeros(n_pts)  # fillet tangent length at each vertex (0 at start, goal)
    before = np.empty(3)
    after = np.empty(3)
    inv_s = 1.0 / scale
    for i in range(n_pop):
        p = points[i]
        f_len, f_height, f_threat, v_threat, v_climb = _legs(
            p, seg, horiz, inv_s, centers, radii, levels, keep_out, max_climb, max_dive
        )
        terms[i, TERM_LENGTH] = f_len
        terms[i, TERM_HEIGHT] = f_height
        terms[i, TERM_THREAT] = f_threat
        v_turn, v_threat, v_climb, v_terrain = _corners(
            p, seg, horiz, tangent, before, after, v_threat, v_climb, centers, keep_out,
            turn_radius, max_turn, max_climb, max_dive, spacing, min_agl, r_x0, r_y0, r_step,
            raster, flat, blocks,
        )  # fmt: skip
        v_room, v_terrain = _leg_room_and_ground(
            p, horiz, tangent, v_terrain, spacing, min_agl, r_x0, r_y0, r_step, raster, flat,
            blocks,
        )  # fmt: skip
        v_alt = 0.0
        for w in range(n_pts):
            v_alt += max(p[w, 2] - max_altitude, 0.0)
        viol[i, V_THREAT] = v_threat * inv_s
        viol[i, V_TERRAIN] = v_terrain * inv_s
        viol[i, V_ALTITUDE] = v_alt * inv_s
        viol[i, V_TURN] = v_turn
        viol[i, V_CLIMB] = v_climb
        viol[i, V_TURN_ROOM] = v_room * inv_s
    return terms, viol


@njit(cache=True, fastmath=True)
def decode_population(  # type: ignore[no-untyped-def]
    genes,  # (NP, 2n) in [0, 1]
    start,  # (3,)
    goal,  # (3,)
    feet,  # (n, 2) foot points of the planes on the axis
    normal,  # (2,) unit normal of the axis, to the left
    lateral,  # metres either side of the axis
    alt_lo,  # (n,) metres
    alt_hi,  # (n,)
):
    n_pop, n = genes.shape[0], feet.shape[0]
    points = np.empty((n_pop, n + 2, 3))
    for i in range(n_pop):
        for c in range(3):
            points[i, 0, c] = start[c]
            points[i, n + 1, c] = goal[c]
        for k in range(n):
            offset = (2.0 * genes[i, 2 * k] - 1.0) * lateral
            points[i, k + 1, 0] = feet[k, 0] + offset * normal[0]
            points[i, k + 1, 1] = feet[k, 1] + offset * normal[1]
            points[i, k + 1, 2] = alt_lo[k] + genes[i, 2 * k + 1] * (alt_hi[k] - alt_lo[k])
    return points

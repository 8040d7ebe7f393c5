"""Compiled inner loop of the cost: one pass over a population of waypoint paths.

numba keeps the paper's per-segment arithmetic readable as loops while evaluating a
population of 60 paths in a fraction of a millisecond (see bench/planner.py). `cost.py`
owns the meaning of every number; this module only computes them, with compiled copies
of the project's one implementations: the corner turn and fillet tangent length
(`mission_planner.path.fillet`), the point-segment distance (`mission_planner.
geometry`), bilinear reading of the raster (`dem.bilinear`) and equation (4)
(`cost.threat_term`). tests/test_kernel_agreement.py checks each copy against its original,
tests/test_kernel_reference.py the whole against the plain numpy oracle `tests/reference_cost.py`.

What makes it fast only skips work whose result is known, so the numbers are the
reference's to rounding: a segment measures only the threats whose squares meet its
bounding box (`_near_threats`, a loop that vectorises), samples the terrain only where the
raster's region and tile maxima say it may be short (and could beat the worst shortfall
found), and takes an arctangent only where a tangent or cosine says a limit may be passed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from mission_planner.world.zones import THREAT_FRACTIONS

# Output columns of `evaluate_population`.
TERM_LENGTH, TERM_HEIGHT, TERM_THREAT = 0, 1, 2
V_THREAT, V_TERRAIN, V_ALTITUDE, V_TURN, V_CLIMB, V_TURN_ROOM = 0, 1, 2, 3, 4, 5
N_TERMS, N_VIOLATIONS = 3, 6

# Raster cells per side of the tiles whose maxima let a segment skip the terrain sampling.
BLOCK = 8
# The fillet's tangent length is held at its length for this turn beyond it.
MAX_FILLET_TURN = math.radians(179.0)
COS_MAX_FILLET_TURN = math.cos(MAX_FILLET_TURN)
TAN_HALF_MAX_FILLET_TURN = math.tan(MAX_FILLET_TURN / 2.0)
# Most terrain sample runs a segment is cut into (_terrain_shortfall).
MAX_RUNS = 4096


class Ground(NamedTuple):
    """The terrain as the kernel reads it (built inside evaluate_population)."""

    raster: np.ndarray  # (rows, cols) heights, metres (already padded for its error)
    blocks: np.ndarray  # highest node of each BLOCK x BLOCK tile of cells (tile_maxima)
    regions: np.ndarray  # highest of each BLOCK x BLOCK group of tiles (region_maxima)
    highest_m: float  # the highest node of all
    x0_m: float
    y0_m: float
    inv_step_m: float  # 1 / raster spacing
    spacing_m: float  # largest horizontal distance between samples along a segment
    min_agl_m: float
    flat: bool
    runs: np.ndarray  # room for _terrain_shortfall's run bounds (_run_room)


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


def region_maxima(blocks: np.ndarray) -> np.ndarray:
    """Highest of each BLOCK x BLOCK group of tiles (tile_maxima's), the last groups
    short: a segment high above a region is passed over without scanning its tiles."""
    rows, cols = blocks.shape
    out = np.empty((-(-rows // BLOCK), -(-cols // BLOCK)))
    for j in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[j, i] = blocks[j * BLOCK : (j + 1) * BLOCK, i * BLOCK : (i + 1) * BLOCK].max()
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


@njit(cache=True, inline="always")
def _near_threats(ax, ay, bx, by, boxes, near):  # type: ignore[no-untyped-def]
    """Mark in `near` the threats whose square about the keep-out circle (`boxes`: rows
    x min, x max, y min, y max) meets segment a-b's bounding box; the others are farther
    from the segment than their keep-out radius, and charge and cut nothing."""
    x_lo, x_hi, y_lo, y_hi = min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)
    for k in range(near.shape[0]):
        near[k] = (
            (boxes[0, k] <= x_hi)
            & (boxes[1, k] >= x_lo)
            & (boxes[2, k] <= y_hi)
            & (boxes[3, k] >= y_lo)
        )


@njit(cache=True)
def _threat_boxes(centers, reach):  # type: ignore[no-untyped-def]
    """The squares about the threats' circles of radius `reach`: (4, K), the rows x min,
    x max, y min, y max, each a row so that _near_threats' loop vectorises."""
    boxes = np.empty((4, reach.shape[0]))
    for k in range(reach.shape[0]):
        boxes[0, k] = centers[k, 0] - reach[k]
        boxes[1, k] = centers[k, 0] + reach[k]
        boxes[2, k] = centers[k, 1] - reach[k]
        boxes[3, k] = centers[k, 1] + reach[k]
    return boxes


@njit(cache=True, inline="always", fastmath=True)
def _keep_out_shortfall(ax, ay, bx, by, centers, keep_out, near):  # type: ignore[no-untyped-def]
    """How far segment a-b cuts into the keep-out circles of the threats in `near`."""
    total = 0.0
    for k in range(near.shape[0]):
        if near[k]:
            d = _segment_distance(centers[k, 0], centers[k, 1], ax, ay, bx, by)
            if d < keep_out[k]:
                total += keep_out[k] - d
    return total


@njit(cache=True, inline="always")
def _tiles_top(ax, ay, bx, by, g, level):  # type: ignore[no-untyped-def]
    """The highest raster node under segment a-b's bounding box, from the tiles' maxima
    (level 1, `g.blocks`) or the regions' (level 2, `g.regions`, coarser, quicker): the
    raster's value anywhere on it is a mix of nodes no higher. The box is taken in cells,
    one more on the high side (a cell's far nodes), clamped to the grid; a tile (region)
    index is its cells' count over BLOCK (BLOCK^2), floored (all of it non-negative)."""
    rows, cols = g.blocks.shape
    r = g.inv_step_m
    per = 1.0 / BLOCK if level == 1 else 1.0 / (BLOCK * BLOCK)
    i0 = int(min(max((min(ax, bx) - g.x0_m) * r, 0.0), BLOCK * cols - 1.0) * per)
    i1 = int(min(max((max(ax, bx) - g.x0_m) * r + 1.0, 0.0), BLOCK * cols - 1.0) * per)
    j0 = int(min(max((min(ay, by) - g.y0_m) * r, 0.0), BLOCK * rows - 1.0) * per)
    j1 = int(min(max((max(ay, by) - g.y0_m) * r + 1.0, 0.0), BLOCK * rows - 1.0) * per)
    tops = g.blocks if level == 1 else g.regions
    highest = -1e300
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            highest = max(highest, tops[j, i])
    return highest


@njit(cache=True, inline="always", fastmath=True)
def _terrain_shortfall(ax, ay, az, bx, by, bz, g):  # type: ignore[no-untyped-def]
    """Worst shortfall below min AGL along a-b, sampled no farther apart than
    `g.spacing_m` (g a Ground): 0 for a segment above the highest node, or the highest
    region under its bounding box (the common cases, decided here), else
    `_sampled_shortfall`'s."""
    if g.flat:
        return max(g.min_agl_m - min(az, bz), 0.0)
    floor = min(az, bz) - g.min_agl_m
    if floor >= g.highest_m or floor >= _tiles_top(ax, ay, bx, by, g, 2):
        return 0.0
    return _sampled_shortfall(ax, ay, az, bx, by, bz, g)


@njit(cache=True, fastmath=True)
def _sampled_shortfall(ax, ay, az, bx, by, bz, g):  # type: ignore[no-untyped-def]
    """_terrain_shortfall past its first tests, out of line (inlined, this much code slows
    every segment's common case).

    The samples are taken in runs about a tile long, and each run's shortfall is bounded
    by the highest tile under the run's bounding box (the samples' positions and heights
    grow monotonically along the segment, so a run's ends bound them all); on a long
    diagonal segment these few tiles are far fewer than those under its whole box. The
    runs are read highest bound first, until no run left could beat the worst shortfall
    found (0 to begin with): what is passed over could not have changed the answer."""
    min_agl = g.min_agl_m
    dx, dy, dz = bx - ax, by - ay, bz - az
    length = math.sqrt(dx * dx + dy * dy)
    samples = max(math.ceil(length / g.spacing_m) + 1, 2)
    last = samples - 1
    per = max(int(BLOCK / g.inv_step_m * last / max(length, 1e-9)), 1) + 1  # samples a run
    runs = g.runs
    n_runs = min(last // per + 1, runs.shape[0])
    per = max(per, -(-samples // n_runs))  # never more runs than there is room for
    for r in range(n_runs):
        t0, t1 = r * per / last, min(r * per + per - 1, last) / last
        top = _tiles_top(ax + t0 * dx, ay + t0 * dy, ax + t1 * dx, ay + t1 * dy, g, 1)
        runs[r] = top + min_agl - min(az + t0 * dz, az + t1 * dz)
    worst = 0.0
    while True:
        best = 0
        for r in range(1, n_runs):
            if runs[r] > runs[best]:
                best = r
        if runs[best] <= worst:
            return worst
        runs[best] = -math.inf
        for m in range(best * per, min(best * per + per - 1, last) + 1):
            t = m / last
            ground = _ground(ax + t * dx, ay + t * dy, g.x0_m, g.y0_m, g.inv_step_m, g.raster)
            short = ground + min_agl - (az + t * dz)
            if short > worst:
                worst = short


@njit(cache=True)
def _run_room(points, r_step):  # type: ignore[no-untyped-def]
    """Room for `_terrain_shortfall`'s run bounds: the runs, a tile long, of the longest
    segment the paths (NP, N, 3) could hold (their bounding box's diagonal), at most
    MAX_RUNS (longer runs then, as many as fit)."""
    lo_x, lo_y, hi_x, hi_y = math.inf, math.inf, -math.inf, -math.inf
    for i in range(points.shape[0]):
        for w in range(points.shape[1]):
            lo_x, hi_x = min(lo_x, points[i, w, 0]), max(hi_x, points[i, w, 0])
            lo_y, hi_y = min(lo_y, points[i, w, 1]), max(hi_y, points[i, w, 1])
    diagonal = math.hypot(hi_x - lo_x, hi_y - lo_y) if points.size else 0.0
    return np.empty(int(min(diagonal * r_step / BLOCK, MAX_RUNS)) + 2)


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
def _slope_excess(rise, run, max_climb, max_dive, tan_climb, tan_dive):  # type: ignore[no-untyped-def]
    """Radians by which the slope rise / run (run > 0) is steeper than the climb or dive
    limit. The tangents tell, without the arctangent, when it is well within both (the
    common case); the factor keeps that test on the safe side of rounding."""
    if rise <= run * tan_climb * (1.0 - 1e-9) and -rise <= run * tan_dive * (1.0 - 1e-9):
        return 0.0
    gamma = math.atan2(rise, run)
    return max(gamma - max_climb, 0.0) + max(-gamma - max_dive, 0.0)


@njit(cache=True, inline="always", fastmath=True)
def _legs(  # type: ignore[no-untyped-def]
    p, seg, horiz, inv_s, centers, radii, levels, keep_out, max_climb, max_dive, tan_climb,
    tan_dive, boxes, near,
):  # fmt: skip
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
        # distance tells how far the segment cuts into the keep-out circle. Only the
        # threats near it can do either (_near_threats), taken in their order.
        _near_threats(p[s, 0], p[s, 1], p[s + 1, 0], p[s + 1, 1], boxes, near)
        seg_threat = 0.0
        for k in range(near.shape[0]):
            if near[k]:
                reach = _segment_distance(
                    centers[k, 0], centers[k, 1], p[s, 0], p[s, 1], p[s + 1, 0], p[s + 1, 1]
                )
                if reach < keep_out[k]:
                    v_threat += keep_out[k] - reach
                if reach <= radii[k]:
                    seg_threat += levels[k] * _leg_threat(p, s, seg, inv_s, centers, k)
        f_threat += length_u / 5.0 * seg_threat
        v_climb += _slope_excess(
            seg[s, 2], max(horiz[s], 1e-9), max_climb, max_dive, tan_climb, tan_dive
        )
    return f_len, f_height, f_threat, v_threat, v_climb


@njit(cache=True, inline="always", fastmath=True)
def _turn_angle(seg, w, dot, cross, ab):  # type: ignore[no-untyped-def]
    """|dpsi| at corner w (fillet.turn_angles_rad): from the legs' cross and dot products
    (ab the product of their horizontal lengths), or, where a leg is vertical (no
    heading of its own, atan2 of 0 taken as 0), from the headings."""
    if ab > 0.0:
        return math.atan2(cross, dot)
    change = abs(math.atan2(seg[w, 1], seg[w, 0]) - math.atan2(seg[w - 1, 1], seg[w - 1, 0]))
    return 2 * math.pi - change if change > math.pi else change


@njit(cache=True, inline="always", fastmath=True)
def _corners(  # type: ignore[no-untyped-def]
    p, seg, horiz, tangent, before, after, v_threat, v_climb, centers, keep_out, turn_radius,
    max_turn, max_climb, max_dive, tan_climb, tan_dive, g, boxes, near,
):  # fmt: skip
    """One pass over the inner vertices: (turn excess, and v_threat, v_climb with the
    fillet chords' keep-out shortfall and arcs' climb excess added, chords' terrain
    shortfall). Fills `tangent` (each vertex's fillet tangent length) for the legs' room.

    The turn's angle is taken (one arctangent) only where the cosine says it may pass
    the turn limit or the arc may pass a slope limit; the tangent length comes from the
    half-angle formula tan(dpsi / 2) = |a x b| / (|a| |b| + a . b)."""
    v_turn = 0.0
    v_terrain = 0.0
    flat, min_agl, highest = g.flat, g.min_agl_m, g.highest_m  # see _leg_room_and_ground
    cos_turn = math.cos(max_turn)
    for w in range(1, p.shape[0] - 1):
        ab = horiz[w - 1] * horiz[w]
        dot = seg[w - 1, 0] * seg[w, 0] + seg[w - 1, 1] * seg[w, 1]
        cross = abs(seg[w - 1, 0] * seg[w, 1] - seg[w - 1, 1] * seg[w, 0])
        change = -1.0  # not taken yet
        if ab == 0.0 or dot <= ab * (cos_turn + 1e-9):
            change = _turn_angle(seg, w, dot, cross, ab)
            v_turn += max(change - max_turn, 0.0)
        if ab == 0.0:
            tangent[w] = turn_radius * math.tan(min(change, MAX_FILLET_TURN) / 2.0)
        elif dot >= ab * COS_MAX_FILLET_TURN:
            tangent[w] = turn_radius * cross / (ab + dot)
        else:
            tangent[w] = turn_radius * TAN_HALF_MAX_FILLET_TURN
        # Chord between the fillet's tangent points: with the two half-legs it bounds
        # the arc, so keeping it clear keeps the smoothed path clear.
        lb = min(tangent[w], horiz[w - 1])
        la = min(tangent[w], horiz[w])
        for c in range(3):
            before[c] = p[w, c] - lb * seg[w - 1, c] / max(horiz[w - 1], 1e-9)
            after[c] = p[w, c] + la * seg[w, c] / max(horiz[w], 1e-9)
        _near_threats(before[0], before[1], after[0], after[1], boxes, near)
        v_threat += _keep_out_shortfall(
            before[0], before[1], after[0], after[1], centers, keep_out, near
        )
        # The fillet's arc (R dpsi long) climbs what the two cut half-legs climbed,
        # so it is steeper than they are: keep its slope within the limits too. Its
        # length is at least R sin(dpsi) (R (pi - pi / 2 sin(dpsi)) past a right angle).
        rise = after[2] - before[2]
        if change < 0.0:
            sin_turn = cross / ab
            low = sin_turn if dot >= 0.0 else math.pi - 0.5 * math.pi * sin_turn
            run = turn_radius * low * (1.0 - 1e-9)
            if not (low > 1e-9 and rise <= run * tan_climb and -rise <= run * tan_dive):
                change = _turn_angle(seg, w, dot, cross, ab)
        if change > 1e-9:
            v_climb += _slope_excess(
                rise, turn_radius * change, max_climb, max_dive, tan_climb, tan_dive
            )
        if flat:
            v_terrain += max(min_agl - min(before[2], after[2]), 0.0)
        elif min(before[2], after[2]) - min_agl < highest:
            v_terrain += _terrain_shortfall(
                before[0], before[1], before[2], after[0], after[1], after[2], g
            )
    return v_turn, v_threat, v_climb, v_terrain


@njit(cache=True, inline="always", fastmath=True)
def _leg_room_and_ground(  # type: ignore[no-untyped-def]
    p, horiz, tangent, v_terrain, g
):
    """(how far the fillets at both ends of each leg overrun it, and v_terrain with the
    legs' terrain shortfall added)."""
    v_room = 0.0
    # The common cases tested here, with numbers taken from g once: every call of the
    # inlined _terrain_shortfall with g costs, even when it returns at once.
    flat, min_agl, highest = g.flat, g.min_agl_m, g.highest_m
    for s in range(p.shape[0] - 1):
        v_room += max(tangent[s] + tangent[s + 1] - horiz[s], 0.0)
        if flat:
            v_terrain += max(min_agl - min(p[s, 2], p[s + 1, 2]), 0.0)
        elif min(p[s, 2], p[s + 1, 2]) - min_agl < highest:
            v_terrain += _terrain_shortfall(
                p[s, 0], p[s, 1], p[s, 2], p[s + 1, 0], p[s + 1, 1], p[s + 1, 2], g
            )
    return v_room, v_terrain


@njit(cache=True, inline="always")
def _tan_limit(angle):  # type: ignore[no-untyped-def]
    """tan of a climb or dive limit; no slope reaches a limit of 90 degrees or more."""
    return math.tan(angle) if angle < 0.5 * math.pi else math.inf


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
    regions,  # highest of each BLOCK x BLOCK group of tiles (see region_maxima)
):
    n_pop, n_pts = points.shape[0], points.shape[1]
    n_seg = n_pts - 1
    terms = np.zeros((n_pop, N_TERMS))
    viol = np.zeros((n_pop, N_VIOLATIONS))
    keep_out = radii + margin
    seg = np.empty((n_seg, 3))
    horiz = np.empty(n_seg)
    tangent = np.zeros(n_pts)  # fillet tangent length at each vertex (0 at start, goal)
    boxes = _threat_boxes(centers, np.maximum(keep_out, radii))
    near = np.empty(radii.shape[0], dtype=np.bool_)  # the threats near a segment
    g = Ground(
        raster, blocks, regions, regions.max(), r_x0, r_y0, r_step, spacing, min_agl, flat,
        _run_room(points, r_step),
    )  # fmt: skip
    before = np.empty(3)  # the ends of a corner's chord
    after = np.empty(3)
    tan_climb, tan_dive = _tan_limit(max_climb), _tan_limit(max_dive)
    inv_s = 1.0 / scale
    for i in range(n_pop):
        p = points[i]
        f_len, f_height, f_threat, v_threat, v_climb = _legs(
            p, seg, horiz, inv_s, centers, radii, levels, keep_out, max_climb, max_dive,
            tan_climb, tan_dive, boxes, near,
        )  # fmt: skip
        terms[i, TERM_LENGTH] = f_len
        terms[i, TERM_HEIGHT] = f_height
        terms[i, TERM_THREAT] = f_threat
        v_turn, v_threat, v_climb, v_terrain = _corners(
            p, seg, horiz, tangent, before, after, v_threat, v_climb, centers, keep_out,
            turn_radius, max_turn, max_climb, max_dive, tan_climb, tan_dive, g, boxes, near,
        )  # fmt: skip
        v_room, v_terrain = _leg_room_and_ground(p, horiz, tangent, v_terrain, g)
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


@njit(cache=True)
def weigh_population(terms, viol, weights, divisors):  # type: ignore[no-untyped-def]
    """(cost F (NP,), violation (NP,)): the terms (NP, N_TERMS) weighted and summed, and
    the shortfalls (NP, N_VIOLATIONS) each divided by its divisor and summed, in the
    order (and so to the bit) numpy would (no fastmath here)."""
    n_pop = terms.shape[0]
    cost = np.empty(n_pop)
    violation = np.empty(n_pop)
    for i in range(n_pop):
        f = weights[0] * terms[i, 0]
        for t in range(1, N_TERMS):
            f += weights[t] * terms[i, t]
        cost[i] = f
        v = 0.0
        for c in range(N_VIOLATIONS):
            v += viol[i, c] / divisors[c]
        violation[i] = v
    return cost, violation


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

"""The test oracle of the planner's cost and constraints: written again here, in plain
numpy, straight from their definitions (`cost.py`, the paper's equations), independently
of the compiled kernel (`_kernels.evaluate_population`) it is tested against on random
paths of every bundled scenario (tests/test_kernel_reference.py), and the baseline
bench/planner.py measures the kernel beside. It lives with the tests, not in the package:
the planner has one implementation, the kernel with the single-concept Python homes it
mirrors (tests/test_kernel_agreement.py), and this is the check on it.

Nothing here culls, caches or prunes: every threat is measured against every segment and
chord, every terrain sample is read. The polygon zones' share is taken from their own
compiled kernel, which tests/test_zones.py holds to shapely.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mission_planner.geometry import point_segment_distance
from mission_planner.planning._kernels import N_TERMS, N_VIOLATIONS
from mission_planner.world._zones_kernel import zones_population
from mission_planner.world.zones import THREAT_FRACTIONS

if TYPE_CHECKING:
    from mission_planner.planning.cost import Problem

Array = NDArray[np.float64]
MAX_FILLET_TURN_RAD = np.radians(179.0)  # the fillet's tangent length is held here beyond


def reference_evaluation(problem: Problem, points: Array) -> tuple[Array, Array]:
    """(terms (NP, N_TERMS), violations (NP, N_VIOLATIONS)) of paths (NP, N, 3) in
    metres, in the kernel's columns and units (`Problem.cost_terms`,
    `Problem.constraint_violations`)."""
    p = np.asarray(points, dtype=float)
    v = problem.scenario.vehicle
    s = float(problem.scenario.scale)
    centers, radii = problem.threat_centers_m, problem.threat_radii_m
    keep_out = radii + v.threat_margin_m
    turn_radius = v.turn_radius_min_m
    max_climb, max_dive = np.radians(v.max_climb_deg), np.radians(v.max_dive_deg)

    seg = np.diff(p, axis=1)  # (NP, S, 3)
    horiz = np.hypot(seg[..., 0], seg[..., 1])
    length_u = np.linalg.norm(seg, axis=-1) / s
    terms = np.zeros((len(p), N_TERMS))
    terms[:, 0] = np.sum(length_u**2, axis=1)
    terms[:, 1] = np.sum(0.5 * (p[:, :-1, 2] + p[:, 1:, 2]), axis=1) / s
    terms[:, 2] = _threat_cost(p, seg, length_u, centers, radii, problem.threat_levels, s)

    def slope_excess(rise: Array, run: Array) -> Array:
        gamma = np.arctan2(rise, run)
        return np.maximum(gamma - max_climb, 0.0) + np.maximum(-gamma - max_dive, 0.0)

    # Corners: the turn, the fillet's tangent length, the chord between its tangent points.
    heading = np.arctan2(seg[..., 1], seg[..., 0])
    change = np.abs(heading[:, 1:] - heading[:, :-1])
    change = np.where(change > np.pi, 2 * np.pi - change, change)  # (NP, S - 1)
    tangent = turn_radius * np.tan(np.minimum(change, MAX_FILLET_TURN_RAD) / 2.0)
    h_in = np.maximum(horiz[:, :-1], 1e-9)[..., None]
    h_out = np.maximum(horiz[:, 1:], 1e-9)[..., None]
    corner = p[:, 1:-1]
    before = corner - np.minimum(tangent[..., None], h_in) * seg[:, :-1] / h_in
    after = corner + np.minimum(tangent[..., None], h_out) * seg[:, 1:] / h_out
    arc_climb = np.where(
        change > 1e-9,
        slope_excess(after[..., 2] - before[..., 2], turn_radius * np.maximum(change, 1e-300)),
        0.0,
    )
    room = np.concatenate([np.zeros((len(p), 1)), tangent, np.zeros((len(p), 1))], axis=1)

    viol = np.zeros((len(p), N_VIOLATIONS))
    viol[:, 0] = (
        _keep_out(p[:, :-1], p[:, 1:], centers, keep_out)
        + _keep_out(before, after, centers, keep_out)
    ) / s
    viol[:, 1] = (_terrain(problem, before, after) + _terrain(problem, p[:, :-1], p[:, 1:])) / s
    viol[:, 2] = np.sum(np.maximum(p[..., 2] - v.max_altitude_m, 0.0), axis=1) / s
    viol[:, 3] = np.sum(np.maximum(change - np.radians(v.max_turn_deg), 0.0), axis=1)
    viol[:, 4] = np.sum(slope_excess(seg[..., 2], np.maximum(horiz, 1e-9)), axis=1)
    viol[:, 4] += np.sum(arc_climb, axis=1)
    viol[:, 5] = np.sum(np.maximum(room[:, :-1] + room[:, 1:] - horiz, 0.0), axis=1) / s
    if problem._zone_args is not None:
        zone_cost, zone_viol = zones_population(np.ascontiguousarray(p), *problem._zone_args)
        terms[:, 2] += zone_cost
        viol[:, 0] += zone_viol
    return terms, viol


def _threat_cost(
    p: Array, seg: Array, length_u: Array, centers: Array, radii: Array, levels: Array, s: float
) -> Array:
    """Eq. (4) (`cost.threat_term`) for every segment and threat at once, summed per path."""
    if not len(radii):
        return np.zeros(len(p))
    reach, _ = point_segment_distance(centers, p[:, :-1, None, :], p[:, 1:, None, :])
    f = np.asarray(THREAT_FRACTIONS)[:, None]  # (5, 1): the points along each segment
    x = (p[:, :-1, None, None, 0] + f * seg[:, :, None, None, 0] - centers[:, 0]) / s
    y = (p[:, :-1, None, None, 1] + f * seg[:, :, None, None, 1] - centers[:, 1]) / s
    d2 = np.maximum(x * x + y * y, 1e-12)  # (NP, S, 5, K)
    charge = levels * np.sum(1.0 / (d2 * d2), axis=2)  # (NP, S, K)
    charge = np.where(reach <= radii, charge, 0.0)
    return np.asarray(np.sum(length_u / 5.0 * np.sum(charge, axis=2), axis=1))


def _keep_out(a: Array, b: Array, centers: Array, keep_out: Array) -> Array:
    """Metres segments a-b (NP, M, 3) cut into the keep-out circles, summed per path."""
    if not len(keep_out):
        return np.zeros(len(a))
    reach, _ = point_segment_distance(centers, a[:, :, None, :], b[:, :, None, :])
    return np.asarray(np.sum(np.maximum(keep_out - reach, 0.0), axis=(1, 2)))


def _terrain(problem: Problem, a: Array, b: Array) -> Array:
    """The worst shortfall below min AGL along each segment a-b (NP, M, 3), the raster
    read at samples no farther apart than the terrain spacing, summed per path."""
    min_agl = problem.scenario.vehicle.planned_agl_m
    if problem.terrain.flat:
        return np.asarray(
            np.sum(np.maximum(min_agl - np.minimum(a[..., 2], b[..., 2]), 0.0), axis=1)
        )
    length = np.hypot(b[..., 0] - a[..., 0], b[..., 1] - a[..., 1])
    samples = np.maximum(np.ceil(length / problem.terrain_spacing_m) + 1, 2).astype(int)
    m = np.arange(samples.max())
    t = np.minimum(m / (samples[..., None] - 1), 1.0)  # (NP, M, samples), padded with ends
    at = a[..., None, :] + t[..., None] * (b - a)[..., None, :]
    short = problem.raster.interpolate(at[..., 0], at[..., 1]) + min_agl - at[..., 2]
    return np.asarray(np.sum(np.maximum(short.max(axis=2), 0.0), axis=1))

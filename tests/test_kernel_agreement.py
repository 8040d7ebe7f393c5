"""The planner's compiled kernel against the one Python implementation of each concept it
copies, on random inputs: corner turns and fillet tangent lengths (path.fillet), the
arc's climb, point-segment distance (mission_planner.geometry), bilinear terrain (dem.bilinear)
and equation (4) (cost.threat_term)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mission_planner.geometry import point_segment_distance
from mission_planner.path.fillet import corners, tangent_lengths_m, turn_angles_rad
from mission_planner.planning._kernels import (
    TERM_THREAT,
    V_CLIMB,
    V_TURN,
    V_TURN_ROOM,
    _ground,
    _segment_distance,
    evaluate_population,
    tile_maxima,
)
from mission_planner.planning.cost import threat_term
from mission_planner.world.dem import bilinear

FLAT = np.zeros((2, 2))


def kernel(
    points: np.ndarray,
    *,
    scale: float = 1.0,
    centers: np.ndarray | None = None,
    radii: np.ndarray | None = None,
    levels: np.ndarray | None = None,
    turn_radius: float = 100.0,
    max_turn: float = 0.0,
    max_climb: float = math.pi / 2,
    max_dive: float = math.pi / 2,
) -> tuple[np.ndarray, np.ndarray]:
    """evaluate_population on flat ground, limits off unless given."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, *points.shape[-2:]))
    c = np.zeros((0, 2)) if centers is None else centers
    r = np.zeros(0) if radii is None else radii
    lv = np.zeros(0) if levels is None else levels
    return evaluate_population(  # type: ignore[no-any-return]
        pts, scale, c, r, lv, 0.0, turn_radius, max_turn, max_climb, max_dive,
        1e9, 0.0, 50.0, 0.0, 0.0, 1.0, FLAT, True, tile_maxima(FLAT), np.zeros((1, 1)),
    )  # fmt: skip


@st.composite
def polylines(draw: st.DrawFn, *, n_min: int = 3, n_max: int = 10) -> np.ndarray:
    """Random polylines with turns below 179 deg (the kernel's clamp) and real legs."""
    n = draw(st.integers(n_min, n_max))
    turns = np.radians(draw(st.lists(st.floats(-178, 178), min_size=n - 2, max_size=n - 2)))
    heading = draw(st.floats(-math.pi, math.pi)) + np.concatenate([[0.0], np.cumsum(turns)])
    length = np.array(draw(st.lists(st.floats(1, 3000), min_size=n - 1, max_size=n - 1)))
    grade = np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=n - 1, max_size=n - 1)))
    steps = np.column_stack([length * np.cos(heading), length * np.sin(heading), length * grade])
    start = np.array([draw(st.floats(-5e3, 5e3)), draw(st.floats(-5e3, 5e3)), 1000.0])
    return np.vstack([start, start + np.cumsum(steps, axis=0)])


@settings(max_examples=200, deadline=None)
@given(polylines())
def test_kernel_turn_angles_are_the_fillet_modules(p: np.ndarray) -> None:
    # Each corner on its own, as a population of 3-point paths: with max_turn 0 the turn
    # violation is the corner's |dpsi| itself.
    corners_alone = np.stack([p[i - 1 : i + 2] for i in range(1, len(p) - 1)])
    _, viol = kernel(corners_alone)
    expected = np.abs(turn_angles_rad(p)[1:-1])
    assert viol[:, V_TURN] == pytest.approx(expected, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(polylines(), st.floats(5, 800), st.floats(0.5, 100))
def test_kernel_fillet_room_is_the_fillet_modules(
    p: np.ndarray, radius: float, scale: float
) -> None:
    _, viol = kernel(p, turn_radius=radius, scale=scale)
    need = tangent_lengths_m(turn_angles_rad(p), radius)
    legs = np.hypot(*np.diff(p[:, :2], axis=0).T)
    shortfall = np.maximum(need[:-1] + need[1:] - legs, 0.0).sum() / scale
    assert viol[0, V_TURN_ROOM] == pytest.approx(shortfall, rel=1e-9, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(polylines(n_min=3, n_max=3), st.floats(5, 800))
@pytest.mark.slow
def test_kernel_arc_climb_is_the_fillet_modules(p: np.ndarray, radius: float) -> None:
    # With climb and dive limits of 0 the climb violation is |gamma| of both legs plus
    # the arc's: the rise between the fillet's tangent points over the arc's length.
    c = corners(p, radius)
    full = tangent_lengths_m(c.turn_rad[1], radius)
    assume(np.all(full <= np.hypot(*np.diff(p[:, :2], axis=0).T)))  # no fillet shrunk
    assume(abs(c.turn_rad[1]) > 1e-6)
    _, viol = kernel(p, turn_radius=radius, max_climb=0.0, max_dive=0.0)
    d = np.diff(p, axis=0)
    legs = np.abs(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))).sum()
    rise = c.arc_end_m[1, 2] - c.arc_start_m[1, 2]
    arc = abs(math.atan2(rise, c.arc_length_h_m[1]))
    assert viol[0, V_CLIMB] == pytest.approx(legs + arc, rel=1e-9, abs=1e-12)


coordinate = st.floats(-1e4, 1e4)


@settings(max_examples=500, deadline=None)
@given(st.lists(coordinate, min_size=6, max_size=6), st.booleans())
@pytest.mark.slow
def test_kernel_point_segment_distance_is_the_geometry_modules(
    xy: list[float], degenerate: bool
) -> None:
    px, py, ax, ay, bx, by = xy
    if degenerate:
        bx, by = ax, ay
    d, _ = point_segment_distance([px, py], [ax, ay], [bx, by])
    assert _segment_distance(px, py, ax, ay, bx, by) == pytest.approx(float(d), abs=1e-7)


@settings(max_examples=200, deadline=None)
@given(
    st.integers(2, 6),
    st.integers(2, 6),
    st.floats(0.5, 50),
    st.lists(st.tuples(st.floats(-100, 400), st.floats(-100, 400)), min_size=1, max_size=20),
    st.integers(0, 2**32 - 1),
)
def test_kernel_bilinear_is_the_terrains(
    rows: int, cols: int, step: float, xy: list[tuple[float, float]], seed: int
) -> None:
    heights = np.random.default_rng(seed).uniform(0, 1000, (rows, cols))
    x0, y0 = 3.0, -7.0
    x, y = np.array(xy).T * step / 10  # inside the grid and beyond every edge
    ours = bilinear(heights, x0, y0, step, x, y)
    theirs = [_ground(a, b, x0, y0, 1.0 / step, heights) for a, b in zip(x, y, strict=True)]
    assert theirs == pytest.approx(ours, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(polylines(n_min=2, n_max=6), st.integers(0, 2**32 - 1), st.floats(1, 100))
def test_kernel_threat_cost_is_eq_4s(p: np.ndarray, seed: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 5))
    # Threats near the path, some reaching it and some not.
    centers = p[rng.integers(0, len(p), k), :2] + rng.normal(0, 300, (k, 2))
    radii = rng.uniform(10, 800, k)
    levels = rng.uniform(0.1, 10, k)
    reach, _ = point_segment_distance(centers[:, None, :], p[None, :-1], p[None, 1:])
    assume(np.all(np.abs(reach - radii[:, None]) > 1e-6 * radii[:, None]))  # off the edge
    terms, _ = kernel(p, scale=scale, centers=centers, radii=radii, levels=levels)
    segments = [p[i : i + 2] for i in range(len(p) - 1)]
    ours = threat_term(
        segments, centers_m=centers, radii_m=radii, levels=levels, metres_per_unit=scale
    )
    assert terms[0, TERM_THREAT] == pytest.approx(ours, rel=1e-9, abs=1e-300)

"""The one fillet geometry (mission_planner.path.fillet): hand-computed corners, and on
random polylines the properties that make an arc a fillet (tangent to both legs, radius
R, tangent points R tan(dpsi/2) from the corner), the sections' exact plan geometry
through every sample, and the altitude profile the checks verify."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission_planner.errors import InputError
from mission_planner.path.fillet import (
    corners,
    fillet_path,
    tangent_lengths_m,
    turn_angles_rad,
)


def test_right_angle_corner_by_hand() -> None:
    # North 1000 m, then east 1000 m: a right turn of 90 deg at (0, 1000).
    p = np.array([[0, 0, 100], [0, 1000, 200], [1000, 1000, 200]], dtype=float)
    c = corners(p, 200.0)
    assert c.turn_rad == pytest.approx([0, -math.pi / 2, 0])
    assert c.tangent_m == pytest.approx([0, 200, 0])  # R tan 45 = R
    assert c.radius_m[1] == pytest.approx(200)
    # The tangent points carry the polyline's own altitude: 0.1 grade on the first leg.
    assert c.arc_start_m[1] == pytest.approx([0, 800, 180])
    assert c.arc_end_m[1] == pytest.approx([200, 1000, 200])
    assert c.centre_m[1] == pytest.approx([200, 800])
    assert c.arc_length_h_m[1] == pytest.approx(200 * math.pi / 2)
    path = fillet_path(p, turn_radius_m=200.0)
    assert [s.kind for s in path.sections] == ["straight", "arc", "straight"]
    arc = path.sections[1]
    assert arc.xy_at(arc.length_h_m / 2) == pytest.approx(
        [200 - 200 / math.sqrt(2), 800 + 200 / math.sqrt(2)]
    )
    # The right turn's finish line is the arc's midpoint.
    assert path.waypoint_distance_m == pytest.approx([0, 800 + 50 * math.pi, 1600 + 100 * math.pi])


@pytest.mark.parametrize(
    ("turn_deg", "radius_m", "tangent_m"),
    [(0, 100, 0), (60, 357.7, 357.7 / math.sqrt(3)), (90, 50, 50), (-120, 10, 10 * math.sqrt(3))],
)
def test_tangent_length_table(turn_deg: float, radius_m: float, tangent_m: float) -> None:
    assert tangent_lengths_m(math.radians(turn_deg), radius_m) == pytest.approx(tangent_m)


def test_short_leg_shrinks_both_fillets_in_proportion() -> None:
    # Two 90 deg turns 100 m apart need 2 R = 400 m of leg: each fillet gets a quarter.
    p = np.array([[0, 0, 0], [0, 1000, 0], [100, 1000, 0], [100, 0, 0]], dtype=float)
    c = corners(p, 200.0)
    assert c.tangent_m == pytest.approx([0, 50, 50, 0])
    assert c.radius_m[1:3] == pytest.approx([50, 50])
    # A repeated waypoint leaves no room at either of its ends, and no heading to turn by.
    repeated = np.array([[0, 0, 0], [0, 100, 0], [0, 100, 0], [100, 200, 0]], dtype=float)
    assert corners(repeated, 50.0).tangent_m == pytest.approx([0, 0, 0, 0])
    with pytest.raises(InputError, match="segment 1"):
        fillet_path(repeated, turn_radius_m=50.0)


@st.composite
def polylines(draw: st.DrawFn) -> tuple[float, np.ndarray]:
    """A radius and a random polyline (legs long enough for their fillets, or not)."""
    radius = draw(st.floats(20, 800))
    n = draw(st.integers(3, 10))
    turns = np.radians(draw(st.lists(st.floats(-175, 175), min_size=n - 2, max_size=n - 2)))
    heading = draw(st.floats(-math.pi, math.pi)) + np.concatenate([[0.0], np.cumsum(turns)])
    length = np.array(draw(st.lists(st.floats(5, 4000), min_size=n - 1, max_size=n - 1)))
    grade = np.array(draw(st.lists(st.floats(-0.2, 0.2), min_size=n - 1, max_size=n - 1)))
    steps = np.column_stack([length * np.cos(heading), length * np.sin(heading), length * grade])
    start = np.array([draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4)), 1000.0])
    return radius, np.vstack([start, start + np.cumsum(steps, axis=0)])


@settings(max_examples=300, deadline=None)
@given(polylines())
@pytest.mark.slow
def test_every_arc_is_a_fillet_of_both_legs(case: tuple[float, np.ndarray]) -> None:
    radius, p = case
    c = corners(p, radius)
    d_in, d_out = np.diff(p[:, :2], axis=0)[:-1], np.diff(p[:, :2], axis=0)[1:]
    # The turn, measured independently: signed angle between the legs.
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    dot = np.einsum("ij,ij->i", d_in, d_out)
    assert turn_angles_rad(p)[1:-1] == pytest.approx(np.arctan2(cross, dot), abs=1e-9)
    u_in = d_in / np.linalg.norm(d_in, axis=1)[:, None]
    u_out = d_out / np.linalg.norm(d_out, axis=1)[:, None]
    i = slice(1, -1)
    r, d = c.radius_m[i], c.tangent_m[i]
    scale = max(1.0, float(np.abs(p).max()))
    # The tangent points lie on the legs, d from the corner, never past the leg's far end.
    assert c.arc_start_m[i, :2] == pytest.approx(p[i, :2] - d[:, None] * u_in, abs=1e-9 * scale)
    assert c.arc_end_m[i, :2] == pytest.approx(p[i, :2] + d[:, None] * u_out, abs=1e-9 * scale)
    legs = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    assert np.all(c.tangent_m[:-1] + c.tangent_m[1:] <= legs * (1 + 1e-12))
    # d = r tan(theta / 2), with r = R unless the legs were too short for it.
    theta = np.abs(c.turn_rad[i])
    assert d == pytest.approx(r * np.tan(theta / 2), rel=1e-9)
    assert np.all(r <= radius * (1 + 1e-12))
    full = c.tangent_m[i] >= tangent_lengths_m(c.turn_rad[i], radius) * (1 - 1e-12)
    assert r[full] == pytest.approx(radius, rel=1e-9)
    # The centre is r from both tangent points, on the normals of both legs (tangency),
    # on the side the aircraft turns to.
    turning = theta > 0
    for point, u in ((c.arc_start_m[i, :2], u_in), (c.arc_end_m[i, :2], u_out)):
        to_centre = (c.centre_m[i] - point)[turning]
        assert np.linalg.norm(to_centre, axis=1) == pytest.approx(r[turning], rel=1e-9)
        along = np.einsum("ij,ij->i", to_centre, u[turning])
        assert np.all(np.abs(along) <= 1e-9 * (r[turning] + scale))
        left = u[turning, 0] * to_centre[:, 1] - u[turning, 1] * to_centre[:, 0]
        assert np.all(np.sign(left) == np.sign(c.turn_rad[i][turning]))


@settings(max_examples=200, deadline=None)
@given(polylines(), st.floats(2.0, 25.0))
@pytest.mark.slow
def test_sections_pass_through_every_sample(case: tuple[float, np.ndarray], spacing: float) -> None:
    radius, p = case
    try:
        path = fillet_path(p, turn_radius_m=radius, spacing_m=spacing)
    except InputError as exc:
        assert "folds back" in str(exc)
        return
    xyz, s = path.points_enu_m, path.distance_m
    scale = max(1.0, float(np.abs(p).max()))
    for section in path.sections:
        k = slice(section.first, section.last + 1)
        along = s[k] - s[section.first]
        assert section.xy_at(along) == pytest.approx(xyz[k, :2], abs=1e-9 * scale)
        assert along[-1] == pytest.approx(section.length_h_m, abs=1e-9 * scale)
    # Horizontal distance is arc length: chords never longer than their distance step.
    chord = np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1)
    assert np.all(chord <= np.diff(s) * (1 + 1e-9) + 1e-9 * scale)
    # Finish lines in order, at the start and the end.
    w = path.waypoint_distance_m
    assert w[0] == 0 and w[-1] == s[-1] and np.all(np.diff(w) >= 0)


@settings(max_examples=200, deadline=None)
@given(polylines())
@pytest.mark.slow
def test_reference_altitude_is_the_polyline_on_straights_and_linear_on_arcs(
    case: tuple[float, np.ndarray],
) -> None:
    radius, p = case
    try:
        path = fillet_path(p, turn_radius_m=radius)  # no limits: the reference profile
    except InputError:
        return
    c = corners(p, radius)
    xyz, s = path.points_enu_m, path.distance_m
    for section in path.sections:
        k = slice(section.first, section.last + 1)
        if section.kind == "straight":
            leg = section.waypoint
            a, b = p[leg], p[leg + 1]
            along = np.linalg.norm(xyz[k, :2] - a[:2], axis=1)
            expected = a[2] + along / np.linalg.norm(b[:2] - a[:2]) * (b[2] - a[2])
        else:
            w = section.waypoint
            z0, z1 = c.arc_start_m[w, 2], c.arc_end_m[w, 2]
            frac = (s[k] - s[section.first]) / max(section.length_h_m, 1e-300)
            expected = z0 + frac * (z1 - z0) if section.length_h_m > 0 else np.array([z0])
        assert xyz[k, 2] == pytest.approx(expected, abs=1e-6)


def test_altitude_fit_is_applied_only_with_limits() -> None:
    # Level, then a 30 deg corner between two legs climbing at 99.9 % of 10 deg: the arc
    # is steeper than the limit, and with the limits the climb starts earlier.
    grade = 0.999 * math.tan(math.radians(10))
    p1 = [1000, 0, 500 + 1000 * grade]
    p2 = [p1[0] + 1000 * math.cos(math.pi / 6), 500, p1[2] + 1000 * grade]
    p = np.array([[-3000, 0, 500], [0, 0, 500], p1, p2])
    reference = fillet_path(p, turn_radius_m=159.0)
    fitted = fillet_path(p, turn_radius_m=159.0, max_climb_deg=10, max_dive_deg=10)
    assert reference.altitude_profile == "polyline" and fitted.altitude_profile == "raised"
    # The same plan geometry (sampled more finely where the fit may steepen it), raised.
    assert [(a.kind, a.start_enu_m, a.length_h_m) for a in reference.sections] == [
        (a.kind, a.start_enu_m, a.length_h_m) for a in fitted.sections
    ]
    below = np.interp(fitted.distance_m, reference.distance_m, reference.points_enu_m[:, 2])
    assert np.all(fitted.points_enu_m[:, 2] >= below - 1e-9)
    assert np.any(fitted.points_enu_m[:, 2] > below + 0.1)
    slope = np.diff(fitted.points_enu_m[:, 2]) / np.diff(fitted.distance_m)
    assert slope.max() <= math.tan(math.radians(10)) * (1 + 1e-6)

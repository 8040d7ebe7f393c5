"""Flyable paths: the constraint report against hand-computed values, each kind of
violation on its own, smoothing properties on random polylines, and `uavplan check`."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from mission_planner.cli import check as check_cli
from mission_planner.cli import exit_code
from mission_planner.errors import InputError, UavplanError
from mission_planner.path.fillet import LIMIT_REL_TOL
from mission_planner.path.fillet import altitude_profile as _altitude_profile
from mission_planner.path.flyable import (
    CheckReport,
    check_path,
    check_smoothed,
    smooth_path,
    terrain_sample_spacing_m,
)
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario, parse_scenario
from mission_planner.world.terrain import Terrain

G = 9.80665
PEAK = {"center": [1500, 600], "height": 450, "spread": [150, 150]}
THREATS = [
    {"center": [1500, -350], "radius": 150, "level": 5},
    {"center": [-2000, 2000], "radius": 100, "level": 1},
]
VEHICLE = {
    "cruise_speed_m_s": 30,
    "max_bank_deg": 30,
    "max_turn_deg": 40,
    "max_climb_deg": 10,
    "max_dive_deg": 10,
    "min_agl_m": 100,
    "max_altitude_m": 1500,
    "threat_margin_m": 100,
}


def scenario_data(**vehicle: float) -> dict[str, Any]:
    """A scenario in metres (1 m per map unit) with one peak and two threats."""
    return {
        "name": "flyable-test",
        "frame": {"home": {"latitude_deg": 47.0, "longitude_deg": 8.0}, "metres_per_unit": 1},
        "start": [0, 0, 500],
        "goal": [3000, 300, 520],
        "terrain": {"peaks": [PEAK]},
        "threats": THREATS,
        "vehicle": {**VEHICLE, **vehicle},
        "weights": {"length": 0.5, "height": 0.3, "threat": 0.2},
        "planner": {"lateral_range": 500},
    }


def make_scenario(**vehicle: float) -> Scenario:
    return parse_scenario(scenario_data(**vehicle))


SCENARIO = make_scenario()
R = 30.0**2 / (G * math.tan(math.radians(30)))  # 158.96 m
CLEAN = [[0, 0, 500], [1000, 0, 500], [2000, 300, 520], [3000, 300, 520]]


def entry(report: CheckReport, kind: str, index: int, quantity: str, threat: int | None = None):
    (found,) = [
        e
        for e in report.entries
        if (e.kind, e.index, e.quantity, e.threat) == (kind, index, quantity, threat)
    ]
    return found


def failing(report: CheckReport) -> set[str]:
    return {e.quantity for e in report.failures}


# ------------------------------------------------------------------ check, hand-computed


def test_turn_radius_is_level_turn_radius() -> None:
    assert SCENARIO.vehicle.turn_radius_min_m == pytest.approx(R, rel=1e-12)
    assert pytest.approx(158.96, abs=0.01) == R


def test_clean_polyline_passes_with_hand_computed_values() -> None:
    report = check_path(np.array(CLEAN, dtype=float), SCENARIO)
    assert report.passed, report.table(failures_only=True)
    turn = math.degrees(math.atan(0.3))  # 16.70 deg at both corners
    assert entry(report, "waypoint", 1, "turn_angle").value == pytest.approx(turn)
    assert entry(report, "waypoint", 2, "turn_angle").value == pytest.approx(turn)
    assert entry(report, "waypoint", 1, "turn_angle").limit == 40
    assert entry(report, "waypoint", 3, "altitude").value == 520
    climb = entry(report, "segment", 1, "climb_angle")
    assert climb.value == pytest.approx(math.degrees(math.atan2(20, math.hypot(1000, 300))))
    assert (climb.limit, climb.unit) == (10, "deg")
    leg = entry(report, "segment", 1, "leg_length")
    assert leg.value == pytest.approx(math.hypot(1000, 300))
    assert leg.limit == pytest.approx(2 * R * math.tan(math.radians(turn) / 2))
    # The first leg has a fillet at its far end only.
    assert entry(report, "segment", 0, "leg_length").limit == pytest.approx(
        R * math.tan(math.radians(turn) / 2)
    )
    # Segment 0 (y = 0, x in [0, 1000]) is closest to threat 0 at (1000, 0).
    clearance = entry(report, "segment", 0, "threat_clearance", threat=0)
    assert clearance.value == pytest.approx(math.hypot(500, 350) - 150)
    assert clearance.limit == 100
    assert entry(report, "segment", 0, "agl_min").value == pytest.approx(500, abs=1e-6)
    # No turn entries at the start and the goal; one climb-or-dive entry per segment.
    quantities = [(e.kind, e.index, e.quantity) for e in report.entries]
    assert ("waypoint", 0, "turn_angle") not in quantities
    assert ("waypoint", 3, "turn_angle") not in quantities
    assert sum(q[2] in {"climb_angle", "dive_angle"} for q in quantities) == 3
    assert sum(e.quantity == "threat_clearance" for e in report.entries) == 3 * 2


def with_points(**changes: list[float]) -> list[list[float]]:
    out = [list(p) for p in CLEAN]
    for name, point in changes.items():
        out[int(name[1:])] = point
    return out


VIOLATIONS = {
    # name: (polyline, the one quantity that fails, where, hand-computed value)
    "turn": (
        with_points(w2=[2000, 900, 520]),
        "turn_angle",
        ("waypoint", 1),
        math.degrees(math.atan2(900, 1000)),
    ),
    "altitude": ([[x, y, 1600] for x, y, _ in CLEAN], "altitude", ("waypoint", 0), 1600),
    "climb": (
        with_points(w2=[2000, 300, 800], w3=[3000, 300, 800]),
        "climb_angle",
        ("segment", 1),
        math.degrees(math.atan2(300, math.hypot(1000, 300))),
    ),
    "dive": (
        with_points(w2=[2000, 300, 250], w3=[3000, 300, 250]),
        "dive_angle",
        ("segment", 1),
        math.degrees(math.atan2(250, math.hypot(1000, 300))),
    ),
    "agl-low": ([[x, y, 50] for x, y, _ in CLEAN], "agl_min", ("segment", 0), 50),
    # Level over the peak's top, between waypoints: only the samples see it.
    "agl-peak": (
        with_points(w1=[1000, 600, 500], w2=[2000, 600, 500]),
        "agl_min",
        ("segment", 1),
        500 - 450,
    ),
    # 200 m from threat 0's centre, 50 m from its edge: inside the 100 m margin.
    "threat": (
        with_points(w1=[1000, -150, 500], w2=[2000, -150, 520]),
        "threat_clearance",
        ("segment", 1),
        50,
    ),
    # 58 m of leg between turns needing R tan(15.5 deg) + R tan(11.5 deg) = 76 m.
    "leg-length": (
        [[0, 0, 500], [1000, 0, 500], [1050, 30, 500], [3000, 300, 500]],
        "leg_length",
        ("segment", 1),
        math.hypot(50, 30),
    ),
}


@pytest.mark.parametrize("name", VIOLATIONS)
def test_each_violation_is_flagged_alone(name: str) -> None:
    polyline, quantity, (kind, index), value = VIOLATIONS[name]
    report = check_path(np.array(polyline, dtype=float), SCENARIO)
    assert not report.passed
    assert failing(report) == {quantity}, report.table(failures_only=True)
    threat = 0 if quantity == "threat_clearance" else None
    found = entry(report, kind, index, quantity, threat)
    assert not found.passed
    assert found.value == pytest.approx(value, abs=1e-6)
    # The entries keep their JSON shape, and the table says FAIL where they fail.
    assert all(
        set(e) >= {"kind", "index", "quantity", "value", "limit", "unit", "passed"}
        for e in report.to_json()
    )
    assert "FAIL" in report.table(failures_only=True)


def test_json_entries_are_plain_and_serialisable() -> None:
    report = check_path(np.array(CLEAN, dtype=float), SCENARIO)
    data = json.loads(json.dumps(report.to_json(), allow_nan=False))
    assert data[0] == {
        "kind": "waypoint",
        "index": 0,
        "quantity": "altitude",
        "value": 500.0,
        "limit": 1500.0,
        "unit": "m",
        "passed": True,
    }
    assert [e for e in data if e["quantity"] == "threat_clearance"][1]["threat"] == 1


def test_terrain_sampling_is_finer_than_features_and_10_m() -> None:
    terrain = Terrain.of(SCENARIO)
    assert terrain_sample_spacing_m(terrain) == 10.0
    narrow = parse_scenario(
        {**scenario_data(), "terrain": {"peaks": [{**PEAK, "spread": [40, 60]}]}}
    )
    assert terrain_sample_spacing_m(Terrain.of(narrow)) == pytest.approx(40 / 8)


def test_vertical_leg_fails_the_check_and_cannot_be_smoothed() -> None:
    polyline = np.array(with_points(w2=[1000, 0, 600]), dtype=float)
    report = check_path(polyline, SCENARIO)
    assert entry(report, "segment", 1, "climb_angle").value == pytest.approx(90)
    with pytest.raises(InputError, match="segment 1"):
        smooth_path(polyline, SCENARIO)


# ------------------------------------------------------------------- smoothing, by hand


def test_clean_polyline_stays_clean_after_smoothing() -> None:
    smooth = smooth_path(np.array(CLEAN, dtype=float), SCENARIO)
    report = check_smoothed(smooth, SCENARIO)
    assert report.passed, report.table()
    assert [s.kind for s in smooth.sections] == ["straight", "arc", "straight", "arc", "straight"]
    arc = smooth.sections[1]
    assert arc.radius_m == pytest.approx(R)
    assert arc.turn_deg == pytest.approx(math.degrees(math.atan(0.3)))  # left turn
    assert smooth.sections[3].turn_deg == pytest.approx(-math.degrees(math.atan(0.3)))
    assert arc.length_h_m == pytest.approx(R * math.atan(0.3))
    assert np.all(smooth.curvature_1_m[arc.first : arc.last + 1] == pytest.approx(1 / R))
    assert smooth.on_turn.sum() == sum(s.last - s.first + 1 for s in smooth.sections[1::2])
    # The first tangent point is R tan(dpsi/2) before waypoint 1, on the first leg.
    d = R * math.tan(math.atan(0.3) / 2)
    assert smooth.points_enu_m[arc.first] == pytest.approx([1000 - d, 0, 500])


def test_arc_altitude_is_linear_and_steeper_than_the_legs() -> None:
    # Both legs climb at 99.9 % of the limit around a 30 deg turn: the polyline passes,
    # but the arc (R theta) is shorter than the two tangent lengths (2 R tan(theta/2))
    # it replaces, so it climbs at (2 tan(theta/2) / theta) times the legs' grade.
    grade = 0.999 * math.tan(math.radians(10))
    heading = math.radians(30)
    p1 = [1000, 0, 500 + 1000 * grade]
    p2 = [p1[0] + 1000 * math.cos(heading), 1000 * math.sin(heading), p1[2] + 1000 * grade]
    polyline = np.array([[0, 0, 500], p1, p2])
    assert check_path(polyline, SCENARIO).passed
    smooth = smooth_path(polyline, SCENARIO)
    # No slack to climb earlier (the first leg starts at the start) nor to finish later
    # (the last leg ends at the goal): the reference profile stays, and is reported.
    assert smooth.altitude_profile == "unresolved"
    report = check_smoothed(smooth, SCENARIO)
    assert failing(report) == {"climb_angle"}
    steeper = grade * 2 * math.tan(heading / 2) / heading
    assert entry(report, "path", report.failures[0].index, "climb_angle").value == pytest.approx(
        math.degrees(math.atan(steeper)), rel=1e-9
    )
    arc = smooth.sections[1]
    z = smooth.points_enu_m[arc.first : arc.last + 1, 2]
    s = smooth.distance_m[arc.first : arc.last + 1]
    assert np.diff(z) / np.diff(s) == pytest.approx(steeper, rel=1e-9)


def test_arc_climb_is_absorbed_by_climbing_earlier_when_there_is_room() -> None:
    # The same corner, after a level leg: the profile starts the climb a little earlier
    # on the straights before the arc, never dropping below the reference.
    grade = 0.999 * math.tan(math.radians(10))
    heading = math.radians(30)
    p1 = [1000, 0, 500 + 1000 * grade]
    p2 = [p1[0] + 1000 * math.cos(heading), 1000 * math.sin(heading), p1[2] + 1000 * grade]
    polyline = np.array([[-3000, 0, 500], [0, 0, 500], p1, p2])
    smooth = smooth_path(polyline, SCENARIO)
    assert smooth.altitude_profile == "raised"
    assert check_smoothed(smooth, SCENARIO).passed
    xyz = smooth.points_enu_m
    # Samples at or after the arc's end are the reference, on the last leg.
    arc = smooth.sections[-2]
    assert arc.kind == "arc" and arc.waypoint == 2
    after = xyz[arc.last :]
    along = np.linalg.norm(after[:, :2] - np.array(p2[:2]), axis=1)
    assert after[:, 2] == pytest.approx(p2[2] - along * grade, abs=1e-9)
    # Before the climb began the level leg is untouched.
    assert np.all(xyz[xyz[:, 0] < -2500, 2] == 500)


def test_altitude_profile_table() -> None:
    s = np.array([0.0, 100.0, 110.0, 300.0])
    z = np.array([0.0, 0.0, 10.0, 10.0])  # 1:1 between 100 m and 110 m
    raised, name = _altitude_profile(z, s, climb=0.2, dive=0.2)
    assert name == "raised"
    assert raised == pytest.approx([0.0, 8.0, 10.0, 10.0])
    # No room before the step (it starts at 0 m): finish the climb later instead.
    lowered, name = _altitude_profile(z[1:], s[1:], climb=0.2, dive=0.2)
    assert name == "lowered"
    assert lowered == pytest.approx([0.0, 2.0, 10.0])
    # No room either side: the reference stays, for the check to report.
    kept, name = _altitude_profile(
        np.array([0.0, 10.0]), np.array([0.0, 10.0]), climb=0.2, dive=0.2
    )
    assert name == "unresolved" and kept == pytest.approx([0.0, 10.0])
    # Within the limits: untouched, the very same array.
    same, name = _altitude_profile(z, s * 100, climb=0.2, dive=0.2)
    assert name == "polyline" and same is not None and np.array_equal(same, z)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.5, 500), st.floats(-100, 100)), min_size=1, max_size=40),
    st.floats(0.01, 1.0),
    st.floats(0.01, 1.0),
)
def test_altitude_profile_properties(
    steps: list[tuple[float, float]], climb: float, dive: float
) -> None:
    s = np.concatenate([[0.0], np.cumsum([h for h, _ in steps])])
    z = np.concatenate([[1000.0], 1000.0 + np.cumsum([dz for _, dz in steps])])
    out, name = _altitude_profile(z, s, climb=climb, dive=dive)
    assert out[0] == z[0] and out[-1] == z[-1]
    slope = np.diff(out) / np.diff(s)
    if name == "unresolved":
        assert np.array_equal(out, z)
        return
    slack = LIMIT_REL_TOL * max(climb, dive)  # the tolerance every limit is compared with
    assert slope.max() <= climb + slack
    assert -slope.min() <= dive + slack
    if name == "raised":
        assert np.all(out >= z - 1e-9)
    elif name == "lowered":
        assert np.all(out <= z + 1e-9)
    else:
        assert np.array_equal(out, z)


def test_threat_inside_the_corner_is_caught_after_smoothing() -> None:
    # A 90 deg corner at (1000, 0); threat centre (875, 125), radius 20: the legs pass
    # 105 m from its edge (margin 100) but the arc cuts the corner to within
    # R - (R - 125) sqrt(2) - 20 = 90.9 m of it.
    data = scenario_data(max_turn_deg=100)
    data["threats"] = [{"center": [875, 125], "radius": 20, "level": 1}]
    scenario = parse_scenario(data)
    polyline = np.array([[0, 0, 500], [1000, 0, 500], [1000, 1000, 500]], dtype=float)
    assert check_path(polyline, scenario).passed
    report = check_smoothed(smooth_path(polyline, scenario), scenario)
    assert failing(report) == {"threat_clearance"}
    expected = R - (R - 125) * math.sqrt(2) - 20
    # Chords between samples lie inside the arc, towards the threat: at most the sag
    # (10 m)^2 / (8 R) closer.
    value = report.failures[0].value
    assert expected - 10**2 / (8 * R) - 1e-9 <= value <= expected


def test_short_leg_tightens_the_fillets_and_is_reported() -> None:
    polyline = np.array(VIOLATIONS["leg-length"][0], dtype=float)
    smooth = smooth_path(polyline, SCENARIO)
    theta1 = math.atan2(30, 50)
    theta2 = theta1 - math.atan2(270, 1950)
    need = R * (math.tan(theta1 / 2) + math.tan(theta2 / 2))
    fit = math.hypot(50, 30) / need
    arcs = [s for s in smooth.sections if s.kind == "arc"]
    assert [a.radius_m for a in arcs] == pytest.approx([R * fit, R * fit])
    report = check_smoothed(smooth, SCENARIO)
    assert failing(report) == {"curvature"}
    assert report.failures[0].value == pytest.approx(1 / (R * fit))
    # The fillets meet: no straight on the short leg.
    assert [s.kind for s in smooth.sections] == ["straight", "arc", "arc", "straight"]


# ------------------------------------------------------------------ smoothing, properties

RADII = {speed: speed**2 / (G * math.tan(math.radians(30))) for speed in (20.0, 30.0, 45.0)}
SCENARIOS = {speed: make_scenario(cruise_speed_m_s=speed) for speed in RADII}


@st.composite
def flyable_polylines(draw: st.DrawFn) -> tuple[float, np.ndarray]:
    """Random polylines whose legs are long enough for their fillets (check passes it)."""
    speed = draw(st.sampled_from(sorted(RADII)))
    r = RADII[speed]
    n = draw(st.integers(2, 12))
    turn = np.zeros(n)
    turn[1:-1] = np.radians(draw(st.lists(st.floats(-170, 170), min_size=n - 2, max_size=n - 2)))
    need = r * np.tan(np.abs(turn) / 2)
    extra = np.array(draw(st.lists(st.floats(0, 3000), min_size=n - 1, max_size=n - 1)))
    length = need[:-1] + need[1:] + extra + 1.0
    heading = draw(st.floats(-math.pi, math.pi)) + np.cumsum(turn[:-1])
    grade = np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=n - 1, max_size=n - 1)))
    start = np.array([draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4)), 800.0])
    steps = np.column_stack([length * np.cos(heading), length * np.sin(heading), length * grade])
    return speed, np.vstack([start, start + np.cumsum(steps, axis=0)])


def menger_curvature(xy: np.ndarray) -> np.ndarray:
    """Curvature of the circle through each three consecutive samples (plan view)."""
    a, b, c = xy[:-2], xy[1:-1], xy[2:]
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    sides = (
        np.linalg.norm(b - a, axis=1)
        * np.linalg.norm(c - b, axis=1)
        * np.linalg.norm(c - a, axis=1)
    )
    return 2 * np.abs(cross) / sides


def polyline_length(p: np.ndarray, dims: int = 3) -> float:
    return float(np.linalg.norm(np.diff(p[:, :dims], axis=0), axis=1).sum())


@settings(max_examples=300, deadline=None)
@given(flyable_polylines())
@pytest.mark.slow
def test_smoothing_keeps_ends_curvature_and_length(case: tuple[float, np.ndarray]) -> None:
    speed, polyline = case
    scenario = SCENARIOS[speed]
    r = RADII[speed]
    legs = [e for e in check_path(polyline, scenario).entries if e.quantity == "leg_length"]
    assert all(e.passed for e in legs)

    smooth = smooth_path(polyline, scenario)
    xyz = smooth.points_enu_m
    assert np.array_equal(xyz[0], polyline[0])
    assert np.array_equal(xyz[-1], polyline[-1])
    assert smooth.curvature_1_m.max() <= (1 / r) * (1 + 1e-9)
    # Measured from the samples themselves, not from what the smoother says.
    assert menger_curvature(xyz[:, :2]).max(initial=0) <= (1 / r) * (1 + 1e-6)
    assert smooth.length_m <= polyline_length(polyline) * (1 + 1e-12)
    assert polyline_length(xyz, 2) <= polyline_length(polyline, 2) * (1 + 1e-12)
    spacing = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    assert spacing.max() <= 10.0 * (1 + 1e-9)
    assert spacing.min() > 0
    assert np.all(np.diff(smooth.distance_m) > 0)
    assert smooth.distance_m[-1] == pytest.approx(sum(s.length_h_m for s in smooth.sections))
    # The altitude never leaves the polyline's range (straights keep the polyline's own).
    assert polyline[:, 2].min() - 1e-9 <= xyz[:, 2].min()
    assert xyz[:, 2].max() <= polyline[:, 2].max() + 1e-9
    (curvature,) = [
        e for e in check_smoothed(smooth, scenario).entries if e.quantity == "curvature"
    ]
    assert curvature.passed


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(200, 1000)),
        min_size=2,
        max_size=12,
    )
)
def test_any_polyline_smooths_and_short_legs_are_reported(points: list[tuple]) -> None:
    polyline = np.array(points, dtype=float)
    if np.hypot(*np.diff(polyline[:, :2], axis=0).T).min() < 1.0:
        return  # a vertical leg: tested on its own above
    legs_ok = all(
        e.passed for e in check_path(polyline, SCENARIO).entries if e.quantity == "leg_length"
    )
    try:
        smooth = smooth_path(polyline, SCENARIO)
    except InputError as exc:  # only a path that folds back onto itself, fillets squeezed
        assert "folds back" in str(exc) and not legs_ok
        return
    assert np.array_equal(smooth.points_enu_m[0], polyline[0])
    assert np.array_equal(smooth.points_enu_m[-1], polyline[-1])
    assert smooth.length_m <= polyline_length(polyline) * (1 + 1e-12)
    curvature = [e for e in check_smoothed(smooth, SCENARIO).entries if e.quantity == "curvature"]
    assert curvature[0].passed == legs_ok


# ------------------------------------------------------------------------ uavplan check


def run_check(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="uavplan")
    check_cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["check", *argv])
    try:
        return int(args.func(args))
    except UavplanError as exc:  # as mission_planner.cli.main does
        print(f"uavplan check: error: {exc}", file=sys.stderr)
        return exit_code(exc)


def write_plan(tmp_path: Path, waypoints: list[list[float]], **fields: Any) -> Path:
    """A plan.json as `uavplan plan` writes it, with the keys `check` reads."""
    path = tmp_path / "out" / "plan.json"
    path.parent.mkdir(exist_ok=True)
    spec = SCENARIO.model_dump(mode="json")
    path.write_text(
        json.dumps({"scenario_spec": spec, "waypoints_enu_m": waypoints, **fields}),
        encoding="utf-8",
    )
    return path


@pytest.mark.slow
def test_cli_clean_plan_exits_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_check(str(write_plan(tmp_path, CLEAN))) == 0
    out = capsys.readouterr().out
    assert "turn_angle" in out and "curvature" in out and "FAIL" not in out
    assert "checks pass" in out


@pytest.mark.slow
def test_cli_failing_plan_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = write_plan(tmp_path, VIOLATIONS["threat"][0])
    assert run_check(str(plan), "--failures-only") == 1
    out = capsys.readouterr().out
    rows = [
        line for line in out.splitlines() if line.startswith(("waypoint ", "segment ", "path "))
    ]
    assert rows and all(line.endswith("FAIL") for line in rows)
    assert any("threat_clearance T1" in line for line in rows)
    assert "checks FAIL" in out


@pytest.mark.slow
def test_cli_json_and_scenario_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The stored scenario allows 10 deg turns: CLEAN fails against it...
    strict = make_scenario(max_turn_deg=10).model_dump(mode="json")
    plan = write_plan(tmp_path, CLEAN, scenario_spec=strict)
    assert run_check(str(plan), "--json") == 1
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] is False
    # (A 10 deg turn limit leaves no spiral climb a turn onto the first leg: the straight
    # climb-out it falls back to is then longer than allowed.)
    failed = {e["quantity"] for e in data["checks"] if not e["passed"]}
    assert "turn_angle" in failed and failed <= {"turn_angle", "takeoff_straight_length"}
    # ...and passes against the scenario file given on the command line.
    scenario_file = tmp_path / "flyable.yaml"
    scenario_file.write_text(yaml.safe_dump(scenario_data()), encoding="utf-8")
    assert run_check(str(plan), "--scenario", str(scenario_file), "--json") == 0
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] is True
    kinds = {e["kind"] for e in data["checks"]}
    assert kinds == {"waypoint", "segment", "path", "takeoff", "ending", "failsafe"}
    assert all(e.get("severity") == "note" for e in data["checks"] if e["kind"] == "failsafe")
    assert data["takeoff"]["chosen"] is True and 0 <= data["takeoff"]["heading_deg"] < 360


@pytest.mark.slow
def test_cli_vertical_leg_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_check(str(write_plan(tmp_path, with_points(w2=[1000, 0, 600])))) == 1
    assert "cannot be built: segment 1" in capsys.readouterr().out


GOOD_SPEC = SCENARIO.model_dump(mode="json")


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "cannot read plan"),
        ("{not json", "invalid JSON"),
        ("[1, 2]", "JSON object"),
        (json.dumps({"scenario_spec": GOOD_SPEC}), "waypoints_enu_m: required key is missing"),
        (json.dumps({"waypoints_enu_m": CLEAN}), "scenario_spec: required key is missing"),
        (
            json.dumps({"scenario_spec": GOOD_SPEC, "waypoints_enu_m": [[0, 0]]}),
            "waypoints_enu_m[0]",
        ),
        (
            json.dumps({"scenario_spec": GOOD_SPEC, "waypoints_enu_m": [[0, 0, 0]]}),
            "waypoints_enu_m: Tuple should have at least 2 items",
        ),
        (
            json.dumps(
                {
                    "scenario_spec": {**GOOD_SPEC, "vehicle": {**VEHICLE, "max_bank_deg": 95}},
                    "waypoints_enu_m": CLEAN,
                }
            ),
            "scenario_spec: vehicle.max_bank_deg",
        ),
    ],
)
def test_cli_bad_input_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, message: str
) -> None:
    plan = tmp_path / "plan.json"
    if content is not None:
        plan.write_text(content, encoding="utf-8")
    assert run_check(str(plan)) == 2
    err = capsys.readouterr().err
    assert message in err and str(plan) in err and "Traceback" not in err


def test_cli_bad_scenario_option_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = write_plan(tmp_path, CLEAN)
    assert run_check(str(plan), "--scenario", str(tmp_path / "missing.yaml")) == 2
    assert "cannot read scenario" in capsys.readouterr().err


def test_paper_scenario_straight_line_crosses_its_threats() -> None:
    scenario = load_scenario(Path(__file__).parent.parent / "missions" / "paper.yaml")
    straight = np.array([scenario.start, scenario.goal], dtype=float) * scenario.scale
    report = check_path(straight, scenario)
    # The paper's straight line crosses its threats (that is the point of the scenario).
    assert "threat_clearance" in failing(report)


@pytest.mark.slow
def test_the_agl_margin_is_planned_and_checked_above_min_agl() -> None:
    """vehicle.agl_margin_m: the planner and the checks keep min_agl_m + the margin above
    the terrain (the flight is then held to min_agl_m); a start inside the margin is
    refused at load, naming both fields."""
    from mission_planner.errors import ScenarioError
    from mission_planner.path.stage import check
    from mission_planner.planning.planner import plan

    base = yaml.safe_load((Path(__file__).parent.parent / "missions/valley.yaml").read_text())
    floor = {}
    for margin in (0.0, 20.0):
        data = json.loads(json.dumps(base))
        data["vehicle"]["agl_margin_m"] = margin
        scenario = parse_scenario(data, source="valley.yaml")
        assert scenario.vehicle.planned_agl_m == scenario.vehicle.min_agl_m + margin
        result = plan(scenario, algorithm="default", seed=1)
        assert result.feasible
        path = smooth_path(result.waypoints_enu_m, scenario).points_enu_m
        ground = Terrain.of(scenario)(path[:, 0], path[:, 1])
        floor[margin] = float(np.min(path[:, 2] - ground))
        report = check(result.waypoints_enu_m, scenario)
        limits = {e.limit for e in report.entries if e.quantity == "agl_min"}
        assert limits == {scenario.vehicle.min_agl_m + margin}
    assert floor[20.0] >= base["vehicle"]["min_agl_m"] + 20.0 - 1e-6
    assert floor[0.0] < base["vehicle"]["min_agl_m"] + 20.0  # the margin made the difference
    low = json.loads(json.dumps(base))
    low["vehicle"]["agl_margin_m"] = 40.0  # the start is 123 m up: 23 m above min_agl_m
    with pytest.raises(ScenarioError, match=r"agl_margin_m \(40 m\).*at most 23 m"):
        parse_scenario(low, source="valley.yaml")

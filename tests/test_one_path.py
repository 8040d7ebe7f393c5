"""The path the checks verified is, point for point, the path the flight's guidance
follows and the path the flight is scored against: for a planned paper mission and the
hand-made zig-zag (through the mission file and the route read back from it, as
`uavplan run` flies them), and for a profile the altitude fit had to raise."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_flyable import make_scenario

from flightsim.fly import guidance_path
from flightsim.report import reference_path
from flightsim.route import Route, route_from_mission
from flightsim.score import REFERENCE_STEP_M, resample, track_errors
from mission_planner.mission import plan_file
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import read_mission, write_mission
from mission_planner.path.flyable import check_path, check_smoothed, smooth_path
from mission_planner.planning import planner
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario

from handmade import paper_zigzag_m

MISSIONS = Path(__file__).parent.parent / "missions"
# Route points come back from the mission's latitude and longitude to within a micrometre.
ROUND_TRIP_M = 1e-6


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(MISSIONS / "paper.yaml")


@pytest.fixture(scope="module")
def planned(paper: Scenario) -> planner.PlanResult:
    result = planner.plan(paper, seed=1)
    assert result.feasible
    return result


def flown_route(scenario: Scenario, waypoints: np.ndarray, folder: Path) -> Route:
    """The route the flight reads from the exported mission file."""
    path = folder / "mission.plan"
    write_mission(build_mission_from(scenario, waypoints), path)
    return route_from_mission(read_mission(path), scenario)


def assert_same_path(
    scenario: Scenario, waypoints: np.ndarray, scored: np.ndarray, folder: Path
) -> None:
    checked = smooth_path(waypoints, scenario)
    assert (check_path(waypoints, scenario) + check_smoothed(checked, scenario)).passed
    guided = guidance_path(flown_route(scenario, waypoints, folder), scenario)

    # The same samples at the same stations: guidance reference, scoring reference, check.
    xyz, s = checked.points_enu_m, checked.distance_m
    assert guided.reference_m.shape == scored.shape == xyz.shape
    np.testing.assert_allclose(guided.reference_station_m, s, rtol=0, atol=ROUND_TRIP_M)
    np.testing.assert_allclose(guided.reference_m, xyz, rtol=0, atol=ROUND_TRIP_M)
    np.testing.assert_allclose(scored, xyz, rtol=0, atol=1e-9)
    # The lines and arcs the tracker steers along, and the altitude the guidance demands,
    # pass through every checked sample.
    np.testing.assert_allclose(guided.points_at(s), xyz, rtol=0, atol=ROUND_TRIP_M)
    np.testing.assert_allclose(guided.stations_m, checked.waypoint_distance_m, atol=ROUND_TRIP_M)

    # Flown exactly, the guidance path scores zero but for the arcs' sag below the
    # chords between samples (at most (10 m)^2 / 8 R) and the chord's own altitude.
    flown = guided.points_at(np.linspace(0.0, guided.length_m, 20_001))
    xte, altitude_error, _ = track_errors(resample(scored, REFERENCE_STEP_M), flown)
    sag = 10.0**2 / (8 * scenario.vehicle.turn_radius_min_m)
    assert xte.max() <= sag + ROUND_TRIP_M
    assert altitude_error.max() <= 1e-4


def test_planned_paper_mission_is_checked_flown_and_scored_on_one_path(
    paper: Scenario, planned: planner.PlanResult, tmp_path: Path
) -> None:
    waypoints = planned.waypoints_enu_m
    smooth = smooth_path(waypoints, paper)
    checks = check_path(waypoints, paper) + check_smoothed(smooth, paper)
    # What `uavplan validate` scores against: plan.json's path, read back.
    document = plan_file.PlanDocument.of(planned, smooth, checks)
    scored = plan_file.read_plan_json(plan_file.write_plan_json(document, tmp_path)).path
    assert scored is not None
    assert_same_path(paper, waypoints, scored, tmp_path)
    # Without a plan.json it smooths the planned waypoints the same way.
    np.testing.assert_array_equal(reference_path(paper, waypoints), smooth.points_enu_m)


def test_hand_made_zigzag_is_checked_flown_and_scored_on_one_path(
    paper: Scenario, tmp_path: Path
) -> None:
    waypoints = paper_zigzag_m(paper)
    assert_same_path(paper, waypoints, reference_path(paper, waypoints), tmp_path)


def test_guidance_follows_the_raised_profile_the_check_passed() -> None:
    # Level, then legs climbing at 99.9 % of the 10 deg limit around a 30 deg corner: the
    # arc alone would climb too steeply, so smoothing starts the climb earlier.
    scenario = make_scenario()
    grade = 0.999 * math.tan(math.radians(10))
    p1 = [1000.0, 0.0, 500 + 1000 * grade]
    p2 = [p1[0] + 1000 * math.cos(math.pi / 6), 500.0, p1[2] + 1000 * grade]
    points = np.array([[-3000.0, 0.0, 500.0], [0.0, 0.0, 500.0], p1, p2])
    checked = smooth_path(points, scenario)
    assert checked.altitude_profile == "raised"
    assert check_smoothed(checked, scenario).passed
    route = Route(points_m=points, seqs=((), (1,), (2,), (3,)), speeds_m_s=(30.0,) * 4)
    guided = guidance_path(route, scenario)
    np.testing.assert_array_equal(guided.reference_m, checked.points_enu_m)
    s = checked.distance_m
    demanded = np.array([guided.altitude_at(float(x))[0] for x in s])
    np.testing.assert_allclose(demanded, checked.points_enu_m[:, 2], rtol=0, atol=1e-9)
    # Between samples the demand is their chord, and its slope within the climb limit.
    mid = 0.5 * (s[:-1] + s[1:])
    between = np.array([guided.altitude_at(float(x)) for x in mid])
    np.testing.assert_allclose(
        between[:, 0], np.interp(mid, s, checked.points_enu_m[:, 2]), rtol=0, atol=1e-9
    )
    assert between[:, 1].max() <= math.tan(math.radians(10)) * (1 + 1e-6)

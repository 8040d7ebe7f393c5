"""The take-off as part of the planned path: the runway heading (given, or chosen clear of
the threats and the terrain), the climb from home on the ground and the transit to the
first waypoint, checked like the rest and stored in plan.json for the flight."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mission_planner.cli import main
from mission_planner.errors import MissionFileError, ScenarioError
from mission_planner.geometry import point_segment_distance
from mission_planner.mission.plan_file import PlanDocument, read_plan_json, write_plan_json
from mission_planner.path.stage import check, ending, smooth, takeoff
from mission_planner.path.takeoff import (
    CLIMB_CLEARANCE_FRACTION,
    COURSE_ERROR_DEG,
    check_climb_out,
    held_course_error_deg,
    plan_climb_out,
)
from mission_planner.planning.planner import plan
from mission_planner.world.scenario import Scenario, ThreatSpec
from mission_planner.world.scenario_file import load_scenario, parse_scenario
from mission_planner.world.terrain import Terrain

from helpers import MISSIONS

# A hand-made path over the paper battlefield: start 1000 m over home, goal north-east.
WAYPOINTS_M = np.array(
    [
        [0.0, 0.0, 1500.0],
        [1000.0, 1500.0, 1400.0],
        [2000.0, 3000.0, 1450.0],
        [3000.0, 4000.0, 1500.0],
        [3250.0, 5000.0, 1500.0],
    ]
)


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(MISSIONS / "paper.yaml")


def _takeoff(scenario: Scenario, **fields: Any) -> Scenario:
    data = scenario.model_dump(mode="json")
    data["mission"] = {"takeoff": fields}
    return parse_scenario(data, source="t.yaml")


def _threat_failures(report: Any) -> set[int]:
    return {e.threat for e in report.failures if e.quantity == "takeoff_threat_clearance"}


def _clearance(points: np.ndarray, scenario: Scenario, k: int) -> float:
    t = scenario.threats[k]
    centre = np.array(t.center) * scenario.scale
    d, _ = point_segment_distance(centre, points[:-1, :2], points[1:, :2])
    return float(np.min(d)) - t.radius * scenario.scale


def test_the_reference_climbs_from_home_on_the_heading_then_turns_to_the_first_waypoint(
    paper: Scenario,
) -> None:
    runway = _takeoff(paper, heading_deg=245.0, climb_deg=5.0)
    co = plan_climb_out(runway, WAYPOINTS_M)
    assert co is not None and not co.chosen and co.heading_deg == 245.0
    home_z = paper.frame.home.altitude_m
    np.testing.assert_allclose(co.points_m[0], [0.0, 0.0, home_z])
    np.testing.assert_allclose(co.points_m[-1], WAYPOINTS_M[0])
    # 1002.5 m at 5 degrees: 11.46 km along 245 degrees (west-south-west)
    length = 1002.5 / math.tan(math.radians(5.0))
    assert co.takeoff_length_m == pytest.approx(length)
    a = math.radians(245.0)
    np.testing.assert_allclose(
        co.takeoff_end_m, [length * math.sin(a), length * math.cos(a), home_z + 1002.5]
    )
    climb = co.points_m[: co.climb_samples]
    np.testing.assert_allclose(
        climb[:, 2] - home_z, np.hypot(climb[:, 0], climb[:, 1]) * math.tan(math.radians(5.0))
    )
    step = np.hypot(*np.diff(co.points_m[:, :2], axis=0).T)
    assert step.max() <= 10.0 + 1e-9
    # Back to a waypoint straight behind: a half turn at R_min (pi R) and the way back.
    r = paper.vehicle.turn_radius_min_m
    assert co.transit_length_m == pytest.approx(math.pi * r + math.hypot(length, 2 * r), rel=0.01)


def test_a_chosen_heading_avoids_a_threat_across_the_straight_climb_out(paper: Scenario) -> None:
    open_field = _takeoff(paper).model_copy(update={"threats": ()})
    first = plan_climb_out(open_field, WAYPOINTS_M)
    assert first is not None and first.chosen and check_climb_out(first, open_field).passed
    # A threat 4 km out on that heading, 600 m in radius, across the climb.
    a = math.radians(first.heading_deg)
    blocker = ThreatSpec(center=(80 * math.sin(a), 80 * math.cos(a)), radius=12, level=5)
    blocked = open_field.model_copy(update={"threats": (blocker,)})
    assert not check_climb_out(first, blocked).passed  # the old heading now fails
    co = plan_climb_out(blocked, WAYPOINTS_M)
    assert co is not None and co.chosen and co.heading_deg != first.heading_deg
    assert "clears every threat" in co.note
    report = check_climb_out(co, blocked)
    assert report.passed, report.table()
    assert _clearance(co.points_m, blocked, 0) >= paper.vehicle.threat_margin_m


def test_a_runway_whose_climb_out_crosses_a_threat_fails_naming_it(paper: Scenario) -> None:
    # 33 degrees is the bearing of the goal: the climb runs through threat 0 (and more).
    runway = _takeoff(paper, heading_deg=33.0)
    co = plan_climb_out(runway, WAYPOINTS_M)
    assert co is not None and not co.chosen
    report = check_climb_out(co, runway)
    assert not report.passed
    crossed = {k for k in range(len(paper.threats)) if _clearance(co.points_m, paper, k) < 100}
    assert 0 in crossed and _threat_failures(report) >= crossed
    assert all(e.kind == "takeoff" for e in report.entries)
    # ... and so the whole plan is not flyable.
    assert not check(WAYPOINTS_M, runway).passed


def test_a_climb_out_into_rising_terrain_fails(paper: Scenario) -> None:
    # East-north-east of home the ground rises 31 m in the first 200 m; at 4 degrees the
    # aircraft is 14 m up there.
    runway = _takeoff(paper, heading_deg=60.0).model_copy(update={"threats": ()})
    co = plan_climb_out(runway, WAYPOINTS_M)
    assert co is not None
    report = check_climb_out(co, runway)
    (failed,) = report.failures
    assert failed.quantity == "takeoff_climb_clearance" and failed.value < -10
    terrain = Terrain.of(runway)
    climb = co.points_m[: co.climb_samples]
    height = climb[:, 2] - runway.frame.home.altitude_m
    need = np.minimum(runway.vehicle.min_agl_m, CLIMB_CLEARANCE_FRACTION * height)
    margin = climb[:, 2] - terrain(climb[:, 0], climb[:, 1]) - need
    # the reference's worst, or worse on a climb held COURSE_ERROR_DEG off the runway
    assert float(margin.min()) - 1.0 <= failed.value <= float(margin.min())
    # A steep assumed climb (25 degrees) clears that ground.
    steep = _takeoff(paper, heading_deg=60.0, climb_deg=25.0).model_copy(update={"threats": ()})
    assert check_climb_out(plan_climb_out(steep, WAYPOINTS_M), steep).passed
    # With no runway given, the planner takes a heading that clears it.
    chosen = plan_climb_out(runway.model_copy(update={"mission": paper.mission}), WAYPOINTS_M)
    assert chosen is not None and check_climb_out(chosen, runway).passed


def test_an_earlier_turn_after_a_faster_climb_is_checked(paper: Scenario) -> None:
    """The real aircraft climbs faster than the assumed gradient and turns back sooner:
    a threat beside the climb, clear of the reference path, is still in that turn's way."""
    a = math.radians(245.0)
    along, side = np.array([math.sin(a), math.cos(a)]), np.array([-math.cos(a), math.sin(a)])
    centre = 2000.0 * along + 850.0 * side  # 850 m left of the climb, 2 km out
    threat = ThreatSpec(center=tuple(centre / paper.scale), radius=4, level=5)
    runway = _takeoff(paper, heading_deg=245.0).model_copy(update={"threats": (threat,)})
    co = plan_climb_out(runway, WAYPOINTS_M)
    assert co is not None
    assert _clearance(co.points_m, runway, 0) >= 300  # the reference passes far from it
    report = check_climb_out(co, runway)
    assert _threat_failures(report) == {0}


def test_the_climb_is_checked_held_off_the_runway_by_the_firmwares_course_error(
    paper: Scenario,
) -> None:
    """ArduPlane holds the course it locked during the roll, which its SITL held 0.55 deg
    off the runway: a threat that the runway-heading climb clears by the margin plus 40 m at
    its far end, but that a climb 0.55 deg off (about 110 m there) comes within the margin
    of, fails the check."""
    a = math.radians(245.0)
    along, side = np.array([math.sin(a), math.cos(a)]), np.array([-math.cos(a), math.sin(a)])
    runway = _takeoff(paper, heading_deg=245.0).model_copy(update={"threats": ()})
    co = plan_climb_out(runway, WAYPOINTS_M)
    assert co is not None and check_climb_out(co, runway).passed
    length = co.takeoff_length_m
    radius_m = 200.0
    # Beside the end of the climb, on the side the turn back does not sweep.
    gap = runway.vehicle.threat_margin_m + 40.0
    away = -1.0 if co.turn_left else 1.0  # `side` is to the left of the climb
    centre = length * along + away * (radius_m + gap) * side
    threat = ThreatSpec(center=tuple(centre / paper.scale), radius=radius_m / paper.scale, level=5)
    beside = runway.model_copy(update={"threats": (threat,)})
    assert _clearance(co.points_m, beside, 0) >= gap - 1.0  # the reference clears it
    assert length * math.tan(math.radians(COURSE_ERROR_DEG)) > 40.0
    report = check_climb_out(co, beside)
    assert _threat_failures(report) == {0}
    (failed,) = [e for e in report.failures if e.quantity == "takeoff_threat_clearance"]
    assert failed.value < runway.vehicle.threat_margin_m


def test_the_prediction_holds_the_climb_off_the_runway_towards_the_nearer_threat(
    paper: Scenario,
) -> None:
    """The flight flies the climb COURSE_ERROR_DEG off the runway on the side the check
    finds tighter: towards a threat beside the climb's end, on either side; clockwise
    when nothing is nearer on one side; none without a take-off."""
    a = math.radians(245.0)
    along, left = np.array([math.sin(a), math.cos(a)]), np.array([-math.cos(a), math.sin(a)])
    runway = _takeoff(paper, heading_deg=245.0).model_copy(update={"threats": ()})
    co = plan_climb_out(runway, WAYPOINTS_M)
    assert co is not None
    assert held_course_error_deg(runway, WAYPOINTS_M, 245.0) == COURSE_ERROR_DEG
    radius_m = 200.0
    gap = runway.vehicle.threat_margin_m + 300.0
    for side, expected in ((1.0, -COURSE_ERROR_DEG), (-1.0, COURSE_ERROR_DEG)):
        centre = 0.8 * co.takeoff_length_m * along + side * (radius_m + gap) * left
        threat = ThreatSpec(
            center=tuple(centre / paper.scale), radius=radius_m / paper.scale, level=5
        )
        beside = runway.model_copy(update={"threats": (threat,)})
        assert held_course_error_deg(beside, WAYPOINTS_M, 245.0) == expected, side
    assert held_course_error_deg(_takeoff(paper, enabled=False), WAYPOINTS_M, 245.0) == 0.0


def test_no_takeoff_no_climb_out_and_a_start_below_home_is_refused(paper: Scenario) -> None:
    off = _takeoff(paper, enabled=False)
    assert plan_climb_out(off, WAYPOINTS_M) is None
    assert check_climb_out(None, off).entries == ()
    low = WAYPOINTS_M.copy()
    low[0, 2] = paper.frame.home.altitude_m - 1
    with pytest.raises(ScenarioError, match=r"mission\.takeoff\.altitude_m"):
        plan_climb_out(_takeoff(paper), low)
    with pytest.raises(ScenarioError, match=r"mission\.takeoff\.heading_deg: .*less than 360"):
        _takeoff(paper, heading_deg=360)


@pytest.mark.slow
def test_plan_json_round_trips_the_takeoff_record(tmp_path: Path, paper: Scenario) -> None:
    result = plan(paper, population=12, generations=3, seed=4)
    co = takeoff(result)
    assert co is not None
    document = PlanDocument.of(
        result, smooth(result), check(result), climb_out=co, ending=ending(result)
    )
    back = read_plan_json(write_plan_json(document, tmp_path))
    assert back.to_json() == document.to_json() and back.takeoff == document.takeoff
    record = json.loads((tmp_path / "plan.json").read_text())["takeoff"]
    assert record["heading_deg"] == co.heading_deg and record["chosen"] is True
    assert record["takeoff_altitude_m"] == co.takeoff_altitude_m
    assert record["climb_deg"] == paper.vehicle.max_climb_deg
    np.testing.assert_array_equal(np.array(record["climb_out_enu_m"]), co.points_m)
    assert tuple(record["takeoff_end_m"]) == co.takeoff_end_m
    # A plan.json written before take-offs were planned still reads.
    old = json.loads((tmp_path / "plan.json").read_text())
    del old["takeoff"], old["ending"]
    (tmp_path / "plan.json").write_text(json.dumps(old))
    assert read_plan_json(tmp_path / "plan.json").takeoff is None
    old["takeoff"] = {**record, "heading_deg": 400}
    (tmp_path / "plan.json").write_text(json.dumps(old))
    with pytest.raises(MissionFileError, match=r"plan.json: takeoff.heading_deg: "):
        read_plan_json(tmp_path / "plan.json")


@pytest.mark.slow
def test_the_paper_plan_takes_off_in_a_spiral_near_home(
    tmp_path: Path, paper: Scenario, capsys: pytest.CaptureFixture[str]
) -> None:
    # The straight climb to the start would run 14.3 km at 4 degrees: longer than the
    # 2 km allowed by default, so the take-off spirals up near home.
    out = tmp_path / "out"
    assert main(["plan", str(MISSIONS / "paper.yaml"), "--seed", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    document = read_plan_json(out / "plan.json")
    record = document.takeoff
    assert record is not None and record.chosen and record.spiral is not None
    assert f"take off on heading {record.heading_deg:03.0f}° (chosen: the spiral climb" in printed
    limit = paper.mission.takeoff.straight_climb_limit_m
    assert record.takeoff_length_m is not None and record.takeoff_length_m <= limit
    spiral = record.spiral
    reach = math.hypot(*spiral.center_enu_m) + spiral.flown_radius_m
    assert reach <= 3000.0
    assert spiral.altitude_m == pytest.approx(document.waypoints[0][2])
    print(
        f"paper: heading {record.heading_deg:g} deg, climb {record.takeoff_length_m:.0f} m, "
        f"spiral {spiral.turns:.1f} turns reaching {reach:.0f} m from home, "
        f"transit {record.transit_length_m:.0f} m"
    )
    takeoff_entries = [c for c in document.checks or () if c.kind == "takeoff"]
    assert takeoff_entries and all(c.passed for c in takeoff_entries)
    assert main(["check", str(out / "plan.json")]) == 0
    checked = capsys.readouterr().out
    assert f"take off on heading {record.heading_deg:03.0f}°" in checked
    assert "takeoff_threat_clearance T1" in checked and "fence failsafe" in checked

"""The mission's ending, checked and exported as the vehicle flies it: the final loiter
circle placed clear of the threats, an RTL flown only where its line home is clear (else
the loiter, saying why), the land sequence, and the fence failsafe's line home (a note)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from flightsim.route import route_from_mission
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import read_mission
from mission_planner.mission.model import MavCmd
from mission_planner.mission.plan_file import read_plan_json
from mission_planner.path.ending import (
    check_ending,
    check_fence_failsafe,
    choose_ending,
    circle_at,
    failsafe_summary,
    line_home,
    place_loiter,
)
from mission_planner.planning.planner import plan
from mission_planner.world.scenario import PeakSpec, threat_name
from mission_planner.world.scenario_file import load_scenario, parse_scenario

from helpers import MISSIONS, paper_data


@pytest.fixture(scope="module")
def paper():
    return load_scenario(MISSIONS / "paper.yaml")


@pytest.fixture(scope="module")
def planned(paper):
    return plan(paper, seed=1).waypoints_enu_m


def test_a_loiter_crossing_a_threat_is_moved_off_the_goal_and_exported_there(
    paper, planned
) -> None:
    """The paper goal is 371 m from threat 4's edge: its 429 m circle would cross the
    threat by 58 m (ArduPlane, scaling it by (TAS/EAS)^2, flew 499 m and crossed by 128 m)."""
    goal = planned[-1]
    margin = paper.vehicle.threat_margin_m
    circle = place_loiter(planned, paper)
    assert circle.moved
    assert math.dist(circle.center_m, goal[:2]) == pytest.approx(circle.radius_m)
    assert min(circle.threat_clearance_m) >= margin
    mission = build_mission_from(paper, planned)
    loiter = mission.items[-1]
    assert loiter.command == MavCmd.NAV_LOITER_UNLIM and loiter.param3 == circle.radius_m
    geo = paper.frame.geo.to_geodetic([*circle.center_m, 0.0])
    assert (loiter.latitude_deg, loiter.longitude_deg) == pytest.approx(geo[:2], abs=1e-9)
    assert check_ending(planned, paper).passed
    # The flight enters the circle at the goal: the route still ends there.
    route = route_from_mission(mission, paper)
    np.testing.assert_allclose(route.points_m[-1][:2], goal[:2], atol=1.0)
    assert loiter.seq in route.seqs[-1]


def test_a_clear_field_gets_the_circle_tangent_to_the_final_leg(paper, planned) -> None:
    # Without threat 4 the tangent circle is clear: the final leg runs straight onto it at
    # the goal, turning the way the loiter turns (clockwise: the centre to the right).
    wide = paper.model_copy(
        update={"threats": tuple(t for k, t in enumerate(paper.threats) if k != 4)}
    )
    circle = place_loiter(planned, wide)
    goal, before = np.asarray(planned[-1][:2]), np.asarray(planned[-2][:2])
    heading = (goal - before) / np.linalg.norm(goal - before)
    offset = np.asarray(circle.center_m) - goal
    assert np.linalg.norm(offset) == pytest.approx(circle.radius_m)
    assert float(offset @ heading) == pytest.approx(0.0, abs=1e-6 * circle.radius_m)
    right = np.array([heading[1], -heading[0]])
    assert float(offset @ right) == pytest.approx(circle.radius_m)
    assert circle.moved  # off the goal, which lies on the circle


def test_the_paper_goal_gets_the_clear_circle_nearest_to_tangent(paper, planned) -> None:
    circle = place_loiter(planned, paper)
    assert check_ending(planned, paper).passed
    goal, before = np.asarray(planned[-1][:2]), np.asarray(planned[-2][:2])
    heading = (goal - before) / np.linalg.norm(goal - before)
    right = np.array([heading[1], -heading[0]])
    offset = (np.asarray(circle.center_m) - goal) / circle.radius_m
    chosen = math.acos(max(-1.0, min(1.0, float(offset @ right))))
    # Every centre on the circle round the goal that is nearer to tangent is not clear.
    for k in range(-35, 36):
        angle = math.atan2(right[1], right[0]) + math.radians(10 * k)
        if math.radians(abs(10 * k)) >= chosen - 1e-9:
            continue
        centre = goal + circle.radius_m * np.array([math.cos(angle), math.sin(angle)])
        nearer = circle_at(tuple(centre), circle.radius_m, circle.altitude_m, paper)
        assert min(nearer.threat_clearance_m) < paper.vehicle.threat_margin_m or (
            nearer.agl_min_m < paper.vehicle.min_agl_m
        )


def _with_mission(scenario, mission):
    return parse_scenario({**scenario.model_dump(mode="json"), "mission": mission})


def test_an_rtl_through_threats_falls_back_to_the_loiter_naming_them(paper, planned) -> None:
    rtl = _with_mission(paper, {"end": {"behaviour": "rtl"}})
    home = line_home(planned, rtl)
    crossed = [k for k, c in enumerate(home.threat_clearance_m) if c < 0]
    assert crossed  # the paper's straight line home crosses its threats
    ending = choose_ending(planned, rtl)
    assert (ending.requested, ending.chosen) == ("rtl", "loiter")
    names = [threat_name(k) for k in crossed]
    assert f"crosses threats {', '.join(names[:-1])} and {names[-1]}" in ending.reason
    # The loiter flown instead is the one a loiter ending would get, and it is clear.
    assert ending.circle == place_loiter(planned, paper)
    report = check_ending(planned, rtl)
    assert report.passed
    notes = {e.threat for e in report.notes if e.quantity == "rtl_threat_clearance"}
    assert {e.threat for e in report.notes if not e.passed} >= set(crossed)
    assert notes == set(range(len(paper.threats)))
    assert {e.quantity for e in report.entries if e.blocking} >= {"loiter_agl_min"}
    mission = build_mission_from(rtl, planned)
    commands = [item.command for item in mission.items]
    assert MavCmd.NAV_RETURN_TO_LAUNCH not in commands
    assert commands[-1] == MavCmd.NAV_LOITER_UNLIM
    assert mission.items[-1].param3 == ending.circle.radius_m
    assert home.altitude_m == paper.frame.home.altitude_m + math.ceil(
        float(planned[:, 2].max()) - paper.frame.home.altitude_m
    )


def test_an_rtl_whose_line_home_is_clear_stays_an_rtl(paper, planned) -> None:
    open_field = _with_mission(paper, {"end": {"behaviour": "rtl"}}).model_copy(
        update={"threats": ()}
    )
    ending = choose_ending(planned, open_field)
    assert (ending.chosen, ending.circle) == ("rtl", None)
    report = check_ending(planned, open_field)
    assert report.passed and {e.quantity for e in report.entries} == {"rtl_agl_min"}
    items = build_mission_from(open_field, planned).items
    assert items[-1].command == MavCmd.NAV_RETURN_TO_LAUNCH


@pytest.mark.slow
def test_uavplan_plan_with_an_rtl_home_through_threats_loiters_and_says_so(
    tmp_path: Path,
) -> None:
    data = paper_data()
    data["mission"] = {"end": {"behaviour": "rtl"}}
    scenario = tmp_path / "rtl.yaml"
    scenario.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "plan", str(scenario), "--seed", "1",
         "--out", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "end: loiter instead of the rtl asked for: the straight line home" in proc.stdout
    document = read_plan_json(out / "plan.json")
    assert document.ending is not None
    assert (document.ending.requested, document.ending.chosen) == ("rtl", "loiter")
    assert "crosses threats" in document.ending.reason
    assert document.ending.loiter_radius_m == round(
        1.2 * load_scenario(scenario).vehicle.turn_radius_min_m
    )
    commands = [item.command for item in read_mission(out / "mission.plan").items]
    assert MavCmd.NAV_RETURN_TO_LAUNCH not in commands and commands[-1] == MavCmd.NAV_LOITER_UNLIM
    checked = subprocess.run(
        [sys.executable, "-m", "mission_planner", "check", str(out / "plan.json")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "end: loiter instead of the rtl asked for" in checked.stdout
    assert "note: breaks it" in checked.stdout  # the refused line home, shown as notes


def test_a_land_sequence_through_threats_fails_naming_them(paper, planned) -> None:
    land = _with_mission(paper, {"end": {"behaviour": "land"}})
    report = check_ending(planned, land)
    failing = {e.threat for e in report.failures if e.quantity == "land_threat_clearance"}
    # goal -> approach point -> home runs along the paper's line home, through its threats
    assert failing >= set(
        k for k, c in enumerate(line_home(planned, land).threat_clearance_m) if c < 0
    )
    # 922 m down to the approach point over 4.5 km: 11.7 deg, steeper than the 6 deg limit
    dive = next(e for e in report.entries if e.quantity == "land_dive_angle")
    assert not dive.passed and dive.value == pytest.approx(11.68, abs=0.05)
    # A goal far enough out to come down at 5.1 deg, over the ground falling south-west
    # of home, in an open field: it all passes.
    far_goal = np.array([[0.0, 0.0, 1500.0], [-6000.0, -9000.0, 1500.0]])
    gentle = _with_mission(
        paper,
        {"end": {"behaviour": "land", "approach_distance_m": 3000, "approach_altitude_m": 300}},
    ).model_copy(update={"threats": ()})
    report = check_ending(far_goal, gentle)
    assert report.passed, report.table()
    assert {e.quantity for e in report.entries} == {
        "land_agl_min", "land_final_clearance", "land_dive_angle"
    }  # fmt: skip
    # The same final over a ridge just short of home fails the final's clearance.
    ridge = gentle.model_copy(
        update={"terrain": gentle.terrain.model_copy(update={"peaks": (
            PeakSpec(center=(-12.0, -18.0), height=11.5, spread=(3.0, 3.0)),
        )})}
    )  # fmt: skip
    final = next(
        e for e in check_ending(far_goal, ridge).entries if e.quantity == "land_final_clearance"
    )
    assert not final.passed


def test_the_fence_failsafe_is_a_note_naming_what_the_line_home_crosses(paper) -> None:
    # A path skirting threat 5 on its far side: the line home from there crosses it.
    centre = np.array(paper.threats[5].center) * paper.scale
    radius = paper.threats[5].radius * paper.scale
    out = centre / np.hypot(*centre)
    far = centre + (radius + 150.0) * out
    along = np.array([-out[1], out[0]])  # tangent to the threat: `far` is the nearest point
    path = np.array([[*(far - 100 * along), 1500.0], [*far, 1500.0],
                     [*(far + 100 * along), 1500.0]])  # fmt: skip
    report = check_fence_failsafe(path, paper)
    assert report.passed  # notes never fail a plan
    assert all(e.severity == "note" and e.kind == "failsafe" for e in report.entries)
    crossing = next(e for e in report.entries if e.threat == 5)
    assert crossing.value < 0 and not crossing.passed
    assert report.entries[0].index == 1  # from `far`
    assert "crosses threat(s) T6" in failsafe_summary(report)
    unfenced = _with_mission(paper, {"fence": False})
    assert check_fence_failsafe(path, unfenced).entries == ()


def test_a_circle_nothing_can_clear_fails_the_check(paper, planned) -> None:
    strict = paper.model_copy(
        update={"vehicle": paper.vehicle.model_copy(update={"threat_margin_m": 5000.0})}
    )
    report = check_ending(planned, strict)
    assert not report.passed
    assert all(e.kind == "ending" for e in report.entries)

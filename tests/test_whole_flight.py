"""The whole flight as ArduPlane flies it, in real JSBSim: from the runway through the
take-off, the transit, the legs and the ending, each phase scored on its own."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from flightsim.auto import AutoFlight, fly_auto
from flightsim.autopilot import PHASES
from flightsim.settings import SimulationSpec
from flightsim.validate import validate
from mission_planner.atmosphere import tas_from_eas
from mission_planner.cli import main
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.model import MavCmd
from mission_planner.path.takeoff import COURSE_ERROR_DEG, held_course_error_deg
from mission_planner.world.scenario import threat_name
from mission_planner.world.scenario_file import load_scenario, parse_scenario
from mission_planner.world.terrain import Terrain

from handmade import paper_zigzag_m
from helpers import paper_data

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def paper():
    return load_scenario("missions/paper.yaml")


@pytest.fixture(scope="module")
def zigzag_mission(paper):
    return build_mission_from(paper, paper_zigzag_m(paper))


@pytest.fixture(scope="module")
def straight_paper():
    """The paper scenario with its 14.3 km straight climb-out allowed: the take-off
    course is measured over a long climb (the spiral's 0.6 km is still settling)."""
    data = paper_data()
    data["mission"] = {"takeoff": {"max_straight_climb_m": 20000.0}}
    return parse_scenario(data, source="straight.yaml")


def test_the_paper_mission_flies_every_phase_clear_of_threats_and_terrain(paper, paper_run):
    out, stdout = paper_run
    report = json.loads((out / "validation.json").read_text())
    assert report["passed"] and report["guidance"] == "arduplane"
    phases = {p["name"]: p for p in report["phases"]}
    assert list(phases) == list(PHASES)
    for name, phase in phases.items():
        assert phase["seconds_inside_threats"] == 0.0, name
        assert phase["fence_breaches"] == 0, name
        assert phase["start_s"] <= phase["end_s"]
        if name != "takeoff":
            assert phase["min_agl_m"] >= paper.vehicle.min_agl_m, name
    # The take-off starts on the ground, on the heading the plan chose.
    plan = json.loads((out / "plan.json").read_text())
    assert phases["takeoff"]["min_agl_m"] < 5.0
    assert report["takeoff_heading_deg"] == pytest.approx(plan["takeoff"]["heading_deg"])
    assert f"took off on heading {plan['takeoff']['heading_deg']:.0f}" in stdout
    # The legs are measured against the planned path, the ending against its circle.
    assert phases["legs"]["reference"] == "planned path"
    assert phases["legs"]["cross_track_error_m"]["p95"] < 30.0
    ending = report["ending"]
    assert ending["kind"] == "loiter" and ending["circle_completed"]
    # Commanded as exported (mission.param's NAVL1_LIM_BANK); flown a little wider, as the
    # firmware flies it (the airframe's turn efficiency leaves the circle law some metres
    # of radial error), and checked at that wider radius (path.ending.loiter_radii).
    exported = plan["ending"]["loiter_radius_m"]
    assert ending["radius_commanded_m"] == pytest.approx(exported)
    assert exported < ending["radius_checked_m"] <= 1.05 * exported
    assert f"flown and checked at {ending['radius_checked_m']:.0f} m" in plan["ending"]["reason"]


def test_the_paper_loiter_is_flown_at_the_radius_the_checks_used(paper_run):
    """#12's must-show: the loiter radius flown equals the one the ending checks used."""
    out, stdout = paper_run
    ending = json.loads((out / "validation.json").read_text())["ending"]
    flown, checked = ending["radius_flown_m"], ending["radius_checked_m"]
    assert abs(flown - checked) / checked <= 0.02, (flown, checked)
    assert f"radius flown {flown:.0f} m (checked {checked:.0f} m)" in stdout
    # flight.csv says which phase each sample is in, in flight order.
    lines = (out / "flight.csv").read_text().splitlines()
    assert lines[0].split(",")[-1] == "phase"
    seen = [line.rsplit(",", 1)[1] for line in lines[1:]]
    order = [name for k, name in enumerate(seen) if k == 0 or seen[k - 1] != name]
    assert order == list(PHASES)


def test_the_take_off_rolls_on_the_runway_heading_and_climbs_to_the_takeoff_altitude(
    paper, zigzag_mission
):
    flight = AutoFlight(
        zigzag_mission, paper, SimulationSpec(aircraft="c172p"), runway_heading_deg=200.0
    )
    # Until NAV_TAKEOFF completes (a spiral climb, when the mission has one, follows it
    # in the take-off phase).
    while (
        not flight.done
        and flight.auto.current is not None
        and (flight.auto.current.kind == "takeoff")
    ):
        flight.step()
    log = flight.log()
    terrain = Terrain.of(paper)
    agl = log.position_m[:, 2] - terrain(log.position_m[:, 0], log.position_m[:, 1])
    assert agl[0] < 3.0  # on its wheels at home
    takeoff = next(c for c in flight.plan.commands if c.kind == "takeoff")
    assert log.position_m[-1, 2] >= takeoff.z_m - 1.0  # the take-off altitude reached
    # The ground track along the runway heading: east over north gives 200 deg.
    moved = log.position_m[-1, :2] - log.position_m[0, :2]
    track = math.degrees(math.atan2(moved[0], moved[1])) % 360.0
    assert track == pytest.approx(200.0, abs=3.0)
    roll = agl < 2.0
    assert roll.sum() > 50  # a ground roll of some seconds before lift-off
    assert np.all(np.abs(np.diff(log.yaw_deg[roll])) < 2.0)


def _climb_track_deg(flight: AutoFlight) -> float:
    while (
        not flight.done
        and flight.auto.current is not None
        and (
            flight.auto.current.kind == "takeoff"  # until NAV_TAKEOFF completes
        )
    ):
        flight.step()
    xy = flight.log().position_m[:, :2]
    moved = xy[-1] - xy[len(xy) // 4]  # once locked and airborne
    return math.degrees(math.atan2(moved[0], moved[1])) % 360.0


def test_the_climb_is_flown_off_the_runway_by_the_course_error_it_is_given(straight_paper):
    """The course ArduPlane locks during the roll is off the runway by up to
    takeoff.COURSE_ERROR_DEG (0.55 deg on its SITL): the flight holds the runway heading
    plus the error it is given from the lock on, and over the ground where the airframe's
    own drift would take it back: the climb's track is off by at least the error, on its
    side, either way."""
    tracks = {
        error: _climb_track_deg(
            AutoFlight(
                build_mission_from(straight_paper, paper_zigzag_m(straight_paper)),
                straight_paper,
                SimulationSpec(aircraft="c172p"),
                runway_heading_deg=200.0,
                course_error_deg=error,
            )
        )
        - 200.0
        for error in (-0.55, 0.0, 0.55)
    }
    drift = tracks[0.0]  # the c172p's own, clockwise in this climb
    assert drift > 0.1
    assert tracks[0.55] == pytest.approx(drift + 0.55, abs=0.1)  # the drift adds
    assert tracks[-0.55] <= -0.55 + 0.05  # the drift does not take it back


def test_validate_flies_the_climb_off_the_runway_on_the_tighter_side(paper, paper_run):
    out, _ = paper_run
    plan = json.loads((out / "plan.json").read_text())
    flight = np.genfromtxt(
        out / "flight.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    climb = flight[flight["phase"] == "takeoff"]
    moved = np.array([climb["x_m"][-1] - climb["x_m"][0], climb["y_m"][-1] - climb["y_m"][0]])
    track = math.degrees(math.atan2(moved[0], moved[1])) % 360.0
    heading = plan["takeoff"]["heading_deg"]
    error = held_course_error_deg(paper, np.asarray(plan["waypoints_enu_m"]), heading)
    assert abs(error) == COURSE_ERROR_DEG
    # Off by at least the error, on its side (the airframe's own drift may add to it).
    assert (track - heading) * math.copysign(1.0, error) >= COURSE_ERROR_DEG - 0.05


def test_a_mission_ending_at_its_last_waypoint_is_flown_home_and_fails_on_the_threats(
    paper, zigzag_mission
):
    # No final loiter: at the end of its mission ArduPlane switches to RTL and flies the
    # straight line home at RTL_ALTITUDE, which crosses the paper threats.
    items = tuple(i for i in zigzag_mission.items if i.command != MavCmd.NAV_LOITER_UNLIM)
    mission = replace(zigzag_mission, items=items)
    result = validate(mission, paper, SimulationSpec(aircraft="c172p"))
    report = result.report
    assert report.ending is not None and report.ending.kind == "rtl"
    ending = next(p for p in report.phases if p.name == "ending")
    assert ending.seconds_inside_threats > 0 and ending.threats_entered
    assert not report.passed
    failure = next(f for f in report.failures if f.startswith("entered threat"))
    assert "ending" in failure and threat_name(ending.threats_entered[0]) in failure


def test_the_legs_switch_at_each_waypoints_acceptance_radius(paper, zigzag_mission):
    log = fly_auto(
        zigzag_mission, paper, SimulationSpec(aircraft="c172p"), runway_heading_deg=200.0
    )
    assert log.completed
    points = log.route.points_m
    accept = {
        item.seq: item.param2
        for item in zigzag_mission.items
        if item.command == MavCmd.NAV_WAYPOINT
    }
    for event in log.events[1:-1]:  # the interior waypoints
        here = np.asarray(event.position_m)
        distance = float(np.hypot(*(here[:2] - points[event.index, :2])))
        radius = accept[event.seqs[0]]
        # Switched on entering the radius (within one control period of flight).
        assert radius - 10.0 <= distance <= radius + 1.0, (event.index, distance, radius)


def test_the_cruise_speed_is_held_as_the_equivalent_airspeed_it_was_sent_as(paper, zigzag_mission):
    log = fly_auto(
        zigzag_mission, paper, SimulationSpec(aircraft="c172p"), runway_heading_deg=200.0
    )
    legs = log.phase_index == PHASES.index("legs")
    sent = next(i.param2 for i in zigzag_mission.items if i.command == MavCmd.DO_CHANGE_SPEED)
    expected = np.array([tas_from_eas(sent, z) for z in log.position_m[legs, 2]])
    assert np.median(np.abs(log.airspeed_m_s[legs] - expected)) < 1.0


def test_the_fillet_follower_is_still_there_for_the_legs_alone(paper, zigzag_mission):
    result = validate(zigzag_mission, paper, SimulationSpec(aircraft="c172p", guidance="fillet"))
    assert result.report.guidance == "fillet" and result.report.phases == ()
    assert result.report.passed


def test_a_landing_is_flown_down_the_approach_to_the_land_point():
    data = paper_data()
    data["threats"] = []
    data["mission"] = {"end": {"behaviour": "land"}}
    scenario = parse_scenario(data, source="land.yaml")
    points = np.array([[0, 0, 900.0], [600, 2400, 900.0], [1800, 3000, 850.0]])
    mission = build_mission_from(scenario, points)
    # 272 m down over the 2.0 km to the approach is 7.7 deg, steeper than the 6 deg allowed:
    # the descent is in a loiter near the approach (mission_planner.path.descent).
    assert [int(i.command) for i in mission.items][-4:] == [
        MavCmd.DO_LAND_START,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LAND,
    ]
    log = fly_auto(mission, scenario, SimulationSpec(aircraft="c172p"))
    assert log.completed and log.crash is None
    assert log.ending is not None and log.ending.kind == "land"
    end = log.position_m[-1]
    terrain = Terrain.of(scenario)
    assert math.hypot(end[0], end[1]) < 150.0  # at the land point, home
    assert end[2] - float(terrain(end[0], end[1])) < 30.0  # down to flare height


def test_a_25_m_s_vehicle_over_the_paper_terrain_is_refused_naming_the_limit(tmp_path, capsys):
    # The must-show of issue 12: never `completed: true` below the terrain. The paper
    # scenario pins the c172p, which cannot trim at 25 m/s; the J3Cub trims but cannot hold
    # the paper's 6 degree dive at idle. Both refused before planning. (With `auto` the
    # trainer flies it: tests/test_airframes_uav.py.)
    for aircraft, field in (
        ("c172p", "vehicle.cruise_speed_m_s"),
        ("J3Cub", "vehicle.max_dive_deg"),
    ):
        data = paper_data()
        data["vehicle"]["cruise_speed_m_s"] = 25
        data["simulation"]["aircraft"] = aircraft
        path = tmp_path / f"slow-{aircraft}.yaml"
        path.write_text(yaml.safe_dump(data))
        out = tmp_path / aircraft
        assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
        assert field in capsys.readouterr().err
        assert not (out / "validation.json").exists()

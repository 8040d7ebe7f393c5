"""Plan -> Mission: item sequence, altitude frames, fillet acceptance radii, end behaviours."""

from __future__ import annotations

import argparse
import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from mission_planner.cli import exit_code
from mission_planner.cli import export as export_cli
from mission_planner.errors import MissionFileError, ScenarioError, UavplanError
from mission_planner.firmware import Firmware
from mission_planner.mission.builder import (
    ROLL_IN_S,
    build_mission,
    build_mission_from,
    fillet_acceptance_radii_m,
    write_plan_outputs,
)
from mission_planner.mission.formats import read_mission
from mission_planner.mission.formats.param_file import read_param_file
from mission_planner.mission.model import MavCmd, MavFrame
from mission_planner.mission.plan_file import (
    PlanDocument,
    parse_plan_json,
    read_plan_json,
    write_plan_json,
)
from mission_planner.path.fillet import fillet_path
from mission_planner.planning.planner import plan
from mission_planner.world.scenario_file import parse_scenario
from mission_planner.world.terrain import Terrain

PAPER = Path(__file__).parents[1] / "missions" / "paper.yaml"
HOME_ALT_M = 497.5
# Hand-made path in metres: start (0, 0, 1500), three interior waypoints, goal (3250, 5000).
WAYPOINTS_M = [
    [0.0, 0.0, 1500.0],
    [1000.0, 1500.0, 1400.0],
    [2000.0, 3000.0, 1450.0],
    [3000.0, 4000.0, 1500.0],
    [3250.0, 5000.0, 1500.0],
]


# These tests are of the straight climb-out's items: the paper's 14.3 km climb is allowed
# as one (tests/test_spiral.py has the spiral's).
STRAIGHT = {"max_straight_climb_m": 20000.0}


def _spec(mission: dict[str, Any] | None = None) -> dict[str, Any]:
    spec = yaml.safe_load(PAPER.read_text())
    if mission is not None:
        spec["mission"] = {**mission, "takeoff": {**STRAIGHT, **mission.get("takeoff", {})}}
    return spec


def _plan_data(mission: dict[str, Any] | None = None) -> dict[str, Any]:
    """A plan.json's data for WAYPOINTS_M, as a hand-written one holds: the two keys the
    stages after planning need."""
    return {"waypoints_enu_m": WAYPOINTS_M, "scenario_spec": _spec(mission)}


def _plan(mission: dict[str, Any] | None = None, *, source: str = "<plan>") -> PlanDocument:
    return parse_plan_json(_plan_data(mission), source=source)


def test_ardupilot_mission_sequence_and_relative_altitudes() -> None:
    mission = build_mission(_plan({}))
    commands = [item.command for item in mission.items]
    assert commands == [16, 22, 178, 16, 16, 16, 16, 16, 17]
    home, takeoff, speed = mission.items[:3]
    assert (home.frame, home.altitude_m, home.current) == (0, HOME_ALT_M, True)
    assert (takeoff.frame, takeoff.param1, takeoff.altitude_m) == (3, 15.0, 1500.0 - HOME_ALT_M)
    # 45 m/s true airspeed as equivalent airspeed at the waypoints' mean altitude, 1470 m
    # AMSL (geopotential 1469.7 m): ISA sigma = (1 - 2.25577e-5 * 1469.7)^4.25588 = 0.8663.
    assert (speed.frame, speed.params) == (2, (0.0, 41.88, -1.0, 0.0))
    waypoints = mission.items[3:8]
    assert [w.altitude_m for w in waypoints] == [z - HOME_ALT_M for _, _, z in WAYPOINTS_M]
    assert all(w.frame == MavFrame.GLOBAL_RELATIVE_ALT for w in waypoints)
    assert [i.seq for i in mission.items] == list(range(9))
    assert sum(i.current for i in mission.items) == 1


def test_px4_mission_starts_at_seq_0_without_home() -> None:
    ardupilot = build_mission(_plan({}))
    px4 = build_mission(_plan({}), firmware="px4")
    assert px4.firmware is Firmware.PX4
    assert px4.items[0].seq == 0 and px4.items[0].command == MavCmd.NAV_TAKEOFF
    assert [i.seq for i in px4.items] == list(range(len(px4.items)))

    # The same items but home, except that each corner is flown as points on its fillet
    # (PX4 reads no acceptance radius for a fixed-wing waypoint).
    def kinds(items):  # consecutive waypoints as one
        out = [i.command for i in items]
        return [
            c for k, c in enumerate(out) if k == 0 or c != out[k - 1] or c != MavCmd.NAV_WAYPOINT
        ]

    assert kinds(px4.items) == kinds(ardupilot.items[1:])
    waypoints = sum(i.command == MavCmd.NAV_WAYPOINT for i in px4.items)
    assert waypoints > sum(i.command == MavCmd.NAV_WAYPOINT for i in ardupilot.items)


def test_positions_convert_to_wgs84_within_1e_7_degrees() -> None:
    mission = build_mission(_plan({}))
    scenario = parse_scenario(_spec())
    geo = scenario.frame.geo
    back = geo.to_local(
        [[w.latitude_deg, w.longitude_deg, w.altitude_m + HOME_ALT_M] for w in mission.items[3:8]]
    )
    # 1e-7 degrees of latitude is about 1.1 cm.
    np.testing.assert_allclose(back, WAYPOINTS_M, atol=0.011)
    # 5 km north of 47.4 N is about 0.04497 degrees (meridian arc ~111.2 km/degree).
    assert mission.items[7].latitude_deg - geo.latitude_deg == pytest.approx(0.04496, abs=1e-4)


@pytest.mark.parametrize("frame", ["relative", "amsl"])
def test_each_altitude_frame_converts_the_same_amsl_altitude(frame: str) -> None:
    # The terrain frame over a DEM: tests/test_export_gis.py; over synthetic terrain it
    # is refused (the autopilot's terrain database is not the scenario's terrain).
    mission = build_mission(_plan({}), frame=frame)  # type: ignore[arg-type]
    terrain = Terrain.of(parse_scenario(_spec()))
    expected_frame = {"relative": 3, "amsl": 0, "terrain": 10}[frame]
    for item, (x, y, z) in zip(mission.items[3:8], WAYPOINTS_M, strict=True):
        assert item.frame == expected_frame
        reference = {"relative": HOME_ALT_M, "amsl": 0.0, "terrain": float(terrain(x, y))}[frame]
        assert item.altitude_m == pytest.approx(z - reference, abs=1e-9)


@pytest.mark.slow
def test_scenario_default_frame_and_cli_override() -> None:
    mission = build_mission(_plan({"altitude_frame": "amsl"}))
    assert mission.items[3].frame == MavFrame.GLOBAL and mission.items[3].altitude_m == 1500.0
    assert build_mission(_plan({"altitude_frame": "amsl"}), frame="relative").items[3].frame == 3


@pytest.mark.parametrize(
    ("turn_deg", "radius_m", "firmware", "expected_m"),
    [
        (90.0, 100.0, Firmware.ARDUPILOT, 100.0),  # R tan 45 = R
        (60.0, 357.7, Firmware.ARDUPILOT, 207.0),  # 357.7 tan 30 = 206.5
        (0.0, 357.7, Firmware.ARDUPILOT, 1.0),  # straight on: the 1 m floor
        (120.0, 357.7, Firmware.ARDUPILOT, 255.0),  # 619.6 m, cut to what ArduPilot stores
        (120.0, 357.7, Firmware.PX4, 620.0),
    ],
)
def test_fillet_acceptance_radius_is_the_tangent_length(
    turn_deg: float, radius_m: float, firmware: Firmware, expected_m: float
) -> None:
    heading = math.radians(turn_deg)
    corner = np.array([0.0, 1000.0])
    after = corner + 1000.0 * np.array([math.sin(heading), math.cos(heading)])
    path = [[0.0, 0.0, 100.0], [*corner, 100.0], [*after, 100.0]]
    assert fillet_acceptance_radii_m(path, radius_m, firmware=firmware) == [0.0, expected_m, 0.0]


@pytest.mark.parametrize(
    ("turn_deg", "leg_m", "lead_m", "expected_m"),
    [
        (60.0, 1000.0, 45.0, 252.0),  # 206.5 + 45
        (60.0, 500.0, 45.0, 250.0),  # no further than half the shorter leg
        (60.0, 300.0, 45.0, 207.0),  # no room for a lead: the tangent alone
        (120.0, 1000.0, 45.0, 255.0),  # what ArduPilot stores
        (0.0, 1000.0, 45.0, 45.0),  # straight on: the lead alone
    ],
)
def test_the_lead_switches_a_second_of_flight_earlier_within_the_legs(
    turn_deg: float, leg_m: float, lead_m: float, expected_m: float
) -> None:
    heading = math.radians(turn_deg)
    corner = np.array([0.0, leg_m])
    after = corner + leg_m * np.array([math.sin(heading), math.cos(heading)])
    path = [[0.0, 0.0, 100.0], [*corner, 100.0], [*after, 100.0]]
    radii = fillet_acceptance_radii_m(path, 357.7, firmware=Firmware.ARDUPILOT, lead_m=lead_m)
    assert radii == [0.0, expected_m, 0.0]


# A hand-made path that turns at every interior waypoint.
TURNING_M = [
    [0, 0, 1500],
    [1000, 1500, 1400],
    [2500, 2000, 1450],
    [3000, 4000, 1500],
    [0, 5000, 1500],
]


@pytest.mark.parametrize(
    ("path", "radius_m"),
    [
        (TURNING_M, 45.0**2 / (9.80665 * math.tan(math.radians(30)))),
        # Two right angles 150 m apart: no room for R = 200 m, both fillets shrink to 75 m.
        ([[0, 0, 100], [0, 1000, 100], [150, 1000, 100], [150, 0, 100]], 200.0),
    ],
)
def test_fillet_acceptance_radius_is_where_the_smoothed_path_starts_turning(
    path: list[list[float]], radius_m: float
) -> None:
    radii = fillet_acceptance_radii_m(path, radius_m, firmware=Firmware.PX4)
    smooth = fillet_path(path, turn_radius_m=radius_m)
    arcs = {s.waypoint: s for s in smooth.sections if s.kind == "arc"}
    assert sorted(arcs) == list(range(1, len(path) - 1))
    starts = [math.dist(arcs[i].start_enu_m, path[i][:2]) for i in range(1, len(path) - 1)]
    assert radii == [0.0, *(float(round(d)) for d in starts), 0.0]
    if radius_m == 200.0:
        assert radii == [0.0, 75.0, 75.0, 0.0]


@pytest.mark.slow
def test_waypoints_carry_the_fillet_acceptance_radius() -> None:
    mission = build_mission(_plan({}))
    r_min = 45.0**2 / (9.80665 * math.tan(math.radians(30)))
    lead = ROLL_IN_S * 45.0  # a second of flight at the cruise speed
    expected = fillet_acceptance_radii_m(
        WAYPOINTS_M, r_min, firmware=Firmware.ARDUPILOT, lead_m=lead
    )
    # The goal lies on the final loiter's circle: its radius is 1 m, so the vehicle flies
    # to it before rolling onto the circle (not from the default turn distance before it).
    assert [w.param2 for w in mission.items[3:8]] == [*expected[:-1], 1.0]
    assert expected[0] == 0.0 and expected[-1] == 0.0 and all(r >= 1 for r in expected[1:-1])
    # A plan's own turn radius (from smoothing) wins over the vehicle's.
    plan = parse_plan_json({**_plan_data({}), "turn_radius_min_m": 50.0})
    smaller = fillet_acceptance_radii_m(WAYPOINTS_M, 50.0, firmware=Firmware.ARDUPILOT, lead_m=lead)
    assert [w.param2 for w in build_mission(plan).items[3:8]] == [*smaller[:-1], 1.0]
    override = build_mission(_plan({"acceptance_radius_m": 30}))
    assert {w.param2 for w in override.items[3:8]} == {30.0}


@pytest.mark.slow
def test_end_behaviours() -> None:
    r_min = 45.0**2 / (9.80665 * math.tan(math.radians(30)))
    loiter = build_mission(_plan({})).items[-1]
    assert loiter.command == MavCmd.NAV_LOITER_UNLIM and loiter.param3 == round(1.2 * r_min)
    turns = build_mission(
        _plan({"end": {"behaviour": "loiter", "turns": 3, "radius_m": 500, "clockwise": False}})
    )
    assert (turns.items[-1].command, turns.items[-1].param1, turns.items[-1].param3) == (
        18,
        3.0,
        -500.0,
    )
    # An RTL whose line home crosses the paper's threats is flown as the loiter instead
    # (mission_planner.path.ending.choose_ending); with the line clear it stays an RTL.
    refused = build_mission(_plan({"end": {"behaviour": "rtl"}})).items[-1]
    assert refused.command == MavCmd.NAV_LOITER_UNLIM
    clear = parse_scenario(_spec({"end": {"behaviour": "rtl"}})).model_copy(update={"threats": ()})
    rtl = build_mission_from(clear, np.array(WAYPOINTS_M)).items[-1]
    assert (rtl.command, rtl.frame) == (MavCmd.NAV_RETURN_TO_LAUNCH, MavFrame.MISSION)
    land = build_mission(_plan({"end": {"behaviour": "land", "approach_distance_m": 2000}}))
    start, approach, touchdown = land.items[-3:]
    assert [start.command, approach.command, touchdown.command] == [189, 16, 21]
    assert touchdown.altitude_m == 0.0 and approach.altitude_m == 80.0
    assert touchdown.latitude_deg == land.planned_home.latitude_deg
    # The approach point lies 2 km from home, towards the goal (north-east).
    local = parse_scenario(_spec()).frame.geo.to_local(
        [approach.latitude_deg, approach.longitude_deg, 0.0]
    )
    assert math.hypot(local[0], local[1]) == pytest.approx(2000.0, abs=0.01)
    assert local[0] > 0 and local[1] > 0


def test_takeoff_off_and_fence_off() -> None:
    mission = build_mission(_plan({"takeoff": {"enabled": False}, "fence": False}))
    assert [i.command for i in mission.items[:3]] == [16, 178, 16]
    assert mission.fence_circles == ()
    fenced = build_mission(_plan({}))
    assert len(fenced.fence_circles) == 6 and not any(f.inclusion for f in fenced.fence_circles)
    assert fenced.fence_circles[1].radius_m == 12 * 50  # threat radius in map units x 50 m
    assert build_mission(_plan({}), fence=False).fence_circles == ()


@pytest.mark.parametrize(
    ("section", "field", "problem"),
    [
        ({"takeoff": {"altitude_m": -5}}, "mission.takeoff.altitude_m", "greater than 0"),
        (
            {"end": {"behaviour": "land", "approach_distance_m": 0}},
            "mission.end.approach_distance_m",
            "",
        ),
        ({"end": {"behaviour": "hover"}}, "mission.end", "does not match any of the expected tags"),
        ({"altitude_frame": "agl"}, "mission.altitude_frame", "'relative', 'amsl' or 'terrain'"),
        ({"fence": "maybe"}, "mission.fence", "boolean"),
        ({"acceptance": 5}, "mission.acceptance", "unknown field"),
        (
            {"end": {"behaviour": "land", "approach_altitude_m": 300, "approach_distance_m": 1000}},
            "mission.end.approach_altitude_m",
            "steeper than vehicle.max_dive_deg",
        ),
    ],
)
def test_bad_mission_section_names_file_and_field(
    section: dict[str, Any], field: str, problem: str
) -> None:
    with pytest.raises(ScenarioError) as caught:
        build_mission(_plan(section, source="run/plan.json"))
    message = str(caught.value)
    assert message.startswith(f"run/plan.json: scenario_spec: {field}: "), message
    assert problem in message


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"waypoints_enu_m": None}, "waypoints_enu_m: required key is missing"),
        ({"waypoints_enu_m": [[0, 0, 0]]}, "waypoints_enu_m: Tuple should have at least 2 items"),
        (
            {"waypoints_enu_m": [[0, 0, 0], [1, "x", 2]]},
            "waypoints_enu_m: [1][1]: expected a number, found the string 'x'",
        ),
        ({"scenario_spec": None}, "scenario_spec: required key is missing"),
    ],
)
def test_bad_plan_data_names_the_key(change: dict[str, Any], expected: str) -> None:
    plan = _plan_data({})
    for key, value in change.items():
        if value is None:
            del plan[key]
        else:
            plan[key] = value
    with pytest.raises(MissionFileError) as caught:
        parse_plan_json(plan, source="plan.json")
    assert f"plan.json: {expected}" in str(caught.value)


def test_build_mission_from_plain_data_matches_the_plan_json_door() -> None:
    scenario = parse_scenario(_spec({}))
    assert build_mission_from(scenario, np.array(WAYPOINTS_M)) == build_mission(_plan({}))


@pytest.mark.slow
def test_build_mission_takes_a_plan_result_as_it_takes_its_plan_json(tmp_path: Path) -> None:
    scenario = parse_scenario(_spec({}))
    result = plan(scenario, population=12, generations=3, seed=4)
    document = PlanDocument.of(result)
    read_back = read_plan_json(write_plan_json(document, tmp_path))
    from_result = build_mission(result)
    assert from_result == build_mission(document) == build_mission(read_back)
    assert from_result == build_mission_from(scenario, result.waypoints_enu_m)
    with pytest.raises(TypeError, match="PlanResult or a PlanDocument"):
        build_mission({"waypoints_enu_m": WAYPOINTS_M})  # type: ignore[arg-type]


def test_write_plan_outputs_writes_both_files_that_read_back(tmp_path: Path) -> None:
    document = _plan({}).model_copy(update={"feasible": True, "checks_passed": True})
    json_path, plan_path, waypoints_path, param_path = write_plan_outputs(
        document, tmp_path / "run"
    )
    assert param_path.name == "mission.param"
    assert read_param_file(param_path)["AIRSPEED_MAX"] == 42.0  # ceil(41.88 EAS)
    assert (plan_path.name, waypoints_path.name) == ("mission.plan", "mission.waypoints")
    back = read_plan_json(json_path)
    assert back.flyable and back.waypoints_enu_m == document.waypoints_enu_m
    built = build_mission(document)
    for path in (plan_path, waypoints_path):
        back = read_mission(path)
        assert all(a.same_as(b) for a, b in zip(built.items, back.items, strict=True))
    assert read_mission(plan_path).fence_circles == built.fence_circles


def _export(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="uavplan")
    export_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["export", *argv])
    try:
        return int(args.func(args))
    except UavplanError as exc:
        print(f"uavplan export: error: {exc}")
        return exit_code(exc)


def test_export_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan_json = tmp_path / "plan.json"
    plan_json.write_text(json.dumps(_plan_data({})))
    out = tmp_path / "px4.waypoints"
    # (--frame terrain needs a DEM: tests/test_export_gis.py)
    code = _export(str(plan_json), "--frame", "amsl", "--firmware", "px4", "--out", str(out))
    assert code == 0
    mission = read_mission(out, firmware=Firmware.PX4)
    assert mission.items[0].command == MavCmd.NAV_TAKEOFF and mission.items[0].frame == 0
    assert "fence circle(s) are not in a .waypoints file" in capsys.readouterr().out
    plan_out = tmp_path / "x.plan"
    assert _export(str(plan_json), "--no-fence", "--format", "plan", "--out", str(plan_out)) == 0
    assert read_mission(plan_out).fence_circles == ()
    broken = copy.deepcopy(_plan_data({}))
    broken["waypoints_enu_m"] = "nope"
    plan_json.write_text(json.dumps(broken))
    assert _export(str(plan_json), "--out", str(tmp_path / "y.plan")) == 2
    plan_json.write_text("{not json")
    assert _export(str(plan_json), "--out", str(tmp_path / "y.plan")) == 2
    assert "line 1, column 2: invalid JSON" in capsys.readouterr().out
    assert not (tmp_path / "y.plan").exists()

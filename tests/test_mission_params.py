"""mission.param: the parameters a mission relies on, the airspeed conversion, the check
of a vehicle's values, and the .param file format."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission_planner.atmosphere import density_ratio, eas_from_tas, tas_from_eas
from mission_planner.errors import InputError, MissionFileError
from mission_planner.firmware import Firmware
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats.param_file import (
    format_param_file,
    parse_param_file,
    read_param_file,
    write_param_file,
)
from mission_planner.mission.model import MavCmd
from mission_planner.mission.params import (
    ALT_SLOPE_MIN_DEFAULT_M,
    alt_slope_min_m,
    check_vehicle_params,
    mission_needs,
    needs_as_values,
    needs_from_param_file,
    needs_from_values,
    px4_takeoff_land_requirement,
    write_mission_params,
)
from mission_planner.world.scenario_file import load_scenario

from handmade import paper_zigzag_m
from helpers import MISSIONS


@pytest.fixture(scope="module")
def paper():
    return load_scenario(MISSIONS / "paper.yaml")


@pytest.mark.parametrize(
    ("altitude_m", "sigma"),
    [(0.0, 1.0), (1000.0, 0.90748), (2000.0, 0.82168), (5000.0, 0.60117), (11000.0, 0.29780)],
)
def test_density_ratio_is_the_isa_at_geometric_altitude(altitude_m: float, sigma: float) -> None:
    # ISA density ratio at geometric altitude, as JSBSim 1.3 (atmosphere/sigma) gives it,
    # the atmosphere the validation flight flies in.
    assert density_ratio(altitude_m) == pytest.approx(sigma, abs=1e-5)


@given(st.floats(5, 150), st.floats(-400, 10_000))
def test_eas_and_tas_round_trip(tas: float, altitude_m: float) -> None:
    eas = eas_from_tas(tas, altitude_m)
    assert eas <= tas + 1e-9 or altitude_m < 0
    assert tas_from_eas(eas, altitude_m) == pytest.approx(tas, rel=1e-12)


def test_paper_mission_needs(paper) -> None:
    mission = build_mission_from(paper, paper_zigzag_m(paper))
    speed = next(i for i in mission.items if i.command == MavCmd.DO_CHANGE_SPEED)
    mean_alt = float(paper_zigzag_m(paper)[:, 2].mean())
    assert speed.param2 == pytest.approx(45.0 * math.sqrt(density_ratio(mean_alt)), abs=0.005)
    needs = {n.names[0]: n for n in mission_needs(mission, paper)}
    assert needs["AIRSPEED_MAX"].value == math.ceil(speed.param2)
    assert needs["AIRSPEED_MAX"].names == ("AIRSPEED_MAX", "ARSPD_FBW_MAX")
    assert needs["AIRSPEED_MIN"].value == math.floor(speed.param2)
    assert needs["ROLL_LIMIT_DEG"].value == paper.simulation.max_bank_deg
    assert needs["NAVL1_LIM_BANK"].value == paper.vehicle.max_bank_deg
    # The final loiter carries its own radius, which both firmwares fly: the vehicle's
    # default loiter radius (WP_LOITER_RAD, NAV_LOITER_RAD) is not a need.
    assert "WP_LOITER_RAD" not in needs
    # Waypoints are relative to home (seq 0, the home item itself, is at 0 m above home).
    highest = max(i.altitude_m for i in mission.items[1:] if i.command == MavCmd.NAV_WAYPOINT)
    assert needs["RTL_ALTITUDE"].value == math.ceil(highest)
    assert needs["FENCE_ENABLE"].value == 1 and needs["FENCE_TYPE"].rule == "has_bits"


@pytest.mark.parametrize(
    ("heights", "expected"),
    [
        ([100.0, 112.9, 112.9, 140.0], 12.0),  # the 12.9 m step sloped, the level leg is not
        ([100.0, 100.4, 107.5, 100.0], 7.0),  # a change under a metre is left to step
        ([100.0, 101.2, 90.0], 1.0),  # the least sloped change, in whole metres
        ([100.0, 140.0, 100.0], ALT_SLOPE_MIN_DEFAULT_M),  # every change over the default
        ([100.0, 100.0], ALT_SLOPE_MIN_DEFAULT_M),
    ],
)
def test_alt_slope_min_slopes_every_leg_of_a_metre_or_more(
    heights: list[float], expected: float
) -> None:
    assert alt_slope_min_m(heights) == expected


def test_alt_slope_min_is_a_need_that_zero_does_not_meet(paper) -> None:
    """ArduPlane demands a waypoint's altitude at once when it differs from the last by
    less than ALT_SLOPE_MIN, and at 0 never slopes: the need is met by 0 < value <= X."""
    waypoints = paper_zigzag_m(paper)
    mission = build_mission_from(paper, waypoints)
    needs = mission_needs(mission, paper)
    (need,) = [n for n in needs if n.names[0] == "ALT_SLOPE_MIN"]
    heights = [i.altitude_m for i in mission.items[1:] if i.command == MavCmd.NAV_WAYPOINT]
    assert need.value == alt_slope_min_m(heights) and need.names[1] == "GLIDE_SLOPE_MIN"
    for value, ok in ((need.value, True), (1.0, True), (0.0, False), (need.value + 1, False)):
        vehicle = {**needs_as_values(needs), "ALT_SLOPE_MIN": value}
        (finding,) = [f for f in check_vehicle_params(needs, vehicle) if f.need is need]
        assert finding.ok == ok, value
        assert finding.set_to == (None if ok else need.value)
    assert "above 0" in need.describe()
    px4 = mission_needs(build_mission_from(paper, waypoints, firmware="px4"), paper)
    assert not any(n.key == "alt_slope_min" for n in px4)


def test_px4_needs_use_px4_names(paper) -> None:
    mission = build_mission_from(paper, paper_zigzag_m(paper), firmware="px4")
    names = {n.names[0] for n in mission_needs(mission, paper)}
    assert {"FW_AIRSPD_MAX", "FW_AIRSPD_MIN", "FW_R_LIM", "RTL_RETURN_ALT"} <= names
    assert not any(n.startswith(("AIRSPEED", "NAVL1", "FENCE")) for n in names)


@pytest.mark.slow
def test_px4_is_asked_to_take_a_mission_without_a_landing(paper) -> None:
    """A PX4 fixed-wing requires a landing by default (MIS_TKO_LAND_REQ 2): its mission
    check rejects the paper mission, which takes off and loiters, and the mission cannot
    be started (seen on PX4 SITL). The need: at most 1 (a take-off required at most)."""
    mission = build_mission_from(paper, paper_zigzag_m(paper), firmware="px4")
    (need,) = [n for n in mission_needs(mission, paper) if n.names[0] == "MIS_TKO_LAND_REQ"]
    assert need.rule == "at_most" and need.value == 1
    for value, ok in ((0.0, True), (1.0, True), (2.0, False), (4.0, False)):
        (finding,) = check_vehicle_params([need], {"MIS_TKO_LAND_REQ": value})
        assert finding.ok == ok and finding.set_to == (None if ok else 1.0)
    land = replace(mission.items[-1], command=MavCmd.NAV_LAND, seq=len(mission.items))
    landing = replace(mission, items=(*mission.items, land))
    assert px4_takeoff_land_requirement(landing) is None  # both: any value takes it
    kept = [i for i in mission.items if i.command != MavCmd.NAV_TAKEOFF]
    no_takeoff = tuple(replace(item, seq=k) for k, item in enumerate(kept))
    assert px4_takeoff_land_requirement(replace(mission, items=no_takeoff)) == 0
    ardupilot = build_mission_from(paper, paper_zigzag_m(paper))
    assert not any(n.key == "takeoff_land_req" for n in mission_needs(ardupilot, paper))


def test_no_fence_no_fence_needs(paper) -> None:
    mission = build_mission_from(paper, paper_zigzag_m(paper), fence=False)
    assert not {"FENCE_ENABLE", "FENCE_TYPE"} & {n.names[0] for n in mission_needs(mission, paper)}


def _needs(paper):
    return mission_needs(build_mission_from(paper, paper_zigzag_m(paper)), paper)


@pytest.mark.slow
def test_a_vehicle_below_the_commanded_airspeed_is_named(paper) -> None:
    vehicle = {**needs_as_values(_needs(paper)), "AIRSPEED_MAX": 30.0}
    findings = {f.need.key: f for f in check_vehicle_params(_needs(paper), vehicle)}
    bad = [f for f in findings.values() if not f.ok]
    assert [f.name for f in bad] == ["AIRSPEED_MAX"]
    assert bad[0].set_to == findings["airspeed_max"].need.value
    message = bad[0].message()
    assert "AIRSPEED_MAX is 30 on the vehicle" in message and "at least 42" in message


def test_older_names_are_read_with_their_scale(paper) -> None:
    needs = _needs(paper)
    vehicle = needs_as_values(needs)
    del vehicle["ROLL_LIMIT_DEG"], vehicle["RTL_ALTITUDE"]
    vehicle["LIM_ROLL_CD"] = 3000.0  # 30 deg: below the 45 deg the flight was validated with
    vehicle["ALT_HOLD_RTL"] = 10_000_000.0  # cm: plenty
    findings = {f.need.key: f for f in check_vehicle_params(needs, vehicle)}
    assert findings["roll_limit"].name == "LIM_ROLL_CD" and not findings["roll_limit"].ok
    assert findings["roll_limit"].set_to == 4500.0
    assert findings["rtl_altitude"].ok
    missing = check_vehicle_params(needs, {})[0]
    assert missing.name is None and not missing.ok
    assert "has none of AIRSPEED_MAX, ARSPD_FBW_MAX" in missing.message()


def test_bits_are_added_to_what_the_vehicle_has(paper) -> None:
    needs = [n for n in _needs(paper) if n.key == "fence_type"]
    (finding,) = check_vehicle_params(needs, {"FENCE_TYPE": 3.0})
    assert not finding.ok and finding.set_to == 7.0
    assert check_vehicle_params(needs, {"FENCE_TYPE": 6.0})[0].ok


def test_mission_param_round_trips_and_refuses_other_names(tmp_path: Path, paper) -> None:
    mission = build_mission_from(paper, paper_zigzag_m(paper))
    path = write_mission_params(mission, paper, tmp_path / "mission.param")
    text = path.read_text()
    assert text.startswith("# Parameters the mission relies on (ardupilot)")
    assert "AIRSPEED_MAX,42\n" in text
    again = needs_from_param_file(path, Firmware.ARDUPILOT)
    assert again == mission_needs(mission, paper)
    with pytest.raises(InputError, match="SERIAL0_BAUD is not a parameter"):
        needs_from_values({"SERIAL0_BAUD": 57.0}, Firmware.ARDUPILOT)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("AIRSPEED_MAX,abc\n", "line 1: not a number"),
        ("AIRSPEED_MAX,nan\n", "line 1: AIRSPEED_MAX: expected a finite number"),
        ("A,1\nA,2\n", "line 2: A is given twice"),
        ("THIS_NAME_IS_TOO_LONG,1\n", "at most 16 letters"),
        ("1,2,3\n", "line 1: expected NAME,VALUE"),
        ("9NAME,1\n", "starting with a letter"),
    ],
)
def test_bad_param_files_name_the_line(text: str, problem: str) -> None:
    with pytest.raises(MissionFileError, match=problem) as caught:
        parse_param_file(text, source="x.param")
    assert str(caught.value).startswith("x.param: ")


def test_both_ground_stations_formats_are_read(tmp_path: Path) -> None:
    mission_planner_style = "# a comment\nAIRSPEED_MAX,35\nWP_RADIUS 90   # trailing\n"
    qgc_style = "# Onboard parameters\n1\t1\tAIRSPEED_MAX\t35.000000000000000000\t9\n"
    assert parse_param_file(mission_planner_style) == {"AIRSPEED_MAX": 35.0, "WP_RADIUS": 90.0}
    assert parse_param_file(qgc_style) == {"AIRSPEED_MAX": 35.0}
    path = write_param_file({"A": 1.0, "B_2": 0.125}, tmp_path / "p.param", comments=["hi"])
    assert path.read_text() == "# hi\nA,1\nB_2,0.125\n"
    assert read_param_file(path) == {"A": 1.0, "B_2": 0.125}
    with pytest.raises(InputError, match="A: inf is not a finite number"):
        format_param_file({"A": math.inf})
    (tmp_path / "bin.param").write_bytes(b"\xff\xfe")
    with pytest.raises(MissionFileError, match="not UTF-8"):
        read_param_file(tmp_path / "bin.param")


@pytest.mark.slow
def test_export_writes_the_param_file_beside_the_mission(tmp_path: Path) -> None:
    out = tmp_path / "run"
    plan = subprocess.run(
        [sys.executable, "-m", "mission_planner", "plan", str(MISSIONS / "paper.yaml"),
         "--seed", "1", "--out", str(out), "--quiet"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert plan.returncode == 0, plan.stderr
    assert (out / "mission.param").is_file()
    export = subprocess.run(
        [sys.executable, "-m", "mission_planner", "export", str(out / "plan.json"),
         "--firmware", "px4", "--out", str(tmp_path / "px4.plan")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert export.returncode == 0, export.stderr
    assert "FW_AIRSPD_MAX" in read_param_file(tmp_path / "px4.param")

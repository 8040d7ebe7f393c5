"""Flights in real JSBSim: the paper mission in calm air and in a gusty crosswind."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
import yaml

from flightsim.aircraft import AircraftState, JSBSimAircraft, TrimError
from flightsim.envelope import trim_range
from flightsim.fly import Flight, acceleration_along, fly
from flightsim.report import FLIGHT_CSV_COLUMNS, reference_path
from flightsim.route import route_from_mission
from flightsim.score import score
from flightsim.settings import SimulationSpec
from mission_planner.cli import validate
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import read_mission, write_mission
from mission_planner.world.scenario_file import load_scenario, parse_scenario
from mission_planner.world.terrain import Terrain

from handmade import paper_zigzag_m
from helpers import paper_data

pytestmark = pytest.mark.slow
KNOT = 0.514444


@pytest.fixture(scope="module")
def paper():
    return load_scenario("missions/paper.yaml")


@pytest.fixture(scope="module")
def mission_file(paper, tmp_path_factory):
    """The hand-made paper zig-zag exported as the exporter writes it, then read back."""
    path = tmp_path_factory.mktemp("mission") / "mission.plan"
    write_mission(build_mission_from(paper, paper_zigzag_m(paper)), path)
    return path


@pytest.fixture(scope="module")
def reference(paper):
    return reference_path(paper, paper_zigzag_m(paper))


def test_calm_air_paper_mission_meets_the_tracking_bounds(paper, mission_file, reference):
    log = fly(read_mission(mission_file), paper, SimulationSpec())
    report = score(log, reference, paper)
    assert report.completed
    assert report.waypoints_reached == len(report.waypoints) == 8  # 7 waypoints + loiter
    assert report.cross_track.mean <= 5.0
    assert report.cross_track.p95 <= 15.0
    assert report.cross_track.max <= 30.0
    assert report.altitude_error_mean_m <= 10.0
    assert report.seconds_inside_threats == 0.0
    assert report.min_agl_m >= paper.vehicle.min_agl_m
    assert report.cross_track_turns.samples > 0 and report.cross_track_straight.samples > 0
    assert report.passed
    # The flight took about as long as the path at cruise speed.
    assert log.sim_time_s == pytest.approx(log.path.length_m / 45.0, rel=0.05)
    # What the guidance followed is what was scored: the same samples, the same stations.
    np.testing.assert_allclose(log.path.reference_m, reference, rtol=0, atol=1e-6)


def test_crosswind_with_moderate_turbulence_stays_on_track(paper, mission_file, reference):
    # The mission's overall course is ~33 deg: a wind from 303 deg is a crosswind.
    spec = SimulationSpec(
        wind_speed_m_s=15 * KNOT, wind_from_deg=303, turbulence="moderate", seed=7
    )
    log = fly(read_mission(mission_file), paper, spec)
    report = score(log, reference, paper)
    assert report.completed
    assert report.cross_track.mean <= 10.0
    assert report.seconds_inside_threats == 0.0
    assert report.min_agl_m >= paper.vehicle.min_agl_m


def test_turbulence_is_seeded(paper, mission_file):
    mission = read_mission(mission_file)
    route = route_from_mission(mission, paper)

    def first_seconds(seed: int) -> np.ndarray:
        spec = SimulationSpec(turbulence="moderate", wind_speed_m_s=5, seed=seed)
        flight = Flight(route, paper, spec)
        for _ in range(200):
            flight.step()
        return flight.log().position_m

    a, b, c = first_seconds(3), first_seconds(3), first_seconds(4)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_wind_blows_from_the_given_direction():
    aircraft = JSBSimAircraft()
    aircraft.start(latitude_deg=47.4, longitude_deg=8.5, altitude_m=1300, course_deg=0,
                   airspeed_m_s=45, wind_speed_m_s=10, wind_from_deg=270)  # fmt: skip
    fdm = aircraft.fdm
    assert fdm["atmosphere/wind-east-fps"] * 0.3048 == pytest.approx(10.0, abs=1e-6)
    assert fdm["atmosphere/wind-north-fps"] == pytest.approx(0.0, abs=1e-6)
    # Crabbed into the wind, the ground track is the course and the airspeed the trim's.
    track = math.degrees(math.atan2(fdm["velocities/v-east-fps"], fdm["velocities/v-north-fps"]))
    assert track == pytest.approx(0.0, abs=0.5)
    assert fdm["velocities/vt-fps"] * 0.3048 == pytest.approx(45.0, abs=0.2)


def test_trim_failure_is_a_clear_error():
    with pytest.raises(TrimError, match="cannot trim"):
        JSBSimAircraft().start(
            latitude_deg=47.4, longitude_deg=8.5, altitude_m=1300, course_deg=0, airspeed_m_s=120
        )


def _cli(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    validate.register(parser.add_subparsers())
    args = parser.parse_args(list(argv))
    return args.func(args)


def test_validate_command_writes_the_report_and_csv(mission_file, tmp_path):
    out = tmp_path / "out"
    code = _cli("validate", str(mission_file), "--scenario", "missions/paper.yaml",
                "--out", str(out))  # fmt: skip
    assert code == 0
    data = json.loads((out / "validation.json").read_text())
    for key in ("mean", "p95", "max"):
        assert key in data["cross_track_error_m"]
        assert key in data["cross_track_error_m"]["straight"]
        assert key in data["cross_track_error_m"]["turns"]
    assert set(data["altitude_error_m"]) == {"mean", "max"}
    assert {"planned_cost", "flown_cost", "seconds_inside", "max_penetration_m"} <= set(
        data["threat_exposure"]
    )
    for key in ("min_agl_m", "waypoints_reached", "waypoints_total", "completed",
                "sim_time_s", "wall_time_s", "realtime_factor"):  # fmt: skip
        assert key in data
    assert data["completed"] is True
    lines = (out / "flight.csv").read_text().splitlines()
    assert lines[0].split(",") == list(FLIGHT_CSV_COLUMNS)
    assert len(lines) > 1000


def test_validate_refuses_a_bad_setting(mission_file, tmp_path, capsys):
    with pytest.raises(SystemExit) as exited:  # out of its range as it is parsed
        _cli("validate", str(mission_file), "--scenario", "missions/paper.yaml",
             "--wind-speed", "99", "--out", str(tmp_path))  # fmt: skip
    assert exited.value.code == 2
    assert "argument --wind-speed: expected 0 to 40, found '99'" in capsys.readouterr().err
    assert not (tmp_path / "validation.json").exists()


def test_a_mission_into_the_terrain_ends_as_a_crash_not_a_completion(tmp_path, capsys):
    """Waypoints below the ground, from a start 150 m above it: the flight stops where it
    meets the terrain, and the report says so (it used to fly on and say 'completed')."""
    data = paper_data()
    scenario = parse_scenario(data)
    terrain = Terrain.of(scenario)
    start_m = float(terrain(0.0, 0.0)) + 150.0
    data["start"][2] = start_m / scenario.scale
    low = tmp_path / "low.yaml"
    low.write_text(yaml.safe_dump(data))
    scenario = load_scenario(low)
    points = paper_zigzag_m(scenario).copy()
    points[0, 2] = start_m
    points[1:, 2] = terrain(points[1:, 0], points[1:, 1]) - 400.0  # underground
    mission = tmp_path / "into-the-ground.plan"
    write_mission(build_mission_from(scenario, points), mission)
    out = tmp_path / "out"
    code = _cli("validate", str(mission), "--scenario", str(low), "--out", str(out))
    assert code == 1
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("FAIL: crashed (terrain) at "), last
    report = json.loads((out / "validation.json").read_text())
    assert report["completed"] is False and report["passed"] is False
    crash = report["crash"]
    assert crash["what"] == "terrain"
    # JSBSim's ground is the terrain: the gear (a metre below the reference point) met it.
    assert crash["position_m"][2] <= crash["terrain_m"] + 1.0
    assert 0 < crash["time_s"] <= report["sim_time_s"]
    assert any(f.startswith("crashed (terrain) at ") for f in report["failures"])
    assert report["waypoints_reached"] < report["waypoints_total"]


def test_a_vehicle_the_airframe_cannot_fly_is_refused_before_planning(tmp_path):
    """A 25 m/s UAV on the c172p: refused with exit 2, naming the field and the measured
    limit, before anything is planned or written (it used to sink to JSBSim's sea-level
    ground and report a completed flight)."""
    import subprocess
    import sys

    measured = trim_range("c172p", 1500.0)
    assert measured is not None and measured.holds(45.0) and not measured.holds(25.0)
    assert 20.0 < measured.low_m_s < 45.0 < measured.high_m_s < 100.0
    data = paper_data()
    data["vehicle"]["cruise_speed_m_s"] = 25.0
    slow = tmp_path / "slow.yaml"
    slow.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "run", str(slow), "--out", str(out),
         "--quiet"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert f"{slow}: vehicle.cruise_speed_m_s: 25 m/s is outside what the c172p" in proc.stderr
    assert f"{measured.low_m_s:.1f} to {measured.high_m_s:.1f} m/s" in proc.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    ("previous", "velocity", "pitch_deg", "yaw_deg", "expected"),
    [
        ((10.0, 0.0, 0.0), (11.0, 0.0, 0.0), 0.0, 0.0, 2.0),  # speeding up northbound
        ((0.0, 10.0, 0.0), (3.0, 9.0, 0.0), 0.0, 90.0, -2.0),  # eastbound, slowing
        ((0.0, 0.0, 0.0), (0.0, 0.0, -1.0), 30.0, 0.0, 1.0),  # climbing faster, nose up
        ((0.0, 0.0, 0.0), (1.0, 1.0, 0.0), 0.0, 45.0, 2.0 * math.sqrt(2.0)),
    ],
)
def test_acceleration_along_the_flight_path(previous, velocity, pitch_deg, yaw_deg, expected):
    """North-east-down velocities half a second apart, resolved along heading and pitch."""
    s = AircraftState(*[0.0] * len(AircraftState._fields))._replace(
        pitch_rad=math.radians(pitch_deg), yaw_rad=math.radians(yaw_deg)
    )
    assert acceleration_along(previous, velocity, s, 0.5) == pytest.approx(expected)

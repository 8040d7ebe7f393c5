"""The UAV airframes of this repository (flightsim/models): written from their design sheet,
loaded and trimmed by JSBSim across their class, holding the class's climb, dive and bank,
chosen by `aircraft: auto` for UAV vehicles, and flown (real JSBSim)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from flightsim.airframes import AEROSONDE, AIRFRAMES, C172P, J3CUB, SPRINTER, TRAINER, airframe_for
from flightsim.envelope import trim_range, trims
from flightsim.fly import Flight
from flightsim.models import AIRCRAFT_DIR
from flightsim.models.design import DESIGNS, files
from flightsim.report import reference_path
from flightsim.route import route_from_mission
from flightsim.score import score
from flightsim.settings import SimulationSpec
from mission_planner.mission.builder import build_mission_from
from mission_planner.world.scenario_file import load_scenario, parse_scenario

from helpers import MISSIONS, paper_data

# The class each airframe is for (docs/flightsim.md, "The UAV airframes"): cruise speeds at
# both ends and between, and the climb, dive and level-turn bank asked of UAVs of it (the
# issue's 6-9 deg climbs, 7-8 deg dives; the autopilot's default 45 deg bank limit).
CLASSES = {
    "trainer": (16.0, 22.0, 28.0),
    "aerosonde": (25.0, 28.0, 30.0),
    "sprinter": (30.0, 38.0, 45.0),
}
CLIMB_DEG, DIVE_DEG, BANK_DEG = 6.0, 7.0, 45.0
ALTITUDES_M = (100.0, 2000.0)


def uav(speed: float, climb: float, dive: float, bank: float, aircraft: str = "auto"):
    data = paper_data()
    data["vehicle"].update(
        cruise_speed_m_s=speed, max_climb_deg=climb, max_dive_deg=dive, max_bank_deg=bank
    )
    data["simulation"]["aircraft"] = aircraft
    return parse_scenario(data, source="uav.yaml")


def test_the_model_files_are_what_the_design_sheet_writes():
    for design in DESIGNS:
        for relative, text in files(design).items():
            assert (AIRCRAFT_DIR / relative).read_text() == text, (
                f"{relative} is stale: python -m flightsim.models.design"
            )


def test_the_uav_airframes_come_first_slow_to_fast_and_are_the_designs():
    models = [a.model for a in AIRFRAMES]
    assert models == ["trainer", "aerosonde", "sprinter", "c172p", "J3Cub"]
    assert [d.name for d in DESIGNS] == models[:3]


@pytest.mark.slow
@pytest.mark.parametrize("model", CLASSES)
def test_each_uav_airframe_trims_and_holds_its_class(model: str):
    """Straight and level at each of its class's speeds; there a 6 deg climb at full
    throttle at most, a 7 deg dive at idle at least, a 45 deg level turn, at 100 and
    2000 m AMSL (JSBSim's trim, each asked once)."""
    for altitude in ALTITUDES_M:
        measured = trim_range(model, altitude)
        assert measured is not None
        for speed in CLASSES[model]:
            assert measured.holds(speed), (model, altitude, speed)
            assert trims(model, altitude, speed, gamma_deg=CLIMB_DEG), (model, altitude, speed)
            assert trims(model, altitude, speed, gamma_deg=-DIVE_DEG), (model, altitude, speed)
            assert trims(model, altitude, speed, bank_deg=BANK_DEG), (model, altitude, speed)


@pytest.mark.slow
def test_auto_picks_a_uav_airframe_for_each_uav_class_and_the_light_aircraft_stay_named():
    assert airframe_for(uav(20, 8, 7, 35), "auto") is TRAINER
    assert airframe_for(uav(25, 9, 7, 30), "auto") is TRAINER
    assert airframe_for(uav(35, 8, 8, 40), "auto") is SPRINTER  # the trainer's climb ends
    assert airframe_for(uav(28, 7, 7, 35, "aerosonde"), "aerosonde") is AEROSONDE
    paper = load_scenario(MISSIONS / "paper.yaml")
    assert airframe_for(paper, "c172p") is C172P
    assert airframe_for(uav(25, 3, 3, 30, "J3Cub"), "J3Cub") is J3CUB


@pytest.mark.slow
@pytest.mark.parametrize(
    ("model", "speed"), [("trainer", 20.0), ("aerosonde", 28.0), ("sprinter", 40.0)]
)
def test_a_short_flight_on_each_uav_airframe_tracks(model: str, speed: float):
    """Four waypoints of the paper's zig-zag over its terrain (1.5 km legs, a 2.4 deg
    descent and a 2 deg climb, two corners), flown airborne on the airframe's gains."""
    scenario = uav(speed, 8.0, 7.0, 35.0, model)
    airframe = airframe_for(scenario, model)
    points = np.array([(0, 0, 30), (3, 26, 29), (2, 50, 28), (14, 74, 29)], float) * 50.0
    route = route_from_mission(build_mission_from(scenario, points), scenario)
    flight = Flight(
        route,
        scenario,
        SimulationSpec(aircraft=model),
        tecs_gains=airframe.tecs_gains,
        attitude_gains=airframe.attitude_gains,
        l1_gains=airframe.l1_gains,
    )
    while not flight.done:
        flight.step()
    log = flight.log()
    report = score(log, reference_path(scenario, points), scenario)
    assert log.aircraft == model
    assert report.crash is None and report.completed
    assert report.cross_track.mean <= 5.0 and report.cross_track.max <= 30.0
    assert report.altitude_error_mean_m <= 10.0
    assert abs(np.median(log.airspeed_m_s) - speed) < 1.5


@pytest.mark.slow
def test_a_dive_no_airframe_holds_is_refused_by_run_naming_the_field(tmp_path):
    """25 m/s diving 25 deg: the steepest idle dive of any airframe at 25 m/s is the
    trainer's (about 20 deg at 100 m): exit 2 before planning, each airframe's limit
    named."""
    data = paper_data()
    data["vehicle"].update(cruise_speed_m_s=25.0, max_dive_deg=25.0, max_climb_deg=8.0)
    data["simulation"]["aircraft"] = "auto"
    steep = tmp_path / "steep.yaml"
    steep.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "run", str(steep), "--out", str(out),
         "--quiet"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert f"{steep}: vehicle.max_dive_deg: no airframe flies this vehicle" in proc.stderr
    for model in ("trainer", "aerosonde", "sprinter"):
        assert f"25 deg is more than the {model} can dive at 25 m/s" in proc.stderr or (
            f"25 m/s is outside what the {model}" in proc.stderr
        )
    assert "Traceback" not in proc.stderr
    assert not out.exists()

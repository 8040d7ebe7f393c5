"""The airframe chosen for the vehicle, and the envelope it is held to (real JSBSim)."""

from __future__ import annotations

import subprocess
import sys
import typing

import numpy as np
import pytest
import yaml

from flightsim.airframes import AIRFRAMES, C172P, J3CUB, SPRINTER, airframe_for
from flightsim.envelope import max_climb_deg, max_dive_deg, trim_range, trims
from flightsim.fly import Flight
from flightsim.report import reference_path
from flightsim.route import route_from_mission
from flightsim.score import score
from flightsim.settings import SimulationSpec
from mission_planner.cli import exit_code
from mission_planner.errors import ScenarioError
from mission_planner.mission.builder import build_mission_from
from mission_planner.world.scenario_file import load_scenario, parse_scenario

from helpers import paper_data

pytestmark = pytest.mark.slow


def slow_paper(*, aircraft: str = "auto", **vehicle: float) -> typing.Any:
    """The paper scenario for a 25 m/s UAV (dive 3 deg: the J3Cub's idle holds 3.5)."""
    data = paper_data()
    data["vehicle"].update({"cruise_speed_m_s": 25.0, "max_dive_deg": 3.0, **vehicle})
    data["simulation"]["aircraft"] = aircraft
    return parse_scenario(data, source="slow.yaml")


def test_the_table_is_what_the_scenario_schema_accepts():
    from mission_planner.world.sections import SimulationSpec as Schema

    names = typing.get_args(Schema.model_fields["aircraft"].annotation)
    assert names == ("auto", *(a.model for a in AIRFRAMES))
    assert Schema().aircraft == "auto"


def test_the_paper_vehicle_gets_the_sprinter_under_auto_and_its_mission_names_the_c172p():
    """UAV airframes first: the paper's 45 m/s vehicle is the sprinter's class; the bundled
    45 m/s missions name the c172p their documented figures were flown on."""
    paper = load_scenario("missions/paper.yaml")
    assert paper.simulation.aircraft == "c172p"
    assert airframe_for(paper, "auto") is SPRINTER
    assert airframe_for(paper, "c172p") is C172P


def test_the_j3cub_named_flies_a_25_m_s_uav_over_the_paper_terrain():
    """Four waypoints of the paper's zig-zag over its terrain (1.5 km legs, a 2.4 deg descent
    and a 2 deg climb), flown on the J3Cub named ("auto" gives the trainer, first)."""
    scenario = slow_paper(aircraft="J3Cub")
    airframe = airframe_for(scenario, "J3Cub")
    assert airframe is J3CUB
    points = np.array([(0, 0, 30), (3, 26, 29), (2, 50, 28), (14, 74, 29)], float) * 50.0
    route = route_from_mission(build_mission_from(scenario, points), scenario)
    spec = SimulationSpec(aircraft=airframe.model)
    flight = Flight(
        route,
        scenario,
        spec,
        tecs_gains=airframe.tecs_gains,
        attitude_gains=airframe.attitude_gains,
        l1_gains=airframe.l1_gains,
    )
    while not flight.done:
        flight.step()
    log = flight.log()
    report = score(log, reference_path(scenario, points), scenario)
    assert log.aircraft == "J3Cub"
    assert report.crash is None and report.completed
    assert report.altitude_error_mean_m <= 10.0
    assert report.cross_track.mean <= 5.0
    assert report.min_agl_m >= scenario.vehicle.min_agl_m
    assert abs(np.median(log.airspeed_m_s) - 25.0) < 1.0


def test_a_climb_the_airframe_cannot_hold_is_refused_naming_the_field_and_its_limit():
    measured = max_climb_deg("J3Cub", 1500.0, 25.0)
    assert 3.0 < measured < 6.0  # 4.9 deg measured with JSBSim 1.3.3
    assert trims("J3Cub", 1500.0, 25.0, gamma_deg=measured)
    assert not trims("J3Cub", 1500.0, 25.0, gamma_deg=measured + 0.5)
    with pytest.raises(ScenarioError) as refused:
        airframe_for(slow_paper(max_climb_deg=8.0), "J3Cub")
    assert exit_code(refused.value) == 2
    assert refused.value.field == "vehicle.max_climb_deg"
    assert str(refused.value).startswith(
        "slow.yaml: vehicle.max_climb_deg: 8 deg is more than the J3Cub can climb at 25 m/s "
        f"at 1500 m AMSL: {measured:.1f} deg at full throttle"
    )


def test_a_dive_steeper_than_idle_holds_is_refused():
    measured = max_dive_deg("J3Cub", 1500.0, 25.0)
    assert 2.0 < measured < 6.0  # 3.5 deg: the Cub's idle still pulls
    with pytest.raises(ScenarioError) as refused:
        airframe_for(slow_paper(max_dive_deg=6.0), "J3Cub")  # the paper's 6 deg
    assert refused.value.field == "vehicle.max_dive_deg"
    assert f"can dive at 25 m/s at 1500 m AMSL without gaining speed: {measured:.1f}" in str(
        refused.value
    )


def test_a_bank_beyond_a_level_turn_is_refused():
    with pytest.raises(ScenarioError) as refused:
        airframe_for(slow_paper(), "J3Cub", autopilot_bank_deg=60.0)
    assert refused.value.field == "simulation.max_bank_deg"
    assert "60 deg is more than the J3Cub can bank in a level turn at 25 m/s" in str(refused.value)


def test_a_speed_no_airframe_flies_is_refused_by_run_before_planning(tmp_path):
    data = paper_data()
    data["vehicle"]["cruise_speed_m_s"] = 8.0
    data["simulation"]["aircraft"] = "auto"
    crawl = tmp_path / "crawl.yaml"
    crawl.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "run", str(crawl), "--out", str(out),
         "--quiet"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert f"{crawl}: vehicle.cruise_speed_m_s: no airframe flies this vehicle" in proc.stderr
    for model in (a.model for a in AIRFRAMES):
        measured = trim_range(model, 1500.0)
        assert measured is not None and not measured.holds(8.0)
        assert (
            f"8 m/s is outside what the {model} can fly straight and level at 1500 m AMSL: "
            f"{measured.low_m_s:.1f} to {measured.high_m_s:.1f} m/s"
        ) in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()

"""The take-off in the scenario's expected wind: the runway chosen into it, the climb's
track and gradient over the ground as each firmware flies them (ArduPlane drifts on its
held heading, PX4 crabs along its line), checked from calm to the expected wind, flown so
by the ArduPlane model, and a take-off roll that leaves the runway failing validation."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from flightsim.airframes import C172P, TRAINER
from flightsim.runway import (
    MAX_CROSSWIND_M_S,
    STEP_M_S,
    CrosswindRefused,
    crosswind_limit_m_s,
    roll_excursion_m,
)
from flightsim.validate import validate
from mission_planner.cli import main
from mission_planner.cli.plan import checked_document
from mission_planner.errors import ScenarioError
from mission_planner.mission.builder import build_mission
from mission_planner.path.climb import check_takeoff, plan_takeoff
from mission_planner.path.takeoff import COURSE_ERROR_DEG, climb_directions_deg, plan_climb_out
from mission_planner.path.wind import CALM_M_S, climb_track, takeoff_wind
from mission_planner.planning.planner import PlanResult, plan
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario, parse_scenario

from helpers import MISSIONS


@pytest.fixture(scope="module")
def trainer() -> Scenario:
    return load_scenario(MISSIONS / "uav-trainer.yaml")


@pytest.fixture(scope="module")
def trainer_plan(trainer: Scenario) -> PlanResult:
    return plan(trainer)


def _with(
    scenario: Scenario, *, wind: tuple[float, float] = (0.0, 0.0), **mission: Any
) -> Scenario:
    data = scenario.model_dump(mode="json")
    data["simulation"].update(wind_speed_m_s=wind[0], wind_from_deg=wind[1])
    data["mission"].update(mission)
    return parse_scenario(data, source="wind.yaml")


def _ground_track(scenario: Scenario, heading_deg: float, climb_deg: float) -> tuple[float, float]:
    """(course, gradient) over the ground of a climb holding `heading_deg` through the air,
    by adding the velocities: the reference the model's formula is held to."""
    v = scenario.vehicle.cruise_speed_m_s
    gamma = math.radians(climb_deg)
    h = math.radians(heading_deg)
    air = np.array([math.sin(h), math.cos(h)]) * v * math.cos(gamma)
    w = takeoff_wind(scenario)
    ground = air + np.array([w.east_m_s, w.north_m_s])
    course = math.degrees(math.atan2(ground[0], ground[1])) % 360.0
    return course, math.degrees(math.atan2(v * math.sin(gamma), float(np.hypot(*ground))))


@pytest.mark.parametrize("heading", [0.0, 37.0, 90.0, 200.0, 315.0])
@pytest.mark.parametrize("wind", [(5.0, 270.0), (8.0, 10.0), (3.0, 135.0)])
def test_arduplane_climb_drifts_downwind_on_its_held_heading(
    trainer: Scenario, heading: float, wind: tuple[float, float]
) -> None:
    scenario = _with(trainer, wind=wind)
    track = climb_track(scenario, heading, 8.0)
    course, gradient = _ground_track(scenario, heading, 8.0)
    assert track.course_deg == pytest.approx(course, abs=1e-9)
    assert track.drift_deg == pytest.approx((course - heading + 180.0) % 360.0 - 180.0, abs=1e-9)
    # the shallower of calm air's gradient and the wind's: a headwind is not relied on
    assert track.ground_climb_deg == pytest.approx(min(8.0, gradient), abs=1e-9)
    # downwind: the track moves the way the wind blows across the runway
    _, cross = takeoff_wind(scenario).components(heading)
    assert math.copysign(1.0, -track.drift_deg) == math.copysign(1.0, cross)


def test_px4_climb_keeps_its_line_and_pays_for_the_crosswind(trainer: Scenario) -> None:
    scenario = _with(trainer, wind=(6.0, 300.0), firmware="px4")
    for heading in (0.0, 120.0, 300.0):
        track = climb_track(scenario, heading, 8.0)
        assert track.drift_deg == 0.0 and track.course_deg == heading
        head, cross = takeoff_wind(scenario).components(heading)
        along = 20.0 * math.cos(math.radians(8.0))
        ground = math.sqrt(along**2 - cross**2) - head
        expected = math.degrees(math.atan2(20.0 * math.sin(math.radians(8.0)), ground))
        assert track.ground_climb_deg == pytest.approx(min(8.0, expected), abs=1e-9)


def test_a_headwind_the_vehicle_cannot_climb_out_against_is_refused(trainer: Scenario) -> None:
    scenario = _with(trainer, wind=(25.0, 0.0))
    with pytest.raises(ScenarioError) as caught:
        climb_track(scenario, 0.0, 8.0)
    assert caught.value.field == "simulation.wind_speed_m_s"
    assert "25.0 m/s headwind" in str(caught.value)


@pytest.mark.parametrize("wind_from", [0.0, 90.0, 200.0, 270.0])
@pytest.mark.slow
def test_the_runway_is_the_one_nearest_into_the_wind_that_clears(
    trainer: Scenario, trainer_plan: PlanResult, wind_from: float
) -> None:
    """Whatever the planner chose, no runway heading nearer into the wind (5 degree steps,
    given to the planner as the scenario's runway) has a take-off of the same kind that
    passes its check: no spiral climb, where it chose one; no straight climb-out, where it
    chose that. And it does not take off downwind where its straight climb-out need not."""
    scenario = _with(trainer, wind=(5.0, wind_from))
    chosen = plan_takeoff(scenario, trainer_plan.waypoints_enu_m)
    assert chosen is not None and check_takeoff(chosen, scenario).passed
    assert f"wind from {wind_from:03.0f}°" in chosen.note
    wind = takeoff_wind(scenario)
    off = wind.off_wind_deg(chosen.heading_deg)
    nearer = [h for h in np.arange(0.0, 360.0, 5.0) if wind.off_wind_deg(float(h)) < off - 1e-9]
    for heading in nearer:
        given = _with(trainer, wind=(5.0, wind_from), takeoff={"heading_deg": float(heading)})
        climb_out = plan_takeoff(given, trainer_plan.waypoints_enu_m)
        assert climb_out is not None
        if chosen.spiral is not None:
            assert climb_out.spiral is None, heading
        else:
            assert not check_takeoff(climb_out, given).passed, heading
    if chosen.spiral is not None and wind.components(chosen.heading_deg)[0] < 0:
        straight = plan_climb_out(scenario, trainer_plan.waypoints_enu_m)
        assert straight is not None
        assert not check_takeoff(straight, scenario).passed


@pytest.mark.slow
def test_a_wind_below_calm_chooses_nothing(trainer: Scenario, trainer_plan: PlanResult) -> None:
    """A wind lighter than calm from straight behind the calm air's runway does not turn
    the runway round into it."""
    calm = plan_takeoff(trainer, trainer_plan.waypoints_enu_m)
    assert calm is not None
    behind = (calm.heading_deg + 180.0) % 360.0
    light = plan_takeoff(
        _with(trainer, wind=(CALM_M_S * 0.9, behind)), trainer_plan.waypoints_enu_m
    )
    assert light is not None
    assert takeoff_wind(_with(trainer, wind=(0.1, behind))).off_wind_deg(light.heading_deg) > 150
    assert "wind" not in light.note


def test_a_tailwind_flattens_the_climb_the_check_flies(
    trainer: Scenario, trainer_plan: PlanResult
) -> None:
    """On a given runway a tailwind lengthens the straight climb to the same height by the
    ratio of the gradients; the check's tracks cover calm air to the expected wind."""
    given = dict(takeoff={"heading_deg": 215.0, "max_straight_climb_m": 20_000.0})
    calm = plan_takeoff(_with(trainer, **given), trainer_plan.waypoints_enu_m)
    tail = plan_takeoff(_with(trainer, wind=(5.0, 35.0), **given), trainer_plan.waypoints_enu_m)
    assert calm is not None and tail is not None
    assert calm.spiral is None and tail.spiral is None
    _, gradient = _ground_track(_with(trainer, wind=(5.0, 35.0)), 215.0, 8.0)
    ratio = math.tan(math.radians(8.0)) / math.tan(math.radians(gradient))
    assert tail.takeoff_length_m == pytest.approx(calm.takeoff_length_m * ratio, rel=1e-6)
    assert tail.ground_climb_deg == pytest.approx(gradient)
    assert f"{gradient:.2f}° over the ground" in tail.describe()


def test_the_check_covers_calm_air_to_the_expected_wind(trainer: Scenario) -> None:
    scenario = _with(trainer, wind=(6.0, 305.0))
    track = climb_track(scenario, 215.0, 8.0)
    directions = climb_directions_deg(scenario, 215.0, 8.0)
    expected = {track.course_deg + o for o in (0.0, -COURSE_ERROR_DEG, COURSE_ERROR_DEG)}
    expected |= {215.0 + o for o in (-COURSE_ERROR_DEG, COURSE_ERROR_DEG)}
    assert sorted(directions) == pytest.approx(sorted(expected))
    calm = climb_directions_deg(trainer, 215.0, 8.0)
    assert sorted(calm) == pytest.approx(sorted(215.0 + o for o in (0.0, -0.55, 0.55)))


def _fly(scenario: Scenario, **options: Any) -> Any:
    """Planned (the take-off for this scenario's wind), exported and flown in its wind."""
    document, *_ = checked_document(plan(scenario))
    mission = build_mission(document)
    return validate(mission, scenario, scenario.simulation, plan=document, **options)


@pytest.mark.slow
def test_the_arduplane_model_drifts_as_the_check_expects(trainer: Scenario) -> None:
    """Flown in JSBSim in a 3 m/s crosswind on a given runway, the climb's track over the
    ground (from lift-off to the take-off height) lies downwind of the runway, within the
    band the check flies (calm air's heading to the expected wind's drift, the course
    error either side), and the take-off phase is scored against the drifted reference."""
    scenario = _with(trainer, wind=(3.0, 305.0), takeoff={"heading_deg": 215.0})
    v = _fly(scenario)
    log = v.log
    phase = log.phase_index
    pos = log.position_m
    takeoff = np.flatnonzero(phase == 0)
    climb = pos[takeoff]
    height = climb[:, 2] - climb[0, 2]
    window = (height > 10.0) & (height < 60.0)
    assert window.sum() > 10
    d = climb[window][-1, :2] - climb[window][0, :2]
    course = math.degrees(math.atan2(d[0], d[1])) % 360.0
    drift = climb_track(scenario, 215.0, 8.0).drift_deg
    assert drift < -5.0  # a crosswind from the right drifts it left
    lo, hi = 215.0 + drift - COURSE_ERROR_DEG - 2.0, 215.0 + COURSE_ERROR_DEG
    assert lo <= course <= hi, (course, drift)
    assert v.report.runway_excursion_m is not None
    assert v.report.passed, v.report.failures


@pytest.mark.slow
def test_a_take_off_roll_that_leaves_the_runway_fails(trainer: Scenario) -> None:
    """Flown (as a Monte-Carlo flight flies its drawn wind, not refused) in a crosswind the
    trainer cannot hold a 2 m strip in, the flight fails naming the excursion and the
    field; on a 60 m runway the same wind is within the measured limit and the roll too."""
    wind = (5.0, 305.0)
    narrow = _with(trainer, wind=wind, takeoff={"heading_deg": 215.0, "runway_width_m": 2})
    v = _fly(narrow, refuse_crosswind=False)
    excursion = v.report.runway_excursion_m
    assert excursion is not None and excursion > 1.0
    assert any(
        "left the runway" in f and "mission.takeoff.runway_width_m" in f for f in v.report.failures
    )
    wide = _with(trainer, wind=wind, takeoff={"heading_deg": 215.0, "runway_width_m": 60})
    w = _fly(wide)
    assert w.report.runway_excursion_m is not None and w.report.runway_excursion_m < 30.0
    assert not any("left the runway" in f for f in w.report.failures)


@pytest.mark.slow
def test_a_crosswind_beyond_the_measured_limit_is_refused(trainer: Scenario) -> None:
    limit = crosswind_limit_m_s("trainer")
    wind = (limit + 1.5, 305.0)  # straight across the 215 degree runway, from the right
    given = _with(trainer, wind=wind, takeoff={"heading_deg": 215.0})
    with pytest.raises(CrosswindRefused) as caught:
        _fly(given)
    assert caught.value.field == "simulation.wind_speed_m_s"
    assert f"the trainer holds a 18 m runway in: {limit:g} m/s" in str(caught.value)


@pytest.mark.slow
def test_the_measured_crosswind_limit_is_what_its_roll_holds() -> None:
    """At the limit the roll stays within the half-width from either side; a step more
    takes it off on one side (or the limit is the largest measured); a wider runway never
    lowers it; the c172p holds the 18 m runway in 8 m/s, as the real one's demonstrated
    15 kt says it should (the steering as ArduPlane's: 1 / ground speed, the rudder too)."""
    for airframe in (TRAINER, C172P):
        limit = crosswind_limit_m_s(airframe.model)
        for side in (1.0, -1.0):
            assert roll_excursion_m(airframe, side * limit, 18.0) <= 9.0
        if limit < MAX_CROSSWIND_M_S:
            beyond = limit + STEP_M_S
            assert max(roll_excursion_m(airframe, s * beyond, 18.0) for s in (1, -1)) > 9.0
        assert crosswind_limit_m_s(airframe.model, 40.0) >= limit
    assert max(roll_excursion_m(C172P, s * 8.0, 18.0) for s in (1, -1)) < 9.0


@pytest.mark.parametrize("field", ["runway_width_m", "max_crosswind_m_s"])
@pytest.mark.parametrize("bad", [0, -3, float("nan"), "wide", 1e6, True])
def test_runway_width_and_crosswind_limit_are_validated(
    trainer: Scenario, field: str, bad: Any
) -> None:
    data = trainer.model_dump(mode="json")
    data["mission"]["takeoff"] = {field: bad}
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(data, source="w.yaml")
    assert caught.value.field == f"mission.takeoff.{field}"


@pytest.mark.slow
def test_a_crosswind_limit_keeps_the_chosen_runway_within_it(
    trainer: Scenario, trainer_plan: PlanResult
) -> None:
    """With mission.takeoff.max_crosswind_m_s the runway the planner chooses keeps the
    expected wind's crosswind within it (a check entry says so); a runway the scenario
    gives beyond it fails that check."""
    limited = _with(trainer, wind=(6.0, 90.0), takeoff={"max_crosswind_m_s": 3.0})
    chosen = plan_takeoff(limited, trainer_plan.waypoints_enu_m)
    assert chosen is not None
    _, cross = takeoff_wind(limited).components(chosen.heading_deg)
    assert abs(cross) <= 3.0
    report = check_takeoff(chosen, limited)
    entry = next(e for e in report.entries if e.quantity == "takeoff_crosswind")
    assert entry.passed and entry.value == pytest.approx(abs(cross)) and entry.limit == 3.0
    across = _with(
        trainer, wind=(6.0, 90.0), takeoff={"max_crosswind_m_s": 3.0, "heading_deg": 0.0}
    )
    given = plan_takeoff(across, trainer_plan.waypoints_enu_m)
    assert given is not None
    failed = {e.quantity for e in check_takeoff(given, across).failures}
    assert "takeoff_crosswind" in failed


@pytest.mark.slow
def test_run_refuses_a_given_runway_across_the_wind_before_planning(
    trainer: Scenario, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`uavplan run` with the scenario's runway straight across a wind beyond the
    airframe's measured limit: exit 2 naming the field and the figure, nothing written;
    (the run into the same wind with the runway left to the planner: the tests above)."""
    limit = crosswind_limit_m_s("trainer")
    data = trainer.model_dump(mode="json")
    data["simulation"].update(wind_speed_m_s=limit + 2.0, wind_from_deg=305.0)
    data["mission"]["takeoff"] = {"heading_deg": 215.0}
    path = tmp_path / "across.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "simulation.wind_speed_m_s" in err and f"{limit:g} m/s, measured in JSBSim" in err
    assert not out.exists() or not any(out.iterdir())

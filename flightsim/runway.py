"""The crosswind an airframe's take-off roll holds the runway in, measured in JSBSim.

Each airframe is rolled from rest to lift-off on a level runway at sea level, by the same
take-off the validation flies (`flightsim.auto`: ArduPlane's ground steering, full
throttle, rotation), in a steady crosswind from either side, one `STEP_M_S` stronger at a
time from calm: its limit is the strongest crosswind in which the roll stays within the
runway's half-width of the centre line on both sides (`score.runway_excursion_m`, the
figure the validation fails a flight on), before the first that does not. Validation
refuses a take-off in a stronger crosswind (exit 2, naming the figure) rather than fly it
off the runway; the Monte-Carlo flights fly theirs, and fail on the excursion.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from flightsim.airframes import AIRFRAMES, Airframe, named_airframe
from flightsim.auto import AutoFlight
from flightsim.score import runway_excursion_m
from mission_planner.errors import ScenarioError
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.model import Mission
from mission_planner.path.wind import takeoff_wind
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import parse_scenario
from mission_planner.world.sections import RUNWAY_WIDTH_DEFAULT_M, SimulationSpec

STEP_M_S = 1.0
MAX_CROSSWIND_M_S = 15.0  # the strongest measured
ROLL_LIMIT_S = 90.0  # a roll still on the ground after this has failed
ROLL_LIFTED_M = 3.0  # clear of the ground by this much: the roll is over


def _runway(airframe: Airframe, crosswind_m_s: float, width_m: float) -> Scenario:
    """A level runway heading north at sea level, the wind from the east (a negative
    crosswind from the west), the vehicle at the airframe's middle class speed."""
    speeds = airframe.class_speeds_m_s
    speed = speeds[len(speeds) // 2]
    data = {
        "name": f"{airframe.model} crosswind roll",
        "frame": {"home": {"latitude_deg": 0.0, "longitude_deg": 0.0, "altitude_m": 0.0},
                  "metres_per_unit": 1},
        "start": [0, 3000, 150], "goal": [0, 6000, 150], "threats": [],
        "vehicle": {"cruise_speed_m_s": speed, "max_bank_deg": 30, "max_turn_deg": 60,
                    "max_climb_deg": 5, "max_dive_deg": 5, "min_agl_m": 50,
                    "max_altitude_m": 3000},
        "weights": {"length": 0.5, "height": 0.3, "threat": 0.2},
        "planner": {"waypoints": 2, "population": 10, "generations": 1, "F": 0.5, "CR": 0.9,
                    "seed": 1, "lateral_range": 10},
        "mission": {"takeoff": {"heading_deg": 0, "runway_width_m": width_m,
                                "max_straight_climb_m": 5000}, "fence": False},
        "simulation": {"aircraft": airframe.model, "wind_speed_m_s": abs(crosswind_m_s),
                       "wind_from_deg": 90 if crosswind_m_s >= 0 else 270},
    }  # fmt: skip
    return parse_scenario(data, source=f"<{airframe.model} runway>")


def roll_excursion_m(airframe: Airframe, crosswind_m_s: float, width_m: float) -> float:
    """How far off the centre line the take-off roll goes in `crosswind_m_s` from the
    right (negative: from the left) before it leaves the ground; inf when it never does."""
    scenario = _runway(airframe, crosswind_m_s, width_m)
    waypoints = np.array([[0.0, 3000.0, 150.0], [0.0, 4500.0, 150.0], [0.0, 6000.0, 150.0]])
    mission: Mission = build_mission_from(scenario, waypoints)
    flight = AutoFlight(mission, scenario, scenario.simulation, runway_heading_deg=0.0,
                        airframe=airframe)  # fmt: skip
    start = flight.aircraft.height_above_ground_m()
    while flight.aircraft.height_above_ground_m() < start + ROLL_LIFTED_M:
        if flight.done or flight.time_s > ROLL_LIMIT_S:
            return math.inf
        flight.step()
    log = flight.log(wall_time_s=0.0)
    # the runway is level at sea level: the height above it is the altitude
    return runway_excursion_m(log.position_m, log.position_m[:, 2], 0.0)


@functools.lru_cache(maxsize=64)
def crosswind_limit_m_s(model: str, width_m: float = RUNWAY_WIDTH_DEFAULT_M) -> float:
    """The strongest crosswind, in STEP_M_S steps from calm, in which the roll of the
    airframe `model` (`airframes.AIRFRAMES`) stays on a runway `width_m` wide from either
    side (0: not even in calm air)."""
    airframe = named_airframe(model)
    assert airframe is not None, model
    limit = 0.0
    for k in range(int(MAX_CROSSWIND_M_S / STEP_M_S) + 1):
        wind = k * STEP_M_S
        if any(roll_excursion_m(airframe, side * wind, width_m) > width_m / 2 for side in (1, -1)):
            return limit
        limit = wind
    return limit


class CrosswindRefused(ScenarioError):
    """A take-off refused for a crosswind beyond the airframe's measured limit."""


def refuse_crosswind(
    scenario: Scenario, spec: SimulationSpec, airframe: Airframe, heading_deg: float
) -> None:
    """Raise ScenarioError (exit 2) when the flight's steady wind blows across the runway
    `heading_deg` more strongly than `airframe` holds a runway of the scenario's width in
    (a CrosswindRefused, exit 2 where it is the input's: `uavplan run` given the runway,
    `uavplan validate`; a failed run, exit 1, where the planner chose the runway)."""
    wind = takeoff_wind(scenario.model_copy(update={"simulation": spec}))
    if wind.calm:
        return
    _, cross = wind.components(heading_deg)
    width = scenario.mission.takeoff.runway_width_m
    limit = crosswind_limit_m_s(airframe.model, width)
    if abs(cross) <= limit:
        return
    raise CrosswindRefused(
        f"a {abs(cross):.1f} m/s crosswind on the runway heading {heading_deg:03.0f} deg "
        f"(the {wind.speed_m_s:g} m/s wind from {wind.from_deg:03.0f} deg) is more than the "
        f"{airframe.model} holds a {width:g} m runway in: {limit:g} m/s, measured in JSBSim "
        "(uavplan airframes): a runway nearer into the wind (mission.takeoff.heading_deg, or "
        "the wind the plan is made for, simulation.wind_speed_m_s and wind_from_deg), or a "
        "wider one (mission.takeoff.runway_width_m)",
        path=scenario.source or "<scenario>",
        field="simulation.wind_speed_m_s",
    )


def crosswind_table(width_m: float = RUNWAY_WIDTH_DEFAULT_M) -> str:
    """Each airframe's measured crosswind limit on a runway `width_m` wide and its roll's
    excursion from the centre line in 0 to 8 m/s from the right and the left, as the
    Markdown table docs/flightsim.md holds."""
    winds = (0.0, 2.0, 4.0, 6.0, 8.0)
    rows = [
        f"| airframe | crosswind limit m/s ({width_m:g} m runway) | "
        + " | ".join(f"roll excursion m, {w:g} m/s R / L" for w in winds)
        + " |",
        "| --- | --- |" + " --- |" * len(winds),
    ]
    for airframe in AIRFRAMES:
        cells = []
        for w in winds:
            sides = (1.0, -1.0) if w else (1.0,)
            excursions = [roll_excursion_m(airframe, side * w, width_m) for side in sides]
            cells.append(
                " / ".join("never off" if math.isinf(e) else f"{e:.1f}" for e in excursions)
            )
        limit = crosswind_limit_m_s(airframe.model, width_m)
        rows.append(f"| {airframe.model} | {limit:g} | " + " | ".join(cells) + " |")
    return "\n".join(rows)

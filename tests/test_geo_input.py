"""Geographic scenario input: latitude/longitude start, goal and threats become the
local map units every stage speaks; agl_m over the terrain; mixing kinds is refused."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest

from mission_planner.errors import ScenarioError
from mission_planner.world.scenario_file import parse_scenario
from mission_planner.world.terrain import Terrain

HOME = {"latitude_deg": 47.3977, "longitude_deg": 8.5456, "altitude_m": 500.0}


def base(**over: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "geo",
        "frame": {"home": dict(HOME), "metres_per_unit": 50},
        "start": {"latitude_deg": 47.3980, "longitude_deg": 8.5460, "altitude_m": 1200.0},
        "goal": {"latitude_deg": 47.4400, "longitude_deg": 8.6000, "agl_m": 400.0},
        "terrain": {"peaks": [{"center": [40, 60], "height": 10, "spread": [8, 8]}]},
        "threats": [{"latitude_deg": 47.42, "longitude_deg": 8.57, "radius_m": 400.0, "level": 5}],
        "vehicle": {
            "cruise_speed_m_s": 45,
            "max_bank_deg": 30,
            "max_turn_deg": 60,
            "max_climb_deg": 4,
            "max_dive_deg": 6,
            "min_agl_m": 100,
            "max_altitude_m": 2500,
            "threat_margin_m": 100,
        },
        "weights": {"length": 0.5, "height": 0.3, "threat": 0.2},
        "planner": {"lateral_range": 40},
    }
    data.update(over)
    return data


def test_geographic_positions_become_map_units() -> None:
    scenario = parse_scenario(base())
    frame, s = scenario.frame.geo, scenario.scale
    start = frame.to_local([47.3980, 8.5460, 1200.0])
    assert np.allclose(np.asarray(scenario.start) * s, start, atol=1e-6)
    # round trip through geodetic: the goal is where it was given
    goal_geo = frame.to_geodetic(np.asarray(scenario.goal) * s)
    assert goal_geo[:2] == pytest.approx([47.44, 8.60], abs=1e-9)
    threat = scenario.threats[0]
    assert threat.radius * s == pytest.approx(400.0)
    centre = frame.to_geodetic([threat.center[0] * s, threat.center[1] * s, 0.0])
    assert centre[:2] == pytest.approx([47.42, 8.57], abs=1e-9)


def test_agl_is_above_the_terrain_there() -> None:
    scenario = parse_scenario(base())
    s = scenario.scale
    x, y, z = (c * s for c in scenario.goal)
    assert z - float(Terrain.of(scenario)(x, y)) == pytest.approx(400.0, abs=1e-6)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("goal", [10.0, 20.0, 30.0]),
        ("threats", [{"center": [5, 5], "radius": 2, "level": 3}]),
    ],
)
def test_mixing_kinds_is_refused_naming_the_field(field: str, value: Any) -> None:
    data = base(**{field: value})
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(data, source="s.yaml")
    expected = "goal" if field == "goal" else "threats[0]"
    assert caught.value.field == expected
    assert "one kind of position" in str(caught.value)


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"altitude_m": 900.0}, "goal", "exactly one of"),  # both altitude_m and agl_m
        ({"alt": 3}, "goal", "unknown field 'alt'"),
        ({"latitude_deg": 97.0}, "goal.latitude_deg", "latitude 97 is outside -90 to 90"),
    ],
)
def test_bad_geographic_positions_name_the_field(
    change: dict[str, Any], field: str, words: str
) -> None:
    data = base()
    data["goal"] = {**copy.deepcopy(data["goal"]), **change}
    with pytest.raises(ScenarioError, match=words) as caught:
        parse_scenario(data, source="s.yaml")
    assert caught.value.field == field


def test_map_unit_scenarios_are_untouched() -> None:
    data = base(
        start=[0, 0, 24],
        goal=[65, 100, 30],
        threats=[{"center": [10, 50], "radius": 5, "level": 2}],
    )
    scenario = parse_scenario(data)
    assert scenario.start == (0, 0, 24) and scenario.threats[0].center == (10, 50)

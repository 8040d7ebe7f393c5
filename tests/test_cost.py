"""Cost terms and constraints against values computed by hand."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mission_planner.planning.cost import CONSTRAINTS, Problem
from mission_planner.world.scenario_file import parse_scenario

from helpers import paper_data


def tiny(**changes: Any) -> Problem:
    """Flat ground, 10 m per map unit, one threat at (2, 1) units of radius 1.5, level 2."""
    data = paper_data()
    data.update(
        {
            "frame": {"home": {"latitude_deg": 47.0, "longitude_deg": 8.0}, "metres_per_unit": 10},
            "start": [0, 0, 3],
            "goal": [4, 3, 7],
            "terrain": {},
            "threats": [{"center": [2, 1], "radius": 1.5, "level": 2}],
            "vehicle": {
                "cruise_speed_m_s": 10,
                "max_bank_deg": 45,
                "max_turn_deg": 60,
                "max_climb_deg": 30,
                "max_dive_deg": 30,
                "min_agl_m": 20,
                "max_altitude_m": 100,
                "threat_margin_m": 0,
            },
        }
    )
    data["planner"]["lateral_range"] = 5
    data["planner"]["waypoints"] = 1
    for key, value in changes.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    return Problem.from_scenario(parse_scenario(data))


# (0,0,3) -> (4,0,3) -> (4,3,7) in map units; metres are ten times that.
PATH = np.array([[[0, 0, 30], [40, 0, 30], [40, 30, 70]]], dtype=float)


def test_length_and_height_terms_by_hand() -> None:
    terms = tiny().cost_terms(PATH)
    assert terms.length[0] == pytest.approx(4**2 + 5**2)  # l = 4 and 5 units
    assert terms.height[0] == pytest.approx((3 + 3) / 2 + (3 + 7) / 2)


def test_threat_term_by_hand() -> None:
    # Segment 1 passes 1 unit from the centre (inside the 1.5 radius): charged at its
    # points 0.1 ... 0.9, i.e. x = 0.4, 1.2, 2.0, 2.8, 3.6 on y = 0. Segment 2 stays 2
    # units away: not charged.
    d2 = [(x - 2) ** 2 + 1 for x in (0.4, 1.2, 2.0, 2.8, 3.6)]
    expected = 4 / 5 * 2 * sum(1 / d**2 for d in d2)
    assert expected == pytest.approx(3.0422614, rel=1e-6)
    assert tiny().cost_terms(PATH).threat[0] == pytest.approx(expected)


def test_threat_term_is_zero_outside_the_radius() -> None:
    far = tiny(threats=[{"center": [2, 1], "radius": 0.99, "level": 2}])
    assert far.cost_terms(PATH).threat[0] == 0.0


def test_weighted_cost_is_eq_1() -> None:
    problem = tiny()
    ev = problem.evaluate_points(PATH)
    terms = problem.cost_terms(PATH)
    expected = 0.5 * terms.length + 0.3 * terms.height + 0.2 * terms.threat
    assert ev.cost[0] == pytest.approx(expected[0])


def test_constraints_of_the_hand_path() -> None:
    v = tiny().constraint_violations(PATH)
    # 90 deg turn against a 60 deg limit.
    assert v["turn"][0] == pytest.approx(math.radians(30))
    # Leg 2 climbs 40 m over 30 m: atan(4/3) against 30 deg. The fillet at the corner
    # (R tan 45 deg = R before and after it) climbs R * 4/3 along an arc R pi/2 long.
    leg = math.atan2(40, 30) - math.radians(30)
    arc = math.atan2(4 / 3, math.pi / 2) - math.radians(30)
    assert v["climb"][0] == pytest.approx(leg + arc)
    # Flat ground, min AGL 20 m: everything is above 30 m; altitude below the 100 m ceiling.
    assert v["terrain"][0] == 0.0 and v["altitude"][0] == 0.0
    # Leg 1 passes 10 m from the threat centre, 5 m inside its 15 m radius.
    assert v["threat"][0] > 0.5  # the chord at the corner cuts deeper still
    # R = V^2/(g tan 45) = 100/9.80665; a 90 deg fillet needs R tan(45 deg) = R of leg
    # on each side: both legs (40 m, 30 m) hold it.
    assert v["turn_room"][0] == 0.0


def test_turn_room_shortfall_by_hand() -> None:
    problem = tiny(vehicle={"cruise_speed_m_s": 30})  # R = 900 / 9.80665 = 91.8 m
    radius = 30**2 / 9.80665
    v = problem.constraint_violations(PATH)
    # The 90 deg corner needs R on both legs: (R - 40) + (R - 30) metres short, in units.
    assert v["turn_room"][0] == pytest.approx(((radius - 40) + (radius - 30)) / 10)


def test_terrain_and_altitude_shortfalls() -> None:
    problem = tiny(threats=[])
    low = np.array([[[0, 0, 30], [40, 0, 10], [40, 30, 70]]], dtype=float)
    v = problem.constraint_violations(low)
    assert v["terrain"][0] > 0  # 10 m over flat ground, min AGL 20 m
    high = np.array([[[0, 0, 30], [40, 0, 130], [40, 30, 70]]], dtype=float)
    assert problem.constraint_violations(high)["altitude"][0] == pytest.approx(3.0)  # 30 m / 10


def test_clean_path_is_feasible() -> None:
    # The straight line climbs 40 m over 50 m: 38.7 deg, inside a 40 deg limit.
    problem = tiny(threats=[], vehicle={"max_climb_deg": 40})
    straight = np.array([[[0, 0, 30], [20, 15, 50], [40, 30, 70]]], dtype=float)
    ev = problem.evaluate_points(straight)
    assert ev.feasible[0]
    assert set(problem.constraint_violations(straight)) == set(CONSTRAINTS)


def test_population_evaluation_matches_one_by_one() -> None:
    from mission_planner.world.scenario_file import load_scenario

    from helpers import MISSIONS

    problem = Problem.from_scenario(load_scenario(MISSIONS / "paper.yaml"))
    genes = np.random.default_rng(3).random((17, problem.dimension))
    whole = problem.evaluate(genes)
    for i in range(len(genes)):
        one = problem.evaluate(genes[i : i + 1])
        assert one.cost[0] == whole.cost[i] and one.violation[0] == whole.violation[i]


def test_raster_never_reads_the_ground_low() -> None:
    from mission_planner.world.scenario_file import load_scenario

    from helpers import MISSIONS

    problem = Problem.from_scenario(load_scenario(MISSIONS / "paper.yaml"))
    rng = np.random.default_rng(0)
    r = problem.raster
    rows, cols = r.heights_m.shape
    x = r.x0_m + rng.random(20000) * (cols - 1) * r.step_m
    y = r.y0_m + rng.random(20000) * (rows - 1) * r.step_m
    assert np.all(r.interpolate(x, y) >= problem.terrain(x, y))
    assert r.pad_m < 20.0  # conservative, but not so much that it distorts the plans


def test_violation_scales_by_hand() -> None:
    # Margin 0: the threat scale is the smallest radius (1.5 units); min AGL 20 m = 2
    # units; turn 60 deg; climb and dive 30 deg; R = 100 / 9.80665 m = R / 10 units.
    scales = dict(zip(CONSTRAINTS, tiny().violation_scales, strict=True))
    assert scales["threat"] == pytest.approx(1.5)
    assert scales["terrain"] == scales["altitude"] == pytest.approx(2.0)
    assert scales["turn"] == pytest.approx(math.radians(60))
    assert scales["climb"] == pytest.approx(math.radians(30))
    assert scales["turn_room"] == pytest.approx(100 / 9.80665 / 10)
    with_margin = tiny(vehicle={"threat_margin_m": 5, "max_dive_deg": 10})
    assert with_margin.violation_scales[0] == pytest.approx(0.5)  # 5 m in 10 m units
    assert with_margin.violation_scales[4] == pytest.approx(math.radians(10))


def test_deb_violation_is_the_sum_of_the_normalised_shortfalls() -> None:
    problem = tiny()
    raw = problem.constraint_violations(PATH)
    expected = sum(
        raw[name][0] / s for name, s in zip(CONSTRAINTS, problem.violation_scales, strict=True)
    )
    # 30 deg of turn beyond 60 weighs half a unit: the same as 0.75 units of intrusion
    # into a threat of radius 1.5, not as 0.52 units of it (radians added to map units).
    assert raw["turn"][0] / problem.violation_scales[3] == pytest.approx(0.5)
    assert problem.evaluate_points(PATH).violation[0] == pytest.approx(expected)
    normalised = problem.normalised_violations(PATH)
    assert sum(v[0] for v in normalised.values()) == pytest.approx(expected)

"""Scenario files: the bundled ones load; every kind of bad file gets one clear message."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from mission_planner.errors import ScenarioError
from mission_planner.world.scenario_file import load_scenario, parse_scenario
from mission_planner.world.terrain import Terrain

from helpers import BUNDLED, MISSIONS, paper_data


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_bundled_scenarios_load(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.name == path.stem
    assert len(scenario.threats) >= 1
    w = scenario.weights
    assert w.length + w.height + w.threat == pytest.approx(1.0)


def test_paper_scenario_is_the_papers_experiment() -> None:
    s = load_scenario(MISSIONS / "paper.yaml")
    assert s.start == (0, 0, 30) and s.goal == (65, 100, 30)
    p = s.planner
    assert (p.population, p.generations, p.F, p.CR, 2 * p.waypoints) == (60, 200, 0.5, 0.9, 20)
    assert len(s.threats) >= 5
    assert len({t.level for t in s.threats}) > 1 and len({t.radius for t in s.threats}) > 1


def test_paper_threats_block_the_straight_line() -> None:
    """The reconstruction must make the problem non-trivial: the straight line is unsafe."""
    import numpy as np

    from mission_planner.planning.cost import Problem

    s = load_scenario(MISSIONS / "paper.yaml")
    problem = Problem.from_scenario(s)
    straight = np.linspace(np.array(s.start) * s.scale, np.array(s.goal) * s.scale, 12)
    assert problem.constraint_violations(straight[None])["threat"][0] > 0


def _set(data: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        node = node[int(key)] if isinstance(node, list) else node[key]
    last = keys[-1]
    if value is _DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


_DELETE = object()

BAD_FIELDS = [
    # (field path to change, new value, field named in the message, words in the message)
    ("name", _DELETE, "name", "required field is missing"),
    ("weights.threat", 0.5, "weights", "must be 1"),
    ("planner.population", 3, "planner.population", "greater than or equal to 5"),
    ("planner.algorithm", "pso", "planner.algorithm", "'lshade' or 'lcde'"),
    ("planner.CR", 1.5, "planner.CR", "less than or equal to 1"),
    ("vehicle.max_bank_deg", -10, "vehicle.max_bank_deg", "greater than or equal to 0.01"),
    ("vehicle.cruise_speed_m_s", "fast", "vehicle.cruise_speed_m_s", "expected a number"),
    ("threats.1.radius", 0, "threats[1].radius", "greater than 0"),
    ("threats.0.centre", [1, 2], "threats[0].centre", "unknown field"),
    ("start", [0, 0], "start[2]", "missing"),
    ("frame.home.latitude_deg", 95, "frame.home.latitude_deg", "less than or equal to 90"),
    ("frame.metres_per_unit", 0, "frame.metres_per_unit", "greater than 0"),
    ("goal", [65, 100, 60], "goal", "above vehicle.max_altitude_m"),
    ("terrain.peaks.0.spread", [9, -1], "terrain.peaks[0].spread[1]", "greater than 0"),
]


@pytest.mark.parametrize(
    ("path", "value", "field", "words"), BAD_FIELDS, ids=[b[0] for b in BAD_FIELDS]
)
def test_bad_field_is_named(tmp_path: Path, path: str, value: Any, field: str, words: str) -> None:
    data = paper_data()
    _set(data, path, value)
    file = tmp_path / "bad.yaml"
    file.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError) as info:
        load_scenario(file)
    message = str(info.value)
    assert message.startswith(f"{file}: {field}: "), message
    assert words in message


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("name: [unclosed\n", "line 2, column 1: invalid YAML"),
        ("- just\n- a list\n", "expected a mapping"),
        ("", "expected a mapping"),
    ],
)
def test_malformed_yaml(tmp_path: Path, text: str, words: str) -> None:
    file = tmp_path / "bad.yaml"
    file.write_text(text)
    with pytest.raises(ScenarioError, match=words):
        load_scenario(file)


def test_missing_file() -> None:
    with pytest.raises(ScenarioError, match=r"nope\.yaml: cannot read scenario"):
        load_scenario("nope.yaml")


def test_height_grid_file_is_read_relative_to_the_scenario(tmp_path: Path) -> None:
    data = paper_data()
    data["terrain"] = {"grid": {"origin": [0, 0], "spacing": 10, "file": "dem.csv"}}
    (tmp_path / "dem.csv").write_text("1,2,3\n4,5,6\n")
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    s = load_scenario(tmp_path / "s.yaml")
    terrain = Terrain.of(s)
    # Bilinear between the four corners of the first cell, in metres (50 m per unit).
    assert terrain(5 * 50, 5 * 50) == pytest.approx((1 + 2 + 4 + 5) / 4 * 50)
    assert terrain(-100, -100) == pytest.approx(1 * 50)  # edge value held outside


@pytest.mark.parametrize(
    "terrain",
    [
        None,  # each bundled scenario's own
        {},  # flat
        {"base": {"a": 0.3, "b": -1.2, "c": 2.0, "d": 0.7, "e": 0.1, "f": 1.9, "g": 0.4}},
        {"peaks": [{"center": [10, -4], "height": 30, "spread": [3, 12]}]},
        {"grid": {"origin": [-3, 2], "spacing": 7, "heights": [[1, 9, 4], [2, 0, 8]]}},
    ],
    ids=["bundled", "flat", "base", "peak", "grid"],
)
def test_one_points_height_is_the_vectorised_terrains(terrain: dict[str, Any] | None) -> None:
    """`height_at` (the flight's scalar mirror) against `__call__` on random points."""
    scenarios = [load_scenario(path) for path in BUNDLED]
    if terrain is not None:
        data = paper_data()
        data["terrain"] = terrain
        scenarios = [parse_scenario(data)]
    rng = np.random.default_rng(3)
    for scenario in scenarios:
        t = Terrain.of(scenario)
        x, y = rng.uniform(-20_000, 20_000, (2, 500))
        one_by_one = [t.height_at(float(a), float(b)) for a, b in zip(x, y, strict=True)]
        assert all(isinstance(h, float) for h in one_by_one)
        np.testing.assert_allclose(one_by_one, t(x, y), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize(
    ("csv", "words"),
    [("1,2\nx,4\n", "line 2: expected comma-separated numbers"), ("1,2,3\n4,5\n", "rectangular")],
)
def test_bad_height_grid_file(tmp_path: Path, csv: str, words: str) -> None:
    data = paper_data()
    data["terrain"] = {"grid": {"spacing": 10, "file": "dem.csv"}}
    (tmp_path / "dem.csv").write_text(csv)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=words):
        load_scenario(tmp_path / "s.yaml")


def _plan_bad(tmp_path: Path, data: dict[str, Any], field: str) -> None:
    """`uavplan plan` on `data` exits 2 naming the file and `field`, and writes nothing."""
    file = tmp_path / "bad.yaml"
    file.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "plan", str(file), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert f"{file}: {field}: " in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.slow
def test_cli_reports_bad_scenario_without_traceback(tmp_path: Path) -> None:
    data = paper_data()
    data["planner"]["generations"] = 0
    _plan_bad(tmp_path, data, "planner.generations")


@pytest.mark.parametrize(
    ("section", "change", "field"),
    [
        ("mission", {"altitude_frame": "agl"}, "mission.altitude_frame"),
        ("mission", {"end": {"behaviour": "land", "approach_distance_m": -1}},
         "mission.end.approach_distance_m"),
        ("simulation", {"turbulence": "extreme"}, "simulation.turbulence"),
        ("simulation", {"wind_speed_m_s": float("nan")}, "simulation.wind_speed_m_s"),
    ],
)  # fmt: skip
@pytest.mark.slow
def test_mission_and_simulation_sections_are_refused_before_planning(
    tmp_path: Path, section: str, change: dict[str, Any], field: str
) -> None:
    data = paper_data()
    data[section] = change
    data["planner"]["generations"] = 100_000  # planning would take minutes: it must not start
    _plan_bad(tmp_path, data, field)


def test_a_misspelt_field_is_named_before_the_one_it_leaves_missing(tmp_path: Path) -> None:
    data = paper_data()
    data["planner"]["lateral_rang"] = data["planner"].pop("lateral_range")
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(data, source="s.yaml")
    message = str(caught.value)
    assert message.startswith("s.yaml: planner.lateral_rang: unknown field"), message
    assert "also planner.lateral_range: required field is missing" in message


def _alias_bomb(levels: int = 8) -> str:
    """9^levels strings from a few hundred bytes of YAML, if anything expands it."""
    lines = ['  a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines)


@pytest.mark.parametrize("section", ["simulation", "mission"])
def test_a_yaml_alias_bomb_is_refused_without_expanding_it(tmp_path: Path, section: str) -> None:
    text = (MISSIONS / "paper.yaml").read_text()
    data = yaml.safe_load(text)
    data.pop(section, None)
    file = tmp_path / "bomb.yaml"
    file.write_text(
        f"x-anchors:\n{_alias_bomb()}\n" + yaml.safe_dump(data) + f"{section}:\n  wind: *a8\n"
    )
    # Counted on the composed nodes, before anything is built from them.
    with pytest.raises(ScenarioError, match=r"more than 5,000,000 values once its aliases"):
        load_scenario(file)


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b"name: a\nname: b\n", "line 2, column 1: invalid YAML: 'name' is given twice"),
        (b"\xff\xfename: a\n", "not UTF-8 text"),
        (b"#" * (16 * 1024 * 1024 + 1), "larger than 16 MB"),
    ],
)
def test_hostile_files_are_refused_by_name(tmp_path: Path, content: bytes, problem: str) -> None:
    file = tmp_path / "s.yaml"
    file.write_bytes(content)
    with pytest.raises(ScenarioError, match=problem) as caught:
        load_scenario(file)
    assert str(caught.value).startswith(f"{file}: ")


@pytest.mark.parametrize(
    ("point", "where", "problem"),
    [
        ("start", "threat", "the start is inside threat"),
        ("goal", "threat", "the goal is inside threat"),
        ("goal", "margin", "m from the edge of threat"),
        ("start", "underground", "the start is -"),
    ],
)
def test_a_start_or_goal_no_flight_can_have_is_refused_at_load(
    point: str, where: str, problem: str
) -> None:
    """Planning from inside a threat or under the ground can never be feasible: refused
    with the field named, instead of a whole budget spent to say 'still violated'."""
    data = paper_data()
    threat = data["threats"][0]
    cx, cy = threat["center"]
    if where == "threat":
        data[point][:2] = [cx, cy]
    elif where == "margin":  # just outside the circle, inside the margin
        margin_units = data["vehicle"]["threat_margin_m"] / data["frame"]["metres_per_unit"]
        data[point][:2] = [cx + threat["radius"] + margin_units / 2, cy]
    else:
        data[point][2] = 0.0  # sea level, under the paper's hills
    with pytest.raises(ScenarioError, match=problem) as caught:
        parse_scenario(data, source="s.yaml")
    assert str(caught.value).startswith(f"s.yaml: {point}: ")


def test_a_budget_below_one_population_is_refused() -> None:
    data = paper_data()
    data["planner"]["max_evaluations"] = data["planner"]["population"] - 1
    with pytest.raises(ScenarioError, match="less than the population"):
        parse_scenario(data, source="s.yaml")


@pytest.mark.parametrize("point", ["start", "goal"])
def test_a_start_or_goal_above_the_ceiling_names_its_field(point: str) -> None:
    data = paper_data()
    data[point][2] = data["vehicle"]["max_altitude_m"] / data["frame"]["metres_per_unit"] + 1
    with pytest.raises(ScenarioError, match=r"above vehicle\.max_altitude_m") as caught:
        parse_scenario(data, source="s.yaml")
    assert str(caught.value).startswith(f"s.yaml: {point}: ")


def test_an_exponent_without_a_point_is_a_number_as_yaml_1_2_reads_it(tmp_path: Path) -> None:
    # PyYAML (YAML 1.1) reads `2.5e1` as a number and `25e0` as text; strict numbers would
    # then refuse a value every other YAML reader takes as 25.
    data = yaml.safe_load((MISSIONS / "paper.yaml").read_text())
    data["vehicle"]["cruise_speed_m_s"] = "@SPEED@"
    text = yaml.safe_dump(data).replace("'@SPEED@'", "25e0")
    path = tmp_path / "s.yaml"
    path.write_text(text)
    assert load_scenario(path).vehicle.cruise_speed_m_s == 25.0
    path.write_text(text.replace("25e0", "'25e0'"))
    with pytest.raises(ScenarioError, match="cruise_speed_m_s: expected a number, found the str"):
        load_scenario(path)

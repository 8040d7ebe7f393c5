"""Work bounded by the inputs (#30): every accepted input finishes in bounded time and
memory, and every number in plan.json is a number (docs/limits.md, "Work bounds")."""

from __future__ import annotations

import copy
import json
import math
import resource
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from mission_planner.cli import exit_code
from mission_planner.errors import UavplanError
from mission_planner.limits import (
    MAX_ACCEPTANCE_RADIUS_M,
    MAX_APPROACH_DISTANCE_M,
    MAX_APPROACH_HEIGHT_M,
    MAX_CLIMB_OUT_M,
    MAX_EARLY_TURNS,
    MAX_INTEGER,
    MAX_LOITER_RADIUS_M,
    MAX_PEAKS,
    MAX_THREATS,
)
from mission_planner.mission.plan_file import parse_plan_json
from mission_planner.path import takeoff
from mission_planner.world.scenario_file import parse_scenario

from helpers import MISSIONS, ROOT, paper_data, run_cli, run_cli_child, run_cli_forked

MEMORY_CAP = 4 * 1024**3  # address space of a command run at the limits


def _write(tmp_path: Path, data: dict[str, Any], name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _quick(data: dict[str, Any]) -> dict[str, Any]:
    data["planner"].update(generations=2, population=5)
    return data


@pytest.fixture(scope="module")
def paper_plan(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("paper")
    done = run_cli("plan", str(MISSIONS / "paper.yaml"), "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    data: dict[str, Any] = json.loads((out / "plan.json").read_text())
    return data


# ------------------------------------------------------------- the fuzz run's cases


@pytest.mark.parametrize(
    ("section", "change", "field"),
    [
        ("takeoff", {"altitude_m": 100_000}, "mission.takeoff.altitude_m"),
        ("end", {"behaviour": "loiter", "radius_m": 100_000}, "mission.end.radius_m"),
    ],
)
@pytest.mark.slow
def test_the_fuzz_runs_huge_take_off_and_loiter_are_refused_at_once(
    tmp_path: Path, section: str, change: dict[str, Any], field: str
) -> None:
    """100 km of take-off height took 8 GB in 21 s, a 100 km loiter gave no answer in 120 s:
    both are beyond what ArduPlane flies, refused before anything is sampled."""
    data = _quick(paper_data())
    data.setdefault("mission", {})[section] = change
    done = run_cli("plan", str(_write(tmp_path, data)), "--out", str(tmp_path / "o"), "--quiet")
    assert done.returncode == 2, done.stderr
    assert field in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_the_fuzz_runs_huge_take_off_in_a_plan_json_is_refused_by_check(
    tmp_path: Path, paper_plan: dict[str, Any]
) -> None:
    data = copy.deepcopy(paper_plan)
    data["scenario_spec"]["mission"]["takeoff"]["altitude_m"] = 100_000
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    for argv in (["check", str(path)], ["export", str(path), "--out", str(tmp_path / "m.plan")]):
        done = run_cli_child(*argv)
        assert done.returncode == 2, done.stderr
        assert "scenario_spec: mission.takeoff.altitude_m" in done.stderr
    assert not (tmp_path / "m.plan").exists()


# --------------------------------------------------------------------- the limits


def _problem(data: dict[str, Any]) -> str:
    with pytest.raises(UavplanError) as caught:
        parse_scenario(data, source="s.yaml")
    assert exit_code(caught.value) == 2
    return str(caught.value)


def _mission(data: dict[str, Any], **sections: Any) -> dict[str, Any]:
    data.setdefault("mission", {}).update(sections)
    return data


def test_each_work_limit_is_refused_just_past_it_and_named() -> None:
    cases: list[tuple[dict[str, Any], str]] = [
        (
            _mission(
                paper_data(), end={"behaviour": "loiter", "radius_m": MAX_LOITER_RADIUS_M + 1}
            ),
            "mission.end.radius_m",
        ),
        (
            _mission(
                paper_data(),
                end={"behaviour": "land", "approach_distance_m": MAX_APPROACH_DISTANCE_M + 1},
            ),
            "mission.end.approach_distance_m",
        ),
        (
            _mission(
                paper_data(),
                end={"behaviour": "land", "approach_altitude_m": MAX_APPROACH_HEIGHT_M + 1},
            ),
            "mission.end.approach_altitude_m",
        ),
        (
            _mission(paper_data(), acceptance_radius_m=MAX_ACCEPTANCE_RADIUS_M + 1),
            "mission.acceptance_radius_m",
        ),
        # 0.5 deg to the start's 1,002 m above home is 115 km of climb.
        (_mission(paper_data(), takeoff={"climb_deg": 0.5}), "mission.takeoff.climb_deg"),
    ]
    high = paper_data()  # a start 12 km above home, taken off to by default
    high["start"][2] = 12_500 / 50
    high["vehicle"]["max_altitude_m"] = 20_000
    cases.append((high, "mission.takeoff.altitude_m"))
    slow = paper_data()  # 45 m/s at 0.3 deg of bank turns on 39 km
    slow["vehicle"]["max_bank_deg"] = 0.3
    cases.append((slow, "vehicle: cruise_speed_m_s 45 at max_bank_deg 0.3 turns on a radius"))
    peaks = paper_data()
    peaks["terrain"]["peaks"] = [peaks["terrain"]["peaks"][0]] * (MAX_PEAKS + 1)
    cases.append((peaks, "terrain.peaks"))
    threats = paper_data()
    threats["threats"] = [{"center": [200, 200], "radius": 1, "level": 1}] * (MAX_THREATS + 1)
    cases.append((threats, "threats"))
    evaluations = paper_data()
    evaluations["planner"].update(population=1000, generations=10_000)
    cases.append((evaluations, "planner: population 1000 x (generations 10000 + 1)"))
    for data, named in cases:
        assert named in _problem(data)


def test_at_the_limits_the_scenario_is_accepted() -> None:
    data = paper_data()
    climb = math.radians(data["vehicle"]["max_climb_deg"])
    data["vehicle"]["max_altitude_m"] = 5000
    _mission(
        data,
        takeoff={"altitude_m": math.floor(MAX_CLIMB_OUT_M * math.tan(climb))},
        end={"behaviour": "loiter", "radius_m": MAX_LOITER_RADIUS_M},
        acceptance_radius_m=MAX_ACCEPTANCE_RADIUS_M,
    )
    parse_scenario(data, source="s.yaml")


# --------------------------------------------------------------- the mechanisms


def test_the_early_turns_are_capped_for_a_vehicle_that_turns_on_a_metre() -> None:
    """A turn every half R_min along the climb: for R_min = 1 m and 14 km of climb that was
    28,000 turns back to the start, each sampled to it; now at most MAX_EARLY_TURNS."""
    data = paper_data()
    data["vehicle"].update(cruise_speed_m_s=3, max_bank_deg=42)  # R_min = 1.0 m
    scenario = parse_scenario(data, source="s.yaml")
    waypoints = np.array([[0.0, 0.0, 1500.0], [3000.0, 3000.0, 1500.0], [6000, 6000, 1500]])
    st = takeoff._planning_setting(scenario, waypoints)
    co = takeoff._climb_out(st, 45.0, chosen=False)
    assert scenario.vehicle.turn_radius_min_m < 1.1
    assert co.takeoff_length_m > 10_000
    assert len(takeoff._stations(st, co)) <= MAX_EARLY_TURNS


@pytest.mark.slow
def test_a_loiter_too_wide_to_check_over_the_terrain_is_bad_input(
    tmp_path: Path, paper_plan: dict[str, Any]
) -> None:
    """PX4 sets no loiter bank: a 32 km circle is flown (TAS/EAS)^2 wider, and the annulus
    between, sampled every 10 m, is more than the sampling budget: exit 2 naming the
    radius, where it sampled without end before."""
    data = copy.deepcopy(paper_plan)
    mission = data["scenario_spec"]["mission"]
    mission.update(firmware="px4", end={"behaviour": "loiter", "radius_m": MAX_LOITER_RADIUS_M})
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    done = run_cli("check", str(path), timeout_s=600)
    assert done.returncode == 2, done.stderr
    assert "mission.end.radius_m" in done.stderr and "sampled every" in done.stderr


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def _limits_scenario(end: dict[str, Any]) -> dict[str, Any]:
    """The paper's field at every work limit at once: the longest climb-out, the widest
    loiter (or the longest, highest approach) and the widest acceptance radius."""
    data = _quick(paper_data())
    climb = math.radians(data["vehicle"]["max_climb_deg"])
    data["vehicle"]["max_altitude_m"] = 5000
    return _mission(
        data,
        takeoff={"altitude_m": math.floor(MAX_CLIMB_OUT_M * math.tan(climb))},
        end=end,
        acceptance_radius_m=MAX_ACCEPTANCE_RADIUS_M,
    )


@pytest.mark.parametrize(
    "end",
    [
        {"behaviour": "loiter", "radius_m": MAX_LOITER_RADIUS_M},
        # The longest approach, as high as the paper's 6 deg of dive lets it start.
        {
            "behaviour": "land",
            "approach_distance_m": MAX_APPROACH_DISTANCE_M,
            "approach_altitude_m": math.floor(MAX_APPROACH_DISTANCE_M * math.tan(math.radians(6))),
        },
    ],
)
@pytest.mark.slow
def test_plan_check_and_export_at_the_limits_finish_within_a_memory_cap(
    tmp_path: Path, end: dict[str, Any]
) -> None:
    scenario = _write(tmp_path, _limits_scenario(end))
    out = tmp_path / "out"
    for argv in (
        ["plan", str(scenario), "--out", str(out), "--quiet"],
        ["check", str(out / "plan.json")],
        ["export", str(out / "plan.json"), "--out", str(tmp_path / "m.plan")],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "mission_planner", *argv],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=900,
            preexec_fn=_capped,
            check=False,
        )
        assert done.returncode in (0, 1), (argv, done.stderr)


# ----------------------------------------------------------- numbers in plan.json


def _numbers(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """The paths to the numbers in plan.json; of a long list, the first and last."""
    if isinstance(node, bool | str) or node is None:
        return
    if isinstance(node, int | float):
        yield path
    elif isinstance(node, dict):
        for key, value in node.items():
            if key != "checks":  # the check entries' own record (a free mapping)
                yield from _numbers(value, (*path, key))
    elif isinstance(node, list):
        for index in sorted({0, len(node) - 1}) if node else ():
            yield from _numbers(node[index], (*path, index))


def _set(data: Any, path: tuple[Any, ...], value: Any) -> None:
    for part in path[:-1]:
        data = data[part]
    data[path[-1]] = value


def _named(path: tuple[Any, ...]) -> str:
    """The field an error about `path` names: a PlanDocument key, or inside the scenario
    (read first, as a scenario file is) its own field."""
    if path[0] == "scenario_spec":
        return "scenario_spec: " + str(path[1])
    return str(path[0])


@pytest.mark.slow
def test_every_number_in_plan_json_is_refused_as_text_a_bool_or_too_large(
    paper_plan: dict[str, Any],
) -> None:
    paths = list(_numbers(paper_plan))
    assert len(paths) > 100  # the waypoints, the path, the settings, the scenario's
    for path in paths:
        for value in (str(_get(paper_plan, path)), True, 10**30 * (MAX_INTEGER + 1)):
            data = copy.deepcopy(paper_plan)
            _set(data, path, value)
            with pytest.raises(UavplanError) as caught:
                parse_plan_json(data, source="plan.json")
            problem = str(caught.value)
            assert exit_code(caught.value) == 2, (path, value)
            assert _named(path) in problem, (path, value, problem)


def _get(data: Any, path: tuple[Any, ...]) -> Any:
    for part in path:
        data = data[part]
    return data


def test_a_waypoint_coordinate_as_text_is_bad_input_for_check_and_export(
    tmp_path: Path, paper_plan: dict[str, Any]
) -> None:
    """check exited 1 (a failing check at the coordinate 12.0) and export 0 (a mission
    with it): both read "12" as a number."""
    data = copy.deepcopy(paper_plan)
    data["waypoints_enu_m"][1][0] = "12"
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    for argv in (["check", str(path)], ["export", str(path), "--out", str(tmp_path / "m.plan")]):
        done = run_cli_child(*argv)
        assert done.returncode == 2, done.stderr
        assert "waypoints_enu_m: [1][0]: expected a number, found the string '12'" in done.stderr
    assert not (tmp_path / "m.plan").exists()


# ------------------------------------------------------------------ CLI budgets


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["plan", "S", "--population", "99999999999"], "--population"),
        (["plan", "S", "--population", "4"], "--population"),
        (["plan", "S", "--generations", "1000001"], "--generations"),
        (["plan", "S", "--max-evaluations", "1e3"], "--max-evaluations"),
        (["plan", "S", "--max-evaluations", "100000000000"], "--max-evaluations"),
        (["plan", "S", "--seed", str(2**64)], "--seed"),
        (["compare", "S", "--seeds", "1000000000000000000"], "--seeds"),
        (["compare", "S", "--first-seed", "-1"], "--first-seed"),
        (["compare", "S", "--budget-evaluations", "1e12"], "--budget-evaluations"),
        (["compare", "S", "--generations", "0"], "--generations"),
        (["validate", "M", "--scenario", "S", "--out", "o", "--monte-carlo", "10001"],
         "--monte-carlo"),
        (["validate", "M", "--scenario", "S", "--out", "o", "--wind-kt", "nan"], "--wind-kt"),
        (["validate", "M", "--scenario", "S", "--out", "o", "--wind-speed", "1e308"],
         "--wind-speed"),
        (["validate", "M", "--scenario", "S", "--out", "o", "--wind-from", "inf"], "--wind-from"),
        (["validate", "M", "--scenario", "S", "--out", "o", "--seed", "-1"], "--seed"),
        (["validate", "M", "--scenario", "S", "--out", "o", "--turbulence", "hurricane"],
         "--turbulence"),
        (["sitl", "--scenario", "S", "--speedup", "1e9"], "--speedup"),
        (["sitl", "--scenario", "S", "--wind-kt", "1000"], "--wind-kt"),
    ],
)  # fmt: skip
def test_budget_options_out_of_range_are_refused_by_name(argv: list[str], option: str) -> None:
    # The CLI in a child forked from this process: argument parsing is under test, not
    # the interpreter's start.
    scenario = str(MISSIONS / "paper.yaml")
    code, _, err = run_cli_forked(*[scenario if a == "S" else a for a in argv])
    assert code == 2, err
    last = err.strip().splitlines()[-1]
    assert f"argument {option}" in last


@pytest.mark.slow
def test_compare_refuses_generations_whose_runs_are_beyond_the_evaluations_limit(
    tmp_path: Path,
) -> None:
    data = paper_data()
    data["planner"]["population"] = 200  # x 100,001 generations: 2 x 10^7 evaluations a run
    done = run_cli("compare", str(_write(tmp_path, data)), "--generations", "100000")
    assert done.returncode == 2, done.stderr
    assert "--generations" in done.stderr and "evaluations a run may take" in done.stderr

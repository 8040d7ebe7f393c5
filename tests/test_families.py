"""Scenario families: every instance loads, its witness is feasible under the planner's
own constraints, the same seed gives the same file, and bad arguments are refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mission_planner.errors import InputError
from mission_planner.planning.cost import Problem
from mission_planner.study.families import FAMILIES, generate, witness_feasible, write_generated
from mission_planner.world.scenario_file import load_scenario

from helpers import run_cli, run_cli_child


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.slow
def test_each_family_writes_a_file_that_loads_with_a_feasible_witness(
    family: str, tmp_path: Path
) -> None:
    for seed in (0, 7, 123):
        generated = generate(family, seed)
        path = write_generated(generated, tmp_path / "sub" / ".." / f"{family}-{seed}.yaml")
        scenario = load_scenario(path)
        n = scenario.planner.waypoints
        assert generated.witness_enu_m.shape == (n + 2, 3)
        assert witness_feasible(scenario, generated.witness_enu_m), (family, seed)
        # Not a trivial instance: the straight line between the ends is not a path.
        problem = Problem.from_scenario(scenario)
        start, goal = problem.encoding.start_m, problem.encoding.goal_m
        straight = start + np.linspace(0, 1, n + 2)[:, None] * (goal - start)
        assert not witness_feasible(scenario, straight), (family, seed)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_each_familys_runway_is_on_the_ground_and_its_take_off_flyable(family: str) -> None:
    """Home is the terrain's height there (the DEM family's its airfield's, within 1 m), so
    the take-off rolls on the ground the checks and the flight read: the take-off planned
    for the witness passes its checks (a home 150 m under the ground failed them all)."""
    from mission_planner.path.climb import check_takeoff, plan_takeoff
    from mission_planner.world.terrain import Terrain

    g = generate(family, 1)
    ground = Terrain.of(g.scenario).height_at(0.0, 0.0)
    home = g.scenario.frame.home.altitude_m
    if family == "dem":
        assert abs(home - ground) <= 1.0
    else:
        assert 0.0 <= home - ground <= 0.1
    climb_out = plan_takeoff(g.scenario, g.witness_enu_m)
    report = check_takeoff(climb_out, g.scenario)
    assert report.passed, report.table(failures_only=True)


@pytest.mark.slow
def test_same_seed_same_file_other_seed_other_file(tmp_path: Path) -> None:
    texts = []
    for k in range(2):
        out = tmp_path / f"rings{k}.yaml"
        proc = run_cli("scenario", "generate", "--family", "rings", "--seed", "5", "--out",
                       str(out))  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        assert "witness cost" in proc.stdout
        texts.append(out.read_text())
    assert texts[0] == texts[1]
    other = tmp_path / "rings6.yaml"
    write_generated(generate("rings", 6), other)
    assert other.read_text() != texts[0]
    again = tmp_path / "again.yaml"
    write_generated(generate("rings", 5), again)
    assert again.read_text() == texts[0]


def test_difficulty_changes_the_instance() -> None:
    easy, hard = generate("corridor", 3, difficulty=0.0), generate("corridor", 3, difficulty=1.0)
    assert len(hard.scenario.threats) > len(easy.scenario.threats)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--family", "nope", "--seed", "1"], "--family: invalid choice: 'nope'"),
        (["--family", "rings", "--seed", "-1"], "--seed: expected 0"),
        (["--family", "rings", "--seed", "1", "--difficulty", "1.5"], "--difficulty: expected 0"),
    ],
)
def test_bad_arguments_exit_2_naming_the_option(
    argv: list[str], needle: str, tmp_path: Path
) -> None:
    proc = run_cli_child("scenario", "generate", *argv, "--out", str(tmp_path / "x.yaml"))
    assert proc.returncode == 2
    assert needle in proc.stderr
    assert not (tmp_path / "x.yaml").exists()


def test_an_output_that_is_a_directory_is_refused(tmp_path: Path) -> None:
    proc = run_cli_child("scenario", "generate", "--family", "rings", "--seed", "1", "--out",
                   str(tmp_path))  # fmt: skip
    assert proc.returncode == 2
    assert "--out: a directory" in proc.stderr


def test_library_door_refuses_bad_arguments() -> None:
    with pytest.raises(InputError, match="unknown family"):
        generate("nope", 1)
    with pytest.raises(InputError, match="difficulty"):
        generate("rings", 1, difficulty=float("nan"))

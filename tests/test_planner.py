"""The planning stage and `uavplan plan`, end to end on the bundled scenarios."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mission_planner.cli import main
from mission_planner.planning.cost import Problem
from mission_planner.planning.planner import make_solver, plan
from mission_planner.world.scenario_file import load_scenario, parse_scenario

from helpers import BUNDLED, MISSIONS, paper_data

PAPER = load_scenario(MISSIONS / "paper.yaml")

PLAN_KEYS = {
    "scenario", "algorithm", "seed", "settings", "cost", "cost_terms", "feasible", "violation",
    "evaluations", "generations", "history", "waypoints_enu_m", "waypoints_geo",
    "threats_enu_m", "vehicle", "wall_time_s",
}  # fmt: skip


@pytest.mark.parametrize("algorithm", ["de", "cde", "lshade", "default"])
def test_same_seed_same_result_bit_for_bit(algorithm: str) -> None:
    a = plan(PAPER, algorithm=algorithm, seed=7, generations=40)
    b = plan(PAPER, algorithm=algorithm, seed=7, generations=40)
    assert a.cost == b.cost and a.history == b.history and a.evaluations == b.evaluations
    np.testing.assert_array_equal(a.waypoints_enu_m, b.waypoints_enu_m)


def test_different_seeds_differ() -> None:
    a = plan(PAPER, seed=1, generations=40)
    b = plan(PAPER, seed=2, generations=40)
    assert not np.array_equal(a.waypoints_enu_m, b.waypoints_enu_m)


@pytest.mark.parametrize("name", ["paper", "wide", "ring"])
@pytest.mark.slow
def test_the_default_planner_is_feasible_for_30_of_30_seeds(name: str) -> None:
    scenario = load_scenario(MISSIONS / f"{name}.yaml")
    infeasible = [s for s in range(30) if not plan(scenario, algorithm="default", seed=s).feasible]
    assert infeasible == []


@pytest.mark.slow
def test_the_paper_encoding_cannot_reach_a_goal_open_only_behind() -> None:
    # ring.yaml: the gap faces away from the start; one waypoint per plane across the
    # axis never comes back, so chaotic DE and L-SHADE stay infeasible, the default not.
    ring = load_scenario(MISSIONS / "ring.yaml")
    for algorithm in ("cde", "lshade"):
        result = plan(ring, algorithm=algorithm, seed=1)
        assert not result.feasible and result.violations["threat"] > 0
    result = plan(ring, seed=1)
    assert result.algorithm == "lcde" and result.feasible
    # It enters the ring from the east: the last leg heads west, into the gap.
    last = result.waypoints_enu_m[-1] - result.waypoints_enu_m[-2]
    assert last[0] < 0 and result.waypoints_enu_m[-2, 0] > ring.goal[0] * ring.scale


@pytest.mark.slow
def test_chaotic_de_is_feasible_for_30_of_30_paper_seeds_on_its_own_constraint_sum() -> None:
    # The paper's algorithms compare the raw sum (planner.PAPER_ALGORITHMS): 30 of 30, as
    # reproduced. On the normalised sum chaotic DE managed 27 of 30 (seeds 8, 13, 16 not).
    feasible = sum(plan(PAPER, algorithm="cde", seed=seed).feasible for seed in range(30))
    assert feasible == 30


def test_result_is_consistent_with_the_problem() -> None:
    result = plan(PAPER, seed=3)
    problem = Problem.from_scenario(PAPER)
    ev = problem.evaluate_points(result.waypoints_enu_m[None])
    assert ev.cost[0] == pytest.approx(result.cost)
    assert result.feasible and ev.feasible[0]
    # The history is the best cost after each generation: never rising once feasible.
    assert len(result.history) == result.generations == 200
    feasible_from = result.history_violation.index(0.0)
    tail = list(result.history[feasible_from:])
    assert tail == sorted(tail, reverse=True)
    assert list(result.history_violation) == sorted(result.history_violation, reverse=True)
    # Chaotic search costs evaluations beyond NP per generation, and they are counted.
    assert result.evaluations > 60 * 201
    # Start and goal are the scenario's, in metres.
    np.testing.assert_allclose(result.waypoints_enu_m[0], np.array(PAPER.start) * 50)
    np.testing.assert_allclose(result.waypoints_enu_m[-1], np.array(PAPER.goal) * 50)


@pytest.mark.parametrize("algorithm", ["de", "cde"])
def test_solver_result_is_in_waypoints_and_ask_tell_is_plan(algorithm: str) -> None:
    scenario = PAPER.with_planner(algorithm=algorithm, seed=5, generations=60)
    problem = Problem.from_scenario(scenario)
    rng = np.random.default_rng(5)
    solver = make_solver(problem, scenario.planner, rng=rng)
    assert solver.nfev == 0  # nothing evaluated before the first ask
    while not solver.done():
        solver.tell(solver.problem.evaluate(solver.ask()))  # its own constraint sum
    result = solver.result()
    n = PAPER.planner.waypoints + 2
    assert result.x.shape == (n, 3) and result.genes.shape == (problem.dimension,)
    np.testing.assert_array_equal(result.x, problem.encoding.decode(result.genes))
    np.testing.assert_allclose(result.x[0], np.array(PAPER.start) * 50)
    planned = plan(scenario)
    np.testing.assert_array_equal(planned.waypoints_enu_m, result.x)
    assert (planned.cost, planned.evaluations) == (result.fun, result.nfev)
    assert result.success is planned.feasible is result.feasible
    found = "feasible" if result.success else "no feasible"
    assert planned.message.startswith(f"{found} path found (reached 60 generations)")
    assert result.message.startswith("reached 60 generations; ")


def test_evaluation_budget() -> None:
    result = plan(PAPER, seed=1, generations=10_000, max_evaluations=3000)
    assert 3000 - 60 <= result.evaluations <= 3000


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
@pytest.mark.slow
def test_cli_plan_end_to_end(
    path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    code = main(["plan", str(path), "--out", str(out), "--seed", "3"])
    assert code == 0
    assert "feasible path found" in capsys.readouterr().out
    data = json.loads((out / "plan.json").read_text())
    assert set(data) >= PLAN_KEYS
    named = load_scenario(path).planner.algorithm
    expected = "lcde" if named == "default" else named
    assert data["feasible"] is True and data["seed"] == 3 and data["algorithm"] == expected
    assert set(data["cost_terms"]) == {"length", "height", "threat"}
    n = load_scenario(path).planner.waypoints + 2
    assert len(data["waypoints_enu_m"]) == len(data["waypoints_geo"]) == n
    assert [p.name for p in out.iterdir() if p.name.endswith(".tmp")] == []


@pytest.mark.slow
def test_cli_overrides_and_quiet(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable, "-m", "mission_planner", "plan", str(MISSIONS / "paper.yaml"),
            "--algorithm", "de", "--generations", "5", "--population", "20", "--seed", "9",
            "--out", str(tmp_path), "--quiet",
        ],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.stdout == "" and proc.stderr == ""
    data = json.loads((tmp_path / "plan.json").read_text())
    assert (data["algorithm"], data["generations"], data["settings"]["population"]) == ("de", 5, 20)
    assert data["evaluations"] == 20 * 6
    assert proc.returncode == (0 if data["feasible"] else 1)


def test_cli_bad_override_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exited:  # out of its range as argparse parses it
        main(["plan", str(MISSIONS / "paper.yaml"), "--population", "2", "--out", str(tmp_path)])
    assert exited.value.code == 2
    assert "argument --population: expected 5 to 10,000, found '2'" in capsys.readouterr().err
    assert not (tmp_path / "plan.json").exists()


@pytest.mark.slow
def test_a_plan_that_is_not_flyable_gets_no_mission_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    paper = str(MISSIONS / "paper.yaml")
    assert main(["plan", paper, "--out", str(tmp_path), "--quiet"]) == 0
    assert (tmp_path / "mission.plan").exists() and (tmp_path / "mission.waypoints").exists()
    # Three generations are far too few: the plan is infeasible, and the mission files of
    # the earlier run must not stay beside a plan.json they no longer match.
    assert main(["plan", paper, "--out", str(tmp_path), "--generations", "3"]) == 1
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["feasible"] is False and data["checks_passed"] is False
    assert not (tmp_path / "mission.plan").exists()
    assert not (tmp_path / "mission.waypoints").exists()
    assert "no mission files written" in capsys.readouterr().out


def test_a_scenario_without_an_algorithm_gets_the_default_planner() -> None:
    data = paper_data()
    del data["planner"]["algorithm"]
    scenario = parse_scenario(data)
    assert scenario.planner.algorithm == "default"
    result = plan(scenario, seed=2)
    assert result.algorithm == "lcde" and result.feasible
    # Adaptive planners run to NP x (generations + 1) evaluations when no budget is set
    # (less what the last, smallest population of 4 could not spend).
    assert 60 * 201 - 4 < result.evaluations <= 60 * 201
    assert "budget of 12060 evaluations" in result.message
    # Its waypoints are free in the plane: not on the paper encoding's planes.
    problem = Problem.from_scenario(scenario)
    back = problem.encoding.decode(problem.encoding.encode(result.waypoints_enu_m))
    assert not np.allclose(back, result.waypoints_enu_m)
    assert problem.evaluate_points(result.waypoints_enu_m[None]).cost[0] == pytest.approx(
        result.cost
    )


@pytest.mark.parametrize("algorithm", ["lshade", "default"])
def test_adaptive_ask_tell_is_plan(algorithm: str) -> None:
    scenario = PAPER.with_planner(algorithm=algorithm, seed=4, max_evaluations=3000)
    problem = Problem.from_scenario(scenario)
    solver = make_solver(problem, scenario.planner, rng=np.random.default_rng(4))
    while not solver.done():
        solver.tell(solver.problem.evaluate(solver.ask()))
    result = solver.result()
    planned = plan(scenario)
    np.testing.assert_array_equal(planned.waypoints_enu_m, result.x)
    assert planned.evaluations == result.nfev <= 3000

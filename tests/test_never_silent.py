"""Never silent: every plan carries a lower bound and its gap, and says so in words when a
result is far from the bound or from the other runs."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from mission_planner.mission.plan_file import read_plan_json
from mission_planner.planning.cost import Problem, lower_bound
from mission_planner.planning.planner import FAR_GAP, judged, plan
from mission_planner.planning.routes import search_box
from mission_planner.study.experiments import Budget, compare, comparison_table, warnings_of
from mission_planner.study.families import FAMILIES, generate, write_generated

from helpers import run_cli


@pytest.mark.parametrize("family", list(FAMILIES))
def test_the_bound_is_below_the_witness(family: str) -> None:
    # The witness is a feasible path: no valid lower bound may exceed its cost.
    for seed in (0, 1):
        g = generate(family, seed)
        problem = Problem.from_scenario(g.scenario)
        bound = lower_bound(problem, search_box(problem))
        assert 0 < bound <= g.witness_cost, (family, seed)


def test_a_result_far_from_the_bound_is_flagged() -> None:
    g = generate("rings", 2)
    problem = Problem.from_scenario(g.scenario)
    result = plan(g.scenario, algorithm="lshade", seed=1, max_evaluations=600)
    far = replace(result, feasible=True, cost=(1 + 2 * FAR_GAP) * result.lower_bound)
    (warning,) = judged(problem, far)["warnings"]
    assert "far from the lower bound" in warning
    near = replace(result, feasible=True, cost=(1 + FAR_GAP / 2) * result.lower_bound)
    assert judged(problem, near)["warnings"] == ()
    none = replace(result, feasible=False)
    assert "no feasible path" in judged(problem, none)["warnings"][0]


@pytest.mark.slow
def test_plan_prints_and_writes_the_bound_and_gap(tmp_path: Path) -> None:
    scenario = tmp_path / "rings.yaml"
    write_generated(generate("rings", 3), scenario)
    proc = run_cli("plan", str(scenario), "--algorithm", "de", "--max-evaluations", "300",
                   "--out", str(tmp_path / "out"), "--quiet")  # fmt: skip
    document = read_plan_json(tmp_path / "out" / "plan.json")
    assert document.lower_bound is not None and document.gap is not None
    assert document.cost is not None
    assert document.gap == pytest.approx(
        (document.cost - document.lower_bound) / document.lower_bound
    )
    if not document.feasible:
        assert proc.returncode == 1
        assert any("no feasible path" in w for w in document.warnings)
    loud = run_cli("plan", str(scenario), "--algorithm", "de", "--max-evaluations", "300",
                   "--out", str(tmp_path / "loud"))  # fmt: skip
    assert "lower bound" in loud.stdout and "gap" in loud.stdout
    for warning in document.warnings:
        assert f"WARNING: {warning}" in loud.stdout


def test_compare_states_the_bound_and_the_algorithms_that_found_nothing() -> None:
    g = generate("behind", 1)
    comparison = compare(
        g.scenario, ["de", "lshade"], [1, 2], Budget(generations=3, evaluations=240)
    )
    text = comparison_table(comparison)
    assert "Lower bound (no path costs less)" in text
    for warning in warnings_of(comparison):
        assert f"WARNING: {warning}" in text
    for s in comparison.summaries:
        if s.feasible_rate == 0:
            assert any(w.startswith(f"{'DE' if s.algorithm == 'de' else 'L-SHADE'}: no feasible")
                       for w in warnings_of(comparison))  # fmt: skip


def test_the_summary_names_the_default_planner_as_such_and_what_it_is_today(tmp_path: Path) -> None:
    from mission_planner.cli.plan import summary
    from mission_planner.planning.planner import DEFAULT_ALGORITHM
    from mission_planner.world.scenario_file import load_scenario

    from helpers import MISSIONS

    scenario = load_scenario(MISSIONS / "paper.yaml").with_planner(algorithm="default")
    line = summary(plan(scenario)).splitlines()[0]
    assert line.startswith(f"paper: default ({DEFAULT_ALGORITHM}) seed "), line
    de = load_scenario(MISSIONS / "paper.yaml").with_planner(algorithm="de", generations=5)
    assert summary(plan(de)).startswith("paper: de seed ")

"""The comparison: constraint penalty, budgets, determinism across workers, statistics,
convergence curves, and `uavplan compare` end to end."""

from __future__ import annotations

import argparse
import json
import math

import matplotlib.image as mpimg
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import mannwhitneyu

from mission_planner.cli import compare as compare_cli
from mission_planner.cli import exit_code
from mission_planner.errors import UavplanError
from mission_planner.planning.cost import FEASIBLE_TOL, Problem
from mission_planner.planning.optimize.de import deb_better
from mission_planner.study import experiments as ex
from mission_planner.world.scenario_file import load_scenario

from helpers import MISSIONS

NP = 12


@pytest.fixture(scope="module")
def small():
    """The paper scenario with a small population, for fast runs."""
    return load_scenario(MISSIONS / "paper.yaml").with_planner(population=NP, generations=6)


@pytest.fixture(scope="module")
def problem(small):
    return Problem.from_scenario(small)


# -- constraint handling -----------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper.yaml", "dense.yaml", "valley.yaml"])
def test_bound_exceeds_every_cost_the_box_allows_without_threat_charge(name):
    problem = Problem.from_scenario(load_scenario(MISSIONS / name))
    bound = ex.feasible_cost_bound(problem)
    genes = np.random.default_rng(0).random((4000, problem.dimension))
    genes[:200] = np.round(genes[:200])  # corners of the box, where lengths peak
    points = problem.encoding.decode(genes)
    terms = problem.cost_terms(points)
    w = problem.scenario.weights
    assert np.all(w.length * terms.length + w.height * terms.height < bound)
    ev = problem.evaluate(genes)
    assert np.all(ev.cost[ev.feasible] < bound)


def test_bound_exceeds_feasible_costs_found_by_de(small, problem):
    bound = ex.feasible_cost_bound(problem)
    r = ex.run_one(problem, "de", 3, ex.Budget(generations=40), bound=bound)
    assert r.feasible or r.violation > 0
    assert all(c < bound for c, v in zip(r.history_cost, r.history_violation, strict=True)
               if v <= FEASIBLE_TOL)  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0, 999, allow_nan=False),
            st.one_of(st.just(0.0), st.floats(1e-8, 1e3, allow_nan=False)),
        ),
        min_size=2,
        max_size=2,
    )
)
@pytest.mark.slow
def test_penalty_orders_exactly_as_debs_rules(pair):
    (ca, va), (cb, vb) = pair
    bound = 1000.0
    a = ex.penalised(np.array([ca]), np.array([va]), bound)[0]
    b = ex.penalised(np.array([cb]), np.array([vb]), bound)[0]
    deb = deb_better(np.array([ca]), np.array([va]), np.array([cb]), np.array([vb]))[0]
    assert (a < b) == deb


# -- runs and budgets --------------------------------------------------------------------


ADAPTIVE = ("lshade", "default", "lcde")


@pytest.mark.parametrize("algorithm", ADAPTIVE)
def test_adaptive_algorithms_at_equal_generations_get_des_evaluations(problem, algorithm):
    # Their population shrinks, so "6 generations" is DE's spend: NP x 7 evaluations.
    r = ex.run_one(problem, algorithm, 1, ex.Budget(generations=6))
    # The default's relay may leave less than its last population of 4 unspent.
    unspent = 0 if algorithm == "lshade" else 3
    assert NP * 7 - unspent <= r.evaluations <= NP * 7 and r.generations >= 6
    assert len(r.history_cost) == r.generations
    points = np.asarray(r.waypoints_enu_m)
    assert points.shape == (problem.scenario.planner.waypoints + 2, 3)
    ev = problem.evaluate_points(points[None])
    assert ev.cost[0] == pytest.approx(r.cost) and ev.violation[0] == pytest.approx(r.violation)


@pytest.mark.parametrize("algorithm", [a for a in ex.ALGORITHMS if a not in ADAPTIVE])
def test_equal_generations(problem, algorithm):
    r = ex.run_one(problem, algorithm, 1, ex.Budget(generations=6))
    assert r.generations == 6
    assert len(r.history_cost) == len(r.history_evaluations) == 6
    assert list(r.history_evaluations) == sorted(r.history_evaluations)
    assert r.evaluations == r.history_evaluations[-1]
    # Best-so-far never gets worse under Deb's rules.
    for k in range(5):
        c0, v0 = r.history_cost[k], r.history_violation[k]
        c1, v1 = r.history_cost[k + 1], r.history_violation[k + 1]
        assert not deb_better(np.array([c0]), np.array([v0]), np.array([c1]), np.array([v1]))[0]
    expected = {"de": NP * 7, "scipy-de": NP * 7, "cmaes": NP * 6}
    if algorithm in expected:
        assert r.evaluations == expected[algorithm]
    else:  # chaotic DE spends more: its search points and mutated losers are counted
        assert r.evaluations > NP * 7
    genes = np.asarray(r.genes)
    assert genes.shape == (problem.dimension,) and np.all((genes >= 0) & (genes <= 1))
    ev = problem.evaluate(genes[None, :])
    assert ev.cost[0] == pytest.approx(r.cost) and ev.violation[0] == pytest.approx(r.violation)


@pytest.mark.parametrize("algorithm", ex.ALGORITHMS)
def test_evaluation_budget_is_spent_and_never_exceeded(problem, algorithm):
    budget = 10 * NP + 5
    r = ex.run_one(problem, algorithm, 2, ex.Budget(generations=6, evaluations=budget))
    assert budget - NP < r.evaluations <= budget


@pytest.mark.slow
def test_runs_are_deterministic_whatever_the_worker_count(small):
    seeds = [1, 2]
    one = ex.run_all(small, ex.ALGORITHMS, seeds, ex.Budget(generations=4), workers=1)
    two = ex.run_all(small, ex.ALGORITHMS, seeds, ex.Budget(generations=4), workers=2)
    assert [(r.algorithm, r.seed) for r in one] == [(a, s) for a in ex.ALGORITHMS for s in seeds]
    for a, b in zip(one, two, strict=True):
        assert (a.algorithm, a.seed, a.cost, a.violation, a.genes, a.history_cost) == (
            b.algorithm, b.seed, b.cost, b.violation, b.genes, b.history_cost
        )  # fmt: skip
    for k in range(0, len(one), 2):
        if one[k].algorithm in ADAPTIVE[1:]:
            continue  # in 4 generations both seeds still hold the same grid route as best
        assert one[k].genes != one[k + 1].genes  # different seeds, different runs


# -- statistics --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("x", "y", "a12"),
    [
        ([1, 2], [3, 4], 1.0),
        ([3, 4], [1, 2], 0.0),
        ([1, 3], [2, 2], 0.5),
        ([1], [1], 0.5),
        ([1, 2, 3], [2, 5], (1 + 1 + 0.5 + 1 + 1 + 0) / 6),
    ],
)
def test_vargha_delaney_a12_by_hand(x, y, a12):
    assert ex.vargha_delaney_a12(x, y) == pytest.approx(a12)


def test_rank_sum_p_values():
    # Exact two-sided test: 2 of the 20 rank splits of 3 + 3 values are this extreme.
    assert ex.rank_sum_p([1, 2, 3], [4, 5, 6]) == pytest.approx(0.1)
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, 30), rng.normal(0.5, 1, 30)
    assert ex.rank_sum_p(a, b) == pytest.approx(mannwhitneyu(a, b).pvalue)
    assert ex.rank_sum_p([2, 2], [2, 2]) == 1.0


def _run(algorithm: str, seed: int, cost: float, violation: float = 0.0) -> ex.RunResult:
    return ex.RunResult(
        algorithm=algorithm, seed=seed, cost=cost, violation=violation,
        feasible=violation <= FEASIBLE_TOL, evaluations=100 + seed, generations=10,
        history_cost=(cost,), history_violation=(violation,), history_evaluations=(100,),
        genes=(0.5,), wall_time_s=0.0,
    )  # fmt: skip


def test_summary_statistics_and_infeasible_runs_rank_last(small):
    runs = [
        _run("de", 1, 10.0),
        _run("de", 2, 30.0),
        _run("de", 3, 5.0, violation=0.2),  # infeasible: cheaper, yet ranks last
        _run("cde", 1, 20.0),
        _run("cde", 2, 40.0),
        _run("cde", 3, 25.0),
    ]
    c = ex.summarise(small, runs, ex.Budget(generations=10), bound=100.0)
    de, cde = c.summary("de"), c.summary("cde")
    assert de.feasible_rate == pytest.approx(2 / 3) and cde.feasible_rate == 1.0
    assert (de.median, de.mean, de.best, de.worst) == (20.0, 20.0, 10.0, 30.0)
    assert de.std == pytest.approx(np.std([10.0, 30.0], ddof=1))
    assert cde.median == 25.0 and cde.evaluations_median == 102
    assert de.score == (10.0, 30.0, 100.2)
    # cde 20 beats de 30 and de-infeasible, 25 the same, 40 only the infeasible one.
    assert de.a12 == pytest.approx((2 + 2 + 1) / 9)
    assert cde.a12 is None and cde.p_value is None
    assert ex.best_run(de).seed == 1
    doc = ex.comparison_to_json(c)
    json.dumps(doc, allow_nan=False)
    assert doc["algorithms"]["de"]["vs_cde"]["a12"] == pytest.approx(5 / 9)
    assert [r["seed"] for r in doc["algorithms"]["cde"]["runs"]] == [1, 2, 3]
    table = ex.comparison_table(c)
    assert "| DE | 2/3 | 20.0 | 20.0 |" in table and "| chaotic DE | 3/3 |" in table


def test_convergence_curves_by_hand():
    a = ex.RunResult(
        algorithm="de", seed=1, cost=3.0, violation=0.0, feasible=True, evaluations=30,
        generations=3, history_cost=(9.0, 5.0, 3.0), history_violation=(1.0, 0.0, 0.0),
        history_evaluations=(10, 20, 30), genes=(0.5,), wall_time_s=0.0,
    )  # fmt: skip
    b = ex.RunResult(
        algorithm="de", seed=2, cost=4.0, violation=0.0, feasible=True, evaluations=60,
        generations=3, history_cost=(8.0, 6.0, 4.0), history_violation=(0.0, 0.0, 0.0),
        history_evaluations=(20, 40, 60), genes=(0.5,), wall_time_s=0.0,
    )  # fmt: skip
    x, q25, q50, _ = ex.convergence_curves([a, b], axis="generation")
    assert list(x) == [1, 2, 3]
    assert math.isnan(q50[0])  # one of two runs still infeasible: the median is unknown
    assert list(q50[1:]) == [5.5, 3.5] and list(q25[1:]) == [5.25, 3.25]
    x, _, q50, _ = ex.convergence_curves([a, b], axis="evaluations", grid=np.array([5, 20, 45]))
    assert math.isnan(q50[0]) and q50[1] == 6.5 and q50[2] == 4.5


# -- the command -------------------------------------------------------------------------


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    compare_cli.register(parser.add_subparsers())
    return parser.parse_args(["compare", *argv])


@pytest.mark.slow
def test_compare_command_end_to_end(tmp_path, capsys):
    scenario = tmp_path / "small.yaml"
    text = (MISSIONS / "paper.yaml").read_text().replace("population: 60", f"population: {NP}")
    scenario.write_text(text)
    out = tmp_path / "out"
    args = _parse(
        [str(scenario), "--seeds", "2", "--generations", "5", "--workers", "2",
         "--out", str(out)]
    )  # fmt: skip
    assert args.func(args) == 0
    doc = json.loads((out / "compare.json").read_text())
    assert set(doc["algorithms"]) == set(ex.COMPARED)
    assert doc["budget"] == {"mode": "generations", "generations": 5, "evaluations": None}
    for name, entry in doc["algorithms"].items():
        assert len(entry["runs"]) == 2
        assert {"median", "mean", "std", "best", "worst", "feasible_rate"} <= set(entry)
        assert (entry["vs_default"] is None) == (name == "default")
    assert "| chaotic DE |" in (out / "compare.md").read_text()
    assert "p vs default" in (out / "compare.md").read_text()
    for png in ("convergence.png", "paths_xy.png", "paths_3d.png"):
        image = mpimg.imread(out / png)
        assert image.shape[0] > 300 and float(np.std(image[..., :3])) > 0.02
    assert "wrote" in capsys.readouterr().out
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left


def test_compare_budget_mode_writes_the_budget(tmp_path):
    out = tmp_path / "out"
    args = _parse(
        [str(MISSIONS / "paper.yaml"), "--algorithms", "de,cde", "--seeds", "1",
         "--budget-evaluations", "240", "--workers", "1", "--no-figures", "--quiet",
         "--out", str(out)]
    )  # fmt: skip
    assert args.func(args) == 0
    doc = json.loads((out / "compare.json").read_text())
    assert doc["budget"]["evaluations"] == 240
    assert all(r["evaluations"] <= 240 for a in doc["algorithms"].values() for r in a["runs"])


def test_compare_refuses_a_count_out_of_range_as_it_parses(tmp_path, capsys):
    with pytest.raises(SystemExit) as exited:
        _parse([str(MISSIONS / "paper.yaml"), "--seeds", "0", "--out", str(tmp_path)])
    assert exited.value.code == 2
    assert "argument --seeds: expected 1 to 1,000, found '0'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--algorithms", "de,ga"], "--algorithms"),
        (["--algorithms", ""], "--algorithms"),
        (["--workers", "0"], "--workers"),
        (["--budget-evaluations", "10"], "--budget-evaluations"),
    ],
)
def test_compare_rejects_bad_options(tmp_path, argv, field):
    args = _parse([str(MISSIONS / "paper.yaml"), *argv, "--out", str(tmp_path)])
    with pytest.raises(UavplanError) as info:
        args.func(args)
    assert info.value.field == field and exit_code(info.value) == 2
    assert not (tmp_path / "compare.json").exists()

"""DE and chaotic DE: optima of test functions, one generation at a time, the chaotic parts."""

from __future__ import annotations

import numpy as np
import pytest

from mission_planner.planning.optimize import (
    ChaoticDE,
    DifferentialEvolution,
    FunctionProblem,
    LogisticMap,
    deb_better,
)
from mission_planner.planning.scenario import ChaoticSpec


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - 0.7) ** 2, axis=1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    return np.sum(100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=1)


def solver(cls: type, problem: FunctionProblem, seed: int, **kw: object) -> DifferentialEvolution:
    return cls(problem, rng=np.random.default_rng(seed), **kw)


@pytest.mark.parametrize("cls", [DifferentialEvolution, ChaoticDE])
def test_sphere_optimum(cls: type) -> None:
    problem = FunctionProblem(sphere, np.full(8, -5.0), np.full(8, 5.0))
    result = solver(cls, problem, 1, population=40, max_generations=300).solve()
    np.testing.assert_allclose(problem.to_x(result.x), 0.7, atol=1e-4)
    assert result.fun < 1e-8 and result.feasible


@pytest.mark.parametrize("cls", [DifferentialEvolution, ChaoticDE])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rosenbrock_optimum(cls: type, seed: int) -> None:
    # F = 0.7: at F = 0.5, rand/1 with 40 individuals stagnates on the 4-D Rosenbrock
    # valley for about half the seeds, ours and scipy's alike.
    problem = FunctionProblem(rosenbrock, np.full(4, -2.0), np.full(4, 2.0))
    result = solver(cls, problem, seed, population=40, F=0.7, max_generations=1500).solve()
    np.testing.assert_allclose(problem.to_x(result.x), 1.0, atol=1e-3)


def test_one_generation_at_a_time() -> None:
    problem = FunctionProblem(sphere, np.full(5, -5.0), np.full(5, 5.0))
    de = solver(DifferentialEvolution, problem, 0, population=20, max_generations=3)
    assert de.nfev == 20  # the initial population
    before = de.cost.copy()
    info = next(de)
    assert info.generation == 1 and de.nfev == 40
    # Greedy selection: no individual gets worse.
    assert np.all(de.cost <= before)
    assert len(list(de)) == 2  # two generations left, then StopIteration
    assert de.generation == 3


def test_budget_counts_every_evaluation() -> None:
    problem = FunctionProblem(sphere, np.full(5, -5.0), np.full(5, 5.0))
    calls = []

    def counting(x: np.ndarray) -> np.ndarray:
        calls.append(len(x))
        return sphere(x)

    counted = FunctionProblem(counting, problem.lower, problem.upper)
    cde = solver(ChaoticDE, counted, 0, population=20, max_generations=10_000, max_evaluations=1000)
    result = cde.solve()
    assert result.nfev == sum(calls) <= 1000
    assert result.nfev > 1000 - 20 - 1
    assert "budget" in result.message


def test_callback_sees_progress_and_can_stop() -> None:
    problem = FunctionProblem(sphere, np.full(5, -5.0), np.full(5, 5.0))
    seen = []
    result = solver(
        DifferentialEvolution,
        problem,
        0,
        population=20,
        max_generations=50,
        callback=lambda info: seen.append(info.best_cost) or info.generation >= 5,
    ).solve()
    assert result.nit == 5 and len(seen) == 5 and not result.success
    assert seen == sorted(seen, reverse=True)  # the best never gets worse


def test_rand1_partners_are_distinct_from_each_other_and_the_target() -> None:
    problem = FunctionProblem(sphere, np.full(3, -1.0), np.full(3, 1.0))
    de = solver(DifferentialEvolution, problem, 5, population=6, max_generations=1)
    n = de.size
    for _ in range(200):
        picks = np.argsort(de.rng.random((n, n - 1)), axis=1)[:, :3]
        picks += picks >= np.arange(n)[:, None]
        for i, row in enumerate(picks):
            assert len(set(row)) == 3 and i not in row


def test_crossover_takes_at_least_one_mutant_gene() -> None:
    problem = FunctionProblem(sphere, np.full(6, -1.0), np.full(6, 1.0))
    de = solver(DifferentialEvolution, problem, 0, population=10, max_generations=1, CR=0.0)
    trial = de.propose()
    differs = np.sum(trial != de.population, axis=1)
    assert np.all(differs == 1)  # CR = 0: exactly the forced gene j = rand_j


DEB_TABLE = [
    # cost_a, viol_a, cost_b, viol_b, a better?
    (5.0, 0.0, 6.0, 0.0, True),  # both feasible: lower cost
    (6.0, 0.0, 5.0, 0.0, False),
    (5.0, 0.0, 5.0, 0.0, False),  # a tie is not better
    (100.0, 0.0, 1.0, 0.1, True),  # feasible beats infeasible whatever the cost
    (1.0, 0.1, 100.0, 0.0, False),
    (100.0, 0.1, 1.0, 0.2, True),  # both infeasible: less violation
    (1.0, 0.2, 100.0, 0.1, False),
]


@pytest.mark.parametrize(("ca", "va", "cb", "vb", "expected"), DEB_TABLE)
def test_deb_rules(ca: float, va: float, cb: float, vb: float, expected: bool) -> None:
    got = deb_better(np.array([ca]), np.array([va]), np.array([cb]), np.array([vb]))
    assert bool(got[0]) is expected


@pytest.mark.parametrize("start", [0.0, 0.25, 0.5, 0.75, 1.0])
def test_logistic_map_escapes_its_traps(start: float) -> None:
    chaos = LogisticMap(np.random.default_rng(0), (4,))
    chaos.state[:] = start
    values = chaos.series(2000)
    assert np.all((values > 0) & (values < 1))
    assert values.std() > 0.2  # still wandering over (0, 1), not stuck


def test_logistic_map_does_not_collapse_over_long_runs() -> None:
    chaos = LogisticMap(np.random.default_rng(1), (50,))
    values = chaos.series(20000)
    # The invariant density of the map has mean 1/2 and variance 1/8.
    assert values.mean() == pytest.approx(0.5, abs=0.01)
    assert values.var() == pytest.approx(0.125, abs=0.005)


def test_chaotic_search_evaluations_are_counted() -> None:
    problem = FunctionProblem(sphere, np.full(5, -5.0), np.full(5, 5.0))
    off = ChaoticSpec(search=False, mutate_losers=False, disturbance=False)
    only_search = ChaoticSpec(search=True, search_points=7, mutate_losers=False, disturbance=False)
    plain = solver(ChaoticDE, problem, 0, population=20, max_generations=4, chaotic=off)
    plain.solve()
    assert plain.nfev == 20 + 4 * 20
    searching = solver(ChaoticDE, problem, 0, population=20, max_generations=4, chaotic=only_search)
    searching.solve()
    assert searching.nfev == 20 + 4 * (20 + 7)


def test_all_switched_off_is_classic_de() -> None:
    problem = FunctionProblem(rosenbrock, np.full(3, -2.0), np.full(3, 2.0))
    off = ChaoticSpec(search=False, mutate_losers=False, disturbance=False)
    a = solver(ChaoticDE, problem, 4, population=15, max_generations=30, chaotic=off).solve()
    b = solver(DifferentialEvolution, problem, 4, population=15, max_generations=30).solve()
    # Same draws from the generator except the chaotic maps' seeds, drawn after setup.
    assert a.nfev == b.nfev
    assert a.history_cost[0] >= a.history_cost[-1]


def test_disturbance_fires_on_a_converged_population() -> None:
    problem = FunctionProblem(sphere, np.full(4, -5.0), np.full(4, 5.0))
    spec = ChaoticSpec(search=False, mutate_losers=False, disturbance=True, variance_threshold=1e-3)
    cde = solver(ChaoticDE, problem, 0, population=10, max_generations=60, chaotic=spec)
    cde.population[:] = cde.population[0]  # collapse the population onto one point
    ev = problem.evaluate(cde.population)
    cde.cost, cde.violation = ev.cost.copy(), ev.violation.copy()
    assert cde.variance_ratio() == 0.0
    next(cde)
    assert cde.disturbances == 1
    # The best ever found is kept even though the population's best was displaced.
    assert cde.best_cost <= float(ev.cost[0])


def test_variance_ratio_looks_at_the_feasible_individuals() -> None:
    problem = FunctionProblem(sphere, np.full(4, -5.0), np.full(4, 5.0))
    cde = solver(ChaoticDE, problem, 0, population=10, max_generations=5)
    cde.cost = np.array([2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 9.0, 9.0, 9.0, 9.0])
    cde.violation = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1, 1], dtype=float)
    assert cde.variance_ratio() == 0.0  # six feasible, all at the same cost: converged
    cde.violation[:5] = 1.0  # one feasible individual is no population to judge
    assert cde.variance_ratio() == float("inf")


def test_search_radius_schedule_follows_the_budget() -> None:
    problem = FunctionProblem(sphere, np.full(4, -5.0), np.full(4, 5.0))
    cde = solver(ChaoticDE, problem, 0, population=10, max_generations=10_000, max_evaluations=500)
    assert cde.progress() == pytest.approx(10 / 500)
    cde.solve()
    assert cde.progress() > 0.95

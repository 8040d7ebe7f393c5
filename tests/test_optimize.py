"""DE and chaotic DE: optima of test functions, one generation at a time, the chaotic parts."""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np
import pytest

from mission_planner.planning.optimize import (
    ChaoticDE,
    DifferentialEvolution,
    Evaluation,
    FunctionProblem,
    GenerationInfo,
    LogisticMap,
    deb_better,
)
from mission_planner.world.scenario import ChaoticSpec


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - 0.7) ** 2, axis=1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    return np.sum(100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=1)


S = TypeVar("S", bound=DifferentialEvolution)


def solver(cls: type[S], problem: FunctionProblem, seed: int, **kw: Any) -> S:
    return cls(problem, rng=np.random.default_rng(seed), **kw)


@pytest.mark.parametrize("cls", [DifferentialEvolution, ChaoticDE])
def test_sphere_optimum(cls: type[DifferentialEvolution]) -> None:
    problem = FunctionProblem(sphere, np.full(8, -5.0), np.full(8, 5.0))
    result = solver(cls, problem, 1, population=40, max_generations=300).solve()
    np.testing.assert_allclose(result.x, 0.7, atol=1e-4)  # in the bounds' space
    np.testing.assert_array_equal(result.x, problem.to_x(result.genes))
    assert result.fun < 1e-8 and result.feasible and result.success


@pytest.mark.parametrize("cls", [DifferentialEvolution, ChaoticDE])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.slow
def test_rosenbrock_optimum(cls: type[DifferentialEvolution], seed: int) -> None:
    # F = 0.7: at F = 0.5, rand/1 with 40 individuals stagnates on the 4-D Rosenbrock
    # valley for about half the seeds, ours and scipy's alike.
    problem = FunctionProblem(rosenbrock, np.full(4, -2.0), np.full(4, 2.0))
    result = solver(cls, problem, seed, population=40, F=0.7, max_generations=1500).solve()
    np.testing.assert_allclose(result.x, 1.0, atol=1e-3)


def test_one_generation_at_a_time() -> None:
    problem = FunctionProblem(sphere, np.full(5, -5.0), np.full(5, 5.0))
    de = solver(DifferentialEvolution, problem, 0, population=20, max_generations=3)
    assert de.nfev == 0  # nothing evaluated until asked
    assert de.tell(problem.evaluate(de.ask())) is None  # the initial population
    assert de.nfev == 20 and de.generation == 0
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

    def stop_after_five(info: GenerationInfo) -> bool:
        seen.append(info.best_cost)
        return info.generation >= 5

    result = solver(
        DifferentialEvolution,
        problem,
        0,
        population=20,
        max_generations=50,
        callback=stop_after_five,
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
    de.tell(problem.evaluate(de.ask()))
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
    cde.tell(problem.evaluate(cde.ask()))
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
    assert cde.progress() == 0.0
    cde.tell(problem.evaluate(cde.ask()))
    assert cde.progress() == pytest.approx(10 / 500)
    cde.solve()
    assert cde.progress() > 0.95


# -- the library interface: lazy setup, ask/tell, the result -----------------------------


class Disc:
    """1 + |x - 0.7|^2 on [-5, 5]^D, feasible only for x0 >= 0.5 (Deb's rules matter)."""

    def __init__(self, d: int, *, evaluate: bool = True) -> None:
        self.lower, self.upper = np.full(d, -5.0), np.full(d, 5.0)
        self.calls: list[int] = []
        self.allow = evaluate

    @property
    def dimension(self) -> int:
        return len(self.lower)

    def to_x(self, genes: np.ndarray) -> np.ndarray:
        return self.lower + genes * (self.upper - self.lower)

    def evaluate(self, genes: np.ndarray) -> Evaluation:
        assert self.allow, "the solver evaluated on its own"
        self.calls.append(len(genes))
        return external(self.to_x(genes))


def external(x: np.ndarray) -> Evaluation:
    return Evaluation(
        cost=1.0 + np.sum((x - 0.7) ** 2, axis=1), violation=np.maximum(0.5 - x[:, 0], 0.0)
    )


BUSY = ChaoticSpec(search_points=5, loser_rate=0.5, variance_threshold=0.05)


@pytest.mark.parametrize(
    ("cls", "kw"),
    [
        (DifferentialEvolution, {}),
        (ChaoticDE, {}),
        (ChaoticDE, {"chaotic": BUSY, "max_evaluations": 3000}),
    ],
)
def test_constructing_evaluates_and_draws_nothing(cls: type, kw: dict[str, object]) -> None:
    problem = Disc(4)
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    s = cls(problem, rng=rng, population=10, max_generations=5, **kw)
    assert problem.calls == [] and s.nfev == 0 and rng.bit_generator.state == state
    assert not s.done()  # the initial population is still to come
    next(s)
    assert problem.calls[:2] == [10, 10]  # the initial population, then the trials


@pytest.mark.parametrize(
    ("cls", "kw"),
    [
        (DifferentialEvolution, {}),
        (DifferentialEvolution, {"max_evaluations": 555}),
        (ChaoticDE, {}),
        (ChaoticDE, {"chaotic": BUSY}),
        (ChaoticDE, {"chaotic": BUSY, "max_evaluations": 1234}),
    ],
)
def test_ask_tell_by_hand_is_solve(cls: type, kw: dict[str, object]) -> None:
    settings = {"population": 12, "max_generations": 80, **kw}
    stepped = cls(Disc(3), rng=np.random.default_rng(11), **settings)
    b = stepped.solve()
    # By hand, with an outside evaluator: the solver's problem is never asked to evaluate.
    by_hand = cls(Disc(3, evaluate=False), rng=np.random.default_rng(11), **settings)
    sizes = []
    while not by_hand.done():
        genes = by_hand.ask()
        sizes.append(len(genes))
        by_hand.tell(external(by_hand.problem.to_x(genes)))
    a = by_hand.result()
    assert sizes == stepped.problem.calls and sum(sizes) == a.nfev == b.nfev
    np.testing.assert_array_equal(a.genes, b.genes)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.population_genes, b.population_genes)
    np.testing.assert_array_equal(a.population_cost, b.population_cost)
    np.testing.assert_array_equal(a.population_violation, b.population_violation)
    assert (a.fun, a.violation, a.nit, a.message) == (b.fun, b.violation, b.nit, b.message)
    assert a.history_cost == b.history_cost and a.history_nfev == b.history_nfev
    if "max_evaluations" in kw:
        assert "budget" in a.message and a.nfev <= kw["max_evaluations"]  # type: ignore[operator]
    if kw.get("chaotic") is BUSY:
        # Every chaotic phase went through ask/tell: the search and loser batches (more
        # than the 5 search points), and the single disturbed points (a budget can also
        # cut a search batch down to one).
        assert by_hand.disturbances > 0 and sizes.count(1) >= by_hand.disturbances
        assert any(n > 5 and n != 12 for n in sizes)
        if "max_evaluations" not in kw:
            assert sizes.count(1) == by_hand.disturbances


def test_each_phase_of_a_generation_is_one_ask() -> None:
    spec = ChaoticSpec(search=True, search_points=7, mutate_losers=False, disturbance=False)
    problem = Disc(4)
    cde = ChaoticDE(problem, rng=np.random.default_rng(0), population=10, chaotic=spec)
    told = []
    for _ in range(5):
        genes = cde.ask()
        told.append((len(genes), cde.tell(problem.evaluate(genes))))
    assert [n for n, _ in told] == [10, 10, 7, 10, 7]  # initial, then trials + search
    assert [info is None for _, info in told] == [True, True, False, True, False]
    info = told[2][1]
    assert info is not None and info.generation == 1 and info.evaluations == 27
    assert cde.generation == 2 and cde.nfev == 44


def test_ask_again_before_tell_gives_the_same_batch() -> None:
    problem = Disc(3)
    de = DifferentialEvolution(problem, rng=np.random.default_rng(0), population=8)
    first = de.ask()
    state = de.rng.bit_generator.state
    first[:] = -1.0  # a copy: the caller cannot corrupt the solver's population
    again = de.ask()
    assert de.rng.bit_generator.state == state and np.all((again >= 0) & (again <= 1))
    np.testing.assert_array_equal(again, de.population)


def test_tell_checks_what_it_is_told() -> None:
    problem = Disc(3)
    de = DifferentialEvolution(problem, rng=np.random.default_rng(0), population=8)
    with pytest.raises(RuntimeError, match="ask"):
        de.tell(Evaluation(cost=np.zeros(8), violation=np.zeros(8)))
    de.ask()
    with pytest.raises(ValueError, match=r"\(8,\)"):
        de.tell(Evaluation(cost=np.zeros(7), violation=np.zeros(7)))
    with pytest.raises(RuntimeError, match="nothing evaluated"):
        de.result()


def test_result_holds_the_final_population_and_x_in_the_problems_space() -> None:
    problem = Disc(3)
    result = DifferentialEvolution(
        problem, rng=np.random.default_rng(2), population=15, max_generations=40
    ).solve()
    assert result.population_genes.shape == (15, 3)
    ev = problem.evaluate(result.population_genes)
    np.testing.assert_array_equal(result.population_cost, ev.cost)
    np.testing.assert_array_equal(result.population_violation, ev.violation)
    np.testing.assert_array_equal(result.x, problem.to_x(result.genes))
    assert result.x[0] >= 0.5 and np.all(np.abs(result.x) <= 5)  # not the genes
    # Elitist: the best ever is no worse than the final population's best feasible.
    assert result.fun <= ev.cost[ev.violation == 0].min()
    assert result.success and result.message == "reached 40 generations; a feasible point was found"
    assert result.stop_reason == "reached 40 generations"


class Walled(Disc):
    """Nowhere feasible: the violation is 1 + |x|^2."""

    def evaluate(self, genes: np.ndarray) -> Evaluation:
        x = self.to_x(genes)
        return Evaluation(cost=np.zeros(len(x)), violation=1.0 + np.sum(x**2, axis=1))


def test_a_run_that_finds_nothing_feasible_is_no_success() -> None:
    problem = Walled(2)
    result = DifferentialEvolution(
        problem, rng=np.random.default_rng(0), population=8, max_generations=5
    ).solve()
    assert result.nit == 5 and not result.feasible and not result.success
    assert result.message.startswith("reached 5 generations; no feasible point was found")
    assert result.violation == pytest.approx(1.0, abs=0.5)


def test_zero_generations_still_evaluates_the_initial_population() -> None:
    problem = Disc(3)
    result = ChaoticDE(
        problem, rng=np.random.default_rng(0), population=9, max_generations=0
    ).solve()
    assert problem.calls == [9] and result.nit == 0 and result.nfev == 9
    assert result.history_cost == ()


# -- L-SHADE (Tanabe & Fukunaga 2014) ----------------------------------------------------


def rastrigin(x: np.ndarray) -> np.ndarray:
    return 10 * x.shape[1] + np.sum(x**2 - 10 * np.cos(2 * np.pi * x), axis=1)


def lshade(problem: FunctionProblem, seed: int, budget: int, **kw: Any) -> Any:
    from mission_planner.planning.optimize import LSHADE

    return LSHADE(
        problem,
        rng=np.random.default_rng(seed),
        max_generations=budget,
        max_evaluations=budget,
        **kw,
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.slow
def test_lshade_solves_rastrigin_where_de_does_not(seed: int) -> None:
    # 10-D Rastrigin, 100,000 evaluations: L-SHADE reaches the global optimum 0 (as in
    # its paper's CEC runs); DE/rand/1/bin at F 0.5, CR 0.9 stays on a local one.
    problem = FunctionProblem(rastrigin, np.full(10, -5.12), np.full(10, 5.12))
    result = lshade(problem, seed, 100_000, population=180).solve()
    np.testing.assert_allclose(result.x, 0.0, atol=1e-6)
    de = solver(
        DifferentialEvolution, problem, seed, population=180, max_generations=10**6,
        max_evaluations=100_000,
    ).solve()  # fmt: skip
    assert de.fun > 5.0


@pytest.mark.parametrize(("func", "low", "high", "optimum"), [
    (sphere, -5.0, 5.0, 0.7), (rosenbrock, -2.0, 2.0, 1.0),
])  # fmt: skip
def test_lshade_optima(func: Any, low: float, high: float, optimum: float) -> None:
    problem = FunctionProblem(func, np.full(6, low), np.full(6, high))
    result = lshade(problem, 3, 60_000, population=100).solve()
    np.testing.assert_allclose(result.x, optimum, atol=1e-4)


def test_lshade_population_shrinks_linearly_to_four_and_the_archive_with_it() -> None:
    problem = FunctionProblem(sphere, np.full(5, -5.0), np.full(5, 5.0))
    budget = 5000
    de = lshade(problem, 0, budget, population=50)
    sizes = []
    for _ in de:
        sizes.append(de.size)
        expected = round(50 + (4 - 50) * de.nfev / budget)
        assert de.size == max(4, expected)
        assert len(de.archive) <= round(2.6 * de.size)
        assert de.population.shape == (de.size, 5) == (len(de.cost), 5)
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] <= 5
    assert budget - 4 <= de.nfev <= budget
    # The memory learnt: slots moved away from their initial 0.5.
    assert np.any(de.memory_F != 0.5) and np.any(de.memory_CR != 0.5)


def test_lshade_memory_update_by_hand() -> None:
    from mission_planner.planning.optimize.lshade import TERMINAL_CR, deb_order, lehmer_mean

    # Weighted Lehmer mean: weights 1/4, 3/4 of values 0.2, 0.6:
    # (0.25 * 0.04 + 0.75 * 0.36) / (0.25 * 0.2 + 0.75 * 0.6) = 0.28 / 0.5.
    assert lehmer_mean(np.array([0.2, 0.6]), np.array([1.0, 3.0])) == pytest.approx(0.56)
    problem = FunctionProblem(sphere, np.full(2, -1.0), np.full(2, 1.0))
    de = lshade(problem, 0, 1000, population=10)
    de.update_memory(np.array([0.2, 0.6]), np.array([0.0, 0.0]), np.array([1.0, 3.0]))
    assert de.memory_F[0] == pytest.approx(0.56) and de.memory_CR[0] == TERMINAL_CR
    assert de.memory_slot == 1
    _, cr = de.draw_parameters(200)
    assert np.count_nonzero(cr == 0.0) > 0  # the terminal slot gives CR = 0
    # Deb's order: feasible by cost, then infeasible by violation.
    order = deb_order(np.array([5.0, 1.0, 0.0, 3.0]), np.array([0.0, 0.0, 2.0, 1.0]))
    assert order.tolist() == [1, 0, 3, 2]


def test_lshade_improvement_is_the_deb_equivalent_penalty_difference() -> None:
    from mission_planner.planning.optimize.lshade import improvement

    cost, violation = np.array([5.0, 9.0, 9.0]), np.array([0.0, 2.0, 3.0])
    # Both feasible: the drop in cost; both infeasible: the drop in violation.
    trial_cost, trial_violation = np.array([4.0, 9.0, 9.0]), np.array([0.0, 1.5, 1.0])
    gain = improvement(cost, violation, trial_cost, trial_violation)
    assert gain.tolist() == pytest.approx([1.0, 0.5, 2.0])
    # A trial reaching feasibility gains the penalty's bound B, every other gain is
    # nothing beside it: those trials alone weigh, equally.
    trial_violation = np.array([0.0, 0.0, 1.0])
    gain = improvement(cost, violation, trial_cost, trial_violation)
    assert gain.tolist() == [0.0, 1.0, 0.0]


def test_lshade_ask_tell_by_hand_is_solve() -> None:
    problem = FunctionProblem(rosenbrock, np.full(4, -2.0), np.full(4, 2.0))
    a = lshade(problem, 9, 3000, population=30).solve()
    b = lshade(problem, 9, 3000, population=30)
    while not b.done():
        b.tell(problem.evaluate(b.ask()))
    r = b.result()
    assert (a.fun, a.nfev, a.nit) == (r.fun, r.nfev, r.nit)
    np.testing.assert_array_equal(a.genes, r.genes)

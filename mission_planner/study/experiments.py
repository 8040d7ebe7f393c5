"""The comparison: several optimizers on one scenario over many seeds, at equal generations
or at an equal evaluation budget, with the statistics to tell them apart.

Algorithms, all on the same `Problem` (genes in [0, 1]^D, the same cost and constraints):

- `de`, `cde`, `lshade`: the planner's own classic DE, chaotic DE and L-SHADE (Tanabe &
  Fukunaga 2014), on the paper's encoding (`planner.make_solver`);
- `default`: the default planner (today `lcde`, the seeded chaotic L-SHADE, on its own
  encoding), named so in the table whichever algorithm it is;
- `scipy-de`: `scipy.optimize.differential_evolution`, rand/1/bin with the scenario's NP,
  F and CR, `vectorized=True`, `polish=False`, no early stop (tol = atol = 0);
- `cmaes`: CMA-ES (the `cma` package, ask/tell) with NP offspring per generation, bounds
  [0, 1], restarted from a fresh random mean whenever it stops, or stalls for
  CMA_STALL_GENERATIONS generations, before the budget is spent.

The two outside optimizers minimise one scalar, so the constraints reach them as a
penalty equivalent to Deb's rules: a feasible path scores its cost, an infeasible one
`feasible_cost_bound(problem) + violation`, where the bound is larger than the cost of
any feasible path in the search box. Hence feasible beats infeasible, and of two
infeasible paths the smaller violation wins, exactly as in the planner's DE.

Every run gets `numpy.random.default_rng(seed)` and nothing else random, so its result
does not depend on which worker process runs it or in which order.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mission_planner.errors import InputError
from mission_planner.planning.cost import FEASIBLE_TOL, Problem, lower_bound
from mission_planner.planning.encoding import AxisEncoding
from mission_planner.planning.optimize.de import deb_better_one
from mission_planner.planning.planner import FAR_GAP, make_solver
from mission_planner.planning.routes import search_box
from mission_planner.study.execution import Executor, LocalProcesses
from mission_planner.world.scenario import Scenario

ALGORITHMS = ("de", "cde", "scipy-de", "cmaes", "lshade", "default", "lcde")
COMPARED = ("de", "cde", "scipy-de", "cmaes", "lshade", "default")  # compare's default
PLANNER_ALGORITHMS = ("de", "cde", "lshade", "default", "lcde")  # planner.make_solver's
# The algorithm every other is tested against: the first of these in the comparison.
REFERENCES = ("default", "lcde", "cde")
REFERENCE = "cde"  # when none of REFERENCES is compared: the first algorithm
LABELS = {
    "de": "DE",
    "cde": "chaotic DE",
    "scipy-de": "scipy DE",
    "cmaes": "CMA-ES",
    "lshade": "L-SHADE",
    "default": "default",
    "lcde": "seeded chaotic L-SHADE",
}


def reference_of(algorithms: Sequence[str]) -> str:
    """Which of the compared algorithms the others are tested against."""
    return next((a for a in REFERENCES if a in algorithms), algorithms[0])


OUTLIER_RATIO = 1.5  # a feasible run costing more than this times its algorithm's median
CMA_SIGMA0 = 0.3  # initial step size, in the unit box (about a third of each range)
CMA_STALL_GENERATIONS = 40  # restart CMA-ES after this many generations without progress

Array = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class RunResult:
    """One algorithm on one seed: its best path and how it got there."""

    algorithm: str
    seed: int
    cost: float
    violation: float
    feasible: bool
    evaluations: int
    generations: int
    history_cost: tuple[float, ...]  # best cost after each generation
    history_violation: tuple[float, ...]
    history_evaluations: tuple[int, ...]  # evaluations spent by the end of each generation
    genes: tuple[float, ...]  # the best point, in [0, 1]^D of the algorithm's encoding
    wall_time_s: float
    # The best path, (n + 2, 3) ENU metres (the default planner's genes are not the
    # paper encoding's, so figures draw this).
    waypoints_enu_m: tuple[tuple[float, float, float], ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "cost": self.cost,
            "violation": self.violation,
            "feasible": self.feasible,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "wall_time_s": self.wall_time_s,
            "genes": list(self.genes),
            "waypoints_enu_m": [list(w) for w in self.waypoints_enu_m],
            "history_cost": list(self.history_cost),
            "history_violation": list(self.history_violation),
            "history_evaluations": list(self.history_evaluations),
        }


@dataclass(frozen=True, kw_only=True)
class Budget:
    """Equal generations (`evaluations` None: every algorithm runs `generations`), or an
    equal evaluation budget (each stops before its next generation would exceed it)."""

    generations: int
    evaluations: int | None = None

    @property
    def mode(self) -> str:
        return "generations" if self.evaluations is None else "evaluations"


# -- constraint handling for the scalar optimizers ---------------------------------------


def feasible_cost_bound(problem: Problem) -> float:
    """A cost no feasible path in the search box reaches (map units, weighted).

    Each term is bounded segment by segment over the box each end point ranges in:
    the encoding's frame (station along the axis, lateral offset, altitude) is a rigid
    rotation of (x, y, z), so a segment is never longer than its largest station,
    offset and altitude differences together; its mean altitude never exceeds the top
    of its planes; and a feasible segment stays outside every threat's radius, so each
    of eq. (4)'s five samples adds at most t_k / R_k^4.
    """
    enc = problem.encoding
    if not isinstance(enc, AxisEncoding):
        raise TypeError("feasible_cost_bound is over the paper encoding's box")
    s = problem.scenario.scale
    n = enc.n_waypoints
    lateral = enc.lateral_range_m
    stations = np.concatenate([[0.0], enc.stations_m, [enc.axis_length_m]])
    off_hi = np.concatenate([[0.0], np.full(n, lateral), [0.0]])
    alt_lo = np.concatenate([[enc.start_m[2]], enc.altitude_min_m, [enc.goal_m[2]]])
    alt_hi = np.concatenate([[enc.start_m[2]], enc.altitude_max_m, [enc.goal_m[2]]])
    d_station = np.diff(stations)
    d_offset = off_hi[:-1] + off_hi[1:]
    d_alt = np.maximum(alt_hi[1:] - alt_lo[:-1], alt_hi[:-1] - alt_lo[1:])
    seg_len_u = np.sqrt(d_station**2 + d_offset**2 + d_alt**2) / s
    length = float(np.sum(seg_len_u**2))
    height = float(np.sum(0.5 * (alt_hi[:-1] + alt_hi[1:]))) / s
    radii_u = problem.threat_radii_m / s
    per_length = float(np.sum(problem.threat_levels / np.maximum(radii_u, 1e-12) ** 4))
    threat = float(np.sum(seg_len_u)) * per_length
    w = problem.scenario.weights
    bound = w.length * length + w.height * height + w.threat * threat
    # Margin for rounding: the bound must be strictly above every feasible cost.
    return bound * (1.0 + 1e-6) + 1.0


def penalised(cost: Array, violation: Array, bound: float) -> Array:
    """Deb's rules as one number: the cost when feasible, else bound + violation."""
    return np.where(violation <= FEASIBLE_TOL, cost, bound + violation)


class _Recorder:
    """Evaluates for an outside optimizer: counts evaluations, keeps the best point under
    Deb's rules, and records one history entry per call (one call per generation)."""

    def __init__(self, problem: Problem, bound: float) -> None:
        self.problem = problem
        self.bound = bound
        self.nfev = 0
        self.best_x: Array | None = None
        self.best_cost = math.inf
        self.best_violation = math.inf
        self.history_cost: list[float] = []
        self.history_violation: list[float] = []
        self.history_nfev: list[int] = []

    def __call__(self, genes: Array) -> Array:
        genes = np.clip(np.asarray(genes, dtype=float), 0.0, 1.0)
        ev = self.problem.evaluate(genes)
        self.nfev += len(genes)
        score = penalised(ev.cost, ev.violation, self.bound)
        i = int(np.argmin(score))
        if self.best_x is None or deb_better_one(
            float(ev.cost[i]), float(ev.violation[i]), self.best_cost, self.best_violation
        ):
            self.best_x = genes[i].copy()
            self.best_cost = float(ev.cost[i])
            self.best_violation = float(ev.violation[i])
        self.history_cost.append(self.best_cost)
        self.history_violation.append(self.best_violation)
        self.history_nfev.append(self.nfev)
        return score

    def result(self, algorithm: str, seed: int, started: float, *, skip: int = 0) -> RunResult:
        """The run's result; `skip` drops the first calls (an initial population)."""
        assert self.best_x is not None
        return RunResult(
            algorithm=algorithm,
            seed=seed,
            cost=self.best_cost,
            violation=self.best_violation,
            feasible=self.best_violation <= FEASIBLE_TOL,
            evaluations=self.nfev,
            generations=len(self.history_cost) - skip,
            history_cost=tuple(self.history_cost[skip:]),
            history_violation=tuple(self.history_violation[skip:]),
            history_evaluations=tuple(self.history_nfev[skip:]),
            genes=tuple(float(g) for g in self.best_x),
            wall_time_s=time.perf_counter() - started,
            waypoints_enu_m=_waypoints(self.problem.to_x(self.best_x)),
        )


# -- one run -----------------------------------------------------------------------------


def run_one(
    problem: Problem, algorithm: str, seed: int, budget: Budget, *, bound: float | None = None
) -> RunResult:
    """Run `algorithm` once on `problem` with `seed`, within `budget`."""
    if algorithm not in ALGORITHMS:
        raise InputError(
            f"expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}", field="algorithm"
        )
    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    if algorithm in PLANNER_ALGORITHMS:
        return _run_planner_de(problem, algorithm, seed, budget, rng, started)
    if bound is None:
        bound = feasible_cost_bound(problem)
    recorder = _Recorder(problem, bound)
    if algorithm == "scipy-de":
        _run_scipy_de(problem, budget, rng, recorder)
        return recorder.result(algorithm, seed, started, skip=1)
    _run_cmaes(problem, budget, rng, recorder)
    return recorder.result(algorithm, seed, started)


def _run_planner_de(
    problem: Problem,
    algorithm: str,
    seed: int,
    budget: Budget,
    rng: np.random.Generator,
    started: float,
) -> RunResult:
    p = problem.scenario.planner
    generations = budget.generations
    if budget.evaluations is not None:
        # Every generation costs at least NP evaluations: the budget, not this, stops it.
        generations = budget.evaluations // p.population + 1
    settings = p.model_copy(
        update={
            "algorithm": algorithm,
            "seed": seed,
            "generations": generations,
            "max_evaluations": budget.evaluations,
        }
    )
    result = make_solver(problem, settings, rng=rng).solve()
    return RunResult(
        algorithm=algorithm,
        seed=seed,
        cost=result.fun,
        # Reported on the normalised sum for every algorithm (the paper's select on the
        # raw one: planner.PAPER_ALGORITHMS), so runs compare alike.
        violation=float(problem.evaluate_points(result.x[None]).violation[0]),
        feasible=result.feasible,
        evaluations=result.nfev,
        generations=result.nit,
        history_cost=result.history_cost,
        history_violation=result.history_violation,
        history_evaluations=result.history_nfev,
        genes=tuple(float(g) for g in result.genes),
        wall_time_s=time.perf_counter() - started,
        waypoints_enu_m=_waypoints(result.x),
    )


def _waypoints(points: Array) -> tuple[tuple[float, float, float], ...]:
    return tuple((float(x), float(y), float(z)) for x, y, z in np.asarray(points))


def _generations_within(budget: Budget, population: int) -> int:
    """Generations after an initial population of NP that fit the budget."""
    if budget.evaluations is None:
        return budget.generations
    return max((budget.evaluations - population) // population, 0)


def _run_scipy_de(
    problem: Problem, budget: Budget, rng: np.random.Generator, recorder: _Recorder
) -> None:
    from scipy.optimize import differential_evolution

    p = problem.scenario.planner
    d = problem.dimension
    generations = _generations_within(budget, p.population)
    init = rng.random((p.population, d))  # the population size is init's row count
    differential_evolution(
        lambda x: recorder(x.T),  # vectorized: x is (D, S)
        bounds=[(0.0, 1.0)] * d,
        strategy="rand1bin",
        maxiter=max(generations, 1) if generations else 0,
        init=init,
        mutation=p.F,
        recombination=p.CR,
        rng=rng,
        polish=False,
        vectorized=True,
        updating="deferred",
        tol=0.0,
        atol=0.0,
    )


def _run_cmaes(
    problem: Problem, budget: Budget, rng: np.random.Generator, recorder: _Recorder
) -> None:
    import cma

    p = problem.scenario.planner
    d = problem.dimension
    lam = p.population
    if budget.evaluations is None:
        generations = budget.generations
        limit = math.inf
    else:
        generations = budget.evaluations // lam
        limit = budget.evaluations
    done = 0
    while done < generations and recorder.nfev + lam <= limit:
        # cma seeds numpy's global generator from its `seed` option; drawing that seed
        # from the run's own generator keeps the run reproducible in any process.
        opts = {
            "bounds": [0.0, 1.0],
            "popsize": lam,
            "seed": int(rng.integers(1, 2**31 - 1)),
            "verbose": -9,
            "CMA_diagonal": False,
        }
        es = cma.CMAEvolutionStrategy(rng.random(d), CMA_SIGMA0, opts)
        best, stalled = math.inf, 0
        while not es.stop() and done < generations and recorder.nfev + lam <= limit:
            solutions = es.ask()
            scores = recorder(np.asarray(solutions))
            es.tell(solutions, scores.tolist())
            done += 1
            # cma's own stopping rules do not fire while it creeps along a violation
            # plateau outside the feasible region; a stalled restart is cut short.
            low = float(scores.min())
            if low < best - 1e-9 * abs(best) or not math.isfinite(best):
                best, stalled = low, 0
            else:
                stalled += 1
                if stalled >= CMA_STALL_GENERATIONS:
                    break


# -- many runs ---------------------------------------------------------------------------


def _setup(scenario: Scenario) -> tuple[Problem, float]:
    problem = Problem.from_scenario(scenario)
    return problem, feasible_cost_bound(problem)


def _work(context: tuple[Problem, float], algorithm: str, seed: int, budget: Budget) -> RunResult:
    problem, bound = context
    return run_one(problem, algorithm, seed, budget, bound=bound)


def run_all(
    scenario: Scenario,
    algorithms: Sequence[str],
    seeds: Sequence[int],
    budget: Budget,
    *,
    workers: int = 1,
    progress: Callable[[RunResult], None] | None = None,
    executor: Executor | None = None,
) -> list[RunResult]:
    """Every algorithm on every seed, on `executor` (default: `workers` local processes);
    results in (algorithm, seed) order whatever order they finished in."""
    tasks = [(a, s, budget) for a in algorithms for s in seeds]
    return (executor or LocalProcesses(workers)).map(
        _work,
        tasks,
        setup=_setup,
        setup_args=(scenario,),
        progress=progress,
        describe=lambda t: f"{t[0]} seed {t[1]} on {scenario.name}",
    )


# -- statistics --------------------------------------------------------------------------


def vargha_delaney_a12(x: Iterable[float], y: Iterable[float]) -> float:
    """P(X < Y) + P(X = Y) / 2: the chance a run of x ends lower (better) than one of y."""
    a = np.asarray(list(x), dtype=float)
    b = np.asarray(list(y), dtype=float)
    less = np.sum(a[:, None] < b[None, :])
    ties = np.sum(a[:, None] == b[None, :])
    return float((less + 0.5 * ties) / (len(a) * len(b)))


def rank_sum_p(x: Iterable[float], y: Iterable[float]) -> float:
    """Two-sided Wilcoxon rank-sum p-value (scipy's Mann-Whitney U: same test, ties
    handled); 1.0 when every value is equal, where the test is undefined."""
    from scipy.stats import mannwhitneyu

    a = np.asarray(list(x), dtype=float)
    b = np.asarray(list(y), dtype=float)
    if np.all(a == a[0]) and np.all(b == a[0]):
        return 1.0
    return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)


@dataclass(frozen=True, kw_only=True)
class AlgorithmSummary:
    algorithm: str
    runs: tuple[RunResult, ...]
    score: tuple[float, ...]  # Deb-equivalent final value of each run, for ranking
    feasible_rate: float
    median: float  # statistics of the final cost over the feasible runs (NaN if none)
    mean: float
    std: float
    best: float
    worst: float
    evaluations_median: float
    generations_median: float
    p_value: float | None = None  # rank-sum against the reference (None for itself)
    a12: float | None = None  # A12 of the reference against this one: > 0.5, reference better


@dataclass(frozen=True, kw_only=True)
class Comparison:
    scenario: Scenario
    budget: Budget
    seeds: tuple[int, ...]
    bound: float
    summaries: tuple[AlgorithmSummary, ...]
    wall_time_s: float
    workers: int
    reference: str = REFERENCE  # the algorithm the p-values and A12 are against
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self, algorithm: str) -> AlgorithmSummary:
        return next(s for s in self.summaries if s.algorithm == algorithm)


def summarise(
    scenario: Scenario,
    runs: Sequence[RunResult],
    budget: Budget,
    *,
    bound: float,
    wall_time_s: float = 0.0,
    workers: int = 1,
) -> Comparison:
    """Per-algorithm statistics and the tests against the reference (`reference_of`: the
    default planner when it is compared, else chaotic DE, else the first).

    Statistics of cost are over the feasible runs; the rank tests use every run's
    Deb-equivalent score, so a run that found no feasible path ranks below all that did.
    """
    algorithms = list(dict.fromkeys(r.algorithm for r in runs))
    seeds = tuple(dict.fromkeys(r.seed for r in runs))
    reference = reference_of(algorithms)
    # The bound is over the paper encoding's box; the default planner searches a larger
    # one, so raise it above every feasible cost actually found.
    found = [r.cost for r in runs if r.violation <= FEASIBLE_TOL and math.isfinite(r.cost)]
    if found:
        bound = max(bound, max(found) * (1.0 + 1e-6) + 1.0)
    scores: dict[str, Array] = {}
    partial: list[dict[str, Any]] = []
    for a in algorithms:
        mine = tuple(r for r in runs if r.algorithm == a)
        cost = np.array([r.cost for r in mine])
        viol = np.array([r.violation for r in mine])
        scores[a] = penalised(cost, viol, bound)
        ok = cost[viol <= FEASIBLE_TOL]
        stats = (
            (np.median(ok), np.mean(ok), np.std(ok, ddof=1) if len(ok) > 1 else 0.0,
             np.min(ok), np.max(ok))
            if len(ok) else (math.nan,) * 5
        )  # fmt: skip
        partial.append(
            {
                "algorithm": a,
                "runs": mine,
                "score": tuple(float(v) for v in scores[a]),
                "feasible_rate": float(len(ok) / len(mine)),
                "median": float(stats[0]),
                "mean": float(stats[1]),
                "std": float(stats[2]),
                "best": float(stats[3]),
                "worst": float(stats[4]),
                "evaluations_median": float(np.median([r.evaluations for r in mine])),
                "generations_median": float(np.median([r.generations for r in mine])),
            }
        )
    summaries = []
    for item in partial:
        a = item["algorithm"]
        if a != reference:
            item["p_value"] = rank_sum_p(scores[reference], scores[a])
            item["a12"] = vargha_delaney_a12(scores[reference], scores[a])
        summaries.append(AlgorithmSummary(**item))
    return Comparison(
        scenario=scenario,
        budget=budget,
        seeds=seeds,
        bound=bound,
        summaries=tuple(summaries),
        wall_time_s=wall_time_s,
        workers=workers,
        reference=reference,
    )


def compare(
    scenario: Scenario,
    algorithms: Sequence[str],
    seeds: Sequence[int],
    budget: Budget,
    *,
    workers: int = 1,
    progress: Callable[[RunResult], None] | None = None,
    executor: Executor | None = None,
) -> Comparison:
    """Run the comparison (on `executor`, default `workers` local processes) and
    summarise it."""
    unknown = [a for a in algorithms if a not in ALGORITHMS]
    if unknown:
        raise InputError(
            f"unknown algorithm(s) {', '.join(unknown)}; expected some of {', '.join(ALGORITHMS)}",
            field="--algorithms",
        )
    started = time.perf_counter()
    where = executor or LocalProcesses(workers)
    runs = run_all(scenario, algorithms, seeds, budget, progress=progress, executor=where)
    problem = Problem.from_scenario(scenario)
    bound = feasible_cost_bound(problem)
    comparison = summarise(
        scenario,
        runs,
        budget,
        bound=bound,
        wall_time_s=time.perf_counter() - started,
        workers=where.workers,
    )
    comparison.extra["lower_bound"] = lower_bound(problem, search_box(problem))
    return comparison


def outliers(summary: AlgorithmSummary) -> tuple[int, ...]:
    """The seeds of an algorithm's feasible runs far from its others: costing more than
    OUTLIER_RATIO times its median."""
    if not math.isfinite(summary.median):
        return ()
    return tuple(
        r.seed for r in summary.runs if r.feasible and r.cost > OUTLIER_RATIO * summary.median
    )


def warnings_of(comparison: Comparison) -> list[str]:
    """What a comparison's table alone would leave unsaid: algorithms far from the lower
    bound, runs far from the algorithm's other runs, algorithms that found nothing."""
    bound = comparison.extra.get("lower_bound")
    out = []
    for s in comparison.summaries:
        label = LABELS[s.algorithm]
        if s.feasible_rate == 0:
            out.append(f"{label}: no feasible run")
            continue
        if bound and (s.median - bound) / abs(bound) > FAR_GAP:
            out.append(
                f"{label}: median {s.median:.1f} is {100 * (s.median - bound) / abs(bound):.0f} % "
                f"above the lower bound {bound:.1f}"
            )
        if far := outliers(s):
            seeds = ", ".join(map(str, far))
            out.append(f"{label}: seed(s) {seeds} cost more than {OUTLIER_RATIO:g} x its median")
    return out


def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)), 8))


# -- outputs -----------------------------------------------------------------------------


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else value


def comparison_to_json(comparison: Comparison) -> dict[str, Any]:
    s = comparison.scenario
    p = s.planner
    algorithms: dict[str, Any] = {}
    bound = comparison.extra.get("lower_bound")
    for summ in comparison.summaries:
        algorithms[summ.algorithm] = {
            "label": LABELS[summ.algorithm],
            "feasible_rate": summ.feasible_rate,
            "median": _finite(summ.median),
            "mean": _finite(summ.mean),
            "std": _finite(summ.std),
            "best": _finite(summ.best),
            "worst": _finite(summ.worst),
            "evaluations_median": summ.evaluations_median,
            "generations_median": summ.generations_median,
            "gap_median": None
            if bound is None or not math.isfinite(summ.median)
            else (summ.median - bound) / abs(bound),
            "outlier_seeds": list(outliers(summ)),
            "vs_" + comparison.reference: None
            if summ.p_value is None
            else {"rank_sum_p": summ.p_value, "a12": summ.a12},
            "runs": [r.to_json() for r in summ.runs],
        }
    return {
        "scenario": s.name,
        "scenario_file": s.source,
        "budget": {
            "mode": comparison.budget.mode,
            "generations": comparison.budget.generations,
            "evaluations": comparison.budget.evaluations,
        },
        "settings": {
            "population": p.population,
            "F": p.F,
            "CR": p.CR,
            "dimension": 2 * p.waypoints,
            "chaotic": p.chaotic.model_dump(),
        },
        "seeds": list(comparison.seeds),
        "reference": comparison.reference,
        "tests": {
            "rank_sum": "two-sided Wilcoxon rank-sum (scipy.stats.mannwhitneyu) on the final "
            "Deb-equivalent score of each run",
            "a12": "Vargha-Delaney A12 of the reference against each algorithm: the chance "
            "a reference run ends lower; above 0.5 the reference is better",
        },
        "constraint_penalty_bound": comparison.bound,
        "lower_bound": bound,
        "warnings": warnings_of(comparison),
        "workers": comparison.workers,
        "wall_time_s": comparison.wall_time_s,
        "algorithms": algorithms,
    }


def _num(value: float | None, digits: int = 1) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.{digits}f}"


def _p(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.2e}" if value < 1e-3 else f"{value:.3f}"


def comparison_table(comparison: Comparison) -> str:
    """The comparison as a Markdown table, with a line saying how it was run."""
    b = comparison.budget
    p = comparison.scenario.planner
    ref = LABELS[comparison.reference]
    how = (
        f"{b.generations} generations each"
        if b.evaluations is None
        else f"a budget of {b.evaluations} evaluations each"
    )
    lines = [
        f"Scenario `{comparison.scenario.name}`, {len(comparison.seeds)} seeds "
        f"({comparison.seeds[0]}..{comparison.seeds[-1]}), NP = {p.population}, "
        f"F = {p.F}, CR = {p.CR}, {how}.",
        "",
        "| algorithm | feasible | median | mean | std | best | worst | evaluations "
        f"| generations | p vs {ref} | A12 ({ref} better) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in comparison.summaries:
        n = len(s.runs)
        lines.append(
            f"| {LABELS[s.algorithm]} | {round(s.feasible_rate * n)}/{n} | {_num(s.median)} "
            f"| {_num(s.mean)} | {_num(s.std)} | {_num(s.best)} | {_num(s.worst)} "
            f"| {s.evaluations_median:.0f} | {s.generations_median:.0f} | {_p(s.p_value)} "
            f"| {_num(s.a12, 2)} |"
        )
    lines += [
        "",
        "Cost statistics are over the feasible runs. p: two-sided Wilcoxon rank-sum "
        "(scipy.stats.mannwhitneyu) on every run's final Deb-equivalent score. "
        f"A12: the chance a {ref} run ends lower than one of the other.",
    ]
    if (bound := comparison.extra.get("lower_bound")) is not None:
        lines.append(f"Lower bound (no path costs less): {bound:.1f}.")
    lines += [f"WARNING: {w}" for w in warnings_of(comparison)]
    return "\n".join(lines) + "\n"


def best_run(summary: AlgorithmSummary) -> RunResult:
    """The run with the lowest Deb-equivalent score (first seed of equals)."""
    return summary.runs[int(np.argmin(summary.score))]


def convergence_curves(
    runs: Sequence[RunResult], *, axis: str, grid: Array | None = None
) -> tuple[Array, Array, Array, Array]:
    """(x, q25, median, q75) of the best feasible cost across runs, against generation
    (`axis="generation"`) or evaluations (`axis="evaluations"`, step functions sampled on
    `grid`). A run still without a feasible path counts as worse than any that has one;
    a quantile that falls on such runs is NaN (not drawn)."""
    if axis == "generation":
        length = max(len(r.history_cost) for r in runs)
        x = np.arange(1, length + 1, dtype=float)
        table = np.full((len(runs), length), np.inf)
        for i, r in enumerate(runs):
            c = np.where(np.array(r.history_violation) <= FEASIBLE_TOL, r.history_cost, np.inf)
            table[i, : len(c)] = c
            table[i, len(c) :] = c[-1] if len(c) else np.inf
    else:
        if grid is None:
            top = max(r.history_evaluations[-1] for r in runs)
            grid = np.linspace(0, top, 400)
        x = np.asarray(grid, dtype=float)
        table = np.full((len(runs), len(x)), np.inf)
        for i, r in enumerate(runs):
            ev = np.asarray(r.history_evaluations, dtype=float)
            c = np.where(np.array(r.history_violation) <= FEASIBLE_TOL, r.history_cost, np.inf)
            k = np.searchsorted(ev, x, side="right") - 1
            table[i] = np.where(k >= 0, c[np.clip(k, 0, None)], np.inf)
    with np.errstate(invalid="ignore"):  # inf - inf between two infeasible runs: NaN
        q = np.quantile(table, [0.25, 0.5, 0.75], axis=0, method="linear")
    q = np.where(np.isfinite(q), q, np.nan)
    return x, q[0], q[1], q[2]

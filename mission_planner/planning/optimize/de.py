"""Classic differential evolution, DE/rand/1/bin (the paper's eqs. 5-7), as a template.

The solver is an iterator: each `next()` advances one generation, so a single generation
can be run and tested. Subclasses change the algorithm only by overriding the hooks
`after_selection` and `after_generation` (chaotic DE does). The population is held
normalised to [0, 1]^D and evaluated in one vectorised call per step; the problem maps
genes to its own space. Constraints are handled by Deb's feasibility rules.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mission_planner.planning.cost import FEASIBLE_TOL, Evaluation

Array = NDArray[np.float64]


class Problem(Protocol):
    """What an optimizer needs: a dimension and a vectorised evaluation of genes in [0, 1]."""

    @property
    def dimension(self) -> int: ...

    def evaluate(self, genes: Array) -> Evaluation: ...


@dataclass(frozen=True, eq=False)
class FunctionProblem:
    """An unconstrained vectorised function f(x: (NP, D)) -> (NP,) over box bounds."""

    func: Callable[[Array], Array]
    lower: Array
    upper: Array

    @property
    def dimension(self) -> int:
        return int(np.size(self.lower))

    def to_x(self, genes: Array) -> Array:
        return self.lower + genes * (self.upper - self.lower)

    def evaluate(self, genes: Array) -> Evaluation:
        cost = np.asarray(self.func(self.to_x(genes)), dtype=float)
        return Evaluation(cost=cost, violation=np.zeros(cost.shape))


def deb_better(cost_a: Array, viol_a: Array, cost_b: Array, viol_b: Array) -> NDArray[np.bool_]:
    """Deb's rules, elementwise: is a strictly better than b?

    Feasible beats infeasible; of two feasible, the lower cost wins; of two infeasible,
    the smaller violation wins.
    """
    feas_a = viol_a <= FEASIBLE_TOL
    feas_b = viol_b <= FEASIBLE_TOL
    both = feas_a & feas_b
    return np.where(
        both, cost_a < cost_b, np.where(feas_a != feas_b, feas_a, (~feas_a) & (viol_a < viol_b))
    )


def deb_better_one(cost_a: float, viol_a: float, cost_b: float, viol_b: float) -> bool:
    """`deb_better` for two single points, without array overhead."""
    feas_a, feas_b = viol_a <= FEASIBLE_TOL, viol_b <= FEASIBLE_TOL
    if feas_a and feas_b:
        return cost_a < cost_b
    if feas_a != feas_b:
        return feas_a
    return viol_a < viol_b


@dataclass(frozen=True, kw_only=True)
class GenerationInfo:
    """What a progress callback sees after each generation."""

    generation: int
    max_generations: int
    evaluations: int
    best_cost: float
    best_violation: float


@dataclass(frozen=True, kw_only=True)
class OptimizeResult:
    x: Array  # best genes, in [0, 1]^D
    fun: float  # its cost
    violation: float  # its summed constraint shortfall (0 when feasible)
    feasible: bool
    nfev: int  # every evaluation made, chaotic ones included
    nit: int  # generations run
    success: bool
    message: str
    history_cost: tuple[float, ...] = field(default=())  # best cost after each generation
    history_violation: tuple[float, ...] = field(default=())
    history_nfev: tuple[int, ...] = field(default=())


class DifferentialEvolution(Iterator[GenerationInfo]):
    """DE/rand/1/bin with Deb's feasibility rules and an elitist record of the best."""

    name = "de"

    def __init__(
        self,
        problem: Problem,
        *,
        rng: np.random.Generator,
        population: int = 60,
        F: float = 0.5,
        CR: float = 0.9,
        max_generations: int = 200,
        max_evaluations: int | None = None,
        callback: Callable[[GenerationInfo], bool | None] | None = None,
    ) -> None:
        if population < 4:
            raise ValueError("DE/rand/1 needs a population of at least 4")
        self.problem = problem
        self.rng = rng
        self.size = population
        self.F = F
        self.CR = CR
        self.max_generations = max_generations
        self.max_evaluations = max_evaluations
        self.callback = callback
        self.dimension = problem.dimension
        self.generation = 0
        self.nfev = 0
        self.stopped_by_callback = False
        self.history_cost: list[float] = []
        self.history_violation: list[float] = []
        self.history_nfev: list[int] = []
        self.setup()

    # -- template ------------------------------------------------------------------------

    def setup(self) -> None:
        """Step 3: a random initial population, evaluated."""
        self.population = self.rng.random((self.size, self.dimension))
        ev = self.evaluate(self.population)
        self.cost, self.violation = ev.cost.copy(), ev.violation.copy()
        best = self.best_index()
        self.best_x = self.population[best].copy()
        self.best_cost = float(self.cost[best])
        self.best_violation = float(self.violation[best])

    def evaluate(self, genes: Array) -> Evaluation:
        ev = self.problem.evaluate(genes)
        self.nfev += len(genes)
        self.consider(genes, ev.cost, ev.violation)
        return ev

    def consider(self, genes: Array, cost: Array, violation: Array) -> None:
        """Keep the best point ever evaluated, whatever later steps do to the population."""
        if len(genes) == 0:
            return
        i = _deb_argmin(cost, violation)
        if not hasattr(self, "best_x") or deb_better_one(
            float(cost[i]), float(violation[i]), self.best_cost, self.best_violation
        ):
            self.best_x = genes[i].copy()
            self.best_cost = float(cost[i])
            self.best_violation = float(violation[i])

    def best_index(self) -> int:
        return _deb_argmin(self.cost, self.violation)

    def remaining_evaluations(self) -> int | None:
        return None if self.max_evaluations is None else self.max_evaluations - self.nfev

    def done(self) -> bool:
        if self.stopped_by_callback or self.generation >= self.max_generations:
            return True
        left = self.remaining_evaluations()
        return left is not None and left < self.size

    def propose(self) -> Array:
        """Eqs. (5)-(6): rand/1 mutation, then binomial crossover with one forced gene."""
        n, d = self.size, self.dimension
        x = self.population
        # Three distinct partners per target, none equal to the target itself.
        picks = np.argsort(self.rng.random((n, n - 1)), axis=1)[:, :3]
        picks += picks >= np.arange(n)[:, None]
        r1, r2, r3 = picks[:, 0], picks[:, 1], picks[:, 2]
        mutant = x[r1] + self.F * (x[r2] - x[r3])
        # A gene pushed out of [0, 1] is drawn again inside it, as scipy does.
        outside = (mutant < 0.0) | (mutant > 1.0)
        mutant[outside] = self.rng.random(np.count_nonzero(outside))
        cross = self.rng.random((n, d)) <= self.CR
        cross[np.arange(n), self.rng.integers(0, d, size=n)] = True
        return np.where(cross, mutant, x)

    def step(self) -> GenerationInfo:
        """Steps 4-7 of the paper: one generation."""
        trial = self.propose()
        ev = self.evaluate(trial)
        # Eq. (7), under Deb's rules: the trial replaces its target only if strictly better.
        won = deb_better(ev.cost, ev.violation, self.cost, self.violation)
        self.population[won] = trial[won]
        self.cost[won] = ev.cost[won]
        self.violation[won] = ev.violation[won]
        self.after_selection(won)
        self.after_generation()
        self.generation += 1
        self.history_cost.append(self.best_cost)
        self.history_violation.append(self.best_violation)
        self.history_nfev.append(self.nfev)
        info = GenerationInfo(
            generation=self.generation,
            max_generations=self.max_generations,
            evaluations=self.nfev,
            best_cost=self.best_cost,
            best_violation=self.best_violation,
        )
        if self.callback is not None and self.callback(info):
            self.stopped_by_callback = True
        return info

    def after_selection(self, won: NDArray[np.bool_]) -> None:
        """Hook: called with the mask of targets that were replaced this generation."""

    def after_generation(self) -> None:
        """Hook: called once the population of the new generation is settled."""

    # -- iteration -----------------------------------------------------------------------

    def __next__(self) -> GenerationInfo:
        if self.done():
            raise StopIteration
        return self.step()

    def solve(self) -> OptimizeResult:
        for _ in self:
            pass
        if self.stopped_by_callback:
            message = "stopped by the progress callback"
        elif self.generation >= self.max_generations:
            message = f"reached {self.max_generations} generations"
        else:
            message = f"reached the budget of {self.max_evaluations} evaluations"
        feasible = self.best_violation <= FEASIBLE_TOL
        return OptimizeResult(
            x=self.best_x.copy(),
            fun=self.best_cost,
            violation=self.best_violation,
            feasible=feasible,
            nfev=self.nfev,
            nit=self.generation,
            success=not self.stopped_by_callback,
            message=message,
            history_cost=tuple(self.history_cost),
            history_violation=tuple(self.history_violation),
            history_nfev=tuple(self.history_nfev),
        )


def _deb_argmin(cost: Array, violation: Array) -> int:
    """Index of the best point under Deb's rules (the first of equals)."""
    feasible = violation <= FEASIBLE_TOL
    if feasible.any():
        return int(np.argmin(np.where(feasible, cost, np.inf)))
    return int(np.argmin(violation))

"""Classic differential evolution, DE/rand/1/bin (the paper's eqs. 5-7), as a template.

The solver is driven by `ask()` (the next genes to evaluate) and `tell(evaluation)`;
`step()` asks, evaluates and tells until one generation is complete, and the solver is an
iterator over generations. Constructing one evaluates and draws nothing: the initial
population is the first batch asked. Subclasses change the algorithm only through the
hooks `setup`, `after_selection` and `after_generation`; the last may ask for further
batches, which go through ask/tell like the trial vectors (chaotic DE does). The
population is held normalised to [0, 1]^D and each batch is evaluated in one vectorised
call; the problem maps genes to its own space. Constraints are handled by Deb's rules.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mission_planner.errors import InputError
from mission_planner.planning.cost import FEASIBLE_TOL, Evaluation

Array = NDArray[np.float64]


class Objective(Protocol):
    """What an optimizer needs: the number of genes, a vectorised evaluation of genes
    (NP, D) in [0, 1], and the map from genes to the problem's own space (the result's x)."""

    @property
    def dimension(self) -> int: ...

    def evaluate(self, genes: Array) -> Evaluation: ...

    def to_x(self, genes: Array) -> Array: ...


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
        """Genes (..., D) in [0, 1] -> points (..., D) within the bounds."""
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


# A hook's further batches within a generation: yields genes, is sent their evaluation.
Batches = Generator[Array, Evaluation, None]
# A stretch of the run that asks for batches, as Batches, and returns the generation's
# summary (None for the initial population).
Phase = Generator[Array, Evaluation, GenerationInfo | None]


@dataclass(frozen=True, kw_only=True, eq=False)
class OptimizeResult:
    """A run's outcome, named as scipy's `OptimizeResult` where the two agree."""

    x: Array  # the best point, in the problem's own space: problem.to_x(genes)
    genes: Array  # the same point as genes in [0, 1]^D
    fun: float  # its cost
    violation: float  # its summed constraint shortfall (0 when feasible)
    feasible: bool
    nfev: int  # every evaluation made, chaotic ones included
    nit: int  # generations run
    success: bool  # a feasible point was found, and no callback stopped the run
    message: str  # why the run stopped, and whether a feasible point was found
    stop_reason: str  # why the run stopped, alone
    # The final population (genes, as scipy's `population`, and its costs and violations,
    # as `population_energies`). The best point ever found need not be in it.
    population_genes: Array  # (NP, D)
    population_cost: Array  # (NP,)
    population_violation: Array  # (NP,)
    history_cost: tuple[float, ...] = field(default=())  # best cost after each generation
    history_violation: tuple[float, ...] = field(default=())
    history_nfev: tuple[int, ...] = field(default=())


class DifferentialEvolution(Iterator[GenerationInfo]):
    """DE/rand/1/bin with Deb's feasibility rules and an elitist record of the best.

    Driving it by hand, with any evaluator::

        while not solver.done():
            genes = solver.ask()
            solver.tell(Evaluation(cost=..., violation=...))  # one entry per row of genes
        result = solver.result()

    gives, for the same generator state, exactly what `solve()` gives.
    """

    name = "de"

    def __init__(
        self,
        problem: Objective,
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
            raise InputError(
                f"DE/rand/1 needs a population of at least 4, got {population}", field="population"
            )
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
        self.initialized = False  # the initial population has been told
        self.population: Array = np.empty((0, self.dimension))
        self.cost: Array = np.empty(0)
        self.violation: Array = np.empty(0)
        self.best_genes: Array | None = None
        self.best_cost = math.inf
        self.best_violation = math.inf
        self.history_cost: list[float] = []
        self.history_violation: list[float] = []
        self.history_nfev: list[int] = []
        self._phase: Phase | None = None  # the initial population or a generation under way
        self._asked: Array | None = None  # the batch handed out by ask(), awaiting tell()

    # -- ask / tell ----------------------------------------------------------------------

    def ask(self) -> Array:
        """The next genes to evaluate, (k, D) in [0, 1]: the initial population first, then
        each generation's NP trial vectors followed by whatever batches the subclass adds.

        Asking again before telling returns the same batch. Termination is not checked
        here (see `done`)."""
        if self._asked is None:
            self._phase = self._initial() if not self.initialized else self._generation()
            self._asked = next(self._phase)
        return self._asked.copy()

    def tell(self, evaluation: Evaluation) -> GenerationInfo | None:
        """Take the cost and violation of the batch last asked, one entry per row.

        Returns the generation's summary when this batch completed a generation (the
        callback has then been called), else None."""
        genes = self._asked
        if genes is None or self._phase is None:
            raise RuntimeError("tell() without a batch asked: call ask() first")
        cost = np.asarray(evaluation.cost, dtype=float)
        violation = np.asarray(evaluation.violation, dtype=float)
        if cost.shape != (len(genes),) or violation.shape != (len(genes),):
            raise ValueError(
                f"tell() expects cost and violation of shape ({len(genes)},) for the "
                f"{len(genes)} genes asked; got {cost.shape} and {violation.shape}"
            )
        self._asked = None
        self.nfev += len(genes)
        self.consider(genes, cost, violation)
        try:
            self._asked = self._phase.send(Evaluation(cost=cost, violation=violation))
        except StopIteration as finished:
            self._phase = None
            info: GenerationInfo | None = finished.value
            return info
        return None

    def step(self) -> GenerationInfo:
        """One generation (steps 4-7 of the paper): ask, evaluate, tell, until every batch
        of the generation is told. The first step evaluates the initial population first.
        Termination is not checked here (the iterator and `solve` do)."""
        while True:
            info = self.tell(self.problem.evaluate(self.ask()))
            if info is not None:
                return info

    def done(self) -> bool:
        """Whether the run has met its end (max generations, the evaluation budget, or the
        callback), judged between generations, once the initial population is told."""
        if self._phase is not None or not self.initialized:
            return False
        if self.stopped_by_callback or self.generation >= self.max_generations:
            return True
        left = self.remaining_evaluations()
        return left is not None and left < self.size

    # -- template ------------------------------------------------------------------------

    def setup(self) -> None:
        """Step 3: draw a random initial population (it is evaluated through ask/tell)."""
        self.population = self.rng.random((self.size, self.dimension))

    def _initial(self) -> Phase:
        self.setup()
        ev = yield self.population
        self.cost, self.violation = ev.cost.copy(), ev.violation.copy()
        self.initialized = True
        return None

    def _generation(self) -> Phase:
        trial = self.propose()
        ev = yield trial
        # Eq. (7), under Deb's rules: the trial replaces its target only if strictly better.
        won = deb_better(ev.cost, ev.violation, self.cost, self.violation)
        self.population[won] = trial[won]
        self.cost[won] = ev.cost[won]
        self.violation[won] = ev.violation[won]
        self.after_selection(won)
        yield from self.after_generation()
        return self._end_generation()

    def _end_generation(self) -> GenerationInfo:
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

    def consider(self, genes: Array, cost: Array, violation: Array) -> None:
        """Keep the best point ever evaluated, whatever later steps do to the population."""
        if len(genes) == 0:
            return
        i = _deb_argmin(cost, violation)
        if self.best_genes is None or deb_better_one(
            float(cost[i]), float(violation[i]), self.best_cost, self.best_violation
        ):
            self.best_genes = genes[i].copy()
            self.best_cost = float(cost[i])
            self.best_violation = float(violation[i])

    def best_index(self) -> int:
        return _deb_argmin(self.cost, self.violation)

    def remaining_evaluations(self) -> int | None:
        return None if self.max_evaluations is None else self.max_evaluations - self.nfev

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

    def after_selection(self, won: NDArray[np.bool_]) -> None:
        """Hook: called with the mask of targets that were replaced this generation."""

    def after_generation(self) -> Batches:
        """Hook: the rest of the generation once selection is done. Yield each further
        batch of genes to evaluate; the yield returns its evaluation."""
        yield from ()

    # -- iteration -----------------------------------------------------------------------

    def __next__(self) -> GenerationInfo:
        if not self.initialized:
            # The initial population is evaluated whatever the limits, as scipy does.
            self.tell(self.problem.evaluate(self.ask()))
        if self.done():
            raise StopIteration
        return self.step()

    def solve(self) -> OptimizeResult:
        for _ in self:
            pass
        return self.result()

    def result(self) -> OptimizeResult:
        """The best point so far and the population as it stands."""
        if self.best_genes is None:
            raise RuntimeError("nothing evaluated yet: ask() and tell() a batch first")
        if self.stopped_by_callback:
            reason = "stopped by the progress callback"
        elif self.generation >= self.max_generations:
            reason = f"reached {self.max_generations} generations"
        elif self.done():
            reason = f"reached the budget of {self.max_evaluations} evaluations"
        else:
            reason = f"not finished: {self.generation} of {self.max_generations} generations run"
        feasible = self.best_violation <= FEASIBLE_TOL
        if feasible:
            found = "a feasible point was found"
        else:
            found = f"no feasible point was found (least violation {self.best_violation:.3g})"
        genes = self.best_genes.copy()
        return OptimizeResult(
            x=self.problem.to_x(genes),
            genes=genes,
            fun=self.best_cost,
            violation=self.best_violation,
            feasible=feasible,
            nfev=self.nfev,
            nit=self.generation,
            success=feasible and not self.stopped_by_callback,
            message=f"{reason}; {found}",
            stop_reason=reason,
            population_genes=self.population.copy(),
            population_cost=self.cost.copy(),
            population_violation=self.violation.copy(),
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

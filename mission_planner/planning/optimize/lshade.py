"""L-SHADE (Tanabe & Fukunaga, "Improving the search performance of SHADE using linear
population size reduction", IEEE CEC 2014), on the project's ask/tell generation loop.

- Success-history adaptation: a memory of H pairs (M_F, M_CR), all 0.5 at first. Each
  target draws a slot r; CR ~ N(M_CR[r], 0.1) clipped to [0, 1] (0 once the slot holds the
  terminal value), F ~ Cauchy(M_F[r], 0.1), drawn again while <= 0, cut at 1. After the
  selection the successful (F, CR) update one slot, in turn, with their Lehmer means
  weighted by the improvement each brought; a slot whose CR reached 0 stays terminal.
- current-to-pbest/1/bin with an archive: v = x_i + F (x_pbest - x_i) + F (x_r1 - x_r2),
  x_pbest one of the best p NP, x_r1 from the population, x_r2 from the population and
  the archive of parents that trials replaced (at most `archive_rate` NP, trimmed at
  random). A mutant gene beyond [0, 1] is put halfway between its target's and the bound.
- Linear population size reduction from the initial NP to `min_population` over the run
  (by evaluations under a budget, else by generations): the worst are dropped.

A trial replaces its target unless it is worse (Deb's rules, ties go to the trial). The
paper weighs each success by |f(u) - f(x)|; here f is the Deb-equivalent penalty (cost
when feasible, a bound B + violation otherwise) as B grows (`improvement`): the trials
that reached feasibility alone, when any did, else the drop in cost or in violation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mission_planner.planning.cost import FEASIBLE_TOL
from mission_planner.planning.optimize.de import (
    Array,
    DifferentialEvolution,
    Objective,
    Phase,
    deb_better,
)

TERMINAL_CR = -1.0  # the paper's "terminal value" of a CR memory slot


def deb_order(cost: Array, violation: Array) -> NDArray[np.intp]:
    """Indices from best to worst under Deb's rules (feasible by cost, then by violation)."""
    feasible = violation <= FEASIBLE_TOL
    return np.lexsort((np.where(feasible, cost, 0.0), np.where(feasible, 0.0, violation)))


def lehmer_mean(values: Array, weights: Array) -> float:
    """sum w s^2 / sum w s, the weights normalised (L-SHADE's weighted Lehmer mean)."""
    w = weights / weights.sum() if weights.sum() > 0 else np.full(len(values), 1 / len(values))
    den = float(np.sum(w * values))
    return float(np.sum(w * values * values)) / den if den > 0 else 0.0


def improvement(cost: Array, violation: Array, new_cost: Array, new_violation: Array) -> Array:
    """|f(u) - f(x)| of L-SHADE's weights, on the Deb-equivalent penalty f = cost when
    feasible, B + violation otherwise, in the limit of a large B: a trial that reaches
    feasibility from an infeasible parent gains B (1 here, every other gain 0), so in a
    generation where any did, they alone set the memory, with equal weights; otherwise
    the gain is the drop in cost (both feasible) or in violation (both infeasible)."""
    feasible, new_feasible = violation <= FEASIBLE_TOL, new_violation <= FEASIBLE_TOL
    reached = new_feasible & ~feasible
    if reached.any():
        return reached.astype(float)
    both = feasible & new_feasible
    return np.abs(np.where(both, cost - new_cost, violation - new_violation))


class LSHADE(DifferentialEvolution):
    """L-SHADE with Deb's rules; `population` is the initial NP (N_init)."""

    name = "lshade"

    def __init__(
        self,
        problem: Objective,
        *,
        memory_size: int = 6,
        archive_rate: float = 2.6,
        p_best: float = 0.11,
        min_population: int = 4,
        **kwargs: Any,
    ) -> None:
        # F and CR are adapted: the fixed ones of classic DE are only the memory's start.
        kwargs.pop("F", None)
        kwargs.pop("CR", None)
        super().__init__(problem, **kwargs)
        self.initial_size = self.size
        self.min_population = min(min_population, self.size)
        self.memory_size = memory_size
        self.archive_rate = archive_rate
        self.p_best = p_best
        self.memory_F = np.full(memory_size, 0.5)
        self.memory_CR = np.full(memory_size, 0.5)
        self.memory_slot = 0
        self.archive: Array = np.empty((0, self.dimension))
        self._F: Array = np.empty(0)
        self._CR: Array = np.empty(0)

    # -- parameters ----------------------------------------------------------------------

    def draw_parameters(self, n: int) -> tuple[Array, Array]:
        slot = self.rng.integers(0, self.memory_size, size=n)
        m_cr = self.memory_CR[slot]
        cr = np.clip(self.rng.normal(m_cr, 0.1), 0.0, 1.0)
        cr[m_cr == TERMINAL_CR] = 0.0
        m_f = self.memory_F[slot]
        f = m_f + 0.1 * np.tan(np.pi * (self.rng.random(n) - 0.5))
        while np.any(bad := f <= 0.0):
            f[bad] = m_f[bad] + 0.1 * np.tan(np.pi * (self.rng.random(int(bad.sum())) - 0.5))
        return np.minimum(f, 1.0), cr

    def update_memory(self, f: Array, cr: Array, gain: Array) -> None:
        if len(f) == 0:
            return
        k = self.memory_slot
        if self.memory_CR[k] == TERMINAL_CR or float(np.max(cr)) == 0.0:
            self.memory_CR[k] = TERMINAL_CR
        else:
            self.memory_CR[k] = lehmer_mean(cr, gain)
        self.memory_F[k] = lehmer_mean(f, gain)
        self.memory_slot = (k + 1) % self.memory_size

    # -- the generation ------------------------------------------------------------------

    def propose(self) -> Array:
        """current-to-pbest/1 with the archive, then binomial crossover."""
        n, d = self.size, self.dimension
        x = self.population
        f, cr = self.draw_parameters(n)
        self._F, self._CR = f, cr
        order = deb_order(self.cost, self.violation)
        top = max(2, round(self.p_best * n))
        pbest = order[self.rng.integers(0, top, size=n)]
        r1 = self.rng.integers(0, n - 1, size=n)
        r1 += r1 >= np.arange(n)
        pool = np.vstack([x, self.archive]) if len(self.archive) else x
        r2 = self._distinct(n, len(pool), r1)
        mutant = x + f[:, None] * (x[pbest] - x) + f[:, None] * (x[r1] - pool[r2])
        low, high = mutant < 0.0, mutant > 1.0
        mutant = np.where(low, x / 2.0, mutant)
        mutant = np.where(high, (x + 1.0) / 2.0, mutant)
        cross = self.rng.random((n, d)) <= cr[:, None]
        cross[np.arange(n), self.rng.integers(0, d, size=n)] = True
        return np.where(cross, mutant, x)

    def _distinct(self, n: int, size: int, r1: NDArray[np.intp]) -> NDArray[np.intp]:
        """One index into a pool of `size` per target, differing from the target and r1."""
        r2 = self.rng.integers(0, size, size=n)
        clash = (r2 == np.arange(n)) | (r2 == r1)
        while np.any(clash):
            r2[clash] = self.rng.integers(0, size, size=int(clash.sum()))
            clash = (r2 == np.arange(n)) | (r2 == r1)
        return r2

    def _generation(self) -> Phase:
        trial = self.propose()
        ev = yield trial
        # The trial replaces its target unless it is worse; a strictly better trial is a
        # success: its F and CR feed the memory, its parent goes to the archive.
        worse = deb_better(self.cost, self.violation, ev.cost, ev.violation)
        better = deb_better(ev.cost, ev.violation, self.cost, self.violation)
        won = ~worse
        gain = improvement(self.cost, self.violation, ev.cost, ev.violation)[better]
        self.archive = np.vstack([self.archive, self.population[better]])
        self.update_memory(self._F[better], self._CR[better], gain)
        self.population[won] = trial[won]
        self.cost[won] = ev.cost[won]
        self.violation[won] = ev.violation[won]
        self.after_selection(better)
        yield from self.after_generation()
        self.reduce_population()
        return self._end_generation()

    def progress(self) -> float:
        """How far the run is, in [0, 1]: by generations, or by evaluations under a budget."""
        done = (self.generation + 1) / max(self.max_generations, 1)
        if self.max_evaluations is not None:
            done = self.nfev / self.max_evaluations
        return min(done, 1.0)

    def reduce_population(self) -> None:
        """Linear population size reduction; the archive shrinks with the population."""
        target = round(
            self.initial_size + (self.min_population - self.initial_size) * self.progress()
        )
        target = max(self.min_population, min(self.size, int(target)))
        if target < self.size:
            keep = np.sort(deb_order(self.cost, self.violation)[:target])
            self.population = self.population[keep]
            self.cost = self.cost[keep]
            self.violation = self.violation[keep]
            self.size = target
        limit = round(self.archive_rate * self.size)
        if len(self.archive) > limit:
            keep = self.rng.choice(len(self.archive), size=limit, replace=False)
            self.archive = self.archive[np.sort(keep)]

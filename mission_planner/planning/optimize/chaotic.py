"""Chaotic DE: classic DE plus the paper's three chaotic mechanisms, each switchable.

1. Chaotic local search (Section V, step 6): after each generation, a series of points
   driven by the logistic map (eq. 8) is spread around the best solution, in the
   normalised space, over a radius that shrinks as the run goes on (by generations, or by
   evaluations under a budget); the best of them
   replaces the best individual when it is better.
2. Chaotic mutation of the non-winners (abstract): a target whose trial lost selection is,
   with probability `loser_rate`, moved by its own logistic-map sequence within
   `loser_radius`, and kept moved only if that is better.
3. Disturbance of the best (abstract): when the population's fitness variance ratio
   (the squared coefficient of variation of the costs of its feasible individuals, once
   they are at least half of it) falls
   below `variance_threshold`, the population has converged; the best individual is then
   displaced by a small chaotic step (`disturbance_scale`) so the search can leave the
   basin. The best point ever found is kept by the solver regardless.
The chaotic evaluations of a generation go out through ask/tell like the trial vectors:
after the NP trials, one batch with the search points and the moved losers, then, if
the population has converged, the one disturbed point. All are counted, and an
evaluation budget truncates them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mission_planner.planning.cost import FEASIBLE_TOL, Evaluation
from mission_planner.planning.optimize.de import (
    Array,
    Batches,
    DifferentialEvolution,
    Objective,
    deb_better_one,
)
from mission_planner.world.scenario import ChaoticSpec

# The logistic map x -> 4x(1 - x) has fixed points 0 and 3/4 and reaches them from 1/4,
# 1/2 and 1; in floating point an orbit can also collapse onto them. All five traps are
# multiples of 1/4: values that come within this distance of one are redrawn.
_GUARD = 1e-9


class LogisticMap:
    """Independent logistic-map sequences (eq. 8) of a given shape, guarded against traps."""

    def __init__(self, rng: np.random.Generator, shape: tuple[int, ...]) -> None:
        self.rng = rng
        self.state = self._draw(shape)
        self._repair()

    def _draw(self, shape: tuple[int, ...] | int) -> Array:
        return self.rng.uniform(0.01, 0.99, size=shape)

    def _repair(self) -> None:
        quarters = 4.0 * self.state
        bad = ~(np.abs(quarters - np.rint(quarters)) >= 4.0 * _GUARD)  # NaN is bad too
        if bad.any():
            self.state[bad] = self._draw(int(np.count_nonzero(bad)))

    def next(self) -> Array:
        """Advance every sequence one step and return the new values, in (0, 1)."""
        self.state = 4.0 * self.state * (1.0 - self.state)
        self._repair()
        return self.state.copy()

    def series(self, count: int) -> Array:
        """`count` successive iterates of the map, stacked: (count, *shape)."""
        return np.stack([self.next() for _ in range(count)])


class ChaoticDE(DifferentialEvolution):
    """DE whose generations end with the chaotic search, loser mutation and disturbance."""

    name = "cde"

    def __init__(
        self, problem: Objective, *, chaotic: ChaoticSpec | None = None, **kwargs: Any
    ) -> None:
        c = chaotic if chaotic is not None else ChaoticSpec()
        self.settings = c
        self.search = c.search
        self.search_points = c.search_points
        self.search_radius = c.search_radius
        self.mutate_losers = c.mutate_losers
        self.loser_rate = c.loser_rate
        self.loser_radius = c.loser_radius
        self.disturbance = c.disturbance
        self.variance_threshold = c.variance_threshold
        self.disturbance_scale = c.disturbance_scale
        self.disturbances = 0
        self._lost: NDArray[np.bool_] | None = None
        super().__init__(problem, **kwargs)

    def setup(self) -> None:
        super().setup()
        # Seeded after the initial population, from the same generator.
        d = self.dimension
        self.search_map = LogisticMap(self.rng, (d,))
        self.loser_map = LogisticMap(self.rng, (self.size, d))
        self.disturb_map = LogisticMap(self.rng, (d,))

    def after_selection(self, won: NDArray[np.bool_]) -> None:
        self._lost = ~won

    def variance_ratio(self) -> float:
        """sigma^2 / mean^2 of the costs of the feasible individuals, once they are at least
        half the population (before that the population has not converged); else inf."""
        feasible = self.violation <= FEASIBLE_TOL
        if np.count_nonzero(feasible) < max(2, self.size // 2):
            return float("inf")
        costs = self.cost[feasible]
        mean = float(np.mean(costs))
        return float(np.var(costs)) / max(mean * mean, 1e-300)

    def progress(self) -> float:
        """How far the run is, in [0, 1]: by generations, or by evaluations under a budget."""
        done = self.generation / max(self.max_generations, 1)
        if self.max_evaluations is not None:
            done = max(done, self.nfev / self.max_evaluations)
        return min(done, 1.0)

    def after_generation(self) -> Batches:
        candidates: list[Array] = []
        slots: list[NDArray[np.intp]] = []  # which individual each candidate competes with
        best = self.best_index()
        if self.search:
            radius = self.search_radius * (1.0 - 0.9 * self.progress())
            waves = self.search_map.series(self.search_points)
            candidates.append(np.clip(self.population[best] + radius * (2 * waves - 1), 0, 1))
            slots.append(np.full(self.search_points, best))
        if self.mutate_losers and self._lost is not None:
            chaos = self.loser_map.next()
            chosen = np.flatnonzero(self._lost & (self.rng.random(self.size) < self.loser_rate))
            chosen = chosen[chosen != best]
            moved = self.population[chosen] + self.loser_radius * (2 * chaos[chosen] - 1)
            candidates.append(np.clip(moved, 0, 1))
            slots.append(chosen)
        if candidates:
            genes = np.concatenate(candidates)
            slot = np.concatenate(slots)
            left = self.remaining_evaluations()
            if left is not None:
                genes, slot = genes[: max(left, 0)], slot[: max(left, 0)]
            if len(genes):
                ev = yield genes
                self._replace_if_better(genes, slot, ev)
        if self.disturbance and self.variance_ratio() < self.variance_threshold:
            yield from self._disturb_best()

    def _replace_if_better(self, genes: Array, slot: NDArray[np.intp], ev: Evaluation) -> None:
        # Several search points compete for the best's slot: take them in order so each
        # slot ends up with the best candidate that beat it.
        for k in range(len(genes)):
            i = slot[k]
            if deb_better_one(
                float(ev.cost[k]),
                float(ev.violation[k]),
                float(self.cost[i]),
                float(self.violation[i]),
            ):
                self.population[i] = genes[k]
                self.cost[i] = ev.cost[k]
                self.violation[i] = ev.violation[k]

    def _disturb_best(self) -> Batches:
        left = self.remaining_evaluations()
        if left is not None and left < 1:
            return
        best = self.best_index()
        step = self.disturbance_scale * (2 * self.disturb_map.next() - 1)
        moved = np.clip(self.population[best] + step, 0, 1)[None, :]
        ev = yield moved
        self.population[best] = moved[0]
        self.cost[best] = ev.cost[0]
        self.violation[best] = ev.violation[0]
        self.disturbances += 1

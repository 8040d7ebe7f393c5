"""The default planner: a relay of two searches over one evaluation budget.

1. L-SHADE on the paper's axis encoding (the raw constraint sum, as `lshade` runs) for
   RELAY_SHARE of the budget: it needs no geometry, so it is the fallback that works
   where no route is found.
2. The seeded L-SHADE (`optimize/seeded.py`) on free waypoints (`PlaneEncoding`) for the
   rest, its initial population half seeds and half random points; the seeds are the grid
   routes (`routes.route_set`: several resolutions and margins, so a gap a coarse grid
   closes stays open on a fine one) and the best points of the first search, so neither
   the routes nor the first search is the only way in.

The relay is driven as any solver (`ask`, `tell`, `done`, `result`, `solve`); the
routes are found when the second search starts and their wall time is kept
(`route_time_s`): they spend no evaluation, but they use the scenario's geometry.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from mission_planner.planning.cost import FEASIBLE_TOL, Evaluation, Problem
from mission_planner.planning.encoding import AxisEncoding, PlaneEncoding
from mission_planner.planning.optimize import (
    LSHADE,
    DifferentialEvolution,
    GenerationInfo,
    OptimizeResult,
    SeededChaoticLSHADE,
)
from mission_planner.planning.optimize.lshade import deb_order
from mission_planner.planning.routes import route_set, route_waypoints, search_box
from mission_planner.world.scenario import PlannerSpec

Array = NDArray[np.float64]

RELAY_SHARE = 0.3  # of the budget for the first search (tuned on training instances)
RELAY_SEEDS = 5  # the first search's best ever and its best distinct survivors


def seeded_problem(
    problem: Problem, extra_points: Array | None = None
) -> tuple[Problem, NDArray[np.float64]]:
    """The default planner's problem: waypoints free in the plane (`PlaneEncoding`) over
    the routes' search box, altitudes over the axis encoding's bands widened to the
    routes' own; and the grid routes (`routes.route_set`), with `extra_points` (waypoint
    paths (k, n + 2, 3)), as genes of that encoding."""
    n = problem.scenario.planner.waypoints
    paths = [route_waypoints(problem, r, n) for r in route_set(problem)]
    if extra_points is not None:
        paths += list(extra_points)
    lo_xy, hi_xy = search_box(problem)
    axis = problem.encoding
    if not isinstance(axis, AxisEncoding):
        raise TypeError("seeded_problem expects a problem on the paper's axis encoding")
    z = np.array([p[:, 2] for p in paths]).ravel() if paths else np.zeros(0)
    low = min(float(axis.altitude_min_m.min()), float(z.min(initial=np.inf)))
    high = max(float(axis.altitude_max_m.max()), float(z.max(initial=-np.inf)))
    high = min(high, problem.scenario.vehicle.max_altitude_m)
    encoding = PlaneEncoding(
        start_m=axis.start_m,
        goal_m=axis.goal_m,
        n_waypoints=n,
        lower_m=np.array([lo_xy[0], lo_xy[1], low]),
        upper_m=np.array([hi_xy[0], hi_xy[1], max(high, low + 1.0)]),
    )
    seeds = encoding.encode(np.array(paths)) if paths else np.empty((0, encoding.dimension))
    return problem.with_encoding(encoding), seeds


class Relay:
    """The default planner's two searches, one after the other, as one solver."""

    name = "lcde"

    def __init__(
        self,
        problem: Problem,
        settings: PlannerSpec,
        *,
        rng: np.random.Generator,
        budget: int,
        callback: Callable[[GenerationInfo], bool | None] | None = None,
        share: float = RELAY_SHARE,
    ) -> None:
        self.base = problem
        self.settings = settings
        self.rng = rng
        self.budget = budget
        self.callback = callback
        first = max(2 * settings.population, round(share * budget))
        self.first: DifferentialEvolution = LSHADE(
            replace(problem, normalised=False),  # as `lshade` runs (planner.RAW_SUM_ALGORITHMS)
            rng=rng,
            population=settings.population,
            max_evaluations=min(first, budget),
            max_generations=budget,
            callback=callback,
        )
        self.second: DifferentialEvolution | None = None
        self.route_time_s = 0.0
        self.first_result: OptimizeResult | None = None

    @property
    def stage(self) -> DifferentialEvolution:
        return self.second if self.second is not None else self.first

    @property
    def problem(self) -> Problem:
        problem = self.stage.problem
        assert isinstance(problem, Problem)
        return problem

    @property
    def nfev(self) -> int:
        return self.first.nfev + (self.second.nfev if self.second is not None else 0)

    def ask(self) -> Array:
        return self.stage.ask()

    def tell(self, evaluation: Evaluation) -> GenerationInfo | None:
        return self.stage.tell(evaluation)

    def done(self) -> bool:
        if self.second is None:
            if not self.first.done():
                return False
            if self.first.stopped_by_callback or self.budget - self.first.nfev < 2:
                return True
            self._start_second()
        assert self.second is not None
        return self.second.done()

    def _start_second(self) -> None:
        first = self.first.result()
        self.first_result = first
        order = deb_order(first.population_cost, first.population_violation)
        survivors = self.first.problem.to_x(first.population_genes[order[: RELAY_SEEDS - 1]])
        extra = np.concatenate([first.x[None], survivors])
        started = time.perf_counter()
        seeded, seeds = seeded_problem(self.base, extra)
        self.route_time_s = time.perf_counter() - started
        left = self.budget - self.first.nfev
        population = min(self.settings.population, max(left // 2, 4))
        self.second = SeededChaoticLSHADE(
            seeded,
            seeds=seeds,
            rng=self.rng,
            population=population,
            max_evaluations=left,
            max_generations=left,
            callback=self.callback,
        )

    def solve(self) -> OptimizeResult:
        while not self.done():
            self.tell(self.problem.evaluate(self.ask()))
        return self.result()

    def result(self) -> OptimizeResult:
        """The better of the two searches' bests (the second starts from the first's, so
        it is that one unless the budget ended the relay before it began), with the
        evaluations and generations of both and their histories end to end."""
        first = self.first.result()
        if self.second is None or not self.second.initialized:
            return first
        second = self.second.result()
        one = float(self.base.evaluate_points(first.x[None]).violation[0])
        keep = second
        if one <= FEASIBLE_TOL and (not second.feasible or first.fun < second.fun):
            keep = first
        reason = second.stop_reason
        if not self.second.stopped_by_callback:
            reason = f"reached the budget of {self.budget} evaluations"
        found = keep.message.split("; ", 1)[-1]
        return replace(
            keep,
            nfev=first.nfev + second.nfev,
            nit=first.nit + second.nit,
            message=f"{reason}; {found}",
            stop_reason=reason,
            history_cost=first.history_cost + second.history_cost,
            history_violation=first.history_violation + second.history_violation,
            history_nfev=first.history_nfev + tuple(first.nfev + e for e in second.history_nfev),
        )

"""Scenario -> Problem -> optimizer -> PlanResult: the planning stage as one function."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mission_planner.planning.cost import CONSTRAINTS, FEASIBLE_TOL, Problem, lower_bound
from mission_planner.planning.optimize import (
    LSHADE,
    ChaoticDE,
    DifferentialEvolution,
    GenerationInfo,
    OptimizeResult,
)
from mission_planner.planning.portfolio import Relay
from mission_planner.planning.routes import search_box
from mission_planner.world.scenario import PlannerSpec, Scenario

# A feasible result more than this share above the lower bound is said to be far from it.
FAR_GAP = 0.5
# "default" names whichever planner is the default: today `lcde`, the relay of L-SHADE on
# the paper's encoding and the seeded chaotic L-SHADE on free waypoints (portfolio.Relay).
DEFAULT_ALGORITHM = "lcde"
ALGORITHMS = ("default", "de", "cde", "lshade", "lcde")
# These adapt their population size, so they run to an evaluation budget: the scenario's
# own, or NP x (generations + 1), what DE spends in its generations.
ADAPTIVE = ("lshade", "lcde")


def resolve(algorithm: str) -> str:
    """An algorithm's own name ("default" -> the default planner's)."""
    return DEFAULT_ALGORITHM if algorithm == "default" else algorithm


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    scenario: Scenario
    algorithm: str
    seed: int
    settings: PlannerSpec
    cost: float
    cost_terms: dict[str, float]
    feasible: bool
    violation: float
    violations: dict[str, float]
    evaluations: int
    generations: int
    history: tuple[float, ...]
    history_violation: tuple[float, ...]
    history_evaluations: tuple[int, ...]
    waypoints_enu_m: NDArray[np.float64]  # (n + 2, 3): start, interior, goal
    waypoints_geo: NDArray[np.float64]  # (n + 2, 3): lat_deg, lon_deg, alt_amsl_m
    message: str
    wall_time_s: float
    # Never silent: a cost no path goes below (`cost.lower_bound`), the gap to it
    # ((cost - bound) / bound), and what is doubtful about the result, in words.
    lower_bound: float = math.nan
    gap: float = math.nan
    warnings: tuple[str, ...] = ()
    route_time_s: float = 0.0  # the default planner's route finding (no evaluations)


PAPER_ALGORITHMS = ("de", "cde")
# Deb's rules on the raw sum: the paper's algorithms, and L-SHADE, the baseline, which is
# stronger on it (paper scenario 22 of 30 seeds feasible against 14 of 30 on the normalised
# sum; niapy's L-SHADE 27 against 19; docs/planner.md).
RAW_SUM_ALGORITHMS = (*PAPER_ALGORITHMS, "lshade")


def make_solver(
    problem: Problem,
    settings: PlannerSpec,
    *,
    rng: np.random.Generator,
    callback: Callable[[GenerationInfo], bool | None] | None = None,
) -> DifferentialEvolution | Relay:
    """The optimizer named by `settings.algorithm`, configured and ready to step. The
    default planner searches its own encoding (`seeded_problem`): the solver's `problem`
    is then not `problem`, but its results are waypoints all the same."""
    algorithm = resolve(settings.algorithm)
    common: dict[str, Any] = {
        "rng": rng,
        "population": settings.population,
        "F": settings.F,
        "CR": settings.CR,
        "max_generations": settings.generations,
        "max_evaluations": settings.max_evaluations,
        "callback": callback,
    }
    if algorithm in ADAPTIVE:
        budget = settings.max_evaluations or settings.population * (settings.generations + 1)
        common.update(max_evaluations=budget, max_generations=budget)
    if algorithm in RAW_SUM_ALGORITHMS:
        # The paper's algorithms compare the raw sum, as they were tuned and as the
        # reproduction was measured (docs/planner.md, "Constraints"); with the normalised
        # sum chaotic DE found the paper scenario feasible in 27 of 30 seeds, not 30. L-SHADE
        # too: the baseline is the stronger on it (RAW_SUM_ALGORITHMS).
        problem = replace(problem, normalised=False)
    if algorithm == "de":
        return DifferentialEvolution(problem, **common)
    if algorithm == "lshade":
        return LSHADE(problem, **common)
    if algorithm == "lcde":
        return Relay(
            problem, settings, rng=rng, budget=common["max_evaluations"], callback=callback
        )
    return ChaoticDE(problem, chaotic=settings.chaotic, **common)


def plan(
    scenario: Scenario,
    *,
    callback: Callable[[GenerationInfo], bool | None] | None = None,
    **overrides: Any,
) -> PlanResult:
    """Plan a trajectory; `overrides` replace planner settings (algorithm, seed, ...)."""
    if overrides:
        scenario = scenario.with_planner(**overrides)
    settings = scenario.planner
    started = time.perf_counter()
    problem = Problem.from_scenario(scenario)
    solver = make_solver(
        problem, settings, rng=np.random.default_rng(settings.seed), callback=callback
    )
    result = solver.solve()
    wall = time.perf_counter() - started
    planned = _plan_result(scenario, problem, result, wall)
    return replace(
        planned, route_time_s=getattr(solver, "route_time_s", 0.0), **judged(problem, planned)
    )


def judged(problem: Problem, result: PlanResult) -> dict[str, Any]:
    """The lower bound, the gap and the warnings of a result (PlanResult's fields)."""
    bound = lower_bound(problem, search_box(problem))
    gap = (result.cost - bound) / abs(bound) if bound else math.nan
    warnings = []
    if not result.feasible:
        warnings.append("no feasible path: the result breaks a constraint")
    elif gap > FAR_GAP:
        warnings.append(
            f"far from the lower bound: cost {result.cost:.1f} is {100 * gap:.0f} % above "
            f"{bound:.1f}; another seed, algorithm or budget may do much better"
        )
    return {"lower_bound": bound, "gap": gap, "warnings": tuple(warnings)}


def _plan_result(
    scenario: Scenario, problem: Problem, result: OptimizeResult, wall_time_s: float
) -> PlanResult:
    points = result.x  # the problem's own space: waypoints (n + 2, 3), ENU metres
    terms = problem.cost_terms(points).as_floats()
    violations = {k: float(v) for k, v in problem.constraint_violations(points).items()}
    feasible = result.violation <= FEASIBLE_TOL
    # The normalised sum, whichever sum the algorithm selected on (RAW_SUM_ALGORITHMS).
    violation = float(problem.evaluate_points(points[None]).violation[0])
    if feasible:
        message = f"feasible path found ({result.stop_reason})"
    else:
        worst = [k for k in CONSTRAINTS if violations[k] > FEASIBLE_TOL]
        message = (
            f"no feasible path found ({result.stop_reason}); still violated: {', '.join(worst)}"
        )
    return PlanResult(
        scenario=scenario,
        algorithm=resolve(scenario.planner.algorithm),
        seed=scenario.planner.seed,
        settings=scenario.planner,
        cost=result.fun,
        cost_terms=terms,
        feasible=feasible,
        violation=violation,
        violations=violations,
        evaluations=result.nfev,
        generations=result.nit,
        history=result.history_cost,
        history_violation=result.history_violation,
        history_evaluations=result.history_nfev,
        waypoints_enu_m=points,
        waypoints_geo=scenario.frame.geo.to_geodetic(points),
        message=message,
        wall_time_s=wall_time_s,
    )

"""Scenario -> Problem -> optimizer -> PlanResult: the planning stage as one function."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mission_planner.planning.cost import CONSTRAINTS, FEASIBLE_TOL, Problem
from mission_planner.planning.optimize import (
    ChaoticDE,
    DifferentialEvolution,
    GenerationInfo,
    OptimizeResult,
)
from mission_planner.planning.scenario import PlannerSpec, Scenario

ALGORITHMS = ("de", "cde")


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


def make_solver(
    problem: Problem,
    settings: PlannerSpec,
    *,
    rng: np.random.Generator,
    callback: Callable[[GenerationInfo], bool | None] | None = None,
) -> DifferentialEvolution:
    """The optimizer named by `settings.algorithm`, configured and ready to step."""
    common: dict[str, Any] = {
        "rng": rng,
        "population": settings.population,
        "F": settings.F,
        "CR": settings.CR,
        "max_generations": settings.generations,
        "max_evaluations": settings.max_evaluations,
        "callback": callback,
    }
    if settings.algorithm == "de":
        return DifferentialEvolution(problem, **common)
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
    return _plan_result(scenario, problem, result, wall)


def _plan_result(
    scenario: Scenario, problem: Problem, result: OptimizeResult, wall_time_s: float
) -> PlanResult:
    points = result.x  # the problem's own space: waypoints (n + 2, 3), ENU metres
    terms = {k: float(v) for k, v in problem.cost_terms(points).items()}
    violations = {k: float(v) for k, v in problem.constraint_violations(points).items()}
    feasible = result.violation <= FEASIBLE_TOL
    if feasible:
        message = f"feasible path found ({result.stop_reason})"
    else:
        worst = [k for k in CONSTRAINTS if violations[k] > FEASIBLE_TOL]
        message = (
            f"no feasible path found ({result.stop_reason}); still violated: {', '.join(worst)}"
        )
    return PlanResult(
        scenario=scenario,
        algorithm=scenario.planner.algorithm,
        seed=scenario.planner.seed,
        settings=scenario.planner,
        cost=result.fun,
        cost_terms=terms,
        feasible=feasible,
        violation=result.violation,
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

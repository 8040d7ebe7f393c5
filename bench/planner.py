"""Planner speed on the paper scenario, against scipy's DE measured in the same run.

Prints: path evaluations per second at NP = 60, D = 20; the wall time of the whole paper
run (NP 60, 200 generations) for DE and for chaotic DE; and the ratio of chaotic DE's wall
time to scipy.optimize.differential_evolution(vectorized=True, popsize and maxiter
matched, polish=False) on the same objective. Targets: >= 100,000 evaluations/s, a paper
run <= 0.5 s, ratio <= 1.5. Medians over --repeat runs.
Run: .venv/bin/python bench/planner.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from mission_planner.planning.cost import FEASIBLE_TOL, Problem
from mission_planner.planning.planner import plan
from mission_planner.planning.scenario import load_scenario

PAPER = Path(__file__).resolve().parents[1] / "missions" / "paper.yaml"


def penalised(problem: Problem):  # type: ignore[no-untyped-def]
    """The same objective as one number: feasible cost, or a constant above any feasible
    cost plus the violation (Deb's order for scipy, which only minimises)."""

    def objective(genes_t: np.ndarray) -> np.ndarray:
        ev = problem.evaluate(np.ascontiguousarray(genes_t.T))
        return np.where(ev.violation <= FEASIBLE_TOL, ev.cost, 1e9 + ev.violation)

    return objective


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    scenario = load_scenario(PAPER)
    problem = Problem.from_scenario(scenario)
    genes = np.random.default_rng(0).random((60, problem.dimension))
    problem.evaluate(genes)  # compile (or load the compiled kernel) outside the timings

    rates = []
    for _ in range(args.repeat):
        n = 500
        started = time.perf_counter()
        for _ in range(n):
            problem.evaluate(genes)
        rates.append(n * len(genes) / (time.perf_counter() - started))

    def timed(algorithm: str, seed: int) -> float:
        return plan(scenario, algorithm=algorithm, seed=seed).wall_time_s

    de = [timed("de", seed) for seed in range(args.repeat)]
    cde = [timed("cde", seed) for seed in range(args.repeat)]

    objective = penalised(problem)
    scipy_times = []
    for seed in range(args.repeat):
        started = time.perf_counter()
        differential_evolution(
            objective,
            [(0.0, 1.0)] * problem.dimension,
            strategy="rand1bin",
            popsize=60 // problem.dimension,
            maxiter=200,
            mutation=0.5,
            recombination=0.9,
            init="random",
            tol=0,
            polish=False,
            vectorized=True,
            updating="deferred",
            rng=np.random.default_rng(seed),
        )
        scipy_times.append(time.perf_counter() - started)

    rate = statistics.median(rates)
    de_s, cde_s, sp_s = (statistics.median(v) for v in (de, cde, scipy_times))
    d = problem.dimension
    print(f"paper scenario, NP 60, D {d}, 200 generations (median of {args.repeat})")
    print(f"path evaluations per second     {rate:12,.0f}   target >= 100,000")
    print(f"paper run, DE                   {de_s:12.3f} s target <= 0.5 s")
    print(f"paper run, chaotic DE           {cde_s:12.3f} s target <= 0.5 s")
    print(f"scipy differential_evolution    {sp_s:12.3f} s (same objective, vectorized)")
    print(f"chaotic DE / scipy DE           {cde_s / sp_s:12.2f}   target <= 1.5")


if __name__ == "__main__":
    main()

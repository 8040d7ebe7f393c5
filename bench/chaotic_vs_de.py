"""Chaotic DE settings against DE at an equal evaluation budget (DE's spend at the
scenario's generations), 30 seeds from FIRST_SEED, 2 processes; prints a Markdown table
(docs/paper-reproduction.md). SETTINGS.json maps a row name to ChaoticSpec fields
({} = the defaults); bench/chaotic-rows/ holds the rows the docs used.
Run: .venv/bin/python bench/chaotic_vs_de.py SCENARIO FIRST_SEED SETTINGS.json"""

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from mission_planner.planning.cost import FEASIBLE_TOL, Problem
from mission_planner.planning.planner import make_solver
from mission_planner.study.experiments import (
    feasible_cost_bound,
    penalised,
    rank_sum_p,
    vargha_delaney_a12,
)
from mission_planner.world.scenario import ChaoticSpec
from mission_planner.world.scenario_file import load_scenario

PATH, FIRST = sys.argv[1], int(sys.argv[2])
ROWS = {"DE": None, **json.loads(Path(sys.argv[3]).read_text())}
SEEDS = range(FIRST, FIRST + 30)
SCENARIO = load_scenario(PATH)
PROBLEM = Problem.from_scenario(SCENARIO)
P = SCENARIO.planner
BUDGET = P.population * (P.generations + 1)  # DE's spend at equal generations


def one(task):
    chaotic, seed = task
    update = {
        "algorithm": "de" if chaotic is None else "cde",
        "seed": seed,
        "generations": BUDGET // P.population + 1,
        "max_evaluations": BUDGET,
    }
    if chaotic is not None:
        update["chaotic"] = ChaoticSpec(**chaotic)
    solver = make_solver(PROBLEM, P.model_copy(update=update), rng=np.random.default_rng(seed))
    r = solver.solve()
    return r.fun, r.violation, r.nit, getattr(solver, "disturbances", 0)


if __name__ == "__main__":
    bound = feasible_cost_bound(PROBLEM)
    with ProcessPoolExecutor(2) as pool:
        out = {k: list(pool.map(one, [(c, s) for s in SEEDS])) for k, c in ROWS.items()}
    print(f"{PATH}, seeds {SEEDS[0]}..{SEEDS[-1]}, budget {BUDGET} evaluations\n")
    print(
        "| setting | feasible | median | generations | runs disturbed "
        "| disturbances (median) | A12 vs DE | p vs DE |"
    )
    print("|---|---|---|---|---|---|---|---|")
    score = {}
    for name, rows in out.items():
        cost, viol, nit, dist = (np.array(x) for x in zip(*rows, strict=True))
        score[name] = penalised(cost, viol, bound)
        ok = viol <= FEASIBLE_TOL
        vs = (
            "- | -"
            if name == "DE"
            else (
                f"{vargha_delaney_a12(score[name], score['DE']):.2f} "
                f"| {rank_sum_p(score[name], score['DE']):.2g}"
            )
        )
        print(
            f"| {name} | {ok.sum()}/30 | {np.median(cost[ok]):.1f} | {np.median(nit):.0f} "
            f"| {(dist > 0).sum()} | {np.median(dist):.0f} | {vs} |"
        )

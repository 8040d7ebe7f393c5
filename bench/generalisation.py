"""Generalisation: the default planner against DE, chaotic DE and L-SHADE on generated
scenario families (mission_planner.study.families), at equal evaluation budgets.

Test instances are seeds FIRST..FIRST+N-1 of each family (default 1..10); tuning used
only training instances 1000 and up, never these. Per instance: feasible runs and the
median cost of each algorithm over the run seeds, the two-sided rank-sum test (on the
Deb-equivalent score, so infeasible runs rank last) of the default against each, and
Fisher's exact test (one-sided) of the default's feasible runs against the best of
de / cde / lshade. Per family: the default's wins, ties and losses against each
algorithm (a win or loss is p < 0.05), the instances where it has significantly fewer
feasible runs than the best (criterion 1: none), and the share of instances where its
median is the lowest or tied-lowest, a lower median of another being not significant
(criterion 2: >= 80 %). Route finding spends no evaluation but takes time: its wall
time is reported beside the evaluations.
Run: .venv/bin/python bench/generalisation.py [--instances 10] [--seeds 10] [--workers N]
[--out FILE] (--workers: N instances at once, in processes of their own; each run's wall
time is then measured beside the others').
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import fisher_exact

from mission_planner.planning.cost import Problem
from mission_planner.planning.routes import route_set
from mission_planner.study.experiments import (
    Budget,
    penalised,
    rank_sum_p,
    run_one,
    vargha_delaney_a12,
)
from mission_planner.study.families import FAMILIES, generate

BASELINES = ("de", "cde", "lshade")
ALPHA = 0.05


def run_instance(family: str, instance: int, seeds: list[int], scale: float) -> dict[str, Any]:
    g = generate(family, instance)
    problem = Problem.from_scenario(g.scenario)
    started = time.perf_counter()
    route_set(problem)
    route_time = time.perf_counter() - started
    budget = max(int(g.scenario.planner.evaluations * scale), 4 * g.scenario.planner.population)
    runs: dict[str, list[Any]] = {}
    for algorithm in (*BASELINES, "default"):
        b = Budget(generations=budget // g.scenario.planner.population, evaluations=budget)
        runs[algorithm] = [run_one(problem, algorithm, s, b) for s in seeds]
    found = [r.cost for rs in runs.values() for r in rs if r.feasible]
    bound = (max(found) if found else 0.0) * 1.001 + 1.0
    out: dict[str, Any] = {
        "family": family,
        "instance": instance,
        "budget": budget,
        "route_time_s": route_time,
        "witness_cost": g.witness_cost,
        "algorithms": {},
    }
    scores = {
        a: penalised(np.array([r.cost for r in rs]), np.array([r.violation for r in rs]), bound)
        for a, rs in runs.items()
    }
    for a, rs in runs.items():
        ok = [r.cost for r in rs if r.feasible]
        entry = {
            "feasible": len(ok),
            "runs": len(rs),
            "median": float(np.median(ok)) if ok else math.nan,
            "score_median": float(np.median(scores[a])),
            "wall_time_s": float(np.median([r.wall_time_s for r in rs])),
            "evaluations": float(np.median([r.evaluations for r in rs])),
        }
        if a != "default":
            entry["p"] = rank_sum_p(scores["default"], scores[a])
            entry["a12"] = vargha_delaney_a12(scores["default"], scores[a])
        out["algorithms"][a] = entry
    return out


def verdicts(item: dict[str, Any]) -> dict[str, Any]:
    algs = item["algorithms"]
    mine = algs["default"]
    best = max(BASELINES, key=lambda a: algs[a]["feasible"])
    n = mine["runs"]
    table = [
        [mine["feasible"], n - mine["feasible"]],
        [algs[best]["feasible"], n - algs[best]["feasible"]],
    ]
    fewer = fisher_exact(table, alternative="less").pvalue < ALPHA
    wtl = {}
    lowest = True
    for a in BASELINES:
        significant = algs[a]["p"] < ALPHA
        if significant and algs[a]["a12"] > 0.5:
            wtl[a] = "win"
        elif significant:
            wtl[a] = "loss"
        else:
            wtl[a] = "tie"
        if algs[a]["score_median"] < mine["score_median"] and significant:
            lowest = False
    return {"fewer_feasible": fewer, "lowest_or_tied": lowest, "wtl": wtl}


def table(results: list[dict[str, Any]], seeds: int) -> str:
    head = (
        "| family | test instances | feasible runs: DE / chaotic DE / L-SHADE / default "
        "| median of medians: DE / chaotic DE / L-SHADE / default "
        "| default W-T-L vs DE | vs chaotic DE | vs L-SHADE "
        "| significantly fewer feasible | lowest or tied-lowest median "
        "| evaluations | default wall s (median) | route finding s (median) |"
    )
    lines = [head, "|" + "---|" * 13]
    for family in dict.fromkeys(r["family"] for r in results):
        mine = [r for r in results if r["family"] == family]
        v = [verdicts(r) for r in mine]
        total = len(mine) * seeds
        feas = " / ".join(
            f"{sum(r['algorithms'][a]['feasible'] for r in mine)}" for a in (*BASELINES, "default")
        )
        meds = " / ".join(
            _num(np.nanmedian([r["algorithms"][a]["median"] for r in mine]) if any(
                math.isfinite(r["algorithms"][a]["median"]) for r in mine) else math.nan)
            for a in (*BASELINES, "default")
        )  # fmt: skip
        wtl = []
        for a in BASELINES:
            w = [x["wtl"][a] for x in v]
            wtl.append(f"{w.count('win')}-{w.count('tie')}-{w.count('loss')}")
        lowest = sum(x["lowest_or_tied"] for x in v)
        lines.append(
            f"| {family} | {len(mine)} | {feas} (of {total} each) | {meds} | {' | '.join(wtl)} "
            f"| {sum(x['fewer_feasible'] for x in v)} | {lowest}/{len(mine)} "
            f"({100 * lowest / len(mine):.0f} %) | {mine[0]['budget']} "
            f"| {np.median([r['algorithms']['default']['wall_time_s'] for r in mine]):.2f} "
            f"| {np.median([r['route_time_s'] for r in mine]):.3f} |"
        )
    return "\n".join(lines) + "\n"


def _num(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--families", default=",".join(FAMILIES))
    parser.add_argument("--instances", type=int, default=10)
    parser.add_argument("--first-instance", type=int, default=1)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--budget-scale", type=float, default=1.0, help="smoke tests: < 1")
    parser.add_argument("--workers", type=int, default=1, help="instances run at once")
    parser.add_argument("--out", help="write the results as JSON here, the table beside (.md)")
    args = parser.parse_args()
    seeds = list(range(1, args.seeds + 1))
    results = []
    started = time.perf_counter()
    jobs = [
        (family, instance, seeds, args.budget_scale)
        for family in args.families.split(",")
        for instance in range(args.first_instance, args.first_instance + args.instances)
    ]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for item in pool.map(run_instance, *zip(*jobs, strict=True)):  # in order
            family, instance = item["family"], item["instance"]
            results.append(item)
            algs = item["algorithms"]
            cells = [f"{a} {algs[a]['feasible']}/{algs[a]['runs']} {_num(algs[a]['median'])}"
                     for a in algs]  # fmt: skip
            spent = time.perf_counter() - started
            print(f"{family}-{instance}: {', '.join(cells)} [{spent:.0f} s]", flush=True)
    text = table(results, args.seeds)
    print(text, end="")
    print(f"{len(results)} instances x {args.seeds} seeds in {time.perf_counter() - started:.0f} s")
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))
        Path(args.out).with_suffix(".md").write_text(text)


if __name__ == "__main__":
    main()

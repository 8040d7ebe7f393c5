"""Speed-up of `uavplan compare` on the execution layer's backends, measured in one run.

The same comparison (paper scenario, DE, chaotic DE, scipy DE and CMA-ES over --seeds
seeds, the scenario's 200 generations) on 1 local process (the baseline), 2 local
processes, and a 2-worker Dask LocalCluster started before the clock (as an existing
`dask-scheduler` would be); prints each one's wall time, its speed-up over the baseline,
and whether its table is the baseline's, bit for bit.
Run: .venv/bin/python bench/parallel.py [--seeds N] [--workers K]
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from pathlib import Path

from mission_planner.study.execution import ExecutionSpec, open_executor
from mission_planner.study.experiments import Budget, compare, comparison_table
from mission_planner.world.scenario_file import load_scenario

ROOT = Path(__file__).resolve().parents[1]
ALGORITHMS = ("de", "cde", "scipy-de", "cmaes")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "missions" / "paper.yaml")
    budget = Budget(generations=scenario.planner.generations)
    seeds = list(range(1, args.seeds + 1))
    k = args.workers
    print(
        f"compare: paper scenario, {len(ALGORITHMS)} algorithms x {len(seeds)} seeds "
        f"= {len(ALGORITHMS) * len(seeds)} runs; {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.2f} at the start"
    )

    import distributed

    started = time.perf_counter()
    cluster = distributed.LocalCluster(
        n_workers=k,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=logging.CRITICAL,
    )
    cluster_start_s = time.perf_counter() - started
    logging.getLogger("distributed").setLevel(logging.CRITICAL)

    cases = {
        "1 local process (baseline)": ExecutionSpec(workers=1),
        f"{k} local processes": ExecutionSpec(workers=k),
        f"Dask LocalCluster, {k} workers": ExecutionSpec(scheduler=cluster.scheduler_address),
    }
    times: dict[str, float] = {}
    tables: dict[str, str] = {}
    try:
        for name, spec in cases.items():
            with open_executor(spec, quiet=True) as executor:
                t0 = time.perf_counter()
                comparison = compare(scenario, ALGORITHMS, seeds, budget, executor=executor)
                times[name] = time.perf_counter() - t0
            tables[name] = comparison_table(comparison)
    finally:
        cluster.close()

    base_name = next(iter(cases))
    base = times[base_name]
    print(f"{'backend':34s} {'wall s':>8s} {'speed-up':>9s}  same table")
    for name, seconds in times.items():
        same = "yes" if tables[name] == tables[base_name] else "NO"
        print(f"{name:34s} {seconds:8.1f} {base / seconds:8.2f}x  {same}")
    print(f"(the LocalCluster took {cluster_start_s:.1f} s to start, before the clock)")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

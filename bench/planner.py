"""Planner speed on the paper scenario, each figure beside a baseline measured in the same run.

Prints: path evaluations per second (genes to cost and violation, `Problem.evaluate`) at
NP = 60 on the paper scenario (D = 20, target >= 1,000,000) and on a generated one with
28 threats (the first `wide` family instance with 28, D = 50, target >= 400,000), each
beside the plain numpy evaluation of the same paths (`tests/reference_cost.py`, the oracle the
kernel is tested against); the wall time of the whole paper run (NP 60, 200 generations)
for DE, for chaotic DE and for the default planner (seeded L-SHADE, its grid routes
included, at the same 12,060 evaluations); and the ratio of chaotic DE's wall time to
scipy.optimize.differential_evolution(vectorized=True, popsize and maxiter matched,
polish=False) on the same objective. Targets: a paper run <= 0.5 s (the default
planner's <= 0.3 s, #25), ratio <= 1.5. Then, over a synthetic 3601 x 3601 SRTM1 tile:
its load time (target < 2 s) and the evaluations per second over it (target >= 100,000).
Medians over --repeat runs, one core (the kernel is serial).
Run: .venv/bin/python bench/planner.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import differential_evolution

from mission_planner.planning.cost import FEASIBLE_TOL, Problem
from mission_planner.planning.planner import plan
from mission_planner.study.families import generate
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario

PAPER = Path(__file__).resolve().parents[1] / "missions" / "paper.yaml"
# The baseline: the tests' independent numpy oracle of the cost and constraints.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_cost import reference_evaluation  # noqa: E402

THREATS = 28  # the second scenario's threat count (issue #28)


def rates(problem: Problem, repeat: int) -> tuple[float, float]:
    """Path evaluations per second at NP 60 of the kernel (`Problem.evaluate`) and of the
    plain numpy reference on the same paths (decoding included in both), medians."""
    genes = np.random.default_rng(0).random((60, problem.dimension))
    problem.evaluate(genes)  # compile (or load the compiled kernel) outside the timings

    def per_second(evaluate, seconds: float) -> float:  # type: ignore[no-untyped-def]
        n, started = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - started) < seconds:
            evaluate(genes)
            n += 1
        return n * len(genes) / elapsed

    kernel, reference = [], []
    for _ in range(repeat):
        kernel.append(per_second(problem.evaluate, 0.2))
        reference.append(per_second(lambda g: reference_evaluation(problem, problem.to_x(g)), 0.2))
    return statistics.median(kernel), statistics.median(reference)


def threat_scenario() -> Scenario:
    """The first `wide` instance (difficulty 0.5) with THREATS threats: D = 50."""
    for seed in range(100):
        scenario = generate("wide", seed).scenario
        if len(scenario.threats) == THREATS:
            return scenario
    raise RuntimeError(f"no wide instance with {THREATS} threats in seeds 0-99")


def print_rates(label: str, kernel: float, reference: float, target: str) -> None:
    print(
        f"{label:32s}{kernel:12,.0f}   target >= {target}; plain numpy {reference:,.0f} "
        f"in the same run ({kernel / reference:,.0f}x)"
    )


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
    rate, reference = rates(problem, args.repeat)
    many = threat_scenario()
    many_rate, many_reference = rates(Problem.from_scenario(many), args.repeat)

    def timed(algorithm: str, seed: int) -> float:
        return plan(scenario, algorithm=algorithm, seed=seed).wall_time_s

    de = [timed("de", seed) for seed in range(args.repeat)]
    cde = [timed("cde", seed) for seed in range(args.repeat)]
    default = [timed("default", seed) for seed in range(args.repeat)]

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

    de_s, cde_s, sp_s = (statistics.median(v) for v in (de, cde, scipy_times))
    d = problem.dimension
    print(f"paper scenario, NP 60, D {d}, 200 generations (median of {args.repeat})")
    print_rates("path evaluations per second", rate, reference, "1,000,000")
    print_rates(
        f"  {THREATS} threats, D {2 * many.planner.waypoints} (wide)",
        many_rate,
        many_reference,
        "400,000",
    )
    print(f"paper run, DE                   {de_s:12.3f} s target <= 0.5 s")
    print(f"paper run, chaotic DE           {cde_s:12.3f} s target <= 0.5 s")
    default_s = statistics.median(default)
    print(
        f"paper run, default planner      {default_s:12.3f} s target <= 0.3 s "
        "(12,060 evaluations, routes included)"
    )
    print(f"scipy differential_evolution    {sp_s:12.3f} s (same objective, vectorized)")
    print(f"chaotic DE / scipy DE           {cde_s / sp_s:12.2f}   target <= 1.5")
    dem_figures(args.repeat, paper_rate=rate)


def synthetic_srtm1_tile(folder: Path) -> Path:
    """A SYNTHETIC 3601 x 3601 SRTM1 tile (N46E007.hgt, 16-bit big-endian heights):
    ridges and valleys of 2 to 9 km between 300 and 1500 m, the size of a real one."""
    n = 3601
    u = np.linspace(0.0, 1.0, n)
    lon, lat = np.meshgrid(7.0 + u, 47.0 - u)
    x, y = (lon - 7.5) * 76000.0, (lat - 46.5) * 111000.0
    z = 900 + 300 * np.sin(x / 1400.0) * np.cos(y / 1100.0) + 250 * np.sin((x + y) / 900.0)
    path = folder / "N46E007.hgt"
    path.write_bytes(np.rint(z).astype(">i2").tobytes())
    return path


def dem_figures(repeat: int, *, paper_rate: float) -> None:
    """Load time of a 3601 x 3601 SRTM1 tile (planning area plus the default 2 km margin,
    and the whole tile) and path evaluations per second over it (NP 60, D 20)."""
    from mission_planner.world import dem as dem_module
    from mission_planner.world.scenario_file import parse_scenario
    from mission_planner.world.terrain import Terrain

    with tempfile.TemporaryDirectory() as tmp:
        tile = synthetic_srtm1_tile(Path(tmp))
        data = yaml.safe_load(PAPER.read_text())
        data["frame"]["home"] = {"latitude_deg": 46.5, "longitude_deg": 7.5, "altitude_m": 0}
        data["terrain"] = {"dem": tile.name}
        data["threats"] = []
        data["start"], data["goal"] = [0, 0, 40], [80, 120, 40]  # 50 m units: 4 km x 6 km
        data.pop("mission", None)
        scenario = parse_scenario(data, source=str(tile), base_dir=Path(tmp))
        loads, whole = [], []
        for _ in range(repeat):
            dem_module._load_cached.cache_clear()
            started = time.perf_counter()
            Terrain.of(scenario)
            loads.append(time.perf_counter() - started)
        big = scenario.model_copy(
            update={"terrain": scenario.terrain.model_copy(update={"dem_margin_m": 2e5})}
        )
        for _ in range(max(1, repeat // 3)):
            dem_module._load_cached.cache_clear()
            started = time.perf_counter()
            grid = Terrain.of(big).dem
            whole.append(time.perf_counter() - started)
        problem = Problem.from_scenario(scenario)
        genes = np.random.default_rng(0).random((60, problem.dimension))
        problem.evaluate(genes)
        rates = []
        for _ in range(repeat):
            started = time.perf_counter()
            for _ in range(300):
                problem.evaluate(genes)
            rates.append(300 * len(genes) / (time.perf_counter() - started))
    shape = "x".join(str(v) for v in grid.shape) if grid is not None else "?"
    dem_rate = statistics.median(rates)
    print("synthetic SRTM1 tile, 3601 x 3601 (N46E007.hgt), 4 x 6 km plan over it")
    print(f"DEM load, planning area + 2 km  {statistics.median(loads):12.3f} s target < 2 s")
    print(f"DEM load, whole tile ({shape})  {statistics.median(whole):8.3f} s")
    print(
        f"path evaluations per second     {dem_rate:12,.0f}   target >= 100,000 "
        f"({dem_rate / paper_rate:.2f} x the paper scenario's in this run)"
    )


if __name__ == "__main__":
    main()

"""`uavplan compare`: every algorithm on every seed of a scenario; the table and figures."""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.cli.plan import whole_number
from mission_planner.errors import InputError
from mission_planner.fileio import check_outputs, file_set, json_text
from mission_planner.limits import MAX_GENERATIONS, MAX_INTEGER, MAX_PLAN_EVALUATIONS, MAX_SEEDS
from mission_planner.study.execution import add_execution_options, execution_from, open_executor
from mission_planner.study.experiments import (
    ALGORITHMS,
    COMPARED,
    Budget,
    RunResult,
    compare,
    comparison_table,
    comparison_to_json,
    default_workers,
)
from mission_planner.world.scenario_file import load_scenario


def register(sub: Any) -> None:
    p = sub.add_parser("compare", help=help_of("compare"))
    p.add_argument("scenario", help="scenario file (missions/*.yaml)")
    p.add_argument(
        "--algorithms",
        default=",".join(COMPARED),
        help=f"comma-separated, from {', '.join(ALGORITHMS)} (default: {','.join(COMPARED)}); "
        "default is the default planner",
    )
    p.add_argument(
        "--seeds",
        type=whole_number(1, MAX_SEEDS),
        default=30,
        help="number of seeds (default: 30)",
    )
    p.add_argument(
        "--first-seed",
        type=whole_number(0, MAX_INTEGER - MAX_SEEDS),
        default=1,
        help="seeds run from this one (default 1)",
    )
    p.add_argument(
        "--generations",
        type=whole_number(1, MAX_GENERATIONS),
        help="generations per run (default: the scenario's)",
    )
    p.add_argument(
        "--budget-evaluations",
        type=whole_number(1, MAX_PLAN_EVALUATIONS),
        help="stop each run at this many evaluations instead (the fair comparison)",
    )
    add_execution_options(p, what="runs")
    p.add_argument("--out", default="out/compare", help="output directory (default: out/compare)")
    p.add_argument("--no-figures", action="store_true", help="write only compare.json and .md")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    p.set_defaults(func=run)


COMPARE_FILES = ("compare.json", "compare.md")


def _figure_files() -> tuple[str, ...]:
    """The figures' files; refused (exit 2, before any run) without the figures extra."""
    try:
        from mission_planner.study.figures import FIGURE_FILES  # matplotlib, when drawing
    except ImportError as error:
        raise InputError(
            f"{error}; or pass --no-figures", path="command line", field="--no-figures"
        ) from None
    return FIGURE_FILES


def _algorithms(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in names if a not in ALGORITHMS]
    if not names or unknown:
        raise InputError(
            f"expected a comma-separated list from {', '.join(ALGORITHMS)}, got {text!r}",
            path="command line",
            field="--algorithms",
        )
    return list(dict.fromkeys(names))


def _positive(value: int | None, flag: str, minimum: int = 1) -> None:
    if value is not None and value < minimum:
        raise InputError(
            f"expected an integer >= {minimum}, got {value}", path="command line", field=flag
        )


def run(args: argparse.Namespace) -> int:
    algorithms = _algorithms(args.algorithms)
    _positive(args.seeds, "--seeds")
    _positive(args.first_seed, "--first-seed", 0)
    _positive(args.generations, "--generations")
    execution = execution_from(args, default_workers=default_workers())
    scenario = load_scenario(args.scenario)
    population = scenario.planner.population
    _positive(args.budget_evaluations, "--budget-evaluations", 2 * population)
    budget = Budget(
        generations=args.generations or scenario.planner.generations,
        evaluations=args.budget_evaluations,
    )
    if budget.evaluations is None and population * (budget.generations + 1) > MAX_PLAN_EVALUATIONS:
        raise InputError(
            f"population {population} x (generations {budget.generations} + 1) is more than "
            f"the {MAX_PLAN_EVALUATIONS:,} evaluations a run may take",
            path="command line",
            field="--generations",
        )
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    total = len(algorithms) * len(seeds)
    out = Path(args.out)
    names = [*COMPARE_FILES, *(() if args.no_figures else _figure_files())]
    check_outputs(out, names, field="--out")  # refused before the first run
    # Connected (or started) before the bar, which the Dask dashboard line would break.
    cluster = ExitStack()
    executor = cluster.enter_context(open_executor(execution, quiet=args.quiet))

    bar: Any = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, desc="comparing", unit="run")

    def progress(result: RunResult) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{result.algorithm} seed {result.seed}")

    try:
        comparison = compare(
            scenario, algorithms, seeds, budget, progress=progress, executor=executor
        )
    finally:
        if bar is not None:
            bar.close()
        cluster.close()
    table = comparison_table(comparison)
    with file_set(out, names, field="--out") as files:  # the table and its figures, one set
        written = [
            files.stage("compare.json", json_text(comparison_to_json(comparison))),
            files.stage("compare.md", table),
        ]
        if not args.no_figures:
            from mission_planner.study.figures import stage_figures

            written += stage_figures(files, comparison)
    if not args.quiet:
        print(table, end="")
        print(f"{total} runs in {comparison.wall_time_s:.1f} s on {executor.where}")
        for path in written:
            print(f"wrote {path}")
    return 0

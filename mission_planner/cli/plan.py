"""`uavplan plan`: plan a trajectory for a scenario and write plan.json (and its mission)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from mission_planner.cli.commands import help_of
from mission_planner.errors import ScenarioError
from mission_planner.fileio import check_outputs
from mission_planner.limits import (
    MAX_GENERATIONS,
    MAX_INTEGER,
    MAX_PLAN_EVALUATIONS,
    MAX_POPULATION,
    MIN_POPULATION,
)
from mission_planner.mission.builder import PLAN_FILES, write_plan_outputs
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.path.ending import Ending, failsafe_summary
from mission_planner.path.flyable import CheckReport
from mission_planner.path.stage import check, ending, smooth, takeoff
from mission_planner.path.takeoff import ClimbOut
from mission_planner.planning.optimize import GenerationInfo
from mission_planner.planning.planner import ALGORITHMS, DEFAULT_ALGORITHM, PlanResult, plan
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario


def register(sub: Any) -> None:
    p = sub.add_parser(
        "plan",
        help=help_of("plan"),
        description="Plan a trajectory for SCENARIO with DE or chaotic DE, check and smooth "
        "it, and write DIR/plan.json; when the plan is flyable (feasible, every check "
        "passed) also DIR/mission.plan and DIR/mission.waypoints. Exit 0 for a flyable "
        "plan, 1 otherwise, 2 for bad input.",
    )
    p.add_argument("scenario", help="scenario file (missions/*.yaml)")
    add_planner_options(p)
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    p.set_defaults(func=run)


def whole_number(low: int, high: int) -> Any:
    """An argparse type: an integer from `low` to `high` (docs/limits.md); anything else
    is argparse's own one-line error naming the option, exit 2."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a whole number, found {text!r:.40}"
            ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected {low:,} to {high:,}, found {text!r:.40}")
        return value

    parse.__name__ = f"a whole number {low}..{high}"
    return parse


def number(low: float, high: float) -> Any:
    """An argparse type: a finite number from `low` to `high`."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, found {text!r:.40}") from None
        if not low <= value <= high:  # NaN fails too
            raise argparse.ArgumentTypeError(f"expected {low:g} to {high:g}, found {text!r:.40}")
        return value

    parse.__name__ = f"a number {low:g}..{high:g}"
    return parse


def add_planner_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--algorithm",
        choices=ALGORITHMS,
        help="de (the paper's DE), cde (the paper's chaotic DE), lshade (L-SHADE), default "
        f"(the default planner, today {DEFAULT_ALGORITHM}: a relay of L-SHADE and a seeded "
        "chaotic L-SHADE, docs/planner.md); default: the scenario's planner.algorithm",
    )
    p.add_argument(
        "--seed", type=whole_number(0, MAX_INTEGER), help="random seed (same seed, same result)"
    )
    p.add_argument(
        "--generations",
        type=whole_number(1, MAX_GENERATIONS),
        help="number of generations (Tmax)",
    )
    p.add_argument(
        "--population",
        type=whole_number(MIN_POPULATION, MAX_POPULATION),
        help="population size (NP)",
    )
    p.add_argument(
        "--max-evaluations",
        type=whole_number(1, MAX_PLAN_EVALUATIONS),
        help="stop at this evaluation budget",
    )


def overrides_from(args: argparse.Namespace) -> dict[str, Any]:
    names = ("algorithm", "seed", "generations", "population", "max_evaluations")
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def scenario_with_overrides(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario)
    changes = overrides_from(args)
    if not changes:
        return scenario
    try:
        return scenario.with_planner(**changes)
    except ValidationError as exc:
        first = exc.errors()[0]
        names = [str(first["loc"][0])] if first["loc"] else list(changes)  # a cross-field rule
        flags = ", ".join(f"--{n}".replace("_", "-") for n in names)
        message = str(first["msg"]).removeprefix("Value error, ")
        raise ScenarioError(message, path="command line", field=flags) from None


def run_planner(scenario: Scenario, *, quiet: bool) -> PlanResult:
    show_bar = not quiet and sys.stderr.isatty()
    if not show_bar:
        return plan(scenario)
    from tqdm import tqdm

    with tqdm(total=scenario.planner.generations, desc="planning", unit="gen", leave=False) as bar:

        def progress(info: GenerationInfo) -> None:
            bar.update(1)
            bar.set_postfix(best=f"{info.best_cost:.1f}", evals=info.evaluations)

        return plan(scenario, callback=progress)


def _algorithm_name(algorithm: str) -> str:
    """How a plan names its algorithm: the default planner as such, and what it is today."""
    return f"default ({algorithm})" if algorithm == DEFAULT_ALGORITHM else algorithm


def summary(result: PlanResult) -> str:
    terms = result.cost_terms
    routes = f", route finding {result.route_time_s:.2f} s" if result.route_time_s else ""
    text = (
        f"{result.scenario.name}: {_algorithm_name(result.algorithm)} seed {result.seed}: "
        f"cost {result.cost:.3f} "
        f"(length {terms['length']:.1f}, height {terms['height']:.1f}, "
        f"threat {terms['threat']:.3g}); {result.message}; {result.evaluations} evaluations "
        f"in {result.generations} generations, {result.wall_time_s:.2f} s{routes}\n"
        f"lower bound {result.lower_bound:.1f} (no path costs less), gap {100 * result.gap:.1f} %"
    )
    return "\n".join([text, *(f"WARNING: {w}" for w in result.warnings)])


def ends_summary(climb_out: ClimbOut | None, end: Ending, checks: CheckReport) -> str:
    """The take-off heading and the ending, in words, and the notes whose limit is broken
    (what a fence breach's RTL would cross)."""
    lines = [climb_out.describe() if climb_out is not None else "no take-off (airborne start)"]
    lines.append(end.describe())
    failsafe = checks.of_kind("failsafe")
    if not failsafe.passed or any(not e.passed for e in failsafe.entries):
        lines.append(f"note: {failsafe_summary(failsafe)}")
    return "\n".join(lines)


def checked_document(
    result: PlanResult,
) -> tuple[PlanDocument, ClimbOut | None, Ending, CheckReport]:
    """Smooth, plan the take-off and the ending, check: plan.json's document for a result
    (what `plan_and_write` writes, and what `uavplan batch`'s workers send back)."""
    smoothed = smooth(result)
    climb_out = takeoff(result)
    end = ending(result)
    checks = check(result, smoothed=smoothed, climb_out=climb_out)
    document = PlanDocument.of(result, smoothed, checks, climb_out=climb_out, ending=end)
    return document, climb_out, end, checks


def plan_and_write(
    args: argparse.Namespace, scenario: Scenario | None = None
) -> tuple[PlanResult, PlanDocument, list[Path]]:
    """Plan, smooth and check; write plan.json, and the mission files beside it when the
    plan is flyable (feasible and every check passed)."""
    scenario = scenario or scenario_with_overrides(args)
    check_outputs(args.out, PLAN_FILES, field="--out")  # refused before planning
    result = run_planner(scenario, quiet=args.quiet)
    document, climb_out, end, checks = checked_document(result)
    written = write_plan_outputs(document, args.out, field="--out")
    if not args.quiet:
        print(summary(result))
        print(ends_summary(climb_out, end, checks))
        if not checks.passed:
            print(checks.table(failures_only=True))
        print(f"wrote {', '.join(str(p) for p in written)}")
        if not document.flyable:
            print(
                "no mission files written: the plan is not flyable "
                "(uavplan export writes one anyway)"
            )
    return result, document, written


def run(args: argparse.Namespace) -> int:
    _, document, _ = plan_and_write(args)
    return 0 if document.flyable else 1

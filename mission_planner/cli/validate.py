"""`uavplan validate MISSION --scenario S --out DIR [--monte-carlo N]`: fly the mission
file in JSBSim and score it (and, with --monte-carlo, fly it N more times in drawn wind,
turbulence and initial conditions); exit 0 when every flight passed, 1 when one entered a
threat, went below the minimum height above terrain or did not complete, 2 for bad input.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mission_planner.cli.ci_outputs import CiOptions, add_ci_options, ci_options, finish
from mission_planner.cli.commands import help_of
from mission_planner.cli.plan import number, whole_number
from mission_planner.cli.verdict import Verdict, verdict
from mission_planner.errors import InputError, MissionFileError
from mission_planner.fileio import check_outputs
from mission_planner.limits import MAX_TURBULENCE_SEED, MAX_WIND_SPEED_M_S
from mission_planner.mission.formats import read_mission
from mission_planner.mission.plan_file import PlanDocument, read_plan_json
from mission_planner.study.execution import (
    ExecutionSpec,
    Executor,
    add_execution_options,
    execution_from,
    open_executor,
)
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario
from mission_planner.world.sections import SimulationSpec

if TYPE_CHECKING:
    from flightsim.montecarlo import MonteCarloResult
    from mission_planner.mission.model import Mission

KNOT = 0.514444
MAX_FLIGHTS = 10_000  # flightsim.montecarlo.MAX_FLIGHTS, without loading JSBSim to parse
FAILED_FLIGHTS_SHOWN = 5


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "validate",
        help=help_of("validate"),
        description="Fly MISSION (.plan or .waypoints, as it will be uploaded) in JSBSim with "
        "L1 guidance and TECS, then score it against the smoothed planned path: cross-track "
        "and altitude error, threat exposure, height above terrain, waypoints reached. "
        "Writes DIR/validation.json and DIR/flight.csv. Wind and turbulence default to the "
        "scenario's simulation: section. With --monte-carlo N, N more flights in wind, "
        "turbulence and initial conditions drawn from simulation.monte_carlo, their "
        "distribution and failure rates under monte_carlo in validation.json. Exit 0 "
        "passed (every flight), 1 failed, 2 bad input.",
    )
    parser.add_argument("mission", metavar="MISSION", help="a .plan or .waypoints file")
    parser.add_argument("--scenario", required=True, metavar="SCENARIO_YAML")
    parser.add_argument(
        "--plan",
        metavar="PLAN_JSON",
        help="plan.json whose path is the reference (default: plan.json beside MISSION if "
        "there is one, else the mission's waypoints smoothed to the turn radius)",
    )
    add_simulation_options(parser)
    add_monte_carlo_options(parser)
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_ci_options(parser)
    parser.set_defaults(func=run)


def add_monte_carlo_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--monte-carlo",
        type=whole_number(1, MAX_FLIGHTS),
        metavar="N",
        help=f"also fly N (1 to {MAX_FLIGHTS}) flights with wind, turbulence and initial "
        "conditions drawn from the scenario's simulation.monte_carlo ranges",
    )
    add_execution_options(parser, what="Monte-Carlo flights", workers_metavar="K")


@dataclass(frozen=True, kw_only=True)
class MonteCarloOptions:
    flights: int
    execution: ExecutionSpec
    quiet: bool
    executor: Executor | None = None  # the Dask cluster, connected before any flight

    @property
    def workers(self) -> int:
        return self.execution.workers


def monte_carlo_options(args: argparse.Namespace) -> MonteCarloOptions | None:
    """--monte-carlo and where to fly them checked (exit 2 before anything is flown);
    None when no Monte-Carlo flights were asked for."""
    flights = args.monte_carlo
    if flights is not None and not 1 <= flights <= MAX_FLIGHTS:
        raise InputError(
            f"expected a number of flights from 1 to {MAX_FLIGHTS}, got {flights}",
            path="command line",
            field="--monte-carlo",
        )
    from mission_planner.study.experiments import default_workers

    execution = execution_from(args, default_workers=default_workers())
    if flights is None:
        return None
    return MonteCarloOptions(flights=flights, execution=execution, quiet=bool(args.quiet))


def add_simulation_options(parser: argparse.ArgumentParser, *, seed_flag: str = "--seed") -> None:
    parser.add_argument(
        "--wind-speed",
        type=number(0, MAX_WIND_SPEED_M_S),
        metavar="M_S",
        help="steady wind, m/s",
    )
    parser.add_argument(
        "--wind-kt",
        type=number(0, math.floor(MAX_WIND_SPEED_M_S / KNOT * 10) / 10),
        metavar="KNOTS",
        help="steady wind in knots (instead of m/s)",
    )
    parser.add_argument(
        "--wind-from",
        type=number(0, 359.999),
        metavar="DEG",
        help="direction the wind blows from, degrees",
    )
    parser.add_argument("--turbulence", choices=["none", "light", "moderate", "severe"])
    parser.add_argument("--turbulence-model", choices=["milspec", "tustin"])
    parser.add_argument(
        seed_flag,
        dest="sim_seed",
        type=whole_number(0, MAX_TURBULENCE_SEED),
        metavar="N",
        help="turbulence seed",
    )


def simulation_spec_from(args: argparse.Namespace, scenario: Scenario) -> SimulationSpec:
    from flightsim.settings import simulation_spec

    wind = args.wind_speed if args.wind_kt is None else args.wind_kt * KNOT
    return simulation_spec(
        scenario,
        wind_speed_m_s=wind,
        wind_from_deg=args.wind_from,
        turbulence=args.turbulence,
        turbulence_model=args.turbulence_model,
        seed=args.sim_seed,
    )


def validate_and_write(
    mission_path: Path,
    scenario: Scenario,
    spec: SimulationSpec,
    plan: PlanDocument | None,
    out: Path,
    *,
    monte_carlo: MonteCarloOptions | None = None,
    ci_outputs: CiOptions | None = None,
) -> Verdict:
    """Fly, score (and fly the Monte-Carlo flights), write validation.json and flight.csv,
    print the result; the verdict (its line is the caller's to print, last)."""
    # flightsim is imported here so the rest of the CLI does not load JSBSim.
    from flightsim.report import write_validation
    from flightsim.validate import summary, validate

    mission = read_mission(mission_path)
    try:
        result = validate(mission, scenario, spec, plan=plan)
    except MissionFileError as exc:  # the flight names the item; the file is the mission's
        if exc.path:
            raise
        raise MissionFileError(exc.problem, path=str(mission_path), field=exc.field) from None
    varied = monte_carlo_block = None
    if monte_carlo is not None:
        from flightsim.montecarlo import monte_carlo_record

        varied = _fly_monte_carlo(mission, scenario, spec, plan, monte_carlo)
        monte_carlo_block = monte_carlo_record(varied)
    added = {
        "mission_file": str(mission_path),
        "scenario_file": scenario.source,
        "monte_carlo": monte_carlo_block,
    }
    json_path, csv_path = write_validation(
        out,
        result.log,
        result.report,
        field="--out",
        reference=result.reference_source,
        **added,
    )
    print(summary(result))
    print(f"wrote {json_path} and {csv_path}")
    for failure in result.report.failures:
        print(f"FAILED: {failure}")
    if varied is not None:
        _print_monte_carlo(varied)
    reasons = list(result.report.failures)
    if varied is not None and varied.failed:
        reasons.append(f"{varied.failed} of {len(varied.outcomes)} Monte-Carlo flights failed")
    if ci_outputs is not None:
        from mission_planner.study import ci

        # The baseline --update-baseline writes: validation.json without its `reference`.
        document = result.report.document(**added)
        # Named as batch names the scenario (its file's stem), so a batch.json baseline
        # holds this mission's row.
        name = Path(scenario.source).stem or scenario.name or "scenario"
        rate = ci_outputs.max_failure_rate
        row = ci.validation_row(
            name, scenario.name, scenario.source, document, max_failure_rate=rate
        )
        if rate is not None:  # the bound decides, not each flight
            mc = f"the Monte-Carlo failure rate is above {rate:g}"
            reasons = [] if row.ok else (list(result.report.failures) or [mc])
        # The flight's own words first; the baseline's and the JUnit cases' when only
        # they fail.
        failed = finish(ci_outputs, [row], document.to_text())
        if failed and not reasons:
            reasons = [what for _, what in failed]
    return verdict(reasons)


def _fly_monte_carlo(
    mission: Mission,
    scenario: Scenario,
    spec: SimulationSpec,
    plan: PlanDocument | None,
    options: MonteCarloOptions,
) -> MonteCarloResult:
    from flightsim.montecarlo import FlightOutcome, run_monte_carlo

    bar: Any = None
    if not options.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=options.flights, desc="Monte-Carlo", unit="flight")

    def progress(outcome: FlightOutcome) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"flight {outcome.draw.index}")

    try:
        return run_monte_carlo(
            mission,
            scenario,
            spec,
            options.flights,
            plan=plan,
            workers=options.workers,
            progress=progress,
            executor=options.executor,  # None: local processes, no more than the flights
        )
    finally:
        if bar is not None:
            bar.close()


def _print_monte_carlo(varied: MonteCarloResult) -> None:
    from flightsim.montecarlo import summary

    print(summary(varied))
    failed = [o for o in varied.outcomes if not o.passed]
    for o in failed[:FAILED_FLIGHTS_SHOWN]:
        d = o.draw
        print(
            f"FAILED: Monte-Carlo flight {d.index} (wind {d.wind_speed_m_s:.1f} m/s from "
            f"{d.wind_from_deg:.0f} deg, turbulence {d.turbulence} seed {d.turbulence_seed}, "
            f"heading {d.heading_offset_deg:+.1f} deg, speed {d.speed_offset_m_s:+.1f} m/s): "
            + "; ".join(o.failures)
        )
    if len(failed) > FAILED_FLIGHTS_SHOWN:
        print(f"... and {len(failed) - FAILED_FLIGHTS_SHOWN} more (validation.json monte_carlo)")


def run(args: argparse.Namespace) -> int:
    from flightsim.report import VALIDATION_FILES

    monte_carlo = monte_carlo_options(args)
    outputs = ci_options(args)
    scenario = load_scenario(args.scenario)
    spec = simulation_spec_from(args, scenario)
    plan_path = Path(args.plan) if args.plan else Path(args.mission).with_name("plan.json")
    # Anything named plan.json beside the mission is read (a FIFO, a dangling link: named).
    plan = read_plan_json(plan_path) if args.plan or os.path.lexists(plan_path) else None
    check_outputs(args.out, VALIDATION_FILES, field="--out")  # refused before flying
    with ExitStack() as stack:
        if monte_carlo is not None and monte_carlo.execution.dask:
            # Connected (or started) before the first flight: a bad address is exit 2.
            executor = open_executor(monte_carlo.execution, quiet=monte_carlo.quiet)
            monte_carlo = replace(monte_carlo, executor=stack.enter_context(executor))
        outcome = validate_and_write(
            Path(args.mission),
            scenario,
            spec,
            plan,
            Path(args.out),
            monte_carlo=monte_carlo,
            ci_outputs=outputs,
        )
    print(outcome.line)
    return outcome.code

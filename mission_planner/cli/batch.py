"""`uavplan batch SCENARIO... --out DIR [--validate]`: plan, check, export (and fly) many
scenarios in parallel, one folder each, and a summary table of them all.

The workers plan (and fly) and send back data: the plan.json document and the flight's
log and report. This process writes every file, so a task Dask re-runs after losing a
worker writes nothing twice.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mission_planner.cli.ci_outputs import add_ci_options, ci_options, finish
from mission_planner.cli.commands import help_of
from mission_planner.cli.plan import (
    add_planner_options,
    checked_document,
    scenario_with_overrides,
    summary,
)
from mission_planner.cli.validate import MAX_FLIGHTS, add_simulation_options, simulation_spec_from
from mission_planner.cli.verdict import verdict
from mission_planner.errors import InputError
from mission_planner.fileio import check_outputs, file_set
from mission_planner.mission.documents import BATCH_FORMAT_VERSION, BatchDocument, BatchRow
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.study import ci
from mission_planner.study.execution import (
    Executor,
    TasksFailed,
    add_execution_options,
    execution_from,
    open_executor,
)
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import SimulationSpec

if TYPE_CHECKING:
    from flightsim.validate import Validation
    from mission_planner.mission.documents import MonteCarloRecord


def register(sub: Any) -> None:
    p = sub.add_parser(
        "batch",
        help=help_of("batch"),
        description="Plan every SCENARIO, check and smooth its path and write its plan.json "
        "and, when flyable, its mission files in DIR/NAME (NAME: the file's stem, made "
        "unique); with --validate also fly mission.plan in JSBSim and score it "
        "(validation.json, flight.csv). The scenarios run in parallel, on local processes or "
        "a Dask cluster; the summary table is DIR/batch.json and DIR/batch.md. Exit 0 when "
        "every plan is flyable (and its flight passed); 1 otherwise; 2 for bad input, "
        "refused before anything runs.",
    )
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario files")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--validate", action="store_true", help="also fly each flyable plan in JSBSim")
    p.add_argument(
        "--monte-carlo",
        type=int,
        metavar="N",
        help=f"with --validate: also fly each mission N "
        f"(1 to {MAX_FLIGHTS}) times in conditions drawn from its simulation.monte_carlo, on "
        "the scenario's worker",
    )
    add_planner_options(p)
    add_simulation_options(p, seed_flag="--turbulence-seed")
    add_execution_options(p, what="scenarios")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    add_ci_options(p)
    p.set_defaults(func=run)


# -- one scenario, on a worker -----------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Planned:
    """What a worker sends back for one scenario: the data of its files."""

    name: str
    document: PlanDocument
    summary: str
    validation: Validation | None = None
    monte_carlo: MonteCarloRecord | None = None  # validation.json's monte_carlo block


def _setup() -> None:
    return None


def _plan_one(
    context: None,
    name: str,
    scenario: Scenario,
    simulation: SimulationSpec | None,
    flights: int | None = None,
) -> Planned:
    from mission_planner.planning.planner import plan

    result = plan(scenario)
    document, _, _, _ = checked_document(result)
    validation = None
    monte_carlo = None
    if simulation is not None and document.flyable:
        from flightsim.validate import validate
        from mission_planner.mission.builder import build_mission
        from mission_planner.mission.formats import qgc_plan

        # The mission as mission.plan holds it, as `uavplan run` flies it from the file.
        text = qgc_plan.format_plan(build_mission(document))
        mission = qgc_plan.parse_plan(text, source=f"{name}/mission.plan").mission
        validation = validate(mission, document.scenario_spec, simulation, plan=document)
        if flights is not None:
            from flightsim.montecarlo import monte_carlo_record, run_monte_carlo

            # In this worker's process: the scenarios are what run in parallel.
            varied = run_monte_carlo(
                mission, document.scenario_spec, simulation, flights, plan=document, workers=1
            )
            monte_carlo = monte_carlo_record(varied)
    return Planned(
        name=name,
        document=document,
        summary=summary(result),
        validation=validation,
        monte_carlo=monte_carlo,
    )


# -- the summary -------------------------------------------------------------------------


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def row(
    name: str,
    scenario: Scenario,
    planned: Planned | None,
    *,
    validated: bool,
    error: str | None = None,
    max_failure_rate: float | None = None,
) -> BatchRow:
    """One scenario's line of batch.json: the keys as far as it got (planned, flown)."""
    out: dict[str, Any] = {
        "name": name,
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "error": error,
    }
    if planned is None:
        return BatchRow(**out, feasible=None, flyable=False, ok=False)
    doc = planned.document
    checks = [c for c in doc.checks or () if c.blocking]
    out.update(
        feasible=doc.feasible,
        cost=_finite(doc.cost),
        violation=doc.violation,
        checks_passed=doc.checks_passed,
        checks_failed=sum(1 for c in checks if not c.passed),
        checks_total=len(checks),
        flyable=doc.flyable,
        check_groups=ci.check_groups(doc.checks),
    )
    ok = doc.flyable
    if validated:
        v = planned.validation
        block = None
        if v is not None:
            block = ci.flight_block(v.report.document(monte_carlo=planned.monte_carlo))
        out["validation"] = block
        ok = (
            ok
            and block is not None
            and block.passed
            and ci.monte_carlo_passed(block.monte_carlo, max_failure_rate)
        )
    return BatchRow(**out, ok=ok)


def _num(value: Any, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def _yes(value: Any) -> str:
    return "-" if value is None else "yes" if value else "no"


def table(rows: list[BatchRow], *, validated: bool) -> str:
    """batch.md: one line per scenario."""
    head = "| scenario | feasible | cost | checks passed | flyable |"
    rule = "|---|---|---|---|---|"
    if validated:
        head += (
            " flight passed | legs cross-track p95 / max (m) | min AGL (m) | seconds in threats |"
        )
        rule += "---|---|---|---|"
    lines = [head + " ok |", rule + "---|"]
    for r in rows:
        checks = f"{r.checks_total - r.checks_failed}/{r.checks_total}" if r.checked else "-"
        line = f"| {r.name} | {_yes(r.feasible)} | {_num(r.cost)} | {checks} | {_yes(r.flyable)} |"
        if validated:
            v = r.validation
            if v is None:
                line += " - | - | - | - |"
            else:
                line += (
                    f" {_yes(v.passed)} | {_num(v.cross_track_p95_m)} / "
                    f"{_num(v.cross_track_max_m)} | {_num(v.min_agl_m, 0)} "
                    f"| {_num(v.seconds_inside_threats)} |"
                )
        lines.append(line + f" {_yes(r.ok)} |")
    notes = [f"- {r.name}: raised {r.error}" for r in rows if r.error]
    for r in rows:
        v = r.validation
        if v is not None and v.failures:
            notes.append(f"- {r.name}: flight failed: {'; '.join(v.failures)}")
    ok = sum(1 for r in rows if r.ok)
    text = "\n".join(lines) + f"\n\n{ok} of {len(rows)} scenarios ok.\n"
    if notes:
        text += "\n" + "\n".join(notes) + "\n"
    return text


# -- the command -------------------------------------------------------------------------


def folder_names(paths: list[str]) -> list[str]:
    """Each file's stem, with -2, -3... where two would share a folder."""
    names: list[str] = []
    taken: set[str] = set(SUMMARY_FILES)  # a folder never takes the summary's name
    for path in paths:
        stem = Path(path).stem or "scenario"
        name, k = stem, 1
        while name in taken:
            k += 1
            name = f"{stem}-{k}"
        taken.add(name)
        names.append(name)
    return names


def _scenarios(args: argparse.Namespace) -> list[Scenario]:
    """Every scenario read, validated and overridden before anything runs (exit 2)."""
    return [
        scenario_with_overrides(argparse.Namespace(**{**vars(args), "scenario": path}))
        for path in args.scenarios
    ]


def _simulations(
    args: argparse.Namespace, scenarios: list[Scenario]
) -> list[SimulationSpec | None]:
    if not args.validate:
        return [None] * len(scenarios)
    from flightsim.airframes import airframe_for  # JSBSim only with --validate

    specs: list[SimulationSpec | None] = []
    for scenario in scenarios:
        spec = simulation_spec_from(args, scenario)
        # A vehicle no airframe can fly is refused before planning, as `uavplan run` does.
        ends = (scenario.start[2] * scenario.scale, scenario.goal[2] * scenario.scale)
        airframe_for(
            scenario, spec.aircraft, altitudes_m=ends, autopilot_bank_deg=spec.max_bank_deg
        )
        specs.append(spec)
    return specs


def _run_all(
    executor: Executor,
    tasks: list[tuple[str, Scenario, SimulationSpec | None, int | None]],
    quiet: bool,
) -> tuple[list[Planned | None], dict[int, str]]:
    bar: Any = None
    if not quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc="batch", unit="scenario")

    def progress(planned: Planned) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(planned.name)

    errors: dict[int, str] = {}
    results: list[Planned | None]
    try:
        done = executor.map(
            _plan_one,
            tasks,
            setup=_setup,
            progress=progress,
            describe=lambda t: f"scenario {t[0]} ({t[1].source})",
        )
        results = list(done)
    except TasksFailed as failed:
        results = failed.results
        errors = {f.index: f.error for f in failed.failures}
    finally:
        if bar is not None:
            bar.close()
    return results, errors


SUMMARY_FILES = ("batch.json", "batch.md")


def _check_outputs(out: Path, names: list[str], validate: bool) -> None:
    """Every folder and file the batch writes, checked before anything runs."""
    from mission_planner.mission.builder import PLAN_FILES

    files = list(PLAN_FILES)
    if validate:
        from flightsim.report import VALIDATION_FILES

        files += VALIDATION_FILES
    check_outputs(out, SUMMARY_FILES, field="--out")
    for name in names:
        check_outputs(out / name, files, field="--out")


def _write(out: Path, planned: Planned, scenario: Scenario) -> list[Path]:
    from mission_planner.mission.builder import write_plan_outputs

    folder = out / planned.name
    written = write_plan_outputs(planned.document, folder, field="--out")
    v = planned.validation
    if v is not None:
        from flightsim.report import write_validation

        written += write_validation(
            folder,
            v.log,
            v.report,
            field="--out",
            mission_file=str(folder / "mission.plan"),
            scenario_file=scenario.source,
            reference=v.reference_source,
            monte_carlo=planned.monte_carlo,
        )
    return written


def run(args: argparse.Namespace) -> int:
    from mission_planner.study.experiments import default_workers

    execution = execution_from(args, default_workers=default_workers())
    out = Path(args.out)
    flights_ok = args.validate and 1 <= (args.monte_carlo or 0) <= MAX_FLIGHTS
    if args.monte_carlo is not None and not flights_ok:
        raise InputError(
            f"expected a number of flights from 1 to {MAX_FLIGHTS}, with --validate; got "
            f"{args.monte_carlo}" + ("" if args.validate else " without --validate"),
            path="command line",
            field="--monte-carlo",
        )
    options = ci_options(args)
    scenarios = _scenarios(args)
    simulations = _simulations(args, scenarios)
    names = folder_names(list(args.scenarios))
    _check_outputs(out, names, args.validate)
    flights = [args.monte_carlo if s is not None else None for s in simulations]
    tasks = list(zip(names, scenarios, simulations, flights, strict=True))
    started = time.perf_counter()
    with open_executor(execution, quiet=args.quiet) as executor:
        results, errors = _run_all(executor, tasks, args.quiet)
        where = executor.where
        workers = executor.workers
    rows = []
    for i, (name, scenario, _, _) in enumerate(tasks):
        planned = results[i]
        if planned is not None:
            _write(out, planned, scenario)
            if not args.quiet:
                print(planned.summary)
        rows.append(
            row(
                name,
                scenario,
                planned,
                validated=args.validate,
                error=errors.get(i),
                max_failure_rate=options.max_failure_rate,
            )
        )
    text = table(rows, validated=args.validate)
    document = BatchDocument(
        format_version=BATCH_FORMAT_VERSION,
        scenarios=tuple(rows),
        validated=bool(args.validate),
        passed=all(r.ok for r in rows),
        workers=workers,
        wall_time_s=time.perf_counter() - started,
    )
    with file_set(out, SUMMARY_FILES, field="--out") as files:
        json_path = files.stage("batch.json", document.to_text())
        md_path = files.stage("batch.md", text)
    if not args.quiet:
        print(text, end="")
        print(f"{len(tasks)} scenarios in {document.wall_time_s:.1f} s on {where}")
        print(f"wrote {json_path} and {md_path}")
    # One reason per scenario that failed: the first of its cases (the rest are above, in
    # batch.md and in the JUnit report).
    first: dict[str, str] = {}
    for name, what in finish(options, rows, document.to_text(), quiet=args.quiet):
        first.setdefault(name, what)
    for r in rows:
        if not r.ok:
            first.setdefault(r.name, _why(r))
    outcome = verdict([f"{name}: {what}" for name, what in first.items()])
    print(outcome.line)
    return outcome.code


def _why(row: BatchRow) -> str:
    """What failed of a scenario's row, in a few words."""
    if row.error is not None:
        return row.error.splitlines()[0][:200]
    if row.feasible is not True:
        return "no feasible path found"
    if not row.flyable:
        return f"{row.checks_failed} of {row.checks_total} checks failed"
    return "the flight failed"

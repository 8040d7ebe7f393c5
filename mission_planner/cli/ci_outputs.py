"""The CI options of `batch --validate` and `validate` (--junit, --summary, --baseline,
--update-baseline, --max-failure-rate) and their wiring: checked and the baseline read
before anything runs, the files written after (mission_planner.study.ci holds the logic)."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mission_planner.errors import InputError
from mission_planner.fileio import (
    loads_json,
    output_file,
    read_text_limited,
    write_text_atomic,
)
from mission_planner.limits import MAX_BASELINE_BYTES, MAX_SCENARIO_BYTES
from mission_planner.mission.documents import BatchRow
from mission_planner.study import ci


def add_ci_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("CI outputs (docs/ci.md)")
    group.add_argument(
        "--junit",
        metavar="FILE",
        help="JUnit XML: a test suite per scenario, a test case per "
        "check and per flight figure with its limit",
    )
    group.add_argument(
        "--summary", metavar="FILE", help="GitHub-flavoured markdown for a job's step summary"
    )
    group.add_argument(
        "--baseline",
        metavar="FILE",
        help="a batch.json (or validation.json) of an earlier "
        "run: fail when a flight figure worsens beyond its tolerance, naming the figure",
    )
    group.add_argument(
        "--update-baseline",
        action="store_true",
        help="write this run's batch.json "
        "(validation.json) to --baseline instead of comparing with it",
    )
    group.add_argument(
        "--max-failure-rate",
        type=float,
        metavar="P",
        help="with --monte-carlo: fail when the "
        "upper confidence bound of the failure rate is above P (0 to 1; default: any failed "
        "flight fails)",
    )


@dataclass(frozen=True, kw_only=True)
class CiOptions:
    junit: Path | None
    summary: Path | None
    baseline_path: Path | None
    update_baseline: bool
    baseline: dict[str, BatchRow] | None  # read, by scenario name
    max_failure_rate: float | None


def ci_options(args: argparse.Namespace) -> CiOptions:
    """The options checked and the baseline read (exit 2 before anything runs)."""
    rate = args.max_failure_rate
    if rate is not None:
        if not (math.isfinite(rate) and 0.0 <= rate < 1.0):
            raise InputError(
                f"expected a rate from 0 to below 1, got {rate:g}",
                path="command line",
                field="--max-failure-rate",
            )
        if args.monte_carlo is None:
            raise InputError(
                "a failure-rate bound needs Monte-Carlo flights (--monte-carlo N)",
                path="command line",
                field="--max-failure-rate",
            )
    if args.update_baseline and not args.baseline:
        raise InputError(
            "says where to write the baseline: give --baseline FILE",
            path="command line",
            field="--update-baseline",
        )
    outputs = [("--junit", args.junit), ("--summary", args.summary)]
    if args.update_baseline:
        outputs.append(("--baseline", args.baseline))
    seen: dict[Path, str] = {}
    for flag, name in outputs:
        if not name:
            continue
        real = output_file(name, field=flag).absolute()  # the output door: exit 2 by name
        if real in seen:
            raise InputError(f"is also {seen[real]}'s file", path=name, field=flag)
        seen[real] = flag
    baseline = None
    if args.baseline and not args.update_baseline:
        text = read_text_limited(
            args.baseline,
            max_bytes=MAX_BASELINE_BYTES,
            what="baseline",
            error=InputError,
            field="--baseline",
        )
        data = loads_json(text, source=args.baseline, error=InputError, what="baseline")
        baseline = ci.parse_baseline(data, source=args.baseline)
    return CiOptions(
        junit=Path(args.junit) if args.junit else None,
        summary=Path(args.summary) if args.summary else None,
        baseline_path=Path(args.baseline) if args.baseline else None,
        update_baseline=bool(args.update_baseline),
        baseline=baseline,
        max_failure_rate=rate,
    )


def _lines(files: Sequence[str]) -> dict[str, dict[str, int]]:
    out = {}
    for name in set(files):
        try:
            text = read_text_limited(name, max_bytes=MAX_SCENARIO_BYTES, what="scenario")
        except InputError:  # moved since it was read: the annotation goes on line 1
            text = ""
        out[name] = ci.scenario_lines(text)
    return out


def _relative(path: str) -> str:
    """A scenario file as GitHub annotates it: relative to the workspace (the checkout)."""
    root = os.environ.get("GITHUB_WORKSPACE") or os.getcwd()
    try:
        return str(Path(path).resolve().relative_to(Path(root).resolve()))
    except ValueError:
        return path


def finish(
    options: CiOptions,
    rows: Sequence[BatchRow],
    baseline_text: str,
    *,
    quiet: bool = False,
) -> tuple[tuple[str, str], ...]:
    """Compare with the baseline, write the JUnit XML and the summary, print the GitHub
    annotations (under GitHub Actions), update the baseline (`baseline_text`: this run's
    batch.json or validation.json); each failed case as (scenario, what) (none: passed)."""
    regressions = (
        ci.compare_with_baseline(rows, options.baseline) if options.baseline is not None else None
    )
    suites = ci.suites(rows, max_failure_rate=options.max_failure_rate, regressions=regressions)
    written = []
    if options.junit is not None:
        written.append(write_text_atomic(options.junit, ci.junit_xml(suites)))
    if options.summary is not None:
        written.append(write_text_atomic(options.summary, ci.summary_markdown(suites)))
    if options.update_baseline and options.baseline_path is not None:
        written.append(write_text_atomic(options.baseline_path, baseline_text))
    if os.environ.get("GITHUB_ACTIONS") == "true":
        files = [s.scenario_file for s in suites]
        lines = {_relative(k): v for k, v in _lines(files).items()}
        named = [
            ci.Suite(name=s.name, scenario_file=_relative(s.scenario_file), cases=s.cases)
            for s in suites
        ]
        for line in ci.github_annotations(named, lines):
            print(line)
    if not quiet and written:
        print("wrote " + ", ".join(str(p) for p in written))
    if regressions is not None and not quiet:
        for name, cases in regressions.items():
            for case in cases:
                if case.failure is not None:
                    print(f"BASELINE: {name}: {case.failure}")
    return tuple(
        (s.name, c.failure or c.error or "") for s in suites for c in s.cases if not c.passed
    )

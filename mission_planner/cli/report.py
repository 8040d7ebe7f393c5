"""`uavplan report DIR`: write DIR/report.html from the plan (and flight) in DIR."""

from __future__ import annotations

import argparse
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.study.report import write_report


def register(sub: Any) -> None:
    p = sub.add_parser("report", help=help_of("report"))
    p.add_argument("dir", help="directory holding plan.json (and validation.json, flight.csv)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = write_report(args.dir)
    if not args.quiet:
        print(f"wrote {path}")
    return 0

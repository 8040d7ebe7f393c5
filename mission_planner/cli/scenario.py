"""`uavplan scenario generate`: a random instance of a scenario family, proven solvable."""

from __future__ import annotations

import argparse
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.cli.plan import number, whole_number
from mission_planner.fileio import output_file
from mission_planner.limits import MAX_INTEGER
from mission_planner.study.families import FAMILIES, generate, write_generated


def register(sub: Any) -> None:
    p = sub.add_parser("scenario", help=help_of("scenario"))
    commands = p.add_subparsers(dest="scenario_command", required=True, metavar="COMMAND")
    g = commands.add_parser(
        "generate",
        help="write one instance of a scenario family",
        description="Draw instance SEED of a scenario family at a difficulty, prove it "
        "solvable with a witness path (feasible under the planner's own constraints; drawn "
        "again until one is) and write it as a scenario file, the witness in its header. "
        "The same family, seed and difficulty give the same file. Exit 2 for bad input.",
    )
    g.add_argument("--family", required=True, choices=list(FAMILIES), help="the family")
    g.add_argument("--seed", required=True, type=whole_number(0, MAX_INTEGER), help="instance")
    g.add_argument(
        "--difficulty", type=number(0.0, 1.0), default=0.5, help="0 easy .. 1 hard (default 0.5)"
    )
    g.add_argument("--out", required=True, help="the scenario file to write (.yaml)")
    g.add_argument("--quiet", action="store_true", help="print nothing")
    g.set_defaults(func=run_generate)


def run_generate(args: argparse.Namespace) -> int:
    target = output_file(args.out, field="--out")  # refused before drawing
    generated = generate(args.family, args.seed, difficulty=args.difficulty)
    path = write_generated(generated, target)
    if not args.quiet:
        s = generated.scenario
        print(
            f"{s.name}: {len(s.threats)} threats, {s.planner.waypoints} waypoints; witness "
            f"cost {generated.witness_cost:.1f} (feasible), drawn in {generated.attempts} "
            f"attempt(s)\nwrote {path}"
        )
    return 0

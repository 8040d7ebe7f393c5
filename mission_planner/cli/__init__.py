"""The `uavplan` command line: wires the stages together and holds no logic of its own.

Each command lives in its own module with `register(subparsers)`; bad input surfaces as a
`UserError` and becomes one message on stderr and its exit code, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..errors import UserError

# Modules under mission_planner.cli, one per command (or family of commands).
COMMAND_MODULES: tuple[str, ...] = (
    "run",
    "plan",
    "check",
    "export",
    "inspect",
    "validate",
    "transfer",
    "compare",
    "report",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavplan",
        description="Plan, check, export, upload and validate fixed-wing UAV trajectories.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args) or 0)
    except UserError as exc:
        print(f"uavplan {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"uavplan {args.command}: interrupted", file=sys.stderr)
        return 130
    return code

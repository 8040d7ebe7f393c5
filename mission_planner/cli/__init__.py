"""The `uavplan` command line: wires the stages together and holds no logic of its own.

Each command lives in its own module with `register(subparsers)`; bad input surfaces as a
`UserError` and becomes one message on stderr and its exit code, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from mission_planner import __version__
from mission_planner.errors import UserError

# Modules under mission_planner.cli, one per command (or family of commands).
COMMAND_MODULES: tuple[str, ...] = (
    "run",
    "plan",
    "check",
    "export",
    "inspect",
    "validate",
    "transfer",
    "params",
    "sitl",
    "compare",
    "report",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavplan",
        description="Plan, check, export, upload and validate fixed-wing UAV trajectories.",
    )
    parser.add_argument("--version", action="version", version=f"uavplan {__version__}")
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="log what happens on stderr (-v: steps, -vv: every MAVLink message)",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def command_reference() -> str:
    """Every command's --help, as docs/commands.md holds it (a test keeps them equal)."""
    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal: make it fixed
    try:
        parser = build_parser()
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parts = [
            "# Command reference\n\n"
            "Generated from the commands' own `--help` by\n"
            "`python -m mission_planner.cli.reference > docs/commands.md`;\n"
            "`tests/test_docs.py` fails when it is out of date.\n",
            "```\n" + parser.format_help() + "```\n",
        ]
        for name, command in sub.choices.items():
            parts.append(f"## uavplan {name}\n\n```\n{command.format_help()}```\n")
        return "\n".join(parts)
    finally:
        if previous is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = previous


def configure_logging(verbosity: int) -> None:
    """Warnings always; -v adds the steps (INFO), -vv the details (DEBUG), on stderr."""
    level = logging.WARNING if verbosity <= 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    logging.basicConfig(
        level=level, format="%(asctime)s %(name)s %(levelname)s: %(message)s", force=True
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    try:
        code = int(args.func(args) or 0)
    except UserError as exc:
        print(f"uavplan {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"uavplan {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`uavplan ... | head`): the files are written, the rest of
        # the output has nowhere to go. Point stdout at nothing so exit does not fail too.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    return code

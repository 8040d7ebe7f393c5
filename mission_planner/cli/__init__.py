"""The `uavplan` command line: wires the stages together and holds no logic of its own.

Each command lives in its own module with `register(subparsers)`; an error of one of the
four kinds (mission_planner.errors) becomes one message on stderr and its kind's exit code
(`EXIT_CODES`), never a traceback; anything else is our bug: one line and exit 3 (the
traceback with -v).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import threading
import traceback
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

from mission_planner import __version__
from mission_planner.errors import (
    ExecutionError,
    FlightError,
    InputError,
    LinkError,
    UavplanError,
)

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
    "scenario",
    "batch",
    "report",
)

# What each kind of error means to a script (docs/limits.md), in the one table that says
# so: the errors carry a kind, never a number. An error of no kind is a bug like any other.
EXIT_CODES: dict[type[UavplanError], int] = {
    InputError: 2,
    LinkError: 1,
    FlightError: 1,
    ExecutionError: 1,
}
BUG_EXIT_CODE = 3


def exit_code(exc: BaseException) -> int:
    """The exit code `exc` ends the command with: its kind's, else BUG_EXIT_CODE."""
    return next((code for kind, code in EXIT_CODES.items() if isinstance(exc, kind)), BUG_EXIT_CODE)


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


class Terminated(BaseException):
    """SIGTERM, raised where the process is, so that temporary files are removed on the way
    out (a BaseException, like KeyboardInterrupt: no `except Exception` swallows it)."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated(signum)


@contextmanager
def _signals_as_exceptions() -> Iterator[None]:
    """SIGTERM raises Terminated and SIGINT KeyboardInterrupt for as long as the command
    runs, its imports included (numba's and scipy's take seconds); the previous handlers
    come back afterwards (in-process callers keep theirs)."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set signal handlers (in-process callers)
        return
    previous = {
        signal.SIGTERM: signal.signal(signal.SIGTERM, _raise_terminated),
        signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
    }
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """The exit-code contract (docs/limits.md): 0 success; 1 refused, infeasible or failed;
    2 bad input; 3 a bug of ours (one line, the traceback with -v); 130 and 143 when
    interrupted (SIGINT, SIGTERM), after removing any temporary file."""
    name, verbose = "uavplan", 0
    try:
        with _signals_as_exceptions():
            # Inside: building the parser imports every command (seconds of numba and
            # scipy), and a signal then is an interruption like any other.
            args = build_parser().parse_args(argv)
            name, verbose = f"uavplan {args.command}", args.verbose
            configure_logging(verbose)
            code = int(args.func(args) or 0)
            sys.stdout.flush()  # a closed pipe shows here, not at exit
    except tuple(EXIT_CODES) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{name}: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:
        # The reader went away (`uavplan ... | head`): the files are written, the rest of
        # the output has nowhere to go. Point stdout at nothing so exit does not fail too.
        _silence_stdout()
        return 1
    except Exception as exc:  # the last resort: our own bug, never bad input
        stop = _interruption(exc)
        if stop is not None:  # a signal inside compiled code comes out wrapped
            print(f"{name}: {stop[0]}", file=sys.stderr)
            return stop[1]
        if verbose:
            traceback.print_exc()
        hint = "" if verbose else " (uavplan -v shows the traceback)"
        print(
            f"{name}: internal error: {type(exc).__name__}: {_first_line(exc)}; this is a bug "
            f"in uavplan, please report it{hint}",
            file=sys.stderr,
        )
        return BUG_EXIT_CODE
    return code


def _interruption(exc: BaseException) -> tuple[str, int] | None:
    """("interrupted", 130) or ("terminated", 143) when `exc` was caused by SIGINT or
    SIGTERM: numba's compiled code, interrupted, raises a SystemError whose context is the
    KeyboardInterrupt or Terminated the handler raised."""
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        seen.add(id(cause))
        if isinstance(cause, KeyboardInterrupt):
            return "interrupted", 130
        if isinstance(cause, Terminated):
            return "terminated", 143
        cause = cause.__cause__ or cause.__context__
    return None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return (text.splitlines()[0] if text else "")[:200]


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is no file (a test's StringIO)
        pass

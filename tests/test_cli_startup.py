"""`uavplan` answers at once: the parser knows every command by name and summary
(mission_planner.cli.commands) and imports only the chosen command's module, so `--help`
and `--version` import no stage, and each command parses as the full parser would."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from mission_planner.cli import COMMAND_MODULES, build_parser
from mission_planner.cli.commands import COMMANDS

from helpers import ROOT

# What a command's start-up must not pay for unless it is that command's job.
HEAVY = ("numba", "scipy", "jsbsim", "pymavlink", "matplotlib", "flightsim")
STAGES = ("mission_planner.planning", "mission_planner.path", "mission_planner.world")


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _imported(*arguments: str) -> set[str]:
    """The modules a fresh `uavplan ARGUMENTS` has imported by the time it exits."""
    code = (
        "import sys\n"
        "from mission_planner.cli import main\n"
        "try:\n"
        f"    main({list(arguments)!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print('\\n'.join(sys.modules))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return set(done.stdout.split())


def test_the_table_names_every_command_in_the_order_and_module_that_registers_it() -> None:
    full = build_parser()
    assert list(_subcommands(full)) == list(COMMANDS)
    for module in COMMAND_MODULES:
        registered = _subcommands(
            build_parser([n for n, c in COMMANDS.items() if c.module == module])
        )
        for name, entry in COMMANDS.items():
            has_arguments = len(registered[name]._actions) > 0
            assert has_arguments == (entry.module == module), (module, name)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_command_parsed_alone_is_the_command_of_the_full_parser(name: str) -> None:
    alone = _subcommands(build_parser([name]))[name]
    full = _subcommands(build_parser())[name]
    assert alone.format_help() == full.format_help()
    summaries = {a.dest: a.help for a in _choices_help(build_parser([]))}
    assert summaries[name] == COMMANDS[name].summary


def _choices_help(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return list(action._choices_actions)


@pytest.mark.parametrize("arguments", [("--version",), ("--help",), ()])
def test_help_and_version_import_no_stage(arguments: tuple[str, ...]) -> None:
    imported = _imported(*arguments)
    heavy = sorted(m for m in imported if m.split(".")[0] in HEAVY or m.startswith(STAGES))
    assert heavy == [], heavy
    assert not any(
        m.startswith("mission_planner.cli.") and m != "mission_planner.cli.commands"
        for m in imported
    ), sorted(m for m in imported if m.startswith("mission_planner.cli."))


def test_inspect_imports_no_planner_no_flight_and_no_compiled_kernels() -> None:
    imported = _imported("inspect", str(ROOT / "tests" / "data" / "qgc-ardupilot-plane.plan"))
    assert "mission_planner.cli.inspect" in imported  # it did run
    heavy = sorted(
        m for m in imported if m.split(".")[0] in ("numba", "scipy", "jsbsim", "flightsim")
    )
    assert heavy == [], heavy
    assert not any(m.startswith("mission_planner.planning") for m in imported)

"""The documentation that is generated from the code is up to date."""

from __future__ import annotations

from mission_planner.cli import command_reference

from helpers import ROOT


def test_command_reference_is_current() -> None:
    documented = (ROOT / "docs" / "commands.md").read_text()
    assert documented == command_reference(), (
        "docs/commands.md is stale: python -m mission_planner.cli.reference > docs/commands.md"
    )


def test_readme_opens_with_the_two_commands() -> None:
    readme = (ROOT / "README.md").read_text()
    lines = readme.splitlines()
    commands = [line.strip() for line in lines if line.startswith("    python3 -m venv")]
    assert commands[0].endswith("uavplan run missions/paper.yaml --out out/paper")
    setup = 'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && '
    assert commands[1].startswith(setup) and commands[1].endswith("python -m pytest")
    ci = (ROOT / ".ci" / "run").read_text()
    # CI runs exactly the README's test command, after its own setup.
    assert ci.rstrip().splitlines()[-1] == commands[1].removeprefix(setup)

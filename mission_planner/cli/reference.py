"""`python -m mission_planner.cli.reference`: print the command reference (docs/commands.md)."""

import sys

from mission_planner.cli import command_reference

sys.stdout.write(command_reference())

"""`python -m mission_planner` is the `uavplan` command."""

import sys

from mission_planner.cli import main

sys.exit(main())

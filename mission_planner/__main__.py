"""`python -m mission_planner` is the `uavplan` command."""

import sys

from .cli import main

sys.exit(main())

"""`python -m mission_planner` is the `uavplan` command."""

import signal
import sys


def _stopped(signum: int, frame: object) -> None:
    # Until the command's own handlers are in (mission_planner.cli.main): nothing is
    # written yet, so nothing to remove; the exit code is the shell's 128 + signal.
    name = "interrupted" if signum == signal.SIGINT else "terminated"
    print(f"uavplan: {name}", file=sys.stderr)
    sys.exit(128 + signum)


# First, before any import that takes time: from here on a signal is an exit code.
signal.signal(signal.SIGTERM, _stopped)
signal.signal(signal.SIGINT, _stopped)

from mission_planner.cli import main  # noqa: E402

sys.exit(main())

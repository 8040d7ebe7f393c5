"""Errors a user can act on: each names the file, the field and the problem.

The CLI prints these without a traceback and exits with `exit_code`; anything else
that escapes is our own bug and keeps its traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input or a refused operation; printed as one message, never a traceback."""

    exit_code = 2

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None):
        self.path = path
        self.field = field
        self.problem = message
        where = ": ".join(part for part in (path, field) if part)
        super().__init__(f"{where}: {message}" if where else message)


class ScenarioError(UserError):
    """A scenario file is missing, malformed, or has a wrong or out-of-range field."""


class MissionFileError(UserError):
    """A `.plan`, `.waypoints` or `plan.json` file cannot be read or represented."""


class OutputError(UserError):
    """An output path that cannot take the file: a directory, FIFO, device or socket where
    a file goes (or the reverse), a link that dangles or loops, a directory we may not
    write. Bad input (exit 2): nothing was written."""


class WriteFailed(UserError):
    """The file system failed a write it had accepted (full, over quota, a file too large,
    an I/O error): exit 1, and the files it was to replace are as they were."""

    exit_code = 1


# The four kinds every error of the tool is one of (#26). Each module's errors derive from
# one of these; the CLI maps a kind to its exit code in one table (cli/__init__.py).


class InputError(UserError):
    """Bad input: a file, a field, an option or a value the tool cannot take (exit 2)."""


class LinkError(UserError):
    """The MAVLink link or the vehicle at its other end failed or refused (exit 1). The
    link package's errors derive from it and carry a closed result (link/errors.py)."""

    exit_code = 1


class FlightError(UserError):
    """The simulated flight could not be flown (no trim, the model diverged): exit 1."""

    exit_code = 1


class ExecutionError(UserError):
    """Work that was accepted failed while running (a task, a worker, a write): exit 1."""

    exit_code = 1

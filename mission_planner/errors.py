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

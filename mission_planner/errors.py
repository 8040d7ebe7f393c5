"""The errors of the tool: one base, and four kinds every error is one of.

Each names what it can (the file, the field) and the problem. The CLI prints them
without a traceback and maps the kind to an exit code (`EXIT_CODES` in cli/__init__.py);
anything else that escapes is our own bug and keeps its traceback.
"""

from __future__ import annotations


class UavplanError(Exception):
    """An error of uavplan a user can act on, printed as one message, never a traceback.

    Never raised itself: every error is one of the kinds below (tests/test_errors.py), so
    that the CLI can say what it means (docs/limits.md)."""

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None):
        self.path = path
        self.field = field
        self.problem = message
        where = ": ".join(part for part in (path, field) if part)
        super().__init__(f"{where}: {message}" if where else message)


# The four kinds (#26). Each module's errors derive from exactly one of them.


class InputError(UavplanError):
    """Bad input: a file, a field, an option or a value the tool cannot take. Nothing was
    written and nothing was sent."""


class LinkError(UavplanError):
    """The MAVLink link or the vehicle at its other end failed or refused. The link
    package's errors derive from it."""


class FlightError(UavplanError):
    """The simulated flight could not be flown (no trim, no aircraft model)."""


class ExecutionError(UavplanError):
    """Work that was accepted failed while running (a task, a worker, a write)."""


class ScenarioError(InputError):
    """A scenario file is missing, malformed, or has a wrong or out-of-range field."""


class MissionFileError(InputError):
    """A `.plan`, `.waypoints` or `plan.json` file cannot be read or represented."""


class OutputError(InputError):
    """An output path that cannot take the file: a directory, FIFO, device or socket where
    a file goes (or the reverse), a link that dangles or loops, a directory we may not
    write. Nothing was written."""


class WriteFailed(ExecutionError):
    """The file system failed a write it had accepted (full, over quota, a file too large,
    an I/O error); the files it was to replace are as they were."""

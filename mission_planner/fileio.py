"""Files in and out: reads of regular files only (never a FIFO, a device or a directory),
bounded in size and depth and decoded with a clear error; writes atomic, one file or a set
of them (a reader sees the old set or the whole new one).

Temporary files are hidden (`.NAME.PID.XXXX.tmp`) beside their targets, removed on any
error or signal that Python sees, and removed by the next write into the directory when a
kill -9 left one behind (its process is gone).
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mission_planner.errors import MissionFileError, UserError
from mission_planner.limits import MAX_NESTING

# ---------------------------------------------------------------------------- reading


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _open_problem(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "a symbolic link that loops (too many levels of links)"
    if exc.errno == errno.ENOENT:
        return "no such file"
    return exc.strerror or str(exc)


def regular_input(
    path: str | os.PathLike[str],
    *,
    what: str,
    error: type[UserError] = MissionFileError,
    field: str | None = None,
) -> Path:
    """`path` when it names a regular file (symbolic links followed); otherwise `error`
    naming the path and what it is: missing, a directory, a FIFO, a device, a socket, a
    link that loops. For readers that open the file themselves (GDAL); the others read
    through `read_bytes_limited`, which checks the file it opened."""
    source = str(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise error(f"cannot read {what}: {_open_problem(exc)}", path=source, field=field) from None
    except ValueError:  # a NUL byte in the name
        raise error(f"cannot read {what}: not a file name", path=source, field=field) from None
    if not stat.S_ISREG(mode):
        raise error(
            f"cannot read {what}: {_kind(mode)}, expected a regular file", path=source, field=field
        )
    return Path(path)


def read_bytes_limited(
    path: str | os.PathLike[str],
    *,
    max_bytes: int,
    what: str,
    error: type[UserError] = MissionFileError,
    field: str | None = None,
    head: bool = False,
) -> bytes:
    """The bytes of `path`, a regular file of at most `max_bytes`; anything else (missing,
    unreadable, a directory, FIFO, device or socket, a link that loops, too large) is
    `error` naming the path. The file is opened without blocking and checked after it is
    opened, so a FIFO put in its place never hangs the read. `head`: only the first
    `max_bytes` bytes, whatever the file's size."""
    source = str(path)
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(f"cannot read {what}: {_open_problem(exc)}", path=source, field=field) from None
    except ValueError:
        raise error(f"cannot read {what}: not a file name", path=source, field=field) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(
                f"cannot read {what}: {_kind(info.st_mode)}, expected a regular file",
                path=source,
                field=field,
            )
        if info.st_size > max_bytes and not head:
            raise error(
                f"larger than {_size(max_bytes)}: not a {what} file", path=source, field=field
            )
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=False) as handle:
            raw = handle.read(max_bytes if head else max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {what}: {_open_problem(exc)}", path=source, field=field) from None
    finally:
        os.close(fd)
    if len(raw) > max_bytes:  # grown since fstat
        raise error(f"larger than {_size(max_bytes)}: not a {what} file", path=source, field=field)
    return raw


def read_text_limited(
    path: str | os.PathLike[str],
    *,
    max_bytes: int,
    what: str,
    error: type[UserError] = MissionFileError,
    bom: bool = False,
    field: str | None = None,
) -> str:
    """The UTF-8 text of `path` (read by `read_bytes_limited`: a regular file of at most
    `max_bytes`), refused by name when it is not UTF-8 (the byte offset said). `bom`: a
    leading UTF-8 byte order mark is allowed (ground stations on Windows write one)."""
    raw = read_bytes_limited(path, max_bytes=max_bytes, what=what, error=error, field=field)
    try:
        return raw.decode("utf-8-sig" if bom else "utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"not UTF-8 text (byte {exc.start}: {raw[exc.start : exc.start + 1]!r})",
            path=str(path),
            field=field,
        ) from None


def _size(n: int) -> str:
    return f"{n // (1024 * 1024)} MB" if n >= 1024 * 1024 else f"{n} bytes"


def nesting_depth(data: Any, *, limit: int = MAX_NESTING) -> int:
    """How deep lists and dicts nest in `data` (a scalar is 0), counted without recursion
    and up to `limit + 1` only."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict | list | tuple):
            depth += 1
            deepest = max(deepest, depth)
            if depth > limit:
                return depth
            children = value.values() if isinstance(value, dict) else value
            stack.extend((child, depth) for child in children)
    return deepest


def loads_json(
    text: str, *, source: str, error: type[UserError] = MissionFileError, what: str = "JSON"
) -> Any:
    """Strict JSON: no NaN or Infinity (not JSON), nesting at most MAX_NESTING deep."""

    def refuse_constant(name: str) -> float:
        raise ValueError(f"{name} is not a number {what} may hold (numbers must be finite)")

    try:
        data = json.loads(text, parse_constant=refuse_constant)
    except json.JSONDecodeError as exc:
        raise error(
            f"line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}", path=source
        ) from None
    except RecursionError:
        raise error(f"nested deeper than {MAX_NESTING} levels: not a {what}", path=source) from None
    except ValueError as exc:  # a constant refused, an integer of more than 4300 digits
        raise error(str(exc).split(";")[0], path=source) from None
    if nesting_depth(data) > MAX_NESTING:
        raise error(f"nested deeper than {MAX_NESTING} levels: not a {what}", path=source)
    return data


# ---------------------------------------------------------------------------- writing


def _temp_for(target: Path) -> tuple[int, Path]:
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent
    )
    return fd, Path(tmp)


def _write_temp(target: Path, text: str) -> Path:
    """`text` in a hidden temporary file beside `target`, flushed to disk; its path."""
    fd, tmp = _temp_for(target)
    try:
        os.chmod(fd, _mode_for(target))
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write `text` to a temporary file beside `path`, fsync it, then rename it over `path`."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(target.parent)
    tmp = _write_temp(target, text)
    try:
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def _mode_for(target: Path) -> int:
    # mkstemp makes the file private (0600); give it the mode a plain open() would, or
    # keep the mode of the file it replaces.
    try:
        return target.stat().st_mode & 0o777
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> Path:
    """Serialise `data` as indented JSON (NaN refused) and write it atomically."""
    return write_text_atomic(path, json_text(data))


def json_text(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


class FileSet:
    """Files written together: each staged to a hidden temporary file, then all renamed
    into place in the order staged, the last one (plan.json) last; `remove` names files
    to delete before the renames. Nothing is renamed until every file is staged, so an
    error while staging leaves the previous set whole and no temporary file behind."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._staged: list[tuple[Path, Path]] = []
        self._remove: list[Path] = []

    def stage(self, name: str, text: str) -> Path:
        target = self.directory / name
        self._staged.append((target, _write_temp(target, text)))
        return target

    def stage_path(self, name: str) -> Path:
        """A hidden temporary path for `name` that the caller writes (with any writer);
        renamed into place with the rest."""
        target = self.directory / name
        fd, tmp = _temp_for(target)
        try:
            os.chmod(fd, _mode_for(target))
        finally:
            os.close(fd)
        self._staged.append((target, tmp))
        return tmp

    def remove(self, name: str) -> None:
        self._remove.append(self.directory / name)

    def _commit(self) -> list[Path]:
        for stale in self._remove:
            stale.unlink(missing_ok=True)
        done: list[Path] = []
        for target, tmp in self._staged:
            os.replace(tmp, target)
            done.append(target)
        self._staged.clear()
        return done

    def _discard(self) -> None:
        for _, tmp in self._staged:
            tmp.unlink(missing_ok=True)
        self._staged.clear()


@contextmanager
def file_set(directory: str | os.PathLike[str]) -> Iterator[FileSet]:
    """`with file_set(DIR) as files: files.stage(name, text)...`: renamed into place
    together when the block ends, discarded when it raises (or a signal interrupts it)."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(out)
    files = FileSet(out)
    try:
        yield files
        files._commit()
    finally:
        files._discard()


_TEMP = re.compile(r"\.(?P<name>.+)\.(?P<pid>\d+)\.[^.]+\.tmp")


def remove_stale_temps(directory: Path) -> list[Path]:
    """Delete the temporary files a killed uavplan left in `directory` (those whose
    process no longer runs); the paths deleted."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        match = _TEMP.fullmatch(entry.name)
        if match is None or _running(int(match["pid"])):
            continue
        path = Path(entry.path)
        path.unlink(missing_ok=True)
        removed.append(path)
    return removed


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # someone else's process (or not a pid we can ask about): leave it
    return True

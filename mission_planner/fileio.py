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
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mission_planner.errors import InputError, MissionFileError, OutputError, WriteFailed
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
    if stat.S_ISREG(mode):
        return "a regular file"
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
    error: type[InputError] = MissionFileError,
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


def input_directory(
    path: str | os.PathLike[str],
    *,
    what: str,
    error: type[InputError] = MissionFileError,
    field: str | None = None,
) -> Path:
    """`path` when it names a directory (symbolic links followed); otherwise `error`
    naming the path and what it is: missing, a regular file, a FIFO, a device, a link
    that loops."""
    source = str(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise error(f"cannot read {what}: {_open_problem(exc)}", path=source, field=field) from None
    except ValueError:
        raise error(f"cannot read {what}: not a file name", path=source, field=field) from None
    if not stat.S_ISDIR(mode):
        raise error(f"{_kind(mode)}, expected {what}, a directory", path=source, field=field)
    return Path(path)


def read_bytes_limited(
    path: str | os.PathLike[str],
    *,
    max_bytes: int,
    what: str,
    error: type[InputError] = MissionFileError,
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
    error: type[InputError] = MissionFileError,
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
    text: str, *, source: str, error: type[InputError] = MissionFileError, what: str = "JSON"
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
#
# An output path names a regular file, or a name not yet taken, in a directory we may
# write into. Nothing else: a rename over a device, FIFO or socket replaces it (as root,
# `--out /dev/null` would leave /dev/null a regular file), and opening one to write into
# can block for ever (a FIFO without a reader) or do what the device does. A symbolic link
# to a regular file is written through (the link stays, its file gets the new contents);
# a link to anything else, one that dangles and one that loops are refused.

# The path given cannot take the file (exit 2); any other failure is the file system's
# (a full disk, a quota, a file too large, an I/O error: exit 1).
_UNUSABLE = frozenset(
    {
        errno.EACCES,
        errno.EPERM,
        errno.EROFS,
        errno.ENOTDIR,
        errno.EISDIR,
        errno.ELOOP,
        errno.ENAMETOOLONG,
        errno.ENOENT,
        errno.EBUSY,
        errno.EXDEV,
    }
)


def _refused(problem: str, path: str | os.PathLike[str], field: str | None) -> OutputError:
    return OutputError(problem, path=str(path), field=field)


def _write_error(
    exc: OSError, path: str | os.PathLike[str], field: str | None
) -> OutputError | WriteFailed:
    """An OSError of a write as the user's error: the path unusable (exit 2), or the file
    system failing it (exit 1); either way nothing was replaced."""
    reason = exc.strerror or str(exc)
    if exc.errno in _UNUSABLE:
        return _refused(f"cannot write: {reason}", path, field)
    return WriteFailed(
        f"cannot write: {reason} (nothing was replaced: the files there are as they were)",
        path=str(path),
        field=field,
    )


def _writable(directory: Path, field: str | None) -> None:
    """Refuse a directory this process may not create files in (read-only, or no write
    permission), before any work is done for it."""
    try:
        read_only = bool(os.statvfs(directory).f_flag & os.ST_RDONLY)
    except OSError:
        read_only = False  # advice only: the write itself says
    if read_only:
        raise _refused("cannot write: a read-only file system", directory, field)
    effective = os.access in os.supports_effective_ids
    if not os.access(directory, os.W_OK | os.X_OK, effective_ids=effective):
        raise _refused("cannot write into this directory: permission denied", directory, field)


def _existing_ancestor(path: Path, field: str | None) -> Path:
    """The nearest ancestor of an absent `path` that exists, which must be a directory
    (links followed) we may write into: the directories between are created on writing."""
    for parent in path.absolute().parents:
        try:
            mode = os.stat(parent).st_mode
        except FileNotFoundError:
            if os.path.islink(parent):
                raise _refused(
                    "a symbolic link to nothing (it dangles), expected a directory", parent, field
                ) from None
            continue
        except OSError as exc:
            raise _refused(_open_problem(exc), parent, field) from None
        if not stat.S_ISDIR(mode):
            raise _refused(f"{_kind(mode)}, expected a directory", parent, field)
        _writable(parent, field)
        return parent
    raise _refused("no directory to write into", path, field)  # pragma: no cover


def _unstattable(exc: OSError | ValueError, path: Path, field: str | None) -> OutputError:
    """An output path whose stat failed (other than absent), as the user's error."""
    if isinstance(exc, ValueError):  # a NUL byte in the name
        return _refused("not a file name", path, field)
    problem = _open_problem(exc)
    if exc.errno == errno.ENOTDIR:
        problem = "a part of the path is not a directory"
    return _refused(problem, path, field)


def output_directory(path: str | os.PathLike[str], *, field: str | None = None) -> Path:
    """`path` when it is a directory we may write into (a symbolic link to one is fine),
    or is absent under one (it is created when written to); otherwise OutputError (exit 2)
    naming it and what it is: a regular file, a FIFO, a device, a link that dangles or
    loops, a directory we may not write. Creates nothing."""
    target = Path(path)
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        if os.path.islink(target):
            raise _refused(
                "a symbolic link to nothing (it dangles), expected a directory", target, field
            ) from None
        _existing_ancestor(target, field)
        return target
    except (OSError, ValueError) as exc:
        raise _unstattable(exc, target, field) from None
    if not stat.S_ISDIR(mode):
        raise _refused(f"{_kind(mode)}, expected a directory", target, field)
    _writable(target, field)
    return target


def output_file(path: str | os.PathLike[str], *, field: str | None = None) -> Path:
    """Where an output named `path` is written: `path` when it is absent or a regular
    file, the regular file a symbolic link leads to (the link is kept); otherwise
    OutputError (exit 2) naming it and what it is: a directory, a FIFO, a device, a
    socket, a link that dangles, loops or leads to one of those, a directory we may not
    write. Creates nothing."""
    named = Path(path)
    if named.name in ("", ".", ".."):
        raise _refused("a directory, expected a file name", named, field)
    try:
        info = os.lstat(named)
    except FileNotFoundError:
        _existing_ancestor(named, field)
        return named
    except (OSError, ValueError) as exc:
        raise _unstattable(exc, named, field) from None
    real = named
    if stat.S_ISLNK(info.st_mode):
        try:
            real = Path(os.path.realpath(named, strict=True))
            info = os.stat(real)
        except OSError as exc:
            problem = (
                "a symbolic link to nothing (it dangles), expected a regular file"
                if exc.errno == errno.ENOENT
                else _open_problem(exc)
            )
            raise _refused(problem, named, field) from None
        if not stat.S_ISREG(info.st_mode):
            raise _refused(
                f"a symbolic link to {_kind(info.st_mode)} ({real}), expected a regular file",
                named,
                field,
            )
    elif not stat.S_ISREG(info.st_mode):
        raise _refused(f"{_kind(info.st_mode)}, expected a regular file", named, field)
    _writable(real.parent, field)
    return real


def _removable(path: Path, field: str | None) -> None:
    """A stale output to delete must be a regular file or a link (which alone goes)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise _refused(_open_problem(exc), path, field) from None
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        raise _refused(f"{_kind(mode)}, expected a regular file", path, field)


def check_outputs(
    directory: str | os.PathLike[str],
    names: Iterable[str],
    *,
    remove: Iterable[str] = (),
    field: str | None = None,
) -> dict[str, Path]:
    """Every file a command will write in `directory` (`names`) and may delete there
    (`remove`), checked before any work is done for them: the directory by
    `output_directory`, each file by `output_file`. Where each name is written."""
    out = output_directory(directory, field=field)
    targets = {name: output_file(out / name, field=field) for name in names}
    for name in remove:
        _removable(out / name, field)
    return targets


def _temp_for(target: Path) -> tuple[int, Path]:
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent
    )
    return fd, Path(tmp)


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


def json_text(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


class FileSet:
    """Files written together: each staged to a hidden temporary file beside it, then all
    renamed into place in the order staged (the last one last), after the files named to
    be removed are deleted. Every target was checked before the first was staged, and is
    checked again before the first rename; nothing is renamed until every file is staged,
    so a refusal or a failure while staging (a full disk) leaves the previous set whole
    and no temporary file behind."""

    def __init__(
        self, targets: dict[str, tuple[Path, Path]], remove: list[Path], field: str | None
    ):
        self._targets = targets  # name -> (the path as named, where it is written)
        self._remove = remove
        self._field = field
        self._staged: list[tuple[str, Path]] = []

    def _target(self, name: str) -> tuple[Path, Path]:
        if name not in self._targets:
            raise ValueError(f"{name!r} is not one of the set's files: {', '.join(self._targets)}")
        if any(staged == name for staged, _ in self._staged):
            raise ValueError(f"{name!r} is staged twice")
        return self._targets[name]

    def stage(self, name: str, data: str | bytes) -> Path:
        """Write `data` (text as UTF-8) for `name`, flushed to disk; the path as named."""
        raw = data.encode("utf-8") if isinstance(data, str) else data

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                handle.write(raw)

        return self.stage_with(name, write)

    def stage_with(self, name: str, writer: Callable[[Path], None]) -> Path:
        """`writer(tmp)` writes `name`'s contents to the temporary path `tmp` (any writer:
        matplotlib's savefig); flushed to disk and renamed with the rest. The path as named."""
        named, real = self._target(name)
        try:
            fd, tmp = _temp_for(real)
        except OSError as exc:
            raise _write_error(exc, real.parent, self._field) from None
        try:
            try:
                os.fchmod(fd, _mode_for(real))
            finally:
                os.close(fd)
            writer(tmp)
            _fsync(tmp)
        except BaseException as exc:
            tmp.unlink(missing_ok=True)
            if isinstance(exc, OSError):
                raise _write_error(exc, named, self._field) from None
            raise
        self._staged.append((name, tmp))
        return named

    def _commit(self) -> list[Path]:
        # Checked again: a device or a directory put in a target's place since is refused
        # now, before anything is renamed (the window left is this check's to the rename's).
        for name, _ in self._staged:
            named, real = self._targets[name]
            if output_file(named, field=self._field) != real:
                raise _refused("changed while it was being written", named, self._field)
        for stale in self._remove:
            _removable(stale, self._field)
        done: list[Path] = []
        current: Path | None = None
        with _signals_held():
            try:
                for current in self._remove:
                    current.unlink(missing_ok=True)
                for name, tmp in self._staged:
                    current, real = self._targets[name]
                    os.replace(tmp, real)
                    done.append(current)
            except OSError as exc:
                raise _write_error(exc, current or tmp, self._field) from None
        self._staged.clear()
        return done

    def _discard(self) -> None:
        for _, tmp in self._staged:
            tmp.unlink(missing_ok=True)
        self._staged.clear()


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back while a set is renamed into place, so that a signal
    then ends the process after the set is whole, not between two of its renames."""
    held = {signal.SIGINT, signal.SIGTERM}
    if threading.current_thread() is not threading.main_thread():
        yield  # Python runs handlers in the main thread only: this one is not stopped
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextmanager
def file_set(
    directory: str | os.PathLike[str],
    names: Iterable[str],
    *,
    remove: Iterable[str] = (),
    field: str | None = None,
) -> Iterator[FileSet]:
    """`with file_set(DIR, NAMES) as files: files.stage(name, text)...`: every name checked
    (`check_outputs`) before anything is written, the directory created if need be, the
    staged files renamed into place together when the block ends and discarded when it
    raises (or a signal interrupts it). An unusable path is OutputError (exit 2), a write
    the file system fails WriteFailed (exit 1); the previous set stays whole."""
    wanted = list(names)
    duplicated = sorted({n for n in wanted if wanted.count(n) > 1})
    if duplicated:
        raise ValueError(f"named twice in one set: {', '.join(duplicated)}")
    out = Path(directory)
    reals = check_outputs(out, wanted, remove=remove, field=field)
    if len(set(reals.values())) < len(reals):
        raise _refused("two of the files to write are the same file (links)", out, field)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _write_error(exc, out, field) from None
    for parent in dict.fromkeys(real.parent for real in reals.values()):
        remove_stale_temps(parent)
    files = FileSet(
        {name: (out / name, real) for name, real in reals.items()},
        [out / name for name in remove],
        field,
    )
    try:
        yield files
        files._commit()
    finally:
        files._discard()


def write_bytes_atomic(
    path: str | os.PathLike[str], data: str | bytes, *, field: str | None = None
) -> Path:
    """Write one file atomically (a set of one): checked by `output_file`, staged beside
    its target, fsynced, renamed over it."""
    named = Path(path)
    with file_set(named.parent, [named.name], field=field) as files:
        files.stage(named.name, data)
    return named


def write_text_atomic(path: str | os.PathLike[str], text: str, *, field: str | None = None) -> Path:
    """Write `text` (UTF-8) to `path` atomically (`write_bytes_atomic`)."""
    return write_bytes_atomic(path, text, field=field)


def write_json_atomic(path: str | os.PathLike[str], data: Any, *, field: str | None = None) -> Path:
    """Serialise `data` as indented JSON (NaN refused) and write it atomically."""
    return write_text_atomic(path, json_text(data), field=field)


def open_output_stream(path: str | os.PathLike[str], *, field: str | None = None) -> int:
    """A file descriptor to write `path` from its start, for outputs written as they come
    (a telemetry log, kept up to its last record on any failure): the same rules as a
    file of a set (`output_file`; its directory must be there), opened without blocking
    (a FIFO swapped in never hangs the open) and checked again once open; truncated only
    then."""
    real = output_file(path, field=field)
    try:  # its directory is not created: a stream's is there, or the name is wrong
        fd = os.open(
            real,
            os.O_WRONLY | os.O_CREAT | os.O_NONBLOCK | os.O_NOCTTY | os.O_NOFOLLOW | os.O_CLOEXEC,
            0o666,
        )
    except OSError as exc:
        if exc.errno in (errno.ENXIO, errno.ELOOP):  # a FIFO or a link swapped in meanwhile
            raise _refused("changed while it was being opened", path, field) from None
        raise _write_error(exc, path, field) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise _refused(f"{_kind(mode)}, expected a regular file", path, field)
        os.ftruncate(fd, 0)
        os.set_blocking(fd, True)
    except BaseException as exc:
        os.close(fd)
        if isinstance(exc, OSError):
            raise _write_error(exc, path, field) from None
        raise
    return fd


_TEMP = re.compile(r"\.(?P<name>.+)\.(?P<pid>\d+)\.[^.]+\.tmp")


def remove_stale_temps(directory: Path) -> list[Path]:
    """Delete the temporary files a killed uavplan left in `directory` (regular files
    named as ours whose process no longer runs); the paths deleted."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        match = _TEMP.fullmatch(entry.name)
        if match is None or _running(int(match["pid"])):
            continue
        try:
            if not entry.is_file(follow_symlinks=False):
                continue  # a device or a FIFO that happens to be named so: not ours
            path = Path(entry.path)
            path.unlink(missing_ok=True)
        except OSError:
            continue  # not ours to delete after all; the next write tries again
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

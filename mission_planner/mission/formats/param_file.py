"""Parameter files (`.param`): Mission Planner's `NAME,VALUE` lines, read and written, and
QGroundControl's tab-separated `SYS COMP NAME VALUE TYPE` lines, read.

Names are ArduPilot/PX4 parameter ids: at most 16 characters of A-Z, 0-9 and `_` (the
MAVLink param_id field). Values are plain decimal numbers (`parse_number`, the rule the
command line shares). `#` starts a comment.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

from mission_planner.errors import InputError, MissionFileError
from mission_planner.fileio import read_text_limited, write_text_atomic
from mission_planner.limits import MAX_NUMBER_CHARS

MAX_PARAM_FILE_BYTES = 4 * 1024 * 1024  # a full ArduPilot dump is about 40 kB
PARAM_ID_MAX = 16  # MAVLink's param_id is char[16]
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
# A plain decimal number, ASCII only: what Mission Planner, QGroundControl and MAVProxy
# write. Python's float() takes more, none of it meant in a parameter file: `4_5` (45),
# ` 5 `, full-width and Arabic-Indic digits, `nan`, `inf`, `infinity`; hex is not decimal.
DECIMAL_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
NUMBER_RULE = "a decimal number such as 12, -3.5 or 1e-3; no _, hex, nan or inf"


def check_param_name(name: str) -> str:
    """`name` if it can be a MAVLink parameter id; else InputError saying why (the caller
    names where it was found)."""
    if not _NAME.fullmatch(name) or len(name) > PARAM_ID_MAX:
        raise InputError(
            f"expected a parameter name of at most {PARAM_ID_MAX} letters, digits and _, "
            f"starting with a letter, found {name!r:.40}"
        )
    return name


class NotFinite(InputError):
    """A number word or a decimal beyond float64: `nan`, `inf`, `1e999`."""


_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


def parse_number(text: str) -> float:
    """`text` as a parameter value, by the one rule of the command line and of parameter
    files: a plain decimal number (`DECIMAL_NUMBER`), at most `MAX_NUMBER_CHARS` long, finite
    once read (1e999 is refused, not read as infinity). Whether the vehicle can hold it
    (a float32, or the parameter's integer type) is checked once the type is known
    (`link.params`). InputError (`NotFinite` for nan, inf, 1e999) saying what was found; the
    caller names where it was found."""
    if len(text) > MAX_NUMBER_CHARS:
        raise InputError(
            f"not a number: {text[:20]!r}... is {len(text)} characters (at most "
            f"{MAX_NUMBER_CHARS}; expected {NUMBER_RULE})"
        )
    if _NON_FINITE.fullmatch(text):
        raise NotFinite(f"expected a finite number, found {text!r}")
    if not DECIMAL_NUMBER.fullmatch(text):
        raise InputError(f"not a number: {text!r} (expected {NUMBER_RULE})")
    value = float(text)
    if not math.isfinite(value):
        raise NotFinite(f"expected a finite number, found {text} (beyond 1.8e308)")
    return value


def parse_param_file(text: str, *, source: str = "<params>") -> dict[str, float]:
    """The parameters of a Mission Planner or QGroundControl parameter file, in order.
    A name given twice is refused (which one would the vehicle get?)."""
    values: dict[str, float] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f for f in re.split(r"[,\s]+", line) if f]
        if len(fields) == 2:  # Mission Planner: NAME,VALUE (or NAME VALUE)
            name, value_text = fields
        elif len(fields) == 5 and fields[0].isdigit() and fields[1].isdigit():
            name, value_text = fields[2], fields[3]  # QGroundControl: SYS COMP NAME VALUE TYPE
        else:
            raise MissionFileError(
                "expected NAME,VALUE (Mission Planner) or SYS COMP NAME VALUE TYPE "
                f"(QGroundControl), found {raw.strip()!r:.60}",
                path=source,
                field=f"line {number}",
            )
        try:
            check_param_name(name)
        except InputError as exc:
            raise MissionFileError(exc.problem, path=source, field=f"line {number}") from None
        try:
            value = parse_number(value_text)
        except NotFinite as exc:
            problem = f"{name}: {exc.problem}"
            raise MissionFileError(problem, path=source, field=f"line {number}") from None
        except InputError as exc:
            raise MissionFileError(exc.problem, path=source, field=f"line {number}") from None
        if name in values:
            raise MissionFileError(f"{name} is given twice", path=source, field=f"line {number}")
        values[name] = value
    return values


def read_param_file(path: str | os.PathLike[str]) -> dict[str, float]:
    text = read_text_limited(path, max_bytes=MAX_PARAM_FILE_BYTES, what="parameters")
    return parse_param_file(text, source=str(path))


def format_value(value: float) -> str:
    """As Mission Planner writes them: integers without a point, others in full."""
    if float(value).is_integer() and abs(value) < 2**53:
        return str(int(value))
    return repr(float(value))


def format_param_file(values: Mapping[str, float], *, comments: Sequence[str] = ()) -> str:
    lines = [f"# {c}" if c else "#" for c in comments]
    for name, value in values.items():
        check_param_name(name)
        if not math.isfinite(value):
            raise InputError(f"{value} is not a finite number", field=name)
        lines.append(f"{name},{format_value(value)}")
    return "\n".join(lines) + "\n"


def write_param_file(
    values: Mapping[str, float],
    path: str | os.PathLike[str],
    *,
    comments: Sequence[str] = (),
    field: str | None = None,
) -> Path:
    """Write a Mission Planner parameter file atomically (comments first, `# ` each),
    through the output door; `field`: the option that named `path`."""
    text = format_param_file(values, comments=comments)
    return write_text_atomic(path, text, field=field)

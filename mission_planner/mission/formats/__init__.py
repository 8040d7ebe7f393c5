"""Mission files: QGroundControl `.plan` and QGC WPL 110 `.waypoints`, chosen by extension.

`read_mission` and `write_mission` are the doors other stages use; the format modules
hold the details.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mission_planner.errors import MissionFileError
from mission_planner.fileio import read_bytes_limited, write_text_atomic
from mission_planner.firmware import Firmware
from mission_planner.mission.formats import qgc_plan, wpl
from mission_planner.mission.model import (
    GLOBAL_FRAMES,
    Mission,
    command_name,
    frame_name,
    has_position,
)


class MissionFormat(StrEnum):
    PLAN = "plan"
    WAYPOINTS = "waypoints"


_BY_SUFFIX = {".plan": MissionFormat.PLAN, ".waypoints": MissionFormat.WAYPOINTS}
MISSION_SUFFIXES = tuple(_BY_SUFFIX)


def format_of(path: str | os.PathLike[str], *, reading: bool = False) -> MissionFormat:
    """The format a file name asks for: `.plan` or `.waypoints`; when `reading`, also a
    `.txt` that holds QGC WPL 110 (ArduPilot's and Mission Planner's usual name for it)."""
    suffix = Path(path).suffix.lower()
    if suffix in _BY_SUFFIX:
        return _BY_SUFFIX[suffix]
    if reading and suffix == ".txt" and _starts_with(path, wpl.HEADER):
        return MissionFormat.WAYPOINTS
    raise MissionFileError(
        f"unknown mission file extension {suffix or '(none)'!r}: expected .plan or .waypoints"
        + (f" (or a .txt that starts {wpl.HEADER!r})" if reading else ""),
        path=str(path),
    )


def _starts_with(path: str | os.PathLike[str], header: str) -> bool:
    try:
        start = read_bytes_limited(path, max_bytes=len(header) + 3, what="mission", head=True)
    except MissionFileError:
        return False  # not a readable regular file: the reader says why
    return start.removeprefix(b"\xef\xbb\xbf").startswith(header.encode())


@dataclass(frozen=True, kw_only=True)
class MissionFile:
    """A mission as read from a file, with what the reader could not represent
    (`unsupported`: parts left out), the commands and frames pymavlink's dialect does not
    define (`unknown`: shown, but flown or uploaded only when asked for), and the places no
    vehicle can fly to (`invalid`: a latitude of 91, a NaN longitude)."""

    mission: Mission
    format: MissionFormat
    unsupported: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    unknown: tuple[str, ...] = ()
    invalid: tuple[str, ...] = ()


def _defined(enum: str, value: int) -> bool:
    entry = mavlink.enums[enum].get(value)
    return entry is not None and not entry.name.endswith("_ENUM_END")


def unknown_numbers(mission: Mission) -> tuple[str, ...]:
    """Commands and frames pymavlink's dialect does not define, by item: no autopilot
    flies them as the file means, and the flight cannot simulate them."""
    problems: list[str] = []
    for item in mission.items:
        if not _defined("MAV_CMD", item.command):
            problems.append(f"seq {item.seq}: command {item.command} is not a MAV_CMD")
        if not _defined("MAV_FRAME", item.frame):
            problems.append(f"seq {item.seq}: frame {item.frame} is not a MAV_FRAME")
    return tuple(problems)


def position_problems(mission: Mission) -> tuple[str, ...]:
    """Places no vehicle can fly to: positions outside -90..90 / -180..180 degrees, or a
    NaN latitude or longitude on an item that flies to a position (a NaN altitude is
    QGroundControl's "computed from terrain data at upload", noted, not refused here)."""
    problems: list[str] = []

    def check(where: str, lat: float, lon: float, *, nan_ok: bool = False) -> None:
        if nan_ok and (math.isnan(lat) or math.isnan(lon)):
            return
        if not (abs(lat) <= 90 and abs(lon) <= 180):
            problems.append(
                f"{where}: latitude {lat} / longitude {lon} is not a place "
                "(-90..90 / -180..180 degrees)"
            )

    home = mission.planned_home
    check("planned home", home.latitude_deg, home.longitude_deg)
    for item in mission.items:
        if has_position(item.command) and item.frame in GLOBAL_FRAMES:
            where = f"seq {item.seq} ({command_name(item.command)}, {frame_name(item.frame)})"
            check(where, item.latitude_deg, item.longitude_deg)
    for i, fence in enumerate(mission.fence_circles):
        check(f"fence circle {i}", fence.latitude_deg, fence.longitude_deg)
        if not 0 < fence.radius_m <= 1e7:
            problems.append(f"fence circle {i}: radius {fence.radius_m} m is not a circle")
    for i, point in enumerate(mission.rally_points):
        check(f"rally point {i}", point.latitude_deg, point.longitude_deg)
    return tuple(problems)


def inspect_mission_file(
    path: str | os.PathLike[str], *, firmware: Firmware | None = None
) -> MissionFile:
    """Read either format, keeping what could not be represented as messages."""
    kind = format_of(path, reading=True)
    unsupported: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    if kind is MissionFormat.PLAN:
        plan = qgc_plan.read_plan_file(path, firmware=firmware)
        mission, unsupported, notes = plan.mission, plan.unsupported, plan.notes
    else:
        mission = wpl.read_waypoints(path, firmware=firmware or Firmware.ARDUPILOT)
    return MissionFile(
        mission=mission,
        format=kind,
        unsupported=unsupported,
        notes=notes,
        unknown=unknown_numbers(mission),
        invalid=position_problems(mission),
    )


def read_mission(
    path: str | os.PathLike[str], *, firmware: Firmware | None = None, allow_unknown: bool = False
) -> Mission:
    """The mission in a `.plan` or `.waypoints` file.

    A `.plan` gives its own firmware numbering (`firmwareType`); a `.waypoints` file does
    not say, so it reads as ArduPilot (home at seq 0) unless `firmware` says otherwise.
    Raises MissionFileError naming the file and the line or key at fault, and refuses a
    file with parts it cannot represent (complex items, polygon fences), or, unless
    `allow_unknown`, with commands or frames pymavlink's dialect does not define.
    """
    found = inspect_mission_file(path, firmware=firmware)
    refused = found.unsupported + (() if allow_unknown else found.unknown)
    if refused:
        raise MissionFileError("; ".join(refused), path=str(path))
    return found.mission


def format_mission(mission: Mission, kind: MissionFormat) -> str:
    """The text of the mission file in `kind`."""
    if kind is MissionFormat.PLAN:
        return qgc_plan.format_plan(mission)
    return wpl.format_waypoints(mission)


def write_mission(
    mission: Mission,
    path: str | os.PathLike[str],
    *,
    format: MissionFormat | str | None = None,  # the contract's name
    field: str | None = None,
) -> Path:
    """Write atomically in the given format, or the one the extension asks for; `path`
    must be a regular file or a new name (fileio's output door), `field` the option
    that named it."""
    kind = MissionFormat(format) if format is not None else format_of(path)
    return write_text_atomic(path, format_mission(mission, kind), field=field)


__all__ = [
    "MissionFile",
    "MissionFormat",
    "format_mission",
    "format_of",
    "inspect_mission_file",
    "position_problems",
    "read_mission",
    "unknown_numbers",
    "write_mission",
]

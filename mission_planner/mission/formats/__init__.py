"""Mission files: QGroundControl `.plan` and QGC WPL 110 `.waypoints`, chosen by extension.

`read_mission` and `write_mission` are the doors other stages use; the format modules
hold the details.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from mission_planner.errors import MissionFileError
from mission_planner.mission.formats import qgc_plan, wpl
from mission_planner.mission.model import Firmware, Mission


class MissionFormat(StrEnum):
    PLAN = "plan"
    WAYPOINTS = "waypoints"


_BY_SUFFIX = {".plan": MissionFormat.PLAN, ".waypoints": MissionFormat.WAYPOINTS}


def format_of(path: str | os.PathLike[str]) -> MissionFormat:
    """The format a file name asks for: `.plan` or `.waypoints`."""
    suffix = Path(path).suffix.lower()
    try:
        return _BY_SUFFIX[suffix]
    except KeyError:
        raise MissionFileError(
            f"unknown mission file extension {suffix or '(none)'!r}: expected .plan or .waypoints",
            path=str(path),
        ) from None


@dataclass(frozen=True, kw_only=True)
class MissionFile:
    """A mission as read from a file, with what the reader could not represent."""

    mission: Mission
    format: MissionFormat
    unsupported: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()


def inspect_mission_file(
    path: str | os.PathLike[str], *, firmware: Firmware | None = None
) -> MissionFile:
    """Read either format, keeping what could not be represented as messages."""
    kind = format_of(path)
    if kind is MissionFormat.PLAN:
        plan = qgc_plan.read_plan_file(path, firmware=firmware)
        return MissionFile(
            mission=plan.mission, format=kind, unsupported=plan.unsupported, notes=plan.notes
        )
    mission = wpl.read_waypoints(path, firmware=firmware or Firmware.ARDUPILOT)
    return MissionFile(mission=mission, format=kind)


def read_mission(path: str | os.PathLike[str], *, firmware: Firmware | None = None) -> Mission:
    """The mission in a `.plan` or `.waypoints` file.

    A `.plan` gives its own firmware numbering (`firmwareType`); a `.waypoints` file does
    not say, so it reads as ArduPilot (home at seq 0) unless `firmware` says otherwise.
    Raises MissionFileError naming the file and the line or key at fault, and refuses a
    file with parts it cannot represent (complex items, polygon fences).
    """
    found = inspect_mission_file(path, firmware=firmware)
    if found.unsupported:
        raise MissionFileError("; ".join(found.unsupported), path=str(path))
    return found.mission


def write_mission(
    mission: Mission,
    path: str | os.PathLike[str],
    *,
    format: MissionFormat | str | None = None,  # the contract's name
) -> Path:
    """Write atomically in the given format, or the one the extension asks for."""
    kind = MissionFormat(format) if format is not None else format_of(path)
    if kind is MissionFormat.PLAN:
        return qgc_plan.write_plan(mission, path)
    return wpl.write_waypoints(mission, path)


__all__ = [
    "MissionFile",
    "MissionFormat",
    "format_of",
    "inspect_mission_file",
    "read_mission",
    "write_mission",
]

"""QGC WPL 110 (`.waypoints`) files, as Mission Planner, MAVProxy and MAVSDK read them.

A header line, then one tab-separated row of 12 fields per item; row 0 is always home
(altitude above mean sea level), whatever the firmware. Numbers use '.' as the decimal
separator whatever the locale: Python's `format` and `float` never consult it.
"""

from __future__ import annotations

import os
import re
from dataclasses import replace
from pathlib import Path

from mission_planner.errors import MissionFileError
from mission_planner.fileio import read_text_limited, write_text_atomic
from mission_planner.firmware import Firmware
from mission_planner.limits import FLOAT32_MAX, MAX_MISSION_FILE_BYTES, MAX_MISSION_ITEMS
from mission_planner.mission.model import HomePosition, MavCmd, Mission, MissionItem

HEADER = "QGC WPL 110"
FIELDS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "latitude",
    "longitude",
    "altitude",
    "autocontinue",
)

_INT = re.compile(r"[+-]?\d+")
# No Python-only spellings (underscores, 'infinity'): other readers must parse what we accept.
_FLOAT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(nan|NaN|NAN)")


def _number(value: float, decimals: int) -> str:
    # Fixed notation: Mission Planner's and MAVSDK's parsers all take it; '%f' prints 'nan'.
    return f"{value:.{decimals}f}"


def format_waypoints(mission: Mission) -> str:
    """The file text: the ArduPilot numbering (home at row 0) for either firmware.

    Geofence circles and rally points have no place in this format and are left out.
    """
    rows = [HEADER]
    for item in mission.with_firmware(Firmware.ARDUPILOT).items:
        fields = [
            str(item.seq),
            "1" if item.current else "0",
            str(int(item.frame)),
            str(int(item.command)),
            *(_number(p, 8) for p in item.params),
            _number(item.latitude_deg, 8),
            _number(item.longitude_deg, 8),
            _number(item.altitude_m, 6),
            "1" if item.autocontinue else "0",
        ]
        rows.append("\t".join(fields))
    return "\n".join(rows) + "\n"


def write_waypoints(mission: Mission, path: str | os.PathLike[str]) -> Path:
    return write_text_atomic(path, format_waypoints(mission))


def _parse_row(fields: list[str], line: int, source: str) -> MissionItem:
    def integer(index: int, high: int = MAX_MISSION_ITEMS) -> int:
        text = fields[index]
        if not _INT.fullmatch(text):
            raise MissionFileError(
                f"line {line}: field {index + 1} ({FIELDS[index]}): expected an integer, "
                f"found {text!r:.40}",
                path=source,
            )
        value = int(text) if len(text) < 20 else high + 1
        if not 0 <= value <= high:  # MAVLink's range for the field
            raise MissionFileError(
                f"line {line}: field {index + 1} ({FIELDS[index]}): expected an integer "
                f"from 0 to {high}, found {text:.40}",
                path=source,
            )
        return value

    def flag(index: int) -> bool:
        value = integer(index)
        if value not in (0, 1):
            raise MissionFileError(
                f"line {line}: field {index + 1} ({FIELDS[index]}): expected 0 or 1, found {value}",
                path=source,
            )
        return value == 1

    def real(index: int) -> float:
        text = fields[index]
        if not _FLOAT.fullmatch(text):
            hint = " ('.' is the decimal separator)" if "," in text else ""
            raise MissionFileError(
                f"line {line}: field {index + 1} ({FIELDS[index]}): expected a number{hint}, "
                f"found {text!r}",
                path=source,
            )
        value = float(text)
        if abs(value) > FLOAT32_MAX:  # NaN passes: MAVLink's "unchanged"
            raise MissionFileError(
                f"line {line}: field {index + 1} ({FIELDS[index]}): {text:.40} is beyond "
                "what MAVLink carries (float32)",
                path=source,
            )
        return value

    return MissionItem(
        seq=integer(0),
        current=flag(1),
        frame=integer(2, 255),  # MAV_FRAME is a uint8, MAV_CMD a uint16
        command=integer(3, 65535),
        param1=real(4),
        param2=real(5),
        param3=real(6),
        param4=real(7),
        latitude_deg=real(8),
        longitude_deg=real(9),
        altitude_m=real(10),
        autocontinue=flag(11),
    )


def parse_waypoints(
    text: str, *, source: str = "<waypoints>", firmware: Firmware = Firmware.ARDUPILOT
) -> Mission:
    """Read the file text; row 0 becomes the planned home (and item 0 for ArduPilot)."""
    lines = text.splitlines()
    header = lines[0].strip() if lines else ""
    if header != HEADER:
        found = repr(header) if lines else "an empty file"
        raise MissionFileError(
            f"line 1: expected the header {HEADER!r}, found {found}", path=source
        )
    if (
        len(lines) > MAX_MISSION_ITEMS + 1
        and sum(bool(x.strip()) for x in lines) > MAX_MISSION_ITEMS
    ):
        raise MissionFileError(
            f"more than {MAX_MISSION_ITEMS} rows: more than a mission can hold", path=source
        )
    items: list[MissionItem] = []
    for number, raw in enumerate(lines[1:], start=2):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue  # MAVProxy writes '# comment' lines; blank lines carry nothing
        # Tabs by the format; any whitespace, as pymavlink and Mission Planner accept.
        fields = stripped.split()
        if len(fields) != len(FIELDS):
            raise MissionFileError(
                f"line {number}: expected {len(FIELDS)} tab-separated fields, found {len(fields)}",
                path=source,
            )
        item = _parse_row(fields, number, source)
        if item.seq != len(items):
            raise MissionFileError(
                f"line {number}: field 1 (seq): expected {len(items)}, found {item.seq}",
                path=source,
            )
        if item.seq == 0 and item.command == 0:
            # Some Mission Planner versions write home with command 0; it is a waypoint.
            item = replace(item, command=int(MavCmd.NAV_WAYPOINT))
        items.append(item)
    if not items:
        raise MissionFileError("no rows after the header: row 0 (home) is required", path=source)
    home = items[0]
    mission = Mission(
        items=tuple(items),
        planned_home=HomePosition(
            latitude_deg=home.latitude_deg,
            longitude_deg=home.longitude_deg,
            altitude_m=home.altitude_m,
        ),
        firmware=Firmware.ARDUPILOT,
    )
    return mission.with_firmware(firmware)


def read_waypoints(
    path: str | os.PathLike[str], *, firmware: Firmware = Firmware.ARDUPILOT
) -> Mission:
    text = read_text_limited(path, max_bytes=MAX_MISSION_FILE_BYTES, what=".waypoints", bom=True)
    return parse_waypoints(text, source=str(path), firmware=firmware)

"""`uavplan inspect FILE`: the items of a .plan or .waypoints file, as a table whose params
are named from pymavlink's MAV_CMD metadata."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.firmware import Firmware
from mission_planner.mission.formats import inspect_mission_file
from mission_planner.mission.model import (
    Mission,
    MissionItem,
    command_name,
    frame_name,
    has_position,
    mav_type_name,
    param_labels,
)


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "inspect",
        help=help_of("inspect"),
        description="Read a QGroundControl .plan or a QGC WPL 110 .waypoints file (ours or "
        "any ground station's) and print its items. Exit 1 when the file holds items "
        "uavplan cannot represent (they are named), 2 when it is malformed.",
    )
    parser.add_argument("file", metavar="FILE")
    parser.add_argument(
        "--firmware",
        choices=[f.value for f in Firmware],
        help="numbering to read with (a .plan says; a .waypoints file reads as ardupilot)",
    )
    parser.set_defaults(func=run)


def _num(value: float, decimals: int) -> str:
    if math.isnan(value):
        return "NaN"
    text = f"{value:.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def _named(label: str | None, text: str) -> str:
    return f"{label}={text}" if label else text


def _cells(item: MissionItem) -> tuple[str, ...]:
    """p1..p4, then x, y, z: each as `Label=value` where pymavlink names the param, the bare
    value where the param carries nothing or the command is unknown. Positions keep their
    columns' meaning (lat_deg, lon_deg, alt_m) unnamed; a command without one shows what
    its params 5 to 7 are instead."""
    labels = param_labels(item.command)
    params = tuple(
        _named(label, _num(value, 4)) for label, value in zip(labels[:4], item.params, strict=True)
    )
    position: tuple[str, ...] = (
        _num(item.latitude_deg, 7),
        _num(item.longitude_deg, 7),
        _num(item.altitude_m, 2),
    )
    if not has_position(item.command):
        position = tuple(
            _named(label, text) for label, text in zip(labels[4:], position, strict=True)
        )
    return (*params, *position)


def format_table(mission: Mission) -> str:
    """One row per item: seq, command, frame, params, position, autocontinue."""
    header = (
        "seq",
        "command",
        "frame",
        "p1",
        "p2",
        "p3",
        "p4",
        "lat_deg",
        "lon_deg",
        "alt_m",
        "cont",
    )
    rows: list[tuple[str, ...]] = [header]
    for item in mission.items:
        rows.append(
            (
                f"{item.seq}{'*' if item.current else ''}",
                command_name(item.command),
                frame_name(item.frame),
                *_cells(item),
                "yes" if item.autocontinue else "no",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
        for row in rows
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    firmware = Firmware(args.firmware) if args.firmware else None
    found = inspect_mission_file(args.file, firmware=firmware)
    mission = found.mission
    home = mission.planned_home
    print(
        f"{args.file}: {found.format.value} file, {mission.firmware.value} numbering, "
        f"vehicle type {mav_type_name(mission.vehicle_type)} ({mission.vehicle_type})"
    )
    print(
        f"planned home: {home.latitude_deg:.7f}, {home.longitude_deg:.7f}, "
        f"{home.altitude_m:.2f} m AMSL"
    )
    print(format_table(mission))
    print(f"{len(mission.items)} items (* = current; params named by pymavlink's MAV_CMD labels)")
    for fence in mission.fence_circles:
        kind = "inclusion" if fence.inclusion else "exclusion"
        print(
            f"fence: {kind} circle at {fence.latitude_deg:.7f}, {fence.longitude_deg:.7f}, "
            f"radius {fence.radius_m:g} m"
        )
    for polygon in mission.fence_polygons:
        kind = "inclusion" if polygon.inclusion else "exclusion"
        corners = ", ".join(f"({lat:.7f}, {lon:.7f})" for lat, lon in polygon.vertices)
        print(f"fence: {kind} polygon of {len(polygon.vertices)} vertices: {corners}")
    for point in mission.rally_points:
        print(
            f"rally point: {point.latitude_deg:.7f}, {point.longitude_deg:.7f}, "
            f"{point.altitude_m:g} m"
        )
    for note in found.notes:
        print(f"note: {note}")
    for unknown in found.unknown:  # shown as numbers; validate and upload refuse them
        print(f"note: {unknown} (pymavlink's dialect defines no such number)")
    for problem in found.unsupported:
        print(f"uavplan inspect: not shown: {problem}", file=sys.stderr)
    for problem in found.invalid:  # shown, and the file is bad input all the same
        print(f"uavplan inspect: error: {args.file}: {problem}", file=sys.stderr)
    return 2 if found.invalid else 1 if found.unsupported else 0

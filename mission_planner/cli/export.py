"""`uavplan export PLAN_JSON --out FILE`: one mission file from a plan, on demand; or
the plan as GIS layers (`--format kml|geojson`, with the flown track after `validate`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.errors import MissionFileError
from mission_planner.fileio import check_outputs, output_file
from mission_planner.firmware import Firmware
from mission_planner.mission.builder import build_mission, mission_file_names, write_mission_files
from mission_planner.mission.formats import MISSION_SUFFIXES, MissionFormat, format_of
from mission_planner.mission.gis_export import write_gis
from mission_planner.mission.plan_file import read_plan_json


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "export",
        help=help_of("export"),
        description="Build the MAVLink mission for a plan and write it as a QGroundControl "
        ".plan or a QGC WPL 110 .waypoints file; or write the plan's layers as KML or "
        "GeoJSON. Unset options take the scenario's mission: section (relative altitudes, "
        "ArduPilot, fence on, by default).",
    )
    parser.add_argument("plan_json", metavar="PLAN_JSON", help="plan.json written by uavplan plan")
    parser.add_argument(
        "--format",
        choices=[*(f.value for f in MissionFormat), *GIS_FORMATS],
        help="file format (default: from the --out extension); kml and geojson write the "
        "plan's layers (paths, waypoints, threats, zones; the flown track when flight.csv "
        "is beside PLAN_JSON) for Google Earth or QGIS",
    )
    parser.add_argument(
        "--frame",
        choices=["relative", "amsl", "terrain"],
        help="altitude frame: above home, above sea level, or above the scenario's DEM "
        "(terrain: only over a DEM, see docs/geography.md)",
    )
    parser.add_argument(
        "--firmware",
        choices=[f.value for f in Firmware],
        help="ardupilot: home at seq 0; px4: the mission starts at seq 0",
    )
    parser.add_argument(
        "--no-fence",
        dest="fence",
        action="store_false",
        default=None,
        help="leave out the threat exclusion circles (.plan only)",
    )
    parser.add_argument("--out", required=True, metavar="FILE", help="the file to write")
    parser.set_defaults(func=run)


GIS_FORMATS = ("kml", "geojson")
_GIS_SUFFIX = {".kml": "kml", ".geojson": "geojson"}


def run(args: argparse.Namespace) -> int:
    gis = args.format if args.format in GIS_FORMATS else None
    if gis is None and args.format is None:
        gis = _GIS_SUFFIX.get(Path(args.out).suffix.lower())
    if gis is not None:
        return _run_gis(args, gis)
    if args.format is None and Path(args.out).suffix.lower() not in MISSION_SUFFIXES:
        suffix = Path(args.out).suffix
        raise MissionFileError(
            f"cannot tell the format from the extension {suffix or '(none)'!r}: "
            "expected .plan, .waypoints, .kml or .geojson, or give --format",
            path=args.out,
            field="--out",
        )
    kind = MissionFormat(args.format) if args.format else format_of(args.out)
    # Both files checked before anything is read or built: a refusal writes nothing.
    names = mission_file_names(args.out, field="--out")
    check_outputs(names[0].parent, [n.name for n in names], field="--out")
    plan = read_plan_json(args.plan_json)
    mission = build_mission(plan, frame=args.frame, firmware=args.firmware, fence=args.fence)
    path, params = write_mission_files(
        mission, plan.scenario_spec, args.out, format=kind, field="--out"
    )
    print(
        f"wrote {path}: {len(mission.items)} items ({mission.firmware.value} numbering), "
        f"{kind.value} format; and {params}: the vehicle parameters it relies on"
    )
    _say_terrain_frame(mission, plan)
    if kind is MissionFormat.WAYPOINTS and mission.fence_circles:
        print(
            f"note: {len(mission.fence_circles)} threat fence circle(s) are not in a .waypoints "
            "file; export a .plan to keep them"
        )
    return 0


def _say_terrain_frame(mission: Any, plan: Any) -> None:
    from mission_planner.mission.model import MavFrame
    from mission_planner.world.terrain import dem_of

    if any(item.frame == MavFrame.GLOBAL_TERRAIN_ALT for item in mission.items):
        dem = dem_of(plan.scenario_spec)
        if dem is not None:
            print(
                f"terrain heights (MAV_FRAME_GLOBAL_TERRAIN_ALT) are above the DEM "
                f"{dem.describe()}; the autopilot flies them above its own terrain "
                "database, so the two must be the same data (docs/geography.md)"
            )


def _run_gis(args: argparse.Namespace, kind: str) -> int:
    output_file(args.out, field="--out")
    plan = read_plan_json(args.plan_json)
    flight = Path(args.plan_json).with_name("flight.csv")
    path, items = write_gis(
        plan,
        args.out,
        format="kml" if kind == "kml" else "geojson",
        flight_csv=flight,
        field="--out",
    )
    flown = any(layer.properties.get("role") == "flown" for layer in items)
    print(
        f"wrote {path}: {len(items)} {kind} features (paths, waypoints, threats, zones"
        f"{', the flown track from ' + str(flight) if flown else ''})"
    )
    terrain = items[0].properties.get("terrain")
    if terrain:
        print(f"terrain: {terrain}")
    return 0

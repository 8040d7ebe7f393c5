"""`uavplan export PLAN_JSON --out FILE`: one mission file from a plan, on demand."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mission_planner.mission.builder import build_mission
from mission_planner.mission.formats import MissionFormat, format_of, write_mission
from mission_planner.mission.model import Firmware
from mission_planner.mission.params import write_mission_params
from mission_planner.mission.plan_file import read_plan_json


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "export",
        help="write a .plan or .waypoints mission from a plan.json",
        description="Build the MAVLink mission for a plan and write it as a QGroundControl "
        ".plan or a QGC WPL 110 .waypoints file. Unset options take the scenario's "
        "mission: section (relative altitudes, ArduPilot, fence on, by default).",
    )
    parser.add_argument("plan_json", metavar="PLAN_JSON", help="plan.json written by uavplan plan")
    parser.add_argument(
        "--format",
        choices=[f.value for f in MissionFormat],
        help="file format (default: from the --out extension)",
    )
    parser.add_argument(
        "--frame",
        choices=["relative", "amsl", "terrain"],
        help="altitude frame: above home, above sea level, or above the scenario's terrain",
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


def run(args: argparse.Namespace) -> int:
    kind = MissionFormat(args.format) if args.format else format_of(args.out)
    plan = read_plan_json(args.plan_json)
    mission = build_mission(plan, frame=args.frame, firmware=args.firmware, fence=args.fence)
    path = write_mission(mission, args.out, format=kind)
    params = write_mission_params(mission, plan.scenario_spec, Path(args.out).with_suffix(".param"))
    print(
        f"wrote {path}: {len(mission.items)} items ({mission.firmware.value} numbering), "
        f"{kind.value} format; and {params}: the vehicle parameters it relies on"
    )
    if kind is MissionFormat.WAYPOINTS and mission.fence_circles:
        print(
            f"note: {len(mission.fence_circles)} threat fence circle(s) are not in a .waypoints "
            "file; export a .plan to keep them"
        )
    return 0

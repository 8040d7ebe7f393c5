"""`uavplan check PLAN_JSON`: is the plan's path flyable? A table per waypoint and segment,
then the smoothed path's worst values, the take-off's climb-out, the ending and the fence
failsafe's note; exit 0 when all pass, 1 when any fails, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.errors import InputError
from mission_planner.mission.plan_file import read_plan_json
from mission_planner.path.climb import check_takeoff, plan_takeoff
from mission_planner.path.descent import check_descent, plan_descent
from mission_planner.path.ending import (
    check_ending,
    check_fence_failsafe,
    choose_ending,
    failsafe_summary,
)
from mission_planner.path.flyable import CheckReport, check_path, check_smoothed, smooth_path
from mission_planner.world.scenario_file import load_scenario


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "check",
        help=help_of("check"),
        description=(
            "Check plan.json's waypoints against the scenario's vehicle limits (turn, "
            "climb/dive, height above terrain, altitude, threat clearance, leg length for "
            "the turns), then smooth the path to the turn radius and check it again; then "
            "the take-off's climb-out (heading, climb and transit to the first waypoint) "
            "and the ending as flown, and a note on what the fence failsafe's RTL crosses. "
            "Exit code 0 when every check passes, 1 when any fails, 2 for bad input."
        ),
    )
    parser.add_argument("plan_json", metavar="PLAN_JSON", help="a plan.json written by `plan`")
    parser.add_argument(
        "--scenario",
        metavar="SCENARIO_YAML",
        help="check against this scenario instead of the one stored in plan.json",
    )
    parser.add_argument(
        "--failures-only", action="store_true", help="list only the checks that fail"
    )
    parser.add_argument(
        "--json", action="store_true", help="print the check entries as JSON instead of tables"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    plan = read_plan_json(args.plan_json)
    waypoints = plan.waypoints
    # plan.json carries the whole scenario it was planned for, terrain grid included.
    scenario = load_scenario(args.scenario) if args.scenario else plan.scenario_spec

    report = check_path(waypoints, scenario)
    climb_out = plan_takeoff(scenario, waypoints)
    takeoff = check_takeoff(climb_out, scenario)
    end = choose_ending(waypoints, scenario)
    descent = plan_descent(waypoints, scenario)
    ending = check_ending(waypoints, scenario, land_inbound=descent is None)
    ending += check_descent(descent, waypoints, scenario)
    try:
        smooth = smooth_path(waypoints, scenario)
    except InputError as exc:  # a vertical leg: nothing to smooth, and nothing flyable
        smoothed = None
        why = str(exc)
        failsafe = CheckReport(entries=())
    else:
        smoothed = check_smoothed(smooth, scenario)
        failsafe = check_fence_failsafe(smooth.points_enu_m, scenario)
    rest = takeoff + ending + failsafe
    passed = report.passed and rest.passed and smoothed is not None and smoothed.passed

    if args.json:
        entries = report.to_json() + (smoothed.to_json() if smoothed is not None else [])
        entries += rest.to_json()
        out: dict[str, Any] = {"passed": passed, "checks": entries}
        if climb_out is not None:
            out["takeoff"] = {
                "heading_deg": climb_out.heading_deg,
                "chosen": climb_out.chosen,
                "note": climb_out.note,
                "takeoff_length_m": climb_out.takeoff_length_m,
                "transit_length_m": climb_out.transit_length_m,
            }
        out["ending"] = {"requested": end.requested, "chosen": end.chosen, "reason": end.reason}
        print(json.dumps(out, indent=2))
        return 0 if passed else 1

    print(f"waypoints ({len(waypoints)}) and segments ({len(waypoints) - 1}):")
    print(report.table(failures_only=args.failures_only))
    print()
    if smoothed is None:
        print(f"smoothed path: cannot be built: {why}")
    else:
        r = smooth.turn_radius_min_m
        print(
            f"smoothed path ({len(smooth.points_enu_m)} samples, turn radius >= {r:.1f} m), "
            "worst values:"
        )
        print(smoothed.table(failures_only=args.failures_only))
    print()
    if climb_out is None:
        print("take-off: none (mission.takeoff.enabled is false)")
    else:
        print(f"{climb_out.describe()}; climb-out as flown, worst values:")
        print(takeoff.table(failures_only=args.failures_only))
    print()
    print(f"{end.describe()}; as the vehicle flies it:")
    if ending.entries:
        print(ending.table(failures_only=args.failures_only))
    if failsafe.entries:
        print()
        print(f"fence failsafe (a note, not a check): {failsafe_summary(failsafe)}:")
        print(failsafe.table(failures_only=args.failures_only))
    every = (report + smoothed if smoothed is not None else report) + rest
    print()
    print(count_line(every, unbuilt=smoothed is None))
    return 0 if passed else 1


def count_line(checks: CheckReport, *, unbuilt: bool = False) -> str:
    """How many checks pass or fail, and the notes beside them, counted as plan.json, the
    report and `batch` count them: a check is an entry that blocks the plan, a note one
    that does not (the fence failsafe, a default limit); `unbuilt`: the smoothed path could
    not be built, one failed check more."""
    notes = checks.notes
    failed = len(checks.failures) + unbuilt
    total = len(checks.entries) - len(notes) + unbuilt
    over = sum(1 for e in notes if not e.passed)
    noted = f" ({len(notes)} notes, {over} over the limit)" if notes else ""
    if not failed:
        return f"all {total} checks pass{noted}"
    return f"{failed} of {total} checks FAIL{noted}"

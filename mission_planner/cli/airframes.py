"""`uavplan airframes`: each airframe's envelope, measured in JSBSim (docs/flightsim.md)."""

from __future__ import annotations

import argparse
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.cli.plan import number
from mission_planner.limits import MAX_RUNWAY_WIDTH_M


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "airframes",
        help=help_of("airframes"),
        description="Measure each airframe `simulation.aircraft: auto` chooses among, in "
        "the order it tries them, with JSBSim's trim: its straight-and-level speed range, "
        "and at the cruise speeds of its class the steepest climb at full throttle, the "
        "steepest dive at idle without gaining speed and the steepest level turn. Prints a "
        "Markdown table (docs/flightsim.md holds it); then the crosswind each holds the "
        "runway in on its take-off roll (flightsim/runway.py), the limit validation refuses "
        "a take-off beyond. Takes about a minute.",
    )
    parser.add_argument(
        "--altitude",
        type=number(100.0, 5000.0),
        action="append",
        metavar="M",
        help="altitude AMSL to measure at, repeatable (default: 100 and 2000; 100 m is the "
        "lowest the envelope asks of JSBSim, its ground being sea level; at most 5000)",
    )
    parser.add_argument(
        "--runway-width",
        type=number(1.0, MAX_RUNWAY_WIDTH_M),
        metavar="M",
        help="the runway width the crosswind limits are measured on (default: "
        "mission.takeoff.runway_width_m's, the narrowest ICAO runway)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from flightsim.airframes import envelope_table
    from flightsim.runway import crosswind_table
    from mission_planner.world.sections import RUNWAY_WIDTH_DEFAULT_M

    altitudes = tuple(args.altitude) if args.altitude else (100.0, 2000.0)
    print(envelope_table(altitudes))
    print()
    width = RUNWAY_WIDTH_DEFAULT_M if args.runway_width is None else args.runway_width
    print(crosswind_table(width))
    return 0

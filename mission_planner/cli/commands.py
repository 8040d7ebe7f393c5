"""The commands `uavplan` has, which module registers each, and the one line of help each
shows in `uavplan --help`: imported by the parser before any stage, so that `--help`,
`--version` and a command's own start-up import only what that command needs."""

from __future__ import annotations

from typing import NamedTuple


class Command(NamedTuple):
    module: str  # under mission_planner.cli, with `register(subparsers)`
    summary: str  # its help in `uavplan --help`


# In the order `uavplan --help` lists them.
COMMANDS: dict[str, Command] = {
    "run": Command("run", "plan, check, export and validate a scenario in one go"),
    "plan": Command("plan", "plan a trajectory for a scenario file"),
    "check": Command("check", "check a plan's path against the vehicle's limits"),
    "export": Command(
        "export", "write a .plan or .waypoints mission, or KML / GeoJSON layers, from a plan.json"
    ),
    "inspect": Command("inspect", "print the items of a .plan or .waypoints file"),
    "validate": Command("validate", "fly a mission file in JSBSim and score the flown trajectory"),
    "upload": Command(
        "transfer", "upload a .plan or .waypoints mission (and its geofence) to a vehicle"
    ),
    "download": Command(
        "transfer", "download the vehicle's mission into a .plan or .waypoints file"
    ),
    "clear": Command("transfer", "remove the vehicle's mission, geofence and rally points"),
    "params": Command("params", "read, set or save a vehicle's parameters"),
    "sitl": Command(
        "sitl", "run a simulated MAVLink vehicle that flies uploaded missions in JSBSim"
    ),
    "compare": Command(
        "compare", "compare DE, chaotic DE and baselines over many seeds of a scenario"
    ),
    "scenario": Command("scenario", "generate scenarios (families of random instances)"),
    "batch": Command("batch", "plan, check, export (and validate) many scenarios in parallel"),
    "report": Command(
        "report", "write DIR/report.html: the plan (and its flight) in 3-D, with tables"
    ),
    "airframes": Command("airframes", "print each airframe's measured envelope"),
}


def help_of(name: str) -> str:
    """Command `name`'s one line of help, for its module's `add_parser`."""
    return COMMANDS[name].summary

"""`uavplan sitl --scenario S [--connect URL]`: a simulated ArduPlane-like vehicle that flies
uploaded missions in JSBSim; Ctrl-C or SIGTERM stops it, keeping what it logged."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.cli.validate import add_simulation_options, simulation_spec_from
from mission_planner.fileio import check_outputs
from mission_planner.link.mavlink import parse_url
from mission_planner.mission.formats.param_file import read_param_file
from mission_planner.world.scenario_file import load_scenario

DEFAULT_URL = "udpout:127.0.0.1:14550"  # ArduPilot SITL's direction: to the ground station


def register(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "sitl",
        help=help_of("sitl"),
        description="A MAVLink 2 autopilot (system 1, component 1, fixed wing, ArduPlane "
        "modes) on URL, by default sending to a ground station listening on UDP 14550 as "
        "ArduPilot SITL does: upload a mission with any ground station, arm, switch to AUTO "
        "(or send MISSION_START) and it flies the mission in JSBSim as `uavplan validate` "
        "predicts it (the same flight model: from the runway, the legs, the ending), "
        "--speedup times faster than real time. When the mission's ending has been flown "
        "it writes DIR/flight.csv and DIR/validation.json. Stop it with Ctrl-C or SIGTERM.",
    )
    parser.add_argument("--scenario", required=True, metavar="SCENARIO_YAML")
    parser.add_argument(
        "--connect",
        default=DEFAULT_URL,
        metavar="URL",
        help=f"where the vehicle sends or listens (default {DEFAULT_URL}: it sends to the "
        "ground station's port, as ArduPilot SITL does, so `uavplan upload FILE` and "
        "QGroundControl find it there); udpin:HOST:PORT to let several ground stations "
        "send to it, or any URL `uavplan upload` takes (MAVSDK's udp://:PORT, tcpin:, "
        "serial devices)",
    )
    parser.add_argument(
        "--speedup",
        type=_factor,
        default=1.0,
        metavar="K",
        help="simulate K seconds per wall-clock second (default 1: real time)",
    )
    add_simulation_options(parser)
    parser.add_argument("--out", metavar="DIR", help="where flight.csv and validation.json go")
    parser.add_argument(
        "--boot-s",
        type=_seconds,
        default=None,
        metavar="S",
        help="simulated seconds the vehicle spends booting (INITIALISING, no home, mission "
        "uploads refused with MAV_MISSION_NO_SPACE) before it is ready, as ArduPlane "
        "calibrating its gyros (default 3)",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set an ArduPlane parameter at boot (repeatable; after --params), e.g. "
        "--param AIRSPEED_MAX=50",
    )
    parser.add_argument(
        "--params",
        metavar="FILE",
        help="a parameter file (Mission Planner NAME,VALUE or QGroundControl lines) to set at "
        "boot, over ArduPlane's defaults and the scenario's airframe",
    )
    parser.set_defaults(func=run)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, found {text!r}") from None
    if not 0 <= value <= 3600:
        raise argparse.ArgumentTypeError(f"expected seconds in [0, 3600], found {text!r}")
    return value


def _factor(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
    if not 0 < value <= 10000:
        raise argparse.ArgumentTypeError(f"expected a factor in (0, 10000], found {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    from flightsim.report import VALIDATION_FILES
    from flightsim.sitl import SitlOptions, run_sitl, stop_on_signals
    from flightsim.sitl.params import VehicleParams, parse_param_assignment

    parse_url(args.connect)  # a bad URL is refused before the simulation is built
    if args.out:  # written when the flight ends: refused now, not then
        check_outputs(args.out, VALIDATION_FILES, field="--out")
    scenario = load_scenario(args.scenario)
    spec = simulation_spec_from(args, scenario)
    values = read_param_file(args.params) if args.params else {}
    for text in args.param:
        name, value = parse_param_assignment(text)
        values[name] = value
    VehicleParams(values)  # unknown names and unusable values are refused before the start
    extra = {"boot_s": args.boot_s} if args.boot_s is not None else {}
    options = SitlOptions(
        speedup=args.speedup,
        out_dir=Path(args.out) if args.out else None,
        params=values,
        **extra,
    )

    def say(text: str) -> None:
        print(f"uavplan sitl: {text}", flush=True)

    with stop_on_signals() as stop:
        vehicle = run_sitl(scenario, spec, args.connect, options, stop=stop, say=say)
    if vehicle.lag_restarts:
        print(
            f"uavplan sitl: the machine could not keep {args.speedup:g}x real time "
            f"({vehicle.lag_restarts} times the simulation fell behind)",
            file=sys.stderr,
        )
    say("stopped")
    return 0

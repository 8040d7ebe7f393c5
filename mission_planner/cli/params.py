"""`uavplan params get | set | pull`: a vehicle's parameters over MAVLink's parameter protocol.

Exit 0 when the vehicle answered (and, for a set, echoed the value sent); 1 when it has no
such parameter, stored something else, has no parameter protocol or stopped answering;
2 for bad input (names, values, files, link options).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.cli.transfer import _link_options, _progress_bar, _session
from mission_planner.errors import InputError
from mission_planner.fileio import output_file
from mission_planner.link.params import read_all, read_values, set_params
from mission_planner.link.session import connected
from mission_planner.mission.formats.param_file import (
    DECIMAL_NUMBER,
    check_param_name,
    format_value,
    parse_number,
    read_param_file,
    write_param_file,
)


def register(subparsers: Any) -> None:
    params: argparse.ArgumentParser = subparsers.add_parser(
        "params",
        help=help_of("params"),
        description="A vehicle's parameters over the MAVLink parameter protocol: `params get "
        "NAME...` prints NAME,VALUE lines, `params set NAME VALUE` or `params set --file "
        "FILE` writes them (persistently: the vehicle keeps them in its EEPROM), `params "
        "pull --out FILE` saves them all; each takes the link options of `upload` "
        "(`uavplan params ACTION --help`). Exit 0 when the vehicle answered (a set: echoed "
        "the value sent); 1 when it has no such parameter, stored another value, has no "
        "parameter protocol or stopped answering; 2 for bad input.",
    )
    sub = params.add_subparsers(dest="params_command", required=True, metavar="ACTION")

    get = sub.add_parser(
        "get",
        help="print parameters as NAME,VALUE lines",
        description="Read each NAME from the vehicle (PARAM_REQUEST_READ) and print NAME,VALUE "
        "lines (a parameter file) on stdout. Exit 1 when the vehicle has some NAME not.",
    )
    get.add_argument("names", nargs="+", metavar="NAME", type=_name)
    _link_options(get)
    get.set_defaults(func=run_get)

    put = sub.add_parser(
        "set",
        help="set a parameter, or every parameter of a file",
        description="Set NAME to VALUE (PARAM_SET), or every parameter of --file (Mission "
        "Planner NAME,VALUE or QGroundControl lines), and check each PARAM_VALUE echo: what "
        "the vehicle stored. The vehicle keeps the values in its persistent storage (EEPROM): "
        "they outlast a reboot. With --file, names the vehicle lacks are refused before "
        "anything is set, and values it already holds are not sent.",
    )
    # argparse takes an argument for a positional only when it looks like a negative number
    # by its own pattern (-5, -.5), so `set X -1e3` was "unrecognized arguments": teach it
    # our number rule. The parser has no option that looks like a number.
    put._negative_number_matcher = re.compile(f"-{DECIMAL_NUMBER.pattern.removeprefix('[+-]?')}$")
    put.add_argument("name", nargs="?", metavar="NAME", type=_name)
    put.add_argument("value", nargs="?", metavar="VALUE", type=_value)
    put.add_argument("--file", metavar="FILE", help="a parameter file to set instead")
    _link_options(put)
    put.set_defaults(func=run_set)

    pull = sub.add_parser(
        "pull",
        help="save every parameter of the vehicle to a parameter file",
        description="Read the vehicle's whole parameter list (PARAM_REQUEST_LIST, lost values "
        "re-read by index) and write it atomically to FILE as Mission Planner NAME,VALUE "
        "lines, which `uavplan params set --file`, Mission Planner and MAVProxy read.",
    )
    pull.add_argument("--out", required=True, metavar="FILE", help="the parameter file")
    _link_options(pull)
    pull.set_defaults(func=run_pull)


def _name(text: str) -> str:
    try:
        return check_param_name(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None


def _value(text: str) -> float:
    """By the number rule of parameter files (`param_file.parse_number`); whether the
    vehicle's type holds it is checked once its type is read, before anything is sent."""
    try:
        return parse_number(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None


def _say(text: str) -> None:
    print(f"uavplan params: {text}", file=sys.stderr)


def run_get(args: argparse.Namespace) -> int:
    session = _session(args)
    with connected(session) as link:
        found = read_values(link, args.names, session.timing)
    for name in args.names:
        if name in found:
            print(f"{name},{format_value(found[name].value)}")
    absent = [name for name in dict.fromkeys(args.names) if name not in found]
    for name in absent:
        _say(f"the vehicle has no parameter {name}")
    return 1 if absent else 0


def run_set(args: argparse.Namespace) -> int:
    if args.file is not None:
        if args.name is not None:
            raise InputError("expected NAME VALUE or --file FILE, found both", field="--file")
        wanted = read_param_file(args.file)  # bad lines are refused before connecting
        if not wanted:
            raise InputError("no parameters in the file", path=args.file)
    elif args.name is None or args.value is None:
        raise InputError("expected NAME VALUE, or --file FILE", field="set")
    else:
        wanted = {args.name: args.value}
    session = _session(args, mission_file=args.file)
    with connected(session) as link:
        try:
            applied = set_params(link, wanted, session.timing, skip_held=args.file is not None)
        except InputError as exc:  # a value the parameter cannot hold: the file's line
            if args.file is None:
                raise
            raise InputError(exc.problem, path=args.file, field=exc.field) from None
    for done in applied:
        was, now = format_value(done.was), format_value(done.now)
        print(f"uavplan params: {done.name} set to {now} (was {was})")
    if args.file is not None:
        held = len(wanted) - len(applied)
        print(f"uavplan params: {args.file}: {len(applied)} set, {held} already so")
    return 0


def run_pull(args: argparse.Namespace) -> int:
    output_file(args.out, field="--out")  # a device, a FIFO, a directory: before the link
    session = _session(args, mission_file=args.out)
    with connected(session) as link, _progress_bar("parameters") as progress:
        values = read_all(link, session.timing, progress=progress)
        peer = link.peer
    who = f"system {peer.system_id} component {peer.component_id}" if peer else "the vehicle"
    stamp = time.strftime("%Y-%m-%d %H:%M:%S %z")
    comments = [f"{len(values)} parameters of {who}, read by uavplan params pull, {stamp}"]
    write_param_file(values, args.out, comments=comments, field="--out")
    print(f"uavplan params pull: wrote {len(values)} parameters to {args.out}")
    return 0

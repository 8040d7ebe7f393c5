"""`uavplan upload`, `download` and `clear`: a mission file to or from a vehicle over MAVLink.

Exit 0 only when the vehicle acknowledged (and, with verify, the read-back matched);
1 when a transfer was refused or failed; 2 for bad input (file, URL, options).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mission_planner.cli.commands import help_of
from mission_planner.errors import InputError
from mission_planner.fileio import output_file
from mission_planner.firmware import Firmware
from mission_planner.limits import (
    MAX_LINK_ATTEMPTS,
    MAX_LINK_RETRIES,
    MAX_LINK_TIMEOUT_S,
    MAX_LINK_WAIT_S,
    MIN_LINK_TIMEOUT_S,
)
from mission_planner.link.mavlink import (
    DEFAULT_GCS_URL,
    GCS_SYSTEM_ID,
    SOURCE_COMPONENTS,
    parse_url,
    resolve_host,
)
from mission_planner.link.session import Session, clear, download, upload
from mission_planner.link.transfer import Progress, check_fence, check_sendable, fence_shapes
from mission_planner.mission.model import Mission


def register(subparsers: Any) -> None:
    upload = subparsers.add_parser(
        "upload",
        help=help_of("upload"),
        description="Upload FILE's mission over MAVLink, then its geofence (polygons and "
        "circles) where the vehicle takes one, and read both back to compare (--verify, "
        "the default). Exit 0 only when the vehicle acknowledged and the read-back "
        "matched; 1 when the vehicle refused or stopped answering; 2 for bad input, a "
        "geofence the firmware would refuse included (a polygon of fewer than 3 "
        "vertices; for ArduPilot, more than 255 or more than its fence storage holds).",
    )
    upload.add_argument("file", metavar="FILE", help=".plan or .waypoints file")
    _link_options(upload)
    upload.add_argument(
        "--firmware",
        choices=[f.value for f in Firmware],
        help="numbering to upload in (ardupilot: home at seq 0; px4: no home item); default: "
        "the vehicle's, from its heartbeat, else the file's. The file is renumbered to it",
    )
    upload.add_argument(
        "--verify",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="read the mission back and compare it item by item (default: on)",
    )
    upload.add_argument(
        "--params",
        metavar="FILE",
        help="the parameters the mission relies on (default: FILE with the suffix .param, "
        "the mission.param the planner writes beside it; none there: not checked). Before "
        "any mission message, the vehicle's values are read and the upload is refused "
        "(exit 1) when one does not meet the mission's need",
    )
    choice = upload.add_mutually_exclusive_group()
    choice.add_argument(
        "--apply-params",
        action="store_true",
        help="set each parameter that fails the check to what the mission needs (written "
        "to the vehicle's persistent storage, EEPROM: it outlasts the flight), verify each "
        "echo, then upload",
    )
    choice.add_argument(
        "--ignore-params",
        action="store_true",
        help="upload even when parameters fail the check, printing what was ignored",
    )
    upload.set_defaults(func=run_upload)

    download = subparsers.add_parser(
        "download",
        help=help_of("download"),
        description="Download the vehicle's mission (and geofence polygons and circles, "
        "where it keeps them) and write it atomically to FILE.",
    )
    _link_options(download)
    download.add_argument("--out", required=True, metavar="FILE", help=".plan or .waypoints")
    download.add_argument(
        "--firmware",
        choices=[f.value for f in Firmware],
        help="numbering to write (default: from the vehicle's heartbeat, else ardupilot)",
    )
    download.set_defaults(func=run_download)

    wipe = subparsers.add_parser(
        "clear",
        help=help_of("clear"),
        description="Send MISSION_CLEAR_ALL for the mission (which must be acknowledged), "
        "then for the geofence and rally points (where the vehicle keeps them).",
    )
    _link_options(wipe)
    wipe.set_defaults(func=run_clear)


def _link_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--connect",
        default=DEFAULT_GCS_URL,
        metavar="URL",
        help=f"the vehicle's link (default {DEFAULT_GCS_URL}: listen where QGroundControl "
        "and MAVProxy do, for a vehicle or SITL sending there). MAVSDK's spellings "
        "udp://[HOST]:PORT (listen), udpin://, udpout://HOST:PORT, tcp://HOST:PORT, "
        "tcpin://[HOST]:PORT, serial:///dev/ttyUSB0:57600, or pymavlink's udpin:HOST:PORT, "
        "udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, /dev/ttyUSB0,57600",
    )
    _timing_options(parser)
    _identity_options(parser)
    parser.add_argument(
        "--tlog",
        metavar="FILE",
        help="write every MAVLink message sent and received to FILE, as QGroundControl and "
        "MAVProxy write .tlog files (kept, up to the last whole message, when the "
        "transfer fails)",
    )
    parser.add_argument(
        "--signing-key",
        metavar="KEY",
        help="sign with MAVLink 2 and reject unsigned messages: 64 hex digits, or a "
        "passphrase hashed with SHA-256 as MAVProxy does",
    )


def _timing_options(parser: argparse.ArgumentParser) -> None:
    """How long to wait for the vehicle, and how often to try again (`Session.timing`)."""
    parser.add_argument(
        "--timeout",
        type=_timeout,
        default=1.5,
        metavar="S",
        help="seconds to wait for the vehicle per message (default 1.5, as QGroundControl; "
        f"items we request wait a sixth of it; {MIN_TIMEOUT_S:g} to {MAX_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--retries",
        type=_bounded(0, MAX_RETRIES),
        default=5,
        metavar="N",
        help=f"resends per message before a transfer attempt fails (default 5, at most "
        f"{MAX_RETRIES})",
    )
    parser.add_argument(
        "--attempts",
        type=_bounded(1, MAX_ATTEMPTS),
        default=3,
        metavar="N",
        help="attempts at a list in which the vehicle answered nothing, or read back "
        "another list, before the transfer fails (default 3). Attempts cut short by a lossy "
        "link are repeated while the vehicle answers, within a deadline that grows with the "
        "list",
    )
    parser.add_argument(
        "--wait",
        type=_seconds,
        default=30.0,
        metavar="S",
        help="seconds to wait for a vehicle whose heartbeat says it is still starting up "
        "(BOOT, CALIBRATING), and for the uploads it refuses meanwhile, before anything else "
        "is sent (default 30: a vehicle takes tens of seconds to boot; 0: do not wait; at "
        f"most {MAX_WAIT_S:g})",
    )


def _identity_options(parser: argparse.ArgumentParser) -> None:
    """Which vehicle to talk to, and who we are on the link."""
    parser.add_argument(
        "--target-system", type=_bounded(1, 255), metavar="N", help="vehicle system id (1-255)"
    )
    parser.add_argument(
        "--target-component",
        type=_bounded(1, 255),
        metavar="N",
        help="its component id (1-255)",
    )
    parser.add_argument(
        "--source-system",
        type=_bounded(1, 255),
        default=GCS_SYSTEM_ID,
        metavar="N",
        help=f"our own system id (default {GCS_SYSTEM_ID}, the ground stations'; vehicles take "
        "mission uploads from any)",
    )
    parser.add_argument(
        "--source-component",
        type=_bounded(1, 255),
        metavar="N",
        help=f"our own component id (default: one of {SOURCE_COMPONENTS.start}-"
        f"{SOURCE_COMPONENTS.stop - 1}, MAVLink's user range, picked per process, so that two "
        "uavplan processes on one vehicle are two ground stations whose uploads cannot mix)",
    )


MIN_TIMEOUT_S = MIN_LINK_TIMEOUT_S
MAX_TIMEOUT_S = MAX_LINK_TIMEOUT_S
MAX_WAIT_S = MAX_LINK_WAIT_S
MAX_RETRIES = MAX_LINK_RETRIES
MAX_ATTEMPTS = MAX_LINK_ATTEMPTS


def _decimal(text: str, what: str) -> float:
    """A number option by the one number rule (`param_file.parse_number`): `1_0`, `0x1`,
    ` 5` and `nan` are not seconds."""
    from mission_planner.mission.formats.param_file import parse_number

    try:
        return parse_number(text)
    except InputError:
        raise argparse.ArgumentTypeError(f"expected {what}, found {text!r:.40}") from None


def _timeout(text: str) -> float:
    value = _decimal(text, "seconds")
    if not MIN_TIMEOUT_S <= value <= MAX_TIMEOUT_S:
        raise argparse.ArgumentTypeError(
            f"expected seconds from {MIN_TIMEOUT_S:g} to {MAX_TIMEOUT_S:g}, found {text!r:.40}"
        )
    return value


def _bounded(low: int, high: int) -> Any:
    def parse(text: str) -> int:
        value = _count(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected {low}..{high}, found {text!r}")
        return value

    parse.__name__ = f"a whole number {low}..{high}"  # argparse's "invalid ... value"
    return parse


def _seconds(text: str) -> float:
    value = _decimal(text, "seconds")
    if not 0 <= value <= MAX_WAIT_S:
        raise argparse.ArgumentTypeError(
            f"expected seconds from 0 to {MAX_WAIT_S:g}, found {text!r:.40}"
        )
    return value


def _count(text: str) -> int:
    if not (text.isascii() and text.isdigit()) or len(text) > 6:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, found {text!r:.40}")
    return int(text)


def _session(args: argparse.Namespace, *, mission_file: str | None = None) -> Session:
    if args.tlog is not None and mission_file is not None and _same_file(args.tlog, mission_file):
        raise InputError(
            f"expected a file other than the mission's, found {args.tlog}", field="--tlog"
        )
    resolve_host(parse_url(args.connect))  # a bad URL or host is bad input, said now
    session = Session(
        url=args.connect,
        timeout_s=args.timeout,
        retries=args.retries,
        attempts=args.attempts,
        target_system=args.target_system,
        target_component=args.target_component,
        signing_key=args.signing_key,
        tlog=args.tlog,
        wait_s=args.wait,
        source_system=args.source_system,
        source_component=args.source_component,
    )
    session.timing  # noqa: B018 -- refuses bad retry settings before anything is opened
    return session


def _same_file(a: str, b: str) -> bool:
    # os.path.realpath, not Path.resolve: that raises on a link that loops (the output
    # door names it a moment later).
    return os.path.realpath(a) == os.path.realpath(b)


@contextmanager
def _progress_bar(description: str) -> Iterator[Progress]:
    from tqdm import tqdm

    bar: Any = None

    def update(done: int, total: int) -> None:
        nonlocal bar
        if bar is None or bar.total != total:
            if bar is not None:
                bar.close()
            # disable=None: a bar on a terminal, nothing in logs and pipes.
            bar = tqdm(
                total=total,
                desc=description,
                unit="item",
                leave=False,
                file=sys.stderr,
                disable=None,
            )
        bar.n = done
        bar.refresh()

    try:
        yield update
    finally:
        if bar is not None:
            bar.close()


def _read(path: str) -> Mission:
    """The mission in a `.plan` or `.waypoints` file, or a `.txt` one, ArduPilot's and
    Mission Planner's usual name for QGC WPL 110 (read as `.waypoints`)."""
    from mission_planner.mission import formats  # the mission-file stage, when needed

    if Path(path).suffix.lower() == ".txt":
        from mission_planner.mission.formats import wpl

        return wpl.read_waypoints(path, firmware=Firmware.ARDUPILOT)
    return formats.read_mission(path)


def run_upload(args: argparse.Namespace) -> int:
    mission = _read(args.file)
    try:  # items no vehicle can fly are the file's fault: named before any connection
        check_sendable(mission.items)
        check_fence(mission)  # a polygon of 2 vertices, a circle of radius 0
    except InputError as exc:
        raise InputError(exc.problem, path=args.file, field=exc.field) from None
    session = _session(args, mission_file=args.file)
    params = _param_file(args, mission.firmware)
    with _progress_bar("upload") as progress:
        done = upload(
            mission,
            firmware=args.firmware,
            verify=args.verify,
            session=session,
            progress=progress,
            params=params,
            apply_params=args.apply_params,
            ignore_params=args.ignore_params,
        )
    if done.params is not None:
        for applied in done.params.applied:
            print(
                f"uavplan upload: set {applied.name} to {applied.now:g} on the vehicle "
                f"(was {applied.was:g}; kept in its EEPROM)",
                file=sys.stderr,
            )
        for warning in done.params.warnings:
            print(f"uavplan upload: warning: {warning}", file=sys.stderr)
    print(f"uavplan upload: {args.file}: {done.summary()}")
    return 0


def _param_file(args: argparse.Namespace, firmware: Firmware) -> Path | None:
    """The parameter file to check the vehicle against (read once here, so that a bad one
    is refused before anything is sent); None, said on stderr, when there is none."""
    from mission_planner.mission.params import needs_from_param_file

    path = Path(args.params) if args.params else Path(args.file).with_suffix(".param")
    # Anything by that name beside the mission is read (a FIFO, a dangling link: named).
    if args.params is None and not os.path.lexists(path):
        print(
            f"uavplan upload: no {path} beside the mission: the vehicle's parameters are not "
            "checked",
            file=sys.stderr,
        )
        return None
    needs_from_param_file(path, Firmware(args.firmware) if args.firmware else firmware)
    return path


def run_download(args: argparse.Namespace) -> int:
    from mission_planner.mission.formats import MissionFormat, format_of, write_mission

    txt = Path(args.out).suffix.lower() == ".txt"  # QGC WPL 110, as ArduPilot names it
    kind = MissionFormat.WAYPOINTS if txt else format_of(args.out)  # refused before the link
    output_file(args.out, field="--out")  # a device, a FIFO, a directory: before the link
    session = _session(args, mission_file=args.out)
    with _progress_bar("download") as progress:
        mission = download(firmware=args.firmware, session=session, progress=progress)
    write_mission(mission, args.out, format=kind, field="--out")
    fence = ""
    if mission.fence_circles or mission.fence_polygons:
        kept = "" if kind is MissionFormat.PLAN else " (not kept: .waypoints has no geofence)"
        vertices = sum(len(polygon.vertices) for polygon in mission.fence_polygons)
        shapes = fence_shapes(len(mission.fence_circles), len(mission.fence_polygons), vertices)
        fence = f" and {shapes}{kept}"
    print(f"uavplan download: wrote {len(mission.items)} mission items{fence} to {args.out}")
    return 0


def run_clear(args: argparse.Namespace) -> int:
    cleared = clear(session=_session(args))
    print(f"uavplan clear: the vehicle acknowledged clearing its {', '.join(cleared)}")
    return 0

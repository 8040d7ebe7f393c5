"""Mission upload, download, clear and verify over MAVLink, against real peers on 127.0.0.1:
MAVSDK as an autopilot, our pymavlink vehicle (error ACKs, signing), a seeded lossy relay;
connection URLs in MAVSDK's and pymavlink's spellings; .tlog files and log lines."""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import re
import subprocess
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission_planner import cli, errors
from mission_planner.cli import EXIT_CODES, exit_code
from mission_planner.firmware import Firmware
from mission_planner.link.errors import (
    BadConnection,
    MissionRefused,
    NoHeartbeat,
    ProtocolViolation,
    TransferError,
    TransferTimeout,
    VehicleNotReady,
    VerifyMismatch,
    mission_result_name,
)
from mission_planner.link.mavlink import (
    DEFAULT_GCS_URL,
    Endpoint,
    MavlinkLink,
    MavState,
    MissionAck,
    MissionCount,
    MissionItemMessage,
    MissionResult,
    MissionType,
    Tlog,
    item_fields,
    over_the_wire,
    parse_url,
    signing_key,
)
from mission_planner.link.session import VehicleReadiness
from mission_planner.link.transfer import (
    ArduPilotRules,
    Px4Rules,
    Timing,
    VerifyRules,
    ardupilot_altitude,
    compare_items,
    download_items,
    download_mission,
    fence_circles,
    fence_items,
    upload_mission,
    verify_rules,
)
from mission_planner.mission.model import (
    FenceCircle,
    HomePosition,
    MavAutopilot,
    MavFrame,
    Mission,
    MissionItem,
    home_item,
)

from peers import (
    ArduPlaneServer,
    LossyRelay,
    MavsdkAutopilot,
    MissionServer,
    PymavlinkVehicle,
    free_udp_port,
)

HOME = HomePosition(latitude_deg=47.397742, longitude_deg=8.545594, altitude_m=497.5)
METRES_PER_UNIT = 50.0
# For a 127.0.0.1 round trip (well under 1 ms) QGC's 1.5 s / 0.25 s only make the tests
# slow; the ratio and the retry counts stay. MAVSDK's own re-request interval is shortened
# to match (`Mavsdk::set_timeout_s`).
FAST = Timing(timeout_s=0.15, item_timeout_s=0.05, retries=5, attempts=3)
MAVSDK_TIMEOUT_S = 0.05


def _latlon(x_units: float, y_units: float) -> tuple[float, float]:
    north_m, east_m = y_units * METRES_PER_UNIT, x_units * METRES_PER_UNIT
    lat = HOME.latitude_deg + north_m / 111_320.0
    lon = HOME.longitude_deg + east_m / (111_320.0 * math.cos(math.radians(HOME.latitude_deg)))
    return lat, lon


def paper_mission(*, firmware: Firmware = Firmware.ARDUPILOT) -> Mission:
    """Like the paper run: home, takeoff, cruise speed, start, 14 waypoints, goal, RTL
    (20 items), with the paper's six threats as exclusion circles."""
    items: list[MissionItem] = [home_item(HOME)]
    lat0, lon0 = _latlon(0, 0)
    items.append(
        MissionItem(seq=1, frame=3, command=22, param1=12.0, latitude_deg=lat0,
                    longitude_deg=lon0, altitude_m=120.0)
    )  # fmt: skip
    items.append(MissionItem(seq=2, frame=2, command=178, param1=0, param2=45.0, param3=-1))
    for k in range(16):
        t = k / 15
        lat, lon = _latlon(65 * t + 9 * math.sin(3 * t), 100 * t)
        items.append(
            MissionItem(seq=len(items), frame=0, command=16, param2=37.5 + k,
                        latitude_deg=lat, longitude_deg=lon,
                        altitude_m=1500.0 + 123.456 * math.sin(k))
        )  # fmt: skip
    items.append(MissionItem(seq=len(items), frame=2, command=20))
    threats = [((15, 24), 9), ((38, 50), 12), ((49, 74), 9), ((20, 62), 8), ((59, 88), 6),
               ((52, 28), 10)]  # fmt: skip
    fence = tuple(
        FenceCircle(
            latitude_deg=_latlon(*c)[0],
            longitude_deg=_latlon(*c)[1],
            radius_m=r * METRES_PER_UNIT,
        )
        for c, r in threats
    )
    mission = Mission(
        items=tuple(items), planned_home=HOME, firmware=Firmware.ARDUPILOT, fence_circles=fence
    )
    return mission.with_firmware(firmware)


def uavplan(monkeypatch: pytest.MonkeyPatch, *argv: str) -> int:
    """The real `uavplan` entry point, in process."""
    return cli.main(list(argv))


FAST_FLAGS = ("--timeout", "0.15", "--retries", "5")


# ---------------------------------------------------------------------------------------
# Encoding, URLs, keys, comparison: no peer needed.

global_items = st.builds(
    MissionItem,
    seq=st.integers(0, 65535),
    frame=st.sampled_from([0, 3, 5, 6, 10, 11]),
    command=st.integers(0, 65535),
    param1=st.floats(-1000, 1000),
    param2=st.floats(-1000, 1000),
    param3=st.floats(-1000, 1000),
    param4=st.floats(-360, 360),
    latitude_deg=st.floats(-90, 90),
    longitude_deg=st.floats(-180, 180),
    altitude_m=st.floats(-500, 10_000),
    autocontinue=st.booleans(),
)


@given(global_items)
def test_an_item_survives_mission_item_int_within_verify_tolerances(item: MissionItem) -> None:
    wire = over_the_wire(item)
    assert wire.same_as(item)
    assert over_the_wire(wire) == wire  # what a vehicle stores encodes to itself


@pytest.mark.parametrize(
    ("frame", "latitude_deg", "x"),
    [
        (0, 47.3977419, 473977419),  # degrees * 1e7
        (3, -33.8688197, -338688197),
        (2, 7.0, 7),  # MAV_FRAME_MISSION: a plain integer (e.g. a DO_JUMP target)
        (0, math.nan, 0),  # unused position
    ],
)
def test_item_positions_are_scaled_by_frame(frame: int, latitude_deg: float, x: int) -> None:
    item = MissionItem(seq=0, frame=frame, command=16, latitude_deg=latitude_deg)
    assert item_fields(item)["x"] == x


def test_an_item_the_message_cannot_carry_is_refused() -> None:
    with pytest.raises(ValueError, match="latitude_deg"):
        item_fields(MissionItem(seq=0, frame=2, command=177, latitude_deg=3e9))


DEFAULT_BAUD = 57600
# (URL, scheme, address, baud): MAVSDK's spellings, then pymavlink's, for the same links.
URLS = [
    ("udp://:14540", "udpin", "0.0.0.0:14540", DEFAULT_BAUD),  # MAVSDK: every interface
    ("udp://127.0.0.1:14540", "udpin", "127.0.0.1:14540", DEFAULT_BAUD),
    ("udpin://:14550", "udpin", "0.0.0.0:14550", DEFAULT_BAUD),
    ("udpin://0.0.0.0:14550", "udpin", "0.0.0.0:14550", DEFAULT_BAUD),
    ("udpout://127.0.0.1:14550", "udpout", "127.0.0.1:14550", DEFAULT_BAUD),
    ("udpout://localhost:14550", "udpout", "localhost:14550", DEFAULT_BAUD),
    ("tcp://127.0.0.1:5760", "tcp", "127.0.0.1:5760", DEFAULT_BAUD),
    ("tcpout://127.0.0.1:5760", "tcp", "127.0.0.1:5760", DEFAULT_BAUD),
    ("tcpin://:5760", "tcpin", "0.0.0.0:5760", DEFAULT_BAUD),
    ("tcpin://127.0.0.1:5760", "tcpin", "127.0.0.1:5760", DEFAULT_BAUD),
    ("serial:///dev/ttyUSB0:57600", "serial", "/dev/ttyUSB0", 57600),
    ("serial:///dev/ttyACM0:921600", "serial", "/dev/ttyACM0", 921600),
    ("serial:///dev/ttyACM0", "serial", "/dev/ttyACM0", DEFAULT_BAUD),
    ("serial://COM3:115200", "serial", "COM3", 115200),
    ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0:14550", DEFAULT_BAUD),
    ("udpin::14550", "udpin", "0.0.0.0:14550", DEFAULT_BAUD),
    ("udp::14550", "udpin", "0.0.0.0:14550", DEFAULT_BAUD),  # pymavlink's udp: listens too
    ("udpout:127.0.0.1:14540", "udpout", "127.0.0.1:14540", DEFAULT_BAUD),
    ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1:5760", DEFAULT_BAUD),
    ("tcpin:0.0.0.0:5760", "tcpin", "0.0.0.0:5760", DEFAULT_BAUD),
    ("/dev/ttyUSB0,921600", "serial", "/dev/ttyUSB0", 921600),
    ("/dev/ttyACM0", "serial", "/dev/ttyACM0", DEFAULT_BAUD),
    ("COM4,57600", "serial", "COM4", 57600),
]


@pytest.mark.parametrize(("url", "scheme", "address", "baud"), URLS)
def test_connection_urls(url: str, scheme: str, address: str, baud: int) -> None:
    endpoint = parse_url(url)
    assert (endpoint.scheme, endpoint.address, endpoint.baud) == (scheme, address, baud)
    assert endpoint.listens == (scheme in ("udpin", "tcpin"))
    assert parse_url(str(endpoint)) == endpoint  # str() is pymavlink's spelling of the same


def test_serial_flowcontrol_is_mavsdks_rts_cts_serial() -> None:
    assert parse_url("serial_flowcontrol:///dev/ttyUSB0:57600") == Endpoint(
        scheme="serial", address="/dev/ttyUSB0", baud=57600, flow_control=True
    )


# (URL, what the message says was expected)
BAD_URLS = [
    ("udp://14540", "expected udp://[HOST]:PORT, found 'udp://14540'"),
    ("udp://", "expected udp://[HOST]:PORT"),
    ("udpout://:14550", "expected udpout://HOST:PORT (the host to send to"),
    ("tcp://:5760", "expected tcp://HOST:PORT (the host"),
    ("udp://host:99999", "with a port in 1..65535"),
    ("udp://[::1]:14540", "pymavlink has no IPv6"),
    ("udp://host name:14540", "expected udp://[HOST]:PORT"),
    ("http://127.0.0.1:80", "expected one of udp://[HOST]:PORT"),
    ("serial://ttyUSB0:57600", "expected serial://DEVICE[:BAUD]"),
    ("serial://", "expected serial://DEVICE[:BAUD]"),
    ("serial:///dev/ttyUSB0:0", "expected serial://DEVICE[:BAUD]"),
    ("udpout::14550", "expected udpout:HOST:PORT (the host"),
    ("udp:host", "expected udp:HOST:PORT"),
    ("tcp:1.2.3.4:99999", "with a port in 1..65535"),
    ("udpin:0.0.0.0:0", "with a port in 1..65535"),
    ("/dev/ttyUSB0,fast", "expected DEVICE[,BAUD]"),
    ("flight.tlog", "expected one of"),  # never replayed as a log
    ("", "expected one of"),
]


@pytest.mark.parametrize(("url", "expected"), BAD_URLS)
def test_bad_connection_urls_are_bad_input(url: str, expected: str) -> None:
    with pytest.raises(BadConnection) as caught:
        parse_url(url)
    assert exit_code(caught.value) == 2
    assert str(caught.value).startswith("--connect: expected ")
    assert expected in str(caught.value)


def test_a_bad_url_is_exit_2_before_anything_is_sent(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    assert uavplan(monkeypatch, "upload", str(source), "--connect", "udp://14540") == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    # The last line (a note on the parameter file may come before it).
    assert captured.err.splitlines()[-1] == (
        "uavplan upload: error: --connect: expected udp://[HOST]:PORT, found 'udp://14540'"
    )


@pytest.mark.parametrize(
    ("index", "value", "problem"),
    [
        (4, None, "command 16 needs a position, found latitude nan"),  # QGC writes NaN as null
        (6, None, "altitude nan: not a place to fly to"),
        (4, 91.0, "latitude 91.0 / longitude"),
        (5, -180.5, "outside -90..90 / -180..180 degrees"),
    ],
)
def test_a_position_no_vehicle_can_fly_to_is_bad_input_before_any_connection(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    index: int,
    value: float | None,
    problem: str,
) -> None:
    """A NaN latitude travels as 0 and was 'verified' by every peer; a NaN altitude travels
    as NaN; latitude 91 went out unchecked. All are the file's fault: exit 2, naming it."""
    import json

    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    document = json.loads(source.read_text())
    waypoint = next(i for i in document["mission"]["items"] if i.get("command") == 16)
    waypoint["params"][index] = value
    source.write_text(json.dumps(document))
    port = free_udp_port()  # nobody there: a connection attempt would be exit 1, not 2
    assert uavplan(monkeypatch, "upload", str(source), "--connect", f"udpin:127.0.0.1:{port}") == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert err.startswith(f"uavplan upload: error: {source}: mission item ") and problem in err


def test_transfers_listen_where_ground_stations_do_by_default() -> None:
    parser = cli.build_parser()
    for argv in (["upload", "m.plan"], ["download", "--out", "m.plan"], ["clear"]):
        assert parser.parse_args(argv).connect == DEFAULT_GCS_URL == "udpin:0.0.0.0:14550"
    assert parser.parse_args(["sitl", "--scenario", "s.yaml"]).connect == "udpout:127.0.0.1:14550"


def test_signing_keys() -> None:
    assert signing_key("ab" * 32) == bytes([0xAB] * 32)
    assert signing_key("correct horse") == hashlib.sha256(b"correct horse").digest()


def test_result_names() -> None:
    assert mission_result_name(0) == "MAV_MISSION_ACCEPTED"
    assert mission_result_name(MissionResult.NO_SPACE) == "MAV_MISSION_NO_SPACE"


def f32_text(value: float) -> str:
    """A float32 as verify's messages show it: its shortest text."""
    return str(np.format_float_positional(np.float32(value), unique=True, trim="-"))


def test_compare_skips_only_ardupilot_home() -> None:
    sent = paper_mission().items
    vehicle_home = MissionItem(seq=0, frame=0, command=16, latitude_deg=1.0, altitude_m=9.0)
    got = (vehicle_home, *sent[1:])
    assert compare_items(sent, got, VerifyRules(home_at_0=True)) == []
    assert compare_items(sent, got, VerifyRules(home_at_0=False))[0].startswith("item 0: ")
    moved = list(sent)
    moved[5] = replace(sent[5], altitude_m=sent[5].altitude_m + 0.02)
    sent_z, got_z = over_the_wire(sent[5]).altitude_m, over_the_wire(moved[5]).altitude_m
    assert compare_items(sent, moved, VerifyRules(home_at_0=True)) == [
        f"item 5: altitude_m {f32_text(sent_z)} != {f32_text(got_z)}"
    ]
    assert (
        "holds 19 mission items, 20 were uploaded"
        in compare_items(sent, sent[:-1], VerifyRules(home_at_0=True))[0]
    )


def test_the_vehicle_side_commits_only_a_complete_upload() -> None:
    server = MissionServer(timing=Timing(item_timeout_s=0.01, retries=1))
    first = MissionItem(seq=0, frame=0, command=16)
    assert server.handle(MissionCount(count=2), now=0.0)[0].seq == 0  # type: ignore[union-attr]
    server.handle(MissionItemMessage(item=first), now=0.0)
    assert server.poll(now=1.0)  # re-request
    abandoned = server.poll(now=2.0)
    assert abandoned[0].result == MissionResult.OPERATION_CANCELLED  # type: ignore[union-attr]
    assert server.lists[MissionType.MISSION] == ()


# ---------------------------------------------------------------------------------------
# Verify by what each firmware keeps: no peer needed.

ARDUPLANE = ArduPilotRules(fixed_wing=True)
ARDUCOPTER = ArduPilotRules(fixed_wing=False)
PX4 = Px4Rules()
GENERIC = VerifyRules()
MISSION, FENCE, RALLY = MissionType.MISSION, MissionType.FENCE, MissionType.RALLY
# The item 8: 1089.57995 m, which ArduPilot keeps as 108957 cm, read back 1089.57.
WAYPOINT = MissionItem(
    seq=1,
    frame=0,
    command=16,
    param1=12,
    param2=37.5,
    param4=90,
    latitude_deg=47.3977419,
    longitude_deg=8.5455941,
    altitude_m=1089.57995,
)
SPEED = MissionItem(seq=1, frame=2, command=178, param1=0, param2=45.0, param3=-1)
TURNS = MissionItem(
    seq=1,
    frame=3,
    command=18,
    param1=2.5,
    param3=-305,
    param4=1,
    latitude_deg=47.4,
    longitude_deg=8.55,
    altitude_m=120,
)
LAND = MissionItem(seq=1, frame=3, command=21, latitude_deg=47.4, longitude_deg=8.55)
JUMP = MissionItem(seq=1, frame=2, command=177, param1=3.7, param2=2)
CIRCLE = MissionItem(
    seq=0, frame=0, command=5004, param1=450.0004, latitude_deg=47.4, longitude_deg=8.55
)
RALLY_POINT = MissionItem(seq=0, frame=3, command=5100, latitude_deg=47.4, longitude_deg=8.55,
                          altitude_m=80.7)  # fmt: skip
CM_1089_57 = float(np.float32(108957) * np.float32(0.01))  # ArduPilot's alt * 0.01f
CM_1089_58 = float(np.float32(108958) * np.float32(0.01))

# (rules, item sent, its list, what the read-back changes, verify's verdict: None for a
# match, else a text its message holds)
KEPT = [
    # ArduPlane keeps NAV_WAYPOINT's acceptance radius in a byte, drops hold time and yaw.
    (ARDUPLANE, WAYPOINT, MISSION, {"param2": 37.0}, None),
    (ARDUPLANE, WAYPOINT, MISSION, {"param2": 38.0},
     "item 1: param2 37.5 != 38 (ArduPilot keeps 37: a whole number of metres, at most 255)"),
    (ARDUPLANE, WAYPOINT, MISSION, {"param1": 0.0, "param4": 0.0}, None),
    (ARDUPLANE, WAYPOINT, MISSION, {"param1": 11.0}, "item 1: param1 12 != 11 (ArduPilot keeps 0"),
    # ...and altitudes in whole centimetres, truncated (the item 8).
    (ARDUPLANE, WAYPOINT, MISSION, {"altitude_m": CM_1089_57}, None),
    (ARDUPLANE, WAYPOINT, MISSION, {"altitude_m": 1089.56},
     "item 1: altitude_m 1089.58 != 1089.56 (ArduPilot keeps 1089.57: whole centimetres"),
    # As we send it to ArduPilot: the float32 its truncation turns into 1089.58.
    (ARDUPLANE, ARDUPLANE.to_send(WAYPOINT, MISSION), MISSION, {"altitude_m": CM_1089_58}, None),
    (ARDUPLANE, ARDUPLANE.to_send(WAYPOINT, MISSION), MISSION, {"altitude_m": CM_1089_57},
     "item 1: altitude_m 1089.58 != 1089.57"),
    (ARDUPLANE, WAYPOINT, MISSION, {"latitude_deg": 47.3977420}, "latitude_deg 47.3977419 !="),
    (ARDUPLANE, WAYPOINT, MISSION, {"frame": 3}, "frame GLOBAL != GLOBAL_RELATIVE_ALT"),
    (ARDUPLANE, replace(WAYPOINT, frame=5), MISSION, {"frame": 0}, None),  # _INT: same frame
    (ARDUPLANE, replace(WAYPOINT, autocontinue=False), MISSION, {"autocontinue": True}, None),
    (ARDUPLANE, WAYPOINT, MISSION, {"command": 17}, "command NAV_WAYPOINT != NAV_LOITER_UNLIM"),
    # ArduCopter keeps the hold time (whole seconds) instead.
    (ARDUCOPTER, WAYPOINT, MISSION, {"param2": 0.0, "param4": 0.0}, None),
    (ARDUCOPTER, WAYPOINT, MISSION, {"param1": 0.0}, "param1 12 != 0"),
    # Commands without a position come back in frame 0 (the item 2).
    (ARDUPLANE, SPEED, MISSION, {"frame": 0}, None),
    (ARDUPLANE, SPEED, MISSION, {"param2": 46.0}, "item 1: param2 45 != 46"),
    (ARDUPLANE, TURNS, MISSION, {"param1": 2.0, "param3": -300.0}, None),
    (ARDUPLANE, TURNS, MISSION, {"param3": -310.0}, "param3 -305 != -310 (ArduPilot keeps -300"),
    (ARDUPLANE, LAND, MISSION, {"param4": 1.0}, None),  # its yaw direction: -1 or 1
    # Geofence items keep command, param1 and position: autocontinue 0, frame 0, z 0.
    (ARDUPLANE, CIRCLE, FENCE, {"param1": 450.0, "autocontinue": False}, None),
    (ARDUPLANE, replace(CIRCLE, altitude_m=100), FENCE, {"altitude_m": 0.0}, None),
    (ARDUPLANE, CIRCLE, FENCE, {"param1": 451.0}, "param1 450.0004 != 451"),
    (ARDUPLANE, RALLY_POINT, RALLY, {"altitude_m": 80.0, "autocontinue": False}, None),
    # PX4 keeps yaw in radians, 0..2 pi, answers in the _INT frames, drops param3.
    (PX4, WAYPOINT, MISSION, {"param4": 90.00001, "frame": 5, "param3": 0.0}, None),
    (PX4, replace(WAYPOINT, param4=-90), MISSION, {"param4": 270.00002}, None),
    (PX4, WAYPOINT, MISSION, {"altitude_m": CM_1089_57}, "altitude_m 1089.58 != 1089.57"),
    (PX4, WAYPOINT, MISSION, {"param2": 37.0}, "param2 37.5 != 37"),
    (PX4, CIRCLE, FENCE, {"frame": 5, "autocontinue": False}, None),
    (PX4, JUMP, MISSION, {"param1": 3.0}, None),
    # MAVLink's own: float32 params and z, 1e-7 degrees; the frame of commands without a
    # position is not compared.
    (GENERIC, WAYPOINT, MISSION, {"frame": 5}, None),
    (GENERIC, SPEED, MISSION, {"frame": 0}, None),
    (GENERIC, WAYPOINT, MISSION, {"altitude_m": CM_1089_57}, "altitude_m 1089.58 != 1089.57"),
    (GENERIC, WAYPOINT, MISSION, {"param2": 37.0}, "item 1: param2 37.5 != 37"),
    (GENERIC, CIRCLE, FENCE, {"autocontinue": False}, "item 0: autocontinue 1 != 0"),
]  # fmt: skip


@pytest.mark.parametrize(("rules", "item", "mission_type", "changes", "verdict"), KEPT)
def test_verify_compares_by_what_each_firmware_keeps(
    rules: VerifyRules,
    item: MissionItem,
    mission_type: int,
    changes: dict[str, Any],
    verdict: str | None,
) -> None:
    got = replace(over_the_wire(item), **changes)
    found = compare_items([item], [got], rules, mission_type=mission_type)
    if verdict is None:
        assert found == []
    else:
        assert len(found) == 1 and verdict in found[0], found


def test_the_rules_come_from_the_heartbeat() -> None:
    plane = verify_rules(autopilot=MavAutopilot.ARDUPILOTMEGA, mav_type=1, numbering=Firmware.PX4)
    assert isinstance(plane, ArduPilotRules) and plane.fixed_wing and not plane.home_at_0
    copter = verify_rules(
        autopilot=MavAutopilot.ARDUPILOTMEGA, mav_type=2, numbering=Firmware.ARDUPILOT
    )
    assert isinstance(copter, ArduPilotRules) and not copter.fixed_wing and copter.home_at_0
    assert isinstance(
        verify_rules(autopilot=MavAutopilot.PX4, mav_type=1, numbering=Firmware.PX4), Px4Rules
    )
    generic = verify_rules(autopilot=MavAutopilot.GENERIC, mav_type=0, numbering=Firmware.ARDUPILOT)
    assert type(generic) is VerifyRules and generic.home_at_0  # MAVSDK's heartbeat
    unknown = verify_rules(autopilot=None, mav_type=None, numbering=Firmware.PX4)
    assert type(unknown) is VerifyRules and not unknown.home_at_0


def test_mav_states_are_pymavlinks() -> None:
    from pymavlink.dialects.v20 import ardupilotmega

    for member in MavState:
        assert member.value == getattr(ardupilotmega, f"MAV_STATE_{member.name}")


@given(st.floats(-20_000.0, 20_000.0))
def test_an_altitude_goes_out_so_that_ardupilot_keeps_its_nearest_centimetre(z: float) -> None:
    sent = ardupilot_altitude(z)
    assert float(np.float32(sent)) == sent  # a float32, sent exactly
    nearest = math.floor(abs(z) * 100 + 0.5) * (1 if z >= 0 else -1)
    assert int(np.float32(sent) * np.float32(100.0)) == nearest  # AP_Mission's truncation
    assert math.trunc(sent * 100.0) == nearest  # and a vehicle's that multiplies in double
    assert abs(sent - z) <= 0.005 + 4 * float(np.spacing(np.float32(abs(z))))


def test_reuploading_what_arduplane_returns_loses_centimetres_unless_sent_for_it() -> None:
    # As a ground station that sends altitudes as they are: a download/upload cycle may
    # lose a centimetre, since ArduPilot truncates z * 100.0f and 1089.57 as a float32
    # (1089.5699...) times 100 is 108956.99... (a third of altitudes near 1000 m do).
    naive = WAYPOINT
    kept = []
    for _ in range(4):
        naive = ARDUPLANE.stored(over_the_wire(naive), MISSION)
        kept.append(round(naive.altitude_m * 100))
    assert kept == [108957, 108956, 108955, 108954]  # a centimetre lost every cycle
    # Sent for ArduPilot (its nearest centimetre, landing there): the first cycle keeps the
    # nearest centimetre and every later one keeps it.
    ours = WAYPOINT
    kept = []
    for _ in range(4):
        ours = ARDUPLANE.as_downloaded(
            ARDUPLANE.stored(over_the_wire(ARDUPLANE.to_send(ours, MISSION)), MISSION), MISSION
        )
        kept.append(ours.altitude_m)
    assert kept == [1089.58] * 4


def test_a_download_writes_what_arduplane_holds() -> None:
    held = ARDUPLANE.stored(over_the_wire(ARDUPLANE.to_send(WAYPOINT, MISSION)), MISSION)
    assert held.altitude_m != 1089.58  # the float32 that carried it
    assert ARDUPLANE.as_downloaded(held, MISSION).altitude_m == 1089.58
    speed = ARDUPLANE.stored(over_the_wire(SPEED), MISSION)
    assert speed.frame == MavFrame.GLOBAL  # ArduPilot's frame 0 for "no position"...
    assert ARDUPLANE.as_downloaded(speed, MISSION).frame == MavFrame.MISSION  # ...as planned


# ---------------------------------------------------------------------------------------
# MAVSDK as the autopilot.


@pytest.fixture
def autopilot() -> Iterator[MavsdkAutopilot]:
    with MavsdkAutopilot(timeout_s=MAVSDK_TIMEOUT_S) as peer:
        yield peer


@pytest.mark.slow
def test_mavsdk_receives_exactly_the_paper_mission(autopilot: MavsdkAutopilot) -> None:
    mission = paper_mission()
    with MavlinkLink(autopilot.url) as link:
        link.wait_heartbeat(5.0)
        report = upload_mission(link, mission, timing=FAST)
    assert report.verified
    assert report.fence == "verified"
    [(result, kind, received), (fence_result, fence_kind, fence)] = autopilot.wait_uploads(2)
    assert (result, kind, fence_result, fence_kind) == ("SUCCESS", 0, "SUCCESS", 1)
    assert [f.param1 for f in fence] == [c.radius_m for c in mission.fence_circles]
    assert len(received) == len(mission.items) == 20
    for sent, got in zip(mission.items, received, strict=True):
        assert over_the_wire(sent) == got  # MAVSDK's own decoding of our MISSION_ITEM_INT
        assert sent.same_as(got)


@pytest.mark.slow
def test_download_writes_a_file_that_reads_back_identically(
    autopilot: MavsdkAutopilot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import read_mission, write_mission

    mission = paper_mission()
    source = write_mission(mission, tmp_path / "paper.plan")
    assert uavplan(monkeypatch, "upload", str(source), "--connect", autopilot.url,
                   *FAST_FLAGS) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "uploaded 20 mission items, verified" in out
    # What the vehicle holds is the mission as MISSION_ITEM_INT carries it.
    held = replace(
        mission,
        items=tuple(over_the_wire(item) for item in mission.items),
        fence_circles=fence_circles(
            [over_the_wire(item) for item in fence_items(mission.fence_circles)]
        ),
    )
    for name in ("down.plan", "down.waypoints"):
        target = tmp_path / name
        assert uavplan(monkeypatch, "download", "--connect", autopilot.url, "--out",
                       str(target), *FAST_FLAGS) == 0  # fmt: skip
        assert "wrote 20 mission items" in capsys.readouterr().out
        back = read_mission(target)
        if name.endswith(".plan"):
            assert back.items == held.items
            assert back.fence_circles == held.fence_circles
        else:  # QGC WPL 110 keeps 6 decimals of altitude: well inside 1 cm
            assert all(a.same_as(b) for a, b in zip(held.items, back.items, strict=True))
    # `uavplan inspect` prints the same table for the download as for the held mission.
    expected = write_mission(held, tmp_path / "held.plan")
    assert uavplan(monkeypatch, "inspect", str(expected)) == 0
    before = capsys.readouterr().out
    assert uavplan(monkeypatch, "inspect", str(tmp_path / "down.plan")) == 0
    after = capsys.readouterr().out
    assert _table(before) == _table(after) and len(_table(after)) >= 20


def _table(text: str) -> list[str]:
    # The table rows, without the header line that names the file.
    return [line for line in text.splitlines() if line[:1].isdigit()]


@pytest.mark.slow
def test_px4_numbering_and_clear(
    autopilot: MavsdkAutopilot, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    mission = paper_mission(firmware=Firmware.PX4)
    assert len(mission.items) == 19  # no home item
    with MavlinkLink(autopilot.url) as link:
        link.wait_heartbeat(5.0)
        upload_mission(link, mission, timing=FAST)
        back = download_mission(link, firmware=Firmware.PX4, timing=FAST)
        assert [i.command for i in back.items] == [i.command for i in mission.items]
    assert uavplan(monkeypatch, "clear", "--connect", autopilot.url, *FAST_FLAGS) == 0
    assert "clearing its mission, geofence, rally points" in capsys.readouterr().out
    with MavlinkLink(autopilot.url) as link:
        link.wait_heartbeat(5.0)
        assert download_items(link, timing=FAST) == ()
        assert download_items(link, mission_type=MissionType.FENCE, timing=FAST) == ()


@pytest.mark.slow
def test_target_system_picks_the_vehicle(autopilot: MavsdkAutopilot) -> None:
    with MavlinkLink(autopilot.url) as link:
        assert link.wait_heartbeat(5.0, system_id=1).system_id == 1
        with pytest.raises(NoHeartbeat, match="no heartbeat from system 42"):
            link.wait_heartbeat(1.5, system_id=42)


# ---------------------------------------------------------------------------------------
# Loss.


@pytest.mark.slow
def test_fifty_uploads_through_twenty_percent_loss_each_way_all_verify() -> None:
    # The mission alone (the geofence path is covered above), 50 times over one link.
    mission = replace(paper_mission(), fence_circles=())
    # Per attempt, about one upload in five loses its final MISSION_ACK (vehicles do not
    # resend it), and MAVSDK abandons about one transfer in eight after five tries at an
    # item: restarts are the protocol's only remedy, so this link is given more of them
    # than the default (the most one upload needed in trial runs was 7).
    lossy = Timing(timeout_s=0.1, item_timeout_s=0.03, retries=5, attempts=20)
    attempts: list[int] = []
    with (
        MavsdkAutopilot(timeout_s=0.03) as autopilot,
        LossyRelay(autopilot.port, seed=20240611, drop=0.2, duplicate=0.05, reorder=0.05) as relay,
        MavlinkLink(relay.url) as link,
    ):
        link.wait_heartbeat(5.0)
        for _ in range(50):
            report = upload_mission(link, mission, timing=lossy)
            assert report.verified
            attempts.append(report.attempts)
        result, kind, last = autopilot.uploads[-1]
        assert (result, kind) == ("SUCCESS", 0)
        assert [over_the_wire(a) for a in mission.items] == list(last)
        for direction in (relay.up.stats, relay.down.stats):
            total = direction.forwarded - direction.duplicated + direction.dropped
            assert 0.15 < direction.dropped / total < 0.25
            assert direction.duplicated > 0 and direction.reordered > 0
    print(f"50 uploads: {sum(attempts)} attempts, at most {max(attempts)} for one; "
          f"relay up {relay.up.stats}, down {relay.down.stats}")  # fmt: skip


@pytest.mark.slow
def test_total_loss_before_the_heartbeat_fails_with_exit_1(
    autopilot: MavsdkAutopilot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    with LossyRelay(autopilot.port, seed=1, drop=1.0) as relay:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", relay.url,
                       "--timeout", "0.1", "--retries", "2")  # fmt: skip
    captured = capsys.readouterr()
    assert code == 1
    assert captured.out == ""
    assert "no heartbeat from a vehicle" in captured.err and "within 3 s" in captured.err
    assert autopilot.uploads == []


# ---------------------------------------------------------------------------------------
# MAVSDK's URL spellings, .tlog files and log lines, with real peers.


@pytest.mark.slow
def test_mavsdk_spellings_reach_mavsdk_either_way(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    # The vehicle sends to the port (as PX4 SITL sends to 14540) and we listen on it.
    with MavsdkAutopilot(timeout_s=MAVSDK_TIMEOUT_S, sends=True) as autopilot:
        assert autopilot.url.startswith("udp://:")
        code = uavplan(monkeypatch, "upload", str(source), "--connect", autopilot.url,
                       *FAST_FLAGS)  # fmt: skip
        assert code == 0, capsys.readouterr().err
        assert "uploaded 20 mission items, verified" in capsys.readouterr().out
        assert autopilot.wait_uploads(1)[0][:2] == ("SUCCESS", 0)
    # The vehicle listens and we send first, spelled as MAVSDK spells it.
    with (
        MavsdkAutopilot(timeout_s=MAVSDK_TIMEOUT_S) as autopilot,
        MavlinkLink(f"udpout://127.0.0.1:{autopilot.port}") as link,
    ):
        assert link.wait_heartbeat(5.0).system_id == 1
        assert upload_mission(link, paper_mission(), timing=FAST).verified


def _tlog_records(data: bytes) -> list[tuple[int, bytes]]:
    """(timestamp µs, message bytes) of each record, walking MAVLink 2 framing on our own:
    a reader that fails on a record cut short or on bytes between records."""
    records, at = [], 0
    while at < len(data):
        assert at + 8 + 10 <= len(data), f"a record cut short at byte {at}"
        stamp = int.from_bytes(data[at : at + 8], "big")
        frame = data[at + 8 :]
        assert frame[0] == 0xFD, f"not a MAVLink 2 frame at byte {at + 8}"
        signed = frame[2] & 0x01  # MAVLINK_IFLAG_SIGNED
        length = 10 + frame[1] + 2 + (13 if signed else 0)
        assert len(frame) >= length, f"a message cut short at byte {at + 8}"
        records.append((stamp, bytes(frame[:length])))
        at += 8 + length
    return records


def _read_tlog(path: Path) -> list[Any]:
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path))
    messages = []
    while (msg := log.recv_match(blocking=False)) is not None:
        messages.append(msg)
    log.close()
    return messages


@pytest.mark.slow
def test_an_upload_leaves_a_tlog_that_pymavlink_reads(
    autopilot: MavsdkAutopilot,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    tlog = tmp_path / "session.tlog"
    started_us = time.time_ns() // 1000
    code = uavplan(monkeypatch, "upload", str(source), "--connect", autopilot.url,
                   "--tlog", str(tlog), *FAST_FLAGS)  # fmt: skip
    ended_us = time.time_ns() // 1000
    assert code == 0, capsys.readouterr().err
    messages = _read_tlog(tlog)
    sent = [m for m in messages if m.get_srcSystem() == 255]
    received = [m for m in messages if m.get_srcSystem() == 1]
    counts = [m for m in sent if m.get_type() == "MISSION_COUNT"]
    assert [(m.count, m.mission_type, m.target_system) for m in counts] == [(20, 0, 1), (6, 1, 1)]
    acks = [m for m in received if m.get_type() == "MISSION_ACK"]
    assert [(m.type, m.mission_type, m.target_system) for m in acks] == [(0, 0, 255), (0, 1, 255)]
    # Both directions, whole: our heartbeats, every item sent, the read-back received.
    assert any(m.get_type() == "HEARTBEAT" for m in sent)
    assert any(m.get_type() == "HEARTBEAT" for m in received)
    items = [m for m in sent if m.get_type() == "MISSION_ITEM_INT" and m.mission_type == 0]
    assert {m.seq for m in items} == set(range(20))
    assert len([m for m in received if m.get_type() == "MISSION_ITEM_INT"]) >= 20 + 6
    # Timestamps: microseconds since the epoch, within the session, in order.
    records = _tlog_records(tlog.read_bytes())
    assert len(records) == len(messages)
    stamps = [stamp for stamp, _ in records]
    assert started_us <= stamps[0] and stamps[-1] <= ended_us and stamps == sorted(stamps)
    assert all(abs(m._timestamp * 1e6 - t) < 2 for m, t in zip(messages, stamps, strict=True))


@pytest.mark.slow
def test_a_refused_upload_still_leaves_a_whole_tlog(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    tlog = tmp_path / "refused.tlog"
    with PymavlinkVehicle(refuse={MissionType.MISSION: MissionResult.NO_SPACE}) as vehicle:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url,
                       "--tlog", str(tlog), *FAST_FLAGS)  # fmt: skip
    assert code == 1 and "MAV_MISSION_NO_SPACE" in capsys.readouterr().err
    _tlog_records(tlog.read_bytes())  # whole records, nothing after the last
    kinds = [(m.get_type(), m.get_srcSystem()) for m in _read_tlog(tlog)]
    assert ("MISSION_COUNT", 255) in kinds
    acks = [m for m in _read_tlog(tlog) if m.get_type() == "MISSION_ACK"]
    assert [m.type for m in acks] == [MissionResult.NO_SPACE]


def test_a_tlog_that_cannot_be_written_ends_the_log_not_the_session(tmp_path: Path) -> None:
    # A full disk for real (a device like /dev/full is no longer a tlog uavplan writes).
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4k", "tmpfs", str(disk)],
                             capture_output=True, check=False)  # fmt: skip
    if mounted.returncode != 0:
        pytest.skip("needs to mount a small tmpfs (root)")
    try:
        with open(disk / "filler", "wb", buffering=0) as filler, contextlib.suppress(OSError):
            while True:
                filler.write(bytes(4096))
        tlog = Tlog(disk / "x.tlog")  # every write fails with ENOSPC
        tlog.write(b"\xfd" + bytes(11))
        tlog.write(b"\xfd" + bytes(11))  # later messages are dropped, not raised
        assert tlog.records == 0
        assert tlog.error is not None and "the log stops at record 0" in tlog.error
        tlog.close()
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def test_a_tlog_that_cannot_be_opened_is_bad_input(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    url = f"udpout:127.0.0.1:{free_udp_port()}"
    missing = tmp_path / "no such folder" / "x.tlog"
    assert uavplan(monkeypatch, "upload", str(source), "--connect", url,
                   "--tlog", str(missing)) == 2  # fmt: skip
    assert f"{missing}: --tlog: cannot write: No such file or directory" in capsys.readouterr().err
    assert uavplan(monkeypatch, "upload", str(source), "--connect", url,
                   "--tlog", str(source)) == 2  # fmt: skip
    assert "--tlog: expected a file other than the mission's" in capsys.readouterr().err
    assert source.read_text().startswith("{")  # not truncated


@pytest.mark.slow
def test_the_phases_are_logged_at_info_and_the_messages_at_debug(
    autopilot: MavsdkAutopilot, caplog: pytest.LogCaptureFixture
) -> None:
    mission = replace(paper_mission(), fence_circles=())
    with (
        caplog.at_level(logging.DEBUG, logger="mission_planner"),
        MavlinkLink(autopilot.url) as link,
    ):
        link.wait_heartbeat(5.0)
        upload_mission(link, mission, timing=FAST)
    info = [r.getMessage() for r in caplog.records if r.levelno == logging.INFO]
    debug = [r.getMessage() for r in caplog.records if r.levelno == logging.DEBUG]
    assert info[0].startswith("waiting up to 5 s for a heartbeat from a vehicle on udpout:")
    assert info[1:5] == [
        "heartbeat from system 1 component 1 (GENERIC, GENERIC)",
        "uploading 20 mission items",
        "the vehicle accepted the mission (20 items)",
        "verifying the mission: reading it back",
    ]
    assert "verified the mission: 20 items match" in info
    assert any(line.startswith("sent MISSION_COUNT {") for line in debug)
    assert any(line.startswith("received MISSION_ACK {") for line in debug)
    assert {r.name for r in caplog.records} == {
        "mission_planner.link.mavlink",
        "mission_planner.link.protocol",
        "mission_planner.link.transfer",
    }


# ---------------------------------------------------------------------------------------
# Our pymavlink vehicle: error ACKs and signing.


@pytest.mark.slow
def test_an_error_ack_is_named_and_exits_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.waypoints")
    with PymavlinkVehicle(refuse={MissionType.MISSION: MissionResult.NO_SPACE}) as vehicle:
        with MavlinkLink(vehicle.url) as link:
            link.wait_heartbeat(5.0)
            with pytest.raises(MissionRefused) as caught:
                upload_mission(link, paper_mission(), timing=FAST)
        assert caught.value.result_name == "MAV_MISSION_NO_SPACE"
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url, *FAST_FLAGS)
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    assert "MAV_MISSION_NO_SPACE" in captured.err and "refused the mission upload" in captured.err
    assert vehicle.server.lists[MissionType.MISSION] == ()


@pytest.mark.slow
def test_a_vehicle_without_geofence_support_still_takes_the_mission() -> None:
    with (
        PymavlinkVehicle(refuse={MissionType.FENCE: 3}) as vehicle,
        MavlinkLink(vehicle.url) as link,
    ):
        link.wait_heartbeat(5.0)
        report = upload_mission(link, paper_mission(), timing=FAST)
    assert report.verified and "MAV_MISSION_UNSUPPORTED" in report.fence
    assert len(vehicle.server.lists[MissionType.MISSION]) == 20


@pytest.mark.slow
def test_a_refused_geofence_fails_but_says_the_mission_is_on_board() -> None:
    with (
        PymavlinkVehicle(refuse={MissionType.FENCE: MissionResult.NO_SPACE}) as vehicle,
        MavlinkLink(vehicle.url) as link,
    ):
        link.wait_heartbeat(5.0)
        with pytest.raises(TransferError) as caught:
            upload_mission(link, paper_mission(), timing=FAST)
    assert str(caught.value).startswith(
        "the mission was uploaded and verified, but the geofence was not: vehicle refused "
        "the geofence upload: MAV_MISSION_NO_SPACE ("
    )
    assert exit_code(caught.value) == 1
    assert len(vehicle.server.lists[MissionType.MISSION]) == 20


@pytest.mark.slow
def test_the_deprecated_mission_request_is_answered() -> None:
    server = MissionServer(timing=Timing(item_timeout_s=0.1), legacy_requests=True)
    with PymavlinkVehicle(server=server) as vehicle, MavlinkLink(vehicle.url) as link:
        link.wait_heartbeat(5.0)
        report = upload_mission(link, paper_mission(), timing=FAST)
    assert report.verified
    sent = paper_mission().items
    assert [over_the_wire(i) for i in sent] == list(vehicle.server.lists[MissionType.MISSION])


@pytest.mark.slow
def test_signed_upload_to_a_vehicle_that_checks_signatures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    with PymavlinkVehicle(signing_key=signing_key("uavplan test key")) as vehicle:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url,
                       "--signing-key", "uavplan test key", *FAST_FLAGS)  # fmt: skip
        assert code == 0, capsys.readouterr().err
        assert "verified" in capsys.readouterr().out
        assert len(vehicle.server.lists[MissionType.MISSION]) == 20
        assert vehicle.link.stats.bad_signature == 0

        # Unsigned: the vehicle drops every message of ours, so nothing is acknowledged.
        vehicle.server.lists[MissionType.MISSION] = ()
        with MavlinkLink(vehicle.url) as link:
            link.wait_heartbeat(5.0)  # its signed heartbeats still parse here
            with pytest.raises(TransferTimeout, match="did not answer MISSION_COUNT"):
                upload_mission(link, paper_mission(), timing=Timing(timeout_s=0.1, attempts=1))
        assert vehicle.link.stats.bad_signature > 0
        assert vehicle.server.lists[MissionType.MISSION] == ()

        # Wrong key: its heartbeats fail our check, and the message says so.
        with (
            MavlinkLink(vehicle.url, signing_key=signing_key("wrong")) as link,
            pytest.raises(NoHeartbeat, match="check --signing-key"),
        ):
            link.wait_heartbeat(1.5)


@pytest.mark.slow
def test_a_vehicle_that_acknowledges_a_partial_upload_is_caught() -> None:
    class Hasty(MissionServer):
        """Acknowledges after the first item: the 'half-uploaded mission' failure."""

        def _handle(self, message, now):  # type: ignore[no-untyped-def]
            replies = super()._handle(message, now)
            if self._incoming is not None and self._incoming.items:
                self._incoming = None
                return [MissionAck(result=0)]
            return replies

    with PymavlinkVehicle(server=Hasty()) as vehicle, MavlinkLink(vehicle.url) as link:
        link.wait_heartbeat(5.0)
        with pytest.raises(ProtocolViolation, match="only 1 of 20 items"):
            upload_mission(link, paper_mission(), timing=FAST)
    assert vehicle.server.uploads_completed == 0


def test_errors_are_link_errors_with_exit_1() -> None:
    for kind in (TransferError, TransferTimeout, MissionRefused, VerifyMismatch, NoHeartbeat):
        assert issubclass(kind, errors.LinkError) and EXIT_CODES[errors.LinkError] == 1


# ---------------------------------------------------------------------------------------
# An ArduPlane-like vehicle: what it keeps, and its start.

VEHICLE_HOME = HomePosition(latitude_deg=47.3970001, longitude_deg=8.5450002, altitude_m=488.31)
FAST_WAIT = replace(FAST, ready_wait_s=10.0)
ARDUPLANE_NUMBERED = ArduPilotRules(home_at_0=True, fixed_wing=True)


def arduplane(**options: Any) -> PymavlinkVehicle:
    """Our vehicle keeping lists as ArduPlane does, with its own home at seq 0."""
    server = options.pop("server", None) or ArduPlaneServer(home=home_item(VEHICLE_HOME))
    return PymavlinkVehicle(server=server, **options)


def awkward_mission() -> Mission:
    """The paper mission with the issue's altitude, one ArduPilot loses a centimetre of
    on every re-upload when sent as it is."""
    items = list(paper_mission().items)
    items[8] = replace(items[8], altitude_m=1089.57995)
    return replace(paper_mission(), items=tuple(items))


@pytest.mark.slow
def test_the_paper_mission_verifies_against_an_arduplane(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(awkward_mission(), tmp_path / "paper.plan")
    with arduplane() as vehicle:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url, *FAST_FLAGS)
        captured = capsys.readouterr()
        assert code == 0, captured.err
        assert "uploaded 20 mission items, verified; geofence verified" in captured.out
        held = vehicle.server.lists[MissionType.MISSION]
        fence = vehicle.server.lists[MissionType.FENCE]
    # It holds what ArduPlane keeps, not what was sent: and verify passed.
    assert held[0].latitude_deg == VEHICLE_HOME.latitude_deg  # its own home
    assert held[2].frame == MavFrame.GLOBAL  # DO_CHANGE_SPEED, sent in MAV_FRAME_MISSION
    assert [item.param2 for item in held[3:6]] == [37.0, 38.0, 39.0]  # sent 37.5, 38.5, ...
    assert round(held[8].altitude_m * 100) == 108958  # 1089.57995: its nearest centimetre
    assert {(f.autocontinue, f.frame, f.altitude_m) for f in fence} == {(False, 0, 0.0)}


class _Corrupting(ArduPlaneServer):
    """An ArduPlane that holds something else than it was sent: `change` edits the list."""

    def __init__(self, change: Any) -> None:
        super().__init__(home=home_item(VEHICLE_HOME))
        self.change = change

    def _handle(self, message: Any, now: float) -> list[Any]:
        before = self.uploads_completed
        replies = super()._handle(message, now)
        if self.uploads_completed != before and message.mission_type == MissionType.MISSION:
            held = list(self.lists[MissionType.MISSION])
            self.lists[MissionType.MISSION] = tuple(self.change(held))
        return replies


def _edit(index: int, **fields: Any) -> Any:
    def change(held: list[MissionItem]) -> list[MissionItem]:
        held[index] = replace(held[index], **fields)
        return held

    return change


# (what the vehicle holds instead, the difference verify names)
DIFFERENCES = [
    pytest.param(_edit(5, latitude_deg=47.40001), "item 5: latitude_deg 47.", id="moved-waypoint"),
    pytest.param(lambda held: held[:-1], "the vehicle holds 19 mission items, 20 were uploaded",
                 id="missing-item"),
    pytest.param(_edit(19, command=21), "item 19: command NAV_RETURN_TO_LAUNCH != NAV_LAND",
                 id="changed-command"),
    pytest.param(_edit(4, param2=41.0), "item 4: param2 38.5 != 41 (ArduPilot keeps 38",
                 id="changed-param"),
    pytest.param(_edit(8, altitude_m=1089.57), "item 8: altitude_m 1089.58 != 1089.57",
                 id="a-centimetre-lower"),
    pytest.param(_edit(1, frame=0), "item 1: frame GLOBAL_RELATIVE_ALT != GLOBAL", id="frame"),
]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize(("change", "named"), DIFFERENCES)
def test_a_real_difference_still_fails_verify_naming_item_and_field(
    change: Any, named: str
) -> None:
    mission = awkward_mission()
    with arduplane(server=_Corrupting(change)) as vehicle, MavlinkLink(vehicle.url) as link:
        link.wait_heartbeat(5.0)
        with pytest.raises(VerifyMismatch) as caught:
            upload_mission(
                link, mission, timing=replace(FAST, attempts=1), rules=ARDUPLANE_NUMBERED
            )
    assert exit_code(caught.value) == 1
    assert len(caught.value.differences) == 1, caught.value.differences
    assert named in caught.value.differences[0], caught.value.differences


@pytest.mark.slow
def test_a_mismatch_through_uavplan_upload_is_exit_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(awkward_mission(), tmp_path / "paper.plan")
    with arduplane(server=_Corrupting(_edit(5, latitude_deg=47.40001))) as vehicle:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url,
                       "--attempts", "1", *FAST_FLAGS)  # fmt: skip
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    assert "verify failed: the mission read back from the vehicle differs" in captured.err
    assert "item 5: latitude_deg 47.4" in captured.err


@pytest.mark.slow
def test_download_upload_cycles_converge_on_a_vehicle_that_truncates(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import read_mission, write_mission

    planned = awkward_mission()
    source = write_mission(planned, tmp_path / "planned.plan")
    downloads: list[str] = []
    with arduplane() as vehicle:
        for cycle in range(1, 5):
            code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url,
                           *FAST_FLAGS)  # fmt: skip
            captured = capsys.readouterr()
            assert code == 0, f"cycle {cycle}: {captured.err}"
            assert "verified; geofence verified" in captured.out
            source = tmp_path / f"cycle{cycle}.plan"
            code = uavplan(monkeypatch, "download", "--connect", vehicle.url, "--out",
                           str(source), *FAST_FLAGS)  # fmt: skip
            assert code == 0, capsys.readouterr().err
            downloads.append(source.read_text())
    # From the second cycle on nothing changes: the files are the same, byte for byte.
    assert downloads[1:] == downloads[:1] * 3
    back = read_mission(tmp_path / "cycle1.plan")
    for mine, held in zip(planned.items[1:], back.items[1:], strict=True):
        assert held.command == mine.command and held.frame in (mine.frame, MavFrame.GLOBAL)
        if mine.is_global:  # its nearest centimetre, written as such
            assert held.altitude_m == round(mine.altitude_m * 100) / 100
            assert (held.latitude_deg, held.longitude_deg) == (
                over_the_wire(mine).latitude_deg,
                over_the_wire(mine).longitude_deg,
            )
    assert back.items[2].frame == MavFrame.MISSION  # DO_CHANGE_SPEED, as planned
    sent_fence = [over_the_wire(item) for item in fence_items(planned.fence_circles)]
    assert back.fence_circles == fence_circles(sent_fence)


@pytest.mark.slow
@pytest.mark.parametrize("state", [MavState.BOOT, MavState.CALIBRATING])
def test_an_upload_while_the_vehicle_starts_waits_until_it_is_up(
    state: MavState,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(awkward_mission(), tmp_path / "paper.plan")
    with arduplane(boot_s=1.5, boot_state=state) as vehicle:
        code = uavplan(monkeypatch, "-v", "upload", str(source), "--connect", vehicle.url,
                       "--wait", "10", *FAST_FLAGS)  # fmt: skip
        captured = capsys.readouterr()
        assert code == 0, captured.err
        assert "verified; geofence verified" in captured.out
        # Nothing went out before its heartbeat said STANDBY: nothing was refused.
        assert vehicle.server.refused_while_starting == 0  # type: ignore[attr-defined]
    assert (
        f"the vehicle is starting up (its heartbeat says {state.name}): waiting up to 10 s for it"
        in captured.err
    )
    assert "the vehicle is up (its heartbeat says STANDBY) after" in captured.err


@pytest.mark.slow
def test_an_upload_sent_while_the_vehicle_boots_is_retried_once_it_is_up() -> None:
    # Sent at once, without the wait connected() makes: NO_SPACE while its heartbeat says
    # BOOT is "not ready yet", and the same attempt goes on once it says STANDBY.
    with arduplane(boot_s=1.5) as vehicle, MavlinkLink(vehicle.url) as link:
        assert link.wait_heartbeat(5.0).starting
        readiness = VehicleReadiness(FAST_WAIT)
        readiness.bind(link)
        report = upload_mission(
            link, awkward_mission(), timing=FAST, rules=ARDUPLANE_NUMBERED, readiness=readiness
        )
        assert vehicle.server.refused_while_starting >= 1  # type: ignore[attr-defined]
    assert report.verified and report.attempts == 1 and report.fence == "verified"


@pytest.mark.slow
def test_refusals_just_after_the_vehicle_says_it_is_up_are_still_its_start() -> None:
    # Its heartbeat says STANDBY 1.5 s before its mission storage is there.
    with arduplane(boot_s=2.5, storage_lag_s=1.5) as vehicle, MavlinkLink(vehicle.url) as link:
        assert link.wait_heartbeat(5.0).starting
        readiness = VehicleReadiness(FAST_WAIT)
        readiness.bind(link)
        readiness.wait_until_ready()  # as connected() does
        assert link.peer is not None and not link.peer.starting
        report = upload_mission(
            link, awkward_mission(), timing=FAST, rules=ARDUPLANE_NUMBERED, readiness=readiness
        )
        assert vehicle.server.refused_while_starting >= 1  # type: ignore[attr-defined]
    assert report.verified


@pytest.mark.slow
def test_a_vehicle_that_never_gets_up_fails_with_exit_1_naming_why(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(awkward_mission(), tmp_path / "paper.plan")
    with arduplane(boot_s=math.inf) as vehicle:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url,
                       "--wait", "1.5", *FAST_FLAGS)  # fmt: skip
        captured = capsys.readouterr()
        assert vehicle.server.refused_while_starting == 0  # type: ignore[attr-defined]
    assert code == 1 and captured.out == ""
    assert (
        "the vehicle stayed in BOOT for 1.5 s (its heartbeat's system_status): it is still "
        "starting up; give it longer with --wait"
    ) in captured.err
    # Refusals while it starts are counted in the message.
    with arduplane(boot_s=math.inf) as vehicle, MavlinkLink(vehicle.url) as link:
        link.wait_heartbeat(5.0)
        readiness = VehicleReadiness(replace(FAST, ready_wait_s=4.5))
        readiness.bind(link)
        with pytest.raises(VehicleNotReady) as caught:
            upload_mission(link, awkward_mission(), timing=FAST, readiness=readiness)
    assert exit_code(caught.value) == 1
    assert re.search(  # tried again every 2 s while it said BOOT
        r"refused the upload with MAV_MISSION_NO_SPACE \d times while its heartbeat said "
        r"BOOT, and was still starting up after 4.5 s; give it longer with --wait",
        str(caught.value),
    ), str(caught.value)


def test_wait_takes_seconds(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    parser = cli.build_parser()
    assert parser.parse_args(["upload", "m.plan"]).wait == 30.0
    assert parser.parse_args(["download", "--out", "m.plan", "--wait", "0"]).wait == 0.0
    with pytest.raises(SystemExit) as caught:
        parser.parse_args(["upload", "m.plan", "--wait", "-1"])
    assert caught.value.code == 2
    assert "--wait: expected seconds from 0 to 3600, found '-1'" in capsys.readouterr().err

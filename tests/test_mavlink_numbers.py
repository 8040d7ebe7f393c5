"""The project's own MAVLink enums are pymavlink's numbers under pymavlink's names; the SITL
vehicle advertises what it means to (numbers once typed by hand got these wrong); command
and param names come from pymavlink's metadata."""

from __future__ import annotations

from enum import IntEnum

import pytest
from pymavlink.dialects.v20 import ardupilotmega, common

from flightsim.sitl.vehicle import CAPABILITIES, SENSORS, PlaneMode
from mission_planner.link.mavlink import CommandResult, MissionResult, MissionType
from mission_planner.mission.model import (
    MavAutopilot,
    MavCmd,
    MavFrame,
    MavType,
    command_name,
    frame_name,
    param_labels,
)

# (project enum, pymavlink's constant prefix, its enum table, whether common.xml has it)
ENUMS = [
    (MavFrame, "MAV_FRAME_", "MAV_FRAME", True),
    (MavCmd, "MAV_CMD_", "MAV_CMD", True),
    (MavType, "MAV_TYPE_", "MAV_TYPE", True),
    (MavAutopilot, "MAV_AUTOPILOT_", "MAV_AUTOPILOT", True),
    (MissionType, "MAV_MISSION_TYPE_", "MAV_MISSION_TYPE", True),
    (MissionResult, "MAV_MISSION_", "MAV_MISSION_RESULT", True),
    (CommandResult, "MAV_RESULT_", "MAV_RESULT", True),
    (PlaneMode, "PLANE_MODE_", "PLANE_MODE", False),  # ArduPilot's own dialect
]


@pytest.mark.parametrize(("enum", "prefix", "table", "in_common"), ENUMS)
def test_each_member_is_pymavlinks_constant_of_the_same_name(
    enum: type[IntEnum], prefix: str, table: str, in_common: bool
) -> None:
    for member in enum:
        name = prefix + member.name
        assert member.value == getattr(ardupilotmega, name), name
        assert ardupilotmega.enums[table][member.value].name == name
        if in_common:
            assert member.value == getattr(common, name), name


def test_the_vehicle_advertises_the_capabilities_it_has() -> None:
    named = {
        entry.name
        for bit, entry in ardupilotmega.enums["MAV_PROTOCOL_CAPABILITY"].items()
        if bit & CAPABILITIES and not entry.name.endswith("ENUM_END")
    }
    assert named == {
        "MAV_PROTOCOL_CAPABILITY_MISSION_INT",
        "MAV_PROTOCOL_CAPABILITY_COMMAND_INT",
        "MAV_PROTOCOL_CAPABILITY_MISSION_FENCE",
        "MAV_PROTOCOL_CAPABILITY_MISSION_RALLY",
        "MAV_PROTOCOL_CAPABILITY_MAVLINK2",
    }  # not FTP nor PARAM_ENCODE_BYTEWISE, which the hand-typed 16 | 32 claimed


def test_the_vehicle_reports_the_sensors_it_names() -> None:
    defined = ardupilotmega.enums["MAV_SYS_STATUS_SENSOR"]
    bits = [
        bit for bit in defined if bit & SENSORS == bit and not defined[bit].name.endswith("END")
    ]
    assert sum(bits) == SENSORS  # every bit reported is a sensor MAVLink defines
    assert ardupilotmega.MAV_SYS_STATUS_SENSOR_GPS & SENSORS


# (command, params 1..7 as pymavlink 2.4.50's MAV_CMD metadata names them)
LABELS = [
    (16, ("Hold", "Accept Radius", "Pass Radius", "Yaw", "Latitude", "Longitude", "Altitude")),
    (22, ("Pitch", None, "Flags", "Yaw", "Latitude", "Longitude", "Altitude")),
    (178, ("Speed Type", "Speed", "Throttle", None, None, None, None)),  # "Reserved (default:0)"
    (20, (None,) * 7),  # RETURN_TO_LAUNCH: every param "Empty"
    (5004, ("Radius", None, None, None, "Latitude", "Longitude", None)),  # "Reserved"
    # No label in the metadata: the description's first words stand in.
    (
        18,
        ("Turns", None, "Radius", "Forward moving aircraft…", "Latitude", "Longitude", "Altitude"),
    ),
    (31337, (None,) * 7),  # not a MAVLink command
]


@pytest.mark.parametrize(("command", "labels"), LABELS)
def test_param_labels_come_from_pymavlinks_metadata(
    command: int, labels: tuple[str | None, ...]
) -> None:
    assert param_labels(command) == labels


def test_names_come_from_pymavlinks_enums() -> None:
    assert command_name(MavCmd.NAV_WAYPOINT) == "NAV_WAYPOINT"
    assert (
        command_name(ardupilotmega.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL) == "DO_SET_CAM_TRIGG_INTERVAL"
    )
    assert command_name(31337) == "31337"
    assert frame_name(MavFrame.GLOBAL_TERRAIN_ALT) == "GLOBAL_TERRAIN_ALT"
    assert frame_name(ardupilotmega.MAV_FRAME_BODY_FRD) == "BODY_FRD"
    assert frame_name(200) == "200"

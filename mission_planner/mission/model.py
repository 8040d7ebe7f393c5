"""The project's own MAVLink mission model: items, geofence and the mission that holds them.

Everything outside the pymavlink adapter speaks these types. Numbers follow MAVLink and are
taken from pymavlink's generated dialect (data only: no connection, no global state):
`frame` is a MAV_FRAME, `command` a MAV_CMD; positions are WGS-84 degrees and metres.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from enum import IntEnum

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mission_planner.firmware import Firmware, profile_of


class MavFrame(IntEnum):
    """The MAV_FRAME values a mission uses."""

    GLOBAL = mavlink.MAV_FRAME_GLOBAL  # altitude above mean sea level
    LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
    MISSION = mavlink.MAV_FRAME_MISSION  # not a position: DO_ and CONDITION_ commands
    GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # altitude above home
    LOCAL_ENU = mavlink.MAV_FRAME_LOCAL_ENU
    GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT
    GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    LOCAL_OFFSET_NED = mavlink.MAV_FRAME_LOCAL_OFFSET_NED
    BODY_NED = mavlink.MAV_FRAME_BODY_NED
    BODY_OFFSET_NED = mavlink.MAV_FRAME_BODY_OFFSET_NED
    # Altitude above the terrain under the aircraft.
    GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT
    GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT


class MavCmd(IntEnum):
    """The MAV_CMD values this project writes, checks or answers by name."""

    NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
    NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
    NAV_LOITER_TURNS = mavlink.MAV_CMD_NAV_LOITER_TURNS
    NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
    NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    NAV_LAND = mavlink.MAV_CMD_NAV_LAND
    NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
    NAV_CONTINUE_AND_CHANGE_ALT = mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT
    NAV_LOITER_TO_ALT = mavlink.MAV_CMD_NAV_LOITER_TO_ALT
    NAV_SPLINE_WAYPOINT = mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT
    NAV_VTOL_TAKEOFF = mavlink.MAV_CMD_NAV_VTOL_TAKEOFF
    NAV_VTOL_LAND = mavlink.MAV_CMD_NAV_VTOL_LAND
    NAV_DELAY = mavlink.MAV_CMD_NAV_DELAY
    CONDITION_DELAY = mavlink.MAV_CMD_CONDITION_DELAY
    CONDITION_CHANGE_ALT = mavlink.MAV_CMD_CONDITION_CHANGE_ALT
    CONDITION_DISTANCE = mavlink.MAV_CMD_CONDITION_DISTANCE
    CONDITION_YAW = mavlink.MAV_CMD_CONDITION_YAW
    DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
    DO_JUMP = mavlink.MAV_CMD_DO_JUMP
    DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
    DO_SET_HOME = mavlink.MAV_CMD_DO_SET_HOME
    DO_SET_RELAY = mavlink.MAV_CMD_DO_SET_RELAY
    DO_SET_SERVO = mavlink.MAV_CMD_DO_SET_SERVO
    DO_LAND_START = mavlink.MAV_CMD_DO_LAND_START
    DO_SET_ROI_LOCATION = mavlink.MAV_CMD_DO_SET_ROI_LOCATION
    DO_SET_ROI = mavlink.MAV_CMD_DO_SET_ROI
    DO_DIGICAM_CONTROL = mavlink.MAV_CMD_DO_DIGICAM_CONTROL
    DO_MOUNT_CONTROL = mavlink.MAV_CMD_DO_MOUNT_CONTROL
    DO_SET_CAM_TRIGG_DIST = mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST
    DO_FENCE_ENABLE = mavlink.MAV_CMD_DO_FENCE_ENABLE
    DO_PARACHUTE = mavlink.MAV_CMD_DO_PARACHUTE
    DO_GRIPPER = mavlink.MAV_CMD_DO_GRIPPER
    DO_AUTOTUNE_ENABLE = mavlink.MAV_CMD_DO_AUTOTUNE_ENABLE
    DO_SET_MISSION_CURRENT = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
    MISSION_START = mavlink.MAV_CMD_MISSION_START
    COMPONENT_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    GET_HOME_POSITION = mavlink.MAV_CMD_GET_HOME_POSITION
    SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE
    REQUEST_AUTOPILOT_CAPABILITIES = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
    IMAGE_START_CAPTURE = mavlink.MAV_CMD_IMAGE_START_CAPTURE
    IMAGE_STOP_CAPTURE = mavlink.MAV_CMD_IMAGE_STOP_CAPTURE
    VIDEO_START_CAPTURE = mavlink.MAV_CMD_VIDEO_START_CAPTURE
    VIDEO_STOP_CAPTURE = mavlink.MAV_CMD_VIDEO_STOP_CAPTURE
    DO_VTOL_TRANSITION = mavlink.MAV_CMD_DO_VTOL_TRANSITION
    NAV_FENCE_RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    NAV_FENCE_CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
    NAV_FENCE_CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    NAV_RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT


class MavType(IntEnum):
    """The MAV_TYPE values (HEARTBEAT.type, a .plan's vehicleType) this project names."""

    GENERIC = mavlink.MAV_TYPE_GENERIC
    FIXED_WING = mavlink.MAV_TYPE_FIXED_WING
    GCS = mavlink.MAV_TYPE_GCS


class MavAutopilot(IntEnum):
    """The MAV_AUTOPILOT values (HEARTBEAT.autopilot, a .plan's firmwareType) named here."""

    GENERIC = mavlink.MAV_AUTOPILOT_GENERIC
    ARDUPILOTMEGA = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    INVALID = mavlink.MAV_AUTOPILOT_INVALID  # not an autopilot: a GCS, camera, gimbal
    PX4 = mavlink.MAV_AUTOPILOT_PX4


# Frames whose x, y, z are latitude, longitude and an altitude.
GLOBAL_FRAMES = frozenset(
    {
        MavFrame.GLOBAL,
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_TERRAIN_ALT,
        MavFrame.GLOBAL_INT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        MavFrame.GLOBAL_TERRAIN_ALT_INT,
    }
)


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink.enums[enum].get(value)
    if entry is None or not entry.name.startswith(prefix) or entry.name.endswith("_ENUM_END"):
        return str(value)
    return entry.name.removeprefix(prefix)


def command_name(command: int) -> str:
    """`NAV_WAYPOINT` for 16: MAV_CMD's name without its prefix, from pymavlink's dialect;
    the bare number for a command the dialect does not define."""
    return _enum_name("MAV_CMD", command, "MAV_CMD_")


def frame_name(frame: int) -> str:
    """`GLOBAL_RELATIVE_ALT` for 3; the bare number for a frame MAVLink does not define."""
    return _enum_name("MAV_FRAME", frame, "MAV_FRAME_")


def mav_type_name(mav_type: int) -> str:
    """`FIXED_WING` for 1; the bare number for a type MAVLink does not define."""
    return _enum_name("MAV_TYPE", mav_type, "MAV_TYPE_")


def autopilot_name(autopilot: int) -> str:
    """`ARDUPILOTMEGA` for 3; the bare number for an autopilot MAVLink does not define."""
    return _enum_name("MAV_AUTOPILOT", autopilot, "MAV_AUTOPILOT_")


# A param whose description says it carries nothing (`Empty`, `Reserved (default:0)`).
_UNUSED_PARAM = re.compile(r"^\s*(empty|reserved|unused)\b", re.IGNORECASE)
_LABEL_WORDS = 3


def param_labels(command: int) -> tuple[str | None, ...]:
    """Short names of `command`'s params 1 to 7 from pymavlink's MAV_CMD metadata (its
    `label`, e.g. 'Accept Radius'); None for a param that carries nothing, and seven
    Nones for a command the dialect does not define.

    A param with a description but no label (some of the dialect's older entries) is
    named by the description's first words."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    if entry is None:
        return (None,) * 7
    labels: list[str | None] = []
    for index in range(1, 8):
        label = (entry.label.get(index) or "").strip()
        description = (entry.param.get(index) or "").strip()
        if not label and description and not _UNUSED_PARAM.match(description):
            label = _short(description)
        labels.append(label or None)
    return tuple(labels)


def _short(description: str) -> str:
    text = description.removeprefix("WIP:").strip()
    text = re.split(r"[.(:,;]", text, maxsplit=1)[0].strip()
    words = text.split()
    if len(words) > _LABEL_WORDS:
        return " ".join(words[:_LABEL_WORDS]) + "…"
    return text


def has_position(command: int) -> bool:
    """Whether pymavlink's metadata says `command`'s params 5 to 7 are a position."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return bool(entry is not None and entry.has_location)


@dataclass(frozen=True, kw_only=True)
class MissionItem:
    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    latitude_deg: float = 0.0
    longitude_deg: float = 0.0
    altitude_m: float = 0.0
    autocontinue: bool = True
    current: bool = False

    def __post_init__(self) -> None:
        # Plain ints and floats whatever the caller passed (enum members, numpy scalars),
        # so items compare, hash and serialise the same way from every source.
        for name in ("seq", "frame", "command"):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in ("param1", "param2", "param3", "param4"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("latitude_deg", "longitude_deg", "altitude_m"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "autocontinue", bool(self.autocontinue))
        object.__setattr__(self, "current", bool(self.current))

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    @property
    def is_global(self) -> bool:
        """True when latitude, longitude and altitude are a position (a global frame)."""
        return self.frame in GLOBAL_FRAMES

    def same_as(
        self, other: MissionItem, *, deg_tol: float = 1e-7, alt_tol_m: float = 0.01
    ) -> bool:
        """Equal within the tolerances of a MAVLink round trip (1e-7 deg, 1 cm)."""

        def close(a: float, b: float, tol: float) -> bool:
            if math.isnan(a) or math.isnan(b):
                return math.isnan(a) and math.isnan(b)
            return abs(a - b) <= tol

        return (
            self.seq == other.seq
            and self.frame == other.frame
            and self.command == other.command
            and self.autocontinue == other.autocontinue
            and all(close(a, b, 1e-4) for a, b in zip(self.params, other.params, strict=True))
            and close(self.latitude_deg, other.latitude_deg, deg_tol)
            and close(self.longitude_deg, other.longitude_deg, deg_tol)
            and close(self.altitude_m, other.altitude_m, alt_tol_m)
        )


@dataclass(frozen=True, kw_only=True)
class FenceCircle:
    """A circular geofence (inclusion or exclusion), as QGroundControl writes them."""

    latitude_deg: float
    longitude_deg: float
    radius_m: float
    inclusion: bool = False


@dataclass(frozen=True, kw_only=True)
class FencePolygon:
    """A polygon geofence: its vertices (latitude_deg, longitude_deg), the ring closed
    implicitly; an inclusion fence keeps the vehicle inside, an exclusion one outside."""

    vertices: tuple[tuple[float, float], ...]
    inclusion: bool = False


@dataclass(frozen=True, kw_only=True)
class HomePosition:
    latitude_deg: float
    longitude_deg: float
    altitude_m: float


def home_item(home: HomePosition) -> MissionItem:
    """ArduPilot's seq 0: home as a NAV_WAYPOINT, altitude above mean sea level."""
    return MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL,
        command=MavCmd.NAV_WAYPOINT,
        latitude_deg=home.latitude_deg,
        longitude_deg=home.longitude_deg,
        altitude_m=home.altitude_m,
        current=True,
    )


@dataclass(frozen=True, kw_only=True)
class Mission:
    """Items numbered from 0 in upload order; for ArduPilot, item 0 is the home position."""

    items: tuple[MissionItem, ...]
    planned_home: HomePosition
    firmware: Firmware = Firmware.ARDUPILOT
    vehicle_type: int = int(MavType.FIXED_WING)  # a MAV_TYPE
    fence_circles: tuple[FenceCircle, ...] = field(default_factory=tuple)
    fence_polygons: tuple[FencePolygon, ...] = field(default_factory=tuple)
    rally_points: tuple[HomePosition, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        # Readers turn bad files into MissionFileError before they get here: a failure
        # here is our own bug, so it is a plain ValueError.
        for index, item in enumerate(self.items):
            if item.seq != index:
                raise ValueError(f"item {index} has seq {item.seq}: items must be numbered 0..n-1")
        if profile_of(self.firmware).home_at_0 and not self.items:
            name = profile_of(self.firmware).name
            raise ValueError(f"an {name} mission holds home at seq 0, so it cannot be empty")

    @property
    def mission_items(self) -> tuple[MissionItem, ...]:
        """The items after home (ArduPilot) or all items (PX4), numbered as uploaded."""
        return self.items[1:] if profile_of(self.firmware).home_at_0 else self.items

    def with_firmware(self, firmware: Firmware) -> Mission:
        """The same mission for another flavour: home item added or removed, renumbered."""
        if firmware is self.firmware:
            return self
        body = self.mission_items
        home = (home_item(self.planned_home),) if profile_of(firmware).home_at_0 else ()
        items = (*home, *body)
        # Seq 0 is the current item after an upload either way (MAVSDK and QGC mark it so).
        renumbered = tuple(
            replace(item, seq=index, current=index == 0) for index, item in enumerate(items)
        )
        return replace(self, items=renumbered, firmware=firmware)

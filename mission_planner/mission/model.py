"""The project's own MAVLink mission model: items, geofence and the mission that holds them.

Everything outside the pymavlink adapter speaks these types. Numbers follow MAVLink:
`frame` is a MAV_FRAME, `command` a MAV_CMD; positions are WGS-84 degrees and metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum, StrEnum


class Firmware(StrEnum):
    """ArduPilot keeps home at seq 0 of the mission; PX4 starts the mission at seq 0."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"


class MavFrame(IntEnum):
    """The MAV_FRAME values a mission uses (numbers from the MAVLink common dialect)."""

    GLOBAL = 0  # altitude above mean sea level
    LOCAL_NED = 1
    MISSION = 2  # not a position: DO_ and CONDITION_ commands
    GLOBAL_RELATIVE_ALT = 3  # altitude above home
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    LOCAL_OFFSET_NED = 7
    BODY_NED = 8
    BODY_OFFSET_NED = 9
    GLOBAL_TERRAIN_ALT = 10  # altitude above the terrain under the aircraft
    GLOBAL_TERRAIN_ALT_INT = 11


class MavCmd(IntEnum):
    """The MAV_CMD values this project writes, plus common ones it should name when read."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_CONTINUE_AND_CHANGE_ALT = 30
    NAV_LOITER_TO_ALT = 31
    NAV_SPLINE_WAYPOINT = 82
    NAV_VTOL_TAKEOFF = 84
    NAV_VTOL_LAND = 85
    NAV_DELAY = 93
    CONDITION_DELAY = 112
    CONDITION_CHANGE_ALT = 113
    CONDITION_DISTANCE = 114
    CONDITION_YAW = 115
    DO_SET_MODE = 176
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_SET_RELAY = 181
    DO_SET_SERVO = 183
    DO_LAND_START = 189
    DO_SET_ROI = 201
    DO_DIGICAM_CONTROL = 203
    DO_MOUNT_CONTROL = 205
    DO_SET_CAM_TRIGG_DIST = 206
    DO_FENCE_ENABLE = 207
    DO_PARACHUTE = 208
    DO_GRIPPER = 211
    DO_AUTOTUNE_ENABLE = 212
    DO_SET_ROI_LOCATION = 195
    IMAGE_START_CAPTURE = 2000
    IMAGE_STOP_CAPTURE = 2001
    VIDEO_START_CAPTURE = 2500
    VIDEO_STOP_CAPTURE = 2501
    DO_VTOL_TRANSITION = 3000
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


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


def command_name(command: int) -> str:
    """`NAV_WAYPOINT` for 16; the bare number for a command this module does not list."""
    try:
        return MavCmd(command).name
    except ValueError:
        return str(command)


def frame_name(frame: int) -> str:
    try:
        return MavFrame(frame).name
    except ValueError:
        return str(frame)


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
    vehicle_type: int = 1  # MAV_TYPE_FIXED_WING
    fence_circles: tuple[FenceCircle, ...] = field(default_factory=tuple)
    rally_points: tuple[HomePosition, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        # Readers turn bad files into MissionFileError before they get here: a failure
        # here is our own bug, so it is a plain ValueError.
        for index, item in enumerate(self.items):
            if item.seq != index:
                raise ValueError(f"item {index} has seq {item.seq}: items must be numbered 0..n-1")
        if self.firmware is Firmware.ARDUPILOT and not self.items:
            raise ValueError("an ArduPilot mission holds home at seq 0, so it cannot be empty")

    @property
    def mission_items(self) -> tuple[MissionItem, ...]:
        """The items after home (ArduPilot) or all items (PX4), numbered as uploaded."""
        return self.items[1:] if self.firmware is Firmware.ARDUPILOT else self.items

    def with_firmware(self, firmware: Firmware) -> Mission:
        """The same mission for another flavour: home item added or removed, renumbered."""
        if firmware is self.firmware:
            return self
        body = self.mission_items
        items = (home_item(self.planned_home), *body) if firmware is Firmware.ARDUPILOT else body
        # Seq 0 is the current item after an upload either way (MAVSDK and QGC mark it so).
        renumbered = tuple(
            replace(item, seq=index, current=index == 0) for index, item in enumerate(items)
        )
        return replace(self, items=renumbered, firmware=firmware)

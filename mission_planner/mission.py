"""The project's own MAVLink mission model: items, geofence and the mission that holds them.

Everything outside the pymavlink adapter speaks these types. Numbers follow MAVLink:
`frame` is a MAV_FRAME, `command` a MAV_CMD; positions are WGS-84 degrees and metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum


class Firmware(StrEnum):
    """ArduPilot keeps home at seq 0 of the mission; PX4 starts the mission at seq 0."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"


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

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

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


@dataclass(frozen=True, kw_only=True)
class Mission:
    items: tuple[MissionItem, ...]
    planned_home: HomePosition
    firmware: Firmware = Firmware.ARDUPILOT
    vehicle_type: int = 1  # MAV_TYPE_FIXED_WING
    fence_circles: tuple[FenceCircle, ...] = field(default_factory=tuple)
    rally_points: tuple[HomePosition, ...] = field(default_factory=tuple)

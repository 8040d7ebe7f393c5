"""What a firmware profile answers: the one place the rest of the project asks how ArduPilot
or PX4 behaves, instead of branching on which one it is.

A profile is plain data and pure functions over MAVLink numbers (MAV_CMD, MAV_FRAME,
MAV_MISSION_TYPE as ints), so it sits beneath every stage that uses it.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping

    from mission_planner.firmware.params import ParamKind
    from mission_planner.firmware.storage import Kept


class Firmware(StrEnum):
    """ArduPilot keeps home at seq 0 of the mission; PX4 starts the mission at seq 0."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"


class FirmwareProfile(Protocol):
    """One firmware's rules. Adding a firmware is one module with an object of this shape,
    registered in `mission_planner.firmware`."""

    @property
    def firmware(self) -> Firmware:
        """Which firmware this is (the value files and the command line name it by)."""
        ...

    @property
    def name(self) -> str:
        """How messages name it ("ArduPilot")."""
        ...

    @property
    def autopilot(self) -> int:
        """Its MAV_AUTOPILOT (HEARTBEAT.autopilot, a .plan's firmwareType)."""
        ...

    @property
    def flight_model(self) -> str:
        """The name of the flight model that flies its missions (`simulation.guidance`)."""
        ...

    @property
    def home_at_0(self) -> bool:
        """Whether seq 0 of its mission list is home (then the mission starts at seq 1)."""
        ...

    @property
    def max_acceptance_radius_m(self) -> float:
        """The largest waypoint acceptance radius it stores."""
        ...

    @property
    def own_switch_distance(self) -> bool:
        """Whether it switches waypoints by a distance of its own, whatever the item's
        acceptance radius (PX4's fixed-wing NPFG), so a fillet is flown as points on it."""
        ...

    @property
    def takeoff_toward_item(self) -> bool:
        """Whether its NAV_TAKEOFF climbs along the line towards the item's position
        (PX4), rather than on the heading the aircraft rolled on (ArduPlane)."""
        ...

    @property
    def loiter_alt_reached_m(self) -> float:
        """How near a NAV_LOITER_TO_ALT's altitude counts as reached."""
        ...

    @property
    def loiter_exit_from_tangent(self) -> bool:
        """Whether, leaving a NAV_LOITER_TO_ALT with param4 (xtrack), the next leg starts at
        the circle's tangent point towards the next waypoint (PX4) rather than where the
        aircraft is (ArduPlane)."""
        ...

    def loiter_exit_margin_deg(
        self, center_to_next_m: float, radius_m: float, swept_rad: float
    ) -> float:
        """How far off the bearing to the next waypoint the ground course may be for a
        NAV_LOITER_TO_ALT to end (inf: at once), `swept_rad` flown round the circle since
        its altitude was reached."""
        ...

    def loiter_climb_rate_m_s(self, values: Mapping[str, float]) -> float:
        """The climb rate a NAV_LOITER_TO_ALT is flown at, under parameters `values`."""
        ...

    def loiter_sink_rate_m_s(self, values: Mapping[str, float]) -> float:
        """The sink rate a NAV_LOITER_TO_ALT below the aircraft is flown at."""
        ...

    def loiter_sink_values(self, speed_m_s: float, max_dive_deg: float) -> Mapping[str, float]:
        """The parameters mission.param sets for a mission that descends in a loiter, so
        that it sinks no steeper than `max_dive_deg` at `speed_m_s` (none: left as is)."""
        ...

    def leg_rate_values(
        self, speed_m_s: float, legs: Iterable[tuple[float, float]], turn_radius_min_m: float
    ) -> Mapping[str, float]:
        """The climb and sink rate parameters mission.param sets so that the firmware flies
        `legs` (horizontal length, height change, metres) as planned (none: left as is);
        a NAV_LOITER_TO_ALT is then flown at those rates too."""
        ...

    @property
    def param_kinds(self) -> Mapping[str, ParamKind]:
        """The parameters a mission relies on (mission.param), by key."""
        ...

    @property
    def param_defaults(self) -> Mapping[str, float]:
        """Its defaults of the parameters the flight model and the needs read, by name."""
        ...

    def kept(self, command: int, frame: int, mission_type: int, *, fixed_wing: bool) -> Kept:
        """What it keeps of an item of `command` in `frame` sent in `mission_type`'s list:
        the packer that the verifier, our SITL and the tests' peers all read."""
        ...

"""One profile per firmware: what ArduPilot and PX4 keep of an uploaded item, their
numbering and autopilot ids, so the verifier, the checks, the flight models, our SITL and
the tests' peers ask one place (docs/firmware.md). A low layer: it imports only the
project's shared modules and pymavlink's enum values."""

from __future__ import annotations

from mission_planner.firmware import ardupilot, px4
from mission_planner.firmware.profile import Firmware, FirmwareProfile

# Adding a firmware: its module, and its profile here.
_PROFILES: dict[Firmware, FirmwareProfile] = {
    Firmware.ARDUPILOT: ardupilot.PROFILE,
    Firmware.PX4: px4.PROFILE,
}


def profile_of(firmware: Firmware) -> FirmwareProfile:
    """The profile of `firmware`."""
    return _PROFILES[firmware]


def profile_for_autopilot(autopilot: int | None) -> FirmwareProfile | None:
    """The profile of the firmware whose HEARTBEAT.autopilot is `autopilot`, if we know it."""
    return next((p for p in _PROFILES.values() if p.autopilot == autopilot), None)


__all__ = ["Firmware", "FirmwareProfile", "profile_for_autopilot", "profile_of"]

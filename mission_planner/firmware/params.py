"""How a profile's parameter tables are written: a parameter the firmware has (`ParamSpec`:
name, MAV_PARAM_TYPE, default, unit, source), and one a mission relies on (`ParamKind`:
the names a firmware has given it, newest first, and the scale of each)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as _dialect  # enum values only

Rule = Literal["at_least", "at_most", "at_most_positive", "equal", "has_bits"]


@dataclass(frozen=True, kw_only=True)
class ParamKind:
    """One parameter a mission relies on, as a firmware names it."""

    key: str
    names: tuple[str, ...]  # newest first
    scales: tuple[float, ...]  # the value under names[i] is value * scales[i]
    rule: Rule
    why: str


def kinds(*of: ParamKind) -> dict[str, ParamKind]:
    """A parameter table, by key."""
    return {kind.key: kind for kind in of}


INT8 = int(_dialect.MAV_PARAM_TYPE_INT8)
INT16 = int(_dialect.MAV_PARAM_TYPE_INT16)
INT32 = int(_dialect.MAV_PARAM_TYPE_INT32)
REAL32 = int(_dialect.MAV_PARAM_TYPE_REAL32)


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """One parameter: its name, MAV_PARAM_TYPE, default, unit and where ArduPilot has it."""

    name: str
    type: int
    default: float
    units: str = ""
    source: str = "ArduPlane/Parameters.cpp"


# Why both firmwares need the airspeed limits.
SPEED_WHY = "the mission's DO_CHANGE_SPEED (equivalent airspeed) is ignored outside the limits"

"""What a firmware keeps of an uploaded MISSION_ITEM_INT, field by field: the rules a
profile's packer is written in, and the packer itself (`store`).

A vehicle does not keep MISSION_ITEM_INT as it arrived: each firmware converts it into
records of its own and builds a new message from them when asked. A `Keep` says what one
number becomes (the C conversion of the x86 SITL build: float to integer truncates towards
zero, and to a narrow type keeps the low bits of the 32-bit result), for which values that
conversion is defined, and what else a vehicle of another build may read back. The
ground side's verify accepts those values (within `Keep.ulps`); our SITL and the tests'
peers store `Keep.stored`.

Items here are MISSION_ITEM_INT's fields as a mapping (`frame`, `command`, `param1`..
`param4` and `z` as float32, `x` and `y` the wire's integers, `autocontinue`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as _dialect  # enum values only

Fields = Mapping[str, Any]
# A vehicle's own float arithmetic (x * 0.01f) may move a float32 by an ulp; verify
# allows this many either way unless a rule says otherwise.
F32_ULPS = 2
_INT32 = 2.0**31


def f32(value: float | np.floating[Any]) -> float:
    """`value` through a C float."""
    with np.errstate(over="ignore"):
        return float(np.float32(value))


def c_int(value: float) -> int:
    """float -> int32 as x86's cvttss2si does: truncation, 0x80000000 when out of range."""
    if not math.isfinite(value) or not -_INT32 <= value < _INT32:
        return -(2**31)
    return math.trunc(value)


def cmd(name: str) -> int:
    """MAV_CMD_`name`'s number."""
    return int(getattr(_dialect, f"MAV_CMD_{name}"))


FRAME_GLOBAL = int(_dialect.MAV_FRAME_GLOBAL)
FRAME_MISSION = int(_dialect.MAV_FRAME_MISSION)
FRAME_GLOBAL_INT = int(_dialect.MAV_FRAME_GLOBAL_INT)
FRAME_RELATIVE_ALT = int(_dialect.MAV_FRAME_GLOBAL_RELATIVE_ALT)
FRAME_TERRAIN_ALT = int(_dialect.MAV_FRAME_GLOBAL_TERRAIN_ALT)
# The geofence's shapes in MAVLink's fence list (any firmware's).
FENCE_CIRCLES = (cmd("NAV_FENCE_CIRCLE_INCLUSION"), cmd("NAV_FENCE_CIRCLE_EXCLUSION"))
FENCE_POLYGONS = (
    cmd("NAV_FENCE_POLYGON_VERTEX_INCLUSION"),
    cmd("NAV_FENCE_POLYGON_VERTEX_EXCLUSION"),
)
MISSION = int(_dialect.MAV_MISSION_TYPE_MISSION)
FENCE = int(_dialect.MAV_MISSION_TYPE_FENCE)
RALLY = int(_dialect.MAV_MISSION_TYPE_RALLY)
# The deprecated *_INT frames mean the same as their plain names in MISSION_ITEM_INT, and
# both firmwares answer with the other spelling (ArduPilot the plain, PX4 the _INT one).
_FRAME_ALIAS: dict[int, int] = {
    FRAME_GLOBAL_INT: FRAME_GLOBAL,
    int(_dialect.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT): FRAME_RELATIVE_ALT,
    int(_dialect.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT): FRAME_TERRAIN_ALT,
}


def frame_class(frame: int) -> int:
    """`frame`, an _INT frame spelled as its plain name."""
    return _FRAME_ALIAS.get(frame, frame)


def _no_more(_value: float) -> tuple[float, ...]:
    return ()


def _always(_value: float) -> bool:
    return True


@dataclass(frozen=True)
class Keep:
    """How a firmware keeps one number: `stored(sent)` is what it reads back, defined
    (in C) only where `fits(sent)`; `also(sent)` what another build or version may read
    back instead. `how` says it in a message; `angle` compares modulo 360 within
    `angle_tol_deg`, any other number within `ulps` float32 steps."""

    stored: Callable[[float], float] = float
    fits: Callable[[float], bool] = _always
    also: Callable[[float], tuple[float, ...]] = _no_more
    how: str = ""
    angle: bool = False
    angle_tol_deg: float = 0.0
    ulps: int = F32_ULPS

    def values(self, sent: float) -> tuple[float, ...]:
        """What the vehicle may read back of `sent`; none when it cannot store it."""
        if not self.fits(sent):
            return ()
        first, others = self.stored(sent), self.also(sent)
        return tuple(sorted({first, *others})) if others else (first,)


def integer(bits: int, *, signed: bool) -> Keep:
    """A float param assigned to a C integer of `bits` bits."""
    low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
    mask = 2**bits - 1

    def stored(value: float) -> float:
        raw = c_int(f32(value)) & mask
        return float(raw - (mask + 1) if signed and raw > high else raw)

    def fits(value: float) -> bool:
        return math.isfinite(value) and low <= math.trunc(value) <= high

    return Keep(stored, fits, how=f"a whole number {low}..{high}")


AS_SENT = Keep()
NOT_KEPT = Keep(lambda _v: 0.0, how="not stored: it reads back 0")
U8 = integer(8, signed=False)
I8 = integer(8, signed=True)
U16 = integer(16, signed=False)
I16 = integer(16, signed=True)
ABOVE_0 = Keep(lambda v: 1.0 if v > 0 else 0.0, how="only whether it is above 0 (1 or 0)")
# An int32 x or y into a uint8: its low byte.
BYTE = Keep(lambda v: float(int(v) & 0xFF), how="one byte")
Params = tuple[Keep, Keep, Keep, Keep]
ALL_AS_SENT: Params = (AS_SENT, AS_SENT, AS_SENT, AS_SENT)
NONE_KEPT: Params = (NOT_KEPT, NOT_KEPT, NOT_KEPT, NOT_KEPT)


@dataclass(frozen=True)
class Kept:
    """What a firmware keeps of one item: per number a `Keep` of the value sent; the frame
    and autocontinue it reads back (None: as sent)."""

    params: Params = ALL_AS_SENT
    x: Keep = AS_SENT
    y: Keep = AS_SENT
    z: Keep = AS_SENT
    frame: int | None = None
    autocontinue: bool | None = None


def store(kept: Kept, fields: Fields) -> dict[str, Any]:
    """The packer: `fields` (a MISSION_ITEM_INT as sent) as the vehicle reads it back."""
    back = dict(fields)
    for index, keep in enumerate(kept.params, start=1):
        back[f"param{index}"] = keep.stored(fields[f"param{index}"])
    back["x"] = int(kept.x.stored(fields["x"]))
    back["y"] = int(kept.y.stored(fields["y"]))
    back["z"] = kept.z.stored(fields["z"])
    if kept.frame is not None:
        back["frame"] = kept.frame
    if kept.autocontinue is not None:
        back["autocontinue"] = int(kept.autocontinue)
    return back

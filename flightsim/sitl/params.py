"""The SITL vehicle's parameters: ArduPlane's table (names, types, defaults, units: its
profile's, `mission_planner.firmware.ardupilot.PARAMETERS`), stored as ArduPilot stores
them (float32, or integers truncated and clamped to their type).

The PARAM_* protocol is served elsewhere (`param_server.py`); this module only holds and
converts the values.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Mapping

import numpy as np

from mission_planner.errors import InputError
from mission_planner.firmware.ardupilot import PARAMETERS
from mission_planner.firmware.params import INT8, INT16, INT32, REAL32, ParamSpec

# The range each AP_Int type clamps to in AP_Param::set_float.
INT_LIMITS = {
    INT8: (-128.0, 127.0),
    INT16: (-32768.0, 32767.0),
    INT32: (-2147483648.0, 2147483647.0),
}


def stored_value(value: float, param_type: int) -> float | None:
    """`value` as ArduPilot's AP_Param::set_float stores it for `param_type`, or None when
    it ignores the value (NaN or infinite, after the float32 that MAVLink carries)."""
    with np.errstate(over="ignore"):
        single = np.float32(value)
    if not np.isfinite(single):
        return None
    if param_type == REAL32:
        return float(single)
    low, high = INT_LIMITS[param_type]
    # set_float adds 0.01 away from zero (in float32) so that 2.9999998 becomes 3, then
    # clamps to the type and lets the C conversion truncate towards zero.
    nudge = np.float32(-0.01 if single < 0 else 0.01)
    nudged = float(np.float32(single + nudge))
    return float(math.trunc(min(max(nudged, low), high)))


class VehicleParams:
    """The vehicle's parameter table, by name and by index (thread-safe)."""

    def __init__(
        self,
        overrides: Mapping[str, float] | None = None,
        *,
        specs: Iterable[ParamSpec] = PARAMETERS,
    ) -> None:
        self._specs = tuple(specs)
        self._index = {spec.name: i for i, spec in enumerate(self._specs)}
        self._values = [stored_value(spec.default, spec.type) or 0.0 for spec in self._specs]
        self._lock = threading.Lock()
        for name, value in (overrides or {}).items():
            if self.set(name, value) is None:
                raise InputError(
                    f"{value!r} is not a value for {name}"
                    if name in self._index
                    else f"ArduPlane has no parameter {name}",
                    field=name,
                )

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def names(self) -> tuple[str, ...]:
        """Every name, in index order."""
        return tuple(spec.name for spec in self._specs)

    def index(self, name: str) -> int | None:
        return self._index.get(name)

    def spec(self, name: str) -> ParamSpec | None:
        i = self._index.get(name)
        return None if i is None else self._specs[i]

    def get(self, name: str) -> float | None:
        i = self._index.get(name)
        if i is None:
            return None
        with self._lock:
            return self._values[i]

    def value(self, name: str) -> float:
        """`get` for a name the vehicle itself relies on (a KeyError is our own bug)."""
        found = self.get(name)
        if found is None:
            raise KeyError(name)
        return found

    def type_of(self, name: str) -> int:
        """MAV_PARAM_TYPE of `name` (KeyError for an unknown name)."""
        return self._specs[self._index[name]].type

    def set(self, name: str, value: float) -> float | None:
        """Store `value` as ArduPilot would and return what is stored; None (and nothing
        changed) for an unknown name or a value ArduPilot ignores (NaN, infinite)."""
        i = self._index.get(name)
        if i is None:
            return None
        stored = stored_value(value, self._specs[i].type)
        if stored is None:
            return None
        with self._lock:
            self._values[i] = stored
        return stored

    def snapshot(self) -> dict[str, float]:
        with self._lock:
            return {spec.name: v for spec, v in zip(self._specs, self._values, strict=True)}


def parse_param_assignment(text: str) -> tuple[str, float]:
    """`NAME=VALUE` (the --param option) as a pair; InputError naming what is wrong."""
    name, sep, raw = text.partition("=")
    name = name.strip().upper()
    if not sep or not name:
        raise InputError(f"expected NAME=VALUE, found {text!r}", field="--param")
    try:
        return name, float(raw)
    except ValueError:
        problem = f"expected a number after {name}=, found {raw!r}"
        raise InputError(problem, field="--param") from None

"""The SITL vehicle's parameters: ArduPlane's names, types and defaults for what a mission
relies on (airspeed limits, roll and pitch limits, waypoint and loiter radii, RTL, fence),
stored as ArduPilot stores them (float32, or integers truncated and clamped to their type).

Each entry names the ArduPilot source it was read from (4.7-dev). The PARAM_* protocol is
served elsewhere (`param_server.py`); this module only holds and converts the values.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mission_planner.errors import InputError

INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32

# The range each AP_Int type clamps to in AP_Param::set_float.
INT_LIMITS = {
    INT8: (-128.0, 127.0),
    INT16: (-32768.0, 32767.0),
    INT32: (-2147483648.0, 2147483647.0),
}

PLANE = "ArduPlane/Parameters.cpp"
PLANE_CONFIG = "ArduPlane/config.h"
FENCE = "libraries/AC_Fence/AC_Fence.cpp"
MISSION = "libraries/AP_Mission/AP_Mission.cpp"
L1 = "libraries/AP_L1_Control/AP_L1_Control.cpp"
TECS = "libraries/AP_TECS/AP_TECS.cpp"
GCS = "libraries/GCS_MAVLink (4.7 moved SYSID_THISMAV/SYSID_MYGCS to MAV_SYSID/MAV_GCS_SYSID)"


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """One parameter: its name, MAV_PARAM_TYPE, default, unit and where ArduPilot has it."""

    name: str
    type: int
    default: float
    units: str = ""
    source: str = PLANE


# Index order is the order of this table (ArduPilot's follows its var_info tables; a ground
# station must not rely on either beyond PARAM_VALUE.param_index being stable in a run).
ARDUPLANE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(name="MAV_SYSID", type=INT16, default=1, source=GCS),
    ParamSpec(name="MAV_GCS_SYSID", type=INT16, default=255, source=GCS),
    ParamSpec(name="STALL_PREVENTION", type=INT8, default=1),
    ParamSpec(name="ALT_OFFSET", type=INT16, default=0, units="m"),
    ParamSpec(name="WP_RADIUS", type=INT16, default=90, units="m"),  # WP_RADIUS_DEFAULT
    ParamSpec(name="WP_MAX_RADIUS", type=INT16, default=0, units="m"),
    ParamSpec(name="WP_LOITER_RAD", type=INT16, default=60, units="m"),  # LOITER_RADIUS_DEFAULT
    ParamSpec(name="RTL_RADIUS", type=INT16, default=0, units="m"),
    ParamSpec(name="AIRSPEED_CRUISE", type=REAL32, default=12, units="m/s"),  # AIRSPEED_CRUISE
    ParamSpec(name="AIRSPEED_MIN", type=INT16, default=9, units="m/s"),  # AIRSPEED_FBW_MIN
    ParamSpec(name="AIRSPEED_MAX", type=INT16, default=22, units="m/s"),  # AIRSPEED_FBW_MAX
    ParamSpec(name="AIRSPEED_STALL", type=REAL32, default=0, units="m/s"),
    ParamSpec(name="THR_MIN", type=INT8, default=0, units="%"),
    ParamSpec(name="THR_MAX", type=INT8, default=100, units="%"),
    ParamSpec(name="TRIM_THROTTLE", type=INT8, default=45, units="%"),
    ParamSpec(name="INITIAL_MODE", type=INT8, default=0),  # MANUAL
    ParamSpec(name="ROLL_LIMIT_DEG", type=REAL32, default=45, units="deg"),
    ParamSpec(name="PTCH_LIM_MAX_DEG", type=REAL32, default=20, units="deg"),
    ParamSpec(name="PTCH_LIM_MIN_DEG", type=REAL32, default=-25, units="deg"),
    ParamSpec(name="SCALING_SPEED", type=REAL32, default=15, units="m/s"),
    ParamSpec(name="MIN_GROUNDSPEED", type=REAL32, default=0, units="m/s"),
    ParamSpec(name="RTL_ALTITUDE", type=REAL32, default=100, units="m"),  # ALT_HOLD_HOME
    ParamSpec(name="RTL_AUTOLAND", type=INT8, default=0),
    ParamSpec(name="NAVL1_LIM_BANK", type=REAL32, default=0, units="deg", source=L1),
    ParamSpec(name="NAVL1_PERIOD", type=REAL32, default=17, units="s", source=L1),
    ParamSpec(name="NAVL1_DAMPING", type=REAL32, default=0.75, source=L1),
    ParamSpec(name="NAVL1_XTRACK_I", type=REAL32, default=0.02, source=L1),
    ParamSpec(name="TECS_CLMB_MAX", type=REAL32, default=5, units="m/s", source=TECS),
    ParamSpec(name="TECS_SINK_MAX", type=REAL32, default=5, units="m/s", source=TECS),
    ParamSpec(name="TECS_TIME_CONST", type=REAL32, default=5, units="s", source=TECS),
    ParamSpec(name="TECS_HDEM_TCONST", type=REAL32, default=3, units="s", source=TECS),
    ParamSpec(name="TECS_PITCH_MAX", type=INT8, default=15, units="deg", source=TECS),
    ParamSpec(name="LEVEL_ROLL_LIMIT", type=INT8, default=5, units="deg"),
    ParamSpec(name="TKOFF_ROTATE_SPD", type=REAL32, default=0, units="m/s"),
    ParamSpec(name="ALT_SLOPE_MIN", type=INT16, default=15, units="m"),  # GLIDE_SLOPE_MIN
    ParamSpec(name="FENCE_ENABLE", type=INT8, default=0, source=FENCE),
    ParamSpec(name="FENCE_TYPE", type=INT8, default=4, source=FENCE),  # polygon, Plane's
    ParamSpec(name="FENCE_ACTION", type=INT8, default=1, source=FENCE),  # RTL
    ParamSpec(name="FENCE_ALT_MAX", type=REAL32, default=100, units="m", source=FENCE),
    ParamSpec(name="FENCE_RADIUS", type=REAL32, default=300, units="m", source=FENCE),
    ParamSpec(name="FENCE_MARGIN", type=REAL32, default=2, units="m", source=FENCE),
    ParamSpec(name="FENCE_TOTAL", type=INT8, default=0, source=FENCE),
    ParamSpec(name="FENCE_ALT_MIN", type=REAL32, default=-10, units="m", source=FENCE),
    ParamSpec(name="FENCE_AUTOENABLE", type=INT8, default=0, source=FENCE),
    ParamSpec(name="MIS_TOTAL", type=INT16, default=0, source=MISSION),
    ParamSpec(name="MIS_RESTART", type=INT8, default=0, source=MISSION),
    ParamSpec(name="MIS_OPTIONS", type=INT16, default=0, source=MISSION),
)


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
        specs: Iterable[ParamSpec] = ARDUPLANE_PARAMS,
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

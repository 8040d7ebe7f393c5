"""ArduPilot's profile: what it keeps of an uploaded item (AP_Mission), its numbering (home
at seq 0) and its autopilot id.

The storage rules are read from libraries/AP_Mission/AP_Mission.cpp:
mavlink_int_to_mission_cmd (what is kept), mission_cmd_to_mavlink_int (what is read back:
it starts from a zeroed message, so whatever was not stored comes back as 0),
stored_in_location (which commands keep a position); AP_Mission.h for the field types.
GCS_MAVLink/MissionItemProtocol_Fence.cpp and AC_Fence/AC_PolyFence_loader.cpp for the
geofence, MissionItemProtocol_Rally.cpp and AP_Rally.h for rally points. docs/upload.md
("Verify") gives the reasons.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as _dialect  # enum values only

from mission_planner.firmware.params import (
    INT8,
    INT16,
    REAL32,
    SPEED_WHY,
    ParamKind,
    ParamSpec,
    kinds,
)
from mission_planner.firmware.profile import Firmware
from mission_planner.firmware.storage import (
    ABOVE_0,
    ALL_AS_SENT,
    AS_SENT,
    BYTE,
    FENCE,
    FENCE_CIRCLES,
    FENCE_POLYGONS,
    FRAME_GLOBAL,
    FRAME_MISSION,
    FRAME_RELATIVE_ALT,
    FRAME_TERRAIN_ALT,
    I8,
    I16,
    NONE_KEPT,
    NOT_KEPT,
    RALLY,
    U8,
    U16,
    Keep,
    Kept,
    Params,
    c_int,
    cmd,
    f32,
    frame_class,
    integer,
)

_FLT_EPSILON = 2.0**-23
LOCATION_ALT_MAX_M = 83000.0  # AP_Common/Location.h: what the 24-bit altitude holds

# stored_in_location(): these keep a Location (lat, lng, alt in cm, frame flags); every
# other command reads back with frame 0 and x, y, z 0 unless it keeps them as params.
LOCATION_COMMANDS = frozenset(
    cmd(name)
    for name in (
        "NAV_WAYPOINT", "NAV_LOITER_UNLIM", "NAV_LOITER_TURNS", "NAV_LOITER_TIME", "NAV_LAND",
        "NAV_TAKEOFF", "NAV_CONTINUE_AND_CHANGE_ALT", "NAV_LOITER_TO_ALT",
        "NAV_SPLINE_WAYPOINT", "NAV_GUIDED_ENABLE", "DO_SET_HOME", "DO_LAND_START",
        "DO_GO_AROUND", "DO_SET_ROI", "NAV_VTOL_TAKEOFF", "NAV_VTOL_LAND", "NAV_PAYLOAD_PLACE",
    )
)  # fmt: skip


# ArduPlane keeps a waypoint's acceptance radius in one byte (packed with the pass-by
# distance into p1), so anything above 255 m is cut on upload.
MAX_ACCEPTANCE_M = 255.0


def _up_to_255(value: float) -> float:
    # uint16_t acp = packet.param2; acp = MIN(0xFF, acp): a whole number, at most 255.
    return min(MAX_ACCEPTANCE_M, U16.stored(value))


def _signed_radius(value: float) -> float:
    # cmd.p1 = fabsf(radius) (uint16), the sign in loiter_ccw; read back as -p1 or p1.
    radius = U16.stored(abs(value))
    return -radius if value < 0 else radius


def _signed_radius_fits(value: float) -> bool:
    return math.isfinite(value) and U16.fits(abs(value))


def _turns(value: float) -> float:
    # cmd.p1 = MIN(255, packet.param1): the low byte of p1.
    return float(int(U16.stored(min(255.0, value))) & 0xFF)


def _turns_fits(value: float) -> bool:
    return math.isfinite(value) and U16.fits(min(255.0, value))


def _turns_radius(value: float) -> float:
    # The high byte of p1: metres up to 255, else tens of metres (fabsf * 0.1, in double)
    # with a flag bit, multiplied by 10 on the way back.
    size = abs(value)
    metres = float(math.trunc(size)) if size <= 255 else 10.0 * math.trunc(min(255.0, size * 0.1))
    return -metres if value < 0 else metres


def _direction(value: float) -> float:
    # Only loiter_ccw is kept (param3 < 0); it reads back as -1 or 1.
    return -1.0 if value < 0 else 1.0


def _land_direction(value: float) -> float:
    # loiter_ccw = is_negative(param4) unless NaN; reads back loiter_ccw ? -1 : 1.
    return -1.0 if not math.isnan(value) and value <= -_FLT_EPSILON else 1.0


def _centimetres_product(value: float) -> float:
    return f32(np.float32(value) * np.float32(100.0))


def _centimetres_u16(value: float) -> float:
    # cmd.p1 = packet.param1 * 100 (uint16); packet.param1 = cmd.p1 / 100.0f.
    return float(np.float32(U16.stored(_centimetres_product(value))) / np.float32(100.0))


def _fence_radius_whole(value: float) -> tuple[float, ...]:
    # write_fence before ArduPilot 4.7: a radius within 0.001 above a whole number is stored
    # as uint32 (4.7 stores every radius as the float32 sent).
    return (float(math.trunc(value)),) if value - math.trunc(value) < 0.001 else ()


def _fence_radius_fits(value: float) -> bool:
    whole = value - math.trunc(value) < 0.001 if math.isfinite(value) else False
    return math.isfinite(value) and (not whole or 0 <= math.trunc(value) <= 2**32 - 1)


def _metres(centimetres: int) -> float:
    return float(np.float32(centimetres) * np.float32(0.01))  # packet.z = alt * 0.01f


def _altitude(value: float) -> float:
    # cmd.content.location.alt = packet.z * 100.0f: whole centimetres, truncated toward
    # zero from a float32 product.
    return _metres(c_int(f32(np.float32(value) * np.float32(100.0))))


def _altitude_in_double(value: float) -> tuple[float, ...]:
    # The truncation of the exact product, for a vehicle that multiplies in double.
    return (_metres(math.trunc(value * 100.0)),)


CENTIMETRES_Z = Keep(_altitude, math.isfinite, _altitude_in_double, "whole centimetres, truncated")
_UP_TO_255 = Keep(_up_to_255, U16.fits, how="a whole number of metres, at most 255")
_SIGNED_RADIUS = Keep(
    _signed_radius, _signed_radius_fits, how="whole metres, its sign the direction"
)
_TURNS = Keep(_turns, _turns_fits, how="whole turns, at most 255")
_TURNS_RADIUS = Keep(
    _turns_radius, math.isfinite, how="whole metres up to 255, then tens of metres"
)
_DIRECTION = Keep(_direction, how="only its sign: -1 or 1")
_LAND_DIRECTION = Keep(_land_direction, how="only its sign: -1 or 1")
_CENTIMETRES = Keep(
    _centimetres_u16, lambda v: U16.fits(_centimetres_product(v)), how="whole centimetres"
)
_FENCE_RADIUS = Keep(
    f32, _fence_radius_fits, _fence_radius_whole, "a whole number when within 0.001 above one"
)
_RALLY_ALTITUDE = integer(16, signed=True)  # RallyLocation.alt: int16_t metres
_RALLY_Z = Keep(_RALLY_ALTITUDE.stored, _RALLY_ALTITUDE.fits, how="whole metres, truncated")

_U16_P1 = (U16, NOT_KEPT, NOT_KEPT, NOT_KEPT)  # cmd.p1 = packet.param1, nothing else
# Params 1 to 4 of each command ArduPilot converts (mission_cmd_to_mavlink_int sets the
# rest to 0). NAV_WAYPOINT is set per vehicle in `kept`.
PARAMS: dict[int, Params] = {
    cmd(name): params
    for name, params in {
        "NAV_LOITER_UNLIM": (NOT_KEPT, NOT_KEPT, _SIGNED_RADIUS, NOT_KEPT),
        "NAV_LOITER_TURNS": (_TURNS, NOT_KEPT, _TURNS_RADIUS, ABOVE_0),
        "NAV_LOITER_TIME": (U16, NOT_KEPT, _DIRECTION, ABOVE_0),
        "NAV_RETURN_TO_LAUNCH": NONE_KEPT,
        "NAV_LAND": (U16, NOT_KEPT, NOT_KEPT, _LAND_DIRECTION),
        "NAV_TAKEOFF": _U16_P1,
        "NAV_CONTINUE_AND_CHANGE_ALT": _U16_P1,
        "NAV_LOITER_TO_ALT": (NOT_KEPT, _SIGNED_RADIUS, NOT_KEPT, ABOVE_0),
        "NAV_SPLINE_WAYPOINT": _U16_P1,
        "NAV_GUIDED_ENABLE": _U16_P1,
        "NAV_DELAY": (AS_SENT, I8, I8, I8),
        "NAV_ALTITUDE_WAIT": (AS_SENT, AS_SENT, U8, NOT_KEPT),
        "NAV_VTOL_TAKEOFF": NONE_KEPT,
        "NAV_VTOL_LAND": _U16_P1,
        "NAV_PAYLOAD_PLACE": (_CENTIMETRES, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "NAV_SET_YAW_SPEED": (AS_SENT, AS_SENT, U8, NOT_KEPT),
        "CONDITION_DELAY": (AS_SENT, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "CONDITION_DISTANCE": (AS_SENT, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "CONDITION_YAW": (AS_SENT, AS_SENT, I8, U8),
        "DO_JUMP": (U16, I16, NOT_KEPT, NOT_KEPT),
        "DO_CHANGE_SPEED": (U8, AS_SENT, AS_SENT, NOT_KEPT),
        "DO_SET_HOME": _U16_P1,
        "DO_SET_RELAY": (U8, U8, NOT_KEPT, NOT_KEPT),
        "DO_REPEAT_RELAY": (U8, I16, AS_SENT, NOT_KEPT),
        "DO_SET_SERVO": (U8, U16, NOT_KEPT, NOT_KEPT),
        "DO_REPEAT_SERVO": (U8, U16, I16, AS_SENT),
        "DO_LAND_START": NONE_KEPT,
        "DO_GO_AROUND": NONE_KEPT,
        "DO_SET_ROI": _U16_P1,
        "DO_DIGICAM_CONFIGURE": (U8, U16, U8, U16),
        "DO_DIGICAM_CONTROL": (U8, U8, I8, U8),
        "DO_MOUNT_CONTROL": (AS_SENT, AS_SENT, AS_SENT, NOT_KEPT),
        "DO_SET_CAM_TRIGG_DIST": (AS_SENT, NOT_KEPT, U8, NOT_KEPT),
        "DO_FENCE_ENABLE": _U16_P1,
        "DO_PARACHUTE": _U16_P1,
        "DO_INVERTED_FLIGHT": _U16_P1,
        "DO_GRIPPER": (U8, U8, NOT_KEPT, NOT_KEPT),
        "DO_AUTOTUNE_ENABLE": _U16_P1,
        "DO_AUX_FUNCTION": (U16, U8, NOT_KEPT, NOT_KEPT),
        "DO_GUIDED_LIMITS": (U16, AS_SENT, AS_SENT, AS_SENT),
        "DO_VTOL_TRANSITION": (U8, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "DO_SET_REVERSE": _U16_P1,
        "DO_SET_RESUME_REPEAT_DIST": _U16_P1,
        "DO_SPRAYER": _U16_P1,
        "DO_SEND_SCRIPT_MESSAGE": (U16, AS_SENT, AS_SENT, AS_SENT),
        "DO_WINCH": (U8, U8, AS_SENT, AS_SENT),
        "DO_PAUSE_CONTINUE": _U16_P1,
    }.items()
}  # fmt: skip
_WAYPOINT = cmd("NAV_WAYPOINT")
# ArduPlane: acceptance radius (param2) and pass-by distance (param3) share cmd.p1, a byte
# each; hold time and yaw are dropped. Other vehicles keep the hold time (param1) only.
_PLANE_WAYPOINT: Params = (NOT_KEPT, _UP_TO_255, _UP_TO_255, NOT_KEPT)
_OTHER_WAYPOINT: Params = _U16_P1
# The x, y and z of commands without a position that keep them (as bytes and a float).
_XYZ: dict[int, tuple[Keep, Keep, Keep]] = {
    cmd("DO_DIGICAM_CONFIGURE"): (BYTE, BYTE, AS_SENT),
    cmd("DO_DIGICAM_CONTROL"): (BYTE, BYTE, NOT_KEPT),
}
_FENCE_PARAM1: dict[int, Keep] = {  # param1 of each fence item (AC_PolyFenceItem)
    cmd("NAV_FENCE_POLYGON_VERTEX_INCLUSION"): U8,
    cmd("NAV_FENCE_POLYGON_VERTEX_EXCLUSION"): U8,
    cmd("NAV_FENCE_RETURN_POINT"): NOT_KEPT,
    cmd("NAV_FENCE_CIRCLE_INCLUSION"): _FENCE_RADIUS,
    cmd("NAV_FENCE_CIRCLE_EXCLUSION"): _FENCE_RADIUS,
}
# Location::relative_alt and terrain_alt: the frame a position reads back in.
FRAME_BACK: dict[int, int] = {
    FRAME_MISSION: FRAME_GLOBAL,
    FRAME_GLOBAL: FRAME_GLOBAL,
    FRAME_RELATIVE_ALT: FRAME_RELATIVE_ALT,
    FRAME_TERRAIN_ALT: FRAME_TERRAIN_ALT,
}


_FENCE = "libraries/AC_Fence/AC_Fence.cpp"
_MISSION = "libraries/AP_Mission/AP_Mission.cpp"
_L1 = "libraries/AP_L1_Control/AP_L1_Control.cpp"
_TECS = "libraries/AP_TECS/AP_TECS.cpp"
_GCS = "libraries/GCS_MAVLink (4.7 moved SYSID_THISMAV/SYSID_MYGCS to MAV_SYSID/MAV_GCS_SYSID)"
# ArduPlane's parameters (4.7-dev), each naming the source it was read from (by default
# ArduPlane/Parameters.cpp): what our SITL vehicle serves and the ArduPlane flight model's
# defaults. Index order is the order of this table (ArduPilot's follows its var_info
# tables; a ground station must not rely on either beyond PARAM_VALUE.param_index being
# stable in a run).
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec(name="MAV_SYSID", type=INT16, default=1, source=_GCS),
    ParamSpec(name="MAV_GCS_SYSID", type=INT16, default=255, source=_GCS),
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
    ParamSpec(name="NAVL1_LIM_BANK", type=REAL32, default=0, units="deg", source=_L1),
    ParamSpec(name="NAVL1_PERIOD", type=REAL32, default=17, units="s", source=_L1),
    ParamSpec(name="NAVL1_DAMPING", type=REAL32, default=0.75, source=_L1),
    ParamSpec(name="NAVL1_XTRACK_I", type=REAL32, default=0.02, source=_L1),
    ParamSpec(name="TECS_CLMB_MAX", type=REAL32, default=5, units="m/s", source=_TECS),
    ParamSpec(name="TECS_SINK_MAX", type=REAL32, default=5, units="m/s", source=_TECS),
    ParamSpec(name="TECS_TIME_CONST", type=REAL32, default=5, units="s", source=_TECS),
    ParamSpec(name="TECS_HDEM_TCONST", type=REAL32, default=3, units="s", source=_TECS),
    ParamSpec(name="TECS_PITCH_MAX", type=INT8, default=15, units="deg", source=_TECS),
    ParamSpec(name="LEVEL_ROLL_LIMIT", type=INT8, default=5, units="deg"),
    ParamSpec(name="TKOFF_ROTATE_SPD", type=REAL32, default=0, units="m/s"),
    ParamSpec(name="ALT_SLOPE_MIN", type=INT16, default=15, units="m"),  # GLIDE_SLOPE_MIN
    ParamSpec(name="FENCE_ENABLE", type=INT8, default=0, source=_FENCE),
    ParamSpec(name="FENCE_TYPE", type=INT8, default=4, source=_FENCE),  # polygon, Plane's
    ParamSpec(name="FENCE_ACTION", type=INT8, default=1, source=_FENCE),  # RTL
    ParamSpec(name="FENCE_ALT_MAX", type=REAL32, default=100, units="m", source=_FENCE),
    ParamSpec(name="FENCE_RADIUS", type=REAL32, default=300, units="m", source=_FENCE),
    ParamSpec(name="FENCE_MARGIN", type=REAL32, default=2, units="m", source=_FENCE),
    ParamSpec(name="FENCE_TOTAL", type=INT8, default=0, source=_FENCE),
    ParamSpec(name="FENCE_ALT_MIN", type=REAL32, default=-10, units="m", source=_FENCE),
    ParamSpec(name="FENCE_AUTOENABLE", type=INT8, default=0, source=_FENCE),
    ParamSpec(name="MIS_TOTAL", type=INT16, default=0, source=_MISSION),
    ParamSpec(name="MIS_RESTART", type=INT8, default=0, source=_MISSION),
    ParamSpec(name="MIS_OPTIONS", type=INT16, default=0, source=_MISSION),
)
DEFAULTS: dict[str, float] = {spec.name: float(spec.default) for spec in PARAMETERS}
# The parameters a mission relies on (mission.param), under ArduPlane's names newest first
# (it renamed ARSPD_FBW_MAX to AIRSPEED_MAX and LIM_ROLL_CD, in centidegrees, to
# ROLL_LIMIT_DEG).
PARAM_KINDS: dict[str, ParamKind] = kinds(
    ParamKind(
        key="airspeed_max",
        names=("AIRSPEED_MAX", "ARSPD_FBW_MAX"),
        scales=(1.0, 1.0),
        rule="at_least",
        why=SPEED_WHY,
    ),
    ParamKind(
        key="airspeed_min",
        names=("AIRSPEED_MIN", "ARSPD_FBW_MIN"),
        scales=(1.0, 1.0),
        rule="at_most",
        why=SPEED_WHY,
    ),
    ParamKind(
        key="roll_limit",
        names=("ROLL_LIMIT_DEG", "LIM_ROLL_CD"),
        scales=(1.0, 100.0),
        rule="at_least",
        why="the bank limit the mission's flight was validated with",
    ),
    ParamKind(
        key="loiter_bank",
        names=("NAVL1_LIM_BANK",),
        scales=(1.0,),
        rule="at_least",
        why="at 0 ArduPlane scales every loiter radius by (TAS/EAS)^2: the circle flown "
        "is then larger than the one checked",
    ),
    ParamKind(
        key="wp_radius",
        names=("WP_RADIUS",),
        scales=(1.0,),
        rule="at_most",
        why="start and goal carry no acceptance radius of their own: larger than the "
        "turn radius, the vehicle leaves them early",
    ),
    ParamKind(
        key="alt_slope_min",
        names=("ALT_SLOPE_MIN", "GLIDE_SLOPE_MIN"),
        scales=(1.0, 1.0),
        rule="at_most_positive",
        why="ArduPlane climbs or descends at once, not along the leg as planned, to a "
        "waypoint less than this above or below the last (0: never along the leg)",
    ),
    ParamKind(
        key="loiter_sink",
        names=("TECS_SINK_MAX",),
        scales=(1.0,),
        rule="at_most",
        why="a descent in a loiter (NAV_LOITER_TO_ALT before a landing's approach) sinks "
        "at TECS_SINK_MAX: faster, it dives steeper than the vehicle's max_dive_deg",
    ),
    ParamKind(
        key="rtl_altitude",
        names=("RTL_ALTITUDE", "ALT_HOLD_RTL"),
        scales=(1.0, 100.0),
        rule="at_least",
        why="RTL flies home at this height above home (-1: the current height)",
    ),
    ParamKind(
        key="fence_enable",
        names=("FENCE_ENABLE",),
        scales=(1.0,),
        rule="equal",
        why="the mission's threat circles are uploaded as exclusion fences",
    ),
    ParamKind(
        key="fence_type",
        names=("FENCE_TYPE",),
        scales=(1.0,),
        rule="has_bits",
        why="exclusion circles are enforced only with the polygon fence (bit 4) on",
    ),
)


# -- navigation laws (AP_L1_Control), which the checks and the flight model share -------

GRAVITY_MSS = 9.80665  # AP_Math's


def turn_distance_m(
    wp_radius_m: float, *, eas2tas: float, l1_distance_m: float, turn_angle_deg: float
) -> float:
    """AP_L1_Control::turn_distance, ArduPlane's default acceptance distance: WP_RADIUS x
    (TAS/EAS)^2, no more than the L1 distance, in proportion for turns under 90 degrees."""
    full = min(wp_radius_m * eas2tas**2, l1_distance_m)
    angle = abs(turn_angle_deg)
    return full if angle >= 90.0 else full * angle / 90.0


def commanded_loiter_radius_m(
    radius_m: float, *, eas2tas: float, airspeed_eas_m_s: float, loiter_bank_deg: float
) -> float:
    """The radius ArduPlane's L1 loiter is asked to fly for an item of `radius_m` (its
    documented behaviour, AP_L1_Control's loiter_radius): with NAVL1_LIM_BANK 0 the radius
    scaled by (TAS/EAS)^2; with a bank limit, no tighter than that bank allows at the
    target airspeed, V_EAS^2 / (g tan bank) (TAS/EAS)^2, and never below the item's."""
    bank = min(max(loiter_bank_deg, 0.0), 89.0)
    scale = eas2tas**2
    if bank <= 0.0 or airspeed_eas_m_s <= 0.0:
        return radius_m * scale
    sea_level = airspeed_eas_m_s**2 / (GRAVITY_MSS * math.tan(math.radians(bank)))
    if sea_level > radius_m:
        return radius_m * scale
    return max(sea_level * scale, radius_m)


# -- NAV_LOITER_TO_ALT (ArduPlane/commands_logic.cpp: do_loiter_to_alt, verify_loiter_to_alt,
# verify_loiter_heading; navigation.cpp: loiter_angle_update, update_loiter; mode.cpp:
# update_target_altitude; mode_loiter.cpp: isHeadingLinedUp), read, not copied ------------

LOITER_ALT_REACHED_M = 5.0
"""loiter_angle_update: the target altitude counts as reached within 5 m of it, once the
aircraft is on the circle (reached_loiter_target)."""

LOITER_EXIT_MARGIN_DEG = 10.0
"""isHeadingLinedUp_cd: the ground course within 10 deg of the bearing to the next
waypoint (20 deg when that waypoint is within 1.05 radii of the centre), the margin
growing by 10 deg for every full circle flown since the altitude was reached."""


def loiter_exit_margin_deg(center_to_next_m: float, radius_m: float, swept_rad: float) -> float:
    """How far off the bearing to the next waypoint ArduPlane's ground course may be for a
    NAV_LOITER_TO_ALT to end, `swept_rad` flown round the circle since the altitude was
    reached; inf when the next waypoint is inside the circle (within 0.99 radii), where
    it leaves at once. `radius_m` is the radius the controller is using (loiter.radius)."""
    if center_to_next_m < 0.99 * radius_m:
        return math.inf
    base = 2.0 * LOITER_EXIT_MARGIN_DEG if center_to_next_m < 1.05 * radius_m else 10.0
    return base + LOITER_EXIT_MARGIN_DEG * math.floor(abs(swept_rad) / (2.0 * math.pi))


def loiter_climb_rate_m_s(values: Mapping[str, float]) -> float:
    """The climb a NAV_LOITER_TO_ALT is flown at: once on the circle the item's altitude is
    demanded at once (update_target_altitude: "once we reach a loiter target then lock to
    the final altitude target"), and TECS limits the demand's rise to TECS_CLMB_MAX."""
    return float(values.get("TECS_CLMB_MAX", DEFAULTS["TECS_CLMB_MAX"]))


def loiter_sink_rate_m_s(values: Mapping[str, float]) -> float:
    """The sink a NAV_LOITER_TO_ALT below the aircraft is flown at: the item's altitude
    demanded at once on the circle, and TECS limits the demand's fall to TECS_SINK_MAX."""
    return float(values.get("TECS_SINK_MAX", DEFAULTS["TECS_SINK_MAX"]))


def loiter_sink_values(speed_m_s: float, max_dive_deg: float) -> dict[str, float]:
    """What mission.param sets for a mission that descends in a loiter: TECS_SINK_MAX no
    faster than the vehicle dives at `speed_m_s` (rounded down to 0.1 m/s), at most the
    default: at the default 5 m/s the c172p at 45 m/s would dive at 6.4 deg."""
    rate = math.floor(speed_m_s * math.sin(math.radians(max_dive_deg)) * 10.0 + 1e-9) / 10.0
    return {"TECS_SINK_MAX": min(DEFAULTS["TECS_SINK_MAX"], rate)}


@dataclass(frozen=True)
class ArduPilotProfile:
    """ArduPilot (AP_Mission): positions in whole centimetres, params packed into small
    integers per command, frame 0 for commands without a position, autocontinue always
    1; fence items keep only command, param1 and position, rally points whole metres."""

    firmware: Firmware = Firmware.ARDUPILOT
    name: str = "ArduPilot"
    autopilot: int = int(_dialect.MAV_AUTOPILOT_ARDUPILOTMEGA)
    flight_model: str = "arduplane"
    home_at_0: bool = True
    param_kinds: Mapping[str, ParamKind] = field(default_factory=lambda: PARAM_KINDS)
    param_defaults: Mapping[str, float] = field(default_factory=lambda: DEFAULTS)
    max_acceptance_radius_m: float = MAX_ACCEPTANCE_M
    own_switch_distance: bool = False
    # NAV_TAKEOFF holds the heading the aircraft had when it started rolling, and reads
    # only the item's altitude.
    takeoff_toward_item: bool = False
    # NAV_LOITER_TO_ALT: the altitude reached within this; with param4 (xtrack) the next
    # leg starts where the aircraft left the circle (next_WP_loc = current_loc).
    loiter_alt_reached_m: float = LOITER_ALT_REACHED_M
    loiter_exit_from_tangent: bool = False

    def loiter_exit_margin_deg(
        self, center_to_next_m: float, radius_m: float, swept_rad: float
    ) -> float:
        return loiter_exit_margin_deg(center_to_next_m, radius_m, swept_rad)

    def loiter_climb_rate_m_s(self, values: Mapping[str, float]) -> float:
        return loiter_climb_rate_m_s(values)

    def loiter_sink_rate_m_s(self, values: Mapping[str, float]) -> float:
        return loiter_sink_rate_m_s(values)

    def loiter_sink_values(self, speed_m_s: float, max_dive_deg: float) -> dict[str, float]:
        return loiter_sink_values(speed_m_s, max_dive_deg)

    def leg_rate_values(
        self, speed_m_s: float, legs: Iterable[tuple[float, float]], turn_radius_min_m: float
    ) -> dict[str, float]:
        return {}  # TECS climbs and sinks the legs within its defaults' limits

    def kept(self, command: int, frame: int, mission_type: int, *, fixed_wing: bool) -> Kept:
        """`fixed_wing`: ArduPlane, whose NAV_WAYPOINT keeps other params than Copter's."""
        if mission_type == FENCE:
            # get_item_as_mission_item: a zeroed packet with command, param1, x and y.
            param1 = _FENCE_PARAM1.get(command, AS_SENT)
            params = (param1, NOT_KEPT, NOT_KEPT, NOT_KEPT)
            return Kept(params=params, z=NOT_KEPT, frame=FRAME_GLOBAL, autocontinue=False)
        if mission_type == RALLY:
            back = FRAME_BACK.get(frame_class(frame), frame)
            return Kept(params=NONE_KEPT, z=_RALLY_Z, frame=back, autocontinue=False)
        if command == _WAYPOINT:
            params = _PLANE_WAYPOINT if fixed_wing else _OTHER_WAYPOINT
        else:
            params = PARAMS.get(command, ALL_AS_SENT)
        if command in LOCATION_COMMANDS:
            back = FRAME_BACK.get(frame_class(frame), frame)
            return Kept(params=params, z=CENTIMETRES_Z, frame=back, autocontinue=True)
        x, y, z = _XYZ.get(command, (NOT_KEPT, NOT_KEPT, NOT_KEPT))
        return Kept(params=params, x=x, y=y, z=z, frame=FRAME_GLOBAL, autocontinue=True)


PROFILE = ArduPilotProfile()


# -- The geofence's storage ----------------------------------------------------------------
# AC_PolyFence_loader.cpp (fence_storage_space_required, write_fence): the fence in
# StorageManager's fence area, a 4-byte header, then per polygon a type and a count byte
# and each vertex as two int32 (1e-7 degrees), per circle a type byte, its centre and a
# float32 radius, per return point a type byte and its position. MissionItemProtocol_
# Fence::max_items is the area's size / 8. The area: 672 bytes on boards with 16 kB of
# storage or more (SITL, Pixhawk, Cube; StorageManager.cpp, the fixed-wing layout),
# unless BRD_SD_FENCE moves the fence to a file on the SD card of that many kB.
AP_FENCE_STORAGE_BYTES = 672
AP_FENCE_HEADER_BYTES = 4
AP_FENCE_POLYGON_BYTES = 2  # type and vertex count, then AP_FENCE_VERTEX_BYTES each
AP_FENCE_VERTEX_BYTES = 8
AP_FENCE_CIRCLE_BYTES = 13
AP_FENCE_RETURN_POINT_BYTES = 9
AP_FENCE_MAX_VERTICES = 255  # AC_PolyFenceItem::vertex_count is a uint8_t
AP_FENCE_SD_MAX_BYTES = 0xFFFF  # StorageAccess::attach_file: MIN(0xFFFF, kB * 1024)
_FENCE_RETURN_POINT = cmd("NAV_FENCE_RETURN_POINT")


class FenceItem(Protocol):
    """What the fence's storage reads of an item: its command and param1 (a vertex count)."""

    @property
    def command(self) -> int: ...

    @property
    def param1(self) -> float: ...


def fence_bytes(items: Sequence[FenceItem]) -> int:
    """The bytes of fence storage ArduPilot needs for fence `items` (whole polygons)."""
    need = AP_FENCE_HEADER_BYTES
    for run in polygon_runs(items):
        need += AP_FENCE_POLYGON_BYTES + AP_FENCE_VERTEX_BYTES * len(run)
    for item in items:
        if item.command in FENCE_CIRCLES:
            need += AP_FENCE_CIRCLE_BYTES
        elif item.command == _FENCE_RETURN_POINT:
            need += AP_FENCE_RETURN_POINT_BYTES
    return need


_Item = TypeVar("_Item", bound=FenceItem)


def polygon_runs(items: Sequence[_Item]) -> list[tuple[_Item, ...]]:
    """The polygons among fence `items`: runs of vertices of one command, each as long
    as its first vertex's count says (or what is left of the list)."""
    runs: list[tuple[_Item, ...]] = []
    index = 0
    while index < len(items):
        item = items[index]
        if item.command not in FENCE_POLYGONS:
            index += 1
            continue
        count = max(1, int(item.param1)) if math.isfinite(item.param1) else 1
        run = tuple(items[index : index + count])
        runs.append(run)
        index += len(run)
    return runs

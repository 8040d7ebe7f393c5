"""What an uploaded item becomes once ArduPlane has stored it: the item a ground station
reads back. Pure functions over `MissionItem`, one per list.

ArduPilot does not keep MISSION_ITEM_INTs. A mission item is packed into 15 bytes
(libraries/AP_Mission/AP_Mission.cpp, `mavlink_int_to_mission_cmd`): a 16-bit `p1`, and
either a location (int32 latitude and longitude in 1e-7 degrees, a 24-bit altitude in
whole centimetres, a few flags) or a command-specific struct. Reading it back
(`mission_cmd_to_mavlink_int`) starts from a zeroed message, so whatever was not stored
comes back as 0: frame 0 (MAV_FRAME_GLOBAL) and no position on items without a location,
param1 on a waypoint (ArduPlane keeps its acceptance radius and pass-by distance in one
byte each instead), every param a command does not use. Fence items go through
AC_PolyFence_loader (libraries/GCS_MAVLink/MissionItemProtocol_Fence.cpp,
`get_item_as_mission_item`): command, param1 and the position only, so frame 0, z 0 and
autocontinue 0. The fence's storage rules (vertex count a byte, the bytes a fence takes,
the 672 bytes there are) are the ground side's, `mission_planner.link.transfer`'s, so the
two cannot drift apart.

The C conversions are those of the x86 SITL build: float to integer truncates towards
zero, and to a narrow unsigned type keeps the low bits of the 32-bit result.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from mission_planner.link.mavlink import MissionResult
from mission_planner.link.transfer import (
    AP_FENCE_MAX_VERTICES,
    AP_FENCE_STORAGE_BYTES,
    AP_FENCE_VERTEX_BYTES,
    ARDUPILOT_LOCATION_COMMANDS,
    ardupilot_fence_bytes,
)
from mission_planner.link.transfer import FENCE_CIRCLES as _CIRCLE_COMMANDS
from mission_planner.link.transfer import FENCE_POLYGONS as _POLYGON_COMMANDS
from mission_planner.mission.model import MavCmd, MavFrame, MissionItem

# AP_Mission::stored_in_location: the commands whose item carries a location (the same
# list the ground side verifies by).
LOCATION_COMMANDS = ARDUPILOT_LOCATION_COMMANDS
# The frames mavlink_int_to_mission_cmd takes for a location, and what it keeps of them:
# relative_alt (read back as GLOBAL_RELATIVE_ALT) and terrain_alt (GLOBAL_TERRAIN_ALT).
LOCATION_FRAMES: dict[int, int] = {
    MavFrame.MISSION: MavFrame.GLOBAL,
    MavFrame.GLOBAL: MavFrame.GLOBAL,
    MavFrame.GLOBAL_INT: MavFrame.GLOBAL,
    MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT,
    MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT,
    MavFrame.GLOBAL_TERRAIN_ALT: MavFrame.GLOBAL_TERRAIN_ALT,
    MavFrame.GLOBAL_TERRAIN_ALT_INT: MavFrame.GLOBAL_TERRAIN_ALT,
}
LOCATION_ALT_MAX_M = 83000.0  # AP_Common/Location.h: what the 24-bit altitude holds
# sanity_check_params: which params may be NaN (bit set: may not).
NAN_ALLOWED_PARAM4 = frozenset(
    {MavCmd.NAV_WAYPOINT, MavCmd.NAV_LAND, MavCmd.NAV_TAKEOFF, MavCmd.NAV_VTOL_TAKEOFF}
)
INVALID_PARAM = (
    MissionResult.INVALID_PARAM1,
    MissionResult.INVALID_PARAM2,
    MissionResult.INVALID_PARAM3,
    MissionResult.INVALID_PARAM4,
)

# MissionItemProtocol_Fence: the fence commands and the frames it takes.
FENCE_COMMANDS = frozenset(
    {
        MavCmd.NAV_FENCE_RETURN_POINT,
        MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
        MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
FENCE_POLYGONS = frozenset(_POLYGON_COMMANDS)
FENCE_CIRCLES = frozenset(_CIRCLE_COMMANDS)
# MissionItemProtocol_Fence::max_items: the fence storage's size / 8 (84 in SITL); a
# MISSION_COUNT above it gets MAV_MISSION_NO_SPACE, "Only 84 items are supported".
FENCE_MAX_ITEMS = AP_FENCE_STORAGE_BYTES // AP_FENCE_VERTEX_BYTES
_FLT_EPSILON = 2.0**-23  # is_positive(): at least FLT_EPSILON
FENCE_FRAMES = frozenset(
    {
        MavFrame.GLOBAL,
        MavFrame.GLOBAL_INT,
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        MavFrame.GLOBAL_TERRAIN_ALT,
        MavFrame.GLOBAL_TERRAIN_ALT_INT,
    }
)


# -- C conversions -----------------------------------------------------------------------


def f32(value: float) -> float:
    """`value` through a C float."""
    with np.errstate(over="ignore"):
        return float(np.float32(value))


def _c_int(value: float) -> int:
    """float -> int32 as x86's cvttss2si does: truncation, 0x80000000 when out of range."""
    if not math.isfinite(value) or not -(2.0**31) <= value < 2.0**31:
        return -(2**31)
    return math.trunc(value)


def u8(value: float) -> int:
    return _c_int(f32(value)) & 0xFF


def u16(value: float) -> int:
    return _c_int(f32(value)) & 0xFFFF


def i8(value: float) -> int:
    raw = _c_int(f32(value)) & 0xFF
    return raw - 0x100 if raw >= 0x80 else raw


def i16(value: float) -> int:
    raw = _c_int(f32(value)) & 0xFFFF
    return raw - 0x10000 if raw >= 0x8000 else raw


def e7(value_deg: float) -> int:
    """A latitude or longitude as MISSION_ITEM_INT's x/y carry it."""
    return round(value_deg * 1e7) if math.isfinite(value_deg) else 0


def stored_altitude_m(altitude_m: float) -> float:
    """z through `location.alt = z * 100.0f` (int32, whole centimetres, truncated) and back
    through `alt / 100.0f`."""
    with np.errstate(over="ignore", invalid="ignore"):
        centimetres = _c_int(float(np.float32(altitude_m) * np.float32(100.0)))
        return float(np.float32(centimetres) / np.float32(100.0))


# -- mission items -----------------------------------------------------------------------


def check_mission_item(item: MissionItem) -> MissionResult:
    """MAV_MISSION_ACCEPTED, or the result ArduPlane's mavlink_int_to_mission_cmd refuses
    `item` with. `supported` commands are the ones `stored_mission_item` knows."""
    params = item.params
    nan_ok = {3} if item.command in NAN_ALLOWED_PARAM4 else set()
    for i, value in enumerate(params):
        if math.isinf(value) or (math.isnan(value) and i not in nan_ok):
            return INVALID_PARAM[i]
    if item.command not in _PACKERS:
        return MissionResult.UNSUPPORTED
    if item.command in LOCATION_COMMANDS:
        lat, lon = e7(item.latitude_deg), e7(item.longitude_deg)
        if not math.isfinite(item.latitude_deg) or abs(lat) > 900_000_000:
            return MissionResult.INVALID_PARAM5_X
        if not math.isfinite(item.longitude_deg) or abs(lon) > 1_800_000_000:
            return MissionResult.INVALID_PARAM6_Y
        if math.isnan(item.altitude_m) or abs(f32(item.altitude_m)) >= LOCATION_ALT_MAX_M:
            return MissionResult.INVALID_PARAM7
        if item.frame not in LOCATION_FRAMES:
            return MissionResult.UNSUPPORTED_FRAME
    return MissionResult.ACCEPTED


def stored_mission_item(item: MissionItem) -> MissionItem:
    """`item` (accepted by `check_mission_item`) as ArduPlane reads it back."""
    p1, p2, p3, p4 = _PACKERS[item.command](item)
    if item.command in LOCATION_COMMANDS:
        frame = LOCATION_FRAMES[item.frame]
        lat, lon = e7(item.latitude_deg) / 1e7, e7(item.longitude_deg) / 1e7
        alt = stored_altitude_m(item.altitude_m)
    elif item.command == MavCmd.DO_DIGICAM_CONTROL:
        # x and y are not a position here: shooting_cmd and cmd_id, one byte each.
        frame, lat, lon, alt = MavFrame.GLOBAL, u8(item.latitude_deg), u8(item.longitude_deg), 0.0
    else:
        frame, lat, lon, alt = MavFrame.GLOBAL, 0.0, 0.0, 0.0
    return MissionItem(
        seq=item.seq,
        frame=frame,
        command=item.command,
        param1=p1,
        param2=p2,
        param3=p3,
        param4=p4,
        latitude_deg=lat,
        longitude_deg=lon,
        altitude_m=alt,
        autocontinue=True,
        current=False,
    )


Params = tuple[float, float, float, float]


def _waypoint(item: MissionItem) -> Params:
    # ArduPlane: acceptance radius (param2) in the low byte of p1, pass-by (param3) in the
    # high byte, each limited to 255 m; the hold time (param1) and yaw are not kept.
    acceptance, passby = min(0xFF, u16(item.param2)), min(0xFF, u16(item.param3))
    return 0.0, float(acceptance), float(passby), 0.0


def _loiter_unlim(item: MissionItem) -> Params:
    radius = u16(abs(item.param3))
    return 0.0, 0.0, float(-radius if item.param3 < 0 else radius), 0.0


def _loiter_turns(item: MissionItem) -> Params:
    turns = u16(min(255.0, item.param1)) & 0xFF
    magnitude = abs(f32(item.param3))
    if magnitude <= 255:
        radius = float(u8(magnitude))
    else:  # stored divided by 10, with a flag to multiply it back
        radius = float(u8(min(255.0, f32(magnitude * 0.1)))) * 10.0
    radius = -radius if item.param3 < 0 else radius
    return float(turns), 0.0, radius, 1.0 if item.param4 > 0 else 0.0


def _loiter_time(item: MissionItem) -> Params:
    ccw = -1.0 if item.param3 < 0 else 1.0
    return float(u16(item.param1)), 0.0, ccw, 1.0 if item.param4 > 0 else 0.0


def _land(item: MissionItem) -> Params:
    ccw = not math.isnan(item.param4) and item.param4 < 0
    return float(u16(item.param1)), 0.0, 0.0, -1.0 if ccw else 1.0


def _p1(item: MissionItem) -> Params:
    return float(u16(item.param1)), 0.0, 0.0, 0.0


def _loiter_to_alt(item: MissionItem) -> Params:
    radius = u16(abs(item.param2))
    return 0.0, float(-radius if item.param2 < 0 else radius), 0.0, 1.0 if item.param4 > 0 else 0.0


def _nothing(_item: MissionItem) -> Params:
    return 0.0, 0.0, 0.0, 0.0


def _floats(count: int) -> Callable[[MissionItem], Params]:
    def pack(item: MissionItem) -> Params:
        values = [f32(v) for v in item.params[:count]] + [0.0] * (4 - count)
        return values[0], values[1], values[2], values[3]

    return pack


def _nav_delay(item: MissionItem) -> Params:
    return f32(item.param1), float(i8(item.param2)), float(i8(item.param3)), float(i8(item.param4))


def _condition_yaw(item: MissionItem) -> Params:
    return f32(item.param1), f32(item.param2), float(i8(item.param3)), float(u8(item.param4))


def _do_jump(item: MissionItem) -> Params:
    return float(u16(item.param1)), float(i16(item.param2)), 0.0, 0.0


def _change_speed(item: MissionItem) -> Params:
    # Change_Speed_Command: uint8 speed_type, float target_ms, float throttle_pct.
    return float(u8(item.param1)), f32(item.param2), f32(item.param3), 0.0


def _relay(item: MissionItem) -> Params:
    return float(u8(item.param1)), float(u8(item.param2)), 0.0, 0.0


def _servo(item: MissionItem) -> Params:
    return float(u16(item.param1)), float(u16(item.param2)), 0.0, 0.0


def _digicam_control(item: MissionItem) -> Params:
    return (
        float(u8(item.param1)),
        float(u8(item.param2)),
        float(i8(item.param3)),
        float(u8(item.param4)),
    )


def _cam_trigg_dist(item: MissionItem) -> Params:
    return f32(item.param1), 0.0, float(u8(item.param3)), 0.0


def _gripper(item: MissionItem) -> Params:
    return float(u8(item.param1)), float(u8(item.param2)), 0.0, 0.0


# Per command, what mission_cmd_to_mavlink_int gives back of the params; a command not
# here is one ArduPlane refuses (MAV_MISSION_UNSUPPORTED). NAV_SPLINE_WAYPOINT is among
# them: ArduPlane's mavlink_int_to_mission_cmd refuses it.
_PACKERS: dict[int, Callable[[MissionItem], Params]] = {
    MavCmd.NAV_WAYPOINT: _waypoint,
    MavCmd.NAV_LOITER_UNLIM: _loiter_unlim,
    MavCmd.NAV_LOITER_TURNS: _loiter_turns,
    MavCmd.NAV_LOITER_TIME: _loiter_time,
    MavCmd.NAV_RETURN_TO_LAUNCH: _nothing,
    MavCmd.NAV_LAND: _land,
    MavCmd.NAV_TAKEOFF: _p1,
    MavCmd.NAV_CONTINUE_AND_CHANGE_ALT: _p1,
    MavCmd.NAV_LOITER_TO_ALT: _loiter_to_alt,
    MavCmd.NAV_DELAY: _nav_delay,
    MavCmd.CONDITION_DELAY: _floats(1),
    MavCmd.CONDITION_DISTANCE: _floats(1),
    MavCmd.CONDITION_YAW: _condition_yaw,
    MavCmd.DO_JUMP: _do_jump,
    MavCmd.DO_CHANGE_SPEED: _change_speed,
    MavCmd.DO_SET_HOME: _p1,
    MavCmd.DO_SET_RELAY: _relay,
    MavCmd.DO_SET_SERVO: _servo,
    MavCmd.DO_LAND_START: _nothing,
    MavCmd.DO_SET_ROI: _p1,
    MavCmd.DO_DIGICAM_CONTROL: _digicam_control,
    MavCmd.DO_MOUNT_CONTROL: _floats(3),
    MavCmd.DO_SET_CAM_TRIGG_DIST: _cam_trigg_dist,
    MavCmd.DO_FENCE_ENABLE: _p1,
    MavCmd.DO_PARACHUTE: _p1,
    MavCmd.DO_GRIPPER: _gripper,
    MavCmd.DO_AUTOTUNE_ENABLE: _p1,
}
SUPPORTED_MISSION_COMMANDS = frozenset(_PACKERS)


def stored_home(home: MissionItem) -> MissionItem:
    """Seq 0 as ArduPilot answers it: AHRS home as a NAV_WAYPOINT, absolute altitude."""
    return replace(stored_mission_item(replace(home, seq=0, frame=MavFrame.GLOBAL)), seq=0)


# -- fence items -------------------------------------------------------------------------


def check_fence_item(item: MissionItem) -> MissionResult:
    """convert_MISSION_ITEM_INT_to_AC_PolyFenceItem's answer to one fence item: a vertex
    count above 255 is MAV_MISSION_INVALID_PARAM1 (ArduPlane 4.7 answers 255.5 so)."""
    if item.frame not in FENCE_FRAMES:
        return MissionResult.UNSUPPORTED_FRAME
    if item.command not in FENCE_COMMANDS:
        return MissionResult.UNSUPPORTED
    if item.command in FENCE_POLYGONS and f32(item.param1) > AP_FENCE_MAX_VERTICES:
        return MissionResult.INVALID_PARAM1
    return MissionResult.ACCEPTED


def check_fence(items: tuple[MissionItem, ...]) -> MissionResult:
    """AC_PolyFence_loader::write_fence over a whole upload, run when its last item is
    in: MAV_MISSION_ERROR refuses the upload when validate_fence fails ("Fence validation
    failed": a polygon of fewer than 3 vertices, or whose count or kind changes inside it,
    cut short, a circle of radius below FLT_EPSILON, two return points, a bad position)
    or when it needs more than the fence storage ("Fence exceeds storage size"). A polygon
    whose edges cross is taken: ArduPlane 4.7 stores a bow tie as it came."""
    i = 0
    return_points = 0
    while i < len(items):
        item = items[i]
        if item.command in FENCE_POLYGONS:
            count = u8(item.param1)
            run = items[i : i + count]
            if count < 3 or len(run) < count:
                return MissionResult.ERROR  # "Invalid vertex count", "Incorrect item count"
            if any(r.command != item.command or u8(r.param1) != count for r in run):
                return MissionResult.ERROR  # "Received incorrect vertex type", "Unexpected..."
            i += count
            continue
        if item.command in FENCE_CIRCLES and not f32(item.param1) >= _FLT_EPSILON:
            return MissionResult.ERROR  # "Non-positive circle radius"
        if item.command == MavCmd.NAV_FENCE_RETURN_POINT:
            return_points += 1
            if return_points > 1:
                return MissionResult.ERROR  # "Multiple return points"
        i += 1
    for item in items:
        if abs(e7(item.latitude_deg)) > 900_000_000 or abs(e7(item.longitude_deg)) > 1_800_000_000:
            return MissionResult.ERROR  # "Bad lat or lon"
    if ardupilot_fence_bytes(items) > AP_FENCE_STORAGE_BYTES:
        return MissionResult.ERROR  # "Fence exceeds storage size"
    return MissionResult.ACCEPTED


def fence_total(items: tuple[MissionItem, ...]) -> int:
    """FENCE_TOTAL after write_fence: the polygons' vertices and the circles, plus 2 (the
    old protocol's return point and closing point), or 0 below 3; return points do not
    count. ArduPlane 4.7 sets 53 for 51 circles."""
    total = sum(item.command in FENCE_POLYGONS or item.command in FENCE_CIRCLES for item in items)
    return total + 2 if total >= 3 else 0


def stored_fence_item(item: MissionItem) -> MissionItem:
    """A fence item as get_item_as_mission_item answers it: command, param1 (a polygon's
    vertex count as a byte; a circle's radius as a float32, which ArduPilot 4.7 stores
    whole or not, where earlier versions kept one within 0.001 m above a whole number as
    that number) and the position; frame, z, autocontinue 0."""
    if item.command in FENCE_POLYGONS:
        param1 = float(u8(item.param1))
    elif item.command in FENCE_CIRCLES:
        param1 = f32(item.param1)
    else:
        param1 = 0.0
    return MissionItem(
        seq=item.seq,
        frame=MavFrame.GLOBAL,
        command=item.command,
        param1=param1,
        latitude_deg=e7(item.latitude_deg) / 1e7,
        longitude_deg=e7(item.longitude_deg) / 1e7,
        altitude_m=0.0,
        autocontinue=False,
        current=False,
    )

"""What ArduPlane takes of an uploaded item and what it keeps: the vehicle side's checks
(the results it refuses an item or a fence with) over `MissionItem`, and the items as a
ground station reads them back.

What an item becomes once stored is ArduPilot's profile's packer
(`mission_planner.firmware.ardupilot`, through `ArduPilotRules.stored`), the same one the
ground side verifies by; the fence's storage rules (vertex count a byte, the bytes a fence
takes, the 672 bytes there are) are `mission_planner.link.transfer`'s. Here are only the
refusals: AP_Mission's mavlink_int_to_mission_cmd (sanity_check_params, the location's
range and frame) and AC_PolyFence_loader's validate_fence.
"""

from __future__ import annotations

import math
from dataclasses import replace

from mission_planner.firmware import ardupilot
from mission_planner.firmware.ardupilot import (
    AP_FENCE_MAX_VERTICES,
    AP_FENCE_STORAGE_BYTES,
    AP_FENCE_VERTEX_BYTES,
)
from mission_planner.firmware.ardupilot import fence_bytes as ardupilot_fence_bytes
from mission_planner.firmware.storage import FENCE_CIRCLES as _CIRCLE_COMMANDS
from mission_planner.firmware.storage import FENCE_POLYGONS as _POLYGON_COMMANDS
from mission_planner.firmware.storage import U8, f32
from mission_planner.link.mavlink import MissionResult, MissionType
from mission_planner.link.transfer import ArduPilotRules
from mission_planner.mission.model import MavCmd, MavFrame, MissionItem

_ARDUPLANE = ArduPilotRules(fixed_wing=True)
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
# The frames mavlink_int_to_mission_cmd takes for a location: those and MAV_FRAME_MISSION.
LOCATION_FRAMES = FENCE_FRAMES | {MavFrame.MISSION}


def e7(value_deg: float) -> int:
    """A latitude or longitude as MISSION_ITEM_INT's x/y carry it."""
    return round(value_deg * 1e7) if math.isfinite(value_deg) else 0


def u8(value: float) -> int:
    return int(U8.stored(value))


# -- mission items -----------------------------------------------------------------------


def check_mission_item(item: MissionItem) -> MissionResult:
    """MAV_MISSION_ACCEPTED, or the result ArduPlane's mavlink_int_to_mission_cmd refuses
    `item` with."""
    params = item.params
    nan_ok = {3} if item.command in NAN_ALLOWED_PARAM4 else set()
    for i, value in enumerate(params):
        if math.isinf(value) or (math.isnan(value) and i not in nan_ok):
            return INVALID_PARAM[i]
    if item.command not in SUPPORTED_MISSION_COMMANDS:
        return MissionResult.UNSUPPORTED
    if item.command in ardupilot.LOCATION_COMMANDS:
        lat, lon = e7(item.latitude_deg), e7(item.longitude_deg)
        if not math.isfinite(item.latitude_deg) or abs(lat) > 900_000_000:
            return MissionResult.INVALID_PARAM5_X
        if not math.isfinite(item.longitude_deg) or abs(lon) > 1_800_000_000:
            return MissionResult.INVALID_PARAM6_Y
        altitude = f32(item.altitude_m)
        if math.isnan(altitude) or abs(altitude) >= ardupilot.LOCATION_ALT_MAX_M:
            return MissionResult.INVALID_PARAM7
        if item.frame not in LOCATION_FRAMES:
            return MissionResult.UNSUPPORTED_FRAME
    return MissionResult.ACCEPTED


def stored_mission_item(item: MissionItem) -> MissionItem:
    """`item` (accepted by `check_mission_item`) as ArduPlane reads it back."""
    return replace(_ARDUPLANE.stored(item, MissionType.MISSION), current=False)


# The commands ArduPlane's mavlink_int_to_mission_cmd converts (of those ArduPilot's
# profile knows); any other is MAV_MISSION_UNSUPPORTED. NAV_SPLINE_WAYPOINT is not among
# them: ArduPlane refuses it.
SUPPORTED_MISSION_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_RETURN_TO_LAUNCH,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_CONTINUE_AND_CHANGE_ALT,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_DELAY,
        MavCmd.CONDITION_DELAY,
        MavCmd.CONDITION_DISTANCE,
        MavCmd.CONDITION_YAW,
        MavCmd.DO_JUMP,
        MavCmd.DO_CHANGE_SPEED,
        MavCmd.DO_SET_HOME,
        MavCmd.DO_SET_RELAY,
        MavCmd.DO_SET_SERVO,
        MavCmd.DO_LAND_START,
        MavCmd.DO_SET_ROI,
        MavCmd.DO_DIGICAM_CONTROL,
        MavCmd.DO_MOUNT_CONTROL,
        MavCmd.DO_SET_CAM_TRIGG_DIST,
        MavCmd.DO_FENCE_ENABLE,
        MavCmd.DO_PARACHUTE,
        MavCmd.DO_GRIPPER,
        MavCmd.DO_AUTOTUNE_ENABLE,
    }
)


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
    vertex count as a byte; a circle's radius as a float32) and the position; frame, z,
    autocontinue 0."""
    return replace(_ARDUPLANE.stored(item, MissionType.FENCE), current=False)

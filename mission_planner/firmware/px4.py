"""PX4's profile: what it keeps of an uploaded item (the dataman's mission_item_s), its
numbering (the mission from seq 0) and its autopilot id.

The storage rules are read from src/modules/mavlink/mavlink_mission.cpp:
parse_mavlink_mission_item (what is kept in mission_item_s,
src/modules/navigator/navigation.h) and format_mavlink_mission_item (what is read back);
send_mission_item for the geofence (mission_fence_point_s) and rally points.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as _dialect  # enum values only

from mission_planner.firmware.params import SPEED_WHY, ParamKind, kinds
from mission_planner.firmware.profile import Firmware
from mission_planner.firmware.storage import (
    ABOVE_0,
    ALL_AS_SENT,
    AS_SENT,
    FENCE,
    FRAME_GLOBAL_INT,
    FRAME_MISSION,
    I16,
    NONE_KEPT,
    NOT_KEPT,
    U16,
    Keep,
    Kept,
    Params,
    cmd,
    f32,
)


def _yaw(value: float) -> float:
    # yaw = wrap_2pi(radians(param4)); param4 = degrees(yaw).
    return value if math.isnan(value) else value % 360.0


def _vertices(value: float) -> float:
    return U16.stored(_half_up(value))  # (uint16_t)(p1 + 0.5f)


def _half_up(value: float) -> float:
    return f32(np.float32(value) + np.float32(0.5))


# Degrees -> radians -> degrees in float32 moves an angle by up to this much.
_YAW = Keep(_yaw, how="an angle, wrapped to 0..360", angle=True, angle_tol_deg=1e-3)
_VERTICES = Keep(_vertices, lambda v: U16.fits(_half_up(v)), how="rounded to a whole number")
# Params of the commands with a position: format_mavlink_mission_item sets the others to 0.
POSITION_PARAMS: dict[int, Params] = {
    cmd(name): params
    for name, params in {
        "NAV_WAYPOINT": (AS_SENT, AS_SENT, NOT_KEPT, _YAW),
        "NAV_LOITER_UNLIM": (NOT_KEPT, NOT_KEPT, AS_SENT, _YAW),
        "NAV_LOITER_TIME": (AS_SENT, ABOVE_0, AS_SENT, ABOVE_0),
        "NAV_LAND": (NOT_KEPT, U16, NOT_KEPT, _YAW),
        "NAV_TAKEOFF": (NOT_KEPT, NOT_KEPT, NOT_KEPT, _YAW),
        "NAV_LOITER_TO_ALT": (ABOVE_0, AS_SENT, NOT_KEPT, ABOVE_0),
        "NAV_VTOL_TAKEOFF": (NOT_KEPT, NOT_KEPT, NOT_KEPT, _YAW),
        "NAV_VTOL_LAND": (NOT_KEPT, NOT_KEPT, NOT_KEPT, _YAW),
        "NAV_FENCE_RETURN_POINT": NONE_KEPT,
        "NAV_FENCE_POLYGON_VERTEX_INCLUSION": (_VERTICES, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "NAV_FENCE_POLYGON_VERTEX_EXCLUSION": (_VERTICES, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "NAV_FENCE_CIRCLE_INCLUSION": (AS_SENT, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "NAV_FENCE_CIRCLE_EXCLUSION": (AS_SENT, NOT_KEPT, NOT_KEPT, NOT_KEPT),
        "NAV_RALLY_POINT": NONE_KEPT,
    }.items()
}  # fmt: skip
_DO_JUMP = cmd("DO_JUMP")


# The parameters a mission relies on (mission.param).
PARAM_KINDS: dict[str, ParamKind] = kinds(
    ParamKind(
        key="airspeed_max",
        names=("FW_AIRSPD_MAX",),
        scales=(1.0,),
        rule="at_least",
        why=SPEED_WHY,
    ),
    ParamKind(
        key="airspeed_min",
        names=("FW_AIRSPD_MIN",),
        scales=(1.0,),
        rule="at_most",
        why=SPEED_WHY,
    ),
    ParamKind(
        key="roll_limit",
        names=("FW_R_LIM",),
        scales=(1.0,),
        rule="at_least",
        why="the bank limit the mission's flight was validated with",
    ),
    ParamKind(
        key="rtl_altitude",
        names=("RTL_RETURN_ALT",),
        scales=(1.0,),
        rule="at_least",
        why="RTL flies home at this height above home",
    ),
    ParamKind(
        key="takeoff_land_req",
        names=("MIS_TKO_LAND_REQ",),
        scales=(1.0,),
        rule="at_most",
        why="PX4's mission check rejects a mission without the take-off or landing this "
        "requires (a fixed-wing's default 2: a landing): the upload is taken, but the "
        "mission cannot be started",
    ),
    ParamKind(
        key="loiter_radius",
        names=("NAV_LOITER_RAD",),
        scales=(1.0,),
        rule="at_least",
        why="PX4 circles a waypoint it reached more than NAV_FW_ALT_RAD off its altitude, "
        "and ends a mission without an ending item, at this radius: it cannot fly one "
        "tighter than its turn radius",
    ),
    ParamKind(
        key="climb_rate",
        names=("FW_T_CLMB_R_SP",),
        scales=(1.0,),
        rule="at_least",
        why="PX4 climbs no faster than this between waypoints, and reaches each one's "
        "altitude NAV_LOITER_RAD before it: slower, it arrives low and circles for height",
    ),
    ParamKind(
        key="climb_max",
        names=("FW_T_CLMB_MAX",),
        scales=(1.0,),
        rule="at_least",
        why="TECS never demands a faster climb than this (nor than FW_T_CLMB_R_SP)",
    ),
    ParamKind(
        key="sink_rate",
        names=("FW_T_SINK_R_SP",),
        scales=(1.0,),
        rule="at_least",
        why="PX4 descends no faster than this between waypoints: slower, it arrives "
        "high and circles to lose height",
    ),
    ParamKind(
        key="sink_max",
        names=("FW_T_SINK_MAX",),
        scales=(1.0,),
        rule="at_least",
        why="TECS never demands a faster descent than this",
    ),
)
# PX4 v1.15 defaults (src/modules/fw_pos_control/fw_path_navigation_params.c,
# src/modules/navigator/navigator_params.c, mission_params.c, rtl_params): what the flight
# model reads, and what mission.param's needs start from (a need is never below the
# default, so mission.param only ever asks for more than the firmware has out of the box).
DEFAULTS: dict[str, float] = {
    "NAV_ACC_RAD": 10.0,
    "NAV_LOITER_RAD": 80.0,
    "FW_T_CLMB_R_SP": 3.0,
    "FW_T_CLMB_MAX": 5.0,
    "FW_T_SINK_R_SP": 2.0,
    "FW_T_SINK_MAX": 5.0,
    "NAV_FW_ALT_RAD": 10.0,
    "MIS_YAW_ERR": 12.0,
    "NPFG_PERIOD": 10.0,
    "NPFG_DAMPING": 0.7,
    "NPFG_LB_PERIOD": 1.0,
    "NPFG_UB_PERIOD": 1.0,
    "NPFG_ROLL_TC": 0.5,
    "NPFG_SW_DST_MLT": 0.32,
    "NPFG_PERIOD_SF": 1.5,
    "FW_R_LIM": 50.0,
    "FW_P_LIM_MAX": 30.0,
    "FW_T_ALT_TC": 5.0,
    "FW_T_VERT_ACC": 7.0,
    "FW_T_HRATE_FF": 0.3,
    "FW_TKO_PITCH_MIN": 10.0,
    "FW_TKO_AIRSPD": -1.0,
    "FW_AIRSPD_MIN": 10.0,
    "FW_AIRSPD_MAX": 20.0,
    "RTL_RETURN_ALT": 60.0,
    "RTL_DESCEND_ALT": 30.0,
}


def acceptance_m(nav_acc_rad_m: float, switch_distance_m: float) -> float:
    """Navigator's horizontal acceptance for a fixed-wing waypoint: the larger of
    NAV_ACC_RAD and the position controller's switch distance (param2 is not used)."""
    return max(nav_acc_rad_m, switch_distance_m)


# -- NAV_LOITER_TO_ALT (src/modules/navigator/mission_block.cpp:
# is_mission_item_reached_or_completed, mission_item_to_position_setpoint), read, not
# copied: the altitude setpoint is the current altitude until the aircraft is within
# NAV_ACC_RAD + the loiter radius of the centre, then the item's; reached within
# NAV_FW_ALT_RAD of it; with param1 (heading required) and the next waypoint more than 1.2
# radii from the centre, left when the course is within MIS_YAW_ERR of the bearing to it;
# with param4 (xtrack) the next leg starts at the tangent point of the circle towards
# it. TECS climbs at its reference rate, FW_T_CLMB_R_SP.


def loiter_exit_margin_deg(
    center_to_next_m: float, radius_m: float, yaw_error_deg: float = DEFAULTS["MIS_YAW_ERR"]
) -> float:
    """How far off the bearing to the next waypoint the course may be for PX4 to leave a
    NAV_LOITER_TO_ALT that requires its heading; inf (at once) when the next waypoint is
    within 1.2 radii of the centre."""
    return math.inf if center_to_next_m <= 1.2 * radius_m else yaw_error_deg


def loiter_climb_rate_m_s(values: Mapping[str, float]) -> float:
    """TECS's reference climb rate in the loiter, FW_T_CLMB_R_SP."""
    return float(values.get("FW_T_CLMB_R_SP", DEFAULTS["FW_T_CLMB_R_SP"]))


def loiter_sink_rate_m_s(values: Mapping[str, float]) -> float:
    """TECS's reference sink rate in a loiter below the aircraft, FW_T_SINK_R_SP (the
    altitude reference's rate limit; FW_T_SINK_MAX bounds the demand, not the reference)."""
    return float(values.get("FW_T_SINK_R_SP", DEFAULTS["FW_T_SINK_R_SP"]))


def loiter_radius_value(turn_radius_min_m: float) -> float:
    """NAV_LOITER_RAD as mission.param sets it: no tighter than the turn radius (whole
    metres up), never below the default."""
    return max(DEFAULTS["NAV_LOITER_RAD"], float(math.ceil(turn_radius_min_m)))


def leg_rate_values(
    speed_m_s: float, legs: Iterable[tuple[float, float]], turn_radius_min_m: float
) -> dict[str, float]:
    """The climb and sink rates mission.param sets for `legs` (each its horizontal length
    and height change, metres) as PX4 flies them: its altitude setpoint slopes along a leg
    to reach the next waypoint's altitude max(NAV_ACC_RAD, NAV_LOITER_RAD) before it (at
    most half the leg early), so a leg's rate is V dh / (d - that lead). Each is rounded up
    to 0.1 m/s and never below PX4's default; FW_T_CLMB_MAX and FW_T_SINK_MAX no lower than
    the setpoints. The sink setpoint is also the rate a NAV_LOITER_TO_ALT below the
    aircraft descends at (`loiter_sink_rate_m_s`)."""
    lead = max(DEFAULTS["NAV_ACC_RAD"], loiter_radius_value(turn_radius_min_m))
    climb = sink = 0.0
    for d, dh in legs:
        if d <= 0.0:
            continue
        rate = speed_m_s * abs(dh) / max(d - lead, 0.5 * d)
        climb, sink = (max(climb, rate), sink) if dh > 0 else (climb, max(sink, rate))

    def at_least(key: str, rate: float) -> float:
        return max(DEFAULTS[key], math.ceil(rate * 10.0 - 1e-9) / 10.0)

    climb_sp, sink_sp = at_least("FW_T_CLMB_R_SP", climb), at_least("FW_T_SINK_R_SP", sink)
    return {
        "FW_T_CLMB_R_SP": climb_sp,
        "FW_T_CLMB_MAX": max(at_least("FW_T_CLMB_MAX", 0.0), climb_sp),
        "FW_T_SINK_R_SP": sink_sp,
        "FW_T_SINK_MAX": max(at_least("FW_T_SINK_MAX", 0.0), sink_sp),
    }


@dataclass(frozen=True)
class Px4Profile:
    """PX4 (dataman mission_item_s): positions as double degrees and float32 altitude,
    exact; the params each command with a position keeps (yaw in radians), and all four of
    a MAV_FRAME_MISSION item; geofence items come back in MAV_FRAME_GLOBAL_INT with
    autocontinue 0."""

    firmware: Firmware = Firmware.PX4
    name: str = "PX4"
    autopilot: int = int(_dialect.MAV_AUTOPILOT_PX4)
    flight_model: str = "px4"
    home_at_0: bool = False
    param_kinds: Mapping[str, ParamKind] = field(default_factory=lambda: PARAM_KINDS)
    param_defaults: Mapping[str, float] = field(default_factory=lambda: DEFAULTS)
    max_acceptance_radius_m: float = math.inf
    own_switch_distance: bool = True  # NPFG: 0.32 x ground speed x period x damping
    # FixedWingModeManager::control_auto_takeoff climbs along the line from where it
    # started rolling towards the item, unless the item is exactly on the launch point.
    takeoff_toward_item: bool = True
    loiter_alt_reached_m: float = DEFAULTS["NAV_FW_ALT_RAD"]
    loiter_exit_from_tangent: bool = True

    def loiter_exit_margin_deg(
        self, center_to_next_m: float, radius_m: float, swept_rad: float
    ) -> float:
        return loiter_exit_margin_deg(center_to_next_m, radius_m)

    def loiter_climb_rate_m_s(self, values: Mapping[str, float]) -> float:
        return loiter_climb_rate_m_s(values)

    def loiter_sink_rate_m_s(self, values: Mapping[str, float]) -> float:
        return loiter_sink_rate_m_s(values)

    def loiter_sink_values(self, speed_m_s: float, max_dive_deg: float) -> dict[str, float]:
        return {}  # mission.param raises FW_T_SINK_R_SP for the legs only (leg_rate_values)

    def leg_rate_values(
        self, speed_m_s: float, legs: Iterable[tuple[float, float]], turn_radius_min_m: float
    ) -> dict[str, float]:
        return leg_rate_values(speed_m_s, legs, turn_radius_min_m)

    def kept(self, command: int, frame: int, mission_type: int, *, fixed_wing: bool) -> Kept:
        if frame == FRAME_MISSION:
            if command == _DO_JUMP:  # do_jump_mission_index, do_jump_repeat_count
                return Kept(params=(I16, U16, AS_SENT, AS_SENT))
            return Kept()
        params = POSITION_PARAMS.get(command, ALL_AS_SENT)
        if mission_type == FENCE:
            # send_mission_item copies command, frame, position and radius into a zeroed
            # mission_item_s: relative altitude and autocontinue are lost.
            return Kept(params=params, frame=FRAME_GLOBAL_INT, autocontinue=False)
        return Kept(params=params)


PROFILE = Px4Profile()

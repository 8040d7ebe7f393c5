"""ArduPlane's flight rules that the SITL vehicle applies to the validation flight: which
DO_CHANGE_SPEED it honours, the airspeed it holds, when a waypoint counts as reached, the
radius it loiters on. Pure functions of mission items, parameters and the air.

Speeds are equivalent airspeeds (EAS), as ArduPlane's TECS holds them; the flight holds
true airspeed, TAS = EAS / sqrt(sigma) at the aircraft's altitude (ISA, `density_ratio`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

from flightsim.route import Route
from mission_planner.atmosphere import density_ratio, eas_from_tas, tas_from_eas
from mission_planner.mission.model import MavCmd, MissionItem
from mission_planner.path.ending import commanded_loiter_radius_m
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import SimulationSpec

SPEED_TYPE_AIRSPEED = 0  # DO_CHANGE_SPEED param1 (SPEED_TYPE_AIRSPEED)
SPEED_DEFAULT = -2.0  # DO_CHANGE_SPEED param2 -2: back to AIRSPEED_CRUISE
LOITER_RADIUS_DEFAULT_M = 60.0  # ArduPlane/config.h LOITER_RADIUS_DEFAULT
# The loiter commands and the param (1-based) that holds their radius on read-back.
LOITER_RADIUS_PARAM = {
    MavCmd.NAV_LOITER_UNLIM: 3,
    MavCmd.NAV_LOITER_TURNS: 3,
    MavCmd.NAV_LOITER_TO_ALT: 2,
}


def eas2tas(altitude_amsl_m: float) -> float:
    """TAS / EAS at an altitude in the ISA atmosphere (AHRS get_EAS2TAS)."""
    return 1.0 / math.sqrt(density_ratio(altitude_amsl_m))


def scenario_params(scenario: Scenario, spec: SimulationSpec) -> dict[str, float]:
    """The parameters an operator sets for the scenario's aircraft, over ArduPlane's
    defaults: cruise at the scenario's speed (as EAS at the start's altitude), an airspeed
    range that holds it, and the bank limit the flight is validated with. ArduPlane's
    defaults (12 m/s cruise, 9..22 m/s) would not keep a 45 m/s Cessna in the air."""
    start_alt = float(scenario.start[2]) * scenario.scale
    cruise_tas = scenario.vehicle.cruise_speed_m_s
    cruise_eas = round(eas_from_tas(cruise_tas, start_alt), 2)
    return {
        "AIRSPEED_CRUISE": cruise_eas,
        # Whole m/s (AP_Int16), so that the planned cruise is inside at any altitude above
        # sea level (there EAS <= TAS); ArduPlane's own 9 and 22 where they already do.
        "AIRSPEED_MIN": float(min(9, math.floor(cruise_eas))),
        "AIRSPEED_MAX": float(max(22, math.ceil(cruise_tas))),
        "ROLL_LIMIT_DEG": spec.max_bank_deg,
    }


def speed_change_honoured(item: MissionItem, params: Mapping[str, float]) -> bool:
    """Whether ArduPlane's do_change_speed takes this DO_CHANGE_SPEED's airspeed: -2 (back
    to cruise), or a target within AIRSPEED_MIN..AIRSPEED_MAX, both ends included
    (ArduPlane/commands_logic.cpp). Others are ignored, silently."""
    if item.command != MavCmd.DO_CHANGE_SPEED or round(item.param1) != SPEED_TYPE_AIRSPEED:
        return False
    if item.param2 == SPEED_DEFAULT:
        return True
    return params["AIRSPEED_MIN"] <= item.param2 <= params["AIRSPEED_MAX"]


def target_airspeed_eas(speed_m_s: float, params: Mapping[str, float]) -> float:
    """The EAS TECS is given for a speed command: new_airspeed_cm = speed * 100 (whole
    centimetres per second), limited to AIRSPEED_MAX (calc_airspeed_errors)."""
    centimetres = math.trunc(speed_m_s * 100.0)
    return min(centimetres / 100.0, params["AIRSPEED_MAX"])


NOT_AN_AIRSPEED = -1.0  # a DO_CHANGE_SPEED type no reader takes: the item stays, unflown


def mission_for_flight(
    items: Sequence[MissionItem], params: Mapping[str, float]
) -> tuple[MissionItem, ...]:
    """The stored mission as ArduPlane will fly it, for `route_from_mission` (which reads a
    DO_CHANGE_SPEED of type airspeed as EAS): each honoured DO_CHANGE_SPEED as its target
    (in whole cm/s, limited to AIRSPEED_MAX; -2 as AIRSPEED_CRUISE), the others, and those
    of ground speed or throttle only (MIN_GROUNDSPEED, TRIM_THROTTLE: not modelled), kept
    in place as no airspeed at all, so that the items stay numbered 0..n-1."""
    cruise = target_airspeed_eas(params["AIRSPEED_CRUISE"], params)
    out: list[MissionItem] = []
    for item in items:
        if item.command == MavCmd.DO_CHANGE_SPEED:
            if speed_change_honoured(item, params):
                target = cruise if item.param2 == SPEED_DEFAULT else item.param2
                item = replace(item, param2=target_airspeed_eas(target, params))
            else:
                item = replace(item, param1=NOT_AN_AIRSPEED)
        out.append(item)
    return tuple(out)


def cruise_route(route: Route, items: Sequence[MissionItem], params: Mapping[str, float]) -> Route:
    """`route` with the legs before the first honoured DO_CHANGE_SPEED flown at
    AIRSPEED_CRUISE (EAS, as TAS at each leg's end) instead of the scenario's cruise
    (mode_auto_target_airspeed_cm: no new_airspeed_cm yet means AIRSPEED_CRUISE)."""
    changes = [
        item.seq
        for item in items
        if item.command == MavCmd.DO_CHANGE_SPEED and round(item.param1) == SPEED_TYPE_AIRSPEED
    ]
    first_change = min(changes, default=None)
    cruise = target_airspeed_eas(params["AIRSPEED_CRUISE"], params)
    speeds = list(route.speeds_m_s)
    for i in range(1, len(speeds)):
        seqs = route.seqs[i]
        if first_change is None or (seqs and min(seqs) < first_change):
            speeds[i] = tas_from_eas(cruise, float(route.points_m[i, 2]))
    speeds[0] = speeds[1]
    return replace(route, speeds_m_s=tuple(speeds))


def turn_distance_m(
    wp_radius_m: float, turn_angle_deg: float, *, eas2tas_ratio: float, l1_m: float
) -> float:
    """AP_L1_Control::turn_distance: WP_RADIUS scaled by (TAS/EAS)^2, no more than the L1
    distance, and shortened linearly for turns under 90 degrees."""
    distance_90 = min(wp_radius_m * eas2tas_ratio**2, l1_m)
    angle = abs(turn_angle_deg)
    return distance_90 if angle >= 90.0 else distance_90 * angle / 90.0


def waypoint_acceptance_m(
    item: MissionItem,
    params: Mapping[str, float],
    turn_angle_deg: float,
    *,
    eas2tas_ratio: float,
    l1_m: float,
) -> float:
    """Plane::verify_nav_wp: within this of the waypoint it is reached (the finish line
    aside). The item's own acceptance radius (stored in one byte), else the turn distance
    of WP_RADIUS when there is no pass-by distance, else 0."""
    if item.param2 > 0:
        return item.param2
    if item.param3 > 0:
        return 0.0
    return turn_distance_m(
        params["WP_RADIUS"], turn_angle_deg, eas2tas_ratio=eas2tas_ratio, l1_m=l1_m
    )


def turn_angle_deg(before: tuple[float, float], after: tuple[float, float]) -> float:
    """setup_turn_angle: the change of course (degrees, -180..180) from leg `before` to
    leg `after`, each (east, north)."""
    course_in = math.degrees(math.atan2(before[0], before[1]))
    course_out = math.degrees(math.atan2(after[0], after[1]))
    return (course_out - course_in + 180.0) % 360.0 - 180.0


def loiter_radius_m(item_radius_m: float, params: Mapping[str, float]) -> tuple[float, bool]:
    """Plane::update_loiter: the radius asked for and whether clockwise. A radius of 1 m
    or less means WP_LOITER_RAD (or 60 m when that is as small), its sign the direction."""
    if abs(item_radius_m) > 1.0:
        return abs(item_radius_m), item_radius_m >= 0
    wp_loiter = params["WP_LOITER_RAD"]
    radius = LOITER_RADIUS_DEFAULT_M if abs(wp_loiter) <= 1.0 else abs(wp_loiter)
    return radius, wp_loiter >= 0


def l1_loiter_radius_m(
    radius_m: float, params: Mapping[str, float], *, target_eas_m_s: float, eas2tas_ratio: float
) -> float:
    """AP_L1_Control::loiter_radius: the circle flown for a radius asked for. With
    NAVL1_LIM_BANK 0 (the default) it grows with altitude as (TAS/EAS)^2; with a bank
    limit, no tighter than that bank allows at the target airspeed (one implementation:
    `mission_planner.path.ending.commanded_loiter_radius_m`)."""
    return commanded_loiter_radius_m(
        radius_m,
        eas2tas=eas2tas_ratio,
        airspeed_eas_m_s=target_eas_m_s,
        loiter_bank_deg=params["NAVL1_LIM_BANK"],
    )


def rtl_radius_m(params: Mapping[str, float]) -> tuple[float, bool]:
    """RTL's circle: RTL_RADIUS when set (negative: counter-clockwise), else as LOITER,
    WP_LOITER_RAD (ArduPlane/Parameters.cpp, RTL_RADIUS)."""
    return loiter_radius_m(params["RTL_RADIUS"], params)

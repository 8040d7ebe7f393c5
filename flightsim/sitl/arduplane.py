"""ArduPlane's rules that the SITL vehicle applies to a mission before it flies it with the
validation flight's model (`flightsim.auto`): which DO_CHANGE_SPEED it honours and the
airspeed it then holds. How it navigates (acceptance, loiter and RTL radii) is the model's
(`flightsim.autopilot`), not written again here. Pure functions of items and parameters.

Speeds are equivalent airspeeds (EAS), as ArduPlane's TECS holds them; the flight holds
true airspeed, TAS = EAS / sqrt(sigma) at the aircraft's altitude (ISA, `density_ratio`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

from mission_planner.atmosphere import eas_from_tas
from mission_planner.mission.model import MavCmd, MissionItem
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import SimulationSpec

SPEED_TYPE_AIRSPEED = 0  # DO_CHANGE_SPEED param1 (SPEED_TYPE_AIRSPEED)
SPEED_DEFAULT = -2.0  # DO_CHANGE_SPEED param2 -2: back to AIRSPEED_CRUISE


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

"""The vehicle parameters a mission relies on (`mission.param`), per firmware, and the
check of a vehicle's values against them.

A mission file says where to fly; how the vehicle flies it is in its parameters. ArduPlane
ignores a DO_CHANGE_SPEED outside AIRSPEED_MIN..AIRSPEED_MAX (ArduPlane/commands_logic.cpp,
`do_change_speed`), banks no further than ROLL_LIMIT_DEG, and flies a loiter radius scaled
by (TAS/EAS)^2 unless NAVL1_LIM_BANK is set (libraries/AP_L1_Control, `loiter_radius`).
So the planner writes, beside the mission, the values the plan was checked and flown with;
`uavplan upload` reads the vehicle's and refuses a vehicle that would fly something else.

Each need has the firmware's names, newest first, with the scale of each (ArduPlane renamed
ARSPD_FBW_MAX to AIRSPEED_MAX and LIM_ROLL_CD, in centidegrees, to ROLL_LIMIT_DEG): the
vehicle is read under whichever name it has.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mission_planner.errors import InputError, MissionFileError
from mission_planner.fileio import write_text_atomic
from mission_planner.firmware import Firmware, profile_of
from mission_planner.firmware.params import Rule
from mission_planner.mission.formats.param_file import format_param_file, read_param_file
from mission_planner.mission.model import MavCmd, MavFrame, Mission, MissionItem
from mission_planner.world.scenario import Scenario

SPEED_TYPE_AIRSPEED = 0  # DO_CHANGE_SPEED param1: 0 airspeed, 1 ground speed


@dataclass(frozen=True, kw_only=True)
class ParamNeed:
    """A value the mission needs of one parameter (in the unit of `names[0]`)."""

    key: str
    names: tuple[str, ...]
    scales: tuple[float, ...]
    value: float
    rule: Rule
    why: str

    def met_by(self, vehicle_value: float, scale: float) -> bool:
        """Whether the vehicle's value (under a name of `scale`) meets the need."""
        wanted = self.value * scale
        tolerance = 1e-6 * max(1.0, abs(wanted))  # float32 storage on the vehicle
        if self.rule == "at_least":
            return vehicle_value >= wanted - tolerance
        if self.rule == "at_most":
            return vehicle_value <= wanted + tolerance
        if self.rule == "at_most_positive":  # where 0 (or less) switches the feature off
            return 0.0 < vehicle_value <= wanted + tolerance
        if self.rule == "equal":
            return abs(vehicle_value - wanted) <= tolerance
        bits = round(wanted)
        return (round(vehicle_value) & bits) == bits

    def describe(self, scale: float = 1.0) -> str:
        wanted = _number(self.value * scale)
        return {
            "at_least": f"at least {wanted}",
            "at_most": f"at most {wanted}",
            "at_most_positive": f"at most {wanted} and above 0",
            "equal": f"exactly {wanted}",
            "has_bits": f"bit(s) {wanted} set",
        }[self.rule]


def _need(firmware: Firmware, key: str, value: float) -> ParamNeed:
    kind = profile_of(firmware).param_kinds[key]
    return ParamNeed(
        key=key,
        names=kind.names,
        scales=kind.scales,
        value=float(value),
        rule=kind.rule,
        why=kind.why,
    )


def commanded_airspeeds_m_s(mission: Mission) -> tuple[float, ...]:
    """The airspeeds the mission's DO_CHANGE_SPEED items command (as sent: EAS)."""
    return tuple(
        item.param2
        for item in mission.items
        if item.command == MavCmd.DO_CHANGE_SPEED
        and round(item.param1) == SPEED_TYPE_AIRSPEED
        and item.param2 > 0
    )


def mission_needs(mission: Mission, scenario: Scenario) -> tuple[ParamNeed, ...]:
    """What the vehicle's parameters must be for it to fly `mission` as it was planned,
    checked and validated over `scenario`."""
    firmware = mission.firmware
    kinds = profile_of(firmware).param_kinds
    needs: list[ParamNeed] = []
    speeds = commanded_airspeeds_m_s(mission)
    if speeds:
        needs.append(_need(firmware, "airspeed_max", math.ceil(max(speeds))))
        needs.append(_need(firmware, "airspeed_min", math.floor(min(speeds))))
    needs.append(_need(firmware, "roll_limit", scenario.simulation.max_bank_deg))
    radius_min = scenario.vehicle.turn_radius_min_m
    if "loiter_bank" in kinds:
        needs.append(_need(firmware, "loiter_bank", scenario.vehicle.max_bank_deg))
    if "wp_radius" in kinds:
        needs.append(_need(firmware, "wp_radius", math.floor(radius_min)))
    home_m = mission.planned_home.altitude_m
    waypoints = [
        item
        for item in mission.items
        if item.command == MavCmd.NAV_WAYPOINT
        and item.frame in (MavFrame.GLOBAL, MavFrame.GLOBAL_RELATIVE_ALT)
    ]
    heights = [w.altitude_m - (home_m if w.frame == MavFrame.GLOBAL else 0.0) for w in waypoints]
    if heights:
        needs.append(_need(firmware, "rtl_altitude", math.ceil(max(heights))))
    if "alt_slope_min" in kinds:
        needs.append(_need(firmware, "alt_slope_min", alt_slope_min_m(heights)))
    if (mission.fence_circles or mission.fence_polygons) and "fence_enable" in kinds:
        needs.append(_need(firmware, "fence_enable", 1))
        needs.append(_need(firmware, "fence_type", 4))
    if "loiter_sink" in kinds and _descends_in_loiter(mission):
        v = scenario.vehicle
        values = profile_of(firmware).loiter_sink_values(v.cruise_speed_m_s, v.max_dive_deg)
        needs.extend(_need(firmware, "loiter_sink", value) for value in values.values())
    if "takeoff_land_req" in kinds:
        requirement = px4_takeoff_land_requirement(mission)
        if requirement is not None:
            needs.append(_need(firmware, "takeoff_land_req", requirement))
    if "loiter_radius" in kinds:
        needs.extend(
            _px4_height_needs(mission, scenario, waypoints, heights, _after_loiter(mission))
        )
    return tuple(needs)


def _after_loiter(mission: Mission) -> frozenset[int]:
    """The seqs of the waypoints that follow a NAV_LOITER_TO_ALT (its descent or climb
    is the loiter's, flown at its own rate, not the leg's)."""
    out, pending = set(), False
    for item in mission.items:
        if item.command == MavCmd.NAV_LOITER_TO_ALT:
            pending = True
        elif item.command == MavCmd.NAV_WAYPOINT and pending:
            out.add(item.seq)
            pending = False
    return frozenset(out)


def _descends_in_loiter(mission: Mission) -> bool:
    """A NAV_LOITER_TO_ALT after a waypoint: a land ending's descent (a take-off's climb
    comes before the first)."""
    seen = False
    for item in mission.items:
        seen = seen or item.command == MavCmd.NAV_WAYPOINT
        if seen and item.command == MavCmd.NAV_LOITER_TO_ALT:
            return True
    return False


def px4_takeoff_land_requirement(mission: Mission) -> int | None:
    """The highest MIS_TKO_LAND_REQ under which PX4's mission check (FeasibilityChecker)
    takes `mission`, None when every value does. Its values: 0 none, 1 a take-off, 2 a
    landing, 3 both, 4 both or neither, 5 as 4 on the ground. A take-off without a landing
    passes 0 and 1; a mission without a take-off is asked for 0 (a landing alone would
    also pass 2, neither 4 and 5, but a need is one bound)."""
    commands = {item.command for item in mission.items}
    takes_off = bool(commands & {MavCmd.NAV_TAKEOFF, MavCmd.NAV_VTOL_TAKEOFF})
    lands = bool(commands & {MavCmd.NAV_LAND, MavCmd.NAV_VTOL_LAND})
    if takes_off and lands:
        return None
    return 1 if takes_off else 0


ALT_SLOPE_MIN_DEFAULT_M = 15.0  # ArduPlane's ALT_SLOPE_MIN


def alt_slope_min_m(heights: Sequence[float]) -> float:
    """The largest ALT_SLOPE_MIN (whole metres, at most the default) under which ArduPlane
    slopes every leg that changes height by a metre or more, as the plan climbs and
    descends them: below it the firmware demands the next altitude at once, and its
    aircraft leaves the planned profile by up to that change (8.7 m flown on a 12.9 m
    step, docs/flightsim.md). A change under a metre is left to step. `heights` are the
    positioned waypoints', in mission order."""
    steps = [abs(b - a) for a, b in itertools.pairwise(heights)]
    sloped = [s for s in steps if s >= 1.0]
    least = math.floor(min(sloped) + 1e-9) if sloped else ALT_SLOPE_MIN_DEFAULT_M
    return float(max(1.0, min(ALT_SLOPE_MIN_DEFAULT_M, least)))


def _px4_height_needs(
    mission: Mission,
    scenario: Scenario,
    waypoints: Sequence[MissionItem],
    heights: Sequence[float],
    after_loiter: frozenset[int] = frozenset(),
) -> list[ParamNeed]:
    """NAV_LOITER_RAD no tighter than the turn radius, and the climb and sink rates the
    legs take as PX4 flies them (`px4.leg_rate_values`). `waypoints` are the mission's
    positioned waypoints and `heights` theirs above home; a leg into one of `after_loiter`
    (seqs) starts at a NAV_LOITER_TO_ALT's exit at its altitude, not at the waypoint before
    it."""
    from mission_planner.firmware.px4 import loiter_radius_value
    from mission_planner.geo import GeoFrame

    home = mission.planned_home
    frame = GeoFrame(latitude_deg=home.latitude_deg, longitude_deg=home.longitude_deg)
    radius_min = scenario.vehicle.turn_radius_min_m
    needs = [_need(mission.firmware, "loiter_radius", loiter_radius_value(radius_min))]
    legs = []
    if len(waypoints) >= 2:
        local = frame.to_local([[w.latitude_deg, w.longitude_deg, 0.0] for w in waypoints])
        for k in range(1, len(waypoints)):
            if waypoints[k].seq in after_loiter:
                continue
            d = math.hypot(local[k][0] - local[k - 1][0], local[k][1] - local[k - 1][1])
            legs.append((d, heights[k] - heights[k - 1]))
    values = profile_of(mission.firmware).leg_rate_values(
        scenario.vehicle.cruise_speed_m_s, legs, radius_min
    )
    kinds = profile_of(mission.firmware).param_kinds
    key_of = {kind.names[0]: key for key, kind in kinds.items()}
    needs.extend(_need(mission.firmware, key_of[name], value) for name, value in values.items())
    return needs


def needs_as_values(needs: Sequence[ParamNeed]) -> dict[str, float]:
    """What mission.param holds: each need's value under the firmware's newest name."""
    return {need.names[0]: need.value for need in needs}


def needs_from_values(values: Mapping[str, float], firmware: Firmware) -> tuple[ParamNeed, ...]:
    """The needs a mission.param states. Names it does not know are refused: a parameter
    file that is not a mission's (a full vehicle dump, say) is not a statement of needs."""
    by_name = {kind.names[0]: kind for kind in profile_of(firmware).param_kinds.values()}
    needs: list[ParamNeed] = []
    for name, value in values.items():
        kind = by_name.get(name)
        if kind is None:
            known = ", ".join(sorted(by_name))
            raise InputError(
                f"{name} is not a parameter a {firmware.value} mission states (expected "
                f"some of {known})"
            )
        needs.append(_need(firmware, kind.key, value))
    return tuple(needs)


def needs_from_param_file(
    path: str | os.PathLike[str], firmware: Firmware
) -> tuple[ParamNeed, ...]:
    """mission.param read back (a MissionFileError names a bad line or name)."""

    values = read_param_file(path)
    try:
        return needs_from_values(values, firmware)
    except InputError as exc:
        raise MissionFileError(exc.problem, path=str(path)) from None


def mission_params_text(mission: Mission, scenario: Scenario) -> str:
    """mission.param's text: the mission's needs, each with its reason as a comment."""
    needs = mission_needs(mission, scenario)
    comments = [
        f"Parameters the mission relies on ({mission.firmware.value}); written by uavplan.",
        "uavplan upload checks the vehicle against them; --apply-params sets them.",
        *(f"{n.names[0]}: {n.describe()}: {n.why}" for n in needs),
    ]
    return format_param_file(needs_as_values(needs), comments=comments)


def write_mission_params(
    mission: Mission, scenario: Scenario, path: str | os.PathLike[str]
) -> Path:
    """Write mission.param (`mission_params_text`) atomically."""
    return write_text_atomic(path, mission_params_text(mission, scenario))


@dataclass(frozen=True, kw_only=True)
class ParamFinding:
    """One need against the vehicle."""

    need: ParamNeed
    name: str | None  # the name the vehicle has (None: it has none of them)
    vehicle_value: float | None
    ok: bool
    set_to: float | None  # what to set under `name` to meet the need

    def message(self) -> str:
        need = self.need
        if self.name is None or self.vehicle_value is None:
            return (
                f"the vehicle has none of {', '.join(need.names)}; the mission needs "
                f"{need.names[0]} {need.describe()} ({need.why})"
            )
        scale = need.scales[need.names.index(self.name)]
        state = "meets" if self.ok else "does not meet"
        return (
            f"{self.name} is {_number(self.vehicle_value)} on the vehicle, which {state} "
            f"the mission's need of {need.describe(scale)} ({need.why})"
        )


def check_vehicle_params(
    needs: Sequence[ParamNeed], vehicle: Mapping[str, float]
) -> tuple[ParamFinding, ...]:
    """Each need against the vehicle's values (read under any of the need's names)."""
    findings: list[ParamFinding] = []
    for need in needs:
        name = next((n for n in need.names if n in vehicle), None)
        if name is None:
            findings.append(
                ParamFinding(need=need, name=None, vehicle_value=None, ok=False, set_to=None)
            )
            continue
        scale = need.scales[need.names.index(name)]
        value = float(vehicle[name])
        ok = need.met_by(value, scale)
        if ok:
            set_to = None
        elif need.rule == "has_bits":
            set_to = float(round(value) | round(need.value * scale))
        else:
            set_to = need.value * scale
        findings.append(
            ParamFinding(need=need, name=name, vehicle_value=value, ok=ok, set_to=set_to)
        )
    return tuple(findings)


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.6g}"

"""The route a mission commands: its navigation waypoints in local metres, with speeds.

Reads only what an autopilot would fly: NAV_WAYPOINT-like items in order, their frames
resolved to altitude above mean sea level (relative: + home; terrain: + scenario terrain),
DO_CHANGE_SPEED for the legs after it. ArduPilot's home (seq 0) is not a waypoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flightsim.autopilot import NavCommand, NavKind
from mission_planner.atmosphere import tas_from_eas
from mission_planner.errors import MissionFileError
from mission_planner.limits import MAX_ALTITUDE_M, MAX_FLIGHT_RANGE_M, MIN_ALTITUDE_M
from mission_planner.mission.model import MavCmd, Mission, MissionItem
from mission_planner.world.scenario import Scenario
from mission_planner.world.terrain import Terrain

NAV_WAYPOINT = MavCmd.NAV_WAYPOINT
NAV_LOITER_UNLIM = MavCmd.NAV_LOITER_UNLIM
NAV_LOITER_TURNS = MavCmd.NAV_LOITER_TURNS
NAV_LOITER_TIME = MavCmd.NAV_LOITER_TIME
NAV_RETURN_TO_LAUNCH = MavCmd.NAV_RETURN_TO_LAUNCH
NAV_LAND = MavCmd.NAV_LAND
NAV_TAKEOFF = MavCmd.NAV_TAKEOFF
NAV_LOITER_TO_ALT = MavCmd.NAV_LOITER_TO_ALT
NAV_SPLINE_WAYPOINT = MavCmd.NAV_SPLINE_WAYPOINT
DO_LAND_START = MavCmd.DO_LAND_START
DO_CHANGE_SPEED = MavCmd.DO_CHANGE_SPEED

FRAME_GLOBAL = 0
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_GLOBAL_TERRAIN_ALT = 10
FRAME_GLOBAL_TERRAIN_ALT_INT = 11

# Items with a position that the flight passes through (a loiter or a landing ends it).
_THROUGH = {NAV_WAYPOINT, NAV_SPLINE_WAYPOINT}
_FINAL = {NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_LOITER_TO_ALT, NAV_LAND}
# Start airborne: a take-off item is already done. RTL, or the landing sequence after the
# goal (DO_LAND_START onwards), ends the validated route.
_DONE_OR_END = {NAV_TAKEOFF, NAV_RETURN_TO_LAUNCH, DO_LAND_START}
_NAV_KINDS: dict[int, NavKind] = {
    int(NAV_TAKEOFF): "takeoff",
    int(NAV_WAYPOINT): "waypoint",
    int(NAV_SPLINE_WAYPOINT): "waypoint",
    int(NAV_LOITER_UNLIM): "loiter",
    int(NAV_LOITER_TURNS): "loiter",
    int(NAV_LOITER_TIME): "loiter",
    int(NAV_LOITER_TO_ALT): "loiter",
    int(NAV_RETURN_TO_LAUNCH): "rtl",
    int(NAV_LAND): "land",
}


def climbs_on(items: list[MissionItem]) -> set[int]:
    """The seqs of the NAV_LOITER_TO_ALT items the mission goes on from (a waypoint after
    them): a climb (or descent) in a loiter, not the ending."""
    later_through = False
    seqs: set[int] = set()
    for item in reversed(items):
        if item.command in _THROUGH:
            later_through = True
        elif item.command == NAV_LOITER_TO_ALT and later_through:
            seqs.add(item.seq)
    return seqs


# Closer than this to the start, the first waypoint is the start itself.
SAME_POINT_M = 5.0


@dataclass(frozen=True, kw_only=True, eq=False)
class Route:
    """start, then each waypoint of the mission: (N, 3) [x east, y north, z AMSL] metres."""

    points_m: NDArray[np.float64]
    # Mission seqs of the items at each point: () for a start that is no mission item,
    # several where items share a position (a goal waypoint and the loiter on it).
    seqs: tuple[tuple[int, ...], ...]
    speeds_m_s: tuple[float, ...]  # commanded airspeed on the leg ending at each point

    @property
    def waypoint_count(self) -> int:
        return sum(len(s) for s in self.seqs)


def _local_positions(
    geo: list[tuple[float, float, float, int]],
    seqs: list[int],
    scenario: Scenario,
    home_alt_m: float,
    terrain: Terrain,
) -> NDArray[np.float64]:
    """(N, 3) local metres, altitude AMSL, of items given as (lat, lon, alt, frame);
    a position that is no place, or farther from the scenario's home than the flight
    simulation reaches, is the mission file's fault (bad input, named by item)."""
    for (lat, lon, alt, _), seq in zip(geo, seqs, strict=True):
        if not (abs(lat) <= 90 and abs(lon) <= 180 and math.isfinite(alt)):
            hint = (
                " (a NaN altitude: one QGroundControl computes from terrain data at upload)"
                if math.isnan(alt)
                else ""
            )
            raise MissionFileError(
                f"item seq {seq}: latitude {lat}, longitude {lon}, altitude {alt} is not a "
                f"place to fly to{hint}",
                field=f"items[{seq}]",
            )
    if not math.isfinite(home_alt_m) or abs(home_alt_m) > MAX_ALTITUDE_M:
        raise MissionFileError(f"home altitude {home_alt_m} m is not one", field="planned home")
    latlon = np.array([[g[0], g[1], 0.0] for g in geo]).reshape(-1, 3)
    local = scenario.frame.geo.to_local(latlon).reshape(-1, 3)
    for (x, y, _), seq in zip(local, seqs, strict=True):
        if not math.hypot(x, y) <= MAX_FLIGHT_RANGE_M:
            raise MissionFileError(
                f"item seq {seq} is {math.hypot(x, y) / 1000:.6g} km from the scenario's "
                f"home (frame.home): the flight simulation reaches "
                f"{MAX_FLIGHT_RANGE_M / 1000:g} km; is this the mission for this scenario?",
                field=f"items[{seq}]",
            )
    for i, (_, _, alt, item_frame) in enumerate(geo):
        if item_frame in (FRAME_GLOBAL, FRAME_GLOBAL_INT):
            local[i, 2] = alt
        elif item_frame in (FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT):
            local[i, 2] = home_alt_m + alt
        elif item_frame in (FRAME_GLOBAL_TERRAIN_ALT, FRAME_GLOBAL_TERRAIN_ALT_INT):
            local[i, 2] = float(terrain(local[i, 0], local[i, 1])) + alt
        else:
            raise MissionFileError(
                f"item seq {seqs[i]}: frame {item_frame} is not a global frame the flight "
                "understands (expected 0, 3 or 10)",
                field=f"items[{seqs[i]}].frame",
            )
    for (_, _, z), seq in zip(local, seqs, strict=True):
        if not MIN_ALTITUDE_M <= z <= MAX_ALTITUDE_M:
            raise MissionFileError(
                f"item seq {seq}: altitude {z:.6g} m AMSL is outside {MIN_ALTITUDE_M:g} to "
                f"{MAX_ALTITUDE_M:g} m",
                field=f"items[{seq}]",
            )
    return local


@dataclass(frozen=True, kw_only=True, eq=False)
class NavPlan:
    """The mission's navigation commands as the autopilot runs them, with the airspeed
    it is told to hold (equivalent airspeed, as sent) and home in local metres."""

    commands: tuple[NavCommand, ...]
    cruise_eas_m_s: float | None  # None: no DO_CHANGE_SPEED (the vehicle's own cruise)
    home_m: tuple[float, float, float]


def nav_plan(mission: Mission, scenario: Scenario) -> NavPlan:
    """Every navigation item in order (take-off, waypoints, loiter, RTL, land), DO_* and
    CONDITION_* items aside; the mission ends at its first loiter, RTL or landing."""
    terrain = Terrain.of(scenario)
    home = mission.planned_home
    home_alt = home.altitude_m
    home_local = scenario.frame.geo.to_local([home.latitude_deg, home.longitude_deg, 0.0])
    items = list(mission.mission_items)
    speed: float | None = None
    picked: list[tuple[MissionItem, NavKind]] = []
    climbs = climbs_on(items)
    for item in items:
        if item.command == DO_CHANGE_SPEED:
            if item.param1 == 0.0 and item.param2 > 0 and speed is None:
                speed = item.param2
            continue
        kind = "loiter_to_alt" if item.seq in climbs else _NAV_KINDS.get(int(item.command))
        if kind is None:
            if item.command >= 80 or item.command == DO_LAND_START:
                continue
            raise MissionFileError(
                f"item seq {item.seq}: command {item.command} is not one the flight can fly "
                "(expected take-off, waypoints, loiter, RTL or land)",
                field=f"items[{item.seq}]",
            )
        picked.append((item, kind))
        if kind in ("loiter", "rtl", "land"):
            break
    positioned = [(item, kind) for item, kind in picked if kind != "rtl"]
    geo = [(i.latitude_deg, i.longitude_deg, i.altitude_m, i.frame) for i, _ in positioned]
    local = _local_positions(geo, [i.seq for i, _ in positioned], scenario, home_alt, terrain)
    where = {id(item): row for (item, _), row in zip(positioned, local, strict=True)}
    commands: list[NavCommand] = []
    for item, kind in picked:
        if kind == "rtl":
            continue  # the autopilot's own RTL follows the last command
        x, y, z = (float(v) for v in where[id(item)])
        radius = 0.0
        turns: float | None = None
        if kind in ("loiter", "loiter_to_alt"):
            radius = abs(item.param3) if item.command != NAV_LOITER_TO_ALT else abs(item.param2)
            turns = item.param1 if item.command == NAV_LOITER_TURNS else None
        clockwise = (item.param3 if item.command != NAV_LOITER_TO_ALT else item.param2) >= 0
        commands.append(
            NavCommand(
                kind=kind,
                seq=item.seq,
                x_m=x,
                y_m=y,
                z_m=z,
                accept_m=float(item.param2) if kind == "waypoint" else 0.0,
                radius_m=radius,
                clockwise=clockwise,
                turns=turns,
                pitch_deg=float(item.param1) if kind == "takeoff" else 0.0,
            )
        )
    if not any(c.kind == "waypoint" for c in commands):
        raise MissionFileError("the mission has no waypoint to fly", field="items")
    return NavPlan(
        commands=tuple(commands),
        cruise_eas_m_s=speed,
        home_m=(float(home_local[0]), float(home_local[1]), float(home_alt)),
    )


def route_from_mission(mission: Mission, scenario: Scenario) -> Route:
    """The scenario's start followed by the mission's navigation waypoints."""
    terrain = Terrain.of(scenario)
    home_alt = mission.planned_home.altitude_m
    items = list(mission.mission_items)  # without home, where the firmware keeps it at seq 0
    # (speed, is_equivalent_airspeed): the scenario's cruise is a true airspeed; a
    # DO_CHANGE_SPEED of type airspeed is an equivalent one (ArduPlane and PX4 alike hold
    # EAS), flown as the true airspeed it means at each leg's altitude.
    speed: tuple[float, bool] = (scenario.vehicle.cruise_speed_m_s, False)
    geo: list[tuple[float, float, float, int]] = []  # lat, lon, alt, frame
    seqs: list[int] = []
    speeds: list[tuple[float, bool]] = []
    loiter_radius_m: float | None = None  # of a final loiter
    climbs = climbs_on(items)  # part of the take-off (or the approach), not the route
    for item in items:
        if item.command == DO_CHANGE_SPEED:
            # Only an airspeed changes what the flight holds: a ground speed (type 1) is a
            # minimum ground speed on ArduPlane, for wind, not a speed to fly.
            if item.param1 == 0.0 and item.param2 > 0:
                speed = (item.param2, True)
            continue
        if item.seq in climbs:
            continue
        if item.command in _DONE_OR_END:
            if item.command != NAV_TAKEOFF:
                break
            continue
        if item.command >= 80 and item.command not in _THROUGH:
            continue  # DO_* and CONDITION_* items do not move the aircraft
        if item.command not in _THROUGH | _FINAL:
            raise MissionFileError(
                f"item seq {item.seq}: command {item.command} is not one the flight can fly "
                "(expected waypoints, loiter or land)",
                field=f"items[{item.seq}]",
            )
        geo.append((item.latitude_deg, item.longitude_deg, item.altitude_m, item.frame))
        seqs.append(item.seq)
        speeds.append(speed)
        if item.command in _FINAL:
            if item.command != NAV_LAND:
                loiter_radius_m = abs(item.param3)
            break
    if not geo:
        raise MissionFileError("the mission has no waypoint to fly", field="items")
    local = _local_positions(geo, seqs, scenario, home_alt, terrain)
    true_speeds = [
        tas_from_eas(value, float(point[2])) if equivalent else value
        for (value, equivalent), point in zip(speeds, local, strict=True)
    ]
    start = np.asarray(scenario.start, dtype=float) * scenario.scale
    points: list[NDArray[np.float64]] = [start]
    groups: list[list[int]] = [[]]
    leg_speeds: list[float] = [true_speeds[0]]
    for i, (point, seq, leg_speed) in enumerate(zip(local, seqs, true_speeds, strict=True)):
        gap = float(np.hypot(*(point[:2] - points[-1][:2])))
        # A final loiter whose circle passes through the last waypoint (the builder moves
        # it off a goal whose own circle would cross a threat) is entered there: it is the
        # ending, not another leg to fly to its centre.
        on_circle = (
            i == len(local) - 1
            and loiter_radius_m is not None
            and len(points) > 1
            and gap <= loiter_radius_m + SAME_POINT_M
        )
        if gap < SAME_POINT_M or on_circle:
            groups[-1].append(seq)  # reached together with the point before
            continue
        points.append(point)
        groups.append([seq])
        leg_speeds.append(leg_speed)
    if len(points) < 2:
        raise MissionFileError("the mission has no waypoint away from the start", field="items")
    return Route(
        points_m=np.array(points),
        seqs=tuple(tuple(g) for g in groups),
        speeds_m_s=tuple(leg_speeds),
    )

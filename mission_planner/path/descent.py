"""The descent to a land ending's approach as flown: straight from the goal to the approach
waypoint where that is within mission.end.max_straight_descent_m, no steeper than
vehicle.max_dive_deg and clear; else a descent in a loiter near the approach
(NAV_LOITER_TO_ALT), placed and checked as the take-off's spiral is (`climb`): the
cylinder at the radius the firmware flies, the terrain under the descending profile, the
exit on the tangent that runs into the approach waypoint along the final approach course."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.atmosphere import eas_from_tas, tas_from_eas
from mission_planner.firmware import profile_of
from mission_planner.path.climb import (
    CAPTURE_OVERSHOOT_FRACTION,
    LEAD_IN_RADII,
    _angle,
    _exit_angle,
    _Geometry,
    _lines,
    annulus_ground,
    exit_lines,
    spiral_radii,
    spiral_track,
    tracks_clearance,
)
from mission_planner.path.ending import _check_land, land_approach
from mission_planner.path.fillet import as_polyline
from mission_planner.path.flyable import CheckEntry, CheckReport, entry, mission_waypoints_m
from mission_planner.path.takeoff import (
    CLIMB_CLEARANCE_FRACTION,
    SpiralClimb,
    _line,
    _Setting,
    _setting,
)
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import LandEnd

FloatArray = NDArray[np.float64]

LEAD_STEPS = (1.0, 1.5, 2.0, 3.0, 4.0)
"""The circle's tangent point is LEAD_IN_RADII flown radii before the approach waypoint
times one of these, nearest first: room for the firmware to settle on the final course."""

INBOUND_CHECKS = ("land_threat_clearance", "land_zone_clearance", "land_agl_min",
                  "land_dive_angle")  # fmt: skip


@dataclass(frozen=True)
class _Frame:
    st: _Setting
    goal: FloatArray  # (3,)
    approach: FloatArray  # (3,)
    course: FloatArray  # (2,) the final approach course
    radius_m: float
    flown_m: float
    sink_m_s: float  # the firmware's: the fastest the aircraft sinks on the circle
    speed_m_s: float  # the mission's airspeed at the approach altitude: the steepest profile


@dataclass(frozen=True, kw_only=True)
class _Measured:
    threat_clearance_m: tuple[float, ...]
    zone_clearance_m: tuple[float, ...]
    spiral_clearance_m: float  # the inbound line and the profile over the annulus, less need
    exit_clearance_m: float
    dive_deg: float
    arrival_turn_deg: float

    def slack(self, scenario: Scenario) -> float:
        v = scenario.vehicle
        threat = min((c - v.threat_margin_m for c in self.threat_clearance_m), default=math.inf)
        zone = min((c - v.threat_margin_m for c in self.zone_clearance_m), default=math.inf)
        return min(
            threat,
            zone,
            self.spiral_clearance_m,
            self.exit_clearance_m,
            v.max_dive_deg - self.dive_deg,
            v.max_turn_deg - self.arrival_turn_deg,
        )


def _frame(scenario: Scenario, p: FloatArray) -> _Frame:
    landing = land_approach(p, scenario)
    approach = np.array(landing.approach_m, dtype=float)
    course = -approach[:2] / (float(np.hypot(*approach[:2])) or 1.0)  # towards home
    goal = p[-1]
    radius, flown = spiral_radii(scenario, p, float(goal[2]))
    profile = profile_of(scenario.mission.firmware)
    v = scenario.vehicle
    # What mission.param sets: the loiter's own sink (ArduPlane), and the rates the legs
    # need (PX4's FW_T_SINK_R_SP, which its loiter also descends at).
    wp = mission_waypoints_m(scenario, p, v.turn_radius_min_m, profile)
    legs = zip(
        np.hypot(*np.diff(wp[:, :2], axis=0).T).tolist(), np.diff(wp[:, 2]).tolist(), strict=True
    )
    params = {
        **profile.loiter_sink_values(v.cruise_speed_m_s, v.max_dive_deg),
        **profile.leg_rate_values(v.cruise_speed_m_s, legs, v.turn_radius_min_m),
    }
    eas = eas_from_tas(scenario.vehicle.cruise_speed_m_s, float(p[:, 2].mean()))
    return _Frame(
        st=_setting(scenario, approach, course, 1.0, scenario.vehicle.max_dive_deg),
        goal=goal,
        approach=approach,
        course=course,
        radius_m=radius,
        flown_m=flown,
        sink_m_s=profile.loiter_sink_rate_m_s({**profile.param_defaults, **params}),
        speed_m_s=tas_from_eas(eas, float(approach[2])),
    )


def _inbound(f: _Frame, center: FloatArray, clockwise: bool) -> tuple[FloatArray, float]:
    """The line from the goal to where it meets the circle tangentially, with the height
    ArduPlane demands on it (sloped from the goal's altitude to the item's at the centre:
    the lowest either firmware flies it), and the entry angle."""
    a0 = _exit_angle(center, f.flown_m, not clockwise, f.goal[:2])
    entry_xy = center + f.flown_m * np.array([math.cos(a0), math.sin(a0)])
    line = _line(f.goal, np.array([*entry_xy, f.goal[2]]), f.st.spacing_m)
    span = max(float(np.hypot(*(f.goal[:2] - center))), 1e-6)
    reach = np.hypot(*(line[:, :2] - center).T) / span
    line[:, 2] = f.approach[2] + (f.goal[2] - f.approach[2]) * np.minimum(reach, 1.0)
    return line, a0


def _geometry(f: _Frame, center: FloatArray, clockwise: bool) -> tuple[FloatArray, _Geometry]:
    inbound, a0 = _inbound(f, center, clockwise)
    geo = spiral_track(
        center, f.flown_m, clockwise, a0, (float(inbound[-1, 2]), float(f.approach[2])),
        f.sink_m_s / f.speed_m_s, f.approach[:2], f.st.spacing_m,
    )  # fmt: skip
    return inbound, geo


def _dive_deg(f: _Frame) -> float:
    """The firmware's sink at the vehicle's cruise speed, as a dive angle (mission.param
    caps ArduPlane's TECS_SINK_MAX at the vehicle's, `loiter_sink_values`)."""
    v = f.st.scenario.vehicle
    return math.degrees(math.asin(min(1.0, f.sink_m_s / v.cruise_speed_m_s)))


def _need(f: _Frame, z: FloatArray) -> FloatArray:
    v = f.st.scenario.vehicle
    return np.minimum(v.planned_agl_m, CLIMB_CLEARANCE_FRACTION * (z - f.st.home[2]))


def _measure(f: _Frame, center: FloatArray, clockwise: bool) -> _Measured:
    """The candidate as flown: the inbound line, the descending profile, the cylinder from
    the exported radius to CAPTURE_OVERSHOOT_FRACTION beyond the flown one over the
    heights it descends through, the terrain under the profile across it, the exit lines
    from the tangent point and from an early exit."""
    st = f.st
    inbound, geo = _geometry(f, center, clockwise)
    cover = (1.0 + CAPTURE_OVERSHOOT_FRACTION) * f.flown_m
    inner = min(f.radius_m, f.flown_m)
    rings = []
    for r in (inner, cover):
        ring = geo.spiral.copy()
        ring[:, :2] = center + (ring[:, :2] - center) * (r / f.flown_m)
        rings.append(ring)
    exits = exit_lines(geo, f.approach, st.spacing_m)
    threat, zone = tracks_clearance(
        st, [inbound, geo.spiral, *rings, *exits], np.full(len(st.radii), math.inf)
    )
    ground = annulus_ground(st, center, geo.angles, inner, cover)
    z = geo.spiral[:, 2]
    on_circle = float(np.min(z - ground - _need(f, z)))
    z_in = inbound[:, 2]
    on_line = float(np.min(z_in - st.terrain(inbound[:, 0], inbound[:, 1]) - _need(f, z_in)))
    ex = min(float(np.min(e[:, 2] - st.terrain(e[:, 0], e[:, 1]) - _need(f, e[:, 2])))
             for e in exits)  # fmt: skip
    direction = f.approach[:2] - geo.exit
    off = _angle(np.zeros(2), direction) - _angle(np.zeros(2), f.course)
    turn = math.degrees(abs((off + math.pi) % (2 * math.pi) - math.pi))
    return _Measured(
        threat_clearance_m=tuple(float(c) for c in threat),
        zone_clearance_m=tuple(zone),
        spiral_clearance_m=min(on_circle, on_line),
        exit_clearance_m=ex,
        dive_deg=_dive_deg(f),
        arrival_turn_deg=turn,
    )


def straight_descent_problem(waypoints_enu_m: ArrayLike, scenario: Scenario) -> str | None:
    """Why the straight descent from the goal to the approach waypoint will not do (too
    long, too steep or not clear, where the final alone is not what fails), None when it
    does or the mission does not land."""
    end = scenario.mission.end
    if not isinstance(end, LandEnd):
        return None
    p = as_polyline(waypoints_enu_m)
    approach = np.array(land_approach(p, scenario).approach_m)
    length = float(np.hypot(*(approach[:2] - p[-1, :2])))
    if end.max_straight_descent_m is not None and length > end.max_straight_descent_m:
        return f"longer than mission.end.max_straight_descent_m ({end.max_straight_descent_m:g} m)"
    final = {(e.quantity, e.threat) for e in _check_land(p, scenario, inbound=False)
             if not e.passed}  # fmt: skip
    failed = sorted({e.quantity for e in _check_land(p, scenario)
                     if not e.passed and e.quantity in INBOUND_CHECKS
                     and (e.quantity, e.threat) not in final})  # fmt: skip
    return f"fails {', '.join(failed)}" if failed else None


def plan_descent(waypoints_enu_m: ArrayLike, scenario: Scenario) -> SpiralClimb | None:
    """The land ending's descent in a loiter near the approach, where the straight descent
    will not do (`straight_descent_problem`): of the circles whose tangent runs into the
    approach waypoint along the final course (or within climb.ARRIVAL_ANGLES_DEG of it),
    LEAD_STEPS x LEAD_IN_RADII flown radii before it, the first clear by `_measure`
    (along the course first, then the nearest); None when the straight one does, or when
    none is clear (the straight one is then flown and its check fails)."""
    if straight_descent_problem(waypoints_enu_m, scenario) is None:
        return None
    p = as_polyline(waypoints_enu_m)
    f = _frame(scenario, p)
    cover = (1.0 + CAPTURE_OVERSHOOT_FRACTION) * f.flown_m
    candidates = []
    for arrival, clockwise, q, u in _lines(f.approach[:2], f.course, f.flown_m):
        for step in LEAD_STEPS:
            center = q - step * LEAD_IN_RADII * f.flown_m * u
            if float(np.hypot(*(f.goal[:2] - center))) > cover:
                candidates.append((abs(arrival), step, clockwise, center))
    candidates.sort(key=lambda c: (c[0], c[1]))
    for _, _, clockwise, center in candidates:
        if _measure(f, center, clockwise).slack(scenario) >= 0:
            _, geo = _geometry(f, center, clockwise)
            return SpiralClimb(
                center_m=(float(center[0]), float(center[1])),
                radius_m=f.radius_m,
                flown_radius_m=f.flown_m,
                clockwise=clockwise,
                entry_altitude_m=float(f.goal[2]),
                altitude_m=float(f.approach[2]),
                climb_rate_m_s=-f.sink_m_s,
                exit_m=(float(geo.exit[0]), float(geo.exit[1])),
                turns=geo.turns,
            )
    return None


def check_descent(
    descent: SpiralClimb | None, waypoints_enu_m: ArrayLike, scenario: Scenario
) -> CheckReport:
    """The descent as flown (kind "ending", at the goal's index): with a spiral, its
    threats and zones over the inbound line, the cylinder and the exit lines
    (`land_spiral_threat_clearance`, `land_spiral_zone_clearance`), the terrain under the
    inbound line and the descending profile (`land_spiral_clearance`: the height above
    the highest ground of the annulus, less min(planned AGL, half the height above home)),
    the exit lines (`land_spiral_exit_clearance`), the firmware's sink at the cruise speed
    (`land_spiral_dive_angle`) and the turn onto the final (`land_spiral_arrival_turn`);
    without one, the straight descent's length against mission.end.max_straight_descent_m
    when that is set (`land_straight_descent_length`)."""
    end = scenario.mission.end
    if not isinstance(end, LandEnd):
        return CheckReport(entries=())
    p = as_polyline(waypoints_enu_m)
    goal = len(p) - 1
    if descent is None:
        if end.max_straight_descent_m is None:
            return CheckReport(entries=())
        approach = np.array(land_approach(p, scenario).approach_m)
        length = float(np.hypot(*(approach[:2] - p[-1, :2])))
        limit = end.max_straight_descent_m
        e = entry("ending", goal, "land_straight_descent_length", length, limit)
        return CheckReport(entries=(e,))
    f = _frame(scenario, p)
    m = _measure(f, np.asarray(descent.center_m, dtype=float), descent.clockwise)
    v = scenario.vehicle
    entries: list[CheckEntry] = [
        entry("ending", goal, "land_spiral_threat_clearance", c, v.threat_margin_m, j)
        for j, c in enumerate(m.threat_clearance_m)
    ]
    entries.extend(
        entry("ending", goal, "land_spiral_zone_clearance", c, v.threat_margin_m, z)
        for z, c in enumerate(m.zone_clearance_m)
        if math.isfinite(c)
    )
    entries.append(entry("ending", goal, "land_spiral_clearance", m.spiral_clearance_m, 0.0))
    entries.append(entry("ending", goal, "land_spiral_exit_clearance", m.exit_clearance_m, 0.0))
    entries.append(entry("ending", goal, "land_spiral_dive_angle", m.dive_deg, v.max_dive_deg))
    entries.append(
        entry("ending", goal, "land_spiral_arrival_turn", m.arrival_turn_deg, v.max_turn_deg)
    )
    return CheckReport(entries=tuple(entries))

"""The take-off in the scenario's expected wind: what the runway heading and the straight
climb-out are planned and checked for.

The expected wind is the scenario's steady wind (`simulation.wind_speed_m_s`, blowing from
`simulation.wind_from_deg`; `uavplan run --wind-speed / --wind-kt / --wind-from` set it):
the one the mission is flown in unless `validate` is told another. Operators take off into
the wind, so a runway the planner chooses faces it where the climb-out clears; the climb
over the ground is what the firmware makes of the wind:

- a firmware that holds the take-off *heading* once it has locked it (ArduPlane: the
  course locked on the ground roll, where the wheels keep the track on the runway, held
  as a heading by the climb's L1 heading hold) drifts downwind: its track over the ground
  is the air velocity along the heading plus the wind;
- one that follows the *line* towards its take-off item (PX4's NPFG) crabs into the wind
  and keeps the track.

Either way the wind along the track changes the climb's gradient over the ground: a
tailwind flattens it (the climb reaches its height farther out, lower over rising ground).
The gradient assumed is the shallower of the calm air's and the expected wind's, since the
wind may drop; the drift is covered from calm to the expected wind."""

from __future__ import annotations

import math
from dataclasses import dataclass

from mission_planner.errors import ScenarioError
from mission_planner.firmware import profile_of
from mission_planner.world.scenario import Scenario

CALM_M_S = 0.5
"""Below this the wind is calm and chooses nothing: ICAO Annex 3 reports a wind of less
than 1 kt as calm."""


@dataclass(frozen=True)
class TakeoffWind:
    """The expected wind as the take-off meets it, on one heading."""

    speed_m_s: float
    from_deg: float
    east_m_s: float  # the wind's velocity (where it blows to), east and north
    north_m_s: float

    @property
    def calm(self) -> bool:
        return self.speed_m_s < CALM_M_S

    def components(self, heading_deg: float) -> tuple[float, float]:
        """(headwind, crosswind from the right) on `heading_deg`, m/s; a tailwind is a
        negative headwind, a crosswind from the left a negative one."""
        off = math.radians(self.from_deg - heading_deg)
        return self.speed_m_s * math.cos(off), self.speed_m_s * math.sin(off)

    def off_wind_deg(self, heading_deg: float) -> float:
        """How far `heading_deg` is from straight into the wind, 0 to 180 degrees."""
        return abs((heading_deg - self.from_deg + 180.0) % 360.0 - 180.0)

    def choice_off_wind_deg(self, heading_deg: float) -> float:
        """`off_wind_deg` as the runway choice ranks headings: 0 for all in calm air,
        where the wind chooses nothing."""
        return 0.0 if self.calm else self.off_wind_deg(heading_deg)


def crosswind_allowed(scenario: Scenario, heading_deg: float) -> bool:
    """Whether the expected wind's crosswind on `heading_deg` is within
    mission.takeoff.max_crosswind_m_s (always, without one)."""
    limit = scenario.mission.takeoff.max_crosswind_m_s
    return limit is None or abs(takeoff_wind(scenario).components(heading_deg)[1]) <= limit


def takeoff_wind(scenario: Scenario) -> TakeoffWind:
    """The scenario's expected wind."""
    sim = scenario.simulation
    to = math.radians(sim.wind_from_deg + 180.0)
    speed = sim.wind_speed_m_s
    return TakeoffWind(speed, sim.wind_from_deg, speed * math.sin(to), speed * math.cos(to))


@dataclass(frozen=True)
class ClimbTrack:
    """The straight climb on a heading, over the ground, in the expected wind."""

    course_deg: float  # the track over the ground, degrees clockwise from north
    drift_deg: float  # course - heading (clockwise +): the wind's, 0 in calm or held
    ground_climb_deg: float  # the gradient over the ground assumed (the shallower)


def climb_track(scenario: Scenario, heading_deg: float, climb_deg: float) -> ClimbTrack:
    """The climb on `heading_deg` at `climb_deg` through the air, flown at the vehicle's
    cruise speed (the airspeed ArduPlane's and our take-off climb demands), as the
    mission's firmware flies it in the expected wind. Raises ScenarioError (exit 2) when
    the climb cannot make way along its track at all."""
    wind = takeoff_wind(scenario)
    gamma = math.radians(climb_deg)
    speed = scenario.vehicle.cruise_speed_m_s
    along_air, rate = speed * math.cos(gamma), speed * math.sin(gamma)
    head, cross = wind.components(heading_deg)
    if profile_of(scenario.mission.firmware).takeoff_toward_item:
        # crabbed onto the line: the crosswind costs airspeed along it
        if abs(cross) >= along_air:
            raise _no_way(scenario, heading_deg, cross, "crosswind")
        drift, ground = 0.0, math.sqrt(along_air**2 - cross**2) - head
    else:
        # the heading held: the track is the air's velocity plus the wind's
        drift = math.degrees(math.atan2(-cross, along_air - head))
        ground = math.hypot(along_air - head, cross) if along_air > head else 0.0
    if ground <= 0.0:
        raise _no_way(scenario, heading_deg, head, "headwind")
    calm = math.degrees(gamma)
    windy = math.degrees(math.atan2(rate, ground))
    return ClimbTrack((heading_deg + drift) % 360.0, drift, min(calm, windy))


def _no_way(scenario: Scenario, heading_deg: float, m_s: float, what: str) -> ScenarioError:
    return ScenarioError(
        f"a {abs(m_s):.1f} m/s {what} on the runway heading {heading_deg:03.0f} deg is "
        f"more than the vehicle's {scenario.vehicle.cruise_speed_m_s:g} m/s cruise speed "
        "lets it climb out against",
        path=scenario.source or "<scenario>",
        field="simulation.wind_speed_m_s",
    )

"""Can the airframe fly the scenario's vehicle at all? Its trim speed range, measured in
JSBSim, against the scenario's cruise speed, before anything is planned or flown.

A scenario for a 25 m/s UAV flown with the c172p used to sink below the terrain to JSBSim's
sea-level ground and still report a completed flight. The speeds the airframe can hold
straight and level are measured here (JSBSim's full trim, bisected to half a metre per
second) at the altitudes the mission flies; a cruise speed outside them is bad input.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from flightsim.aircraft import JSBSimAircraft, TrimError
from mission_planner.errors import ScenarioError
from mission_planner.planning.scenario import Scenario

SEARCH_M_S = (5.0, 150.0)  # the speeds searched, true airspeed
TOLERANCE_M_S = 0.5
GROUND_CLEARANCE_M = 100  # the lowest altitude (AMSL) asked of JSBSim's trim
_PROBES_M_S = tuple(float(v) for v in range(15, 151, 5))  # a first speed that trims


@dataclass(frozen=True, kw_only=True)
class TrimRange:
    """The true airspeeds an airframe trims at, straight and level, at one altitude."""

    model: str
    altitude_m: float
    low_m_s: float  # the lowest speed that trimmed (the highest that did not is within 0.5)
    high_m_s: float

    def holds(self, speed_m_s: float) -> bool:
        return self.low_m_s <= speed_m_s <= self.high_m_s


def _trims(aircraft: JSBSimAircraft, altitude_m: float, speed_m_s: float) -> bool:
    try:
        aircraft.start(
            latitude_deg=0.0,
            longitude_deg=0.0,
            altitude_m=altitude_m,
            course_deg=0.0,
            airspeed_m_s=speed_m_s,
        )
    except TrimError:
        return False
    return True


@functools.lru_cache(maxsize=64)
def trim_range(model: str, altitude_m: float) -> TrimRange | None:
    """The airframe's trim speed range at `altitude_m` AMSL (None: it trims at none)."""
    aircraft = JSBSimAircraft(model=model)
    inside = next((v for v in _PROBES_M_S if _trims(aircraft, altitude_m, v)), None)
    if inside is None:
        return None

    def edge(good: float, bad: float) -> float:
        while abs(bad - good) > TOLERANCE_M_S:
            middle = (good + bad) / 2
            if _trims(aircraft, altitude_m, middle):
                good = middle
            else:
                bad = middle
        return good

    return TrimRange(
        model=model,
        altitude_m=altitude_m,
        low_m_s=edge(inside, SEARCH_M_S[0]),
        high_m_s=edge(inside, SEARCH_M_S[1]),
    )


def check_envelope(scenario: Scenario, model: str, altitudes_m: tuple[float, ...]) -> None:
    """Refuse (exit 2, naming vehicle.cruise_speed_m_s and the measured range) a cruise
    speed the airframe cannot hold at any of `altitudes_m` (AMSL)."""
    speed = scenario.vehicle.cruise_speed_m_s
    aircraft = JSBSimAircraft(model=model)
    # Whole metres are enough; JSBSim's own ground is sea level, so nothing lower is asked
    # (a mission that goes there meets the terrain first, and the flight says so).
    for altitude in sorted({max(round(a), GROUND_CLEARANCE_M) for a in altitudes_m}):
        if _trims(aircraft, float(altitude), speed):
            continue  # one trim says yes; the range is measured only to say why not
        measured = trim_range(model, float(altitude))
        if measured is None:
            raise ScenarioError(
                f"the {model} trims at no speed at {altitude:.0f} m AMSL (JSBSim, measured): "
                "the scenario's altitudes are beyond this airframe",
                path=scenario.source or "<scenario>",
                field="vehicle.cruise_speed_m_s",
            )
        if not measured.holds(speed):
            raise ScenarioError(
                f"{speed:g} m/s is outside what the {model} can fly straight and level at "
                f"{altitude:.0f} m AMSL: {measured.low_m_s:.1f} to {measured.high_m_s:.1f} "
                "m/s true airspeed (JSBSim trim, measured); choose a speed within it or an "
                "airframe for this vehicle (simulation.aircraft)",
                path=scenario.source or "<scenario>",
                field="vehicle.cruise_speed_m_s",
            )

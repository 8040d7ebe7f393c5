"""Can the airframe fly the scenario's vehicle at all? Its trim speed range, climb, dive and
bank, measured in JSBSim at the mission's altitudes, against the scenario's limits, before
anything is planned or flown.

A scenario for a 25 m/s UAV flown with the c172p used to sink below the terrain to JSBSim's
sea-level ground and still report a completed flight. Each limit is asked of JSBSim's trim
once, at the scenario's own value (a trim that holds says yes); only a refusal measures the
airframe's limit, by bisection, to say what it can do. Every answer is cached: a process
asks JSBSim each question once.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

from flightsim.aircraft import JSBSimAircraft
from mission_planner.errors import ScenarioError
from mission_planner.world.scenario import Scenario

SEARCH_M_S = (5.0, 150.0)  # the speeds searched, true airspeed
TOLERANCE_M_S = 0.5
ANGLE_TOLERANCE_DEG = 0.25
CLIMB_SEARCH_DEG = 30.0  # the flight-path angles searched, up and down
BANK_SEARCH_DEG = 75.0
GROUND_CLEARANCE_M = 100  # the lowest altitude (AMSL) asked of JSBSim's trim
_PROBES_M_S = tuple(float(v) for v in range(15, 151, 5))  # a first speed that trims


@functools.lru_cache(maxsize=4096)
def trims(
    model: str, altitude_m: float, speed_m_s: float, gamma_deg: float = 0.0, bank_deg: float = 0.0
) -> bool:
    """Does JSBSim trim `model` there: straight on the flight-path angle `gamma_deg` (full
    trim, throttle free within 0..1, so a climb fails when full throttle is not enough and a
    dive when idle is too much), or in a steady level turn at `bank_deg` (turn trim)?"""
    # A fresh aircraft for every trim: a failed trim can leave JSBSim's piston engine with
    # a NaN speed that no later initial condition clears (measured: the c172p at 45 m/s,
    # after a failed 9.4 deg climb, trimmed at nothing, 1.5 s a try). Loading takes 2 ms.
    aircraft = JSBSimAircraft(model=model)
    found = aircraft.trims(
        altitude_m=altitude_m, airspeed_m_s=speed_m_s, gamma_deg=gamma_deg, bank_deg=bank_deg
    )
    return found is not None


def _edge(holds: Callable[[float], bool], good: float, bad: float, tolerance: float) -> float:
    """Bisect between a value that holds and one that does not; the last that held."""
    while abs(bad - good) > tolerance:
        middle = (good + bad) / 2
        if holds(middle):
            good = middle
        else:
            bad = middle
    return good


@dataclass(frozen=True, kw_only=True)
class TrimRange:
    """The true airspeeds an airframe trims at, straight and level, at one altitude."""

    model: str
    altitude_m: float
    low_m_s: float  # the lowest speed that trimmed (the highest that did not is within 0.5)
    high_m_s: float

    def holds(self, speed_m_s: float) -> bool:
        return self.low_m_s <= speed_m_s <= self.high_m_s


@functools.lru_cache(maxsize=64)
def trim_range(model: str, altitude_m: float) -> TrimRange | None:
    """The airframe's trim speed range at `altitude_m` AMSL (None: it trims at none)."""
    inside = next((v for v in _PROBES_M_S if trims(model, altitude_m, v)), None)
    if inside is None:
        return None

    def level(speed: float) -> bool:
        return trims(model, altitude_m, speed)

    return TrimRange(
        model=model,
        altitude_m=altitude_m,
        low_m_s=_edge(level, inside, SEARCH_M_S[0], TOLERANCE_M_S),
        high_m_s=_edge(level, inside, SEARCH_M_S[1], TOLERANCE_M_S),
    )


@functools.lru_cache(maxsize=256)
def max_climb_deg(model: str, altitude_m: float, speed_m_s: float) -> float:
    """The steepest steady climb at `speed_m_s`, full throttle at most (0: not even level)."""
    return _edge(
        lambda g: trims(model, altitude_m, speed_m_s, gamma_deg=g),
        0.0,
        CLIMB_SEARCH_DEG,
        ANGLE_TOLERANCE_DEG,
    )


@functools.lru_cache(maxsize=256)
def max_dive_deg(model: str, altitude_m: float, speed_m_s: float) -> float:
    """The steepest steady dive at `speed_m_s` at idle at least: steeper, it gains speed."""
    return _edge(
        lambda g: trims(model, altitude_m, speed_m_s, gamma_deg=-g),
        0.0,
        CLIMB_SEARCH_DEG,
        ANGLE_TOLERANCE_DEG,
    )


@functools.lru_cache(maxsize=256)
def max_bank_deg(model: str, altitude_m: float, speed_m_s: float) -> float:
    """The steepest steady level turn at `speed_m_s` (throttle, lift or controls run out)."""
    return _edge(
        lambda b: trims(model, altitude_m, speed_m_s, bank_deg=b),
        0.0,
        BANK_SEARCH_DEG,
        ANGLE_TOLERANCE_DEG,
    )


@dataclass(frozen=True, kw_only=True)
class Envelope:
    """What an airframe holds at one speed and altitude (JSBSim trim, measured)."""

    model: str
    altitude_m: float
    speed_m_s: float
    trim_range: TrimRange
    climb_deg: float  # steepest steady climb, full throttle
    dive_deg: float  # steepest steady dive at idle without gaining speed
    bank_deg: float  # steepest steady level turn


def envelope(model: str, altitude_m: float, speed_m_s: float) -> Envelope | None:
    """The whole envelope at one point (None: the airframe does not trim at that speed).
    For the documentation's table; the checks measure only what they refuse."""
    measured = trim_range(model, altitude_m)
    if measured is None or not trims(model, altitude_m, speed_m_s):
        return None
    return Envelope(
        model=model,
        altitude_m=altitude_m,
        speed_m_s=speed_m_s,
        trim_range=measured,
        climb_deg=max_climb_deg(model, altitude_m, speed_m_s),
        dive_deg=max_dive_deg(model, altitude_m, speed_m_s),
        bank_deg=max_bank_deg(model, altitude_m, speed_m_s),
    )


def probe_altitudes(altitudes_m: tuple[float, ...]) -> tuple[float, ...]:
    """The altitudes asked of JSBSim: whole metres, none below 100 m AMSL (JSBSim's own ground
    is sea level, so a mission that goes lower meets the terrain first, and the flight says
    so)."""
    return tuple(float(a) for a in sorted({max(round(a), GROUND_CLEARANCE_M) for a in altitudes_m}))


def check_envelope(
    scenario: Scenario,
    model: str,
    altitudes_m: tuple[float, ...],
    *,
    autopilot_bank_deg: float | None = None,
) -> None:
    """Refuse (ScenarioError, exit 2, naming the field and the measured limit) a vehicle the
    airframe cannot fly at any of `altitudes_m` (AMSL): its cruise speed outside the trim
    range, its climb or dive steeper than full throttle or idle hold at that speed, its bank
    (`vehicle.max_bank_deg`, then the autopilot's `autopilot_bank_deg`, default the
    scenario's `simulation.max_bank_deg`) beyond a steady level turn."""
    vehicle = scenario.vehicle
    speed = vehicle.cruise_speed_m_s
    path = scenario.source or "<scenario>"
    autopilot = (
        scenario.simulation.max_bank_deg if autopilot_bank_deg is None else autopilot_bank_deg
    )
    for altitude in probe_altitudes(altitudes_m):
        at = f"at {speed:g} m/s at {altitude:.0f} m AMSL"
        if not trims(model, altitude, speed):
            measured = trim_range(model, altitude)
            if measured is None:
                raise ScenarioError(
                    f"the {model} trims at no speed at {altitude:.0f} m AMSL (JSBSim, "
                    "measured): the scenario's altitudes are beyond this airframe",
                    path=path,
                    field="vehicle.cruise_speed_m_s",
                )
            raise ScenarioError(
                f"{speed:g} m/s is outside what the {model} can fly straight and level at "
                f"{altitude:.0f} m AMSL: {measured.low_m_s:.1f} to {measured.high_m_s:.1f} "
                "m/s true airspeed (JSBSim trim, measured); choose a speed within it or an "
                "airframe for this vehicle (simulation.aircraft)",
                path=path,
                field="vehicle.cruise_speed_m_s",
            )
        if not trims(model, altitude, speed, gamma_deg=vehicle.max_climb_deg):
            raise ScenarioError(
                f"{vehicle.max_climb_deg:g} deg is more than the {model} can climb {at}: "
                f"{max_climb_deg(model, altitude, speed):.1f} deg at full throttle (JSBSim "
                "trim, measured)",
                path=path,
                field="vehicle.max_climb_deg",
            )
        if not trims(model, altitude, speed, gamma_deg=-vehicle.max_dive_deg):
            raise ScenarioError(
                f"{vehicle.max_dive_deg:g} deg is more than the {model} can dive {at} "
                f"without gaining speed: {max_dive_deg(model, altitude, speed):.1f} deg at "
                "idle (JSBSim trim, measured)",
                path=path,
                field="vehicle.max_dive_deg",
            )
        for field, bank in (
            ("vehicle.max_bank_deg", vehicle.max_bank_deg),
            ("simulation.max_bank_deg", autopilot),
        ):
            if not trims(model, altitude, speed, bank_deg=bank):
                raise ScenarioError(
                    f"{bank:g} deg is more than the {model} can bank in a level turn {at}: "
                    f"{max_bank_deg(model, altitude, speed):.1f} deg (JSBSim turn trim, "
                    "measured)",
                    path=path,
                    field=field,
                )


def _table(models: list[str], speeds_m_s: list[float], altitudes_m: list[float]) -> str:
    """The measured envelopes as a Markdown table (docs/flightsim.md)."""
    rows = [
        "| airframe | TAS m/s | altitude m AMSL | trim range m/s | climb deg | dive deg "
        "| bank deg |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for model in models:
        for altitude in altitudes_m:
            for speed in speeds_m_s:
                measured = envelope(model, altitude, speed)
                if measured is None:
                    found = trim_range(model, altitude)
                    span = f"{found.low_m_s:.1f}-{found.high_m_s:.1f}" if found else "none"
                    rows.append(f"| {model} | {speed:g} | {altitude:.0f} | {span} | no trim | | |")
                    continue
                span = f"{measured.trim_range.low_m_s:.1f}-{measured.trim_range.high_m_s:.1f}"
                rows.append(
                    f"| {model} | {speed:g} | {altitude:.0f} | {span} | "
                    f"{measured.climb_deg:.1f} | {measured.dive_deg:.1f} | "
                    f"{measured.bank_deg:.1f} |"
                )
    return "\n".join(rows)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="measure airframes' envelopes in JSBSim")
    parser.add_argument("--models", default="c172p,J3Cub")
    parser.add_argument("--speeds", default="25,30,35,45")
    parser.add_argument("--altitudes", default="1000,1500,2000,2500")
    args = parser.parse_args()
    print(
        _table(
            args.models.split(","),
            [float(v) for v in args.speeds.split(",")],
            [float(a) for a in args.altitudes.split(",")],
        )
    )

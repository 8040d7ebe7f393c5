"""The airframes a scenario's vehicle can be flown on, and the one chosen for it.

Each airframe is a JSBSim model with the gains its autopilot flies it with. `airframe_for`
resolves `simulation.aircraft`: a model name is checked against the vehicle (its envelope,
measured in JSBSim, flightsim.envelope); "auto" takes the first airframe of `AIRFRAMES`
whose envelope holds the vehicle: the UAV airframes of this repository first, slow to fast
(trainer, aerosonde, sprinter), then the c172p and the J3Cub. None fitting is bad input
(exit 2), naming each candidate's measured limit.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, field

from flightsim.control import AttitudeGains, TecsGains
from flightsim.envelope import check_envelope, envelope, trim_range
from flightsim.guidance import L1Gains
from mission_planner.errors import ScenarioError
from mission_planner.path.ending import TURN_EFFICIENCY
from mission_planner.world.scenario import Scenario
from mission_planner.world.sections import SimulationSpec

AUTO = "auto"


@dataclass(frozen=True, kw_only=True)
class Airframe:
    model: str  # JSBSim's aircraft directory name
    description: str
    tecs_gains: TecsGains = field(default_factory=TecsGains)
    attitude_gains: AttitudeGains = field(default_factory=AttitudeGains)
    l1_gains: L1Gains | None = None  # None: the flight's default
    # The runway take-off (flightsim.auto): the speed the nose comes up at when the
    # vehicle's TKOFF_ROTATE_SPD is 0, and the least airspeed the climb may trade for
    # its minimum pitch (the stall, with a margin), true airspeed.
    rotate_speed_m_s: float = 27.0
    min_climb_speed_m_s: float = 30.0
    # The share of the lateral acceleration its bank should give that a turn achieves.
    # JSBSim's airframes turn coordinated (the yaw damper); a real one, flown by ArduPlane
    # without a tuned rudder mix, slips: ArduPlane 4.7 SITL's `plane` model held 30.1 deg of
    # roll on a 110.7 m circle at 22 m/s, where a coordinated turn needs 24.0 deg (0.77);
    # the paper variant's corners, flown up to 8.1 m off the path (p95 4.2 m), need 0.75
    # to be met (docs/flightsim.md, "Calibration against the firmware"). The prediction must
    # not be optimistic, so the flight assumes the worst measured.
    turn_efficiency: float = TURN_EFFICIENCY  # 0.75, shared with the loiter check
    # The cruise speeds of the class it is for: the speeds `uavplan airframes` measures
    # its envelope at (docs/flightsim.md's table).
    class_speeds_m_s: tuple[float, ...] = (30.0, 35.0, 45.0)


C172P = Airframe(
    model="c172p",
    description="Cessna 172P: trims 26 to 68 m/s at 1500 m AMSL; the 45 m/s scenarios",
)

# The J3Cub at 25 m/s has about 2 m/s of climb between trim (throttle 0.55) and full
# throttle, the c172p at 45 m/s about 6: a third of the energy rate per unit of throttle,
# so the throttle gains are three times the c172p's (else the integrator does the work,
# late). Pitch is held to 10 deg and its integrator slowed: at 25 m/s the Cub flies at 1.3
# times its lowest trim speed, and in turbulence the c172p's 15 deg let it mush at 19 m/s,
# nose up, at full throttle (light turbulence: max altitude error 206 m with the c172p's
# gains, 143 m with these; calm air: 0.1 m mean either way). The attitude loops fly it as
# they are. docs/flightsim.md, "J3Cub gains".
J3CUB = Airframe(
    model="J3Cub",
    description="Piper J-3 Cub: trims 19 to 46 m/s at 1500 m AMSL; slow UAVs, 20 to 35 m/s",
    class_speeds_m_s=(25.0, 30.0, 35.0),
    rotate_speed_m_s=20.0,  # about 1.05 x its lowest trim speed at 1500 m
    min_climb_speed_m_s=22.0,
    tecs_gains=TecsGains(
        throttle_per_energy_rate=0.18,
        throttle_p=0.3,
        throttle_i=0.15,
        max_pitch_rad=math.radians(10.0),
        pitch_i=0.05,
    ),
)

# The UAV airframes of this repository (flightsim/models, design.py: figures and sources).
# Rotation at about 1.1 times the lowest trim speed at sea level, the climb's least speed
# 1.2 times it (docs/flightsim.md, "The UAV airframes").
TRAINER = Airframe(
    model="trainer",
    description="2 m electric trainer, 3.5 kg: trims 12 to 35 m/s at sea level; 16 to 28 m/s",
    class_speeds_m_s=(16.0, 20.0, 25.0, 28.0),
    rotate_speed_m_s=13.0,
    min_climb_speed_m_s=15.0,
    # Its surfaces move it about ten times faster per unit of command than the c172p's
    # (roll: 258 against 9 rad/s^2 at full aileron; pitch 100 against 9 at full
    # elevator): the c172p's attitude gains made the pitch loop ring at 0.5 Hz, +-30 deg
    # (cross-track mean 31 m); these are the c172p's over about 3 to 7.
    attitude_gains=AttitudeGains(
        roll_p=0.5,
        roll_i=0.1,
        roll_rate_d=0.08,
        pitch_p=0.6,
        pitch_i=0.3,
        pitch_rate_d=0.15,
        yaw_rate_d=0.2,
    ),
)
AEROSONDE = Airframe(
    model="aerosonde",
    description="Aerosonde-class, 11 kg (Beard & McLain): trims 21 to 37 m/s; 24 to 32 m/s",
    class_speeds_m_s=(25.0, 30.0, 35.0),
    rotate_speed_m_s=22.0,
    min_climb_speed_m_s=24.0,
    # The c172p's gains fly it as they are (44 rad/s^2 of roll, 12 of pitch at full travel
    # at 25 m/s; Beard & McLain's strong pitch stiffness and damping): cross-track mean
    # 1.2 m at 28 m/s over the paper terrain, 0.7 m in 8 m/s of wind.
)
SPRINTER = Airframe(
    model="sprinter",
    description="fast electric UAV, 16 kg, 4.5 kW: trims 23 to 56 m/s; 30 to 45 m/s",
    class_speeds_m_s=(30.0, 35.0, 40.0, 45.0),
    rotate_speed_m_s=25.0,
    min_climb_speed_m_s=27.0,
    # Its surfaces: 138 rad/s^2 of roll, 40 of pitch at full travel (40 m/s), against the
    # c172p's 9 and 9: the c172p's gains over about 3 in pitch and roll (cross-track mean
    # 6.3 m with the c172p's, 2.6 with these).
    attitude_gains=AttitudeGains(
        roll_p=0.6,
        roll_i=0.1,
        roll_rate_d=0.1,
        pitch_p=1.2,
        pitch_i=0.6,
        pitch_rate_d=0.3,
        yaw_rate_d=0.35,
    ),
)

# In the order "auto" tries them: the UAV airframes slow to fast, then the light aircraft.
AIRFRAMES: tuple[Airframe, ...] = (TRAINER, AEROSONDE, SPRINTER, C172P, J3CUB)
AIRCRAFT = typing.get_args(SimulationSpec.model_fields["aircraft"].annotation)


def named_airframe(model: str) -> Airframe | None:
    """The table's airframe for a JSBSim model name (None: a model outside the table)."""
    return next((a for a in AIRFRAMES if a.model == model), None)


def _by_model(aircraft: str) -> Airframe:
    for airframe in AIRFRAMES:
        if airframe.model == aircraft:
            return airframe
    raise ScenarioError(
        f"unknown aircraft {aircraft!r}: one of {', '.join(AIRCRAFT)}",
        field="simulation.aircraft",
    )


def airframe_for(
    scenario: Scenario,
    aircraft: str,
    *,
    altitudes_m: tuple[float, ...] | None = None,
    autopilot_bank_deg: float | None = None,
) -> Airframe:
    """The airframe `aircraft` ("auto" or a model name) names for `scenario`'s vehicle,
    checked against its envelope at `altitudes_m` AMSL (default: the start's and the goal's)
    and the autopilot's bank limit (default `simulation.max_bank_deg`). Raises ScenarioError
    (exit 2) naming the field the airframe cannot meet and its measured limit; for "auto",
    each candidate's."""
    if altitudes_m is None:
        altitudes_m = (scenario.start[2] * scenario.scale, scenario.goal[2] * scenario.scale)
    candidates = AIRFRAMES if aircraft == AUTO else (_by_model(aircraft),)
    refusals: list[ScenarioError] = []
    for airframe in candidates:
        try:
            check_envelope(
                scenario, airframe.model, altitudes_m, autopilot_bank_deg=autopilot_bank_deg
            )
        except ScenarioError as exc:
            refusals.append(exc)
            continue
        return airframe
    if aircraft != AUTO:
        raise refusals[0]
    # The field the nearest candidate fails on: a speed some airframe trims at, then its
    # climb, dive or bank; cruise speed when none trims at it.
    fields = [exc.field for exc in refusals]
    nearest = next((f for f in fields if f != "vehicle.cruise_speed_m_s"), fields[0])
    reasons = "; ".join(f"{exc.field}: {exc.problem}" for exc in refusals)
    raise ScenarioError(
        f"no airframe flies this vehicle (simulation.aircraft: auto tried "
        f"{', '.join(a.model for a in AIRFRAMES)}): {reasons}",
        path=scenario.source or "<scenario>",
        field=nearest,
    )


def envelope_table(altitudes_m: tuple[float, ...] = (100.0, 2000.0)) -> str:
    """Each airframe's measured envelope (JSBSim trim, flightsim.envelope) at `altitudes_m`
    AMSL and its class's cruise speeds, as the Markdown table docs/flightsim.md holds:
    the trim speed range, the steepest climb at full throttle, the steepest dive at idle
    without gaining speed, the steepest level turn."""
    rows = [
        "| airframe | altitude m AMSL | trim range m/s | TAS m/s | climb deg | dive deg "
        "| bank deg |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for airframe in AIRFRAMES:
        for altitude in altitudes_m:
            found = trim_range(airframe.model, altitude)
            span = f"{found.low_m_s:.1f}-{found.high_m_s:.1f}" if found else "none"
            for speed in airframe.class_speeds_m_s:
                e = envelope(airframe.model, altitude, speed)
                limits = (
                    f"{e.climb_deg:.1f} | {e.dive_deg:.1f} | {e.bank_deg:.1f}"
                    if e
                    else "no trim | |"
                )
                rows.append(
                    f"| {airframe.model} | {altitude:.0f} | {span} | {speed:g} | {limits} |"
                )
    return "\n".join(rows)

"""The scenario's `mission:` and `simulation:` sections: validated with the rest of the file.

They are read by later stages (the mission builder, the flight), but a typo in them must be
reported when the scenario is loaded, before the planner runs, not after it: so their
schemas live beside the scenario's. Plain data, no behaviour.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field, field_validator

from mission_planner.firmware import Firmware
from mission_planner.limits import (
    MAX_ACCEPTANCE_RADIUS_M,
    MAX_APPROACH_DISTANCE_M,
    MAX_APPROACH_HEIGHT_M,
    MAX_CLIMB_OUT_M,
    MAX_FLIGHT_S,
    MAX_LOITER_RADIUS_M,
    MAX_RUNWAY_WIDTH_M,
    MAX_TAKEOFF_HEIGHT_M,
    MAX_TURBULENCE_SEED,
    MAX_WIND_SPEED_M_S,
    StrictModel,
    TaggedModel,
    numbers_are_numbers,
)

AltitudeFrame = Literal["relative", "amsl", "terrain"]
Turbulence = Literal["none", "light", "moderate", "severe"]
LOITER_RADIUS_FACTOR = 1.2  # default loiter radius / R_min: leaves bank for wind
RUNWAY_WIDTH_DEFAULT_M = 18.0  # ICAO Annex 14's narrowest (code 1)
MAX_STRAIGHT_CLIMB_DEFAULT_M = 2000.0  # a straight climb-out longer than this spirals up


class _Model(StrictModel):
    """Frozen, no unknown fields, finite numbers that are numbers (mission_planner.limits)."""


class TakeoffSpec(_Model):
    enabled: bool = True
    altitude_m: Annotated[float, Field(gt=0, le=MAX_TAKEOFF_HEIGHT_M)] | None = Field(
        default=None, description="height above home; default: the start's height above home"
    )
    pitch_deg: Annotated[float, Field(ge=0, le=45)] = 15.0
    heading_deg: Annotated[float, Field(ge=0, lt=360)] | None = Field(
        default=None,
        description="the runway heading, degrees clockwise from north; default: the planner "
        "chooses one whose climb-out clears every threat and the terrain",
    )
    climb_deg: Annotated[float, Field(gt=0, lt=60)] | None = Field(
        default=None,
        description="the climb gradient the climb-out check assumes; default vehicle.max_climb_deg",
    )
    runway_width_m: Annotated[float, Field(gt=0, le=MAX_RUNWAY_WIDTH_M)] = Field(
        default=RUNWAY_WIDTH_DEFAULT_M,
        description="the runway's width: a flight whose take-off roll leaves it (a crosswind "
        "the airframe cannot hold) fails validation; default the narrowest ICAO runway "
        f"(Annex 14, code 1: {RUNWAY_WIDTH_DEFAULT_M:g} m)",
    )
    max_crosswind_m_s: Annotated[float, Field(gt=0, le=MAX_WIND_SPEED_M_S)] | None = Field(
        default=None,
        description="the strongest crosswind the vehicle takes off in (`uavplan airframes` "
        "prints the one each airframe holds the runway in): a runway the planner chooses "
        "keeps the expected wind's crosswind within it, and a runway the scenario gives "
        "fails the check beyond it; default: no limit on the choice (validation still "
        "refuses a crosswind beyond the flown airframe's measured limit)",
    )
    max_straight_climb_m: Annotated[float, Field(gt=0, le=MAX_CLIMB_OUT_M)] | None = Field(
        default=None,
        description="the longest straight climb from the runway (default "
        f"{MAX_STRAIGHT_CLIMB_DEFAULT_M:g} m): a take-off that would climb farther, or whose "
        "straight climb-out does not clear the threats, zones and terrain, climbs to a "
        "take-off height within it and spirals up to the first waypoint's altitude near home "
        "(NAV_LOITER_TO_ALT); where no spiral fits, a longer straight climb-out fails the "
        "check when this field is given, and is flown with a note under the default",
    )

    @property
    def straight_climb_limit_m(self) -> float:
        """`max_straight_climb_m`, or its default."""
        given = self.max_straight_climb_m
        return MAX_STRAIGHT_CLIMB_DEFAULT_M if given is None else given


def _numbers(*fields: str) -> classmethod[BaseModel, ..., object]:
    return field_validator(*fields, mode="before")(classmethod(numbers_are_numbers))  # type: ignore[arg-type, return-value]


class LoiterEnd(TaggedModel):
    behaviour: Literal["loiter"] = "loiter"
    radius_m: Annotated[float, Field(gt=0, le=MAX_LOITER_RADIUS_M)] | None = Field(
        default=None, description=f"default {LOITER_RADIUS_FACTOR} x R_min"
    )
    turns: Annotated[float, Field(gt=0, le=10_000)] | None = Field(
        default=None, description="None loiters until told otherwise"
    )
    clockwise: bool = True

    _check_numbers = _numbers("radius_m", "turns", "clockwise")


class RtlEnd(TaggedModel):
    behaviour: Literal["rtl"]


class LandEnd(TaggedModel):
    """Landing at home: DO_LAND_START, an approach waypoint, NAV_LAND."""

    behaviour: Literal["land"]
    approach_distance_m: Annotated[float, Field(gt=0, le=MAX_APPROACH_DISTANCE_M)] = 1500.0
    approach_altitude_m: Annotated[float, Field(gt=0, le=MAX_APPROACH_HEIGHT_M)] = 80.0
    heading_deg: Annotated[float, Field(ge=0, lt=360)] | None = Field(
        default=None, description="course flown on final; default: from the goal towards home"
    )
    max_straight_descent_m: Annotated[float, Field(gt=0, le=MAX_CLIMB_OUT_M)] | None = Field(
        default=None,
        description="the longest straight descent from the goal to the approach waypoint: "
        "a longer one, or one steeper than vehicle.max_dive_deg or not clear of the threats, "
        "zones and terrain, descends in a loiter near the approach (NAV_LOITER_TO_ALT); "
        "default: no limit on its length",
    )

    _check_numbers = _numbers(
        "approach_distance_m", "approach_altitude_m", "heading_deg", "max_straight_descent_m"
    )


END_BEHAVIOURS = ("loiter", "rtl", "land")


class MissionSpec(_Model):
    """The scenario's `mission:` section (docs/mission-files.md)."""

    takeoff: TakeoffSpec = TakeoffSpec()
    end: Annotated[LoiterEnd | RtlEnd | LandEnd, Field(discriminator="behaviour")] = LoiterEnd()
    altitude_frame: AltitudeFrame = "relative"
    fence: bool = True
    acceptance_radius_m: Annotated[float, Field(gt=0, le=MAX_ACCEPTANCE_RADIUS_M)] | None = Field(
        default=None, description="one acceptance radius for every waypoint instead of the fillet's"
    )
    firmware: Firmware = Firmware.ARDUPILOT


class MonteCarloSpec(_Model):
    """`simulation.monte_carlo`: the ranges `uavplan validate --monte-carlo N` draws each
    flight's wind, turbulence and initial conditions from (uniformly; docs/flightsim.md).
    Each range is `[low, high]` within the bounds of the `simulation:` field it varies."""

    wind_speed_m_s: tuple[
        Annotated[float, Field(ge=0, le=MAX_WIND_SPEED_M_S)],
        Annotated[float, Field(ge=0, le=MAX_WIND_SPEED_M_S)],
    ] = (0.0, 8.0)
    # Up to 360 so that [0, 360] is every direction; a drawn 360 is flown as 0.
    wind_from_deg: tuple[
        Annotated[float, Field(ge=0, le=360)], Annotated[float, Field(ge=0, le=360)]
    ] = (0.0, 360.0)
    turbulence: Annotated[tuple[Turbulence, ...], Field(min_length=1)] = ("none", "light")
    heading_offset_deg: tuple[
        Annotated[float, Field(ge=-45, le=45)], Annotated[float, Field(ge=-45, le=45)]
    ] = (-10.0, 10.0)
    speed_offset_m_s: tuple[
        Annotated[float, Field(ge=-10, le=10)], Annotated[float, Field(ge=-10, le=10)]
    ] = (-2.0, 2.0)
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 1
    confidence: Annotated[float, Field(gt=0, lt=1)] = 0.95

    @field_validator("wind_speed_m_s", "wind_from_deg", "heading_offset_deg", "speed_offset_m_s")
    @classmethod
    def _ordered(cls, value: tuple[float, float]) -> tuple[float, float]:
        if value[0] > value[1]:
            raise ValueError(f"expected [low, high] with low <= high, got {list(value)}")
        return value


class SimulationSpec(_Model):
    """The scenario's `simulation:` section: how a mission is flown in JSBSim
    (docs/flightsim.md). Wind is steady, given as where it blows from."""

    # flightsim/airframes.py's AIRFRAMES, in its order (tests/test_airframes.py says so)
    aircraft: Literal["auto", "trainer", "aerosonde", "sprinter", "c172p", "J3Cub"] = "auto"
    wind_speed_m_s: Annotated[float, Field(ge=0, le=MAX_WIND_SPEED_M_S)] = 0.0
    wind_from_deg: Annotated[float, Field(ge=0, lt=360)] = 0.0
    turbulence: Turbulence = "none"
    turbulence_model: Literal["milspec", "tustin"] = "milspec"
    seed: Annotated[int, Field(ge=0, le=MAX_TURBULENCE_SEED)] = 1
    time_limit_s: Annotated[float, Field(gt=0, le=MAX_FLIGHT_S)] | None = Field(
        None,
        description="default: three times the route length at cruise speed, plus 60 s, "
        f"and at most {MAX_FLIGHT_S:g} s",
    )
    fdm_rate_hz: Annotated[float, Field(ge=50, le=1000)] = 120.0
    control_rate_hz: Annotated[float, Field(ge=5, le=100)] = 10.0  # ArduPlane navigates at 10 Hz
    max_bank_deg: Annotated[float, Field(gt=0, le=60)] = Field(
        45.0,
        description="the autopilot's bank limit; the planner's smaller vehicle.max_bank_deg "
        "sizes the turns, the difference is the headroom for wind and gusts",
    )
    log_rate_hz: Annotated[float, Field(gt=0, le=100)] = 10.0
    guidance: Literal["auto", "arduplane", "px4", "fillet"] = Field(
        "auto",
        description="auto: the whole flight as the mission's firmware flies it (a PX4 export "
        "as px4, an ArduPilot one as arduplane); arduplane: as ArduPlane's AUTO flies it "
        "(take-off, waypoint switching, L1, TECS, the ending); px4: as PX4's fixed-wing "
        "mission flies it (Navigator's acceptance, NPFG, TECS); fillet: the legs only, "
        "along the smoothed path (docs/flightsim.md)",
    )
    # Initial conditions a Monte-Carlo flight varies (0 for the nominal flight).
    heading_offset_deg: Annotated[float, Field(ge=-45, le=45)] = Field(
        0.0, description="the aircraft's heading at the start, off the runway heading"
    )
    speed_offset_m_s: Annotated[float, Field(ge=-10, le=10)] = Field(
        0.0, description="the airspeed at an airborne start, off the commanded one"
    )
    monte_carlo: MonteCarloSpec = MonteCarloSpec()

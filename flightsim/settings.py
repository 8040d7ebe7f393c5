"""The scenario's `simulation:` section: wind, turbulence, seed, aircraft and limits, validated.

CLI options override single fields (`with_overrides`), validated the same way, so a bad
value from the command line and one from the file read alike: `file: simulation.field: problem`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mission_planner.planning.scenario import Scenario, section_error

Turbulence = Literal["none", "light", "moderate", "severe"]


class SimulationSpec(BaseModel):
    """How a mission is flown in JSBSim. Wind is steady, given as where it blows from."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    aircraft: Literal["c172p"] = "c172p"
    wind_speed_m_s: Annotated[float, Field(ge=0, le=40)] = 0.0
    wind_from_deg: Annotated[float, Field(ge=0, lt=360)] = 0.0
    turbulence: Turbulence = "none"
    turbulence_model: Literal["milspec", "tustin"] = "milspec"
    seed: Annotated[int, Field(ge=0, lt=2**31)] = 1
    time_limit_s: Annotated[float, Field(gt=0, le=36000)] | None = Field(
        None, description="default: three times the route length at cruise speed, plus 60 s"
    )
    fdm_rate_hz: Annotated[float, Field(ge=50, le=1000)] = 120.0
    control_rate_hz: Annotated[float, Field(ge=5, le=100)] = 10.0  # ArduPlane navigates at 10 Hz
    max_bank_deg: Annotated[float, Field(gt=0, le=60)] = Field(
        45.0,
        description="the autopilot's bank limit; the planner's smaller vehicle.max_bank_deg "
        "sizes the turns, the difference is the headroom for wind and gusts",
    )
    log_rate_hz: Annotated[float, Field(gt=0, le=100)] = 10.0


def simulation_spec(scenario: Scenario, **overrides: Any) -> SimulationSpec:
    """The scenario's simulation section with CLI overrides (None means 'not given')."""
    data = {**scenario.simulation, **{k: v for k, v in overrides.items() if v is not None}}
    try:
        return SimulationSpec.model_validate(data)
    except ValidationError as exc:
        raise section_error(exc, source=scenario.source, section="simulation") from None

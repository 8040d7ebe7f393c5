"""The scenario's `simulation:` section with command-line overrides, validated.

The section itself is validated with the scenario (`mission_planner.world.sections`);
CLI options override single fields here, validated the same way, so a bad value from the
command line and one from the file read alike: `file: simulation.field: problem`.
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import section_error
from mission_planner.world.sections import SimulationSpec, Turbulence

__all__ = ["SimulationSpec", "Turbulence", "simulation_spec"]


def simulation_spec(scenario: Scenario, **overrides: Any) -> SimulationSpec:
    """The scenario's simulation section with CLI overrides (None means 'not given')."""
    changes = {k: v for k, v in overrides.items() if v is not None}
    if not changes:
        return scenario.simulation
    try:
        return SimulationSpec.model_validate({**scenario.simulation.model_dump(), **changes})
    except ValidationError as exc:
        raise section_error(exc, source=scenario.source, section="simulation") from None

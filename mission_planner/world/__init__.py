"""The world the planner plans in and the checks and flights are scored against: the
scenario file and its sections, the terrain (analytic hills or a DEM), the zones and the
geographic inputs. It sits beneath planning and path: it imports neither, and both read it.
Names are imported on first use (the DEM loads rasterio, the zones shapely)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mission_planner.lazy import lazy_exports

_NAMES: dict[str, str] = {
    "Scenario": "mission_planner.world.scenario",
    "load_scenario": "mission_planner.world.scenario_file",
    "parse_scenario": "mission_planner.world.scenario_file",
    "MissionSpec": "mission_planner.world.sections",
    "SimulationSpec": "mission_planner.world.sections",
    "Terrain": "mission_planner.world.terrain",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from mission_planner.world.scenario import Scenario
    from mission_planner.world.scenario_file import load_scenario, parse_scenario
    from mission_planner.world.sections import (
        MissionSpec,
        SimulationSpec,
    )
    from mission_planner.world.terrain import Terrain

"""uavplan: plan 3-D fixed-wing UAV trajectories with (chaotic) differential evolution,
turn them into MAVLink missions, upload them, and prove them in JSBSim.

The road, one door per stage (docs/api.md)::

    scenario = load_scenario("missions/paper.yaml")
    result = plan(scenario, seed=1)                 # planning: PlanResult
    report = check(result)                          # path: CheckReport (smoothed inside)
    mission = build_mission(result)                 # mission: MAVLink items
    write_mission(mission, "out/mission.plan")      # .plan / .waypoints
    upload(mission, "udpin:0.0.0.0:14550")          # link: the mission protocol
    flight = validate(mission, scenario)            # flightsim: fly and score

Names are imported on first use, so `import mission_planner` stays cheap and never loads
JSBSim; `validate` imports `flightsim` only when called.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

from mission_planner.lazy import lazy_exports

try:
    __version__ = version("uavplan")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

# name -> the module that defines it
_API: dict[str, str] = {
    "load_scenario": "mission_planner.world.scenario_file",
    "parse_scenario": "mission_planner.world.scenario_file",
    "Scenario": "mission_planner.world.scenario",
    "plan": "mission_planner.planning.planner",
    "PlanResult": "mission_planner.planning.planner",
    "smooth": "mission_planner.path.stage",
    "check": "mission_planner.path.stage",
    "CheckReport": "mission_planner.path.flyable",
    "SmoothPath": "mission_planner.path.flyable",
    "build_mission": "mission_planner.mission.builder",
    "Mission": "mission_planner.mission.model",
    "MissionItem": "mission_planner.mission.model",
    "PlanDocument": "mission_planner.mission.plan_file",
    "read_plan_json": "mission_planner.mission.plan_file",
    "write_plan_json": "mission_planner.mission.plan_file",
    "read_mission": "mission_planner.mission.formats",
    "write_mission": "mission_planner.mission.formats",
    "upload": "mission_planner.link.session",
    "download": "mission_planner.link.session",
    "UavplanError": "mission_planner.errors",
    "InputError": "mission_planner.errors",
    "LinkError": "mission_planner.errors",
    "FlightError": "mission_planner.errors",
    "ExecutionError": "mission_planner.errors",
}

__all__ = ["__version__", "validate", *_API]

if TYPE_CHECKING:
    from flightsim.validate import Validation
    from mission_planner.errors import (
        ExecutionError,
        FlightError,
        InputError,
        LinkError,
        UavplanError,
    )
    from mission_planner.link.session import download, upload
    from mission_planner.mission.builder import build_mission
    from mission_planner.mission.formats import (
        read_mission,
        write_mission,
    )
    from mission_planner.mission.model import Mission, MissionItem
    from mission_planner.mission.plan_file import (
        PlanDocument,
        read_plan_json,
        write_plan_json,
    )
    from mission_planner.path.flyable import CheckReport, SmoothPath
    from mission_planner.path.stage import check, smooth
    from mission_planner.planning.planner import PlanResult, plan
    from mission_planner.world.scenario import Scenario
    from mission_planner.world.scenario_file import load_scenario, parse_scenario
    from mission_planner.world.sections import SimulationSpec


def validate(
    mission: Mission,
    scenario: Scenario,
    *,
    plan: PlanDocument | None = None,
    simulation: SimulationSpec | None = None,
) -> Validation:
    """Fly `mission` in JSBSim over `scenario` and score the flown trajectory against the
    plan's checked path (or the mission's waypoints smoothed); `simulation` defaults to the
    scenario's `simulation:` section. Imports flightsim (and JSBSim) on first call."""
    from flightsim.validate import validate as fly_and_score

    return fly_and_score(mission, scenario, simulation or scenario.simulation, plan=plan)


__getattr__, __dir__ = lazy_exports(__name__, _API)

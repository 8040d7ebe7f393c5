"""Planning: a Scenario (`mission_planner.world`) -> Problem (the paper's cost and
constraints) -> DE or chaotic DE -> PlanResult. Names are imported on first use (the cost
kernel loads numba)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mission_planner.lazy import lazy_exports

_NAMES: dict[str, str] = {
    "Problem": "mission_planner.planning.cost",
    "Evaluation": "mission_planner.planning.cost",
    "AxisEncoding": "mission_planner.planning.encoding",
    "plan": "mission_planner.planning.planner",
    "PlanResult": "mission_planner.planning.planner",
    "ALGORITHMS": "mission_planner.planning.planner",
    "DifferentialEvolution": "mission_planner.planning.optimize.de",
    "ChaoticDE": "mission_planner.planning.optimize.chaotic",
    "OptimizeResult": "mission_planner.planning.optimize.de",
    "GenerationInfo": "mission_planner.planning.optimize.de",
    "Objective": "mission_planner.planning.optimize.de",
    "FunctionProblem": "mission_planner.planning.optimize.de",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from mission_planner.planning.cost import Evaluation, Problem
    from mission_planner.planning.encoding import AxisEncoding
    from mission_planner.planning.optimize.chaotic import ChaoticDE
    from mission_planner.planning.optimize.de import (
        DifferentialEvolution,
        FunctionProblem,
        GenerationInfo,
        Objective,
        OptimizeResult,
    )
    from mission_planner.planning.planner import (
        ALGORITHMS,
        PlanResult,
        plan,
    )

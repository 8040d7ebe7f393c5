"""Optimizers: classic DE (rand/1/bin) and chaotic DE, sharing one ask/tell generation loop."""

from mission_planner.planning.cost import Evaluation
from mission_planner.planning.optimize.chaotic import ChaoticDE, LogisticMap
from mission_planner.planning.optimize.de import (
    DifferentialEvolution,
    FunctionProblem,
    GenerationInfo,
    Objective,
    OptimizeResult,
    deb_better,
)

__all__ = [
    "ChaoticDE",
    "DifferentialEvolution",
    "Evaluation",
    "FunctionProblem",
    "GenerationInfo",
    "LogisticMap",
    "Objective",
    "OptimizeResult",
    "deb_better",
]

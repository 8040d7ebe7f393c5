"""Optimizers: classic DE (rand/1/bin) and chaotic DE, sharing one generation loop."""

from mission_planner.planning.optimize.chaotic import ChaoticDE, LogisticMap
from mission_planner.planning.optimize.de import (
    DifferentialEvolution,
    FunctionProblem,
    GenerationInfo,
    OptimizeResult,
    deb_better,
)

__all__ = [
    "ChaoticDE",
    "DifferentialEvolution",
    "FunctionProblem",
    "GenerationInfo",
    "LogisticMap",
    "OptimizeResult",
    "deb_better",
]

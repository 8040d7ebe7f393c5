"""Optimizers: classic DE (rand/1/bin), chaotic DE, L-SHADE and the default planner's
seeded chaotic L-SHADE, sharing one ask/tell generation loop."""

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
from mission_planner.planning.optimize.lshade import LSHADE
from mission_planner.planning.optimize.seeded import SeededChaoticLSHADE

__all__ = [
    "LSHADE",
    "ChaoticDE",
    "DifferentialEvolution",
    "Evaluation",
    "FunctionProblem",
    "GenerationInfo",
    "LogisticMap",
    "Objective",
    "OptimizeResult",
    "SeededChaoticLSHADE",
    "deb_better",
]

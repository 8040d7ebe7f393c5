"""Optimizers: classic DE (rand/1/bin) and chaotic DE, sharing one generation loop."""

from .chaotic import ChaoticDE, LogisticMap
from .de import (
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

"""The compiled kernel (culling, pruning and all) against the plain numpy evaluation
(`tests/reference_cost.py`, an oracle written independently) on random paths of every
bundled scenario and of generated ones with many threats (up to 74) and high terrain.

Tolerance: every cost term and every constraint's shortfall within 1e-9 of the
reference's, relative to the value or absolute below 1 (map units, radians); a threat,
terrain sample or zone the kernel wrongly passed over would be off by far more."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from reference_cost import reference_evaluation

from mission_planner.planning.cost import CONSTRAINTS, Problem
from mission_planner.study.families import generate
from mission_planner.world.scenario_file import load_scenario

from helpers import MISSIONS

TOLERANCE = 1e-9
BUNDLED = sorted(MISSIONS.glob("*.yaml"))
GENERATED = [("wide", 5, 0.5), ("clutter", 0, 1.0), ("rings", 1, 0.5), ("mountain", 2, 0.5)]


def paths(problem: Problem, seed: int) -> np.ndarray:
    """Random paths anywhere in the search space, and near the straight line (the few that
    are feasible or nearly so, where a shortfall is small or 0)."""
    rng = np.random.default_rng(seed)
    anywhere = rng.random((150, problem.dimension))
    near = np.clip(0.5 + rng.normal(0.0, 0.05, (150, problem.dimension)), 0.0, 1.0)
    return problem.to_x(np.concatenate([anywhere, near]))


def assert_agree(problem: Problem, points: np.ndarray) -> None:
    terms, viol = problem._run(points)
    ref_terms, ref_viol = reference_evaluation(problem, points)
    for name, ours, truth in [
        *((n, terms[:, i], ref_terms[:, i]) for i, n in enumerate(("length", "height", "threat"))),
        *((n, viol[:, i], ref_viol[:, i]) for i, n in enumerate(CONSTRAINTS)),
    ]:
        error = np.abs(ours - truth) / np.maximum(np.abs(truth), 1.0)
        assert error.max() <= TOLERANCE, (name, float(error.max()), int(error.argmax()))


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: Path(p).stem)
@pytest.mark.slow
def test_kernel_is_the_reference_on_every_bundled_scenario(path: Path) -> None:
    problem = Problem.from_scenario(load_scenario(path))
    assert_agree(problem, paths(problem, seed=len(path.stem)))


@pytest.mark.parametrize("family, seed, difficulty", GENERATED)
def test_kernel_is_the_reference_on_generated_scenarios(
    family: str, seed: int, difficulty: float
) -> None:
    problem = Problem.from_scenario(generate(family, seed, difficulty=difficulty).scenario)
    assert_agree(problem, paths(problem, seed=seed))

"""plan.json read back: a typed document, refused by name when it is not one."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from mission_planner.errors import MissionFileError
from mission_planner.mission.plan_file import PlanDocument, read_plan_json, write_plan_json
from mission_planner.planning.planner import plan
from mission_planner.world.scenario_file import load_scenario

from helpers import MISSIONS


@pytest.fixture(scope="module")
def document() -> dict[str, Any]:
    result = plan(load_scenario(MISSIONS / "paper.yaml"), population=12, generations=3, seed=4)
    return PlanDocument.of(result).to_json()


def _read(tmp_path: Path, data: Any) -> PlanDocument:
    path = tmp_path / "plan.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return read_plan_json(path)


def test_a_written_plan_reads_back_equal(tmp_path: Path, document: dict[str, Any]) -> None:
    back = read_plan_json(write_plan_json(PlanDocument.model_validate(document), tmp_path))
    assert back.to_json() == document and back.format_version == 1


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"format_version": 2}, "format_version: format_version 2 is not one this uavplan reads"),
        ({"cost": "cheap"}, "cost: expected a number, found the string 'cheap'"),
        ({"waypoints_enu_m": [[0, 0, 0], [1e9, 0, 0]]}, "point 1 (1e+09, 0, 0) m is outside"),
        ({"waypoints_enu_m": [[0, 0, 0], [0, 0, 2e5]]}, "outside the local frame"),
        ({"colour": "red"}, "colour: unknown key"),
        ({"path_enu_m": [[0, 0, 0]]}, "path_enu_m: a path needs at least two"),
    ],
)
def test_bad_keys_are_named(
    tmp_path: Path, document: dict[str, Any], change: dict[str, Any], problem: str
) -> None:
    with pytest.raises(MissionFileError, match=re.escape(problem)):
        _read(tmp_path, {**document, **change})


def test_nan_and_infinity_are_not_numbers_here(tmp_path: Path, document: dict[str, Any]) -> None:
    text = json.dumps(document).replace('"cost": ', '"cost": NaN, "x": ', 1)
    with pytest.raises(MissionFileError, match=r"NaN is not a number plan\.json may hold"):
        _read(tmp_path, text)


def test_not_utf8_and_too_large(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    path.write_bytes(b"\xff{}")
    with pytest.raises(MissionFileError, match="not UTF-8"):
        read_plan_json(path)
    path.write_bytes(b" " * (64 * 1024 * 1024 + 1))
    with pytest.raises(MissionFileError, match="larger than 64 MB"):
        read_plan_json(path)

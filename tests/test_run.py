"""`uavplan run`: every bundled scenario planned, exported and flown in real JSBSim.

The headless validation CI relies on: the mission flown is the exported mission.plan, and
the flown trajectory must complete, stay out of threats and above the minimum height
above terrain, and track the smoothed path within the calm-air bounds.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mission_planner.cli import main
from mission_planner.world.scenario_file import load_scenario

from helpers import BUNDLED, MISSIONS

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_run_calm_air_meets_the_bounds(
    path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", str(path), "--out", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "PASS"
    for name in ("plan.json", "mission.plan", "mission.waypoints", "validation.json", "flight.csv"):
        assert (tmp_path / name).exists(), name
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["feasible"] and plan["checks_passed"]
    v = json.loads((tmp_path / "validation.json").read_text())
    assert v["format_version"] == 1  # validation.json through its model
    assert v["completed"] and v["waypoints_reached"] == v["waypoints_total"]
    xte = v["cross_track_error_m"]
    # The legs as ArduPlane flies them (turn efficiency 0.75: dense.yaml's many turns give
    # a p95 of 16 m). The maximum allows for the
    # arrival at the start: the transit homes onto it from the climb-out and can cut its
    # first corner (wide.yaml: 34 m for 6 s after the start, then under 15 m).
    assert xte["mean"] <= 5.0 and xte["p95"] <= 20.0 and xte["max"] <= 45.0
    assert v["altitude_error_m"]["mean"] <= 10.0
    assert v["threat_exposure"]["seconds_inside"] == 0.0
    assert v["min_agl_m"] >= load_scenario(path).vehicle.min_agl_m
    # The planned exposure is the planner's own eq. (4) figure: 0 for a feasible plan.
    assert v["threat_exposure"]["planned_cost"] == pytest.approx(plan["cost_terms"]["threat"])


def test_run_in_a_gusty_crosswind(tmp_path: Path) -> None:
    """15 kt across the paper route's mean course (about 033 deg) with moderate turbulence."""
    code = main(
        [
            "run", str(MISSIONS / "paper.yaml"), "--out", str(tmp_path), "--quiet",
            "--wind-kt", "15", "--wind-from", "303", "--turbulence", "moderate",
            "--turbulence-seed", "4",
        ]
    )  # fmt: skip
    v = json.loads((tmp_path / "validation.json").read_text())
    assert v["cross_track_error_m"]["mean"] <= 10.0
    assert v["threat_exposure"]["seconds_inside"] == 0.0
    assert v["completed"]
    assert code == 0

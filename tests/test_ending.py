"""The mission's ending, checked and exported as the vehicle flies it: the final loiter
circle placed clear of the threats, the line home of an RTL refused through them."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from flightsim.route import route_from_mission
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.model import MavCmd
from mission_planner.path.ending import check_ending, line_home, place_loiter
from mission_planner.planning.planner import plan
from mission_planner.planning.scenario import load_scenario, parse_scenario

from helpers import MISSIONS, paper_data


@pytest.fixture(scope="module")
def paper():
    return load_scenario(MISSIONS / "paper.yaml")


@pytest.fixture(scope="module")
def planned(paper):
    return plan(paper, seed=1).waypoints_enu_m


def test_a_loiter_crossing_a_threat_is_moved_off_the_goal_and_exported_there(
    paper, planned
) -> None:
    """The paper goal is 371 m from threat 4's edge: its 429 m circle would cross the
    threat by 58 m (ArduPlane, scaling it by (TAS/EAS)^2, flew 499 m and crossed by 128 m)."""
    goal = planned[-1]
    margin = paper.vehicle.threat_margin_m
    circle = place_loiter(planned, paper)
    assert circle.moved
    assert math.dist(circle.center_m, goal[:2]) == pytest.approx(circle.radius_m)
    assert min(circle.threat_clearance_m) >= margin
    mission = build_mission_from(paper, planned)
    loiter = mission.items[-1]
    assert loiter.command == MavCmd.NAV_LOITER_UNLIM and loiter.param3 == circle.radius_m
    geo = paper.frame.geo.to_geodetic([*circle.center_m, 0.0])
    assert (loiter.latitude_deg, loiter.longitude_deg) == pytest.approx(geo[:2], abs=1e-9)
    assert check_ending(planned, paper).passed
    # The flight enters the circle at the goal: the route still ends there.
    route = route_from_mission(mission, paper)
    np.testing.assert_allclose(route.points_m[-1][:2], goal[:2], atol=1.0)
    assert loiter.seq in route.seqs[-1]


def test_a_goal_whose_circle_is_clear_keeps_it(paper, planned) -> None:
    wide = paper.model_copy(
        update={"threats": tuple(t for k, t in enumerate(paper.threats) if k != 4)}
    )
    circle = place_loiter(planned, wide)
    assert not circle.moved and circle.center_m == pytest.approx(tuple(planned[-1][:2]))


def test_an_rtl_through_threats_is_refused_naming_them(paper, planned) -> None:
    rtl = parse_scenario(
        {**paper.model_dump(mode="json"), "mission": {"end": {"behaviour": "rtl"}}}
    )
    home = line_home(planned, rtl)
    crossed = [k for k, c in enumerate(home.threat_clearance_m) if c < 0]
    assert crossed  # the paper's straight line home crosses its threats
    report = check_ending(planned, rtl)
    failing = {e.threat for e in report.failures if e.quantity == "rtl_threat_clearance"}
    assert set(crossed) <= failing
    assert home.altitude_m == paper.frame.home.altitude_m + math.ceil(
        float(planned[:, 2].max()) - paper.frame.home.altitude_m
    )


def test_uavplan_plan_with_an_rtl_home_through_threats_writes_no_mission(tmp_path: Path) -> None:
    data = paper_data()
    data["mission"] = {"end": {"behaviour": "rtl"}}
    scenario = tmp_path / "rtl.yaml"
    scenario.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "plan", str(scenario), "--seed", "1",
         "--out", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "rtl_threat_clearance" in proc.stdout
    assert (out / "plan.json").exists() and not (out / "mission.plan").exists()


def test_a_circle_nothing_can_clear_fails_the_check(paper, planned) -> None:
    strict = paper.model_copy(
        update={"vehicle": paper.vehicle.model_copy(update={"threat_margin_m": 5000.0})}
    )
    report = check_ending(planned, strict)
    assert not report.passed
    assert all(e.kind == "ending" for e in report.entries)

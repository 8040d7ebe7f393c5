"""What the planner calls feasible stays flyable after smoothing: every bundled scenario,
30 seeds of its own planner, checked from the smoothed samples themselves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_flyable import run_check

from mission_planner.mission import plan_file
from mission_planner.path.flyable import check_path, check_smoothed, smooth_path
from mission_planner.planning import planner
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario
from mission_planner.world.terrain import Terrain

MISSIONS = sorted((Path(__file__).parent.parent / "missions").glob("*.yaml"))
MISSIONS_BY_NAME = {p.stem: p for p in MISSIONS}
SEEDS = range(30)
_loaded: dict[Path, Scenario] = {}


def scenario_of(path: Path) -> Scenario:
    if path not in _loaded:
        _loaded[path] = load_scenario(path)
    return _loaded[path]


def test_there_are_bundled_scenarios() -> None:
    assert len(MISSIONS) >= 3


def test_check_command_on_a_planned_paper_mission(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result = planner.plan(scenario_of(MISSIONS_BY_NAME["paper"]), seed=1)
    path = plan_file.write_plan_json(plan_file.PlanDocument.of(result), tmp_path)
    code = run_check(str(path))
    out = capsys.readouterr().out
    assert code == 0, out
    assert "checks pass" in out


@pytest.mark.slow
def test_check_the_report_and_batch_count_the_checks_alike(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`uavplan check`, the report's heading and plan.json (which `batch` counts) agree on
    how many checks there are and how many notes beside them (they said 151, 157, 150)."""
    from mission_planner.cli import main
    from mission_planner.study.report import _checks_table

    out_dir = tmp_path / "paper"
    assert main(["plan", str(MISSIONS_BY_NAME["paper"]), "--out", str(out_dir), "--quiet"]) == 0
    document = plan_file.read_plan_json(out_dir / "plan.json")
    checks = document.checks or ()
    blocking = sum(1 for c in checks if c.blocking)
    notes = len(checks) - blocking
    over = sum(1 for c in checks if not c.blocking and not c.passed)
    assert blocking > 100 and notes > 0
    capsys.readouterr()
    assert run_check(str(out_dir / "plan.json")) == 0
    said = capsys.readouterr().out.strip().splitlines()[-1]
    assert said == f"all {blocking} checks pass ({notes} notes, {over} over the limit)"
    heading = _checks_table([c.model_dump() for c in checks])
    assert f"Flyability checks (all {blocking} checks pass; {notes} notes, {over} over" in heading


@pytest.mark.slow
@pytest.mark.parametrize("mission", MISSIONS, ids=lambda p: p.stem)
def test_planned_paths_stay_flyable_after_smoothing(mission: Path) -> None:
    scenario = scenario_of(mission)
    v = scenario.vehicle
    terrain = Terrain.of(scenario)
    centers = np.array([t.center for t in scenario.threats]).reshape(-1, 2) * scenario.scale
    keep_out = np.array([t.radius for t in scenario.threats]) * scenario.scale + v.threat_margin_m
    problems: list[str] = []

    def expect(ok: bool, seed: int, what: str) -> None:
        if not ok:
            problems.append(f"seed {seed}: {what}")

    for seed in SEEDS:
        # Each scenario's own planner (the paper's three name cde; ring and wide need the
        # default planner's free waypoints).
        result = planner.plan(scenario, seed=seed)
        if not result.feasible:
            problems.append(f"seed {seed}: planner: {result.message}")
            continue
        polyline = result.waypoints_enu_m
        report = check_path(polyline, scenario)
        smooth = smooth_path(polyline, scenario)
        smoothed = check_smoothed(smooth, scenario)
        for e in report.failures + smoothed.failures:
            expect(False, seed, f"{e.kind} {e.index} {e.quantity} {e.value:g} vs {e.limit:g}")

        # The same, measured directly on the samples rather than through the check.
        xyz = smooth.points_enu_m
        expect(np.array_equal(xyz[0], polyline[0]), seed, "start moved")
        expect(np.array_equal(xyz[-1], polyline[-1]), seed, "goal moved")
        bound = 1 / v.turn_radius_min_m
        expect(smooth.curvature_1_m.max() <= bound * (1 + 1e-9), seed, "curvature")
        a, b, c = xyz[:-2, :2], xyz[1:-1, :2], xyz[2:, :2]
        cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
        sides = np.prod([np.linalg.norm(q, axis=1) for q in (b - a, c - b, c - a)], axis=0)
        menger = (2 * np.abs(cross) / sides).max()
        expect(menger <= bound * (1 + 1e-6), seed, f"sampled curvature {menger:g} > {bound:g}")
        step_h = np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1)
        slope = np.degrees(np.arctan2(np.diff(xyz[:, 2]), step_h))
        # Chords between arc samples are shorter than the arc by < 1e-4: a hair steeper.
        expect(slope.max() <= v.max_climb_deg * (1 + 1e-4), seed, f"climb {slope.max():g} deg")
        expect(-slope.min() <= v.max_dive_deg * (1 + 1e-4), seed, f"dive {-slope.min():g} deg")
        agl = xyz[:, 2] - terrain(xyz[:, 0], xyz[:, 1])
        expect(agl.min() >= v.min_agl_m - 1e-6, seed, f"height above terrain {agl.min():g} m")
        expect(xyz[:, 2].max() <= v.max_altitude_m + 1e-6, seed, "altitude")
        if len(centers):
            dist = np.linalg.norm(xyz[:, None, :2] - centers[None], axis=-1)
            inside = (dist - keep_out[None]).min()
            expect(inside >= -1e-6, seed, f"{-inside:g} m inside a threat + margin")
        spacing = np.linalg.norm(np.diff(xyz, axis=0), axis=1).max()
        expect(spacing <= 10.0 * (1 + 1e-9), seed, f"sample spacing {spacing:g} m")
    assert not problems, f"{mission.stem}:\n" + "\n".join(problems)

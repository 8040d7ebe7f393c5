"""`uavplan batch`: many scenarios planned, checked, exported and flown, one folder each,
the client writing every file, and a summary table of them all."""

from __future__ import annotations

import json

import pytest
import yaml

from mission_planner.cli import main
from mission_planner.cli.batch import folder_names

from helpers import MISSIONS, paper_data


def test_folder_names_are_the_stems_made_unique():
    paths = ["a/paper.yaml", "b/paper.yaml", "paper-2.yaml", "c/dense.yml", "paper.yaml"]
    assert folder_names(paths) == ["paper", "paper-2", "paper-2-2", "dense", "paper-3"]


@pytest.mark.slow
def test_two_scenarios_planned_exported_and_flown(tmp_path, capsys):
    """The paper scenario and a copy of it under another folder (same stem), validated:
    exit 0, a folder each with the files `uavplan run` writes, and the table."""
    other = tmp_path / "other" / "paper.yaml"
    other.parent.mkdir()
    data = paper_data()
    data["planner"]["seed"] = 2
    other.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    argv = ["batch", str(MISSIONS / "paper.yaml"), str(other), "--validate", "--workers", "2"]
    assert main([*argv, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 of 2 scenarios ok." in printed
    assert printed.strip().splitlines()[-1] == "PASS"
    doc = json.loads((out / "batch.json").read_text())
    assert doc["format_version"] == 1  # batch.json through its model
    assert doc["passed"] is True and doc["validated"] is True
    assert [r["name"] for r in doc["scenarios"]] == ["paper", "paper-2"]
    costs = set()
    for r in doc["scenarios"]:
        folder = out / r["name"]
        for name in ("plan.json", "mission.plan", "mission.waypoints", "mission.param",
                     "validation.json", "flight.csv"):  # fmt: skip
            assert (folder / name).exists(), (r["name"], name)
        plan = json.loads((folder / "plan.json").read_text())
        assert r["feasible"] is plan["feasible"] is True and r["flyable"] is True
        assert r["cost"] == plan["cost"] and r["checks_failed"] == 0
        assert r["checks_total"] > 0 and r["error"] is None and r["ok"] is True
        flown = json.loads((folder / "validation.json").read_text())
        v = r["validation"]
        assert v["passed"] is flown["passed"] is True
        assert v["cross_track_p95_m"] == flown["cross_track_error_m"]["p95"]
        assert v["cross_track_max_m"] == flown["cross_track_error_m"]["max"]
        assert v["min_agl_m"] == flown["min_agl_m"] > 100
        assert v["seconds_inside_threats"] == 0.0
        assert flown["mission_file"] == str(folder / "mission.plan")
        costs.add(r["cost"])
    assert len(costs) == 2  # two seeds, two plans: not one result written twice
    table = (out / "batch.md").read_text()
    assert table.startswith("| scenario | feasible | cost | checks passed | flyable |")
    assert "| paper | yes |" in table and "| paper-2 | yes |" in table
    assert not [p for p in out.rglob(".*")]  # no temporary left


@pytest.mark.slow
def test_batch_plans_what_uavplan_plan_plans(tmp_path):
    out = tmp_path / "batch"
    assert main(["batch", str(MISSIONS / "paper.yaml"), "--workers", "1", "--quiet",
                 "--out", str(out)]) == 0  # fmt: skip
    assert main(["plan", str(MISSIONS / "paper.yaml"), "--quiet", "--out", str(tmp_path)]) == 0
    ours = json.loads((out / "paper" / "plan.json").read_text())
    theirs = json.loads((tmp_path / "plan.json").read_text())
    ours.pop("wall_time_s"), theirs.pop("wall_time_s")
    assert ours == theirs
    for name in ("mission.plan", "mission.waypoints", "mission.param"):
        assert (out / "paper" / name).read_text() == (tmp_path / name).read_text()
    row = json.loads((out / "batch.json").read_text())["scenarios"][0]
    assert "validation" not in row and row["ok"] is True


@pytest.mark.slow
def test_an_infeasible_scenario_exits_1_and_gets_no_mission_files(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["batch", str(MISSIONS / "paper.yaml"), str(MISSIONS / "valley.yaml"),
            "--generations", "3", "--population", "20", "--quiet", "--workers", "2"]  # fmt: skip
    assert main([*argv, "--out", str(out)]) == 1
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("FAIL: paper: ") and "valley: " in last, last
    doc = json.loads((out / "batch.json").read_text())
    assert doc["passed"] is False
    for r in doc["scenarios"]:
        assert r["feasible"] is False and r["flyable"] is False and r["ok"] is False
        assert (out / r["name"] / "plan.json").exists()
        assert not (out / r["name"] / "mission.plan").exists()
    assert "0 of 2 scenarios ok." in (out / "batch.md").read_text()


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["missing.yaml"], "cannot read scenario"),
        (["--generations", "0"], "--generations"),
        (["--validate", "--wind-from", "400"], "wind"),
    ],
)
def test_bad_input_exits_2_before_anything_runs(tmp_path, capsys, extra, words):
    out = tmp_path / "out"
    argv = ["batch", str(MISSIONS / "paper.yaml"), *extra, "--out", str(out), "--quiet"]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusal of an option out of its range
        code = exc.code
    assert code == 2
    assert words in capsys.readouterr().err
    assert not out.exists()

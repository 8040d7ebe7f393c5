"""Mission validation in CI (#29): the JUnit XML (read by junitparser, valid against a
JUnit schema), the step summary, the GitHub annotations, the baseline comparison, and the
example workflow, composite action and GitLab job checked against their schemas."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xmlschema
import yaml
from junitparser import Failure, JUnitXml

from mission_planner.cli import main
from mission_planner.errors import UavplanError
from mission_planner.mission.documents import BatchDocument, BatchRow, MonteCarloGate
from mission_planner.study import ci
from mission_planner.world.scenario_file import parse_scenario

from helpers import DATA, MISSIONS, ROOT, paper_data, run_cli
from sample_documents import STATS, validation_json

SCHEMA = xmlschema.XMLSchema(DATA / "junit.xsd")
PAPER = MISSIONS / "paper.yaml"


def github_env() -> dict[str, str]:
    return {**os.environ, "GITHUB_ACTIONS": "true", "GITHUB_WORKSPACE": str(ROOT)}


def read_junit(path: Path) -> dict[str, dict[str, Any]]:
    """The XML checked against the schema, then read by junitparser: per suite, per case,
    its failure (or error) message, or None when it passed."""
    SCHEMA.validate(str(path))
    out: dict[str, dict[str, Any]] = {}
    for suite in JUnitXml.fromfile(str(path)):
        out[suite.name] = {
            case.name: next((r.message for r in case.result if r.message is not None), None)
            for case in suite
        }
    return out


def annotations(stdout: str) -> list[str]:
    return [line for line in stdout.splitlines() if line.startswith("::error ")]


# -- a flight block, as batch.json holds it ----------------------------------------------


def flight(**over: Any) -> dict[str, Any]:
    block = {
        "passed": True,
        "cross_track_p95_m": 10.0,
        "cross_track_max_m": 15.0,
        "min_agl_m": 900.0,
        "required_min_agl_m": 100.0,
        "seconds_inside_threats": 0.0,
        "threats_entered": [],
        "seconds_inside_zones": 0.0,
        "zones_entered": [],
        "fence_breaches": 0,
        "waypoints_reached": 13,
        "waypoints_total": 13,
        "completed": True,
        "crash": None,
        "failures": [],
    }
    return {**block, **over}


def scenario_row(name: str = "paper", ok: bool = True, **validation: Any) -> BatchRow:
    return BatchRow.model_validate(
        {
            "name": name,
            "scenario_file": "missions/paper.yaml",
            "error": None,
            "feasible": True,
            "flyable": True,
            "check_groups": [],
            "validation": flight(**validation),
            "ok": ok,
        }
    )


# batch.json's keys around its rows.
BATCH = {"format_version": 1, "validated": True, "passed": True, "workers": 1, "wall_time_s": 1.0}


def batch_json(*rows: BatchRow) -> dict[str, Any]:
    """A batch.json of these rows, as `uavplan batch` writes it."""
    return json.loads(BatchDocument.model_validate({**BATCH, "scenarios": rows}).to_text())


def mc(flights: int, failed: int, bound: float) -> dict[str, Any]:
    return {
        "flights": flights,
        "failed": failed,
        "confidence": 0.95,
        "failure_upper_bound": bound,
        "failures": [],
    }


# -- the baseline --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("then", "now", "failed"),
    [
        ({}, {}, []),
        # Cross-track: more than 20 % and more than 1 m worse.
        ({}, {"cross_track_p95_m": 12.5}, ["baseline legs cross-track p95"]),
        ({}, {"cross_track_p95_m": 11.9}, []),
        ({"cross_track_p95_m": 2.0}, {"cross_track_p95_m": 2.9}, []),
        ({"cross_track_p95_m": 2.0}, {"cross_track_p95_m": 3.1}, ["baseline legs cross-track p95"]),
        ({}, {"cross_track_max_m": 18.1}, ["baseline legs cross-track max"]),
        # Any second more in a threat or a zone, any fence breach more.
        ({}, {"seconds_inside_threats": 0.1}, ["baseline seconds in threats"]),
        ({"seconds_inside_threats": 3.0}, {"seconds_inside_threats": 3.0}, []),
        ({}, {"seconds_inside_zones": 0.5}, ["baseline seconds in zones"]),
        ({}, {"fence_breaches": 1}, ["baseline fence breaches"]),
        # A worse Monte-Carlo failure bound.
        (
            {"monte_carlo": mc(50, 0, 0.058)},
            {"monte_carlo": mc(50, 1, 0.089)},
            ["baseline Monte-Carlo failure rate bound"],
        ),
        ({"monte_carlo": mc(50, 1, 0.089)}, {"monte_carlo": mc(50, 0, 0.058)}, []),
    ],
)
def test_a_figure_worse_than_the_baseline_beyond_its_tolerance_fails_naming_it(
    then: dict[str, Any], now: dict[str, Any], failed: list[str]
) -> None:
    baseline = ci.parse_baseline(batch_json(scenario_row(**then)), source="b.json")
    rows = [scenario_row(**now)]
    regressions = ci.compare_with_baseline(rows, baseline)
    suites = ci.suites(rows, max_failure_rate=0.5, regressions=regressions)
    regressed = [c for c in suites[0].failures if c.name.startswith("baseline")]
    assert [c.name for c in regressed] == failed
    for case in regressed:
        assert case.failure is not None and case.name.removeprefix("baseline ") in case.failure
        assert "baseline" in case.failure and "allowed up to" in case.failure


def test_a_scenario_the_baseline_passed_that_fails_now_and_one_it_lacks() -> None:
    baseline = ci.parse_baseline(batch_json(scenario_row("a")), source="b.json")
    rows = [scenario_row("a", ok=False), scenario_row("new")]
    regressions = ci.compare_with_baseline(rows, baseline)
    assert [c.name for c in regressions["a"] if c.failure] == ["baseline verdict"]
    assert [c.skipped for c in regressions["new"]] == ["new is not in the baseline"]


def test_a_validation_json_is_a_baseline_for_every_row() -> None:
    doc = validation_json(
        cross_track_error_m={**STATS, "p95": 4.0, "max": 15.0, "straight": STATS, "turns": STATS}
    )
    baseline = ci.parse_baseline(doc, source="validation.json")
    regressions = ci.compare_with_baseline([scenario_row(cross_track_p95_m=9.0)], baseline)
    assert [c.name for c in regressions["paper"] if c.failure] == ["baseline legs cross-track p95"]


@pytest.mark.parametrize(
    ("document", "field"),
    [
        (
            {
                **BATCH,
                "scenarios": [
                    {
                        "name": "a",
                        "ok": True,
                        "validation": {"passed": True, "cross_track_p95_m": True},
                    }
                ],
            },
            "scenarios[0].validation.cross_track_p95_m",
        ),
        (
            {
                **BATCH,
                "scenarios": [
                    {
                        "name": "a",
                        "ok": True,
                        "validation": {"passed": True, "cross_track_p95_m": -1},
                    }
                ],
            },
            "scenarios[0].validation.cross_track_p95_m",
        ),
        (
            {
                **BATCH,
                "scenarios": [
                    {
                        "name": "a",
                        "ok": True,
                        "validation": {"passed": True, "fence_breaches": 10**30},
                    }
                ],
            },
            "scenarios[0].validation.fence_breaches",
        ),
        ({**BATCH, "scenarios": [{"ok": True}]}, "scenarios[0].name"),
        ({**BATCH, "scenarios": "all"}, "scenarios"),
        ([1, 2], None),
        (
            {**BATCH, "scenarios": [{"name": "a", "ok": True}, {"name": "a", "ok": False}]},
            "scenarios",
        ),
        # A batch.json of another version, or from before the key.
        ({**BATCH, "format_version": 2, "scenarios": []}, "format_version"),
        ({"scenarios": []}, "format_version"),
        # A validation.json without its version, or without its keys.
        ({"cross_track_error_m": {"p95": 1.0}}, "format_version"),
        ({"format_version": 1, "cross_track_error_m": {"p95": 1.0}}, "passed"),
    ],
)
def test_a_bad_baseline_is_refused_naming_the_field(document: Any, field: str | None) -> None:
    with pytest.raises(UavplanError) as raised:
        ci.parse_baseline(document, source="b.json")
    assert raised.value.path == "b.json" and raised.value.field == field


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (
            '{"scenarios": [{"name": "a", "ok": true, "validation": {"cross_track_p95_m": NaN}}]}',
            "NaN is not a number",
        ),
        ("{not json", "invalid JSON"),
        (
            json.dumps(
                {
                    **BATCH,
                    "scenarios": [
                        {
                            "name": "a",
                            "ok": True,
                            "validation": {"passed": True, "cross_track_p95_m": "x"},
                        }
                    ],
                }
            ),
            "scenarios[0].validation.cross_track_p95_m",
        ),
        (None, "directory, expected a regular file"),
    ],
)
def test_a_bad_baseline_file_exits_2_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str | None, words: str
) -> None:
    baseline = tmp_path / "baseline.json"
    if text is None:
        baseline.mkdir()
    else:
        baseline.write_text(text)
    out = tmp_path / "out"
    argv = ["batch", str(PAPER), "--out", str(out), "--quiet", "--baseline", str(baseline)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(baseline) in err and words in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("command", "extra", "words"),
    [
        ("batch", ["--update-baseline"], "--update-baseline: says where"),
        (
            "batch",
            ["--validate", "--monte-carlo", "2", "--max-failure-rate", "1.5"],
            "--max-failure-rate: expected a rate from 0 to below 1, got 1.5",
        ),
        ("batch", ["--validate", "--max-failure-rate", "0.1"], "needs Monte-Carlo flights"),
        ("batch", ["--monte-carlo", "5"], "--monte-carlo: expected a number of flights"),
        ("batch", ["--validate", "--monte-carlo", "0"], "--monte-carlo: expected"),
        ("validate", ["--max-failure-rate", "nan", "--monte-carlo", "3"], "--max-failure-rate"),
        ("validate", ["--update-baseline"], "--update-baseline: says where"),
        ("batch", ["--junit", "."], ".: --junit: a directory, expected a file name"),
        ("batch", ["--junit", "r", "--summary", "r"], "r: --summary: is also --junit's file"),
        (
            "validate",
            ["--summary", "/dev/null"],
            "/dev/null: --summary: a character device, expected a regular file",
        ),
    ],
)
def test_bad_ci_options_exit_2_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, extra: list[str], words: str
) -> None:
    out = tmp_path / "out"
    if command == "batch":
        argv = ["batch", str(PAPER)]
    else:
        argv = ["validate", str(tmp_path / "mission.plan"), "--scenario", str(PAPER)]
    assert main([*argv, *extra, "--out", str(out), "--quiet"]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


def test_the_junit_xml_holds_any_scenario_name_and_message() -> None:
    """Characters XML 1.0 cannot hold (a YAML "\\a" in a scenario's name) are replaced,
    the rest escaped: the document stays valid and reads back."""
    row = scenario_row(
        name='bell\a <&> "q" ]]>',
        seconds_inside_threats=1.0,
        failures=["entered threat(s) 0: a\x00b \ud800 <tag>"],
    )
    text = ci.junit_xml(ci.suites([row]))
    SCHEMA.validate(text)
    (suite,) = JUnitXml.fromstring(text.encode())
    assert suite.name == 'bell\ufffd <&> "q" ]]>'
    case = next(c for c in suite if c.name == "flight seconds in threats")
    (failure,) = case.result
    assert isinstance(failure, Failure) and "a\ufffdb \ufffd <tag>" in (failure.message or "")
    # The summary and the annotations are text files and lines: no lone surrogate either.
    for out in (
        ci.summary_markdown(ci.suites([row])),
        *ci.github_annotations(ci.suites([row]), {}),
    ):
        out.encode("utf-8")


def test_each_flight_failure_is_one_figure_and_an_unknown_one_is_kept() -> None:
    said = [
        "crashed (terrain) at 12.0 s, at (5, 6) m, 500 m AMSL over terrain at 500 m",
        "entered threat(s) 2: 3.0 s inside, 10.0 m deep (in the legs)",
        "entered zone(s) 0 (corridor), inclusion: 8.0 s inside a no-fly zone or outside an "
        "inclusion zone, 40.0 m deep",
        "breached the fence 2 time(s)",
        "60.0 m above terrain, below the minimum 100 m (the autopilot's height control ...)",
        "did not complete: 5 of 13 waypoints reached",
        "something new",
    ]
    row = scenario_row(
        passed=False,
        crash="terrain",
        seconds_inside_threats=3.0,
        threats_entered=[2],
        seconds_inside_zones=8.0,
        zones_entered=[0],
        fence_breaches=2,
        min_agl_m=60.0,
        waypoints_reached=5,
        completed=False,
        failures=said,
    )
    (suite,) = ci.suites([row])
    failed = {c.name: c.failure for c in suite.failures}
    assert list(failed) == [
        "flight seconds in threats",
        "flight seconds in zones (no-fly, or out of an inclusion zone)",
        "flight fence breaches",
        "flight min AGL",
        "flight waypoints reached",
        "flight no crash",
        "flight other failures",
    ]
    assert failed["flight no crash"] == said[0]
    assert failed["flight seconds in threats"].endswith(said[1])
    assert failed["flight seconds in zones (no-fly, or out of an inclusion zone)"].endswith(said[2])
    assert failed["flight min AGL"] == "flight min AGL: 60.0 m, at least 100.0 m"
    assert failed["flight other failures"] == "something new"


# -- the Monte-Carlo gate ------------------------------------------------------------------


def test_the_monte_carlo_bound_is_gated_by_max_failure_rate() -> None:
    row = scenario_row(monte_carlo=mc(60, 0, 0.0487))
    (suite,) = ci.suites([row], max_failure_rate=0.05)
    assert suite.passed
    (suite,) = ci.suites([row], max_failure_rate=0.01)
    (case,) = suite.failures
    assert case.name == "flight Monte-Carlo failure rate bound"
    assert "bound 4.9%, above --max-failure-rate 1.0%" in (case.failure or "")
    # Without a rate, one failed flight fails, whatever the bound.
    (suite,) = ci.suites([scenario_row(monte_carlo=mc(1000, 1, 0.0047))])
    assert [c.name for c in suite.failures] == ["flight Monte-Carlo failure rate bound"]
    assert ci.monte_carlo_passed(MonteCarloGate(**mc(1000, 1, 0.0047)), 0.01)


# -- annotations ---------------------------------------------------------------------------


def test_annotations_point_at_the_scenario_line_and_escape_what_github_parses() -> None:
    text = PAPER.read_text()
    lines = ci.scenario_lines(text)
    numbered = text.splitlines()
    assert "{center: [38, 50]" in numbered[lines["threats[1]"] - 1]
    assert "min_agl_m" in numbered[lines["vehicle.min_agl_m"] - 1]
    row = scenario_row(
        seconds_inside_threats=4.5,
        threats_entered=[1],
        failures=["entered threat(s) 1: 4.5 s inside, 30.0 m deep"],
    )
    row = row.model_copy(update={"scenario_file": "dir,a:b/paper%.yaml"})
    (suite,) = ci.suites([row])
    (line,) = ci.github_annotations([suite], {"dir,a:b/paper%.yaml": lines})
    assert line.startswith(
        f"::error file=dir%2Ca%3Ab/paper%25.yaml,line={lines['threats[1]']},"
        "title=paper%3A flight seconds in threats::"
    )
    assert line.endswith(
        "flight seconds in threats: 4.5 s, at most 0.0 s: entered threat(s) 1: 4.5 s inside, "
        "30.0 m deep"
    )
    # A message over lines stays one workflow command.
    case = ci.Case(name="x", failure="one\ntwo 100%")
    (line,) = ci.github_annotations([ci.Suite(name="s", scenario_file="f", cases=(case,))], {})
    assert line == "::error file=f,line=1,title=s%3A x::one%0Atwo 100%25"


# -- a real batch: an infeasible plan's failing checks -------------------------------------


@pytest.mark.slow
def test_an_infeasible_plan_fails_with_its_checks_named_in_xml_summary_and_annotations(
    tmp_path: Path,
) -> None:
    """Planned on far too small a budget: the plan is infeasible and some checks fail; each
    failing check (as plan.json holds it) is a failed case in the JUnit XML, a line in the
    summary and an annotation on the scenario file; exit 1."""
    out, junit, summary = tmp_path / "out", tmp_path / "junit.xml", tmp_path / "summary.md"
    done = run_cli(
        "batch",
        str(PAPER),
        "--generations",
        "3",
        "--population",
        "20",
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(out),
        "--junit",
        str(junit),
        "--summary",
        str(summary),
        env=github_env(),
    )
    assert done.returncode == 1, done.stderr
    plan = json.loads((out / "paper" / "plan.json").read_text())
    failing = sorted(
        {
            f"check {c['kind']} {c['quantity']}"
            for c in plan["checks"]
            if not c["passed"] and c.get("severity", "check") == "check"
        }
    )
    assert failing, "the budget is meant to leave checks failing"
    cases = read_junit(junit)["paper"]
    assert cases["plan feasible"] is not None and "no feasible path" in cases["plan feasible"]
    assert sorted(n for n, m in cases.items() if m is not None and n.startswith("check")) == failing
    for name in failing:
        assert "failed at" in cases[name]
    text = summary.read_text()
    assert text.startswith("## uavplan validation: FAILED")
    assert all(f"**{name}**" in text for name in failing)
    notes = annotations(done.stdout)
    assert len(notes) == len(failing) + 1
    for name in failing:
        assert any(f"title=paper%3A {name}::" in n for n in notes)
    assert all(n.startswith("::error file=missions/paper.yaml,line=") for n in notes)


# -- the workflow, the action, the GitLab job ----------------------------------------------


def schema_check(schema: str, path: Path) -> subprocess.CompletedProcess[str]:
    """check-jsonschema against one of the SchemaStore schemas it ships (offline)."""
    return subprocess.run(
        [sys.executable, "-m", "check_jsonschema", "--builtin-schema", schema, str(path)],
        capture_output=True,
        text=True,
        check=False,
    )


def assert_valid(schema: str, path: Path) -> None:
    done = schema_check(schema, path)
    assert done.returncode == 0, done.stdout + done.stderr


def fenced(markdown: str, label: str) -> str:
    """The fenced block of docs/ci.md that follows the line `<!-- label -->`."""
    match = re.search(rf"<!-- {label} -->\n```ya?ml\n(.*?)```", markdown, re.S)
    assert match is not None, label
    return match.group(1)


@pytest.mark.slow
def test_the_example_workflow_action_and_gitlab_job_are_valid(tmp_path: Path) -> None:
    workflow = ROOT / ".github" / "workflows" / "example-validate.yml"
    action = ROOT / ".github" / "actions" / "uavplan-validate" / "action.yml"
    docs = (ROOT / "docs" / "ci.md").read_text()
    # The workflow in the docs is the one in the repository, to copy as it is.
    assert fenced(docs, "github-workflow") == workflow.read_text()
    assert_valid("vendor.github-workflows", workflow)
    assert_valid("vendor.github-actions", action)
    gitlab = tmp_path / ".gitlab-ci.yml"
    gitlab.write_text(fenced(docs, "gitlab-ci"))
    assert_valid("vendor.gitlab-ci", gitlab)
    # The check can fail: a step misspelt, an input the action does not have.
    broken = tmp_path / "broken.yml"
    broken.write_text(workflow.read_text().replace("    steps:", "    step:"))
    assert schema_check("vendor.github-workflows", broken).returncode == 1
    broken.write_text(action.read_text().replace("using: composite", "using: compose"))
    assert schema_check("vendor.github-actions", broken).returncode == 1
    if shutil.which("actionlint"):  # not installable offline (it downloads its binary)
        done = subprocess.run(
            ["actionlint", str(workflow)], capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, done.stdout
    # The action runs what the docs say: batch with --junit and --summary, and its inputs.
    steps = yaml.safe_load(action.read_text())
    assert set(steps["inputs"]) >= {"scenarios", "baseline", "monte-carlo", "max-failure-rate"}
    run = " ".join(s.get("run", "") for s in steps["runs"]["steps"])
    assert "uavplan batch" in run and "--junit" in run and "--summary" in run
    assert "GITHUB_STEP_SUMMARY" in run


# -- real flights (JSBSim) -----------------------------------------------------------------


@pytest.fixture(scope="module")
def baseline_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper scenario planned and flown by batch, its batch.json made the baseline."""
    root = tmp_path_factory.mktemp("baseline")
    done = run_cli(
        "batch",
        str(PAPER),
        "--validate",
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(root / "out"),
        "--baseline",
        str(root / "baseline.json"),
        "--update-baseline",
        "--junit",
        str(root / "junit.xml"),
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return root


@pytest.mark.slow
def test_a_baseline_run_passes_and_a_worse_mission_fails_naming_the_figure(
    baseline_run: Path, tmp_path: Path
) -> None:
    baseline = baseline_run / "baseline.json"
    doc = json.loads(baseline.read_text())
    assert doc == json.loads((baseline_run / "out" / "batch.json").read_text())
    assert doc["passed"] is True
    assert all(m is None for m in read_junit(baseline_run / "junit.xml")["paper"].values())

    def batch(scenario: Path, name: str) -> tuple[subprocess.CompletedProcess[str], Path, Path]:
        junit, summary = tmp_path / f"{name}.xml", tmp_path / f"{name}.md"
        done = run_cli(
            "batch",
            str(scenario),
            "--validate",
            "--workers",
            "1",
            "--quiet",
            "--out",
            str(tmp_path / name),
            "--baseline",
            str(baseline),
            "--junit",
            str(junit),
            "--summary",
            str(summary),
            env=github_env(),
        )
        return done, junit, summary

    same, junit, _ = batch(PAPER, "same")
    assert same.returncode == 0, same.stdout + same.stderr
    cases = read_junit(junit)["paper"]
    assert cases["baseline legs cross-track p95"] is None and annotations(same.stdout) == []
    # The same scenario (same name), its autopilot's bank limited to 24 deg: the turns
    # the plan sized for the vehicle's 30 deg are flown wide (at 20 deg the loiter's
    # check fails and nothing is flown).
    data = paper_data()
    data["simulation"]["max_bank_deg"] = 24
    worse = tmp_path / "worse" / "paper.yaml"
    worse.parent.mkdir()
    worse.write_text(yaml.safe_dump(data))
    done, junit, summary = batch(worse, "worse")
    assert done.returncode == 1, done.stdout + done.stderr
    cases = read_junit(junit)["paper"]
    message = cases["baseline legs cross-track p95"]
    assert message is not None and "legs cross-track p95 worsened" in message
    assert "**baseline legs cross-track p95**" in summary.read_text()
    assert any(
        "title=paper%3A baseline legs cross-track p95::" in n for n in annotations(done.stdout)
    )
    # The flight itself passed its limits: the baseline alone fails it.
    assert json.loads((tmp_path / "worse" / "batch.json").read_text())["passed"] is True


def threat_lat_lon(k: int) -> tuple[float, float]:
    scenario = parse_scenario(paper_data(), source=str(PAPER))
    threat = scenario.threats[k]
    x, y = (c * scenario.scale for c in threat.center)
    lat, lon, _ = np.asarray(scenario.frame.geo.to_geodetic([[x, y, 0.0]])).reshape(3)
    return float(lat), float(lon)


@pytest.mark.slow
def test_a_waypoint_moved_into_a_threat_fails_naming_the_threat(
    baseline_run: Path, tmp_path: Path
) -> None:
    plan = json.loads((baseline_run / "out" / "paper" / "mission.plan").read_text())
    lat, lon = threat_lat_lon(1)
    items = plan["mission"]["items"]
    waypoints = [i for i in items if i["command"] == 16][1:]  # not the one over home
    nearest = min(waypoints, key=lambda i: np.hypot(i["params"][4] - lat, i["params"][5] - lon))
    nearest["params"][4:6] = [lat, lon]
    broken = tmp_path / "broken" / "mission.plan"  # no plan.json beside it: its own path
    broken.parent.mkdir()
    broken.write_text(json.dumps(plan))
    junit, summary = tmp_path / "junit.xml", tmp_path / "summary.md"
    done = run_cli(
        "validate",
        str(broken),
        "--scenario",
        str(PAPER),
        "--out",
        str(tmp_path / "v"),
        "--quiet",
        "--junit",
        str(junit),
        "--summary",
        str(summary),
        env=github_env(),
    )
    assert done.returncode == 1, done.stdout + done.stderr
    message = read_junit(junit)["paper"]["flight seconds in threats"]
    assert message is not None and "entered threat(s) T2" in message
    assert "**flight seconds in threats**" in summary.read_text()
    line = ci.scenario_lines(PAPER.read_text())["threats[1]"]
    assert any(
        n.startswith(
            f"::error file=missions/paper.yaml,line={line},title=paper%3A flight "
            "seconds in threats::"
        )
        for n in annotations(done.stdout)
    ), done.stdout


@pytest.mark.slow
def test_a_flight_leaving_an_inclusion_zone_fails_naming_the_zones(
    baseline_run: Path, tmp_path: Path
) -> None:
    """The mission flown against the same scenario with an inclusion zone: a corridor 600 m
    wide along the straight line from start to goal, which the path around the threats
    leaves."""
    scenario = parse_scenario(paper_data(), source=str(PAPER))
    s = scenario.scale
    start, goal = np.array(scenario.start[:2]) * s, np.array(scenario.goal[:2]) * s
    along = (goal - start) / np.linalg.norm(goal - start)
    side = np.array([-along[1], along[0]]) * 300.0
    ends = (start - 3000 * along, goal + 3000 * along)
    corners = [ends[0] - side, ends[1] - side, ends[1] + side, ends[0] + side]
    geo = np.asarray(scenario.frame.geo.to_geodetic([[x, y, 0.0] for x, y in corners]))
    ring = [[float(lon), float(lat)] for lat, lon, _ in geo.reshape(-1, 3)]
    feature = {
        "type": "Feature",
        "properties": {"name": "corridor", "kind": "inclusion"},
        "geometry": {"type": "Polygon", "coordinates": [[*ring, ring[0]]]},
    }
    folder = tmp_path / "zoned"
    folder.mkdir()
    (folder / "corridor.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": [feature]})
    )
    data = paper_data()
    data["zones"] = "corridor.geojson"
    zoned = folder / "paper.yaml"
    zoned.write_text(yaml.safe_dump(data, sort_keys=False))
    mission = tmp_path / "mission.plan"
    shutil.copy(baseline_run / "out" / "paper" / "mission.plan", mission)
    junit, summary = tmp_path / "junit.xml", tmp_path / "summary.md"
    done = run_cli(
        "validate",
        str(mission),
        "--scenario",
        str(zoned),
        "--out",
        str(tmp_path / "v"),
        "--quiet",
        "--junit",
        str(junit),
        "--summary",
        str(summary),
        env=github_env(),
    )
    assert done.returncode == 1, done.stdout + done.stderr
    name = "flight seconds in zones (no-fly, or out of an inclusion zone)"
    message = read_junit(junit)["paper"][name]
    assert message is not None and "at most 0.0 s: entered zone(s) Z1 (corridor)" in message
    assert f"**{name}**" in summary.read_text()
    line = ci.scenario_lines(zoned.read_text())["zones"]
    assert "zones: corridor.geojson" in zoned.read_text().splitlines()[line - 1]
    assert any(
        f",line={line},title=paper%3A flight seconds in zones" in n
        for n in annotations(done.stdout)
    ), done.stdout


@pytest.mark.slow
def test_batch_flies_monte_carlo_and_gates_its_failure_bound(tmp_path: Path) -> None:
    """Two Monte-Carlo flights that pass still bound the failure rate at 77.6 % (95 %,
    Clopper-Pearson): above --max-failure-rate 0.5, the scenario fails naming the bound."""
    junit = tmp_path / "junit.xml"
    done = run_cli(
        "batch",
        str(PAPER),
        "--validate",
        "--monte-carlo",
        "2",
        "--max-failure-rate",
        "0.5",
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(tmp_path / "out"),
        "--junit",
        str(junit),
        env=github_env(),
    )
    assert done.returncode == 1, done.stdout + done.stderr
    flown = json.loads((tmp_path / "out" / "paper" / "validation.json").read_text())
    assert flown["passed"] is True and flown["monte_carlo"]["flights"] == 2
    row = json.loads((tmp_path / "out" / "batch.json").read_text())["scenarios"][0]
    block = row["validation"]["monte_carlo"]
    assert block["failed"] == flown["monte_carlo"]["rates"]["failed"]["count"] == 0
    assert block["failure_upper_bound"] == pytest.approx(1 - 0.05**0.5)
    assert row["ok"] is False
    message = read_junit(junit)["paper"]["flight Monte-Carlo failure rate bound"]
    assert message is not None and "bound 77.6%, above --max-failure-rate 50.0%" in message
    (note,) = annotations(done.stdout)
    line = ci.scenario_lines(PAPER.read_text())["simulation"]
    assert note.startswith(f"::error file=missions/paper.yaml,line={line},")

"""report.html: self-contained, with the plan, checks, and flight when present; and it
renders in headless Chromium without JavaScript errors."""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from mission_planner.cli import report as report_cli
from mission_planner.errors import MissionFileError
from mission_planner.mission.plan_file import PlanDocument, write_plan_json
from mission_planner.planning.planner import plan
from mission_planner.study.report import read_flight_csv, write_report
from mission_planner.world.scenario_file import load_scenario

from helpers import MISSIONS, run_cli_child
from sample_documents import STATS, validation_json

FLIGHT_HEADER = (
    "time_s,latitude_deg,longitude_deg,altitude_m,x_m,y_m,z_m,roll_deg,pitch_deg,yaw_deg,"
    "airspeed_m_s,throttle,cross_track_error_m"
)


@pytest.fixture(scope="module")
def plan_doc():
    scenario = load_scenario(MISSIONS / "paper.yaml")
    return PlanDocument.of(plan(scenario, population=20, generations=30, seed=2))


def _run_dir(tmp_path: Path, plan_doc: PlanDocument, **extra) -> Path:
    out = tmp_path / "run"
    write_plan_json(PlanDocument.model_validate({**plan_doc.to_json(), **extra}), out)
    return out


def _flight(out: Path, waypoints: list[list[float]]) -> None:
    pts = np.asarray(waypoints)
    dense = np.concatenate(
        [np.linspace(a, b, 5, endpoint=False) for a, b in itertools.pairwise(pts)]
    )
    rows = [FLIGHT_HEADER]
    for i, (x, y, z) in enumerate(dense):
        rows.append(f"{i:.3f},47.4,8.5,{z:.2f},{x:.2f},{y:.2f},{z:.2f},0,0,0,45,0.6,1.5")
    (out / "flight.csv").write_text("\n".join(rows) + "\n")
    validation = validation_json(
        passed=False,
        failures=["did not complete: 9 of 11 waypoints reached"],
        waypoints_reached=9,
        waypoints_total=11,
        completed=False,
    )
    (out / "validation.json").write_text(json.dumps(validation))


@pytest.mark.slow
def test_report_of_a_plan_is_self_contained(tmp_path, plan_doc):
    out = _run_dir(tmp_path, plan_doc)
    path = write_report(out)
    assert path == out / "report.html"
    page = path.read_text()
    # plotly.js inside the page, and nothing fetched from anywhere.
    assert "Plotly.newPlot" in page and len(page) > 1_000_000
    assert not re.search(r"<script[^>]+src=", page)
    assert not re.search(r"<link[^>]+href=\"https?:", page)
    assert "Cost terms" in page and "Planner constraints" in page
    for term in plan_doc.cost_terms:
        assert f"<td>{term}</td>" in page
    assert "planned waypoints" in page and "smoothed path" in page
    assert "flown trajectory" not in page
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left


def test_report_shows_checks_and_the_flight(tmp_path, plan_doc):
    checks = [
        {"kind": "waypoint", "index": 3, "quantity": "turn_angle", "value": 71.5,
         "limit": 60.0, "unit": "deg", "passed": False},
        {"kind": "segment", "index": 2, "quantity": "threat_clearance", "value": 250.0,
         "limit": 100.0, "unit": "m", "passed": True, "threat": 4},
    ]  # fmt: skip
    path_enu = plan_doc.waypoints.tolist()
    out = _run_dir(tmp_path, plan_doc, checks=checks, path_enu_m=path_enu)
    _flight(out, plan_doc.waypoints.tolist())
    page = write_report(out).read_text()
    assert "Flyability checks (1 of 2 checks FAIL)" in page
    assert '<tr class="fail"><td>waypoint</td><td>3</td><td>turn_angle</td>' in page
    assert "<td>threat_clearance T5</td>" in page
    assert "flown trajectory" in page and "Flight (JSBSim) metrics" in page
    assert "<td>cross_track_error_m.p95</td><td>8.2</td>" in page
    assert "did not complete: 9 of 11 waypoints reached" in page


def test_flight_without_validation_is_not_shown_and_said_so(tmp_path, plan_doc):
    out = _run_dir(tmp_path, plan_doc)
    _flight(out, plan_doc.waypoints.tolist())
    (out / "validation.json").unlink()
    page = write_report(out).read_text()
    assert "flown trajectory" not in page
    assert "flight.csv found without its partner" in page


def test_bad_inputs_name_the_file(tmp_path, plan_doc):
    with pytest.raises(MissionFileError, match=r"nowhere: cannot read the run directory .*no such"):
        write_report(tmp_path / "nowhere")
    with pytest.raises(MissionFileError, match=r"plan\.json"):
        write_report(tmp_path)
    out = _run_dir(tmp_path, plan_doc)
    (out / "validation.json").write_text(json.dumps(validation_json()))
    (out / "flight.csv").write_text("time_s,x_m\n0,1\n")
    with pytest.raises(MissionFileError, match=r"flight.csv.*lacks column\(s\) y_m, z_m"):
        write_report(out)
    (out / "flight.csv").write_text(FLIGHT_HEADER + "\n" + ",".join(["1"] * 5) + ",oops\n")
    with pytest.raises(MissionFileError, match="line 2"):
        read_flight_csv(out / "flight.csv")
    assert not (out / "report.html").exists()


def test_report_command(tmp_path, plan_doc, capsys):
    out = _run_dir(tmp_path, plan_doc)
    parser = argparse.ArgumentParser()
    report_cli.register(parser.add_subparsers())
    args = parser.parse_args(["report", str(out)])
    assert args.func(args) == 0
    assert f"wrote {out / 'report.html'}" in capsys.readouterr().out


# -- validation.json through its model ---------------------------------------------------


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"format_version": 2}, "format_version", "format_version 2 is not one this uavplan reads"),
        ({"format_version": ...}, "format_version", "required key is missing"),
        ({"min_agl_m": "high"}, "min_agl_m", "expected a number"),
        ({"phases": [{"name": "legs"}]}, "phases[0].start_s", "required key is missing"),
        ({"waypoints_total": True}, "waypoints_total", "true"),
        ({"cross_track_error_m": {**STATS}}, "cross_track_error_m.straight", "missing"),
        ({"passed_": True}, "passed_", "unknown key"),
    ],
)
def test_report_refuses_a_validation_json_of_another_version_or_a_wrong_field(
    tmp_path, plan_doc, change, field, words
):
    out = _run_dir(tmp_path, plan_doc)
    _flight(out, plan_doc.waypoints.tolist())
    document = {k: v for k, v in {**validation_json(), **change}.items() if v is not ...}
    (out / "validation.json").write_text(json.dumps(document))
    proc = run_cli_child("report", str(out))
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert f"error: {out / 'validation.json'}: {field}: " in line, line
    assert words in line and "\n" not in line
    assert not (out / "report.html").exists()


# -- rendering in a real browser -------------------------------------------------------

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",  # tests run as root in CI containers
    "--disable-gpu",
    # No GPU here: plotly's 3-D scene needs WebGL, which Chromium then gives only through
    # its software renderer, and only when asked (fine for our own trusted local page).
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
]
# Records uncaught errors, rejected promises and console.error calls, then (after the
# plots had time to draw) writes what it saw into the DOM for --dump-dom to return.
PROBE = """<script>
window.__seen = [];
window.addEventListener('error', e => window.__seen.push('error: ' + e.message));
window.addEventListener('unhandledrejection', e => window.__seen.push('rejection: ' + e.reason));
(function () { const orig = console.error; console.error = function (...a) {
  window.__seen.push('console.error: ' + a.join(' ')); orig.apply(console, a); }; })();
window.addEventListener('load', () => setTimeout(() => {
  const plots = document.querySelectorAll('.js-plotly-plot');
  const status = {errors: window.__seen, plots: plots.length,
    gl: document.querySelectorAll('.js-plotly-plot canvas').length,
    nogl: document.body.innerText.includes('WebGL is not supported')};
  const pre = document.createElement('pre'); pre.id = 'render-status';
  pre.textContent = JSON.stringify(status); document.body.appendChild(pre);
}, 2000));
</script>"""


def _chromium(args: list[str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    profile = tmp_path / "profile"
    return subprocess.run(
        [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],  # type: ignore[list-item]
        capture_output=True,
        text=True,
        timeout=180,
        env={**os.environ, "HOME": str(tmp_path)},
        check=False,
    )


@pytest.mark.slow
@pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"),
    reason="chromium not installed (Debian package 'chromium'); CI installs it, fails without",
)
def test_report_renders_in_headless_chromium(tmp_path, plan_doc):
    out = _run_dir(tmp_path, plan_doc)
    _flight(out, plan_doc.waypoints.tolist())
    page = write_report(out).read_text()

    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("<head>", "<head>\n" + PROBE, 1))
    dom = _chromium(["--virtual-time-budget=20000", "--dump-dom", probed.as_uri()], tmp_path)
    found = re.search(r'<pre id="render-status">(.*?)</pre>', dom.stdout, re.S)
    assert found, f"the page never finished loading:\n{dom.stderr[-2000:]}"
    status = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert status["errors"] == []
    # The 3-D scene, plan view, altitude profile, cross-track and convergence charts.
    assert status["plots"] == 5
    assert status["gl"] >= 1 and not status["nogl"]  # the 3-D scene got a WebGL canvas

    shot = tmp_path / "shot.png"
    run = _chromium(
        ["--window-size=1280,1000", "--virtual-time-budget=20000", f"--screenshot={shot}",
         (out / "report.html").as_uri()],
        tmp_path,
    )  # fmt: skip
    assert shot.exists(), run.stderr[-2000:]
    image = mpimg.imread(shot)[..., :3]
    assert image.shape[:2] == (1000, 1280)
    # Not blank: many pixels away from the white background, and much variety in them.
    not_white = np.mean(np.any(image < 0.9, axis=-1))
    assert not_white > 0.1 and float(np.std(image)) > 0.1
    # The 3-D scene's area (below the title) is drawn, not an empty box.
    scene = image[150:750, 100:1100]
    assert float(np.std(scene)) > 0.1

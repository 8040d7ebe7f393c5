"""report.html's plan view, altitude profile, cross-track chart, checks and phase tables,
read back from the plotly JSON embedded in the page of a real `uavplan run`; and run
directories from before the phases (or without a flight) still render, without them."""

from __future__ import annotations

import base64
import csv
import itertools
import json
import math
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mission_planner.errors import MissionFileError
from mission_planner.mission.plan_file import PlanDocument, read_plan_json
from mission_planner.path.flyable import QUANTITIES
from mission_planner.planning.planner import plan as plan_path
from mission_planner.study.report import (
    MAX_TRACE_POINTS,
    FlightTrack,
    read_flight_track,
    render_report,
    write_report,
)
from mission_planner.world.scenario_file import load_scenario
from mission_planner.world.terrain import Terrain

from helpers import MISSIONS

PHASES = ("takeoff", "transit", "legs", "ending")


# -- reading the page back -------------------------------------------------------------


def _decode(value: Any) -> Any:
    """plotly writes numpy arrays as typed arrays ({"dtype", "bdata"}): back to arrays."""
    if isinstance(value, dict):
        if set(value) >= {"dtype", "bdata"}:
            array = np.frombuffer(base64.b64decode(value["bdata"]), dtype=value["dtype"])
            shape = value.get("shape")
            if isinstance(shape, str):  # "rows, columns"
                shape = [int(n) for n in shape.split(",")]
            return array if shape is None else array.reshape(shape)
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def figure(page: str, name: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The traces and layout of the page's figure `name`, as plotly.js receives them."""
    found = re.search(rf'Plotly\.newPlot\(\s*"figure-{name}",\s*', page)
    assert found, f"no figure {name!r} in the page"
    decoder = json.JSONDecoder()
    data, end = decoder.raw_decode(page, found.end())
    layout, _ = decoder.raw_decode(page, page.index("{", end))
    return _decode(data), _decode(layout)


def figure_names(page: str) -> list[str]:
    return re.findall(r'Plotly\.newPlot\(\s*"figure-([\w-]+)"', page)


def trace(data: list[dict[str, Any]], name: str) -> dict[str, Any]:
    found = [t for t in data if t.get("name") == name]
    assert len(found) == 1, f"{len(found)} traces named {name!r}: {[t.get('name') for t in data]}"
    return found[0]


def xy(t: dict[str, Any]) -> np.ndarray:
    return np.column_stack([np.asarray(t["x"], dtype=float), np.asarray(t["y"], dtype=float)])


def bands(layout: dict[str, Any]) -> list[float]:
    """The shaded bands' edges, x0, x1 of each in turn."""
    return [x for s in layout.get("shapes", []) if s["type"] == "rect" for x in (s["x0"], s["x1"])]


def band_names(layout: dict[str, Any]) -> list[str]:
    return [a["text"] for a in layout.get("annotations", []) if a.get("text")]


# -- run directories -------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_out(paper_run: tuple[Path, str]) -> Path:
    """The paper scenario's `uavplan run` (tests/conftest.py): plan, check, export, fly in
    JSBSim and score, the real outputs. Copied before any change."""
    return paper_run[0]


def _copy(run: Path, to: Path) -> Path:
    to.mkdir()
    for name in ("plan.json", "validation.json", "flight.csv"):
        shutil.copy(run / name, to / name)
    return to


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(path.open()))
    return rows[0], rows[1:]


def _write_csv(path: Path, header: list[str], rows: list[list[str]]) -> None:
    with path.open("w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows([header, *rows])


def with_phases(run: Path, to: Path) -> Path:
    """A copy of the real run with validation.json's `phases` and `ending` and flight.csv's
    `phase` column. SCHEMA STAND-IN: while the flight does not write these yet (or
    writes them empty), they are
    made here from the real flight (phases cut at the real waypoint times, the loiter
    circle at the real goal with the R_min-based radius); once it does, its own are used."""
    out = _copy(run, to)
    v = json.loads((out / "validation.json").read_text())
    header, rows = _read_csv(out / "flight.csv")
    time = [float(r[header.index("time_s")]) for r in rows]
    if not v.get("phases"):
        reached = sorted(w["time_s"] for w in v["waypoints"] if w["time_s"])
        cuts = [0.0, 3.0, reached[0], time[-1] - 15.0, time[-1]]
        v["phases"] = [
            {
                "name": name, "start_s": cuts[i], "end_s": cuts[i + 1],
                "cross_track_error_m": {"mean": 1.0, "p95": 2.5, "max": 4.0, "samples": 10},
                "altitude_error_m": {"mean": 0.4, "max": 1.1} if name != "takeoff" else None,
                "min_agl_m": 950.0 - i, "seconds_inside_threats": 0.0,
                "max_penetration_m": 0.0, "fence_breaches": 0,
            }
            for i, name in enumerate(PHASES)
        ]  # fmt: skip
    if not (isinstance(v.get("ending"), dict) and v["ending"].get("center_m")):
        plan = json.loads((out / "plan.json").read_text())
        goal = plan["waypoints_enu_m"][-1]
        radius = 1.2 * plan["turn_radius_min_m"]
        v["ending"] = {
            "kind": "loiter", "center_m": [goal[0], goal[1]],
            "radius_checked_m": radius, "radius_flown_m": radius + 12.0,
        }  # fmt: skip
    (out / "validation.json").write_text(json.dumps(v))
    if "phase" not in header:
        phases = v["phases"]

        def phase_at(t: float) -> str:
            inside = [p["name"] for p in phases if p["start_s"] <= t < p["end_s"]]
            return inside[0] if inside else phases[-1]["name"]

        _write_csv(
            out / "flight.csv",
            [*header, "phase"],
            [[*r, phase_at(t)] for r, t in zip(rows, time, strict=True)],
        )
    return out


def _labels(run: Path) -> list[str]:
    header, rows = _read_csv(run / "flight.csv")
    return [r[header.index("phase")] for r in rows]


# -- the plan view ---------------------------------------------------------------------


@pytest.mark.slow
def test_plan_view_draws_threats_fence_home_track_by_phase_and_loiter(paper_out, tmp_path):
    run = with_phases(paper_out, tmp_path / "run")
    page = write_report(run).read_text()
    data, layout = figure(page, "plan-view")
    plan = read_plan_json(run / "plan.json")
    scenario = plan.scenario_spec
    s, margin = scenario.scale, scenario.vehicle.threat_margin_m
    assert layout["yaxis"]["scaleanchor"] == "x" and layout["yaxis"]["scaleratio"] == 1

    # Each threat: a circle at its radius, a dashed one at radius + margin, the fence fill.
    solid = [t for t in data if t.get("legendgroup") == "threat"]
    dashed = [t for t in data if t.get("legendgroup") == "margin"]
    fence = [t for t in data if t.get("legendgroup") == "fence"]
    assert len(solid) == len(dashed) == len(fence) == len(scenario.threats) == 6
    for threat, a, b, f in zip(scenario.threats, solid, dashed, fence, strict=True):
        centre = np.asarray(threat.center) * s
        assert np.hypot(*(xy(a) - centre).T) == pytest.approx(threat.radius * s)
        assert np.hypot(*(xy(b) - centre).T) == pytest.approx(threat.radius * s + margin)
        assert b["line"]["dash"] == "dash" and "dash" not in a["line"]
        assert f["fill"] == "toself"
        assert np.hypot(*(xy(f) - centre).T) == pytest.approx(threat.radius * s)

    assert xy(trace(data, "take-off point (home)")).tolist() == [[0.0, 0.0]]
    assert np.allclose(xy(trace(data, "planned waypoints")), plan.waypoints[:, :2])
    assert np.allclose(xy(trace(data, "smoothed path")), plan.path[:, :2])

    # The flown track, one trace per phase, each holding exactly that phase's samples
    # (and the first sample of the next, so that the pieces join).
    flight = read_flight_track(run / "flight.csv")
    labels = np.array(_labels(run))
    assert set(labels) == set(PHASES)
    pos = flight.position_m
    for name in PHASES:
        drawn = xy(trace(data, f"flown: {name}"))
        assert len(drawn) <= MAX_TRACE_POINTS
        drawn = drawn[np.isfinite(drawn).all(axis=1)]
        mine = np.flatnonzero(labels == name)
        join = [] if mine[-1] == len(pos) - 1 else [mine[-1] + 1]
        # Every point drawn is a sample of this phase (or the next phase's first); its
        # first and that joining sample are among them.
        allowed = pos[[*mine, *join], :2]
        nearest = np.array([np.hypot(*(allowed - p).T).min() for p in drawn])
        assert nearest.max() < 1e-6
        assert np.allclose(drawn[0], pos[mine[0], :2])
        if join:
            assert np.allclose(drawn[-1], pos[join[0], :2])

    # The loiter as flown (solid) and as checked (dashed), about the ending's centre.
    ending = json.loads((run / "validation.json").read_text())["ending"]
    flown = trace(data, f"loiter as flown (r {ending['radius_flown_m']:.0f} m)")
    checked = trace(data, f"loiter as checked (r {ending['radius_checked_m']:.0f} m)")
    assert np.hypot(*(xy(flown) - ending["center_m"]).T) == pytest.approx(ending["radius_flown_m"])
    assert np.hypot(*(xy(checked) - ending["center_m"]).T) == pytest.approx(
        ending["radius_checked_m"]
    )
    assert checked["line"]["dash"] == "dash" and flown["line"]["dash"] == "solid"


@pytest.mark.slow
def test_plan_view_without_a_fence_has_no_fence(paper_out, tmp_path):
    run = _copy(paper_out, tmp_path / "run")
    plan = json.loads((run / "plan.json").read_text())
    plan["scenario_spec"]["mission"]["fence"] = False
    (run / "plan.json").write_text(json.dumps(plan))
    data, _ = figure(write_report(run).read_text(), "plan-view")
    assert not [t for t in data if t.get("legendgroup") == "fence"]
    assert len([t for t in data if t.get("legendgroup") == "threat"]) == 6


@pytest.fixture(scope="module")
def small_plan() -> PlanDocument:
    """A quick plan of the paper scenario, not smoothed or flown."""
    scenario = load_scenario(MISSIONS / "paper.yaml")
    return PlanDocument.of(plan_path(scenario, population=20, generations=30, seed=2))


@pytest.mark.slow
def test_takeoff_heading_arrow_and_climb_out_from_the_raw_record(small_plan):
    plan = small_plan
    climb = [[0.0, 0.0, 560.0], [300.0, 10.0, 620.0], [800.0, 40.0, 760.0]]
    # Read from plan.json's raw `takeoff` record, which another helper is adding.
    page = render_report(
        plan, plan.scenario_spec, takeoff={"heading_deg": 90.0, "climb_out_enu_m": climb}
    )
    data, layout = figure(page, "plan-view")
    arrow = xy(trace(data, "take-off heading 90 deg"))
    assert arrow[0].tolist() == [0.0, 0.0]
    assert arrow[1, 0] > 50 and abs(arrow[1, 1]) < 1e-6  # 90 deg: due east
    (head,) = [a for a in layout["annotations"] if a.get("showarrow")]
    assert (head["x"], head["y"], head["ax"], head["ay"]) == pytest.approx((*arrow[1], 0, 0))
    line = trace(data, "climb-out")
    assert xy(line).tolist() == [p[:2] for p in climb]
    assert np.asarray(line["customdata"]).tolist() == [p[2] for p in climb]

    north = render_report(plan, plan.scenario_spec, takeoff={"heading_deg": 0.0})
    tip = xy(trace(figure(north, "plan-view")[0], "take-off heading 0 deg"))[1]
    assert abs(tip[0]) < 1e-6 and tip[1] > 50
    # A record without either field: nothing drawn, and the page says why.
    odd = render_report(plan, plan.scenario_spec, takeoff={"heading_deg": "east"})
    assert "take-off heading" not in odd and "climb-out" not in odd
    assert "the &#x27;takeoff&#x27; record has no heading_deg" in odd


# -- the altitude profile --------------------------------------------------------------


@pytest.mark.slow
def test_altitude_profile_is_the_flight_over_its_terrain(paper_out, tmp_path):
    run = with_phases(paper_out, tmp_path / "run")
    data, layout = figure(write_report(run).read_text(), "altitude-profile")
    plan = read_plan_json(run / "plan.json")
    scenario = plan.scenario_spec
    flight = read_flight_track(run / "flight.csv")
    full = flight.position_m
    along_full = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(full[:, :2], axis=0).T))])
    flown = trace(data, "flown altitude")
    assert 0.99 * min(len(full), MAX_TRACE_POINTS) <= len(flown["x"]) <= MAX_TRACE_POINTS
    # The samples drawn (all of them, or a spread of them for a long flight).
    drawn = np.minimum(np.searchsorted(along_full, np.asarray(flown["x"]) - 1e-9), len(full) - 1)
    assert np.allclose(along_full[drawn], flown["x"], atol=1e-6)
    pos = full[drawn]
    assert np.allclose(flown["y"], pos[:, 2])
    ground = Terrain.of(scenario)(pos[:, 0], pos[:, 1])
    assert np.allclose(trace(data, "terrain under the track")["y"], ground)
    floor = trace(data, f"minimum height (terrain + {scenario.vehicle.min_agl_m:g} m)")
    assert np.allclose(floor["y"], ground + scenario.vehicle.min_agl_m)
    # The flight passed: airborne, it stayed above that line.
    labels_all = np.array(_labels(run))
    airborne = labels_all[drawn] != "takeoff"
    assert (pos[airborne, 2] >= np.asarray(floor["y"])[airborne] - 1e-6).all()

    planned = np.asarray(trace(data, "planned (at the nearest planned station)")["y"], float)
    labels = labels_all[drawn]
    legs = labels == "legs"
    assert np.isnan(planned[labels == "ending"]).all()
    assert np.isfinite(planned[legs]).mean() > 0.9
    v = json.loads((run / "validation.json").read_text())
    (legs_record,) = [p for p in v["phases"] if p["name"] == "legs"]
    err = (legs_record["altitude_error_m"] or v["altitude_error_m"])["max"]
    assert np.nanmax(np.abs(planned[legs] - pos[legs, 2])) <= err + 1.0
    raw = json.loads((run / "plan.json").read_text()).get("takeoff") or {}
    reference = np.vstack([np.asarray(raw.get("climb_out_enu_m", np.zeros((0, 3)))), plan.path])
    assert set(planned[np.isfinite(planned)]) <= set(reference[:, 2])

    # The phases as bands, at the flown distance of their boundaries.
    first = {name: int(np.flatnonzero(labels_all == name)[0]) for name in PHASES}
    edges = [first[n] for n in PHASES] + [len(full) - 1]
    expected = [along_full[e] for pair in itertools.pairwise(edges) for e in pair]
    # Within a sample (a phase may end on its own last sample or the next one's first).
    step = float(np.diff(along_full).max())
    assert bands(layout) == pytest.approx(expected, abs=step + 1e-6)
    assert band_names(layout) == list(PHASES)


# -- the cross-track error -------------------------------------------------------------


@pytest.mark.slow
def test_cross_track_over_time_with_the_phases_of_validation_json(paper_out, tmp_path):
    run = with_phases(paper_out, tmp_path / "run")
    data, layout = figure(write_report(run).read_text(), "cross-track")
    flight = read_flight_track(run / "flight.csv")
    (line,) = data
    assert flight.time_s is not None and flight.cross_track_m is not None
    assert 0.99 * min(len(flight.time_s), MAX_TRACE_POINTS) <= len(line["x"]) <= MAX_TRACE_POINTS
    drawn = np.searchsorted(flight.time_s, line["x"])
    assert np.allclose(flight.time_s[drawn], line["x"])
    assert np.allclose(flight.cross_track_m[drawn], line["y"], equal_nan=True)
    assert np.nanmax(line["y"]) == np.nanmax(flight.cross_track_m)  # the worst is kept
    phases = json.loads((run / "validation.json").read_text())["phases"]
    assert bands(layout) == pytest.approx([p[k] for p in phases for k in ("start_s", "end_s")])
    assert band_names(layout) == [p["name"] for p in phases]


@pytest.mark.slow
def test_cross_track_phases_from_the_csv_column_alone(paper_out, tmp_path):
    run = with_phases(paper_out, tmp_path / "run")
    v = json.loads((run / "validation.json").read_text())
    v["phases"] = []  # a flight that records none (the fillet follower's)
    (run / "validation.json").write_text(json.dumps(v))
    page = write_report(run).read_text()
    _, layout = figure(page, "cross-track")
    flight = read_flight_track(run / "flight.csv")
    labels = np.array(_labels(run))
    assert flight.time_s is not None
    starts = [int(np.flatnonzero(labels == n)[0]) for n in PHASES] + [len(labels) - 1]
    expected = [flight.time_s[i] for pair in itertools.pairwise(starts) for i in pair]
    assert bands(layout) == pytest.approx(expected)
    assert band_names(layout) == list(PHASES)
    assert "Flight by phase" not in page  # the table needs validation.json's records


# -- the tables ------------------------------------------------------------------------


def _rows(fragment: str) -> list[tuple[str, list[str]]]:
    body = fragment[fragment.index("<tbody>") :]
    return [
        (cls, re.findall(r"<td>(.*?)</td>", cells))
        for cls, cells in re.findall(r'<tr(?: class="(\w+)")?>(.*?)</tr>', body)
    ]


@pytest.mark.slow
def test_checks_tightest_first_with_the_passes_folded_away(paper_out, tmp_path):
    run = _copy(paper_out, tmp_path / "run")
    plan = json.loads((run / "plan.json").read_text())
    real = plan["checks"]
    failing = {"kind": "waypoint", "index": 2, "quantity": "turn_angle", "value": 71.5,
               "limit": 60.0, "unit": "deg", "passed": False}  # fmt: skip
    plan["checks"] = [*real, failing]
    plan["checks_passed"] = False
    (run / "plan.json").write_text(json.dumps(plan))
    page = write_report(run).read_text()
    section = page[page.index("<h2>Flyability checks") :]
    section = section[: section.index("<h2>", 4)]
    blocking = sum(1 for c in real if c.get("severity", "check") == "check")
    assert f"Flyability checks (1 of {blocking + 1} checks FAIL" in section
    shown, folded = section.split('<details class="passes">')
    visible, hidden = _rows(shown), _rows(folded)
    assert len(visible) + len(hidden) == len(real) + 1
    assert visible[0] == ("fail", ["waypoint", "2", "turn_angle", "71.5", "60", "deg",
                                   "-11.5", "-19.2 %", "FAIL"])  # fmt: skip
    # Each row's margin is its room to the limit, in the sense of its quantity; sorted by
    # that room over the limit across both tables.
    fractions = []
    for cls, cells in visible + hidden:
        if "-" in (cells[6], cells[7]):  # no margin to compare (a limit of zero)
            continue
        value, limit, margin = float(cells[3]), float(cells[4]), float(cells[6])
        sense = QUANTITIES[cells[2].split(" ")[0]][1]
        assert margin == pytest.approx(limit - value if sense == "max" else value - limit,
                                       rel=1e-3, abs=1e-3 * abs(limit))  # fmt: skip
        fraction = float(cells[7].removesuffix(" %")) / 100
        fractions.append(fraction)
        assert (cls == "fail") == (cells[8] == "FAIL")
        if cls != "fail" and abs(fraction - 0.05) > 0.001:  # not at the rounding edge
            assert cls == ("warn" if fraction < 0.05 else "")
    # Failures first, then the rest, each tightest first.
    results = [cells[8] for _, cells in visible + hidden if "-" not in (cells[6], cells[7])]
    failing_rows = results.count("FAIL")
    assert results[:failing_rows] == ["FAIL"] * failing_rows
    assert fractions[:failing_rows] == sorted(fractions[:failing_rows])
    assert fractions[failing_rows:] == sorted(fractions[failing_rows:])
    # A note over its limit is shown, not counted as a failure.
    for c in real:
        if not c["passed"] and c.get("severity") == "note":
            assert any(cells[8] == "NOTE" and cells[2].startswith(c["quantity"])
                       for _, cells in visible)  # fmt: skip
    assert all(cls == "" for cls, _ in hidden) and all(cls for cls, _ in visible)
    # The paper plan's tightest real check: the threat clearance, a few metres over 100 m.
    assert any(c[2].startswith("threat_clearance") for _, c in visible[1:])


@pytest.mark.slow
def test_phase_table_from_validation_json(paper_out, tmp_path):
    run = with_phases(paper_out, tmp_path / "run")
    v = json.loads((run / "validation.json").read_text())
    v["phases"][2]["fence_breaches"] = 2  # a breach makes its row stand out
    (run / "validation.json").write_text(json.dumps(v))
    page = write_report(run).read_text()
    section = page[page.index("<h2>Flight by phase</h2>") :]
    rows = _rows(section[: section.index("</table>")])
    assert [cells[0] for _, cells in rows] == [p["name"] for p in v["phases"]]
    for (cls, cells), p in zip(rows, v["phases"], strict=True):
        assert float(cells[1]) == pytest.approx(p["start_s"], rel=1e-3)
        assert float(cells[3]) == pytest.approx(p["end_s"] - p["start_s"], rel=1e-3)
        xte = p["cross_track_error_m"]
        if xte is None:  # a phase without a reference to measure it by
            assert cells[4:7] == ["-", "-", "-"]
        else:
            assert [float(c) for c in cells[4:7]] == pytest.approx(
                [xte["mean"], xte["p95"], xte["max"]], rel=1e-3
            )
        if p["altitude_error_m"] is None:
            assert cells[7:9] == ["-", "-"]
        assert float(cells[9]) == pytest.approx(p["min_agl_m"], rel=1e-3)
        assert int(cells[12]) == p["fence_breaches"]
        low = p["name"] != "takeoff" and p["min_agl_m"] < v["required_min_agl_m"]
        bad = p["fence_breaches"] or p["seconds_inside_threats"] > 0 or low
        assert cls == ("fail" if bad else "")


# -- older and partial run directories -------------------------------------------------


@pytest.mark.slow
def test_a_run_without_phases_renders_without_them(paper_out, tmp_path):
    run = _copy(paper_out, tmp_path / "run")
    v = json.loads((run / "validation.json").read_text())
    v["phases"], v["ending"] = [], None  # the fillet follower records neither
    (run / "validation.json").write_text(json.dumps(v))
    header, rows = _read_csv(run / "flight.csv")
    if "phase" in header:
        k = header.index("phase")
        _write_csv(run / "flight.csv", header[:k] + header[k + 1 :],
                   [r[:k] + r[k + 1 :] for r in rows])  # fmt: skip
    page = write_report(run).read_text()
    assert figure_names(page) == [
        "scene", "plan-view", "altitude-profile", "cross-track", "convergence"
    ]  # fmt: skip
    data, _ = figure(page, "plan-view")
    assert 0.99 * min(len(rows), MAX_TRACE_POINTS) <= len(xy(trace(data, "flown track")))
    assert not [t for t in data if str(t.get("name", "")).startswith(("flown:", "loiter"))]
    for name in ("altitude-profile", "cross-track"):
        assert not bands(figure(page, name)[1])
    assert "Flight by phase" not in page

    # Older still: a flight.csv of positions only has no cross-track chart.
    _write_csv(run / "flight.csv", ["x_m", "y_m", "z_m"],
               [[r[header.index(c)] for c in ("x_m", "y_m", "z_m")] for r in rows])  # fmt: skip
    page = write_report(run).read_text()
    assert "cross-track" not in figure_names(page) and "altitude-profile" in figure_names(page)

    # phases not in the expected form: refused naming the field, not a traceback.
    v["phases"] = [{"name": "legs", "start_s": "soon"}]
    (run / "validation.json").write_text(json.dumps(v))
    with pytest.raises(MissionFileError, match=r"validation\.json: phases\[0\]\.start_s: "):
        write_report(run)


@pytest.mark.slow
def test_a_plan_without_a_flight_shows_its_planned_profile(paper_out, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(paper_out / "plan.json", run / "plan.json")
    page = write_report(run).read_text()
    assert figure_names(page) == ["scene", "plan-view", "altitude-profile", "convergence"]
    data, layout = figure(page, "altitude-profile")
    plan = read_plan_json(run / "plan.json")
    raw = json.loads((run / "plan.json").read_text()).get("takeoff")
    if raw:  # the planned take-off: its climb-out, then the smoothed path
        planned = trace(data, "planned (climb-out and smoothed path)")
        reference = np.vstack([raw["climb_out_enu_m"], plan.path])
    else:
        planned = trace(data, "planned (smoothed path)")
        reference = plan.path
    if len(reference) <= MAX_TRACE_POINTS:
        assert np.allclose(planned["y"], reference[:, 2])
    assert set(np.asarray(planned["y"])) <= set(reference[:, 2])
    assert layout["xaxis"]["title"]["text"] == "horizontal distance along the planned path (m)"
    assert not [t for t in figure(page, "plan-view")[0] if "flown" in str(t.get("name"))]


# -- size ------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_long_flight_is_decimated_keeping_its_worst_sample(paper_out, tmp_path):
    """The real flight resampled ten times as densely (17,000 samples): every trace of
    the page stays within MAX_TRACE_POINTS, plotly.js is in it once, the worst cross-track
    sample is kept."""
    real = read_flight_track(paper_out / "flight.csv")
    assert real.time_s is not None and real.cross_track_m is not None
    t = np.linspace(real.time_s[0], real.time_s[-1], 10 * len(real.time_s))
    position = np.column_stack([np.interp(t, real.time_s, p) for p in real.position_m.T])
    xte = np.interp(t, real.time_s, real.cross_track_m)
    worst = int(np.nanargmax(xte))
    xte[worst] += 50.0  # a spike between two of the samples kept by striding alone
    long = FlightTrack(position_m=position, time_s=t, cross_track_m=xte)
    plan = read_plan_json(paper_out / "plan.json")
    validation = json.loads((paper_out / "validation.json").read_text())
    page = render_report(plan, plan.scenario_spec, validation=validation, flight=long)
    for name in figure_names(page):
        for tr in figure(page, name)[0]:
            if "x" in tr and tr.get("type") == "scatter":
                assert len(tr["x"]) <= MAX_TRACE_POINTS, (name, tr.get("name"))
    (line,) = figure(page, "cross-track")[0]
    assert np.nanmax(line["y"]) == pytest.approx(xte[worst])
    assert page.count("plotly.js v") == 1
    assert len(page) < 8_000_000
    assert math.isclose(figure(page, "altitude-profile")[0][-1]["x"][-1],
                        float(np.hypot(*np.diff(position[:, :2], axis=0).T).sum()))  # fmt: skip

"""Monte-Carlo validation: the draws, the bound, and `uavplan validate --monte-carlo N`
flying real JSBSim flights (short missions, a few tenths of a second each)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
import yaml

from flightsim.montecarlo import clopper_pearson_upper, draw_flights, run_monte_carlo
from mission_planner.cli import main
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import write_mission
from mission_planner.mission.model import Mission
from mission_planner.world.scenario_file import load_scenario, parse_scenario
from mission_planner.world.sections import MonteCarloSpec, SimulationSpec

from handmade import paper_zigzag_m
from helpers import MISSIONS, paper_data

RANGES = MonteCarloSpec(
    wind_speed_m_s=(2.0, 12.0),
    wind_from_deg=(90.0, 180.0),
    turbulence=("none", "light", "severe"),
    heading_offset_deg=(-45.0, 45.0),
    speed_offset_m_s=(-10.0, 10.0),
    seed=7,
)
TIMING = {"wall_time_s", "workers"}


def test_draws_are_reproducible_within_the_ranges_and_each_flights_own():
    draws = draw_flights(RANGES, 300)
    assert draws == draw_flights(RANGES, 300)
    # Flight i comes from child i of the seed: the same however many flights are drawn.
    assert draws[:5] == draw_flights(RANGES, 5)
    assert draws != draw_flights(RANGES.model_copy(update={"seed": 8}), 300)
    for name in ("wind_speed_m_s", "wind_from_deg", "heading_offset_deg", "speed_offset_m_s"):
        lo, hi = getattr(RANGES, name)
        values = np.array([getattr(d, name) for d in draws])
        assert values.min() >= lo and values.max() < hi
        # Uniform: spread over the range, not bunched at one end.
        assert values.min() < lo + 0.05 * (hi - lo) and values.max() > hi - 0.05 * (hi - lo)
    assert {d.turbulence for d in draws} == {"none", "light", "severe"}
    assert len({d.turbulence_seed for d in draws}) == 300
    assert [d.index for d in draws] == list(range(300))
    # Each draw is a valid flight's settings, the rest of them the nominal flight's.
    nominal = SimulationSpec(max_bank_deg=40, fdm_rate_hz=100)
    spec = draws[3].spec(nominal)
    assert (spec.wind_speed_m_s, spec.seed, spec.heading_offset_deg) == (
        draws[3].wind_speed_m_s,
        draws[3].turbulence_seed,
        draws[3].heading_offset_deg,
    )
    assert (spec.max_bank_deg, spec.fdm_rate_hz) == (40, 100)


def test_a_degenerate_range_is_its_one_value_and_360_is_flown_as_0():
    spec = MonteCarloSpec(wind_speed_m_s=(3.0, 3.0), wind_from_deg=(360.0, 360.0))
    draws = draw_flights(spec, 4)
    assert {d.wind_speed_m_s for d in draws} == {3.0}
    assert {d.wind_from_deg for d in draws} == {0.0}


@pytest.mark.parametrize(
    ("k", "n", "confidence", "expected"),
    [
        (0, 20, 0.95, 1 - 0.05 ** (1 / 20)),  # closed form for no events: 0.1391
        (0, 3, 0.95, 1 - 0.05 ** (1 / 3)),
        (1, 10, 0.95, 0.39416),  # tables of the exact binomial bound
        (5, 10, 0.95, 0.77756),
        (3, 3, 0.95, 1.0),
    ],
)
def test_clopper_pearson_upper_bound_by_hand(k, n, confidence, expected):
    assert clopper_pearson_upper(k, n, confidence) == pytest.approx(expected, abs=5e-5)


def test_a_flight_that_raises_is_a_failure_and_the_others_still_finish():
    scenario = load_scenario(MISSIONS / "paper.yaml")
    whole = build_mission_from(scenario, paper_zigzag_m(scenario))
    # Home alone, nothing to fly: each flight raises reading its route.
    empty = Mission(items=whole.items[:1], planned_home=whole.planned_home)
    result = run_monte_carlo(empty, scenario, scenario.simulation, 3, workers=2)
    assert [o.draw.index for o in result.outcomes] == [0, 1, 2]
    assert result.failed == 3
    for o in result.outcomes:
        assert o.error is not None and o.cross_track_max_m is None
        assert o.failures[0].startswith(f"flight {o.draw.index} raised ")


# -- the command -------------------------------------------------------------------------


def _legs_only(data: dict[str, Any]) -> dict[str, Any]:
    """The scenario flown by the fillet follower (the legs from an airborne start): these
    tests are about the Monte-Carlo machinery, calibrated on that flight, not about the
    take-off and the waypoint switching of the ArduPlane model."""
    data["simulation"]["guidance"] = "fillet"
    return data


def _validate(mission, scenario, out, *extra: str) -> int:
    return main(["validate", str(mission), "--scenario", str(scenario), "--out", str(out),
                 "--quiet", *extra])  # fmt: skip


def _block(out) -> dict[str, Any]:
    return json.loads((out / "validation.json").read_text())


def _without_timing(block: dict[str, Any]) -> dict[str, Any]:
    rows = [{k: v for k, v in r.items() if k not in TIMING} for r in block["per_flight"]]
    return {**{k: v for k, v in block.items() if k not in TIMING}, "per_flight": rows}


@pytest.fixture(scope="module")
def zigzag(tmp_path_factory):
    """The hand-made paper zig-zag flown three times in the scenario's default ranges,
    in one process and in two."""
    root = tmp_path_factory.mktemp("zigzag")
    scenario_file = root / "paper.yaml"
    scenario_file.write_text(yaml.safe_dump(_legs_only(paper_data())))
    scenario = load_scenario(scenario_file)
    mission = root / "mission.plan"
    write_mission(build_mission_from(scenario, paper_zigzag_m(scenario)), mission)
    codes = {}
    for w in (1, 2):
        flags = ("--monte-carlo", "3", "--workers", str(w))
        codes[w] = _validate(mission, scenario_file, root / f"w{w}", *flags)
    return codes, {w: _block(root / f"w{w}") for w in (1, 2)}


@pytest.mark.slow
def test_monte_carlo_flights_that_pass_exit_0_and_report_their_distribution(zigzag):
    codes, reports = zigzag
    assert codes[1] == 0
    report = reports[1]
    assert report["passed"] is True and report["completed"] is True  # the nominal flight
    block = report["monte_carlo"]
    ranges = MonteCarloSpec()
    assert (block["flights"], block["seed"], block["confidence"]) == (3, 1, 0.95)
    assert block["ranges"]["wind_speed_m_s"] == list(ranges.wind_speed_m_s)
    assert "Clopper-Pearson" in block["method"]
    assert block["passed"] is True
    rows = block["per_flight"]
    assert [r["index"] for r in rows] == [0, 1, 2]
    for r in rows:
        assert r["passed"] is True and r["failures"] == [] and r["error"] is None
        assert ranges.wind_speed_m_s[0] <= r["wind_speed_m_s"] <= ranges.wind_speed_m_s[1]
        assert r["turbulence"] in ranges.turbulence
        assert 0 < r["cross_track_error_m"]["p95"] <= r["cross_track_error_m"]["max"] < 15
        assert r["min_agl_m"] > 300 and r["crashed"] is False
    xte_max = sorted(r["cross_track_error_m"]["max"] for r in rows)
    assert block["distribution"]["cross_track_max_m"]["p50"] == pytest.approx(xte_max[1])
    assert block["distribution"]["cross_track_max_m"]["max"] == pytest.approx(xte_max[2])
    no_event = 1 - 0.05 ** (1 / 3)
    for name in ("entered_threat", "entered_zone", "breached_fence", "crashed", "failed"):
        assert block["rates"][name]["fraction"] == 0
        assert block["rates"][name]["upper_bound"] == pytest.approx(no_event)
    # The flights flew what was drawn: not three copies of one flight.
    assert len({r["cross_track_error_m"]["max"] for r in rows}) == 3


@pytest.mark.slow
def test_monte_carlo_results_do_not_depend_on_the_worker_count(zigzag):
    codes, reports = zigzag
    assert codes[1] == codes[2] == 0
    one, two = reports[1]["monte_carlo"], reports[2]["monte_carlo"]
    assert (one["workers"], two["workers"]) == (1, 2)
    assert _without_timing(one) == _without_timing(two)


@pytest.mark.slow
def test_strong_wind_in_a_tight_turn_pushes_flights_into_a_threat(tmp_path, capsys):
    """One 60 deg turn flown with only 3 deg of bank beyond what sizes it (33 deg against
    30): with a tailwind in the turn the aircraft swings wide at its exit, where a threat
    sits 10 m outside the path. The calm nominal flight passes; some windy ones do not."""
    data = _legs_only(paper_data())
    data["goal"] = [34.64, 60.0, 30]
    data["threats"] = [{"center": [3.4, 44.51], "radius": 2.0, "level": 5}]
    data["simulation"]["max_bank_deg"] = 33.0
    data["simulation"]["monte_carlo"] = {"wind_speed_m_s": [8, 15], "turbulence": ["none"]}
    scenario_file = tmp_path / "turn.yaml"
    scenario_file.write_text(yaml.safe_dump(data))
    scenario = parse_scenario(data)
    mission = tmp_path / "turn.plan"
    points = np.array([[0, 0, 30], [0, 40, 30], [34.64, 60, 30]]) * scenario.scale
    write_mission(build_mission_from(scenario, points), mission)

    code = _validate(mission, scenario_file, tmp_path / "out", "--monte-carlo", "8",
                     "--workers", "2")  # fmt: skip
    assert code == 1
    report = _block(tmp_path / "out")
    assert report["passed"] is True  # the calm nominal flight
    block = report["monte_carlo"]
    entered = block["rates"]["entered_threat"]
    assert 0 < entered["fraction"] < 1
    assert entered["fraction"] < entered["upper_bound"] < 1
    # The exporter's fence is the threat circles: entering one is breaching it.
    assert block["rates"]["breached_fence"] == entered
    assert block["rates"]["failed"]["count"] == entered["count"]
    assert not block["passed"]
    hits = [r for r in block["per_flight"] if r["entered_threat"]]
    assert len(hits) == entered["count"]
    for r in hits:
        assert r["seconds_inside_threats"] > 0 and r["max_penetration_m"] > 0
        assert any("threat" in f for f in r["failures"])
    assert block["distribution"]["cross_track_max_m"]["max"] > 15
    printed = capsys.readouterr().out
    bound = f"{100 * block['rates']['failed']['upper_bound']:.1f}%"
    assert f"{entered['count']} of 8 flights failed (upper 95% bound {bound})" in printed
    assert printed.count("FAILED: Monte-Carlo flight ") == entered["count"]


@pytest.mark.parametrize(
    ("monte_carlo", "field"),
    [
        ({"wind_speed_m_s": [8, 2]}, "simulation.monte_carlo.wind_speed_m_s"),
        ({"wind_speed_m_s": [0, 41]}, "simulation.monte_carlo.wind_speed_m_s[1]"),
        ({"heading_offset_deg": [-50, 0]}, "simulation.monte_carlo.heading_offset_deg[0]"),
        ({"speed_offset_m_s": [".nan", 1]}, "simulation.monte_carlo.speed_offset_m_s[0]"),
        ({"wind_from_deg": [0, 361]}, "simulation.monte_carlo.wind_from_deg[1]"),
        ({"wind_from_deg": [10]}, "simulation.monte_carlo.wind_from_deg[1]"),
        ({"turbulence": []}, "simulation.monte_carlo.turbulence"),
        ({"turbulence": ["gale"]}, "simulation.monte_carlo.turbulence[0]"),
        ({"confidence": 1.0}, "simulation.monte_carlo.confidence"),
        ({"seed": -1}, "simulation.monte_carlo.seed"),
        ({"flights": 3}, "simulation.monte_carlo.flights"),
    ],
)
def test_bad_ranges_are_refused_naming_the_field(tmp_path, capsys, monte_carlo, field):
    data = paper_data()
    data["simulation"]["monte_carlo"] = monte_carlo
    text = yaml.safe_dump(data).replace("'.nan'", ".nan")  # a YAML NaN, not a string
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(text)
    code = _validate(tmp_path / "never-read.plan", scenario, tmp_path / "out", "--monte-carlo", "2")
    assert code == 2
    err = capsys.readouterr().err
    assert f"{scenario}: {field}: " in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("count", ["0", "10001"])
def test_a_count_out_of_range_is_refused_as_it_is_parsed(tmp_path, capsys, count):
    with pytest.raises(SystemExit) as exited:
        _validate(tmp_path / "never-read.plan", MISSIONS / "paper.yaml", tmp_path / "out",
                  "--monte-carlo", count)  # fmt: skip
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --monte-carlo: expected 1 to 10,000, found '{count}'" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("argv", "field"), [(["--monte-carlo", "2", "--workers", "0"], "--workers")]
)
def test_bad_counts_are_refused_before_flying(tmp_path, capsys, argv, field):
    code = _validate(tmp_path / "never-read.plan", MISSIONS / "paper.yaml", tmp_path / "out",
                     *argv)  # fmt: skip
    assert code == 2
    assert f"command line: {field}: expected" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()

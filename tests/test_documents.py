"""validation.json and batch.json through their models (mission_planner.mission.documents):
what the score and the batch write carries `format_version` and reads back equal,
Monte-Carlo block included; a file of another version, without one, or with a wrong field
is refused naming the field."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from flightsim.fly import Crash, EndingFlown
from flightsim.montecarlo import FlightDraw, FlightOutcome, MonteCarloResult, monte_carlo_record
from flightsim.score import ErrorStats, PhaseReport, ValidationReport, WaypointResult, ZoneExposure
from mission_planner.errors import MissionFileError
from mission_planner.mission.documents import (
    BATCH_FORMAT_VERSION,
    VALIDATION_FORMAT_VERSION,
    BatchDocument,
    BatchRow,
    ValidationDocument,
    parse_batch,
    parse_validation,
    read_validation_json,
)
from mission_planner.mission.plan_file import CheckRecord
from mission_planner.study import ci
from mission_planner.world.sections import MonteCarloSpec, SimulationSpec

from sample_documents import validation_json


def report() -> ValidationReport:
    stats = ErrorStats.of(np.array([1.0, 2.5, 7.25]))
    return ValidationReport(
        cross_track=stats,
        cross_track_straight=ErrorStats.of(np.array([1.0])),
        cross_track_turns=ErrorStats.of(np.array([], dtype=float)),
        altitude_error_mean_m=1.5,
        altitude_error_max_m=4.0,
        planned_threat_cost=12.0,
        flown_threat_cost=13.5,
        seconds_inside_threats=2.0,
        max_penetration_m=3.0,
        min_threat_clearance_m=None,
        min_agl_m=80.0,
        required_min_agl_m=100.0,
        waypoints=(
            WaypointResult(index=0, seq=1, reached=True, time_s=10.0),
            WaypointResult(index=1, seq=2, reached=False, time_s=None),
        ),
        completed=False,
        crash=Crash(
            time_s=99.5,
            position_m=(1.0, 2.0, 300.0),
            latitude_deg=47.4,
            longitude_deg=8.5,
            terrain_m=299.0,
            what="terrain",
        ),
        sim_time_s=100.0,
        wall_time_s=0.0,  # a realtime factor of 1e11: what a flight too fast to time says
        cross_track_m=np.array([1.0, np.nan]),
        settings={"aircraft": "c172p", **SimulationSpec(aircraft="c172p").model_dump()},
        phases=(
            PhaseReport(
                name="takeoff",
                start_s=0.0,
                end_s=10.0,
                cross_track=None,
                altitude_error_mean_m=None,
                altitude_error_max_m=None,
                min_agl_m=0.0,
                seconds_inside_threats=0.0,
                max_penetration_m=0.0,
                fence_breaches=0,
                reference=None,
            ),
            PhaseReport(
                name="legs",
                start_s=10.0,
                end_s=99.5,
                cross_track=stats,
                altitude_error_mean_m=1.5,
                altitude_error_max_m=4.0,
                min_agl_m=80.0,
                seconds_inside_threats=2.0,
                max_penetration_m=3.0,
                fence_breaches=1,
                reference="planned path",
                threats_entered=(3,),
                zones_entered=(0,),
                seconds_inside_zones=1.0,
                max_zone_penetration_m=0.5,
            ),
        ),
        threats_entered=(3,),
        fence_breaches=1,
        ending=EndingFlown(
            kind="loiter",
            center_m=(5.0, 6.0),
            radius_checked_m=200.0,
            radius_commanded_m=210.0,
            radius_flown_m=None,
            widest_m=None,
            circle_completed=False,
        ),
        takeoff_heading_deg=270.0,
        guidance="arduplane",
        seconds_inside_zones=1.0,
        max_zone_penetration_m=0.5,
        zones_entered=(0,),
        zone_exposure=(
            ZoneExposure(index=0, name="school", kind="no_fly", seconds=1.0, max_penetration_m=0.5),
        ),
    )


def monte_carlo() -> MonteCarloResult:
    spec = MonteCarloSpec(seed=7, confidence=0.9, turbulence=("light",))
    draws = [
        FlightDraw(
            index=i,
            wind_speed_m_s=1.0 + i,
            wind_from_deg=90.0,
            turbulence="light",
            turbulence_seed=11 + i,
            heading_offset_deg=-1.0,
            speed_offset_m_s=0.5,
        )
        for i in range(2)
    ]
    return MonteCarloResult(
        spec=spec,
        outcomes=(
            FlightOutcome.of(draws[0], report(), fenced=True),
            FlightOutcome(
                draw=draws[1],
                failures=("flight 1 raised ValueError: x",),
                error="ValueError: x (auto.py:1)",
            ),
        ),
        fenced=False,
        workers=2,
        wall_time_s=3.0,
    )


def test_validation_json_carries_its_format_version_and_reads_back_equal(tmp_path) -> None:
    added: dict[str, Any] = {
        "mission_file": "out/mission.plan",
        "scenario_file": "missions/paper.yaml",
        "reference": "plan.json path_enu_m",
        "monte_carlo": monte_carlo_record(monte_carlo()),
    }
    written = report().document(**added)
    text = written.to_text()
    data = json.loads(text)
    assert data["format_version"] == VALIDATION_FORMAT_VERSION == 1
    assert next(iter(data)) == "format_version"
    path = tmp_path / "validation.json"
    path.write_text(text)
    read = read_validation_json(path)
    assert read == written and read.to_text() == text
    # What the file holds, to the key: the Monte-Carlo ranges without their seed (above).
    assert data["monte_carlo"]["ranges"] == {
        "wind_speed_m_s": [0.0, 8.0],
        "wind_from_deg": [0.0, 360.0],
        "turbulence": ["light"],
        "heading_offset_deg": [-10.0, 10.0],
        "speed_offset_m_s": [-2.0, 2.0],
    }
    assert read.monte_carlo is not None and read.monte_carlo.ranges.seed == 7
    assert data["monte_carlo"]["rates"]["breached_fence"] is None
    assert data["monte_carlo"]["per_flight"][1]["cross_track_error_m"] == {
        "mean": None,
        "p95": None,
        "max": None,
    }
    assert data["phases"][0]["altitude_error_m"] is None
    assert data["ending"]["center_m"] == [5.0, 6.0]
    assert data["simulation"]["aircraft"] == "c172p"


def test_the_keys_a_command_does_not_add_are_not_written() -> None:
    data = json.loads(report().document(scenario_file="s.yaml", source="uavplan sitl").to_text())
    assert "monte_carlo" not in data and "mission_file" not in data and "reference" not in data
    assert data["source"] == "uavplan sitl"


def test_a_hand_written_document_reads() -> None:
    document = parse_validation(validation_json(), source="v.json")
    assert isinstance(document, ValidationDocument) and document.passed


@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        ({"format_version": "1"}, "format_version", "is not one this uavplan reads"),
        ({"format_version": True}, "format_version", "is not one this uavplan reads"),
        ({"format_version": ...}, "format_version", "required key is missing"),
        ({"fence_breaches": 1.5}, "fence_breaches", "integer"),
        ({"fence_breaches": -1}, "fence_breaches", "greater than or equal to 0"),
        ({"crash": {"what": "terrain"}}, "crash.time_s", "required key is missing"),
        ({"zone_exposure": {"zones": "x"}}, "zone_exposure", ""),
        ({"simulation": {"aircraft": "glider"}}, "simulation.aircraft", "c172p"),
    ],
)
def test_a_wrong_document_names_the_file_and_the_field(data: Any, field: str, words: str) -> None:
    document = {k: v for k, v in {**validation_json(), **data}.items() if v is not ...}
    with pytest.raises(MissionFileError) as raised:
        parse_validation(document, source="run/validation.json")
    assert raised.value.path == "run/validation.json"
    assert raised.value.field is not None and raised.value.field.startswith(field)
    assert words in raised.value.problem


def test_not_an_object_is_refused() -> None:
    with pytest.raises(MissionFileError, match="expected a JSON object"):
        parse_validation([1], source="v.json")


# -- batch.json and plan.json's checks -----------------------------------------------------


def test_batch_json_carries_its_format_version_and_reads_back_equal() -> None:
    flown = ci.flight_block(report().document(monte_carlo=monte_carlo_record(monte_carlo())))
    checks = (
        CheckRecord(kind="waypoint", index=3, quantity="turn_angle", value=71.5, limit=60.0,
                    unit="deg", passed=False),
        CheckRecord(kind="segment", index=2, quantity="threat_clearance", value=250.0,
                    limit=100.0, unit="m", passed=True, threat=4),
    )  # fmt: skip
    rows = (
        BatchRow(name="a", scenario="paper", scenario_file="a.yaml", error=None, feasible=True,
                 cost=1.5, violation=0.0, checks_passed=False, checks_failed=1, checks_total=2,
                 flyable=False, check_groups=ci.check_groups(checks), validation=None, ok=False),
        BatchRow(name="b", scenario="paper", scenario_file="b.yaml", error="ValueError: x",
                 feasible=None, flyable=False, ok=False),
        ci.validation_row("c", "paper", "c.yaml", report().document()),
    )  # fmt: skip
    written = BatchDocument(
        format_version=BATCH_FORMAT_VERSION, scenarios=rows, validated=True, passed=False,
        workers=2, wall_time_s=1.0,
    )  # fmt: skip
    data = json.loads(written.to_text())
    assert data["format_version"] == 1
    read = parse_batch(data, source="batch.json")
    assert read == written and read.to_text() == written.to_text()
    a, b, c = data["scenarios"]
    # Each row with the keys it was given: asked to fly but not flown, never planned.
    assert "validation" in a and a["validation"] is None and "cost" not in b
    assert [r.validated for r in read.scenarios] == [True, False, True]
    assert a["check_groups"][0]["failed"] == [{"index": 3, "value": 71.5, "limit": 60.0}]
    assert c["validation"]["min_agl_m"] == 80.0 and "monte_carlo" not in c["validation"]
    # The Monte-Carlo verdict a row carries: both flights failed (one crashed, one raised).
    gate = flown.monte_carlo
    assert gate is not None and (gate.flights, gate.failed) == (2, 2)
    assert gate.failures[0].startswith("flight 0: crashed (terrain)")
    assert gate.failures[1] == "flight 1: flight 1 raised ValueError: x"


def test_a_check_is_written_as_the_checks_write_it() -> None:
    note = CheckRecord(kind="path", index=0, quantity="turn_angle", value=1.0, limit=2.0,
                       unit="deg", passed=True, severity="note")  # fmt: skip
    assert note.model_dump()["severity"] == "note" and "threat" not in note.model_dump()
    check = note.model_copy(update={"severity": "check"})
    assert "severity" not in check.model_dump() and check.blocking and not note.blocking

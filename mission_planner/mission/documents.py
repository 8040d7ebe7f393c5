"""The run's own JSON files as typed documents: validation.json (a flight's score, with its
Monte-Carlo block) and batch.json (a row per scenario), each through one pydantic model used
both to write and to read it, each file with a `format_version`.

The models live here, in the mission stage beside plan.json's (`plan_file`), because this is
the lowest stage every writer and reader may import: flightsim writes validation.json,
study (report, CI outputs) and the CLI (batch, validate) read it and write batch.json, and
the model needs the scenario's `simulation:` section (`world.sections`) for the flight's
settings.
"""

from __future__ import annotations

import os
from typing import Annotated, Any, Literal, TypeVar

from pydantic import Field, ValidationError, field_serializer, model_validator

from mission_planner.errors import InputError, MissionFileError
from mission_planner.fileio import json_text, loads_json, read_text_limited
from mission_planner.limits import MAX_BASELINE_SCENARIOS, MAX_VALIDATION_BYTES, StrictModel
from mission_planner.world.sections import MonteCarloSpec, SimulationSpec

# validation.json's version: 1 is the first that carries the key. A file without it, or with
# another, is refused (exit 2) rather than read as something it may not be.
VALIDATION_FORMAT_VERSION: Literal[1] = 1

NonNegative = Annotated[float, Field(ge=0)]
Count = Annotated[int, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]


class _Doc(StrictModel):
    """Frozen, no unknown keys, finite numbers that are numbers (mission_planner.limits)."""


_Versioned = TypeVar("_Versioned", "ValidationDocument", "BatchDocument")


# -- reading any of them: the first problem named by file and field ------------------------


def key_path(loc: tuple[int | str, ...]) -> str:
    """pydantic's error location as the file's key path: `phases[2].min_agl_m`."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _describe(error: dict[str, Any]) -> str:
    if error["type"] == "extra_forbidden":
        return "unknown key"
    if error["type"] == "missing":
        return "required key is missing"
    message = str(error["msg"]).removeprefix("Value error, ")
    got = error.get("input")
    if not isinstance(got, dict | list | tuple):
        message += f" (got {got!r:.60})"
    return message


def document_error(
    exc: ValidationError, *, source: str, error: type[InputError] = MissionFileError
) -> InputError:
    """The first problem pydantic found in a document as `error` naming the file and the
    key (an unknown key first: a misspelt name also makes the right one missing)."""
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
    return error(_describe(dict(first)) + more, path=source, field=key_path(first["loc"]))


def check_version(
    data: Any,
    *,
    expected: int,
    source: str,
    what: str,
    writer: str,
    default: int | None = None,
    error: type[InputError] = MissionFileError,
) -> dict[str, Any]:
    """`data` as a JSON object whose `format_version` is `expected` (`default`: what a file
    without the key is read as; None: such a file is refused). `writer`: the command that
    writes it (`uavplan plan`), for the remedy."""
    if not isinstance(data, dict):
        raise error(f"expected a JSON object written by '{writer}'", path=source)
    version = data.get("format_version", default)
    if version is None:
        raise error(
            f"required key is missing: a {what} written by this uavplan has format_version "
            f"{expected} (an older file: run '{writer}' again)",
            path=source,
            field="format_version",
        )
    if isinstance(version, bool) or version != expected:
        raise error(
            f"format_version {version!r:.60} is not one this uavplan reads (it reads "
            f"{expected}): run '{writer}' again, or use the uavplan that wrote it",
            path=source,
            field="format_version",
        )
    return data


# -- validation.json ------------------------------------------------------------------------


class ErrorStatsRecord(_Doc):
    """An error's mean, 95th percentile and maximum over `samples` flown samples."""

    mean: NonNegative
    p95: NonNegative
    max: NonNegative
    samples: Count


class CrossTrackRecord(ErrorStatsRecord):
    """The legs' cross-track error, and split into straight legs and turns."""

    straight: ErrorStatsRecord
    turns: ErrorStatsRecord


class AltitudeErrorRecord(_Doc):
    mean: NonNegative
    max: NonNegative


class ThreatExposureRecord(_Doc):
    planned_cost: float  # equation (4) over the planned waypoints, map units
    flown_cost: float  # and over the flown track
    seconds_inside: NonNegative
    max_penetration_m: NonNegative
    min_clearance_m: float | None  # None without threats


class ZoneRecord(_Doc):
    """One zone the flight breached (a threat zone too), by index into the scenario's."""

    index: Count
    name: str
    kind: Literal["no_fly", "threat", "inclusion"]
    seconds: NonNegative
    max_penetration_m: float


class ZoneExposureRecord(_Doc):
    seconds_inside: NonNegative  # in a no-fly zone or out of an inclusion zone
    max_penetration_m: NonNegative
    zones_entered: tuple[Count, ...]  # the no-fly and inclusion zones breached
    zones: tuple[ZoneRecord, ...]  # every zone breached, threat zones too


class PhaseRecord(_Doc):
    """One phase of the flight (takeoff, transit, legs, ending) and how it went."""

    name: str
    start_s: float
    end_s: float
    cross_track_error_m: ErrorStatsRecord | None  # None where no reference exists
    altitude_error_m: AltitudeErrorRecord | None
    min_agl_m: float
    seconds_inside_threats: NonNegative
    max_penetration_m: NonNegative
    fence_breaches: Count
    threats_entered: tuple[Count, ...]
    seconds_inside_zones: NonNegative
    max_zone_penetration_m: NonNegative
    zones_entered: tuple[Count, ...]
    reference: str | None  # what the errors were measured against


class FlownEndingRecord(_Doc):
    """The mission's ending as flown: the loiter (or RTL circle) round its centre."""

    kind: str  # loiter, rtl or land
    center_m: tuple[float, float] | None
    radius_checked_m: float | None
    radius_commanded_m: float | None
    radius_flown_m: float | None
    widest_m: float | None
    circle_completed: bool


class WaypointRecord(_Doc):
    index: Count  # into the route's waypoints
    seq: Count  # the mission item
    reached: bool
    time_s: float | None


class CrashRecord(_Doc):
    time_s: float
    position_m: tuple[float, float, float]
    latitude_deg: float
    longitude_deg: float
    terrain_m: float
    what: str  # terrain, or ground contact


# -- validation.json's Monte-Carlo block ----------------------------------------------------


class Percentiles(_Doc):
    """p50, p95 and max over the flights that flew (None: none did)."""

    p50: float | None
    p95: float | None
    max: float | None


class Distribution(_Doc):
    cross_track_p95_m: Percentiles
    cross_track_max_m: Percentiles
    altitude_error_mean_m: Percentiles
    altitude_error_max_m: Percentiles


class Rate(_Doc):
    """k of n flights, and the one-sided Clopper-Pearson upper bound on the probability."""

    count: Count
    fraction: Fraction
    upper_bound: Fraction


class Rates(_Doc):
    entered_threat: Rate
    entered_zone: Rate
    breached_fence: Rate | None  # None: the mission has no geofence (a .waypoints file)
    crashed: Rate
    raised: Rate
    failed: Rate


class FlightCrossTrack(_Doc):
    """A Monte-Carlo flight's cross-track error figures (None: the flight raised)."""

    mean: float | None
    p95: float | None
    max: float | None


class FlightAltitudeError(_Doc):
    mean: float | None
    max: float | None


class FlightRecord(_Doc):
    """One Monte-Carlo flight: its drawn conditions and what it did."""

    index: Count
    wind_speed_m_s: float
    wind_from_deg: float
    turbulence: str
    turbulence_seed: Count
    heading_offset_deg: float
    speed_offset_m_s: float
    passed: bool
    failures: tuple[str, ...]
    error: str | None
    cross_track_error_m: FlightCrossTrack
    altitude_error_m: FlightAltitudeError
    seconds_inside_threats: float | None
    max_penetration_m: float | None
    min_agl_m: float | None
    crashed: bool
    entered_threat: bool
    entered_zone: bool
    breached_fence: bool
    completed: bool
    sim_time_s: NonNegative
    wall_time_s: NonNegative


class MonteCarloRecord(_Doc):
    """validation.json's `monte_carlo`: the flights' spread and failure rates."""

    flights: Annotated[int, Field(ge=1)]
    seed: Count
    confidence: Annotated[float, Field(gt=0, lt=1)]
    ranges: MonteCarloSpec  # written without its seed and confidence (those above)
    method: str
    passed: bool
    distribution: Distribution
    rates: Rates
    per_flight: tuple[FlightRecord, ...]
    workers: Annotated[int, Field(ge=1)]
    wall_time_s: NonNegative

    @model_validator(mode="before")
    @classmethod
    def _ranges_with_their_seed(cls, data: Any) -> Any:
        """The ranges as read take the block's seed and confidence, so that a document read
        back equals the one written."""
        if isinstance(data, dict) and isinstance(data.get("ranges"), dict):
            ranges = {k: data[k] for k in ("seed", "confidence") if k in data}
            data = {**data, "ranges": {**data["ranges"], **ranges}}
        return data

    @field_serializer("ranges")
    def _ranges_alone(self, ranges: MonteCarloSpec) -> dict[str, Any]:
        return ranges.model_dump(exclude={"seed", "confidence"})


class ValidationDocument(_Doc):
    """validation.json: a flight scored against its plan (flightsim.score), the headline
    errors the legs'; metres, seconds, degrees. Written by `validate`, `run`, `batch
    --validate` and `sitl --out`; read by `report`, the CI outputs and as a baseline."""

    format_version: Literal[1]
    passed: bool
    failures: tuple[str, ...]
    cross_track_error_m: CrossTrackRecord
    altitude_error_m: AltitudeErrorRecord
    threat_exposure: ThreatExposureRecord
    zone_exposure: ZoneExposureRecord
    min_agl_m: float
    required_min_agl_m: float
    fence_breaches: Count
    guidance: str
    takeoff_heading_deg: float | None
    runway_excursion_m: float | None = None  # the take-off roll's, off the centre line
    phases: tuple[PhaseRecord, ...]
    ending: FlownEndingRecord | None
    waypoints_reached: Count
    waypoints_total: Count
    waypoints: tuple[WaypointRecord, ...]
    completed: bool
    crash: CrashRecord | None
    sim_time_s: NonNegative
    wall_time_s: NonNegative
    realtime_factor: NonNegative
    simulation: SimulationSpec
    # What the command that flew it adds (each left out of the file when not given).
    mission_file: str | None = None
    scenario_file: str | None = None
    reference: str | None = None  # what the flight was scored against, for people
    source: str | None = None  # "uavplan sitl" for a flight over MAVLink
    speedup: float | None = None
    mission_items: Count | None = None
    monte_carlo: MonteCarloRecord | None = None

    def to_text(self) -> str:
        """The file's text (the command's keys it was not given left out)."""
        absent = {k for k in _ADDED if getattr(self, k) is None}
        return json_text(self.model_dump(exclude=absent))


_ADDED = ("mission_file", "scenario_file", "reference", "source", "speedup", "mission_items",
          "monte_carlo")  # fmt: skip


def parse_validation(
    data: Any, *, source: str, error: type[InputError] = MissionFileError
) -> ValidationDocument:
    """Parsed validation.json data as its document; bad input is `error` naming the file
    and the first bad key."""
    return _parse(
        ValidationDocument, data, source=source, what="validation.json",
        version=VALIDATION_FORMAT_VERSION, writer="uavplan validate", error=error,
    )  # fmt: skip


def read_validation_json(path: str | os.PathLike[str]) -> ValidationDocument:
    """DIR/validation.json through the input door (a regular file of at most
    MAX_VALIDATION_BYTES, UTF-8, strict JSON) and its model."""
    source = str(path)
    text = read_text_limited(path, max_bytes=MAX_VALIDATION_BYTES, what="validation.json")
    return parse_validation(loads_json(text, source=source, what="validation.json"), source=source)


# -- batch.json -----------------------------------------------------------------------------

# batch.json's version: 1 is the first that carries the key (a --baseline without it, or
# with another, is refused: run the batch again with --update-baseline).
BATCH_FORMAT_VERSION: Literal[1] = 1


class CheckEntry(_Doc):
    """One entry of a check group: the worst, or a failing one."""

    index: int
    value: float
    limit: float
    threat: Count | None = None  # the threat a clearance was measured to


class CheckGroup(_Doc):
    """plan.json's checks of one kind and quantity: the worst against its limit and every
    failing entry (one test case)."""

    kind: str
    quantity: str
    unit: str
    sense: Literal["max", "min"]
    entries: Count
    worst: CheckEntry | None
    failed: tuple[CheckEntry, ...]


class MonteCarloGate(_Doc):
    """A row's Monte-Carlo verdict: the failures counted and the rate's upper bound."""

    flights: Annotated[int, Field(ge=1)]
    failed: Count
    confidence: Annotated[float, Field(gt=0, lt=1)]
    failure_upper_bound: Fraction
    failures: tuple[str, ...] = ()  # the first few, in words


class FlightBlock(_Doc):
    """A row's flight: validation.json's figures a CI gate reads (`ci.flight_block`)."""

    passed: bool
    cross_track_p95_m: NonNegative | None = None
    cross_track_max_m: NonNegative | None = None
    min_agl_m: float | None = None
    required_min_agl_m: float | None = None
    seconds_inside_threats: NonNegative = 0.0
    threats_entered: tuple[Count, ...] = ()
    seconds_inside_zones: NonNegative = 0.0
    zones_entered: tuple[Count, ...] = ()
    fence_breaches: Count = 0
    waypoints_reached: Count | None = None
    waypoints_total: Count | None = None
    completed: bool = True
    crash: str | None = None  # what it crashed into
    failures: tuple[str, ...] = ()
    monte_carlo: MonteCarloGate | None = None


class BatchRow(_Doc):
    """One scenario's line of batch.json (`uavplan validate` builds one for its mission).
    The keys a row has depend on how far it got (planned, checked, flown): the file holds
    those set, and `validation` is there (None: not flown) only when flights were asked."""

    name: Annotated[str, Field(min_length=1, max_length=1000)]
    scenario: str | None = None
    scenario_file: str = ""
    error: str | None = None  # what it raised, when it could not be planned or flown
    feasible: bool | None = None
    cost: float | None = None
    violation: NonNegative | None = None
    checks_passed: bool | None = None
    checks_failed: Count = 0
    checks_total: Count = 0
    flyable: bool = False
    check_groups: tuple[CheckGroup, ...] = ()
    validation: FlightBlock | None = None
    ok: bool

    @property
    def validated(self) -> bool:
        """A flight was asked for (it may not have flown: `validation` None)."""
        return "validation" in self.model_fields_set

    @property
    def checked(self) -> bool:
        return "checks_total" in self.model_fields_set


class BatchDocument(_Doc):
    """batch.json: every scenario's row, and the batch's verdict."""

    format_version: Literal[1]
    scenarios: Annotated[tuple[BatchRow, ...], Field(max_length=MAX_BASELINE_SCENARIOS)]
    validated: bool
    passed: bool
    workers: Annotated[int, Field(ge=1)]
    wall_time_s: NonNegative

    def to_text(self) -> str:
        """The file's text: each row with the keys it was given."""
        return json_text(self.model_dump(exclude_unset=True))


def parse_batch(
    data: Any, *, source: str, error: type[InputError] = MissionFileError
) -> BatchDocument:
    """Parsed batch.json data as its document; bad input is `error` naming the file and the
    first bad key."""
    return _parse(
        BatchDocument, data, source=source, what="batch.json", version=BATCH_FORMAT_VERSION,
        writer="uavplan batch", error=error,
    )  # fmt: skip


def _parse(
    model: type[_Versioned],
    data: Any,
    *,
    source: str,
    what: str,
    version: int,
    writer: str,
    error: type[InputError],
) -> _Versioned:
    """`data` as `model`, its format_version checked first."""
    data = check_version(
        data, expected=version, source=source, what=what, writer=writer, error=error
    )
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise document_error(exc, source=source, error=error) from None

"""`plan.json`: the planner's result as a typed document, validated when it is read.

`PlanDocument` is the hand-over from planning to the later stages (export, check,
validate, report) when they run in another process: the same fields `uavplan plan`
writes, checked for type, shape and finiteness, with the scenario it was planned for.
"""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    field_validator,
    model_serializer,
)

from mission_planner.errors import MissionFileError
from mission_planner.fileio import loads_json, read_text_limited, write_json_atomic
from mission_planner.limits import (
    MAX_ALTITUDE_M,
    MAX_OFFSET_M,
    MAX_PATH_POINTS,
    MAX_PLAN_BYTES,
    MAX_TERRAIN_SAMPLES,
    MIN_ALTITUDE_M,
    StrictModel,
)
from mission_planner.mission.documents import check_version, document_error
from mission_planner.path.ending import Ending
from mission_planner.path.flyable import AltitudeProfile, CheckReport, Kind, Severity, SmoothPath
from mission_planner.path.takeoff import ClimbOut, SpiralClimb
from mission_planner.planning.planner import PlanResult
from mission_planner.world.scenario import PlannerSpec, Scenario
from mission_planner.world.scenario_file import parse_scenario

# Version 1 is the document as it was first written (files without the key read as 1).
FORMAT_VERSION: Literal[1] = 1
Offset = Annotated[float, Field(ge=-MAX_OFFSET_M, le=MAX_OFFSET_M)]
Altitude = Annotated[float, Field(ge=MIN_ALTITUDE_M, le=MAX_ALTITUDE_M)]
Length = Annotated[float, Field(ge=0, le=MAX_OFFSET_M)]
Point3 = tuple[float, float, float]
NonNegative = Annotated[float, Field(ge=0)]


class _Doc(StrictModel):
    """Frozen, no unknown keys, finite numbers that are numbers (mission_planner.limits)."""


class ThreatRecord(_Doc):
    center_m: tuple[Offset, Offset]
    radius_m: Annotated[float, Field(gt=0, le=MAX_OFFSET_M)]
    level: Annotated[float, Field(gt=0)]


class FrameRecord(_Doc):
    latitude_deg: Annotated[float, Field(ge=-90, le=90)]
    longitude_deg: Annotated[float, Field(ge=-180, le=180)]
    altitude_m: Altitude
    metres_per_unit: Annotated[float, Field(gt=0)]


def _local_points(value: tuple[Point3, ...] | None) -> tuple[Point3, ...] | None:
    if value is None:
        return value
    if len(value) < 2:
        raise ValueError("a path needs at least two points")
    if len(value) > MAX_PATH_POINTS:
        raise ValueError(f"more than {MAX_PATH_POINTS} points")
    for i, (x, y, z) in enumerate(value):
        if max(abs(x), abs(y)) > MAX_OFFSET_M or not MIN_ALTITUDE_M <= z <= MAX_ALTITUDE_M:
            raise ValueError(
                f"point {i} ({x:.6g}, {y:.6g}, {z:.6g}) m is outside the local frame: "
                f"east and north within {MAX_OFFSET_M:g} m of home, altitude "
                f"{MIN_ALTITUDE_M:g} to {MAX_ALTITUDE_M:g} m"
            )
    return value


class SpiralRecord(_Doc):
    """A take-off's climb in a loiter near home (mission_planner.path.takeoff.SpiralClimb):
    what NAV_LOITER_TO_ALT is built from."""

    center_enu_m: tuple[Offset, Offset]
    radius_m: Annotated[float, Field(gt=0, le=MAX_OFFSET_M)]
    flown_radius_m: Annotated[float, Field(gt=0, le=MAX_OFFSET_M)]
    clockwise: bool
    entry_altitude_m: Altitude
    altitude_m: Altitude
    climb_rate_m_s: Annotated[float, Field(gt=0, le=1000)]
    exit_enu_m: tuple[Offset, Offset]
    turns: Annotated[float, Field(ge=0)]

    @classmethod
    def of(cls, spiral: SpiralClimb) -> SpiralRecord:
        return cls(
            center_enu_m=spiral.center_m,
            radius_m=spiral.radius_m,
            flown_radius_m=spiral.flown_radius_m,
            clockwise=spiral.clockwise,
            entry_altitude_m=spiral.entry_altitude_m,
            altitude_m=spiral.altitude_m,
            climb_rate_m_s=spiral.climb_rate_m_s,
            exit_enu_m=spiral.exit_m,
            turns=spiral.turns,
        )

    def spiral(self) -> SpiralClimb:
        return SpiralClimb(
            center_m=self.center_enu_m,
            radius_m=self.radius_m,
            flown_radius_m=self.flown_radius_m,
            clockwise=self.clockwise,
            entry_altitude_m=self.entry_altitude_m,
            altitude_m=self.altitude_m,
            climb_rate_m_s=self.climb_rate_m_s,
            exit_m=self.exit_enu_m,
            turns=self.turns,
        )


class TakeoffRecord(_Doc):
    """The planned take-off (mission_planner.path.takeoff): the runway heading the aircraft
    lines up on and the climb-out reference from home to the first waypoint."""

    heading_deg: Annotated[float, Field(ge=0, lt=360)]
    chosen: bool = Field(description="True: the planner chose the heading; False: the scenario's")
    climb_deg: Annotated[float, Field(gt=0, lt=90)]
    takeoff_altitude_m: Altitude = Field(description="AMSL, where NAV_TAKEOFF completes")
    takeoff_end_m: tuple[Offset, Offset, Altitude]
    climb_out_enu_m: tuple[Point3, ...] = Field(
        description="home (on the ground), the climb, the turn and the line to the first waypoint"
    )
    takeoff_length_m: Length | None = None
    transit_length_m: Length | None = None
    note: str = ""
    spiral: SpiralRecord | None = Field(
        default=None, description="the climb in a loiter near home after the straight climb"
    )
    course_deg: Annotated[float, Field(ge=0, lt=360)] | None = Field(
        default=None,
        description="the straight climb's track over the ground in the expected wind "
        "(mission_planner.path.wind); None: the heading",
    )
    ground_climb_deg: Annotated[float, Field(gt=0, lt=90)] | None = Field(
        default=None, description="its gradient over the ground; None: climb_deg"
    )

    @field_validator("climb_out_enu_m")
    @classmethod
    def _within_the_local_frame(cls, value: tuple[Point3, ...]) -> tuple[Point3, ...]:
        return _local_points(value) or value

    @classmethod
    def of(cls, climb_out: ClimbOut) -> TakeoffRecord:
        return cls(
            heading_deg=climb_out.heading_deg,
            chosen=climb_out.chosen,
            climb_deg=climb_out.climb_deg,
            takeoff_altitude_m=climb_out.takeoff_altitude_m,
            takeoff_end_m=climb_out.takeoff_end_m,
            climb_out_enu_m=_points(climb_out.points_m),
            takeoff_length_m=climb_out.takeoff_length_m,
            transit_length_m=climb_out.transit_length_m,
            note=climb_out.note,
            spiral=SpiralRecord.of(climb_out.spiral) if climb_out.spiral is not None else None,
            course_deg=climb_out.course_deg,
            ground_climb_deg=climb_out.ground_climb_deg,
        )


class EndingRecord(_Doc):
    """The ending the mission flies (mission_planner.path.ending.choose_ending)."""

    requested: Literal["loiter", "rtl", "land"]
    chosen: Literal["loiter", "rtl", "land"]
    reason: str = ""
    loiter_center_enu_m: tuple[Offset, Offset] | None = None
    loiter_radius_m: Annotated[float, Field(gt=0, le=MAX_OFFSET_M)] | None = None

    @classmethod
    def of(cls, ending: Ending) -> EndingRecord:
        circle = ending.circle
        return cls(
            requested=ending.requested,
            chosen=ending.chosen,
            reason=ending.reason,
            loiter_center_enu_m=circle.center_m if circle is not None else None,
            loiter_radius_m=circle.radius_m if circle is not None else None,
        )


class CheckRecord(_Doc):
    """One entry of plan.json's `checks` (mission_planner.path.flyable.CheckEntry): a
    quantity of a waypoint, segment or the path against its limit."""

    kind: Kind
    index: int
    quantity: str
    value: float
    limit: float
    unit: str
    passed: bool
    threat: Annotated[int, Field(ge=0)] | None = None  # the threat a clearance is measured to
    severity: Severity = "check"  # a note never makes a plan unflyable

    @property
    def blocking(self) -> bool:
        """A failure of this entry makes the plan not flyable (every entry but a note)."""
        return self.severity == "check"

    @model_serializer(mode="wrap")
    def _as_written(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """As the checks write an entry: a threat only when one is named, a severity only
        when it is not a check's."""
        out: dict[str, Any] = handler(self)
        if self.threat is None:
            out.pop("threat", None)
        if self.severity == "check":
            out.pop("severity", None)
        return out


class PlanDocument(_Doc):
    """plan.json. Metres, degrees and SI units throughout; ENU positions east, north and
    up (altitude above mean sea level) of the scenario's home."""

    format_version: Literal[1] = FORMAT_VERSION
    # What the planner did: absent from a plan.json written by hand or by another planner,
    # which the later stages (check, export, validate) take as well.
    scenario: str | None = Field(None, description="the scenario's name")
    scenario_file: str = ""
    algorithm: str | None = None
    seed: int | None = None
    settings: PlannerSpec | None = None
    cost: float | None = None
    cost_terms: dict[str, float] = Field(default_factory=dict)
    feasible: bool | None = None
    violation: NonNegative | None = None
    violations: dict[str, NonNegative] = Field(default_factory=dict)
    message: str = ""
    # Never silent (absent from files written before): a cost no path goes below, the
    # gap (cost - bound) / bound, and what is doubtful about the result, in words.
    lower_bound: float | None = None
    gap: float | None = None
    warnings: tuple[str, ...] = ()
    route_time_s: NonNegative | None = None
    evaluations: Annotated[int, Field(ge=0)] | None = None
    generations: Annotated[int, Field(ge=0)] | None = None
    history: tuple[float, ...] = ()
    history_violation: tuple[NonNegative, ...] = ()
    history_evaluations: tuple[int, ...] = ()
    waypoints_enu_m: Annotated[tuple[Point3, ...], Field(min_length=2)]
    waypoints_geo: tuple[Point3, ...] = ()
    threats_enu_m: tuple[ThreatRecord, ...] = ()
    vehicle: dict[str, float] = Field(default_factory=dict)  # the scenario's, and R_min
    frame: FrameRecord | None = None
    wall_time_s: NonNegative = 0.0
    scenario_spec: Scenario
    # The smoothed path and the checks, when the plan was checked.
    turn_radius_min_m: Annotated[float, Field(gt=0, le=100_000)] | None = None
    path_enu_m: tuple[Point3, ...] | None = None
    path_curvature_1_m: tuple[NonNegative, ...] | None = None
    path_altitude_profile: AltitudeProfile | None = None
    checks_passed: bool | None = None
    checks: tuple[CheckRecord, ...] | None = None
    # The planned take-off and ending (absent from files written before they were planned).
    takeoff: TakeoffRecord | None = None
    ending: EndingRecord | None = None

    @field_validator("waypoints_enu_m", "path_enu_m")
    @classmethod
    def _within_the_local_frame(cls, value: tuple[Point3, ...] | None) -> tuple[Point3, ...] | None:
        return _local_points(value)

    @property
    def waypoints(self) -> NDArray[np.float64]:
        """The planned waypoints, (n + 2, 3) ENU metres: start, interior, goal."""
        return np.asarray(self.waypoints_enu_m, dtype=float).reshape(-1, 3)

    @property
    def path(self) -> NDArray[np.float64] | None:
        """The smoothed path the checks passed on (None when it was not smoothed)."""
        if self.path_enu_m is None:
            return None
        return np.asarray(self.path_enu_m, dtype=float).reshape(-1, 3)

    @property
    def flyable(self) -> bool:
        """Feasible and every check passed: what gets mission files and is flown."""
        return self.feasible is True and self.checks_passed is True

    def to_json(self) -> dict[str, Any]:
        return self.model_dump(mode="json", exclude_none=True)

    @classmethod
    def of(
        cls,
        result: PlanResult,
        smooth: SmoothPath | None = None,
        checks: CheckReport | None = None,
        *,
        climb_out: ClimbOut | None = None,
        ending: Ending | None = None,
    ) -> PlanDocument:
        """The document for a planner result, with the smoothed path, the checks, the
        take-off's climb-out and the ending, those given."""
        scenario = result.scenario
        s = scenario.scale
        vehicle = scenario.vehicle.model_dump()
        vehicle["turn_radius_min_m"] = scenario.vehicle.turn_radius_min_m
        fields: dict[str, Any] = {
            "scenario": scenario.name,
            "scenario_file": scenario.source,
            "algorithm": result.algorithm,
            "seed": result.seed,
            "settings": result.settings,
            "cost": result.cost,
            "cost_terms": result.cost_terms,
            "feasible": result.feasible,
            "violation": result.violation,
            "violations": result.violations,
            "message": result.message,
            "lower_bound": _finite(result.lower_bound),
            "gap": _finite(result.gap),
            "warnings": result.warnings,
            "route_time_s": result.route_time_s,
            "evaluations": result.evaluations,
            "generations": result.generations,
            "history": result.history,
            "history_violation": result.history_violation,
            "history_evaluations": result.history_evaluations,
            "waypoints_enu_m": _points(result.waypoints_enu_m),
            "waypoints_geo": _points(result.waypoints_geo),
            "threats_enu_m": tuple(
                ThreatRecord(
                    center_m=(t.center[0] * s, t.center[1] * s),
                    radius_m=t.radius * s,
                    level=t.level,
                )
                for t in scenario.threats
            ),
            "vehicle": vehicle,
            "frame": FrameRecord(
                latitude_deg=scenario.frame.home.latitude_deg,
                longitude_deg=scenario.frame.home.longitude_deg,
                altitude_m=scenario.frame.home.altitude_m,
                metres_per_unit=s,
            ),
            "wall_time_s": result.wall_time_s,
            "scenario_spec": scenario,
        }
        if smooth is not None:
            fields["turn_radius_min_m"] = smooth.turn_radius_min_m
            fields["path_enu_m"] = _points(smooth.points_enu_m)
            fields["path_curvature_1_m"] = tuple(float(c) for c in smooth.curvature_1_m)
            fields["path_altitude_profile"] = smooth.altitude_profile
        if checks is not None:
            fields["checks_passed"] = checks.passed
            fields["checks"] = tuple(checks.to_json())
        if climb_out is not None:
            fields["takeoff"] = TakeoffRecord.of(climb_out)
        if ending is not None:
            fields["ending"] = EndingRecord.of(ending)
        return cls.model_validate(fields)


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _points(array: NDArray[np.float64]) -> tuple[Point3, ...]:
    return tuple((float(x), float(y), float(z)) for x, y, z in np.asarray(array, dtype=float))


def write_plan_json(plan: PlanDocument, out_dir: str | os.PathLike[str]) -> Path:
    """DIR/plan.json, written atomically."""
    return write_json_atomic(Path(out_dir) / "plan.json", plan.to_json())


def parse_plan_json(data: Any, *, source: str = "<plan>") -> PlanDocument:
    """Validate parsed plan.json data; a MissionFileError names the first bad key."""
    data = check_version(
        data, expected=FORMAT_VERSION, source=source, what="plan.json", writer="uavplan plan",
        default=FORMAT_VERSION,  # the key is as old as the file: one without it is 1
    )  # fmt: skip
    if isinstance(data.get("scenario_spec"), dict):
        # The scenario's own errors first, named as a scenario file's would be.
        parse_scenario(data["scenario_spec"], source=f"{source}: scenario_spec")
    try:
        document = PlanDocument.model_validate(data)
    except ValidationError as exc:
        raise document_error(exc, source=source) from None
    scenario = document.scenario_spec.model_copy(update={"source": f"{source}: scenario_spec"})
    document = document.model_copy(update={"scenario_spec": scenario})
    _check_sampling(document, source)
    return document


def _check_sampling(document: PlanDocument, source: str) -> None:
    """`check` samples the terrain along the waypoints and the path at most
    `terrain_sample_spacing_m` apart: refuse paths that would take more than
    MAX_TERRAIN_SAMPLES samples (points far apart over fine terrain), before any is taken."""
    from mission_planner.path.flyable import terrain_sample_spacing_m
    from mission_planner.world.terrain import Terrain

    spacing = terrain_sample_spacing_m(Terrain.of(document.scenario_spec))
    for key, points in (
        ("waypoints_enu_m", document.waypoints_enu_m),
        ("path_enu_m", document.path_enu_m),
    ):
        if points is None:
            continue
        length = sum(math.dist(a[:2], b[:2]) for a, b in itertools.pairwise(points))
        if length / spacing > MAX_TERRAIN_SAMPLES:
            raise MissionFileError(
                f"the path is {length / 1000:.6g} km long: checking it against terrain "
                f"sampled every {spacing:.3g} m would take {length / spacing:.3g} samples, "
                f"more than the {MAX_TERRAIN_SAMPLES:.3g} allowed",
                path=source,
                field=key,
            )


def read_plan_json(path: str | os.PathLike[str]) -> PlanDocument:
    """Read a plan.json written by `uavplan plan`; a bad file names what is wrong with it."""
    source = str(path)
    text = read_text_limited(path, max_bytes=MAX_PLAN_BYTES, what="plan.json")
    data = loads_json(text, source=source, what="plan.json")
    return parse_plan_json(data, source=source)

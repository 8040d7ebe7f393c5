"""The scenario's schema: every section of a scenario file (`missions/*.yaml`) as a frozen
pydantic model, validated field by field; `scenario_file` reads a file into it.

Positions (start, goal, threats, terrain) are written in map units, as the paper prints
them; `frame.metres_per_unit` turns them into metres. Vehicle limits are in SI units and
degrees, with the unit in each name.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from mission_planner.geo import GeoFrame
from mission_planner.limits import (
    MAX_ALTITUDE_M,
    MAX_GENERATIONS,
    MAX_PEAKS,
    MAX_PLAN_EVALUATIONS,
    MAX_POPULATION,
    MAX_THREATS,
    MAX_TURN_RADIUS_M,
    MIN_ALTITUDE_M,
    MIN_POPULATION,
    StrictModel,
)
from mission_planner.world.sections import MissionSpec, SimulationSpec
from mission_planner.world.zones import ZonesSpec

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Point2 = tuple[float, float]
Point3 = tuple[float, float, float]


class _Model(StrictModel):
    """Frozen, no unknown fields, finite numbers that are numbers (mission_planner.limits)."""


class HomeSpec(_Model):
    latitude_deg: Annotated[float, Field(ge=-90, le=90)]
    longitude_deg: Annotated[float, Field(ge=-180, le=180)]
    altitude_m: Annotated[float, Field(ge=MIN_ALTITUDE_M, le=MAX_ALTITUDE_M)] = Field(
        0.0, description="home (take-off) altitude above mean sea level"
    )


class FrameSpec(_Model):
    home: HomeSpec
    metres_per_unit: Positive = 1.0

    @property
    def geo(self) -> GeoFrame:
        return GeoFrame(
            latitude_deg=self.home.latitude_deg,
            longitude_deg=self.home.longitude_deg,
            altitude_m=self.home.altitude_m,
        )


class BaseTerrainSpec(_Model):
    """Zheng et al. (2005) base terrain, in map units:

    z = offset + amplitude * [sin(v + a) + b sin(u) + c cos(d r) + e cos(v) + f sin(f r)
    + g cos(v)], with u = x / wavelength, v = y / wavelength, r = sqrt(u^2 + v^2).
    """

    a: float = 1.0
    b: float = 1.0
    c: float = 1.0
    d: float = 1.0
    e: float = 1.0
    f: float = 1.0
    g: float = 1.0
    amplitude: NonNegative = 1.0
    offset: float = 0.0
    wavelength: Positive = 1.0


class PeakSpec(_Model):
    """A Gaussian peak: height * exp(-((x - cx) / sx)^2 - ((y - cy) / sy)^2), map units."""

    center: Point2
    height: float
    spread: tuple[Positive, Positive]


class GridSpec(_Model):
    """A height grid (rows go north, columns east), bilinearly interpolated, map units.

    Heights are given inline (`heights`) or in a CSV file (`file`, relative to the
    scenario file); outside the grid the edge value holds.
    """

    origin: Point2 = (0.0, 0.0)
    spacing: Positive
    heights: tuple[tuple[float, ...], ...] | None = None
    file: str | None = None

    @model_validator(mode="after")
    def _one_source(self) -> GridSpec:
        if (self.heights is None) == (self.file is None):
            raise ValueError("give exactly one of 'heights' or 'file'")
        if self.heights is not None:
            widths = {len(row) for row in self.heights}
            if len(self.heights) < 2 or len(widths) != 1 or widths.pop() < 2:
                raise ValueError("'heights' must be a rectangular table of at least 2 x 2")
            if not all(math.isfinite(h) for row in self.heights for h in row):
                raise ValueError("'heights' must be finite numbers")
        return self


class TerrainSpec(_Model):
    """Terrain height is the maximum of the components present (Zheng's composition).

    `dem` names elevation files (GeoTIFF, SRTM .hgt; relative to the scenario file, made
    absolute when it is loaded), read by `mission_planner.world.dem` (docs/geography.md).
    """

    base: BaseTerrainSpec | None = None
    peaks: Annotated[tuple[PeakSpec, ...], Field(max_length=MAX_PEAKS)] = ()
    grid: GridSpec | None = None
    dem: tuple[str, ...] | None = None
    dem_voids: Literal["refuse", "fill"] = "refuse"
    dem_spacing_m: Annotated[float, Field(ge=1, le=1000)] | None = None
    dem_margin_m: Annotated[float, Field(ge=0, le=100000)] = 2000.0

    @field_validator("dem", mode="before")
    @classmethod
    def _one_or_many(cls, value: Any) -> Any:
        if isinstance(value, str):
            return (value,)
        if isinstance(value, list | tuple) and not value:
            raise ValueError("give at least one DEM file")
        return value


def threat_name(index: int) -> str:
    """A threat as people read it in every figure, check, message and export: T1 is the
    scenario file's first threat (`threats[0]`)."""
    return f"T{index + 1}"


def zone_name(index: int) -> str:
    """A zone as people read it: Z1 is the scenario's first zone (`zones[0]`)."""
    return f"Z{index + 1}"


def subject_name(quantity: str, index: int) -> str:
    """The threat or zone a check's quantity is measured to (`CheckEntry.threat`, which
    holds a zone's index for the zone quantities)."""
    return zone_name(index) if "zone" in quantity else threat_name(index)


class ThreatSpec(_Model):
    center: Point2
    radius: Positive
    level: Annotated[float, Field(gt=0, le=1e6)]


class VehicleSpec(_Model):
    cruise_speed_m_s: Annotated[float, Field(ge=1, le=150)]
    # At least 0.01 degrees: a 1e-320 degree climb makes every path infinitely violating.
    max_bank_deg: Annotated[float, Field(ge=0.01, lt=80)]
    max_turn_deg: Annotated[float, Field(ge=0.01, le=180)]
    max_climb_deg: Annotated[float, Field(ge=0.01, lt=60)]
    max_dive_deg: Annotated[float, Field(ge=0.01, lt=60)]
    min_agl_m: NonNegative
    max_altitude_m: Annotated[float, Field(ge=MIN_ALTITUDE_M, le=MAX_ALTITUDE_M)]
    threat_margin_m: NonNegative = 0.0
    # Planned paths keep min_agl_m + this above the terrain; the flight must keep min_agl_m.
    # The autopilot's height control trails climbs (TECS: 5 to 10 m in the flights of
    # docs/flightsim.md), so a path planned at min_agl_m over rising ground is flown below it.
    agl_margin_m: Annotated[float, Field(ge=0, le=1000)] = 0.0

    @model_validator(mode="after")
    def _turns_within_a_loiter(self) -> VehicleSpec:
        # Every turn, fillet and loiter is sampled along its arc: a 0.01 deg bank at
        # 150 m/s would turn on a 13,000 km circle.
        if self.turn_radius_min_m > MAX_TURN_RADIUS_M:
            raise ValueError(
                f"cruise_speed_m_s {self.cruise_speed_m_s:g} at max_bank_deg "
                f"{self.max_bank_deg:g} turns on a radius of {self.turn_radius_min_m:.6g} m, "
                f"more than {MAX_TURN_RADIUS_M:g} m: a steeper bank or a slower cruise"
            )
        return self

    @property
    def planned_agl_m(self) -> float:
        """The least height above terrain planned paths keep: min_agl_m + agl_margin_m."""
        return self.min_agl_m + self.agl_margin_m

    @property
    def turn_radius_min_m(self) -> float:
        """R_min = V^2 / (g tan(phi_max)) for a coordinated level turn."""
        return self.cruise_speed_m_s**2 / (9.80665 * math.tan(math.radians(self.max_bank_deg)))


class WeightsSpec(_Model):
    length: NonNegative
    height: NonNegative
    threat: NonNegative

    @model_validator(mode="after")
    def _sum_to_one(self) -> WeightsSpec:
        total = self.length + self.height + self.threat
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"length + height + threat must be 1 (got {total:g})")
        return self


class ChaoticSpec(_Model):
    """Settings of the three chaotic mechanisms; each can be switched off for ablation."""

    search: bool = True
    search_points: Annotated[int, Field(ge=1, le=1000)] = 15
    search_radius: Annotated[float, Field(gt=0, le=1)] = 0.05
    mutate_losers: bool = True
    loser_rate: Annotated[float, Field(ge=0, le=1)] = 0.05
    loser_radius: Annotated[float, Field(gt=0, le=1)] = 0.02
    disturbance: bool = True
    variance_threshold: Annotated[float, Field(gt=0)] = 1e-5
    disturbance_scale: Annotated[float, Field(gt=0, le=1)] = 0.05


class PlannerSpec(_Model):
    algorithm: Literal["default", "de", "cde", "lshade", "lcde"] = "default"
    waypoints: Annotated[int, Field(ge=1, le=100)] = 10
    population: Annotated[int, Field(ge=MIN_POPULATION, le=MAX_POPULATION)] = 60
    generations: Annotated[int, Field(ge=1, le=MAX_GENERATIONS)] = 200
    max_evaluations: Annotated[int, Field(ge=1, le=MAX_PLAN_EVALUATIONS)] | None = None
    F: Annotated[float, Field(gt=0, le=2)] = 0.5
    CR: Annotated[float, Field(ge=0, le=1)] = 0.9
    seed: Annotated[int, Field(ge=0)] = 1
    lateral_range: Positive = Field(
        ..., description="largest offset of a waypoint from the start-goal axis, map units"
    )
    detour_factor: Annotated[float, Field(ge=1, le=10)] = Field(
        1.5,
        description="altitudes searched on each plane are those the climb and dive limits "
        "reach over this many times the straight distance from start and to goal",
    )
    min_altitude: float | None = Field(
        None, description="lowest waypoint altitude searched, map units (default: lowest terrain)"
    )
    chaotic: ChaoticSpec = ChaoticSpec()

    @model_validator(mode="after")
    def _budget_holds_the_first_population(self) -> PlannerSpec:
        if self.max_evaluations is not None and self.max_evaluations < self.population:
            raise ValueError(
                f"max_evaluations {self.max_evaluations} is less than the population "
                f"({self.population}): the first generation alone evaluates that many"
            )
        if self.max_evaluations is None and self.evaluations > MAX_PLAN_EVALUATIONS:
            raise ValueError(
                f"population {self.population} x (generations {self.generations} + 1) is "
                f"{self.evaluations:,} evaluations, more than the {MAX_PLAN_EVALUATIONS:,} "
                "allowed (fewer generations, or max_evaluations)"
            )
        return self

    @property
    def evaluations(self) -> int:
        """The evaluations a run may take: max_evaluations, else NP x (generations + 1)."""
        return self.max_evaluations or self.population * (self.generations + 1)


class Scenario(_Model):
    """A whole planning problem, as read from a scenario file."""

    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    frame: FrameSpec
    start: Point3
    goal: Point3
    terrain: TerrainSpec = TerrainSpec()
    threats: Annotated[tuple[ThreatSpec, ...], Field(max_length=MAX_THREATS)] = ()
    # Polygon and circle zones (a GeoJSON or KML file; read when the scenario is loaded).
    zones: ZonesSpec | None = None
    vehicle: VehicleSpec
    weights: WeightsSpec
    planner: PlannerSpec
    # Read by later stages (mission export, the flight), validated here with the rest.
    mission: MissionSpec = MissionSpec()
    simulation: SimulationSpec = SimulationSpec()
    source: str = Field("", exclude=True, description="the file it was read from")

    @field_validator("zones", mode="before")
    @classmethod
    def _zones_file(cls, value: Any) -> Any:
        return {"file": value} if isinstance(value, str) else value

    @field_validator("start", "goal")
    @classmethod
    def _finite(cls, value: Point3) -> Point3:
        if not all(math.isfinite(v) for v in value):
            raise ValueError("coordinates must be finite numbers")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if math.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1]) == 0:
            raise ValueError("start and goal must differ horizontally")
        return self

    @property
    def scale(self) -> float:
        return self.frame.metres_per_unit

    def with_planner(self, **changes: Any) -> Scenario:
        """A copy with some planner settings replaced (validated again)."""
        planner = PlannerSpec.model_validate({**self.planner.model_dump(), **changes})
        return self.model_copy(update={"planner": planner})

"""The limits every file uavplan reads is held to (docs/limits.md), and the pydantic base
that keeps numbers numbers: `true` is not a coordinate, 10**400 is not a seed.

A file beyond a limit is bad input (exit 2), refused before anything is sized by it.
"""

from __future__ import annotations

import types
import typing
from enum import Enum
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator

# Sizes.
MAX_SCENARIO_BYTES = 16 * 1024 * 1024  # inline height grids included
MAX_PLAN_BYTES = 64 * 1024 * 1024  # a plan of 10^5 path samples is about 10 MB
MAX_MISSION_FILE_BYTES = 16 * 1024 * 1024  # a .plan of 65535 items is about 10 MB
MAX_NESTING = 100  # arrays and objects (mappings and sequences) inside one another
MAX_YAML_NODES = 5_000_000  # after aliases are expanded: an alias bomb is refused unbuilt
MAX_MISSION_ITEMS = 65_535  # MAVLink's MISSION_COUNT is a uint16
MAX_FENCE_ITEMS = 1_000
MAX_PATH_POINTS = 1_000_000
MAX_TERRAIN_SAMPLES = 20_000_000  # terrain heights one command may sample

# A run's own outputs read back (`report` DIR, `export --format kml|geojson` beside a
# flight.csv): written by uavplan, but any file on disk may have been replaced since.
MAX_FLIGHT_CSV_BYTES = 64 * 1024 * 1024  # 10 Hz rows of about 105 bytes: 17 hours of flight
MAX_VALIDATION_BYTES = 64 * 1024 * 1024  # 10,000 Monte-Carlo flights' lines are about 5 MB

# DEM rasters (mission_planner.world.dem). A file's header is believed only this far:
# what it declares is bounded before anything is allocated, and only the window of pixels
# under the grid (the planning area plus its margin) is read, never the whole file.
MAX_DEM_FILES = 16  # files in terrain.dem: a mosaic of 4 x 4 SRTM tiles (each read is timed)
# Width x height x bands x sample size one file may declare, and the most one read may
# decode: a 4 x 4 mosaic of SRTM1 tiles (14401 x 14401 int16) is 0.4 GB.
MAX_DEM_RASTER_BYTES = 1024**3
MAX_DEM_BLOCK_BYTES = 64 * 1024**2  # one strip or tile, decoded whole for any pixel of it
MAX_DEM_WINDOW_PIXELS = 16_000_000  # pixels read from one file (a whole SRTM1 tile: 13 M)
MAX_DEM_NODES = 16_000_000  # nodes of the resampled grid (a whole SRTM1 tile: 13.1 M)
# dem_voids: fill, void nodes x how far each is searched for data (GDAL's fillnodata costs
# about that): a void some 20 km across on a 30 m grid fills in about 5 s.
MAX_DEM_FILL_WORK = 200_000_000

# Numbers.
MAX_INTEGER = 2**63 - 1  # what numpy and MAVLink's widest fields hold
FLOAT32_MAX = 3.4028234663852886e38  # MAVLink's params and altitudes are float32

# Places. A local east-north-up frame is a flat-earth approximation: beyond a few hundred
# km of home it is wrong, and a point 10^9 m away is a corrupt file, not a mission.
MAX_OFFSET_M = 1_000_000.0
MIN_ALTITUDE_M = -1_000.0  # the Dead Sea shore is at -430 m
MAX_ALTITUDE_M = 100_000.0
MIN_FEATURE_M = 1.0  # the finest terrain feature (a peak's spread, a grid's spacing)
# The flight simulation's local projection holds to 5 cm within this of the home.
MAX_FLIGHT_RANGE_M = 50_000.0

# Zones (a GeoJSON or KML zones file, and the zones a plan.json stores; docs/geography.md).
# Each zone becomes at most one fence, and a .plan holds MAX_FENCE_ITEMS of each kind.
MAX_ZONES_BYTES = 16 * 1024 * 1024
MAX_ZONES = MAX_FENCE_ITEMS
MAX_ZONE_VERTICES = 10_000  # one polygon's
# All polygons together: the checks measure the path against every vertex (the planner's
# kernel reads a bounded polygon for each, below), and a fence upload counts its vertices
# in MAVLink's uint16 item count.
MAX_ZONES_VERTICES = 60_000
# The smallest zone: a ring of (nearly) no area, or one narrower than this everywhere (a
# 1 cm sliver), is a slip of the pen, not airspace; a circle is at least this across.
MIN_ZONE_AREA_M2 = 1.0
MIN_ZONE_WIDTH_M = 1.0
MAX_THREAT_LEVEL = 1e6  # a threat zone's level, as a threat circle's

# The planner's kernel reads each zone as a polygon of at most this many vertices (one
# that contains a keep-out zone, or lies within an inclusion zone; docs/geography.md):
# its work per candidate leg grows with the vertices, so an accepted file's 10,000-vertex
# polygon must not reach it. 128 holds every bundled zone and a circle's 72-gon as they
# are, and a 1 km wide zone of any outline to about a metre.
MAX_KERNEL_ZONE_VERTICES = 128
# ... and all the zones together at most this many (a file of 1,000 zones gets 8 a zone),
# so a leg's cost is bounded whatever the file holds; never fewer than this a zone.
MAX_KERNEL_VERTICES = 8_192
MIN_KERNEL_ZONE_VERTICES = 8

# CI outputs (mission_planner.study.ci): a baseline is a batch.json (or validation.json) of
# an earlier run, read whole; a batch of 10^4 scenarios' rows is a few MB.
MAX_BASELINE_BYTES = 64 * 1024 * 1024
MAX_BASELINE_SCENARIOS = 100_000


def _admits(annotation: Any, kind: type) -> bool:
    """Whether a field annotated `annotation` may take a `kind` (a bool) as such."""
    if annotation is Any or annotation is object or annotation is kind:
        return True
    if isinstance(annotation, type):
        if issubclass(annotation, BaseModel | dict):
            return True  # a nested model checks its own fields; a dict's values are free
        if issubclass(annotation, Enum):
            return any(isinstance(member.value, kind) for member in annotation)
        return issubclass(annotation, kind)
    origin = typing.get_origin(annotation)
    if origin is Literal:
        return any(type(value) is kind for value in typing.get_args(annotation))
    if origin is typing.Annotated:
        return _admits(typing.get_args(annotation)[0], kind)
    if origin is dict:
        return True
    if origin in (typing.Union, types.UnionType, tuple, list):
        return any(_admits(arg, kind) for arg in typing.get_args(annotation) if arg is not ...)
    return True  # a type we do not know: leave it to pydantic


def _stray(value: Any, *, bools: bool, strings: bool = True, where: str = "") -> str | None:
    """The first bool (when refused), string (when refused: "12" is text, not a number)
    or too large an integer in `value` (lists looked into, mappings left to their models),
    as `where: problem`."""
    if isinstance(value, bool):
        return None if bools else f"{where}expected a number, found {str(value).lower()}"
    if isinstance(value, int) and abs(value) > MAX_INTEGER:
        return f"{where}integer out of range (at most {MAX_INTEGER:.3g} in size)"
    if isinstance(value, str) and not strings:
        return f"{where}expected a number, found the string {value!r:.40}{_text_hint(value)}"
    if isinstance(value, list | tuple):
        for index, entry in enumerate(value):
            found = _stray(entry, bools=bools, strings=strings, where=f"[{index}]: ")
            if found is not None:
                return f"{where.removesuffix(': ')}{found}" if where else found
    return None


def _text_hint(text: str) -> str:
    try:
        float(text)
    except ValueError:
        return ""
    return " (a number in quotes is text)"


def _takes_numbers(annotation: Any) -> bool:
    """Whether a field annotated `annotation` takes an int or a float (a bool is not one)."""
    if annotation is bool:
        return False
    if isinstance(annotation, type):
        return issubclass(annotation, int | float) and not issubclass(annotation, bool | Enum)
    origin = typing.get_origin(annotation)
    if origin is Literal:
        return any(type(value) in (int, float) for value in typing.get_args(annotation))
    if origin is typing.Annotated:
        return _takes_numbers(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType, tuple, list):
        return any(_takes_numbers(arg) for arg in typing.get_args(annotation) if arg is not ...)
    return False


def _text_allowed(annotation: Any) -> bool:
    """A string is refused only where a number is expected and text is not."""
    return _admits(annotation, str) or not _takes_numbers(annotation)


def _dict_values(annotation: Any) -> Any:
    """The value type of a `dict[K, V]` annotation (or of one in a union), else None."""
    if typing.get_origin(annotation) is dict:
        return typing.get_args(annotation)[1] if typing.get_args(annotation) else None
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            found = _dict_values(arg)
            if found is not None:
                return found
    return None


def numbers_are_numbers(cls: type[BaseModel], value: Any, info: ValidationInfo) -> Any:
    """A before-validator: refuse a bool where the field takes none, a string where it
    takes no text (pydantic's lax mode reads "12" as 12.0), and an integer beyond
    MAX_INTEGER; in a mapping of numbers (`dict[str, float]`), each value so too."""
    if info.field_name is None:
        return value
    annotation = cls.model_fields[info.field_name].annotation
    problem = _stray(value, bools=_admits(annotation, bool), strings=_text_allowed(annotation))
    values = _dict_values(annotation)
    if problem is None and values is not None and isinstance(value, dict):
        for key, entry in value.items():
            problem = _stray(
                entry,
                bools=_admits(values, bool),
                strings=_text_allowed(values),
                where=f"[{key!r:.40}]: ",
            )
            if problem is not None:
                break
    if problem is not None:
        raise ValueError(problem)
    return value


_CONFIG = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class StrictModel(BaseModel):
    """Frozen, no unknown fields, finite floats; and no bool where a number is expected
    (pydantic's lax mode would read `true` as 1.0)."""

    model_config = _CONFIG
    _numbers = field_validator("*", mode="before")(classmethod(numbers_are_numbers))  # type: ignore[arg-type]


class TaggedModel(BaseModel):
    """StrictModel for a member of a discriminated union (pydantic allows no before-
    validator on the tag): subclasses name their number fields, as
    `_numbers = field_validator("radius_m", mode="before")(classmethod(numbers_are_numbers))`."""

    model_config = _CONFIG


# The link commands' options (upload, download, clear, params ...): each bounded, so that
# a typo is not a wait of 1e300 s, a timeout shorter than a scheduler's tick (which reads
# as loss), or a million resends. QGroundControl's 1.5 s timeout sits well inside.
MIN_LINK_TIMEOUT_S = 0.1  # per message; items we request wait a sixth of it
MAX_LINK_TIMEOUT_S = 60.0  # a vehicle that needs longer is not answering
MAX_LINK_WAIT_S = 3600.0  # --wait, for a vehicle still starting up
MAX_LINK_RETRIES = 100
MAX_LINK_ATTEMPTS = 100

# Parameter values, as typed on the command line or read from a .param file: plain decimal
# numbers of at most this many characters (the one rule: `param_file.parse_number`).
MAX_NUMBER_CHARS = 64

# Work bounds (#30). Each stage samples lengths, areas and counts that come from the input:
# these keep every accepted input's work, and so its time and memory, bounded
# (docs/limits.md, "Work bounds"); where each number comes from is said beside it.
MAX_LOITER_RADIUS_M = 32_767.0  # ArduPlane's WP_LOITER_RAD range (an int16, m)
# R_min = V^2 / (g tan bank): the default loiter (1.2 R_min) within MAX_LOITER_RADIUS_M.
MAX_TURN_RADIUS_M = 25_000.0
MAX_TAKEOFF_HEIGHT_M = 10_000.0  # above home; a climb from a runway, not to orbit
# The climb's horizontal length (height / tan(climb)): within the flight's range, where
# `validate` can fly it; at 4 deg it reaches 3,500 m.
MAX_CLIMB_OUT_M = MAX_FLIGHT_RANGE_M
MAX_APPROACH_DISTANCE_M = 20_000.0  # a 3 deg glide from 1,000 m is 19 km
MAX_APPROACH_HEIGHT_M = MAX_TAKEOFF_HEIGHT_M
# ArduPlane keeps a NAV_WAYPOINT's acceptance radius in one byte (AP_Mission clips it to
# 255 m); PX4's NAV_ACC_RAD goes to 200 m.
MAX_ACCEPTANCE_RADIUS_M = 255.0
MAX_PEAKS = 100  # every terrain height sums them: Zheng's terrain has a handful
MAX_THREATS = MAX_FENCE_ITEMS  # each is exported as a fence circle
# The optimiser's evaluations (NP x (generations + 1), or max_evaluations): the paper's
# run takes 12,060 (a second here); this is 800 times that, some 20 minutes.
MAX_PLAN_EVALUATIONS = 10_000_000
MIN_POPULATION = 5  # DE's mutation draws four others than the target
MAX_POPULATION = 10_000
MAX_GENERATIONS = 100_000
MAX_EARLY_TURNS = 200  # the take-off check's early turns along one climb, at most
MAX_SEEDS = 1_000  # `uavplan compare --seeds`
# A flight's simulated time: `simulation.time_limit_s` at most, and the default (three
# times the route at cruise speed) capped at it, so a route of 65,535 items is not days.
MAX_FLIGHT_S = 36_000.0
MAX_WIND_SPEED_M_S = 40.0  # 78 kt: a storm; JSBSim's c172p cruises at 55 m/s
MAX_RUNWAY_WIDTH_M = 500.0  # mission.takeoff.runway_width_m, `uavplan airframes --runway-width`
MAX_TURBULENCE_SEED = 2**31 - 1  # JSBSim's turbulence generator takes an int

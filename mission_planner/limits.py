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

# DEM rasters (mission_planner.planning.dem). A file's header is believed only this far:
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


def _stray(value: Any, *, bools: bool, where: str = "") -> str | None:
    """The first bool (when refused) or too large an integer in `value` (lists looked
    into, mappings left to their models), as `where: problem`."""
    if isinstance(value, bool):
        return None if bools else f"{where}expected a number, found {str(value).lower()}"
    if isinstance(value, int) and abs(value) > MAX_INTEGER:
        return f"{where}integer out of range (at most {MAX_INTEGER:.3g} in size)"
    if isinstance(value, list | tuple):
        for index, entry in enumerate(value):
            found = _stray(entry, bools=bools, where=f"[{index}]: ")
            if found is not None:
                return f"{where.removesuffix(': ')}{found}" if where else found
    return None


def numbers_are_numbers(cls: type[BaseModel], value: Any, info: ValidationInfo) -> Any:
    """A before-validator: refuse a bool where the field takes none, and an integer
    beyond MAX_INTEGER."""
    if info.field_name is None:
        return value
    annotation = cls.model_fields[info.field_name].annotation
    problem = _stray(value, bools=_admits(annotation, bool))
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

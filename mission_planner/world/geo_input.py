"""Geographic scenario input: start, goal and threats given in latitude and longitude,
turned into the local map units every later stage speaks; and the files a scenario names
beside it (DEM paths made absolute, the zones file read).

A scenario is either all map units (the paper's) or all geographic: mixing the two is
refused, naming the field that broke the rule. `agl_m` heights are resolved over the
scenario's terrain once it is loaded. See docs/geography.md.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from mission_planner.errors import ScenarioError
from mission_planner.geo import GeoFrame, latlon_problem
from mission_planner.limits import MAX_OFFSET_M
from mission_planner.world.scenario import Scenario, zone_name
from mission_planner.world.terrain import Terrain
from mission_planner.world.zones import (
    ZonesSpec,
    check_zones,
    local_zones,
    read_zones,
    segment_clearance_m,
)

GEO_KEYS = {"latitude_deg", "longitude_deg"}
POSITION_KEYS = {"latitude_deg", "longitude_deg", "altitude_m", "agl_m"}
THREAT_KEYS = {"latitude_deg", "longitude_deg", "radius_m", "level"}


def _is_geo(value: Any) -> bool:
    return isinstance(value, dict) and bool(GEO_KEYS & set(value))


def _number(value: Any, field: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(
            f"expected a finite number (got {value!r:.40})", path=source, field=field
        )
    return float(value)


def _home(data: dict[str, Any], source: str) -> tuple[GeoFrame, float] | None:
    """frame.home and frame.metres_per_unit, each checked (the field named); None when
    the scenario gives no home."""
    frame = data.get("frame")
    if not isinstance(frame, dict) or frame.get("home") is None:
        return None
    home = frame["home"]
    if not isinstance(home, dict):
        raise ScenarioError(
            "expected {latitude_deg, longitude_deg, altitude_m} (the take-off point), found "
            f"{type(home).__name__}",
            path=source,
            field="frame.home",
        )
    missing = [key for key in ("latitude_deg", "longitude_deg") if key not in home]
    if missing:
        raise ScenarioError(
            f"missing {' and '.join(missing)} (home is {{latitude_deg, longitude_deg, "
            "altitude_m}, the take-off point)",
            path=source,
            field="frame.home",
        )
    problem = latlon_problem(home["latitude_deg"], home["longitude_deg"])
    if problem is not None:
        which = "latitude_deg" if problem.startswith("latitude") else "longitude_deg"
        raise ScenarioError(problem, path=source, field=f"frame.home.{which}")
    altitude = _number(home.get("altitude_m", 0.0), "frame.home.altitude_m", source)
    scale = _number(frame.get("metres_per_unit", 1.0), "frame.metres_per_unit", source)
    if not scale > 0:
        raise ScenarioError(
            f"expected a positive number of metres, found {scale:g}",
            path=source,
            field="frame.metres_per_unit",
        )
    geo = GeoFrame(
        latitude_deg=float(home["latitude_deg"]),
        longitude_deg=float(home["longitude_deg"]),
        altitude_m=altitude,
    )
    return geo, scale


def _local(
    frame: GeoFrame, latitude: Any, longitude: Any, field: str, source: str
) -> tuple[float, float]:
    """A geographic position's metres east and north of home, checked before it is
    projected: numbers, in range, within MAX_OFFSET_M of home (Vincenty's projection is
    not to be trusted near the antipode, nor the local frame far from home)."""
    problem = latlon_problem(latitude, longitude)
    if problem is not None:
        which = "latitude_deg" if problem.startswith("latitude") else "longitude_deg"
        raise ScenarioError(problem, path=source, field=f"{field}.{which}")
    lat, lon = float(latitude), float(longitude)
    distance = float(frame.great_circle_m(lat, lon))
    x = y = math.nan
    if distance <= 1.01 * MAX_OFFSET_M:
        x, y, _ = (float(v) for v in frame.to_local([lat, lon, 0.0]))
        distance = math.hypot(x, y)
    if not distance <= MAX_OFFSET_M:
        raise ScenarioError(
            f"({lat:g}, {lon:g}) is {distance / 1000:,.0f} km from frame.home: positions must "
            f"be within {MAX_OFFSET_M / 1000:,.0f} km of home, where the local frame holds",
            path=source,
            field=field,
        )
    return x, y


def localise(data: dict[str, Any], *, source: str) -> tuple[dict[str, Any], dict[str, float]]:
    """The scenario's raw fields with geographic positions turned into map units
    ([x, y, z] east, north, up of home), and the `agl_m` heights still to resolve
    ({"start": h, ...}). Map-unit scenarios come back unchanged."""
    if not _geographic(data, source):
        return data, {}
    found = _home(data, source)
    if found is None:
        raise ScenarioError(
            "geographic positions need frame.home (latitude_deg, longitude_deg, altitude_m)",
            path=source,
            field="frame.home",
        )
    frame, scale = found
    out = dict(data)
    agl: dict[str, float] = {}
    for label in ("start", "goal"):
        if label not in data:
            continue
        out[label], height = _local_position(frame, scale, data[label], label, source)
        if height is not None:
            agl[label] = height
    threats = data.get("threats")
    if isinstance(threats, list):
        out["threats"] = [
            _local_threat(frame, scale, threat, f"threats[{k}]", source)
            for k, threat in enumerate(threats)
        ]
    return out, agl


def _geographic(data: dict[str, Any], source: str) -> bool:
    """Whether the scenario's positions (start, goal, threats) are geographic; refused when
    some are and some are in map units."""
    fields: list[tuple[str, bool]] = []
    for label in ("start", "goal"):
        if label in data:
            fields.append((label, _is_geo(data[label])))
    threats = data.get("threats")
    if isinstance(threats, list):
        for k, threat in enumerate(threats):
            if isinstance(threat, dict):
                geo = _is_geo(threat) or "radius_m" in threat
                fields.append((f"threats[{k}]", geo))
    if not any(geo for _, geo in fields):
        return False
    first, first_geo = fields[0]
    for name, geo in fields[1:]:
        if geo != first_geo:
            kind = "geographic ({latitude_deg, longitude_deg, ...})"
            other = "in map units ([x, y, z] or center/radius)"
            mine, theirs = (kind, other) if geo else (other, kind)
            raise ScenarioError(
                f"given {mine} while {first} is {theirs}: one scenario uses one kind of "
                "position throughout",
                path=source,
                field=name,
            )
    return True


def _local_position(
    frame: GeoFrame, scale: float, point: Any, label: str, source: str
) -> tuple[list[float], float | None]:
    """The geographic start or goal `point` in map units, and its `agl_m` height when it
    gives one (its z is then 0, set over the terrain once it is loaded: resolve_agl)."""
    unknown = set(point) - POSITION_KEYS
    if unknown:
        raise ScenarioError(
            f"unknown field {sorted(unknown, key=str)[0]!r} (expected latitude_deg, "
            "longitude_deg and one of altitude_m (above mean sea level) or agl_m (above "
            "the terrain))",
            path=source,
            field=label,
        )
    heights = {"altitude_m", "agl_m"} & set(point)
    if len(heights) != 1 or not set(point) >= GEO_KEYS:
        raise ScenarioError(
            "a geographic position needs latitude_deg, longitude_deg and exactly one of "
            "altitude_m (above mean sea level) or agl_m (above the terrain)",
            path=source,
            field=label,
        )
    x, y = _local(frame, point["latitude_deg"], point["longitude_deg"], label, source)
    agl = None
    if "agl_m" in point:
        agl = _number(point["agl_m"], f"{label}.agl_m", source)
        z = 0.0
    else:
        z = _number(point["altitude_m"], f"{label}.altitude_m", source)
    return [float(x) / scale, float(y) / scale, z / scale], agl


def _local_threat(
    frame: GeoFrame, scale: float, threat: Any, field: str, source: str
) -> dict[str, Any]:
    """The geographic threat {latitude_deg, longitude_deg, radius_m, level} as the
    map-unit threat {center, radius, level}."""
    if not isinstance(threat, dict):
        raise ScenarioError(
            "expected a geographic threat {latitude_deg, longitude_deg, radius_m, "
            f"level}}, found {type(threat).__name__}",
            path=source,
            field=field,
        )
    unknown = set(threat) - THREAT_KEYS
    missing = THREAT_KEYS - set(threat)
    if unknown or missing:
        problem = (
            f"unknown field {sorted(unknown, key=str)[0]!r}"
            if unknown
            else f"missing {', '.join(sorted(missing))}"
        )
        raise ScenarioError(
            f"{problem} (a geographic threat is {{latitude_deg, longitude_deg, "
            "radius_m, level}})",
            path=source,
            field=field,
        )
    x, y = _local(frame, threat["latitude_deg"], threat["longitude_deg"], field, source)
    radius = _number(threat["radius_m"], f"{field}.radius_m", source)
    return {
        "center": [float(x) / scale, float(y) / scale],
        "radius": radius / scale,
        "level": threat["level"],
    }


def attach_files(scenario: Scenario, *, base_dir: Path, agl: dict[str, float]) -> Scenario:
    """The scenario with its DEM paths absolute, its zones file read, its zones checked
    about home (those a plan.json stores too, named by their place in it), its `agl_m`
    heights set over its terrain, and its start and goal checked against the zones."""
    source = scenario.source or "<scenario>"
    terrain = scenario.terrain
    if terrain.dem is not None:
        files = tuple(str(_absolute(base_dir, f)) for f in terrain.dem)
        scenario = scenario.model_copy(
            update={"terrain": terrain.model_copy(update={"dem": files})}
        )
    zones = scenario.zones
    home = scenario.frame.geo
    if zones is not None and zones.file is not None and not zones.items:
        path = _absolute(base_dir, zones.file)
        items = read_zones(path, source=source, home=home)
        scenario = scenario.model_copy(update={"zones": ZonesSpec(file=str(path), items=items)})
    elif zones is not None:
        # Zones given inline (as a plan.json stores them): the file's checks, at this door.
        labels = [
            f"zones.items[{k}]" + (f" ({zone.name[:60]!r})" if zone.name else "")
            for k, zone in enumerate(zones.items)
        ]
        check_zones(zones.items, home, labels=labels, path=source)
    if agl:
        scenario = _resolve_agl(scenario, agl)
    _check_ends_in_zones(scenario)
    return scenario


def _absolute(base_dir: Path, name: str) -> Path:
    """`name` made absolute against `base_dir`, its links resolved where they can be; a
    link that loops, or a NUL byte, is left for the reader to refuse by name (fileio)."""
    path = base_dir / name
    try:
        return path.resolve()
    except (OSError, RuntimeError, ValueError):
        return Path(os.path.abspath(path))


def _resolve_agl(scenario: Scenario, agl: dict[str, float]) -> Scenario:
    if scenario.terrain.grid is not None and scenario.terrain.grid.heights is None:
        raise ScenarioError(
            "agl_m with a terrain.grid file is not supported: give altitude_m",
            path=scenario.source or "<scenario>",
            field=next(iter(agl)),
        )
    terrain = Terrain.of(scenario)
    s = scenario.scale
    update: dict[str, Any] = {}
    for label, height in agl.items():
        x, y, _ = getattr(scenario, label)
        ground = float(terrain(x * s, y * s))
        update[label] = (x, y, (ground + height) / s)
    data = {**scenario.model_dump(), **update}
    try:
        resolved = Scenario.model_validate(data)
    except ValidationError as exc:  # the altitude now above the ceiling, say
        message = str(exc.errors()[0]["msg"]).removeprefix("Value error, ")
        raise ScenarioError(
            message, path=scenario.source or "<scenario>", field=next(iter(agl))
        ) from None
    return resolved.model_copy(update={"source": scenario.source})


def _check_ends_in_zones(scenario: Scenario) -> None:
    """A start or goal inside a no-fly zone, or outside an inclusion zone, in its band."""
    if scenario.zones is None or not scenario.zones.items:
        return
    s = scenario.scale
    zones = local_zones(scenario.zones.items, scenario.frame.geo)
    for label in ("start", "goal"):
        point = np.asarray(getattr(scenario, label), dtype=float) * s
        for k, zone in enumerate(zones):
            lo, hi = zone.spec.band_m
            if zone.spec.kind == "threat" or not lo <= point[2] <= hi:
                continue
            clear = float(segment_clearance_m(zone, point, point)[0])
            inside = clear <= 0 if zone.spec.kind == "no_fly" else clear > 0
            if zone.spec.kind == "no_fly" and inside:
                raise ScenarioError(
                    f"the {label} is inside no-fly zone {zone_name(k)} (zones[{k}], "
                    f"{zone.spec.label})",
                    path=scenario.source or "<scenario>",
                    field=label,
                )
            if zone.spec.kind == "inclusion" and clear <= 0 and not inside:
                raise ScenarioError(
                    f"the {label} is outside inclusion zone {zone_name(k)} (zones[{k}], "
                    f"{zone.spec.label})",
                    path=scenario.source or "<scenario>",
                    field=label,
                )

"""Geographic scenario input: start, goal and threats given in latitude and longitude,
turned into the local map units every later stage speaks; and the files a scenario names
beside it (DEM paths made absolute, the zones file read).

A scenario is either all map units (the paper's) or all geographic: mixing the two is
refused, naming the field that broke the rule. `agl_m` heights are resolved over the
scenario's terrain once it is loaded. See docs/geography.md.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from mission_planner.errors import ScenarioError
from mission_planner.geo import GeoFrame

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


def _home(data: dict[str, Any]) -> tuple[GeoFrame, float] | None:
    frame = data.get("frame")
    if not isinstance(frame, dict) or not isinstance(frame.get("home"), dict):
        return None
    home = frame["home"]
    try:
        geo = GeoFrame(
            latitude_deg=float(home["latitude_deg"]),
            longitude_deg=float(home["longitude_deg"]),
            altitude_m=float(home.get("altitude_m", 0.0)),
        )
        scale = float(frame.get("metres_per_unit", 1.0))
    except (KeyError, TypeError, ValueError):
        return None
    if not (-90 <= geo.latitude_deg <= 90 and -180 <= geo.longitude_deg <= 180) or scale <= 0:
        return None
    return geo, scale


def localise(data: dict[str, Any], *, source: str) -> tuple[dict[str, Any], dict[str, float]]:
    """The scenario's raw fields with geographic positions turned into map units
    ([x, y, z] east, north, up of home), and the `agl_m` heights still to resolve
    ({"start": h, ...}). Map-unit scenarios come back unchanged."""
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
        return data, {}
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
    found = _home(data)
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
        point = data[label]
        unknown = set(point) - POSITION_KEYS
        if unknown:
            raise ScenarioError(
                f"unknown field {sorted(unknown)[0]!r} (expected latitude_deg, longitude_deg "
                "and one of altitude_m (above mean sea level) or agl_m (above the terrain))",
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
        lat = _number(point["latitude_deg"], f"{label}.latitude_deg", source)
        lon = _number(point["longitude_deg"], f"{label}.longitude_deg", source)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise ScenarioError(
                f"({lat:g}, {lon:g}) is not a latitude and longitude", path=source, field=label
            )
        x, y, _ = frame.to_local([lat, lon, 0.0])
        if "agl_m" in point:
            agl[label] = _number(point["agl_m"], f"{label}.agl_m", source)
            z = 0.0  # set over the terrain once it is loaded (resolve_agl)
        else:
            z = _number(point["altitude_m"], f"{label}.altitude_m", source)
        out[label] = [float(x) / scale, float(y) / scale, z / scale]
    if isinstance(threats, list):
        converted = []
        for k, threat in enumerate(threats):
            field = f"threats[{k}]"
            unknown = set(threat) - THREAT_KEYS
            missing = THREAT_KEYS - set(threat)
            if unknown or missing:
                problem = (
                    f"unknown field {sorted(unknown)[0]!r}"
                    if unknown
                    else f"missing {', '.join(sorted(missing))}"
                )
                raise ScenarioError(
                    f"{problem} (a geographic threat is {{latitude_deg, longitude_deg, "
                    "radius_m, level}})",
                    path=source,
                    field=field,
                )
            lat = _number(threat["latitude_deg"], f"{field}.latitude_deg", source)
            lon = _number(threat["longitude_deg"], f"{field}.longitude_deg", source)
            radius = _number(threat["radius_m"], f"{field}.radius_m", source)
            x, y, _ = frame.to_local([lat, lon, 0.0])
            converted.append(
                {
                    "center": [float(x) / scale, float(y) / scale],
                    "radius": radius / scale,
                    "level": threat["level"],
                }
            )
        out["threats"] = converted
    return out, agl


def attach_files(scenario: Any, *, base_dir: Path, agl: dict[str, float]) -> Any:
    """The scenario with its DEM paths absolute, its zones file read, its `agl_m`
    heights set over its terrain, and its start and goal checked against the zones."""
    from mission_planner.planning.zones import ZonesSpec, read_zones

    source = scenario.source or "<scenario>"
    terrain = scenario.terrain
    if terrain.dem is not None:
        files = tuple(str((base_dir / f).resolve()) for f in terrain.dem)
        scenario = scenario.model_copy(
            update={"terrain": terrain.model_copy(update={"dem": files})}
        )
    zones = scenario.zones
    if zones is not None and zones.file is not None and not zones.items:
        path = (base_dir / zones.file).resolve()
        items = read_zones(path, source=source)
        scenario = scenario.model_copy(update={"zones": ZonesSpec(file=str(path), items=items)})
    if agl:
        scenario = _resolve_agl(scenario, agl)
    _check_ends_in_zones(scenario)
    return scenario


def _resolve_agl(scenario: Any, agl: dict[str, float]) -> Any:
    from mission_planner.planning.scenario import Scenario
    from mission_planner.planning.terrain import Terrain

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
    except Exception as exc:  # the altitude now above the ceiling, say
        from pydantic import ValidationError

        if isinstance(exc, ValidationError):
            message = str(exc.errors()[0]["msg"]).removeprefix("Value error, ")
            raise ScenarioError(
                message, path=scenario.source or "<scenario>", field=next(iter(agl))
            ) from None
        raise
    return resolved.model_copy(update={"source": scenario.source})


def _check_ends_in_zones(scenario: Any) -> None:
    """A start or goal inside a no-fly zone, or outside an inclusion zone, in its band."""
    import numpy as np

    from mission_planner.planning.zones import local_zones, segment_clearance_m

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
                    f"the {label} is inside no-fly zone {k} ({zone.spec.label})",
                    path=scenario.source or "<scenario>",
                    field=label,
                )
            if zone.spec.kind == "inclusion" and clear <= 0 and not inside:
                raise ScenarioError(
                    f"the {label} is outside inclusion zone {k} ({zone.spec.label})",
                    path=scenario.source or "<scenario>",
                    field=label,
                )

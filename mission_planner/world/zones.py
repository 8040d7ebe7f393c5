"""Airspace zones: polygons and circles from a GeoJSON or KML file, in geographic
coordinates, each a `no_fly` zone (a hard constraint), a `threat` (the paper's cost
term, with a level) or an `inclusion` zone (the flight must stay inside), between an
optional floor and ceiling (metres above mean sea level).

This module reads the file, every value checked for type and range before it is used,
and checks each zone's geometry about home (`check_zones`: near enough, a simple ring,
an area and a width), the same check for the zones a plan.json stores; it turns the
zones into local metres and measures paths against them with shapely for the checks; the
planner's inner loop uses the compiled copy in `_zones_kernel` (tested against shapely).
See docs/geography.md.
"""

from __future__ import annotations

import math
import re
import xml.parsers.expat as expat
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, ValidationError, model_validator

from mission_planner.errors import ScenarioError
from mission_planner.fileio import loads_json, read_bytes_limited
from mission_planner.geo import GeoFrame, latlon_problem, show_number
from mission_planner.geometry import point_segment_distance
from mission_planner.limits import (
    MAX_ALTITUDE_M,
    MAX_KERNEL_VERTICES,
    MAX_KERNEL_ZONE_VERTICES,
    MAX_NESTING,
    MAX_OFFSET_M,
    MAX_THREAT_LEVEL,
    MAX_ZONE_VERTICES,
    MAX_ZONES,
    MAX_ZONES_BYTES,
    MAX_ZONES_VERTICES,
    MIN_ALTITUDE_M,
    MIN_KERNEL_ZONE_VERTICES,
    MIN_ZONE_AREA_M2,
    MIN_ZONE_WIDTH_M,
    StrictModel,
)

Array = NDArray[np.float64]
ZoneKind = Literal["no_fly", "threat", "inclusion"]
KIND_CODE: dict[str, int] = {"no_fly": 0, "threat": 1, "inclusion": 2}
# A circle in the planner's kernel is the polygon of this many sides around it (its
# vertices at R / cos(pi / n)): it contains the circle, so keeping out of it keeps out.
CIRCLE_SIDES = 72
# Eq. (4) charges a threat at these fractions of a segment's length: the scenario's circular
# threats (`planning.cost.threat_term`) and the threat zones (`zone_threat_term`), and the
# compiled copies of both.
THREAT_FRACTIONS = (0.1, 0.3, 0.5, 0.7, 0.9)

Altitude = Annotated[float, Field(ge=MIN_ALTITUDE_M, le=MAX_ALTITUDE_M)]


class _Model(StrictModel):
    """Frozen, no unknown fields, finite numbers that are numbers (mission_planner.limits)."""


class CircleSpec(_Model):
    latitude_deg: Annotated[float, Field(ge=-90, le=90)]
    longitude_deg: Annotated[float, Field(ge=-180, le=180)]
    radius_m: Annotated[float, Field(ge=MIN_ZONE_WIDTH_M / 2, le=MAX_OFFSET_M)]


class ZoneSpec(_Model):
    """One zone: a polygon ([latitude_deg, longitude_deg] vertices, the ring closed
    implicitly, either winding) or a circle, with its kind and altitude band (AMSL, metres).
    Its geometry about home is checked by `check_zones`."""

    name: str = ""
    kind: ZoneKind = "no_fly"
    level: Annotated[float, Field(gt=0, le=MAX_THREAT_LEVEL)] | None = None
    floor_m: Altitude | None = None
    ceiling_m: Altitude | None = None
    polygon: (
        Annotated[tuple[tuple[float, float], ...], Field(max_length=MAX_ZONE_VERTICES)] | None
    ) = None
    circle: CircleSpec | None = None

    @model_validator(mode="after")
    def _consistent(self) -> ZoneSpec:
        if (self.polygon is None) == (self.circle is None):
            raise ValueError("give exactly one of 'polygon' or 'circle'")
        if self.kind == "threat" and self.level is None:
            raise ValueError("a threat zone needs a level (the t_k of eq. (4))")
        if (
            self.floor_m is not None
            and self.ceiling_m is not None
            and self.ceiling_m <= self.floor_m
        ):
            raise ValueError(f"ceiling_m {self.ceiling_m:g} must be above floor_m {self.floor_m:g}")
        if self.polygon is not None:
            if len(self.polygon) < 3:
                raise ValueError("a polygon needs at least 3 vertices")
            ring = np.asarray(self.polygon, dtype=float)
            bad = ~((np.abs(ring[:, 0]) <= 90) & (np.abs(ring[:, 1]) <= 180))
            if bad.any():
                k = int(bad.argmax())
                raise ValueError(f"vertex {k}: {latlon_problem(*self.polygon[k])}")
        return self

    @property
    def label(self) -> str:
        return self.name or self.kind

    @property
    def band_m(self) -> tuple[float, float]:
        lo = -math.inf if self.floor_m is None else self.floor_m
        hi = math.inf if self.ceiling_m is None else self.ceiling_m
        return lo, hi


class ZonesSpec(_Model):
    """`zones:` in a scenario: a file (read and made absolute at load) and its zones."""

    file: str | None = None
    items: Annotated[tuple[ZoneSpec, ...], Field(max_length=MAX_ZONES)] = ()

    @model_validator(mode="after")
    def _bounded(self) -> ZonesSpec:
        vertices = sum(len(zone.polygon or ()) for zone in self.items)
        if vertices > MAX_ZONES_VERTICES:
            raise ValueError(
                f"{vertices} polygon vertices in all: more than the {MAX_ZONES_VERTICES} "
                "the zones may have together"
            )
        return self


# --------------------------------------------------------------------------- reading


def read_zones(
    path: str | Path, *, source: str = "<scenario>", home: GeoFrame | None = None
) -> tuple[ZoneSpec, ...]:
    """The zones of a GeoJSON (.geojson, .json) or KML (.kml) file, each checked about
    `home` (`check_zones`; default: about the first zone). A ScenarioError names the file
    and the feature (its index and name) for anything wrong with it."""
    file = Path(path)
    suffix = file.suffix.lower()
    if suffix not in {".kml", ".geojson", ".json"}:
        raise ScenarioError(
            f"{file}: expected a .geojson, .json or .kml zones file", path=source, field="zones"
        )
    try:
        raw = read_bytes_limited(file, max_bytes=MAX_ZONES_BYTES, what="zones", error=ScenarioError)
    except ScenarioError as exc:
        raise ScenarioError(f"{file}: {exc.problem}", path=source, field="zones") from None
    found = _kml_features(raw, str(file)) if suffix == ".kml" else _geojson_features(raw, str(file))
    if not found:
        raise ScenarioError("no zones (polygons or circles) in the file", path=str(file))
    if len(found) > MAX_ZONES:
        raise ScenarioError(
            f"{len(found)} zones: more than the {MAX_ZONES} a file may hold", path=str(file)
        )
    vertices = sum(len(fields.get("polygon", ())) for _, fields in found)
    if vertices > MAX_ZONES_VERTICES:
        raise ScenarioError(
            f"{vertices} polygon vertices in all: more than the {MAX_ZONES_VERTICES} the "
            "zones may have together",
            path=str(file),
        )
    zones = tuple(_zone(where, fields, str(file)) for where, fields in found)
    labels = [where for where, _ in found]
    if home is None:
        check_zones(zones, _anchor(zones[0]), labels=labels, path=str(file), home_name="zone 0")
    else:
        check_zones(zones, home, labels=labels, path=str(file))
    return zones


def _anchor(zone: ZoneSpec) -> GeoFrame:
    """A frame at a zone's first vertex or centre."""
    if zone.circle is not None:
        return GeoFrame(
            latitude_deg=zone.circle.latitude_deg, longitude_deg=zone.circle.longitude_deg
        )
    lat, lon = (zone.polygon or ((0.0, 0.0),))[0]
    return GeoFrame(latitude_deg=lat, longitude_deg=lon)


def _zone(where: str, fields: dict[str, Any], path: str) -> ZoneSpec:
    try:
        return ZoneSpec.model_validate(fields)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        loc = {"circle.radius_m": "radius_m"}.get(loc, loc)
        message = str(first["msg"]).removeprefix("Value error, ")
        got = first.get("input")
        if loc and isinstance(got, str | int | float) and not isinstance(got, bool):
            message += f" (got {got!r:.40})"
        raise ScenarioError(f"{where}: {loc + ': ' if loc else ''}{message}", path=path) from None


# ------------------------------------------------------------ geometry about home


def check_zones(
    zones: Sequence[ZoneSpec],
    home: GeoFrame,
    *,
    labels: Sequence[str],
    path: str,
    home_name: str = "home (frame.home)",
) -> None:
    """Refuse, naming the zone (`labels[k]`) in `path`, a zone that cannot be used about
    `home`: one reaching beyond MAX_OFFSET_M of it (where the local frame holds: a zone
    far away, on the other side of the Earth or spanning a hemisphere), a ring that is
    not simple in the local frame, or of less than MIN_ZONE_AREA_M2, or narrower than
    MIN_ZONE_WIDTH_M everywhere. A polygon's edges are straight in the local frame, so a
    ring across the antimeridian is read the short way, as a ground station draws it."""
    import shapely

    def refuse(k: int, problem: str) -> ScenarioError:
        return ScenarioError(f"{labels[k]}: {problem}", path=path)

    if len(labels) != len(zones):
        raise ValueError("one label per zone")
    points = [_points(zone) for zone in zones]
    for k, (zone, (lat, lon, reach)) in enumerate(zip(zones, points, strict=True)):
        bad = ~((np.abs(lat) <= 90) & (np.abs(lon) <= 180))  # a ZoneSpec checked them
        if bad.any():
            j = int(bad.argmax())
            raise refuse(k, f"vertex {j}: {latlon_problem(float(lat[j]), float(lon[j]))}")
        # The sphere first: Vincenty (to_local) is not to be trusted near the antipode.
        rough = home.great_circle_m(lat, lon) + reach
        if float(rough.max()) > 1.01 * MAX_OFFSET_M:
            raise refuse(k, _too_far(zone, int(rough.argmax()), float(rough.max()), home_name))
    try:
        local = _to_local(home, points)  # all at once: Vincenty's set-up is per call
    except (ValueError, ArithmeticError) as exc:
        raise ScenarioError(
            f"the zones cannot be placed about {home_name} ({exc})", path=path
        ) from None
    for k, (zone, xy, (_, _, reach)) in enumerate(zip(zones, local, points, strict=True)):
        if not np.all(np.isfinite(xy)):
            raise refuse(k, f"cannot be placed about {home_name} (not finite)")
        distance = np.hypot(xy[:, 0], xy[:, 1]) + reach
        if float(distance.max()) > MAX_OFFSET_M:
            j = int(distance.argmax())
            raise refuse(k, _too_far(zone, j, float(distance.max()), home_name))
        if zone.circle is not None:
            continue  # its radius is within limits (CircleSpec)
        try:
            problem = _ring_problem(xy, zone, home)
        except shapely.errors.ShapelyError as exc:  # GEOS on a ring we did not foresee
            problem = f"its geometry cannot be computed: {str(exc).splitlines()[0][:120]}"
        if problem is not None:
            raise refuse(k, problem)


def _points(zone: ZoneSpec) -> tuple[Array, Array, float]:
    """A zone's vertices (or centre) as latitude and longitude arrays, and how far the
    zone reaches beyond them (a circle's radius)."""
    if zone.circle is not None:
        c = zone.circle
        return np.array([c.latitude_deg]), np.array([c.longitude_deg]), c.radius_m
    ring = np.asarray(zone.polygon, dtype=float).reshape(-1, 2)
    return ring[:, 0], ring[:, 1], 0.0


def _to_local(home: GeoFrame, points: Sequence[tuple[Array, Array, float]]) -> list[Array]:
    """Each zone's points east and north of `home` (metres), projected in one call."""
    if not points:
        return []
    lat = np.concatenate([p[0] for p in points])
    lon = np.concatenate([p[1] for p in points])
    xy = home.to_local(np.column_stack([lat, lon, np.zeros(len(lat))]))[:, :2]
    return np.split(xy, np.cumsum([len(p[0]) for p in points])[:-1])


def _too_far(zone: ZoneSpec, k: int, distance_m: float, home_name: str) -> str:
    if zone.circle is not None:
        c = zone.circle
        what = (
            f"circle at ({c.latitude_deg:.6f}, {c.longitude_deg:.6f}) of radius "
            f"{show_number(c.radius_m)} m reaches"
        )
    else:
        lat, lon = (zone.polygon or ())[k]
        what = f"vertex {k} ({lat:.6f}, {lon:.6f}) is"
    return (
        f"{what} {distance_m / 1000:,.1f} km from {home_name}: a zone must lie within "
        f"{MAX_OFFSET_M / 1000:,.0f} km of home, where the local frame holds"
    )


def _ring_problem(local: Array, zone: ZoneSpec, home: GeoFrame) -> str | None:
    import shapely
    from shapely.validation import explain_validity

    polygon = zone.polygon or ()
    # A ring along +-180 degrees, or up to a pole, is a line or a point about home.
    folds = any(abs(lat) == 90 or abs(lon) == 180 for lat, lon in polygon)
    hint = (
        " (a ring drawn along +-180 degrees of longitude or up to a pole, as RFC 7946 draws "
        "a polar cap, folds up about home: give a polar zone as a ring around the pole)"
        if folds
        else ""
    )
    distinct = len(np.unique(local, axis=0))
    if distinct < 3:
        return f"has only {distinct} distinct vertices about home: a polygon needs 3{hint}"
    shape = shapely.Polygon(local)
    if not shape.is_valid:
        if shapely.make_valid(shape).area == 0:
            return f"has no area: its vertices lie on one line{hint}"
        reason = explain_validity(shape)
        return (
            f"not a simple polygon ({_geographic(reason, home)}): a zone's boundary must not "
            f"cross or touch itself{hint}"
        )
    if shape.area < MIN_ZONE_AREA_M2:
        return (
            f"has an area of {shape.area:.3g} m2, less than the {MIN_ZONE_AREA_M2:g} m2 a zone "
            f"needs{hint}"
        )
    if shape.buffer(-MIN_ZONE_WIDTH_M / 2).is_empty:
        return (
            f"is narrower than {MIN_ZONE_WIDTH_M:g} m everywhere (a sliver of "
            f"{shape.area:.3g} m2): not a zone"
        )
    return None


def _geographic(reason: str, home: GeoFrame) -> str:
    """shapely's reason, its point ("Self-intersection[x y]", local metres) given in
    latitude and longitude."""
    match = re.fullmatch(r"(.*?)\[(\S+) (\S+)\]", reason)
    if match is None:
        return reason
    try:
        lat, lon, _ = home.to_geodetic([float(match[2]), float(match[3]), 0.0])
    except ValueError:
        return reason
    return f"{match[1]} near latitude {lat:.6f}, longitude {lon:.6f}"


# --------------------------------------------------------------------------- GeoJSON


def _found(value: Any) -> str:
    """What a JSON value is, for a message."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"a list of {len(value)}" if value else "an empty list"
    if isinstance(value, str):
        return f"the string {_shown(value)!r}"
    if isinstance(value, int | float):
        return show_number(value)
    return type(value).__name__


def _named(value: Any) -> str:
    """A GeoJSON type, for a message."""
    return repr(_shown(value, 40)) if isinstance(value, str) else _found(value)


def _shown(text: str, limit: int = 60) -> str:
    """A name for a one-line message: control characters replaced, long names cut."""
    clean = "".join(c if c.isprintable() else "?" for c in text[: limit + 1])
    return clean if len(clean) <= limit else clean[: limit - 3] + "..."


def _where(kind: str, index: int, name: Any) -> str:
    return f"{kind} {index}" + (f" ({_shown(name)})" if isinstance(name, str) and name else "")


_PROPERTIES = ("kind", "level", "floor_m", "ceiling_m")


def _properties(props: dict[str, Any], where: str, path: str) -> dict[str, Any]:
    name = props.get("name")
    if name is not None and not isinstance(name, str):
        raise ScenarioError(f"{where}: name: expected a string, found {_found(name)}", path=path)
    out: dict[str, Any] = {"name": name or ""}
    for key in _PROPERTIES:
        if props.get(key) is not None:
            out[key] = props[key]
    unknown = set(props) - {"name", "radius_m", "description", *_PROPERTIES}
    if unknown:
        shown = ", ".join(_shown(str(key), 30) for key in sorted(unknown)[:5])
        raise ScenarioError(
            f"{where}: unknown propert{'ies' if len(unknown) > 1 else 'y'} {shown} "
            "(expected name, kind, level, floor_m, ceiling_m, radius_m)",
            path=path,
        )
    return out


def _geojson_position(value: Any, where: str, path: str) -> tuple[float, float]:
    """(latitude, longitude) of a GeoJSON position [longitude, latitude(, altitude)]."""
    if not isinstance(value, list) or not 2 <= len(value) <= 3:
        raise ScenarioError(
            f"{where}: expected [longitude, latitude] or [longitude, latitude, altitude], "
            f"found {_found(value)}",
            path=path,
        )
    problem = latlon_problem(value[1], value[0])
    if problem is None and len(value) == 3:
        altitude = value[2]  # not used (a zone's band is floor_m and ceiling_m)
        if isinstance(altitude, bool) or not isinstance(altitude, int | float):
            problem = f"altitude: expected a number, found {_found(altitude)}"
    if problem is not None:
        raise ScenarioError(f"{where}: {problem}", path=path)
    return float(value[1]), float(value[0])


def _geojson_ring(value: Any, where: str, path: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list):
        raise ScenarioError(
            f"{where}: expected a ring (a list of [longitude, latitude]), found {_found(value)}",
            path=path,
        )
    if len(value) > MAX_ZONE_VERTICES + 1:  # + 1: the closing vertex
        raise ScenarioError(
            f"{where}: {len(value)} vertices: more than the {MAX_ZONE_VERTICES} a zone may have",
            path=path,
        )
    ring = [_geojson_position(c, f"{where}: vertex {j}", path) for j, c in enumerate(value)]
    return _open(ring, where, path)


def _open(
    ring: list[tuple[float, float]], where: str, path: str
) -> tuple[tuple[float, float], ...]:
    if len(ring) > 1 and ring[0] == ring[-1]:
        ring = ring[:-1]  # GeoJSON and KML close the ring by repeating the first vertex
    if len(ring) < 3:
        raise ScenarioError(f"{where}: {len(ring)} vertices: a polygon needs at least 3", path=path)
    return tuple(ring)


def _geojson_features(raw: bytes, path: str) -> list[tuple[str, dict[str, Any]]]:
    """The zones of a GeoJSON file, each (where it is in the file, its raw fields)."""
    out: list[tuple[str, dict[str, Any]]] = []
    for i, feature in enumerate(_geojson_feature_list(raw, path)):
        _add_feature_zones(out, feature, i, path)
    return out


def _geojson_feature_list(raw: bytes, path: str) -> list[Any]:
    """The features of a GeoJSON FeatureCollection (or the one Feature), at most
    MAX_ZONES of them, not yet checked."""
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"not UTF-8 text (byte {exc.start}: {raw[exc.start : exc.start + 1]!r}): "
            "GeoJSON is UTF-8",
            path=path,
        ) from None
    doc = loads_json(text, source=path, error=ScenarioError, what="GeoJSON")
    if not isinstance(doc, dict):
        raise ScenarioError(f"not GeoJSON: expected an object, found {_found(doc)}", path=path)
    if doc.get("type") == "FeatureCollection":
        features = doc.get("features")
        if not isinstance(features, list):
            raise ScenarioError(
                f"features: expected a list of Features, found {_found(features)}", path=path
            )
    elif doc.get("type") == "Feature":
        features = [doc]
    else:
        raise ScenarioError(
            "not GeoJSON zones: expected a FeatureCollection or a Feature, found type "
            f"{_named(doc.get('type'))}",
            path=path,
        )
    if len(features) > MAX_ZONES:
        raise ScenarioError(
            f"{len(features)} features: more than the {MAX_ZONES} zones a file may hold",
            path=path,
        )
    return features


def _add_feature_zones(
    out: list[tuple[str, dict[str, Any]]], feature: Any, i: int, path: str
) -> None:
    """Feature i's zones added to `out`: a circle for a Point, one zone per polygon."""
    if not isinstance(feature, dict):
        raise ScenarioError(
            f"feature {i}: expected a Feature object, found {_found(feature)}", path=path
        )
    props = feature.get("properties")
    if props is None:
        props = {}
    if not isinstance(props, dict):
        raise ScenarioError(
            f"feature {i}: properties: expected an object (or null), found {_found(props)}",
            path=path,
        )
    where = _where("feature", i, props.get("name"))
    if feature.get("type", "Feature") != "Feature":
        raise ScenarioError(
            f"{where}: type {_named(feature.get('type'))}: expected a Feature", path=path
        )
    fields = _properties(props, where, path)
    geometry = feature.get("geometry")
    if not isinstance(geometry, dict):
        raise ScenarioError(
            f"{where}: geometry: expected a Polygon, MultiPolygon or Point object, "
            f"found {_found(geometry)}",
            path=path,
        )
    gtype, coords = geometry.get("type"), geometry.get("coordinates")
    if gtype == "Point":
        if props.get("radius_m") is None:
            raise ScenarioError(f"{where}: a Point zone needs a radius_m property", path=path)
        lat, lon = _geojson_position(coords, f"{where}: coordinates", path)
        circle = {"latitude_deg": lat, "longitude_deg": lon, "radius_m": props["radius_m"]}
        out.append((where, {**fields, "circle": circle}))
    elif gtype in ("Polygon", "MultiPolygon"):  # (a tuple: gtype may be unhashable)
        _add_polygon_zones(out, where, fields, gtype == "Polygon", coords, path)
    else:
        raise ScenarioError(
            f"{where}: geometry type {_named(gtype)}: expected Polygon, MultiPolygon or "
            "Point (with radius_m)",
            path=path,
        )


def _add_polygon_zones(
    out: list[tuple[str, dict[str, Any]]],
    where: str,
    fields: dict[str, Any],
    single: bool,
    coords: Any,
    path: str,
) -> None:
    """A Polygon's (`single`) or MultiPolygon's `coords` added to `out` as zones with the
    feature's `fields`; a polygon with holes is refused, and so is a file past
    MAX_ZONES zones."""
    polygons = [coords] if single else coords
    if not isinstance(polygons, list):
        raise ScenarioError(
            f"{where}: coordinates: expected a list of polygons, found {_found(coords)}",
            path=path,
        )
    if len(polygons) > MAX_ZONES:
        raise ScenarioError(
            f"{where}: {len(polygons)} polygons: more than the {MAX_ZONES} zones a file may hold",
            path=path,
        )
    for k, rings in enumerate(polygons):
        part = where if single else f"{where} polygon {k}"
        if not isinstance(rings, list) or not rings:
            raise ScenarioError(
                f"{part}: coordinates: expected a list of rings, found {_found(rings)}",
                path=path,
            )
        if len(rings) > 1:
            raise ScenarioError(
                f"{part}: a polygon with holes: give the hole's surroundings as separate zones",
                path=path,
            )
        out.append((part, {**fields, "polygon": _geojson_ring(rings[0], part, path)}))
        if len(out) > MAX_ZONES:
            raise ScenarioError(
                f"{part}: more than the {MAX_ZONES} zones a file may hold", path=path
            )


# ------------------------------------------------------------------------------ KML

# A number as KML writes one (no "nan", "inf" or "1_000", which float() would take).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


class _KmlRefused(Exception):
    """Raised inside the XML parser's handlers; reported with the parser's position."""


@dataclass
class _KmlPolygon:
    outer: str | None = None
    holes: int = 0


@dataclass
class _Placemark:
    name: str | None = None
    data: dict[str, str] = field(default_factory=dict)
    polygons: list[_KmlPolygon] = field(default_factory=list)
    points: list[str] = field(default_factory=list)


class _KmlReader:
    """The Placemarks of a KML document as expat streams it: each one's name, data,
    polygons and points, and nothing else kept (so the memory is the text's)."""

    def __init__(self) -> None:
        self.depth = 0
        self.marks: list[_Placemark] = []
        self.mark: _Placemark | None = None
        self.polygon: _KmlPolygon | None = None
        self.boundary: str | None = None  # "outer" or "inner"
        self.in_point = False
        self.key = ""  # the name of the Data or SimpleData being read
        self.parents: list[str] = []
        self.text: list[str] | None = None  # character data of the element being read
        self.text_depth = 0

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        if self.depth >= MAX_NESTING:
            raise _KmlRefused(f"elements nested deeper than {MAX_NESTING} levels")
        name = _local_name(tag)
        parent = self.parents[-1] if self.parents else ""
        self.depth += 1
        self.parents.append(name)
        if self.text is not None:
            return  # markup inside a name or a value: its text is kept, nothing else
        if name == "Placemark":
            if self.mark is not None:
                raise _KmlRefused("a Placemark inside a Placemark")
            if len(self.marks) >= MAX_ZONES:
                raise _KmlRefused(f"more than {MAX_ZONES} placemarks (zones a file may hold)")
            self.mark = _Placemark()
            self.marks.append(self.mark)
            return
        if self.mark is None:
            return
        if name == "Polygon":
            if self.polygon is not None:
                raise _KmlRefused("a Polygon inside a Polygon")
            if len(self.mark.polygons) >= MAX_ZONES:
                raise _KmlRefused(f"more than {MAX_ZONES} polygons (zones a file may hold)")
            self.polygon = _KmlPolygon()
            self.mark.polygons.append(self.polygon)
        elif name in {"outerBoundaryIs", "innerBoundaryIs"} and self.polygon is not None:
            self.boundary = "outer" if name == "outerBoundaryIs" else "inner"
            self.polygon.holes += self.boundary == "inner"
        elif name == "Point":
            self.in_point = True
        elif name in {"Data", "SimpleData"}:
            self.key = attrs.get("name", "")
        if (
            (name == "name" and parent == "Placemark")
            or name in {"SimpleData", "coordinates"}
            or (name == "value" and parent == "Data")
        ):
            self.text, self.text_depth = [], self.depth

    def characters(self, data: str) -> None:
        if self.text is not None:
            self.text.append(data)

    def end(self, tag: str) -> None:
        name = self.parents.pop()
        if self.text is not None and self.depth == self.text_depth:
            self._read("".join(self.text).strip(), name)
            self.text = None
        self.depth -= 1
        if self.text is not None:
            return
        if name == "Placemark":
            self.mark = None
        elif name == "Polygon":
            self.polygon, self.boundary = None, None
        elif name in {"outerBoundaryIs", "innerBoundaryIs"}:
            self.boundary = None
        elif name == "Point":
            self.in_point = False

    def _read(self, text: str, name: str) -> None:
        mark = self.mark
        assert mark is not None
        if name == "name":
            mark.name = text if mark.name is None else mark.name
        elif name in {"SimpleData", "value"}:
            if self.key in mark.data:
                raise _KmlRefused(f"data {_shown(self.key, 30)!r} given twice")
            mark.data[self.key] = text
        elif self.polygon is not None:  # coordinates
            if self.boundary == "outer":
                if self.polygon.outer is not None:
                    raise _KmlRefused("a Polygon with two outer boundaries")
                self.polygon.outer = text
        elif self.in_point:
            mark.points.append(text)


def _local_name(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _parse_kml(raw: bytes, path: str) -> list[_Placemark]:
    """The placemarks, by expat with every declaration refused: a DOCTYPE is refused as it
    starts, before any entity in it is declared (an entity can expand a billion times or
    read another file), and so would be an entity declaration itself."""
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"not UTF-8 text (byte {exc.start}): a KML zones file is read as UTF-8", path=path
        ) from None
    reader = _KmlReader()
    # UTF-8 whatever the file declares: a declared UTF-16 or UTF-32 would have pyexpat
    # look for a codec it cannot use (ValueError: multi-byte encodings are not supported).
    parser = expat.ParserCreate(encoding="UTF-8", namespace_separator="}")

    def refuse_doctype(*_: Any) -> None:
        raise _KmlRefused(
            "a DOCTYPE declaration: a KML zones file needs none, and the entities it may "
            "declare are refused (they can expand without bound or read other files)"
        )

    def refuse_entity(*_: Any) -> None:
        raise _KmlRefused("an ENTITY declaration: refused in a KML zones file")

    parser.StartDoctypeDeclHandler = refuse_doctype
    parser.EntityDeclHandler = refuse_entity
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartElementHandler = reader.start
    parser.EndElementHandler = reader.end
    parser.CharacterDataHandler = reader.characters
    parser.buffer_text = True
    try:
        parser.Parse(raw, True)
    except expat.ExpatError as exc:
        raise ScenarioError(
            f"line {exc.lineno}, column {exc.offset + 1}: malformed XML: "
            f"{expat.ErrorString(exc.code)}",
            path=path,
        ) from None
    except _KmlRefused as exc:
        raise ScenarioError(
            f"line {parser.CurrentLineNumber}, column {parser.CurrentColumnNumber + 1}: {exc}",
            path=path,
        ) from None
    return reader.marks


def _kml_position(text: str, where: str, path: str) -> tuple[float, float]:
    """(latitude, longitude) of a KML tuple "longitude,latitude[,altitude]"."""
    parts = text.split(",")
    if not 2 <= len(parts) <= 3 or not all(_NUMBER.fullmatch(p) for p in parts):
        raise ScenarioError(
            f"{where}: expected longitude,latitude[,altitude], found {_shown(text, 40)!r}",
            path=path,
        )
    lon, lat = float(parts[0]), float(parts[1])
    problem = latlon_problem(lat, lon)
    if problem is not None:
        raise ScenarioError(f"{where}: {problem}", path=path)
    return lat, lon


def _kml_ring(text: str, where: str, path: str) -> tuple[tuple[float, float], ...]:
    ring = []
    for j, match in enumerate(re.finditer(r"\S+", text)):
        if j > MAX_ZONE_VERTICES:  # the closing vertex allowed for
            raise ScenarioError(
                f"{where}: more than the {MAX_ZONE_VERTICES} vertices a zone may have", path=path
            )
        ring.append(_kml_position(match[0], f"{where}: vertex {j}", path))
    return _open(ring, where, path)


def _kml_features(raw: bytes, path: str) -> list[tuple[str, dict[str, Any]]]:
    out: list[tuple[str, dict[str, Any]]] = []
    for i, mark in enumerate(_parse_kml(raw, path)):
        where = _where("placemark", i, mark.name)
        data = {key: _number_or_text(value) for key, value in mark.data.items()}
        fields = _properties({**data, "name": mark.name or ""}, where, path)
        for k, polygon in enumerate(mark.polygons):
            part = where if len(mark.polygons) == 1 else f"{where} polygon {k}"
            if polygon.holes:
                raise ScenarioError(
                    f"{part}: a polygon with holes: give the hole's surroundings as separate zones",
                    path=path,
                )
            if polygon.outer is None:
                raise ScenarioError(f"{part}: a Polygon without an outer boundary", path=path)
            out.append((part, {**fields, "polygon": _kml_ring(polygon.outer, part, path)}))
            if len(out) > MAX_ZONES:
                raise ScenarioError(
                    f"{part}: more than the {MAX_ZONES} zones a file may hold", path=path
                )
        if mark.polygons or not mark.points:
            continue
        if len(mark.points) > 1:
            raise ScenarioError(
                f"{where}: {len(mark.points)} Points: a placemark is one circle", path=path
            )
        if data.get("radius_m") is None:
            raise ScenarioError(f"{where}: a Point zone needs a radius_m value", path=path)
        lat, lon = _kml_position(mark.points[0], f"{where}: coordinates", path)
        circle = {"latitude_deg": lat, "longitude_deg": lon, "radius_m": data["radius_m"]}
        out.append((where, {**fields, "circle": circle}))
    return out


def _number_or_text(text: str) -> float | str:
    return float(text) if _NUMBER.fullmatch(text) else text


# ------------------------------------------------------------------ local geometry


@dataclass(frozen=True, kw_only=True, eq=False)
class LocalZone:
    """A zone in the local frame: its boundary (V, 2) metres (counter-clockwise, not
    closed), or a circle's centre and radius; and the zone itself."""

    spec: ZoneSpec
    vertices_m: Array
    center_m: Array | None = None
    radius_m: float | None = None

    @cached_property
    def shape(self) -> Any:
        """The exact shapely geometry (a circle is a shapely buffer only for drawing),
        made once and prepared: the checks measure many segments against it."""
        import shapely

        if self.center_m is not None and self.radius_m is not None:
            made = shapely.Point(*self.center_m).buffer(self.radius_m, quad_segs=64)
        else:
            made = shapely.Polygon(self.vertices_m)
        shapely.prepare(made)
        return made

    @cached_property
    def box_m(self) -> Array:
        """(x_min, y_min, x_max, y_max) of the zone, metres."""
        if self.center_m is not None and self.radius_m is not None:
            return np.concatenate([self.center_m - self.radius_m, self.center_m + self.radius_m])
        return np.concatenate([self.vertices_m.min(axis=0), self.vertices_m.max(axis=0)])

    @cached_property
    def edges(self) -> Any:
        """A polygon's boundary edges in an STRtree, made once: a segment's distance to
        the boundary is its distance to the nearest edge, found by the tree, not by
        measuring all of a 10,000-vertex ring."""
        import shapely

        v = self.vertices_m
        return shapely.STRtree(shapely.linestrings(np.stack([v, np.roll(v, -1, axis=0)], axis=1)))

    @cached_property
    def boundary(self) -> Any:
        """The exact geometry's boundary, made once and prepared."""
        import shapely

        made = self.shape.boundary
        shapely.prepare(made)
        return made

    def kernel_vertices_m(self, cap: int = MAX_KERNEL_ZONE_VERTICES) -> Array:
        """The boundary the planner's kernel reads (`kernel_ring`): a circle as the polygon
        around it, a polygon of more than `cap` vertices as one of at most `cap` around it
        (within it, for an inclusion zone), a smaller one as it is."""
        return kernel_ring(self, cap).vertices_m

    def equivalent_radius_m(self) -> float:
        """sqrt(area / pi): a circle's own radius (eq. (4)'s distances generalised)."""
        if self.radius_m is not None:
            return self.radius_m
        return float(math.sqrt(abs(_area(self.vertices_m)) / math.pi))


@dataclass(frozen=True, kw_only=True, eq=False)
class KernelRing:
    """The polygon the planner's kernel reads for a zone, counter-clockwise, not closed:
    it contains a keep-out zone (no_fly, threat) and lies within an inclusion zone, so a
    path the kernel keeps out of it (or in it) is out of (in) the zone. Its boundary lies
    at most `tolerance_m` from the zone's (0: the zone's own vertices). `part` is True
    for an inclusion zone the kernel reads only a part of: one with necks narrower than
    the tolerance (its largest piece), or an outline too fine for the cap (a polygon in
    its largest inscribed circle); the planner keeps inside that part, the checks read
    the exact zone."""

    vertices_m: Array
    tolerance_m: float = 0.0
    part: bool = False


def kernel_ring(zone: LocalZone, cap: int = MAX_KERNEL_ZONE_VERTICES) -> KernelRing:
    """The zone's polygon for the kernel, of at most `cap` (>= 3) vertices.

    A circle: the min(CIRCLE_SIDES, cap)-gon whose sides touch it (vertices at R / cos(pi
    / n)). A polygon of more than `cap` vertices: Douglas-Peucker simplified by d / 2,
    buffered by d (outwards; inwards for an inclusion zone), simplified again by d / 2,
    and checked to cover the zone (to lie within it); every point of it then lies within
    2 d of the zone's boundary. d is the least of a ladder (the zone's diagonal times
    2^-k, k = 0 .. 20: the first that fits from the coarse end, then bisected) that
    brings it to `cap` vertices. Round joins, not mitre: a mitre spike at a sharp corner
    reaches beyond d. Bounded work: a few GEOS calls on one ring of at most
    MAX_ZONE_VERTICES per rung, at most 21 + 5 rungs (the coarse ones on few vertices).
    A keep-out zone no rung brings under the cap (none known) is read as its oriented
    bounding rectangle; an inclusion zone none does, as the regular cap-gon in its
    largest inscribed circle (a `part`)."""
    if zone.center_m is not None and zone.radius_m is not None:
        sides = max(min(CIRCLE_SIDES, cap), 3)
        angles = 2 * np.pi * (np.arange(sides) + 0.5) / sides
        r = zone.radius_m / math.cos(math.pi / sides)
        ring = np.column_stack(
            [zone.center_m[0] + r * np.cos(angles), zone.center_m[1] + r * np.sin(angles)]
        )
        return KernelRing(vertices_m=ring, tolerance_m=r - zone.radius_m)
    if len(zone.vertices_m) <= cap:
        return KernelRing(vertices_m=zone.vertices_m)
    import shapely

    shape = shapely.Polygon(zone.vertices_m)
    inner = zone.spec.kind == "inclusion"
    x0, y0, x1, y1 = shape.bounds
    diagonal = math.hypot(x1 - x0, y1 - y0)

    def rung(k: int) -> tuple[Any, bool]:
        piece, part = _approximation(shape, diagonal * 2.0**-k, inner=inner)
        if piece is None or len(piece.exterior.coords) - 1 > cap:
            return None, part
        return piece, part

    # The finest rung that fits: the first that does from the coarse end (a keep-out
    # zone's rung 0, d = the diagonal, nearly always does; an inclusion zone's collapses
    # there), then bisected towards the fine end, which does not fit (too many vertices).
    coarse, fine = 0, _LADDER
    best = rung(coarse)
    while best[0] is None and coarse < _LADDER - 1:
        coarse += 1
        best = rung(coarse)
    if best[0] is not None:
        while fine - coarse > 1:
            k = (coarse + fine) // 2
            got = rung(k)
            if got[0] is not None:
                coarse, best = k, got
            else:
                fine = k
        piece, part = best
        ring = np.asarray(piece.exterior.coords)[:-1]
        ring = ring[::-1] if _area(ring) < 0 else ring
        return KernelRing(
            vertices_m=np.ascontiguousarray(ring),
            tolerance_m=2.0 * diagonal * 2.0**-coarse,
            part=part,
        )
    if inner:
        # No rung: an outline too intricate for the cap inside it (spikes narrower than
        # the rungs that fit). The regular cap-gon inscribed in its largest inscribed
        # circle lies within it, and never collapses (a zone is 1 m wide somewhere).
        radius_line = shapely.maximum_inscribed_circle(shape, diagonal * 1e-4)
        centre = np.asarray(radius_line.coords[0])
        rho = float(radius_line.length) * 0.999
        angles = 2 * np.pi * np.arange(cap) / cap
        ring = centre + rho * np.column_stack([np.cos(angles), np.sin(angles)])
        excess = float(shapely.hausdorff_distance(shapely.Polygon(ring), shape, densify=0.01))
        return KernelRing(vertices_m=np.ascontiguousarray(ring), tolerance_m=excess, part=True)
    box = shapely.oriented_envelope(shape)  # contains it; reached by no ring we know of
    ring = np.asarray(box.exterior.coords)[:-1]
    ring = ring[::-1] if _area(ring) < 0 else ring
    excess = float(shapely.hausdorff_distance(box, shape, densify=0.01))
    return KernelRing(vertices_m=np.ascontiguousarray(ring), tolerance_m=excess)


# The rungs of `kernel_ring`'s ladder: d = the zone's diagonal times 2^-k, k < _LADDER.
_LADDER = 21


def _approximation(shape: Any, d: float, *, inner: bool) -> tuple[Any, bool]:
    """The simplified, buffered and simplified polygon of `kernel_ring` at d, or None when
    it does not cover (lie within) `shape` or collapses; and whether it is the largest
    part of several (an inclusion zone's necks narrower than 2 d)."""
    import shapely

    rough = shapely.simplify(shape, d / 2, preserve_topology=True)
    grown = rough.buffer(-d if inner else d, quad_segs=2)
    if grown.is_empty:
        return None, False
    simple = shapely.simplify(grown, d / 2, preserve_topology=True)
    pieces = [
        g
        for g in getattr(simple, "geoms", [simple])
        if isinstance(g, shapely.Polygon) and not g.is_empty
    ]
    if not pieces:
        return None, False
    piece = shapely.Polygon(max(pieces, key=lambda g: g.area).exterior)  # holes filled
    if not piece.is_valid:
        return None, False
    fits = shape.covers(piece) if inner else piece.covers(shape)
    return (piece if fits else None), len(pieces) > 1


def _area(v: Array) -> float:
    x, y = v[:, 0], v[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def local_zones(zones: Sequence[ZoneSpec], frame: GeoFrame) -> tuple[LocalZone, ...]:
    out = []
    for zone, xy in zip(zones, _to_local(frame, [_points(z) for z in zones]), strict=True):
        if zone.circle is not None:
            out.append(
                LocalZone(
                    spec=zone,
                    vertices_m=np.zeros((0, 2)),
                    center_m=np.asarray(xy[0], dtype=float),
                    radius_m=zone.circle.radius_m,
                )
            )
            continue
        v = xy[::-1] if _area(xy) < 0 else xy
        out.append(LocalZone(spec=zone, vertices_m=np.ascontiguousarray(v)))
    return tuple(out)


def segment_clearance_m(zone: LocalZone, a: ArrayLike, b: ArrayLike) -> Array:
    """Signed horizontal clearance of segments a[i]-b[i] (metres) from a zone, as the
    planner and the checks both define it. Keep-out zones (no_fly, threat): the distance
    to the zone when the segment stays outside, else minus the length of it inside (minus
    nothing, 0, for a point inside). Inclusion zones: the distance to the boundary when
    the segment stays inside, else minus the length outside. The zone's altitude band is
    not looked at here (`in_band`)."""
    import shapely

    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    lines = shapely.linestrings(np.stack([a[:, :2], b[:, :2]], axis=1))
    same = np.hypot(*(b[:, :2] - a[:, :2]).T) == 0
    if same.any():
        lines[same] = shapely.points(a[same, :2])
    if zone.center_m is not None and zone.radius_m is not None:
        return _circle_clearance(zone, a, b)
    shape = zone.shape
    which, nearest = zone.edges.query_nearest(lines, return_distance=True, all_matches=False)
    distance = np.empty(len(lines))
    distance[which[0]] = nearest
    length = np.hypot(*(b[:, :2] - a[:, :2]).T)
    # The overlay (GEOS intersection, the costly part) only for the segments that meet
    # the zone (keep-out) or leave it (inclusion): the others' answer is the distance.
    if zone.spec.kind == "inclusion":
        out_any = ~shapely.contains(shape, lines)  # within, the prepared side first
        inside_len = np.zeros(len(lines))
        inside_len[out_any] = shapely.length(shapely.intersection(lines[out_any], shape))
        outside_len = np.maximum(length - inside_len, 0.0)
        return np.where(out_any & (outside_len > 0), -outside_len, np.where(out_any, 0.0, distance))
    meets = shapely.intersects(shape, lines)
    touches_in = np.zeros(len(lines), dtype=bool)
    inside_len = np.zeros(len(lines))
    inside = shapely.intersection(lines[meets], shape)
    inside_len[meets] = shapely.length(inside)
    touches_in[meets] = ~shapely.is_empty(inside)
    return np.where(touches_in, -inside_len, distance)


def _circle_clearance(zone: LocalZone, a: Array, b: Array) -> Array:
    assert zone.center_m is not None and zone.radius_m is not None
    c, r = zone.center_m, zone.radius_m
    reach = point_segment_distance(c[None, :], a[:, :2], b[:, :2])[0]
    # length of each segment inside the circle (chord of the line through it)
    d = b[:, :2] - a[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    safe = np.maximum(length, 1e-12)
    u = d / safe[:, None]
    t = np.einsum("ij,ij->i", c[None, :] - a[:, :2], u)
    foot = np.hypot(*(a[:, :2] + t[:, None] * u - c[None, :]).T)
    half = np.sqrt(np.maximum(r * r - foot * foot, 0.0))
    lo = np.clip(t - half, 0.0, length)
    hi = np.clip(t + half, 0.0, length)
    chord = np.where(foot < r, hi - lo, 0.0)
    if zone.spec.kind == "inclusion":
        far = np.maximum(
            np.hypot(*(a[:, :2] - c).T), np.hypot(*(b[:, :2] - c).T)
        )  # the farthest point of a segment is an end
        outside = length - chord
        return np.where(far > r, -np.maximum(outside, 0.0), r - far)
    return np.where(reach <= r, -chord, reach - r)


def in_band(zone: ZoneSpec, z_a: ArrayLike, z_b: ArrayLike) -> NDArray[np.bool_]:
    """Segments whose altitude range meets the zone's band (floor to ceiling)."""
    lo, hi = zone.band_m
    za, zb = np.asarray(z_a, dtype=float), np.asarray(z_b, dtype=float)
    return np.asarray((np.maximum(za, zb) >= lo) & (np.minimum(za, zb) <= hi))


# ----------------------------------------------------------------- kernel packing


@dataclass(frozen=True, kw_only=True, eq=False)
class ZoneArrays:
    """The zones packed for `_zones_kernel`: vertices (V, 2) with each zone's first index
    in `starts` (Z + 1,), and per zone its kind code, level, band and equivalent radius."""

    vertices_m: Array
    starts: NDArray[np.int64]
    kinds: NDArray[np.int64]
    levels: Array
    floors_m: Array
    ceilings_m: Array
    equivalent_radii_m: Array

    @classmethod
    def of(cls, zones: Sequence[LocalZone]) -> ZoneArrays:
        rings = [z.kernel_vertices_m(kernel_cap(len(zones))) for z in zones]
        counts = [len(r) for r in rings]
        big = 1e12  # the kernel's stand-in for an open band
        return cls(
            vertices_m=np.ascontiguousarray(
                np.concatenate(rings) if rings else np.zeros((0, 2)), dtype=float
            ),
            starts=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            kinds=np.array([KIND_CODE[z.spec.kind] for z in zones], dtype=np.int64),
            levels=np.array([z.spec.level or 0.0 for z in zones], dtype=float),
            floors_m=np.array([max(z.spec.band_m[0], -big) for z in zones], dtype=float),
            ceilings_m=np.array([min(z.spec.band_m[1], big) for z in zones], dtype=float),
            equivalent_radii_m=np.array([z.equivalent_radius_m() for z in zones], dtype=float),
        )


def kernel_cap(n_zones: int) -> int:
    """The vertices each of `n_zones` zones may have in the kernel: MAX_KERNEL_ZONE_VERTICES,
    fewer when the zones would pass MAX_KERNEL_VERTICES together (never below
    MIN_KERNEL_ZONE_VERTICES: 1,000 zones, the most a file holds, get 8)."""
    share = MAX_KERNEL_VERTICES // max(n_zones, 1)
    return max(MIN_KERNEL_ZONE_VERTICES, min(MAX_KERNEL_ZONE_VERTICES, share))


def zone_threat_term(
    legs_m: Sequence[ArrayLike], zone: LocalZone, *, metres_per_unit: float
) -> float:
    """Eq. (4) for a threat zone, summed over straight legs (2, 3) in metres, map units.

    A leg is charged when it meets the zone (clearance <= 0); the charge is L / 5 * t *
    sum of 1 / d^4 over the points at 0.1, 0.3, ..., 0.9 of it, with d = R_eq + the
    point's signed distance to the boundary (negative inside), R_eq = sqrt(area / pi).
    For a circle d is the distance to the centre: eq. (4) exactly."""
    import shapely

    if zone.spec.kind != "threat" or zone.spec.level is None:
        return 0.0
    inv_s = 1.0 / metres_per_unit
    req = zone.equivalent_radius_m()
    shape = zone.shape
    total = 0.0
    for leg in legs_m:
        q = np.asarray(leg, dtype=float).reshape(-1, 3)
        a, b = q[0], q[-1]
        if not in_band(zone.spec, a[2], b[2]) or segment_clearance_m(zone, a, b)[0] > 0:
            continue
        f = np.asarray(THREAT_FRACTIONS)[:, None]
        pts = a[None, :2] + f * (b[None, :2] - a[None, :2])
        if zone.center_m is not None:
            signed = np.hypot(*(pts - zone.center_m).T) - req
        else:
            geoms = shapely.points(pts)
            signed = shapely.distance(geoms, shape.boundary)
            signed = np.where(shapely.contains(shape, geoms), -signed, signed)
        d = (req + signed) * inv_s
        d2 = np.maximum(d * d, 1e-12)
        length_u = float(np.linalg.norm(b - a)) * inv_s
        total += length_u / 5.0 * zone.spec.level * float(np.sum(1.0 / (d2 * d2)))
    return total


def scenario_zones(scenario: Any) -> tuple[LocalZone, ...]:
    """The scenario's zones in its local frame (none without a `zones:` section)."""
    if scenario.zones is None or not scenario.zones.items:
        return ()
    if _LAST_ZONES and _LAST_ZONES[0][0] is scenario:
        return _LAST_ZONES[0][1]
    zones = local_zones(scenario.zones.items, scenario.frame.geo)
    _LAST_ZONES[:] = [(scenario, zones)]
    return zones


# The last scenario's zones (a Scenario is frozen): the stages after the planner ask for
# them per candidate loiter, climb-out and line home, and 1,000 zones take a third of a
# second to place, their shapely shapes made and prepared once in each LocalZone.
_LAST_ZONES: list[tuple[Any, tuple[LocalZone, ...]]] = []


def kernel_args(scenario: Any) -> tuple[Any, ...] | None:
    """The arguments of `_zones_kernel.zones_population` after the points, or None when
    the scenario has no zones."""
    zones = scenario_zones(scenario)
    if not zones:
        return None
    packed = ZoneArrays.of(zones)
    v = scenario.vehicle
    return (
        float(scenario.scale),
        float(v.threat_margin_m),
        float(v.turn_radius_min_m),
        packed.vertices_m,
        packed.starts,
        packed.kinds,
        packed.levels,
        packed.floors_m,
        packed.ceilings_m,
        packed.equivalent_radii_m,
    )

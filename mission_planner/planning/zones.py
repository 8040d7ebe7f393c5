"""Airspace zones: polygons and circles from a GeoJSON or KML file, in geographic
coordinates, each a `no_fly` zone (a hard constraint), a `threat` (the paper's cost
term, with a level) or an `inclusion` zone (the flight must stay inside), between an
optional floor and ceiling (metres above mean sea level).

This module reads and validates the file (shapely checks each polygon), turns the zones
into local metres and measures paths against them with shapely for the checks; the
planner's inner loop uses the compiled copy in `_zones_kernel` (tested against shapely).
See docs/geography.md.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from mission_planner.errors import ScenarioError
from mission_planner.fileio import read_bytes_limited
from mission_planner.geo import GeoFrame

Array = NDArray[np.float64]
ZoneKind = Literal["no_fly", "threat", "inclusion"]
KIND_CODE: dict[str, int] = {"no_fly": 0, "threat": 1, "inclusion": 2}
# A circle in the planner's kernel is the polygon of this many sides around it (its
# vertices at R / cos(pi / n)): it contains the circle, so keeping out of it keeps out.
CIRCLE_SIDES = 72
MAX_ZONES_BYTES = 16 * 1024 * 1024


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CircleSpec(_Model):
    latitude_deg: Annotated[float, Field(ge=-90, le=90)]
    longitude_deg: Annotated[float, Field(ge=-180, le=180)]
    radius_m: Annotated[float, Field(gt=0)]


class ZoneSpec(_Model):
    """One zone: a polygon ([latitude_deg, longitude_deg] vertices, the ring closed
    implicitly) or a circle, with its kind and altitude band (AMSL, metres)."""

    name: str = ""
    kind: ZoneKind = "no_fly"
    level: Annotated[float, Field(gt=0)] | None = None
    floor_m: float | None = None
    ceiling_m: float | None = None
    polygon: tuple[tuple[float, float], ...] | None = None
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
            for lat, lon in self.polygon:
                if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                    raise ValueError(f"vertex ({lat:g}, {lon:g}) is not a latitude, longitude")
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
    items: tuple[ZoneSpec, ...] = ()


# --------------------------------------------------------------------------- reading


def read_zones(path: str | Path, *, source: str = "<scenario>") -> tuple[ZoneSpec, ...]:
    """The zones of a GeoJSON (.geojson, .json) or KML (.kml) file; a ScenarioError
    names the file and the feature for anything wrong (a self-intersecting polygon too)."""
    file = Path(path)
    try:
        raw = read_bytes_limited(file, max_bytes=MAX_ZONES_BYTES, what="zones", error=ScenarioError)
    except ScenarioError as exc:
        raise ScenarioError(f"{file}: {exc.problem}", path=source, field="zones") from None
    if file.suffix.lower() == ".kml":
        raw_zones = _kml_features(raw, str(file))
    elif file.suffix.lower() in {".geojson", ".json"}:
        raw_zones = _geojson_features(raw, str(file))
    else:
        raise ScenarioError(
            f"{file}: expected a .geojson, .json or .kml zones file", path=source, field="zones"
        )
    zones = []
    for where, fields in raw_zones:
        try:
            zone = ZoneSpec.model_validate(fields)
        except ValidationError as exc:
            first = exc.errors()[0]
            loc = ".".join(str(p) for p in first["loc"])
            message = str(first["msg"]).removeprefix("Value error, ")
            raise ScenarioError(
                f"{where}: {loc + ': ' if loc else ''}{message}", path=str(file)
            ) from None
        _check_polygon(zone, where, str(file))
        zones.append(zone)
    if not zones:
        raise ScenarioError("no zones (polygons or circles) in the file", path=str(file))
    return tuple(zones)


def _check_polygon(zone: ZoneSpec, where: str, path: str) -> None:
    from shapely import Polygon
    from shapely.validation import explain_validity

    if zone.polygon is None:
        return
    shape = Polygon([(lon, lat) for lat, lon in zone.polygon])
    if not shape.is_valid:
        raise ScenarioError(
            f"{where}: not a simple polygon ({explain_validity(shape)}): a zone's boundary "
            "must not cross itself",
            path=path,
        )


_PROPERTIES = ("kind", "level", "floor_m", "ceiling_m")


def _properties(props: dict[str, Any], where: str, path: str) -> dict[str, Any]:
    out: dict[str, Any] = {"name": str(props.get("name", "") or "")}
    for key in _PROPERTIES:
        if props.get(key) is not None:
            out[key] = props[key]
    unknown = set(props) - {"name", "radius_m", "description", *_PROPERTIES}
    if unknown:
        raise ScenarioError(
            f"{where}: unknown propert{'ies' if len(unknown) > 1 else 'y'} "
            f"{', '.join(sorted(unknown))} (expected name, kind, level, floor_m, ceiling_m, "
            "radius_m)",
            path=path,
        )
    return out


def _ring(coords: Any, where: str, path: str) -> tuple[tuple[float, float], ...]:
    try:
        ring = [(float(c[1]), float(c[0])) for c in coords]  # [lon, lat(, alt)] -> (lat, lon)
    except (TypeError, ValueError, IndexError):
        raise ScenarioError(
            f"{where}: coordinates must be [longitude, latitude]", path=path
        ) from None
    if len(ring) > 1 and ring[0] == ring[-1]:
        ring = ring[:-1]  # GeoJSON and KML close the ring by repeating the first vertex
    return tuple(ring)


def _geojson_features(raw: bytes, path: str) -> list[tuple[str, dict[str, Any]]]:
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"not GeoJSON: {exc}", path=path) from None
    if not isinstance(doc, dict):
        raise ScenarioError("not GeoJSON: expected an object", path=path)
    if doc.get("type") == "FeatureCollection":
        features = doc.get("features")
    elif doc.get("type") == "Feature":
        features = [doc]
    else:
        raise ScenarioError(
            "not GeoJSON zones: expected a FeatureCollection or a Feature", path=path
        )
    if not isinstance(features, list):
        raise ScenarioError("features: expected a list", path=path)
    out: list[tuple[str, dict[str, Any]]] = []
    for i, feature in enumerate(features):
        if not isinstance(feature, dict) or not isinstance(feature.get("geometry"), dict):
            raise ScenarioError(f"feature {i}: expected a Feature with a geometry", path=path)
        props = feature.get("properties") or {}
        name = props.get("name")
        where = f"feature {i}" + (f" ({name})" if name else "")
        fields = _properties(props, where, path)
        geometry = feature["geometry"]
        gtype, coords = geometry.get("type"), geometry.get("coordinates")
        if gtype == "Polygon":
            polygons = [coords]
        elif gtype == "MultiPolygon":
            polygons = coords if isinstance(coords, list) else []
        elif gtype == "Point":
            if props.get("radius_m") is None:
                raise ScenarioError(f"{where}: a Point zone needs a radius_m property", path=path)
            try:
                lon, lat = float(coords[0]), float(coords[1])
            except (TypeError, ValueError, IndexError):
                raise ScenarioError(
                    f"{where}: coordinates must be [longitude, latitude]", path=path
                ) from None
            circle = {"latitude_deg": lat, "longitude_deg": lon, "radius_m": props["radius_m"]}
            out.append((where, {**fields, "circle": circle}))
            continue
        else:
            raise ScenarioError(
                f"{where}: geometry {gtype!r}: expected Polygon, MultiPolygon or Point "
                "(with radius_m)",
                path=path,
            )
        for k, rings in enumerate(polygons):
            part = where if len(polygons) == 1 else f"{where} polygon {k}"
            if not isinstance(rings, list) or not rings:
                raise ScenarioError(f"{part}: expected a list of rings", path=path)
            if len(rings) > 1:
                raise ScenarioError(
                    f"{part}: a polygon with holes: give the hole's surroundings as separate zones",
                    path=path,
                )
            out.append((part, {**fields, "polygon": _ring(rings[0], part, path)}))
    return out


def _local_name(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _kml_features(raw: bytes, path: str) -> list[tuple[str, dict[str, Any]]]:
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise ScenarioError(f"not KML: {exc}", path=path) from None
    out: list[tuple[str, dict[str, Any]]] = []
    placemarks = [e for e in root.iter() if _local_name(e.tag) == "Placemark"]
    for i, mark in enumerate(placemarks):
        name = ""
        props: dict[str, Any] = {}
        for child in mark.iter():
            tag = _local_name(child.tag)
            if tag == "name" and not name:
                name = (child.text or "").strip()
            elif tag in {"Data", "SimpleData"}:
                key = child.get("name", "")
                value = child.text if tag == "SimpleData" else None
                if tag == "Data":
                    for v in child:
                        if _local_name(v.tag) == "value":
                            value = v.text
                props[key] = _number_or_text((value or "").strip())
        where = f"placemark {i}" + (f" ({name})" if name else "")
        fields = _properties({**props, "name": name}, where, path)
        polygons = [e for e in mark.iter() if _local_name(e.tag) == "Polygon"]
        points = [e for e in mark.iter() if _local_name(e.tag) == "Point"]
        for k, polygon in enumerate(polygons):
            part = where if len(polygons) == 1 else f"{where} polygon {k}"
            if any(_local_name(e.tag) == "innerBoundaryIs" for e in polygon):
                raise ScenarioError(f"{part}: a polygon with holes is not supported", path=path)
            text = next(
                (e.text for e in polygon.iter() if _local_name(e.tag) == "coordinates"), None
            )
            coords = [c.split(",") for c in (text or "").split()]
            out.append((part, {**fields, "polygon": _ring(coords, part, path)}))
        if not polygons and points:
            text = next(
                (e.text for e in points[0].iter() if _local_name(e.tag) == "coordinates"), None
            )
            if props.get("radius_m") is None:
                raise ScenarioError(f"{where}: a Point zone needs a radius_m value", path=path)
            try:
                lon, lat = (float(v) for v in (text or "").strip().split(",")[:2])
            except ValueError:
                raise ScenarioError(
                    f"{where}: coordinates must be longitude,latitude", path=path
                ) from None
            circle = {"latitude_deg": lat, "longitude_deg": lon, "radius_m": props["radius_m"]}
            out.append((where, {**fields, "circle": circle}))
    return out


def _number_or_text(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


# ------------------------------------------------------------------ local geometry


@dataclass(frozen=True, kw_only=True, eq=False)
class LocalZone:
    """A zone in the local frame: its boundary (V, 2) metres (counter-clockwise, not
    closed), or a circle's centre and radius; and the zone itself."""

    spec: ZoneSpec
    vertices_m: Array
    center_m: Array | None = None
    radius_m: float | None = None

    @property
    def shape(self) -> Any:
        """The exact shapely geometry (a circle is a shapely buffer only for drawing)."""
        from shapely import Point, Polygon

        if self.center_m is not None and self.radius_m is not None:
            return Point(*self.center_m).buffer(self.radius_m, quad_segs=64)
        return Polygon(self.vertices_m)

    def kernel_vertices_m(self) -> Array:
        """The boundary the planner's kernel reads: a circle as the polygon around it."""
        if self.center_m is None or self.radius_m is None:
            return self.vertices_m
        angles = 2 * np.pi * (np.arange(CIRCLE_SIDES) + 0.5) / CIRCLE_SIDES
        r = self.radius_m / math.cos(math.pi / CIRCLE_SIDES)
        return np.column_stack(
            [self.center_m[0] + r * np.cos(angles), self.center_m[1] + r * np.sin(angles)]
        )

    def equivalent_radius_m(self) -> float:
        """sqrt(area / pi): a circle's own radius (eq. (4)'s distances generalised)."""
        if self.radius_m is not None:
            return self.radius_m
        return float(math.sqrt(abs(_area(self.vertices_m)) / math.pi))


def _area(v: Array) -> float:
    x, y = v[:, 0], v[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def local_zones(zones: Sequence[ZoneSpec], frame: GeoFrame) -> tuple[LocalZone, ...]:
    out = []
    for zone in zones:
        if zone.circle is not None:
            c = zone.circle
            centre = frame.to_local([c.latitude_deg, c.longitude_deg, 0.0])[:2]
            out.append(
                LocalZone(
                    spec=zone,
                    vertices_m=np.zeros((0, 2)),
                    center_m=np.asarray(centre, dtype=float),
                    radius_m=c.radius_m,
                )
            )
            continue
        assert zone.polygon is not None
        geo = np.array([[lat, lon, 0.0] for lat, lon in zone.polygon])
        v = frame.to_local(geo)[:, :2]
        if _area(v) < 0:
            v = v[::-1]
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
    boundary = shape.boundary
    distance = shapely.distance(lines, boundary)
    inside = shapely.intersection(lines, shape)
    inside_len = shapely.length(inside)
    touches_in = shapely.intersects(lines, shape) & ~shapely.is_empty(inside)
    length = np.hypot(*(b[:, :2] - a[:, :2]).T)
    if zone.spec.kind == "inclusion":
        outside_len = np.maximum(length - inside_len, 0.0)
        out_any = ~shapely.within(lines, shape)
        return np.where(out_any & (outside_len > 0), -outside_len, np.where(out_any, 0.0, distance))
    return np.where(touches_in, -inside_len, distance)


def _circle_clearance(zone: LocalZone, a: Array, b: Array) -> Array:
    from mission_planner.path.geometry import point_segment_distance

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
        rings = [z.kernel_vertices_m() for z in zones]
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


def zone_threat_term(
    legs_m: Sequence[ArrayLike], zone: LocalZone, *, metres_per_unit: float
) -> float:
    """Eq. (4) for a threat zone, summed over straight legs (2, 3) in metres, map units.

    A leg is charged when it meets the zone (clearance <= 0); the charge is L / 5 * t *
    sum of 1 / d^4 over the points at 0.1, 0.3, ..., 0.9 of it, with d = R_eq + the
    point's signed distance to the boundary (negative inside), R_eq = sqrt(area / pi).
    For a circle d is the distance to the centre: eq. (4) exactly."""
    import shapely

    from mission_planner.planning._kernels import THREAT_FRACTIONS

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
    return local_zones(scenario.zones.items, scenario.frame.geo)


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

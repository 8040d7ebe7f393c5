"""A plan as GIS layers, KML (Google Earth) or GeoJSON (QGIS): the planned waypoints and
polyline, the smoothed path, the threats and zones, home, and the flown track when a
validation flight left one (flight.csv). Coordinates are WGS-84 longitude, latitude and
altitude above mean sea level (KML `absolute`; GeoJSON's optional third coordinate).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from mission_planner.errors import MissionFileError
from mission_planner.fileio import read_text_limited, write_bytes_atomic
from mission_planner.limits import MAX_FLIGHT_CSV_BYTES
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.world.scenario import threat_name

Array = NDArray[np.float64]
GisFormat = Literal["kml", "geojson"]
CIRCLE_VERTICES = 72
KML_NS = "http://www.opengis.net/kml/2.2"


@dataclass(frozen=True, kw_only=True)
class Layer:
    """One feature: a name, a geometry (Point, LineString or Polygon) in [lon, lat, alt]
    coordinates, its properties, and a KML colour (aabbggrr)."""

    name: str
    geometry: Literal["Point", "LineString", "Polygon"]
    coordinates: list[list[float]]
    properties: dict[str, Any] = field(default_factory=dict)
    colour: str = "ff000000"


def _geo(plan: PlanDocument, enu: Array) -> list[list[float]]:
    geo = plan.scenario_spec.frame.geo.to_geodetic(enu)
    return [[float(lon), float(lat), round(float(alt), 2)] for lat, lon, alt in geo]


def _circle(plan: PlanDocument, cx: float, cy: float, r: float) -> list[list[float]]:
    t = np.linspace(0.0, 2 * math.pi, CIRCLE_VERTICES + 1)
    ring = np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t), np.zeros(len(t))])
    return [c[:2] for c in _geo(plan, ring)]


def read_flown_track(path: Path) -> Array | None:
    """latitude, longitude, altitude rows of a validation flight's flight.csv (None when
    there is none). Read through the input door: a FIFO, a device, a directory or a link
    that dangles in its place, a file beyond MAX_FLIGHT_CSV_BYTES, text that is not UTF-8
    or rows that are not numbers are refused by name (exit 2)."""
    if not os.path.lexists(path):
        return None
    text = read_text_limited(path, max_bytes=MAX_FLIGHT_CSV_BYTES, what="flight.csv")
    reader = csv.DictReader(io.StringIO(text, newline=""))
    missing = [c for c in _TRACK_COLUMNS if c not in (reader.fieldnames or ())]
    if missing:
        raise MissionFileError(
            f"header lacks column(s) {', '.join(missing)}: not a flight.csv of uavplan validate",
            path=str(path),
        )
    rows = []
    for number, row in enumerate(reader, start=2):
        try:
            point = tuple(float(row[c]) for c in _TRACK_COLUMNS)
        except (TypeError, ValueError):  # a short row leaves None, a bad cell is no number
            raise MissionFileError(
                f"expected numbers in columns {', '.join(_TRACK_COLUMNS)}",
                path=str(path),
                field=f"line {number}",
            ) from None
        if not all(math.isfinite(v) for v in point):
            raise MissionFileError(
                "expected finite numbers", path=str(path), field=f"line {number}"
            )
        rows.append(point)
    return np.asarray(rows, dtype=float).reshape(-1, 3) if rows else None


_TRACK_COLUMNS = ("latitude_deg", "longitude_deg", "altitude_m")


def layers(plan: PlanDocument, *, flown_geo: Array | None = None) -> list[Layer]:
    """Every layer of a plan, in drawing order."""
    from mission_planner.world.terrain import dem_of

    scenario = plan.scenario_spec
    home = scenario.frame.home
    out = [
        Layer(
            name="home",
            geometry="Point",
            coordinates=[[home.longitude_deg, home.latitude_deg, home.altitude_m]],
            properties={"role": "home"},
        ),
        *_threat_layers(plan),
        *_zone_layers(plan),
        *_route_layers(plan),
    ]
    if flown_geo is not None and len(flown_geo):
        out.append(
            Layer(
                name="flown track",
                geometry="LineString",
                coordinates=[
                    [float(lo), float(la), round(float(al), 2)] for la, lo, al in flown_geo
                ],
                properties={"role": "flown"},
                colour="ff008cff",
            )
        )
    dem = dem_of(scenario)
    if dem is not None:
        out[0].properties["terrain"] = f"DEM {dem.describe()}"
    return out


def _threat_layers(plan: PlanDocument) -> list[Layer]:
    """The scenario's circular threats, each a polygon."""
    s = plan.scenario_spec.scale
    return [
        Layer(
            name=f"threat {threat_name(threat_index)}",
            geometry="Polygon",
            coordinates=_circle(plan, t.center[0] * s, t.center[1] * s, t.radius * s),
            properties={"role": "threat", "level": t.level, "radius_m": t.radius * s},
            colour="800000ff",
        )
        for threat_index, t in enumerate(plan.scenario_spec.threats)
    ]


def _zone_layers(plan: PlanDocument) -> list[Layer]:
    """The scenario's zones (no-fly, threat, inclusion), each a polygon coloured by kind."""
    from mission_planner.world.zones import scenario_zones

    out = []
    for zone_index, zone in enumerate(scenario_zones(plan.scenario_spec)):
        spec = zone.spec
        if zone.center_m is not None and zone.radius_m is not None:
            ring = _circle(plan, float(zone.center_m[0]), float(zone.center_m[1]), zone.radius_m)
        else:
            assert spec.polygon is not None
            ring = [[lon, lat] for lat, lon in spec.polygon]
            ring.append(ring[0])
        props: dict[str, Any] = {"role": "zone", "kind": spec.kind, "index": zone_index}
        for key in ("level", "floor_m", "ceiling_m"):
            if getattr(spec, key) is not None:
                props[key] = getattr(spec, key)
        colour = {"no_fly": "800000ff", "threat": "8000a5ff", "inclusion": "4000ff00"}[spec.kind]
        out.append(
            Layer(
                name=spec.label,
                geometry="Polygon",
                coordinates=ring,
                properties=props,
                colour=colour,
            )
        )
    return out


def _route_layers(plan: PlanDocument) -> list[Layer]:
    """The planned polyline, its waypoints as points, and the smoothed path if any."""
    waypoints = plan.waypoints
    out = [
        Layer(
            name="planned polyline",
            geometry="LineString",
            coordinates=_geo(plan, waypoints),
            properties={"role": "planned"},
            colour="ff000000",
        )
    ]
    for k, point in enumerate(_geo(plan, waypoints)):
        label = "start" if k == 0 else "goal" if k == len(waypoints) - 1 else f"waypoint {k}"
        out.append(
            Layer(
                name=label,
                geometry="Point",
                coordinates=[point],
                properties={"role": "waypoint", "index": k, "altitude_m": point[2]},
            )
        )
    if plan.path is not None:
        out.append(
            Layer(
                name="smoothed path",
                geometry="LineString",
                coordinates=_geo(plan, plan.path),
                properties={"role": "smoothed", "turn_radius_min_m": plan.turn_radius_min_m},
                colour="ffe16941",
            )
        )
    return out


def to_geojson(plan: PlanDocument, items: list[Layer]) -> dict[str, Any]:
    features = []
    for layer in items:
        if layer.geometry == "Point":
            coordinates: Any = layer.coordinates[0]
        elif layer.geometry == "Polygon":
            coordinates = [layer.coordinates]
        else:
            coordinates = layer.coordinates
        features.append(
            {
                "type": "Feature",
                "properties": {"name": layer.name, **layer.properties},
                "geometry": {"type": layer.geometry, "coordinates": coordinates},
            }
        )
    return {
        "type": "FeatureCollection",
        "name": plan.scenario or "uavplan",
        "features": features,
    }


def to_kml(plan: PlanDocument, items: list[Layer]) -> bytes:
    ET.register_namespace("", KML_NS)
    q = f"{{{KML_NS}}}"
    root = ET.Element(f"{q}kml")
    doc = ET.SubElement(root, f"{q}Document")
    ET.SubElement(doc, f"{q}name").text = plan.scenario or "uavplan"
    for k, layer in enumerate(items):
        style = ET.SubElement(doc, f"{q}Style", id=f"s{k}")
        line = ET.SubElement(style, f"{q}LineStyle")
        ET.SubElement(line, f"{q}color").text = layer.colour
        ET.SubElement(line, f"{q}width").text = "3" if layer.geometry == "LineString" else "1"
        poly = ET.SubElement(style, f"{q}PolyStyle")
        ET.SubElement(poly, f"{q}color").text = layer.colour
    for k, layer in enumerate(items):
        mark = ET.SubElement(doc, f"{q}Placemark")
        ET.SubElement(mark, f"{q}name").text = layer.name
        ET.SubElement(mark, f"{q}styleUrl").text = f"#s{k}"
        data = ET.SubElement(mark, f"{q}ExtendedData")
        for key, value in layer.properties.items():
            entry = ET.SubElement(data, f"{q}Data", name=key)
            ET.SubElement(entry, f"{q}value").text = str(value)
        text = " ".join(
            ",".join(f"{v:.8f}" if i < 2 else f"{v:.2f}" for i, v in enumerate(c))
            for c in layer.coordinates
        )
        if layer.geometry == "Point":
            geom = ET.SubElement(mark, f"{q}Point")
            ET.SubElement(geom, f"{q}altitudeMode").text = "absolute"
            ET.SubElement(geom, f"{q}coordinates").text = text
        elif layer.geometry == "LineString":
            geom = ET.SubElement(mark, f"{q}LineString")
            ET.SubElement(geom, f"{q}altitudeMode").text = "absolute"
            ET.SubElement(geom, f"{q}coordinates").text = text
        else:
            geom = ET.SubElement(mark, f"{q}Polygon")
            ET.SubElement(geom, f"{q}altitudeMode").text = "clampToGround"
            ring = ET.SubElement(ET.SubElement(geom, f"{q}outerBoundaryIs"), f"{q}LinearRing")
            ET.SubElement(ring, f"{q}coordinates").text = text
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def write_gis(
    plan: PlanDocument,
    path: str | Path,
    *,
    format: GisFormat,
    flight_csv: Path | None = None,
    field: str | None = None,
) -> tuple[Path, list[Layer]]:
    """Write the plan's layers as KML or GeoJSON, atomically through the output door;
    the path and the layers written. `field`: the option that named `path`."""
    flown = read_flown_track(flight_csv) if flight_csv is not None else None
    items = layers(plan, flown_geo=flown)
    if format == "kml":
        data: bytes | str = to_kml(plan, items)
    else:
        data = json.dumps(to_geojson(plan, items), indent=1) + "\n"
    return write_bytes_atomic(path, data, field=field), items

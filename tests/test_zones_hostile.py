"""Hostile zones (issue #30): a GeoJSON or KML zones file, the zones a plan.json stores,
and geographic scenario positions, each checked before it is used. Every bad one is bad
input (exit 2, one line naming the file and the feature or field), never a traceback;
a seeded property test feeds random GeoJSON to `read_zones`, which may only succeed or
raise a ScenarioError."""

from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from mission_planner import cli
from mission_planner.errors import ScenarioError
from mission_planner.geo import GeoFrame
from mission_planner.limits import MAX_ZONE_VERTICES, MAX_ZONES, MAX_ZONES_VERTICES
from mission_planner.world.scenario_file import parse_scenario
from mission_planner.world.zones import local_zones, read_zones

from helpers import ZONES_HOME, run_cli_child, zones_field

FRAME = GeoFrame(**ZONES_HOME)
# A 0.77 km x 1.1 km box north-east of home, [longitude, latitude], closed.
BOX = [[7.56, 46.56], [7.57, 46.56], [7.57, 46.57], [7.56, 46.57], [7.56, 46.56]]
BOWTIE = [[7.56, 46.56], [7.57, 46.57], [7.57, 46.56], [7.56, 46.57]]


def collection(*features: Any) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": list(features)}


def polygon(ring: Any, name: str = "box", **props: Any) -> dict[str, Any]:
    return {
        "type": "Feature",
        "properties": {"name": name, **props},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def write(directory: Path, name: str, content: Any) -> Path:
    path = directory / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def refused(done: Any, *names: str) -> str:
    """Exit 2, one line on stderr naming each of `names`, no traceback."""
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------- zones files, through the CLI

KML_BOMB = (
    '<?xml version="1.0"?>\n<!DOCTYPE kml [<!ENTITY a "aaaaaaaaaa">'
    + "".join(
        f'<!ENTITY {c} "{("&" + p + ";") * 10}">'
        for p, c in zip("abcdefgh", "bcdefghi", strict=True)
    )
    + ']>\n<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><name>&i;</name>'
    "<Polygon><outerBoundaryIs><LinearRing><coordinates>7.56,46.56 7.57,46.56 7.57,46.57"
    "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>"
)

# (file name, content, what the one line on stderr names besides the file)
FILES: list[tuple[str, Any, tuple[str, ...]]] = [
    (
        "properties-list.geojson",
        collection({**polygon(BOX), "properties": ["name", "box"]}),
        ("feature 0", "properties: expected an object"),
    ),
    (
        "coordinate-object.geojson",
        collection(polygon([BOX[0], {"lon": 7.57, "lat": 46.56}, *BOX[2:]])),
        ("feature 0 (box): vertex 1", "expected [longitude, latitude]"),
    ),
    (
        "deep.geojson",
        '{"type": "FeatureCollection", "features": ' + "[" * 100_000 + "]" * 100_000 + "}",
        ("nested deeper than 100 levels",),
    ),
    (
        "digits.geojson",
        json.dumps(collection(polygon(BOX))).replace("7.56", "1" + "0" * 5000, 1),
        ("5001 digits",),
    ),
    (
        "antipodal.geojson",
        collection(polygon([[-172.44, -46.56], [-172.43, -46.56], [-172.43, -46.57]], "far")),
        ("feature 0 (far): vertex 0", "km from home (frame.home)", "within 1,000 km"),
    ),
    (
        "repeated.geojson",
        collection(polygon([BOX[0], BOX[1], BOX[0], BOX[1], BOX[0]], "flat")),
        ("feature 0 (flat): has only 2 distinct vertices",),
    ),
    (
        # collinear in longitude and latitude: a sliver of 0.07 m about home
        "collinear.geojson",
        collection(polygon([[7.56, 46.56], [7.57, 46.57], [7.58, 46.58]], "line")),
        ("feature 0 (line): is narrower than 1 m everywhere",),
    ),
    (
        "bomb.kml",
        KML_BOMB,
        ("line 2, column", "a DOCTYPE declaration", "refused"),
    ),
    (
        "malformed.kml",
        '<?xml version="1.0"?>\n<kml>\n  <Placemark><name>x</nam></Placemark></kml>',
        ("line 3, column 23: malformed XML: mismatched tag",),
    ),
]


@pytest.mark.parametrize(("name", "content", "words"), FILES, ids=[f[0] for f in FILES])
def test_a_hostile_zones_file_is_exit_2_naming_the_feature(
    tmp_path: Path, name: str, content: Any, words: tuple[str, ...]
) -> None:
    """`uavplan plan SCENARIO` whose zones: names the file, as a user runs it."""
    write(tmp_path, name, content)
    scenario = write(tmp_path, "s.yaml", yaml.safe_dump(zones_field("z", zones=name)))
    out = tmp_path / "out"
    refused(run_cli_child("plan", str(scenario), "--out", str(out)), str(tmp_path / name), *words)
    assert not out.exists()


# ---------------------------------------------------- zones a plan.json stores

WAYPOINTS = [[0.0, 0.0, 900.0], [1000.0, 1200.0, 900.0], [1300.0, 2100.0, 900.0]]


def plan_json(directory: Path, polygon_latlon: list[list[float]], name: str = "bow") -> Path:
    """A plan.json as `uavplan plan` would store zones: inline, [latitude, longitude]."""
    scenario = zones_field("z")
    scenario["zones"] = {"items": [{"name": name, "kind": "no_fly", "polygon": polygon_latlon}]}
    directory.mkdir(parents=True, exist_ok=True)
    return write(
        directory,
        "plan.json",
        {"waypoints_enu_m": [*WAYPOINTS, [4000.0, 4000.0, 900.0]], "scenario_spec": scenario},
    )


def latlon(ring: list[list[float]]) -> list[list[float]]:
    return [[lat, lon] for lon, lat in ring]


@pytest.mark.parametrize(
    ("command", "ring", "words"),
    [
        # the path crosses the bow tie: GEOS raised a TopologyException here (exit 3)
        ("check", BOWTIE, ("zones.items[0] ('bow'): not a simple polygon", "Self-intersection")),
        ("export-plan", BOWTIE, ("zones.items[0] ('bow'): not a simple polygon",)),
        ("export-kml", BOWTIE, ("zones.items[0] ('bow'): not a simple polygon",)),
        ("validate", BOWTIE, ("zones.items[0] ('bow'): not a simple polygon",)),
        ("check", [BOX[0], BOX[1], BOX[0]], ("zones.items[0] ('bow'): has only 2 distinct",)),
        (
            "export-plan",
            [[-172.44, -46.56], [-172.43, -46.56], [-172.43, -46.57]],
            ("zones.items[0] ('bow'): vertex 0 (-46.560000, -172.440000) is", "km from home"),
        ),
    ],
)
def test_the_zones_a_plan_json_stores_are_checked_as_a_files(
    tmp_path: Path, command: str, ring: list[list[float]], words: tuple[str, ...]
) -> None:
    plan = plan_json(tmp_path / "bad", latlon(ring))
    out = tmp_path / "bad" / "mission.plan"
    if command == "check":
        argv = ["check", str(plan)]
    elif command.startswith("export"):
        out = out.with_suffix("." + command.removeprefix("export-"))
        argv = ["export", str(plan), "--out", str(out)]
    else:  # a mission exported from a sound plan, flown against the bad one
        good = plan_json(tmp_path / "good", latlon(BOX))
        mission = tmp_path / "good" / "mission.plan"
        assert cli.main(["export", str(good), "--out", str(mission)]) == 0
        scenario = write(tmp_path, "s.yaml", yaml.safe_dump(zones_field("z")))
        out = tmp_path / "flight"
        argv = ["validate", str(mission), "--scenario", str(scenario), "--plan", str(plan)]
        argv += ["--out", str(out)]
    refused(run_cli_child(*argv), f"{plan}: scenario_spec: ", *words)
    assert not out.exists()


# ------------------------------------------------- geographic positions, through the CLI


def geographic(**over: Any) -> dict[str, Any]:
    """The zones field with its start, goal and one threat in latitude and longitude."""
    data = zones_field("geo")
    data["start"] = {"latitude_deg": 46.55, "longitude_deg": 7.55, "altitude_m": 900.0}
    data["goal"] = {"latitude_deg": 46.586, "longitude_deg": 7.602, "altitude_m": 900.0}
    data["threats"] = [
        {"latitude_deg": 46.57, "longitude_deg": 7.58, "radius_m": 300.0, "level": 3}
    ]
    data.update(over)
    return data


def test_a_threat_at_latitude_95_is_exit_2_naming_the_field(tmp_path: Path) -> None:
    data = geographic()
    data["threats"][0]["latitude_deg"] = 95.0  # pymap3d raised a ValueError here (exit 3)
    scenario = write(tmp_path, "s.yaml", yaml.safe_dump(data))
    line = refused(
        run_cli_child("plan", str(scenario), "--out", str(tmp_path / "o")),
        f"{scenario}: threats[0].latitude_deg: latitude 95 is outside -90 to 90 degrees",
    )
    assert not (tmp_path / "o").exists(), line


def test_a_home_out_of_range_is_named_not_called_missing(tmp_path: Path) -> None:
    data = geographic()
    data["frame"]["home"]["latitude_deg"] = 95.0
    scenario = write(tmp_path, "s.yaml", yaml.safe_dump(data))
    line = refused(
        run_cli_child("plan", str(scenario), "--out", str(tmp_path / "o")),
        f"{scenario}: frame.home.latitude_deg: latitude 95 is outside -90 to 90 degrees",
    )
    assert "need frame.home" not in line


BAD_NUMBERS = [
    (95.0, "latitude_deg", "latitude 95 is outside -90 to 90 degrees"),
    (400.0, "longitude_deg", "longitude 400 is outside -180 to 180 degrees"),
    (math.nan, "latitude_deg", "latitude nan is outside"),
    (math.inf, "longitude_deg", "longitude inf is outside"),
    ("46.5", "latitude_deg", "latitude: expected a number, found '46.5'"),
    (True, "longitude_deg", "longitude: expected a number, found true"),
    (10**400, "longitude_deg", "longitude (an integer of about 401 digits) is outside"),
]


@pytest.mark.parametrize("where", ["start", "goal", "threats[0]", "frame.home"])
@pytest.mark.parametrize(("value", "key", "words"), BAD_NUMBERS)
def test_every_geographic_position_is_checked_before_it_is_projected(
    where: str, value: Any, key: str, words: str
) -> None:
    data = geographic()
    target = {
        "start": data["start"],
        "goal": data["goal"],
        "threats[0]": data["threats"][0],
        "frame.home": data["frame"]["home"],
    }[where]
    target[key] = value
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(data, source="s.yaml")
    assert caught.value.field == f"{where}.{key}"
    assert words in caught.value.problem


@pytest.mark.parametrize("where", ["start", "goal", "threats[0]"])
def test_a_position_on_the_far_side_of_the_earth_is_refused_before_projection(
    where: str,
) -> None:
    data = geographic()
    target = {"start": data["start"], "goal": data["goal"], "threats[0]": data["threats"][0]}
    target[where].update(latitude_deg=-46.55, longitude_deg=7.55 - 180.0)  # the antipode
    with pytest.raises(ScenarioError, match=r"20,0\d\d km from frame.home") as caught:
        parse_scenario(data, source="s.yaml")
    assert caught.value.field == where


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"home": [46.55, 7.55]}, "frame.home", "expected {latitude_deg, longitude_deg"),
        ({"home": {"latitude_deg": 46.55}}, "frame.home", "missing longitude_deg"),
        ({"metres_per_unit": 0}, "frame.metres_per_unit", "a positive number"),
        ({"metres_per_unit": "50"}, "frame.metres_per_unit", "expected a finite number"),
    ],
)
def test_a_bad_frame_says_what_is_wrong_with_it(
    change: dict[str, Any], field: str, words: str
) -> None:
    data = geographic()
    data["frame"].update(change)
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(data, source="s.yaml")
    assert caught.value.field == field and words in caught.value.problem


def test_a_threat_that_is_not_a_mapping_is_named() -> None:
    data = geographic()
    data["threats"].append(5)
    with pytest.raises(ScenarioError, match="expected a geographic threat") as caught:
        parse_scenario(data, source="s.yaml")
    assert caught.value.field == "threats[1]"


# ------------------------------------------------------ zones files, in the reader

GEOJSON: list[tuple[Any, str]] = [
    ([], "not GeoJSON: expected an object, found an empty list"),
    ({"type": "Topology"}, "found type 'Topology'"),
    ({"type": "FeatureCollection", "features": {}}, "features: expected a list"),
    (collection(5), "feature 0: expected a Feature object, found 5"),
    (collection({"type": "Feature", "geometry": None}), "feature 0: geometry: expected"),
    (collection({**polygon(BOX), "type": "Thing"}), "feature 0 (box): type 'Thing'"),
    (collection(polygon(BOX, name=7)), "feature 0: name: expected a string, found 7"),
    (collection(polygon(BOX, name="a\nb", kind="x")), "feature 0 (a?b): kind:"),
    (collection(polygon(BOX, colour="red")), "unknown property colour"),
    (collection(polygon("abc")), "feature 0 (box): expected a ring"),
    (collection(polygon([[7.56, True], *BOX[1:]])), "vertex 0: latitude: expected a number"),
    (collection(polygon([[7.56, 1e308], *BOX[1:]])), "latitude 1e+308 is outside"),
    (collection(polygon([[7.56, 46.56, "x"], *BOX[1:]])), "vertex 0: altitude: expected"),
    (collection(polygon([[7.56], *BOX[1:]])), "vertex 0: expected [longitude, latitude]"),
    (collection(polygon(BOX[:2])), "2 vertices: a polygon needs at least 3"),
    (collection(polygon(BOWTIE)), "feature 0 (box): not a simple polygon"),
    (  # on home's meridian: exactly one line about home
        collection(polygon([[7.55, 46.56], [7.55, 46.57], [7.55, 46.58]])),
        "feature 0 (box): has no area: its vertices lie on one line",
    ),
    (
        collection(polygon([[7.56, 46.56], [7.56001, 46.56], [7.56001, 46.56001]])),
        "has an area of 0.4",
    ),
    (
        collection(polygon([[7.56, 46.56], [7.57, 46.56], [7.57, 46.5600001], [7.56, 46.5600001]])),
        "is narrower than 1 m everywhere (a sliver of 8.5",
    ),
    (
        collection({**polygon(BOX), "geometry": {"type": "Polygon", "coordinates": [BOX, BOX]}}),
        "feature 0 (box): a polygon with holes",
    ),
    (
        collection(
            {**polygon(BOX), "geometry": {"type": "MultiPolygon", "coordinates": [[BOX], 3]}}
        ),
        "feature 0 (box) polygon 1: coordinates: expected a list of rings, found 3",
    ),
    (
        collection({**polygon(BOX), "geometry": {"type": "LineString", "coordinates": BOX}}),
        "geometry type 'LineString': expected Polygon, MultiPolygon or Point",
    ),
    (
        collection(
            {
                "type": "Feature",
                "properties": {"name": "radar", "radius_m": 0.01},
                "geometry": {"type": "Point", "coordinates": [7.56, 46.56]},
            }
        ),
        "feature 0 (radar): radius_m: Input should be greater than or equal to 0.5",
    ),
    (
        collection(
            {
                "type": "Feature",
                "properties": {"name": "radar", "radius_m": 999_000},
                "geometry": {"type": "Point", "coordinates": [7.56, 46.56]},
            }
        ),
        "feature 0 (radar): circle at (46.560000, 7.560000) of radius 999000 m reaches 1,000.",
    ),
    (collection(polygon(BOX, kind="threat", level=10**30)), "level: integer out of range"),
    (collection(polygon(BOX, floor_m=1e200)), "floor_m: Input should be less than or equal"),
    (
        collection(polygon([[7.56 + 1e-6 * i, 46.56] for i in range(MAX_ZONE_VERTICES + 2)])),
        f"more than the {MAX_ZONE_VERTICES} a zone may have",
    ),
    (collection(*[polygon(BOX)] * (MAX_ZONES + 1)), f"more than the {MAX_ZONES} zones"),
    (
        collection(
            *[polygon([[7.56 + 1e-6 * i, 46.56 + 1e-6 * (i % 2)] for i in range(10_000)])]
            * (MAX_ZONES_VERTICES // 10_000 + 1)
        ),
        f"more than the {MAX_ZONES_VERTICES} the zones may have together",
    ),
    ("{", "line 1, column 2: invalid JSON"),
    ('{"type": "Feature", "geometry": {"coordinates": [NaN]}}', "NaN is not a number"),
    (b'{"name": "\xff"}', "not UTF-8 text (byte 10"),
]


@pytest.mark.parametrize(("content", "words"), GEOJSON)
def test_the_geojson_reader_names_what_is_wrong(tmp_path: Path, content: Any, words: str) -> None:
    path = write(tmp_path, "z.geojson", content)
    with pytest.raises(ScenarioError) as caught:
        read_zones(path, home=FRAME)
    assert caught.value.path == str(path)
    assert words in caught.value.problem
    assert "\n" not in str(caught.value)


PLACEMARK = (
    "<Placemark><name>box</name>{data}<Polygon><outerBoundaryIs><LinearRing><coordinates>"
    "{ring}</coordinates></LinearRing></outerBoundaryIs>{inner}</Polygon></Placemark>"
)
RING = " ".join(f"{lon},{lat},0" for lon, lat in BOX)


def kml(body: str) -> str:
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<kml xmlns="http://www.opengis.net/kml/2.2"><Document>{body}</Document></kml>'
    )


def placemark(ring: str = RING, data: str = "", inner: str = "") -> str:
    return PLACEMARK.format(ring=ring, data=data, inner=inner)


def kml_data(**values: str) -> str:
    inner = "".join(f'<Data name="{k}"><value>{v}</value></Data>' for k, v in values.items())
    return f"<ExtendedData>{inner}</ExtendedData>"


KML: list[tuple[str, str]] = [
    (KML_BOMB, "line 2, column 15: a DOCTYPE declaration"),
    (
        '<?xml version="1.0"?>\n<!DOCTYPE kml [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        "\n<kml>&x;</kml>",
        "a DOCTYPE declaration",
    ),
    ('<?xml version="1.0"?><!DOCTYPE kml SYSTEM "http://example.com/k.dtd"><kml/>', "DOCTYPE"),
    (kml(placemark()).replace("</Document>", "</Documen>"), "malformed XML: mismatched tag"),
    (kml(placemark().replace("box", "&nbsp;")), "line 2, column 72: malformed XML: undefined"),
    ("", "line 1, column 1: malformed XML: no element found"),
    ("<kml>" + "<a>" * 100_000 + "</a>" * 100_000 + "</kml>", "nested deeper than 100 levels"),
    (kml(placemark(ring="nan,46.56 7.57,46.56 7.57,46.57")), "vertex 0: expected longitude,"),
    (kml(placemark(ring="1e999,46.56 7.57,46.56 7.57,46.57")), "longitude inf is outside"),
    (kml(placemark(ring="7.56,95 7.57,46.56 7.57,46.57")), "latitude 95 is outside"),
    (kml(placemark(ring=" ".join(f"{lon},{lat}" for lon, lat in BOWTIE))), "not a simple"),
    (
        kml(placemark(data=kml_data(kind="threat", level="nan"))),
        "level: expected a number, found the string 'nan'",
    ),
    (kml(placemark(data=kml_data(kind="threat") + kml_data(kind="x"))), "data 'kind' given twice"),
    (kml(placemark(inner=f"<innerBoundaryIs>{RING}</innerBoundaryIs>")), "a polygon with holes"),
    (kml(f"<Placemark>{placemark()}</Placemark>"), "a Placemark inside a Placemark"),
    (kml(placemark() * (MAX_ZONES + 1)), f"more than {MAX_ZONES} placemarks"),
]


@pytest.mark.parametrize(("content", "words"), KML)
def test_the_kml_reader_names_what_is_wrong(tmp_path: Path, content: str, words: str) -> None:
    path = write(tmp_path, "z.kml", content)
    with pytest.raises(ScenarioError) as caught:
        read_zones(path, home=FRAME)
    assert caught.value.path == str(path)
    assert words in caught.value.problem


def test_kml_text_that_merely_mentions_a_doctype_is_read(tmp_path: Path) -> None:
    """The DOCTYPE refused is a declaration, not the word in a name's CDATA."""
    body = placemark().replace("<name>box</name>", "<name><![CDATA[<!DOCTYPE x>]]></name>")
    (zone,) = read_zones(write(tmp_path, "z.kml", kml(body)), home=FRAME)
    assert zone.name == "<!DOCTYPE x>"


# ------------------------------------------------ geometry: what is accepted, and how


def test_either_winding_is_accepted_and_made_counter_clockwise(tmp_path: Path) -> None:
    ccw = read_zones(write(tmp_path, "a.geojson", collection(polygon(BOX))), home=FRAME)
    cw = read_zones(write(tmp_path, "b.geojson", collection(polygon(BOX[::-1]))), home=FRAME)
    for zones in (ccw, cw):
        (zone,) = local_zones(zones, FRAME)
        shape = shapely.Polygon(zone.vertices_m)
        assert shape.exterior.is_ccw and shape.area == pytest.approx(766.8 * 1111.8, rel=1e-3)


def test_a_ring_across_the_antimeridian_is_read_the_short_way(tmp_path: Path) -> None:
    """Home on the 180th meridian (Taveuni, Fiji): a box 0.2 degrees wide across it is a
    box of about 22 km x 11 km about home, not a band round the Earth."""
    home = GeoFrame(latitude_deg=-16.8, longitude_deg=179.95)
    ring = [[179.9, -16.9], [-179.9, -16.9], [-179.9, -16.8], [179.9, -16.8], [179.9, -16.9]]
    zones = read_zones(write(tmp_path, "z.geojson", collection(polygon(ring))), home=home)
    (zone,) = local_zones(zones, home)
    shape = shapely.Polygon(zone.vertices_m)
    assert shape.is_valid and shape.area == pytest.approx(21.3e3 * 11.1e3, rel=0.02)
    assert shape.contains(shapely.Point(0.0, -5000.0))


def test_a_polar_cap_is_a_ring_round_the_pole_not_rfc_7946s_band(tmp_path: Path) -> None:
    home = GeoFrame(latitude_deg=89.5, longitude_deg=0.0)
    ring = [[0.0, 89.9], [90.0, 89.9], [180.0, 89.9], [-90.0, 89.9]]
    zones = read_zones(write(tmp_path, "a.geojson", collection(polygon(ring))), home=home)
    (zone,) = local_zones(zones, home)
    pole = home.to_local([90.0, 0.0, 0.0])[:2]
    assert shapely.Polygon(zone.vertices_m).contains(shapely.Point(*pole))
    band = [[-180.0, 89.9], [180.0, 89.9], [180.0, 90.0], [-180.0, 90.0], [-180.0, 89.9]]
    with pytest.raises(ScenarioError, match=r"has only 2 distinct vertices.*polar cap"):
        read_zones(write(tmp_path, "b.geojson", collection(polygon(band))), home=home)


def test_a_zone_far_from_home_is_refused_with_its_distance(tmp_path: Path) -> None:
    ring = [[7.56, 56.56], [7.57, 56.56], [7.57, 56.57]]  # 1,113 km north; the farthest named
    with pytest.raises(ScenarioError, match=r"vertex 2 \(56.570000, 7.570000\) is 1,114.\d km"):
        read_zones(write(tmp_path, "z.geojson", collection(polygon(ring))), home=FRAME)


# --------------------------------------------------------------- the property test

JSON_LEAF = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8)


def _json_children(inner: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    return st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    )


JSON = st.recursive(JSON_LEAF, _json_children, max_leaves=20)
NUMBER = st.integers(-400, 400) | st.floats(allow_nan=False, allow_infinity=False)
POSITION = st.lists(NUMBER | JSON_LEAF, min_size=0, max_size=4) | JSON
RING_ = st.lists(POSITION, max_size=8) | JSON
GEOMETRY = st.fixed_dictionaries(
    {
        "type": st.sampled_from(["Polygon", "MultiPolygon", "Point", "LineString"]) | JSON,
        "coordinates": st.lists(RING_, max_size=3) | st.lists(st.lists(RING_, max_size=2)) | JSON,
    }
)
PROPERTIES = (
    st.dictionaries(
        st.sampled_from(["name", "kind", "level", "floor_m", "ceiling_m", "radius_m", "other"]),
        st.sampled_from(["no_fly", "threat", "inclusion"]) | NUMBER | JSON,
    )
    | JSON
)
FEATURE = (
    st.fixed_dictionaries(
        {"type": st.just("Feature") | JSON_LEAF, "properties": PROPERTIES, "geometry": GEOMETRY}
    )
    | JSON
)
DOCUMENT = (
    st.fixed_dictionaries(
        {"type": st.just("FeatureCollection"), "features": st.lists(FEATURE, max_size=4)}
    )
    | FEATURE
    | JSON
)


def _replace(doc: Any, path: list[int], value: Any) -> Any:
    """`doc` with the node reached by walking `path` (child indices, modulo their count)
    replaced by `value`."""
    if not path or not isinstance(doc, dict | list) or not doc:
        return value
    keys = list(doc) if isinstance(doc, dict) else list(range(len(doc)))
    key = keys[path[0] % len(keys)]
    out = copy.copy(doc)
    out[key] = _replace(doc[key], path[1:], value)
    return out


SOUND = collection(
    polygon(BOX, kind="threat", level=3, floor_m=100, ceiling_m=2000),
    {
        "type": "Feature",
        "properties": {"name": "radar", "kind": "no_fly", "radius_m": 400},
        "geometry": {"type": "Point", "coordinates": [7.58, 46.58, 0]},
    },
    {
        "type": "Feature",
        "properties": None,
        "geometry": {"type": "MultiPolygon", "coordinates": [[BOX], [BOX[::-1]]]},
    },
)


def _read(doc: Any) -> None:
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "z.geojson"
        path.write_text(json.dumps(doc, allow_nan=True))
        try:
            zones = read_zones(path, home=FRAME)
        except ScenarioError as exc:
            assert str(path) in str(exc) and "\n" not in str(exc)
            return
        # Accepted: usable by every later stage without a GEOS error.
        for zone in local_zones(zones, FRAME):
            assert shapely.Polygon(zone.kernel_vertices_m()).is_valid
            assert np.all(np.isfinite(zone.kernel_vertices_m()))


@seed(30)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=DOCUMENT)
@pytest.mark.slow
def test_random_geojson_gives_zones_or_a_scenario_error(doc: Any) -> None:
    _read(doc)


@seed(31)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.lists(st.integers(0, 50), min_size=1, max_size=8), value=JSON | NUMBER)
@pytest.mark.slow
def test_a_sound_file_with_any_one_node_replaced_gives_zones_or_a_scenario_error(
    path: list[int], value: Any
) -> None:
    _read(_replace(SOUND, path, value))


@pytest.mark.parametrize("codec", ["utf-16", "utf-32", "utf-32-be"])
def test_a_kml_in_another_encoding_is_refused_as_not_utf8(tmp_path: Path, codec: str) -> None:
    # pyexpat would look for the declared multi-byte codec: ValueError, exit 3. Without a
    # byte order mark, UTF-32's NUL bytes are UTF-8, and XML cannot hold them.
    text = kml(placemark()).replace('encoding="UTF-8"', f'encoding="{codec.upper()}"')
    path = tmp_path / "z.kml"
    path.write_bytes(text.encode(codec))
    with pytest.raises(ScenarioError, match=r"not UTF-8 text|malformed XML"):
        read_zones(path, home=FRAME)

"""Polygon zones: reading GeoJSON and KML, the compiled kernel against shapely, a plan
that avoids a no-fly polygon (checked with shapely on the smoothed path), the geofence."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mission_planner.errors import ScenarioError
from mission_planner.geo import GeoFrame
from mission_planner.path.fillet import corners
from mission_planner.world._zones_kernel import (
    point_in_polygon,
    segment_clearance,
    zones_population,
)
from mission_planner.world.zones import (
    KIND_CODE,
    LocalZone,
    ZoneArrays,
    ZoneSpec,
    read_zones,
    segment_clearance_m,
    zone_threat_term,
)

from helpers import ZONES_HOME, zones_field

HOME = ZONES_HOME
FRAME = GeoFrame(latitude_deg=46.55, longitude_deg=7.55)


def star(rng: np.random.Generator, n: int, cx: float, cy: float, r: float) -> np.ndarray:
    """A random simple (star-shaped, often concave) polygon, counter-clockwise."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.3 * r, r, n)
    return np.column_stack([cx + radii * np.cos(angles), cy + radii * np.sin(angles)])


def local_zone(vertices: np.ndarray, kind: str = "no_fly") -> LocalZone:
    spec = ZoneSpec(kind=kind, level=3.0, polygon=((0.0, 0.0), (0.0, 1.0), (1.0, 0.0)))  # type: ignore[arg-type]
    return LocalZone(spec=spec, vertices_m=np.ascontiguousarray(vertices))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["no_fly", "inclusion"]))
def test_the_kernel_clearance_is_shapelys(seed: int, kind: str) -> None:
    rng = np.random.default_rng(seed)
    verts = star(rng, int(rng.integers(3, 12)), 0.0, 0.0, 500.0)
    assume(shapely.Polygon(verts).is_valid)  # the loader refuses the others
    zone = local_zone(verts, kind)
    a = np.column_stack([rng.uniform(-800, 800, (20, 2)), np.zeros(20)])
    b = np.column_stack([rng.uniform(-800, 800, (20, 2)), np.zeros(20)])
    expected = segment_clearance_m(zone, a, b)
    scratch = np.empty(len(verts) + 2)
    got = [
        segment_clearance(p[0], p[1], q[0], q[1], verts, 0, len(verts), KIND_CODE[kind], scratch)
        for p, q in zip(a, b, strict=True)
    ]
    np.testing.assert_allclose(got, expected, atol=1e-6, rtol=1e-9)
    shape = shapely.Polygon(verts)
    for p in rng.uniform(-800, 800, (50, 2)):
        assert point_in_polygon(p[0], p[1], verts, 0, len(verts)) == shape.contains(
            shapely.Point(p)
        )


def _reference(points: np.ndarray, zones: list[LocalZone], radius: float, margin: float) -> Any:
    """The zones' cost and violation of one path from the Python (shapely) definitions:
    every leg, and every corner's chord between its fillet tangent points."""
    tangent = corners(points, radius).tangent_m
    chords = []
    for w in range(1, len(points) - 1):
        before = points[w] + tangent[w] * (points[w - 1] - points[w]) / np.hypot(
            *(points[w - 1] - points[w])[:2]
        )
        after = points[w] + tangent[w] * (points[w + 1] - points[w]) / np.hypot(
            *(points[w + 1] - points[w])[:2]
        )
        chords.append((before, after))
    cost = violation = 0.0
    legs = list(itertools.pairwise(points))
    for zone in zones:
        if zone.spec.kind == "threat":
            cost += zone_threat_term([np.array(leg) for leg in legs], zone, metres_per_unit=1.0)
            continue
        for a, b in legs + chords:
            clear = float(segment_clearance_m(zone, a, b)[0])
            violation += max(margin - clear, 0.0)
    return cost, violation


def test_the_population_kernel_matches_the_python_definitions() -> None:
    rng = np.random.default_rng(7)
    zones = [
        local_zone(star(rng, 9, 2000.0, 1500.0, 600.0), "no_fly"),
        local_zone(star(rng, 7, 3500.0, 3800.0, 500.0), "threat"),
        local_zone(
            np.array([[-500, -500], [6000, -500], [6000, 6000], [-500, 6000.0]]), "inclusion"
        ),
    ]
    packed = ZoneArrays.of(zones)
    args = (
        1.0,
        100.0,
        300.0,
        packed.vertices_m,
        packed.starts,
        packed.kinds,
        packed.levels,
        packed.floors_m,
        packed.ceilings_m,
        packed.equivalent_radii_m,
    )
    # gentle zig-zags with long legs (the fillets never shrink): start, 4 waypoints, goal
    t = np.linspace(0, 1, 6)
    paths = np.zeros((40, 6, 3))
    paths[:, :, 0] = 5000 * t
    paths[:, :, 1] = 5000 * t + rng.uniform(-900, 900, (40, 6)) * (t > 0) * (t < 1)
    paths[:, :, 2] = 800.0
    cost, violation = zones_population(paths, *args)
    for i in range(len(paths)):
        c, v = _reference(paths[i], zones, 300.0, 100.0)
        assert cost[i] == pytest.approx(c, rel=1e-9, abs=1e-15)
        assert violation[i] == pytest.approx(v, rel=1e-9, abs=1e-6)
    assert violation.max() > 0 and (violation == 0).any()
    assert cost.max() > 0


def test_a_circle_threat_zone_is_equation_4() -> None:
    """For a circle, d = R_eq + signed distance to the edge is the distance to the centre."""
    from mission_planner.planning.cost import threat_term

    spec = ZoneSpec(
        kind="threat", level=4.0, circle={"latitude_deg": 0, "longitude_deg": 0, "radius_m": 300}
    )  # type: ignore[arg-type]
    zone = LocalZone(
        spec=spec, vertices_m=np.zeros((0, 2)), center_m=np.array([100.0, 50.0]), radius_m=300.0
    )
    legs = [np.array([[-500.0, 0, 0], [600.0, 80.0, 10.0]])]
    expected = threat_term(
        legs, centers_m=[[100.0, 50.0]], radii_m=[300.0], levels=[4.0], metres_per_unit=1.0
    )
    assert zone_threat_term(legs, zone, metres_per_unit=1.0) == pytest.approx(expected, rel=1e-12)


def geojson(features: list[dict[str, Any]]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": features}


def polygon_feature(ring: list[list[float]], **props: Any) -> dict[str, Any]:
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def lonlat_box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    corners_m = [[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0], [x0, y0, 0]]
    geo = FRAME.to_geodetic(np.array(corners_m, dtype=float))
    return [[float(lon), float(lat)] for lat, lon, _ in geo]


def test_geojson_and_kml_read_the_same_zones(tmp_path: Path) -> None:
    ring = lonlat_box(1000, 1000, 2000, 2500)
    (tmp_path / "z.geojson").write_text(
        json.dumps(
            geojson(
                [
                    polygon_feature(ring, name="box", kind="no_fly", ceiling_m=1500),
                    {
                        "type": "Feature",
                        "properties": {
                            "name": "radar",
                            "kind": "threat",
                            "level": 5,
                            "radius_m": 400,
                        },
                        "geometry": {"type": "Point", "coordinates": [7.56, 46.56]},
                    },
                ]
            )
        )
    )
    coords = " ".join(f"{lon},{lat},0" for lon, lat in ring)
    (tmp_path / "z.kml").write_text(
        f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document>
<Placemark><name>box</name><ExtendedData><Data name="kind"><value>no_fly</value></Data>
<Data name="ceiling_m"><value>1500</value></Data></ExtendedData>
<Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>
<Placemark><name>radar</name><ExtendedData><Data name="kind"><value>threat</value></Data>
<Data name="level"><value>5</value></Data>
<Data name="radius_m"><value>400</value></Data></ExtendedData>
<Point><coordinates>7.56,46.56,0</coordinates></Point></Placemark>
</Document></kml>"""
    )
    a, b = read_zones(tmp_path / "z.geojson"), read_zones(tmp_path / "z.kml")
    assert a == b
    assert a[0].kind == "no_fly" and a[0].ceiling_m == 1500 and len(a[0].polygon or ()) == 4
    assert a[1].circle is not None and a[1].circle.radius_m == 400 and a[1].level == 5


@pytest.mark.slow
def test_a_self_intersecting_polygon_exits_2_naming_the_feature(tmp_path: Path) -> None:
    bowtie = [[7.55, 46.55], [7.57, 46.57], [7.57, 46.55], [7.55, 46.57], [7.55, 46.55]]
    (tmp_path / "z.geojson").write_text(
        json.dumps(
            geojson(
                [
                    polygon_feature(lonlat_box(0, 3000, 100, 3100)),
                    polygon_feature(bowtie, name="bow"),
                ]
            )
        )
    )
    with pytest.raises(ScenarioError, match=r"feature 1 \(bow\): not a simple polygon"):
        read_zones(tmp_path / "z.geojson")
    data = scenario(zones="z.geojson")
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mission_planner",
            "plan",
            str(tmp_path / "s.yaml"),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2
    assert "z.geojson" in done.stderr and "feature 1 (bow)" in done.stderr
    assert "Traceback" not in done.stderr


def scenario(**over: Any) -> dict[str, Any]:
    return zones_field("zones", **over)


@pytest.mark.slow
def test_a_plan_avoids_a_no_fly_polygon_and_fences_it(tmp_path: Path) -> None:
    """A no-fly polygon across the straight line: the smoothed path stays out of it by
    the margin (shapely, on the path as stored), and the .plan excludes it."""
    box = lonlat_box(1300, 1000, 2700, 3000)
    (tmp_path / "z.geojson").write_text(json.dumps(geojson([polygon_feature(box, name="box")])))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(scenario(zones="z.geojson")))
    out = tmp_path / "o"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mission_planner",
            "plan",
            str(tmp_path / "s.yaml"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    plan = json.loads((out / "plan.json").read_text())
    path = np.asarray(plan["path_enu_m"])
    frame = GeoFrame(**HOME)
    geo = frame.to_geodetic(path)
    local_box = frame.to_local(np.array([[lat, lon, 0.0] for lon, lat in box]))[:, :2]
    polygon = shapely.Polygon(local_box)
    line = shapely.LineString(path[:, :2])
    assert shapely.LineString(np.asarray(box)).is_valid and line.is_valid
    assert polygon.distance(line) >= 100.0 - 1e-6
    # the straight line would have crossed it
    assert shapely.LineString([path[0, :2], path[-1, :2]]).intersects(polygon)
    assert len(geo) == len(path)
    fence = json.loads((out / "mission.plan").read_text())["geoFence"]["polygons"]
    assert len(fence) == 1 and fence[0]["inclusion"] is False
    assert fence[0]["polygon"][0] == pytest.approx([box[0][1], box[0][0]])
    entries = [e for e in plan["checks"] if e["quantity"] == "zone_clearance"]
    assert entries and all(e["passed"] for e in entries)
    assert min(e["value"] for e in entries if e["kind"] == "path") >= 100 - 1e-6


def test_ceiling_lets_a_path_fly_over_a_zone(tmp_path: Path) -> None:
    """A zone below 700 m is out of every segment's band at 900 m: no constraint there."""
    from mission_planner.planning.cost import Problem
    from mission_planner.world.scenario_file import load_scenario

    box = lonlat_box(1300, 1000, 2700, 3000)
    features = [polygon_feature(box, name="low", ceiling_m=700)]
    (tmp_path / "z.geojson").write_text(json.dumps(geojson(features)))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(scenario(zones="z.geojson")))
    problem = Problem.from_scenario(load_scenario(tmp_path / "s.yaml"))
    straight = np.linspace([0, 0, 900.0], [4000, 4000, 900.0], 8)[None]
    low = straight.copy()
    low[..., 2] = 600.0
    v_high = problem.constraint_violations(straight)["threat"][0]
    v_low = problem.constraint_violations(low)["threat"][0]
    assert v_high == 0.0 and v_low > 1000 / problem.scenario.scale
    assert math.isfinite(v_low)

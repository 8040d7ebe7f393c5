"""The planner's zones kernel on bounded polygons (issue #30, "work bounded by the
inputs"): a zone of more vertices than the kernel's cap is read as a polygon of at most
the cap that contains it (lies within it, for an inclusion zone), its boundary within the
stated tolerance; small zones pass through unchanged; and a zones file at the limits
(one 10,000-vertex polygon; 1,000 zones of 60,000 vertices in all) plans through the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mission_planner.geo import GeoFrame
from mission_planner.limits import (
    MAX_KERNEL_VERTICES,
    MAX_KERNEL_ZONE_VERTICES,
    MAX_ZONE_VERTICES,
    MAX_ZONES,
    MAX_ZONES_VERTICES,
)
from mission_planner.world._zones_kernel import segment_clearance
from mission_planner.world.scenario_file import load_scenario
from mission_planner.world.zones import (
    KIND_CODE,
    LocalZone,
    ZoneArrays,
    ZoneSpec,
    kernel_ring,
    scenario_zones,
    segment_clearance_m,
)

from helpers import ZONES_HOME, zones_field

HOME = GeoFrame(latitude_deg=ZONES_HOME["latitude_deg"], longitude_deg=ZONES_HOME["longitude_deg"])


def star(rng: np.random.Generator, n: int, r: float) -> np.ndarray:
    """A random simple (star-shaped, often very concave) polygon about 0, counter-clockwise."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.2 * r, r, n)
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


def local_zone(vertices: np.ndarray, kind: str) -> LocalZone:
    spec = ZoneSpec(kind=kind, level=3.0, polygon=((0.0, 0.0), (0.0, 1.0), (1.0, 0.0)))  # type: ignore[arg-type]
    return LocalZone(spec=spec, vertices_m=np.ascontiguousarray(vertices))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["no_fly", "threat", "inclusion"]),
    cap=st.sampled_from([8, 16, 40, MAX_KERNEL_ZONE_VERTICES]),
)
@pytest.mark.slow
def test_the_kernels_polygon_bounds_the_zone_within_its_tolerance(
    seed: int, kind: str, cap: int
) -> None:
    """Keep-out zones: the kernel's polygon covers the zone; inclusion zones: the zone
    covers it, conservative by at most `tolerance_m`; and the kernel's clearance on it is
    the exact (shapely) clearance on the zone, less by at most that tolerance."""
    rng = np.random.default_rng(seed)
    verts = star(rng, int(rng.integers(cap + 1, 3 * cap + 200)), 1000.0)
    zone_shape = shapely.Polygon(verts)
    assume(zone_shape.is_valid)
    zone = local_zone(verts, kind)
    ring = kernel_ring(zone, cap)
    shape = shapely.Polygon(ring.vertices_m)
    assert 3 <= len(ring.vertices_m) <= cap
    assert shape.is_valid and shape.exterior.is_ccw
    slack = ring.tolerance_m * (1 + 1e-9) + 1e-6
    # Conservative by at most the tolerance: every point of the kernel's polygon lies
    # within it of the zone (keep-out), every point of the zone deeper than it lies in
    # the kernel's polygon (inclusion; but for a part of a zone with narrow necks).
    if kind == "inclusion":
        assert zone_shape.covers(shape)
        deep = zone_shape.buffer(-slack)
        if not ring.part and not deep.is_empty:
            assert shape.covers(deep)
    else:
        assert shape.covers(zone_shape)
        assert zone_shape.buffer(slack).covers(shape)
    # The kernel on its polygon against shapely on the zone.
    a = np.column_stack([rng.uniform(-1500, 1500, (30, 2)), np.zeros(30)])
    b = np.column_stack([rng.uniform(-1500, 1500, (30, 2)), np.zeros(30)])
    exact = segment_clearance_m(zone, a, b)
    scratch = np.empty(len(ring.vertices_m) + 2)
    n = len(ring.vertices_m)
    code = KIND_CODE[kind]
    got = np.array(
        [
            segment_clearance(p[0], p[1], q[0], q[1], ring.vertices_m, 0, n, code, scratch)
            for p, q in zip(a, b, strict=True)
        ]
    )
    assert np.all(got <= exact + 1e-6)  # never less conservative than the zone
    meets = exact <= 0
    assert np.all(got[meets] <= 1e-6)  # a segment into the zone (out of it) is seen
    if kind != "inclusion" or not ring.part:
        # farther than the tolerance from the zone (from its boundary, inside an inclusion
        # zone): clear in the kernel too, by at most the tolerance less
        far = exact > slack
        assert np.all(got[far] >= exact[far] - slack - 1e-6)


def test_zones_under_the_cap_pass_through_unchanged() -> None:
    """Small zones (the bundled missions') reach the kernel as they are, so a plan over
    them is what it was; a circle is its 72-gon."""
    rng = np.random.default_rng(3)
    zones = [local_zone(star(rng, 12, 500.0), kind) for kind in ("no_fly", "threat", "inclusion")]
    zones.append(local_zone(star(rng, MAX_KERNEL_ZONE_VERTICES, 500.0), "no_fly"))
    packed = ZoneArrays.of(zones)
    np.testing.assert_array_equal(packed.vertices_m, np.concatenate([z.vertices_m for z in zones]))
    circle = ZoneSpec(circle={"latitude_deg": 0, "longitude_deg": 0, "radius_m": 300})  # type: ignore[arg-type]
    ring = kernel_ring(
        LocalZone(spec=circle, vertices_m=np.zeros((0, 2)), center_m=np.zeros(2), radius_m=300.0)
    )
    assert len(ring.vertices_m) == 72
    assert np.hypot(*ring.vertices_m.T) == pytest_approx(300.0 / math.cos(math.pi / 72))


def pytest_approx(value: float) -> Any:
    import pytest

    return pytest.approx(value, rel=1e-12)


# ------------------------------------------------------------- files at the limits


def lonlat(xy: np.ndarray) -> list[list[float]]:
    """Local metres about the zones' home as GeoJSON [longitude, latitude] pairs."""
    geo = HOME.to_geodetic(np.column_stack([xy, np.zeros(len(xy))]))
    return [[float(lon), float(lat)] for lat, lon in geo[:, :2]]


def circle_deg(lat: float, lon: float, radius_deg: float, n: int) -> list[list[float]]:
    """A ring of n vertices drawn in degrees (as a GIS draws a 'circle'), closed."""
    t = 2 * np.pi * np.arange(n) / n
    ring = [[lon + radius_deg * math.cos(a), lat + radius_deg * math.sin(a)] for a in t]
    return [*ring, ring[0]]


def feature(ring: list[list[float]], kind: str = "no_fly", **props: Any) -> dict[str, Any]:
    return {
        "type": "Feature",
        "properties": {"kind": kind, **props},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


CLI = (sys.executable, "-m", "mission_planner")


def plan(tmp_path: Path, features: list[dict[str, Any]]) -> tuple[int, str, float]:
    """`uavplan plan` (a fresh interpreter) on the zone field with these zones: (exit code,
    stderr, seconds)."""
    zones = {"type": "FeatureCollection", "features": features}
    (tmp_path / "z.geojson").write_text(json.dumps(zones))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(zones_field("bound", zones="z.geojson")))
    started = time.monotonic()
    done = subprocess.run(
        [*CLI, "plan", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"), "--seed", "1"],
        capture_output=True,
        text=True,
        check=False,
        timeout=900,  # generous: the machine is shared; measured times are in docs/limits.md
    )
    return done.returncode, done.stderr, time.monotonic() - started


@pytest.mark.slow
def test_a_10000_vertex_polygon_plans(tmp_path: Path) -> None:
    """A 'circle' of radius 0.005 degrees drawn with MAX_ZONE_VERTICES points across the
    route: the kernel reads it as at most MAX_KERNEL_ZONE_VERTICES (it read all 10,000 per
    leg, over 60 s a plan), and the plan ends with a verdict (exit 0 or 1)."""
    centre = HOME.to_geodetic([2000.0, 2000.0, 0.0])
    ring = circle_deg(float(centre[0]), float(centre[1]), 0.005, MAX_ZONE_VERTICES)
    features = [feature(ring, name="big")]
    (tmp_path / "z.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features})
    )
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(zones_field("bound", zones="z.geojson")))
    zones = scenario_zones(load_scenario(tmp_path / "s.yaml"))
    assert len(zones[0].vertices_m) == MAX_ZONE_VERTICES
    packed = ZoneArrays.of(zones)
    assert len(packed.vertices_m) <= MAX_KERNEL_ZONE_VERTICES
    assert shapely.Polygon(packed.vertices_m).covers(zones[0].shape)
    code, stderr, seconds = plan(tmp_path, features)
    assert code in (0, 1), stderr
    assert "Traceback" not in stderr
    print(f"10,000-vertex polygon: exit {code} in {seconds:.1f} s")


@pytest.mark.slow
def test_1000_zones_at_the_vertex_limit_plan(tmp_path: Path) -> None:
    """MAX_ZONES polygons of MAX_ZONES_VERTICES vertices in all, scattered over the
    field (many on the route): the kernel holds at most MAX_KERNEL_VERTICES, and the
    plan ends with a verdict (exit 0 or 1)."""
    rng = np.random.default_rng(30)
    per = MAX_ZONES_VERTICES // MAX_ZONES
    features = []
    for k in range(MAX_ZONES):
        centre = rng.uniform([-3000, -3000], [7000, 7000])
        t = np.sort(rng.uniform(0, 2 * np.pi, per))
        r = rng.uniform(20, 60) * rng.uniform(0.6, 1.0, per)
        xy = centre + np.column_stack([r * np.cos(t), r * np.sin(t)])
        ring = lonlat(xy)
        threat = {"kind": "threat", "level": 2.0}
        features.append(feature([*ring, ring[0]], **(threat if k % 2 else {})))
    (tmp_path / "z.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features})
    )
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(zones_field("bound", zones="z.geojson")))
    zones = scenario_zones(load_scenario(tmp_path / "s.yaml"))
    assert sum(len(z.vertices_m) for z in zones) == MAX_ZONES_VERTICES
    packed = ZoneArrays.of(zones)
    assert len(packed.vertices_m) <= MAX_KERNEL_VERTICES
    code, stderr, seconds = plan(tmp_path, features)
    assert code in (0, 1), stderr
    assert "Traceback" not in stderr
    print(f"1,000 zones, 60,000 vertices: exit {code} in {seconds:.1f} s")


def test_all_zones_at_once_is_each_zone_alone() -> None:
    """The loiter's one GEOS call against every zone gives each zone's own clearance
    (`polyline_zone_clearance_m`): polygons and circles, all kinds, in band and not."""
    from mission_planner.path.takeoff import polyline_zone_clearance_m, polyline_zones_clearance_m

    rng = np.random.default_rng(11)
    zones = []
    for k in range(60):
        kind = ("no_fly", "threat", "inclusion")[k % 3]
        band = {"floor_m": 1000.0} if k % 7 == 0 else {}
        if k % 4 == 0:
            spec = ZoneSpec(
                kind=kind,  # type: ignore[arg-type]
                level=2.0,
                circle={"latitude_deg": 0, "longitude_deg": 0, "radius_m": 150},  # type: ignore[arg-type]
                **band,  # type: ignore[arg-type]
            )
            centre = rng.uniform(-1500, 1500, 2)
            zones.append(
                LocalZone(spec=spec, vertices_m=np.zeros((0, 2)), center_m=centre, radius_m=150.0)
            )
            continue
        spec = ZoneSpec(kind=kind, level=2.0, polygon=((0.0, 0.0), (0.0, 1.0), (1.0, 0.0)), **band)  # type: ignore[arg-type]
        verts = star(rng, 20, 200.0) + rng.uniform(-1500, 1500, 2)
        zones.append(LocalZone(spec=spec, vertices_m=np.ascontiguousarray(verts)))
    t = np.linspace(0, 2 * np.pi, 90)
    for radius in (300.0, 900.0, 1400.0):
        ring = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.full(len(t), 900.0)])
        alone = [polyline_zone_clearance_m(ring, zone) for zone in zones]
        at_once = polyline_zones_clearance_m(ring, zones)
        np.testing.assert_allclose(at_once, alone, rtol=1e-12, atol=1e-9)
        climb = ring.copy()
        climb[:, 2] = np.linspace(800.0, 1200.0, len(t))  # across the bands' floor
        alone = [polyline_zone_clearance_m(climb, zone) for zone in zones]
        np.testing.assert_allclose(
            polyline_zones_clearance_m(climb, zones), alone, rtol=1e-12, atol=1e-9
        )
        assert any(c < 0 for c in alone) and any(0 < c < math.inf for c in alone)

"""KML and GeoJSON exports of a plan, read back with libraries nobody here wrote
(fastkml, shapely); the terrain altitude frame only over a DEM."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
import shapely.geometry
from fastkml import kml

from mission_planner.errors import ScenarioError
from mission_planner.mission.builder import build_mission
from mission_planner.mission.model import MavCmd, MavFrame
from mission_planner.mission.plan_file import read_plan_json
from mission_planner.world.terrain import Terrain

from helpers import run_cli_child

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "white-mountains.yaml"


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wm")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mission_planner",
            "plan",
            str(MISSION),
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    # a short stand-in for a validation flight's track: two rows along the first leg
    (out / "flight.csv").write_text(
        "time_s,latitude_deg,longitude_deg,altitude_m\n"
        "0.0,44.3720,-71.5000,750.0\n1.0,44.3722,-71.4990,751.0\n"
    )
    return out / "plan.json"


def export(plan: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    """`uavplan export` in a child forked from this process (its exit and messages, not
    an interpreter's start, are under test)."""
    return run_cli_child("export", str(plan), "--out", str(out), *extra)


@pytest.mark.slow
def test_geojson_export_is_valid_geojson(planned: Path, tmp_path: Path) -> None:
    done = export(planned, tmp_path / "p.geojson")
    assert done.returncode == 0, done.stderr
    doc = json.loads((tmp_path / "p.geojson").read_text())
    assert doc["type"] == "FeatureCollection"
    roles = {}
    for feature in doc["features"]:
        geometry = shapely.geometry.shape(feature["geometry"])
        assert geometry.is_valid, feature["properties"]["name"]
        lon, lat = geometry.centroid.x, geometry.centroid.y
        assert -72 < lon < -71 and 44 < lat < 45  # [longitude, latitude], RFC 7946 order
        roles.setdefault(feature["properties"]["role"], []).append(feature)
    assert {"home", "planned", "waypoint", "smoothed", "zone", "flown"} <= set(roles)
    assert len(roles["zone"]) == 4 and len(roles["flown"][0]["geometry"]["coordinates"]) == 2
    plan = read_plan_json(planned)
    assert len(roles["waypoint"]) == len(plan.waypoints)
    smoothed = np.asarray(roles["smoothed"][0]["geometry"]["coordinates"])
    assert smoothed.shape == (len(plan.path_enu_m or ()), 3)
    assert "white-mountains-srtm3.tif" in roles["home"][0]["properties"]["terrain"]


@pytest.mark.slow
def test_kml_export_reads_back_with_fastkml(planned: Path, tmp_path: Path) -> None:
    done = export(planned, tmp_path / "p.kml", "--format", "kml")
    assert done.returncode == 0, done.stderr
    document = kml.KML.parse(tmp_path / "p.kml")
    placemarks = list(document.features[0].features)
    names = [p.name for p in placemarks]
    assert "smoothed path" in names and "planned polyline" in names and "flown track" in names
    smoothed = next(p for p in placemarks if p.name == "smoothed path")
    coords = np.asarray(smoothed.geometry.coords)
    plan = read_plan_json(planned)
    geo = plan.scenario_spec.frame.geo.to_geodetic(plan.path)
    np.testing.assert_allclose(coords[:, 0], geo[:, 1], atol=1e-7)  # longitude first
    np.testing.assert_allclose(coords[:, 2], geo[:, 2], atol=0.01)
    areas = [p for p in placemarks if p.geometry is not None and p.geometry.geom_type == "Polygon"]
    spec = plan.scenario_spec
    assert spec.zones is not None
    assert len(areas) == len(spec.zones.items) + len(spec.threats) == 5


@pytest.mark.slow
def test_terrain_frame_is_above_the_dem_and_says_which(planned: Path, tmp_path: Path) -> None:
    done = export(planned, tmp_path / "t.plan", "--frame", "terrain")
    assert done.returncode == 0, done.stderr
    assert "white-mountains-srtm3.tif" in done.stdout
    plan = read_plan_json(planned)
    mission = build_mission(plan, frame="terrain")
    terrain = Terrain.of(plan.scenario_spec)
    # The planned waypoints (the take-off's NAV_TAKEOFF and a spiral's NAV_LOITER_TO_ALT
    # are in the terrain frame too).
    waypoints = [
        i
        for i in mission.items
        if i.frame == MavFrame.GLOBAL_TERRAIN_ALT and i.command == MavCmd.NAV_WAYPOINT
    ]
    assert len(waypoints) >= len(plan.waypoints)
    for item, (x, y, z) in zip(waypoints, plan.waypoints, strict=False):
        assert item.altitude_m == pytest.approx(z - float(terrain(x, y)), abs=1e-6)


def test_terrain_frame_without_a_dem_is_refused() -> None:
    from mission_planner.world.scenario_file import load_scenario

    paper = load_scenario(ROOT / "missions" / "paper.yaml")
    with pytest.raises(ScenarioError, match="needs a DEM") as caught:
        from mission_planner.mission.builder import build_mission_from

        build_mission_from(paper, [[0, 0, 1500.0], [3000, 4000, 1500.0]], frame="terrain")
    assert caught.value.field == "mission.altitude_frame"


@pytest.mark.parametrize("name", ["P", "mission.txt", "layers.kmz"])
def test_an_out_whose_extension_names_no_format_is_refused_naming_every_format(
    planned: Path, tmp_path: Path, name: str
) -> None:
    done = export(planned, tmp_path / name, "--firmware", "px4")
    assert done.returncode == 2, done.stdout + done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert "--out" in line and ".plan, .waypoints, .kml or .geojson, or give --format" in line
    assert list(tmp_path.iterdir()) == []
    # Named with --format, the same file name is written.
    assert export(planned, tmp_path / name, "--format", "plan").returncode == 0

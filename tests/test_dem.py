"""DEM terrain: GeoTIFFs (EPSG:4326 and UTM) and SRTM .hgt tiles with known heights,
written here, read back through a scenario; mosaics, voids, bad files; a plan over a DEM
checked against the file sampled independently."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import yaml
from affine import Affine
from hypothesis import given
from hypothesis import strategies as st
from rasterio.warp import transform as warp_transform

from mission_planner.errors import ScenarioError
from mission_planner.geo import GeoFrame
from mission_planner.world.dem import aeqd_crs, bilinear, bilinear_at, load_dem
from mission_planner.world.scenario_file import load_scenario
from mission_planner.world.terrain import Terrain

HOME = {"latitude_deg": 46.55, "longitude_deg": 7.55, "altitude_m": 900.0}


def from_origin(west: float, north: float, xsize: float, ysize: float) -> Affine:
    return Affine(xsize, 0.0, west, 0.0, -ysize, north)


def plane_lonlat(lon: Any, lat: Any) -> Any:
    """Heights linear in longitude and latitude: bilinear reading reproduces them."""
    return 800.0 + 2000.0 * (np.asarray(lon) - 7.5) + 3000.0 * (np.asarray(lat) - 46.5)


def write_geotiff_4326(path: Path, *, res_deg: float = 1 / 3600) -> None:
    west, north = 7.45, 46.65
    cols, rows = int(0.2 / res_deg), int(0.2 / res_deg)
    lon = west + res_deg * (np.arange(cols) + 0.5)
    lat = north - res_deg * (np.arange(rows) + 0.5)
    heights = plane_lonlat(lon[None, :], lat[:, None]).astype(np.float32)
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=cols,
        height=rows,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
        transform=from_origin(west, north, res_deg, res_deg),
        nodata=-9999.0,
    ) as out:
        out.write(heights, 1)


UTM = "EPSG:32632"  # zone 32 N holds 7.55 E


def plane_utm(e: Any, n: Any) -> Any:
    return 500.0 + 0.02 * (np.asarray(e) - 390000.0) + 0.03 * (np.asarray(n) - 5150000.0)


def write_geotiff_utm(path: Path, *, res_m: float = 30.0) -> None:
    x, y = warp_transform("EPSG:4326", UTM, [7.55], [46.55])
    west, north = x[0] - 8000.0, y[0] + 8000.0
    cols = rows = int(16000 / res_m)
    e = west + res_m * (np.arange(cols) + 0.5)
    n = north - res_m * (np.arange(rows) + 0.5)
    heights = plane_utm(e[None, :], n[:, None]).astype(np.float32)
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=cols,
        height=rows,
        count=1,
        dtype="float32",
        crs=UTM,
        transform=from_origin(west, north, res_m, res_m),
    ) as out:
        out.write(heights, 1)


def hgt_heights(name: str, side: int) -> np.ndarray:
    """A known function of position for tile `name` (N46E007 style): heights in metres."""
    lat0, lon0 = int(name[1:3]), int(name[4:7])
    step = 1.0 / (side - 1)
    lat = lat0 + 1 - step * np.arange(side)  # rows go south, the first at the north edge
    lon = lon0 + step * np.arange(side)
    return np.rint(1000 + 400 * (lon[None, :] - 7.5) + 600 * (lat[:, None] - 46.5))


def write_hgt(folder: Path, name: str, side: int = 1201, holes: Any = None) -> Path:
    heights = hgt_heights(name, side).astype(">i2")
    if holes is not None:
        heights[holes] = -32768
    path = folder / f"{name}.hgt"
    path.write_bytes(heights.tobytes())
    return path


def scenario_dict(dem: Any, **over: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "dem",
        "frame": {"home": dict(HOME)},
        "start": [0.0, 0.0, 1500.0],
        "goal": [3000.0, 3000.0, 1500.0],
        "terrain": {"dem": dem},
        "vehicle": {
            "cruise_speed_m_s": 45,
            "max_bank_deg": 30,
            "max_turn_deg": 60,
            "max_climb_deg": 4,
            "max_dive_deg": 6,
            "min_agl_m": 100,
            "max_altitude_m": 3000,
            "threat_margin_m": 100,
        },
        "weights": {"length": 0.5, "height": 0.3, "threat": 0.2},
        "planner": {"waypoints": 6, "population": 30, "generations": 60, "lateral_range": 1500},
        "mission": {"takeoff": {"enabled": False}},
    }
    data.update(over)
    return data


def write_scenario(folder: Path, data: dict[str, Any]) -> Path:
    path = folder / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def local_points(n: int = 200, seed: int = 0, half: float = 3000.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-half, half, size=(n, 2))


def test_the_dem_grid_is_the_local_frame_of_geo_py() -> None:
    """PROJ's azimuthal equidistant about home and geo.py's Vincenty offsets agree."""
    frame = GeoFrame(latitude_deg=46.55, longitude_deg=7.55)
    xy = local_points(50, half=20000.0)
    geo = frame.to_geodetic(np.column_stack([xy, np.zeros(len(xy))]))
    x, y = warp_transform("EPSG:4326", aeqd_crs(46.55, 7.55), geo[:, 1], geo[:, 0])
    assert np.allclose(x, xy[:, 0], atol=1e-3)
    assert np.allclose(y, xy[:, 1], atol=1e-3)


def test_geotiff_in_epsg4326_reads_its_heights(tmp_path: Path) -> None:
    write_geotiff_4326(tmp_path / "dem.tif")
    scenario = load_scenario(write_scenario(tmp_path, scenario_dict("dem.tif")))
    assert scenario.terrain.dem == (str((tmp_path / "dem.tif").resolve()),)
    terrain = Terrain.of(scenario)
    xy = local_points()
    geo = scenario.frame.geo.to_geodetic(np.column_stack([xy, np.zeros(len(xy))]))
    expected = plane_lonlat(geo[:, 1], geo[:, 0])
    assert np.allclose(terrain(xy[:, 0], xy[:, 1]), expected, atol=0.05)
    assert terrain.dem is not None and 20 < terrain.dem.step_m < 30  # 1 arc-second


def test_geotiff_in_utm_reads_its_heights(tmp_path: Path) -> None:
    write_geotiff_utm(tmp_path / "utm.tif")
    scenario = load_scenario(write_scenario(tmp_path, scenario_dict(["utm.tif"])))
    terrain = Terrain.of(scenario)
    xy = local_points(seed=1)
    geo = scenario.frame.geo.to_geodetic(np.column_stack([xy, np.zeros(len(xy))]))
    e, n = warp_transform("EPSG:4326", UTM, geo[:, 1], geo[:, 0])
    assert np.allclose(terrain(xy[:, 0], xy[:, 1]), plane_utm(e, n), atol=0.05)
    assert terrain.dem is not None and terrain.dem.step_m == pytest.approx(30.0, rel=1e-3)


@pytest.mark.parametrize("side", [1201, 3601])
def test_hgt_tiles_mosaic_across_their_seam(tmp_path: Path, side: int) -> None:
    """Two SRTM tiles side by side (7-8 E and 8-9 E), home on the seam: heights on both
    sides are the tiles' own function, the tile name giving each one's position."""
    for name in ("N46E007", "N46E008"):
        write_hgt(tmp_path, name, side)
    home = {"latitude_deg": 46.5, "longitude_deg": 8.0, "altitude_m": 1400.0}
    data = scenario_dict(["N46E007.hgt", "N46E008.hgt"], frame={"home": home})
    data["start"], data["goal"] = [-2000.0, 0.0, 2000.0], [2500.0, 1000.0, 2000.0]
    terrain = Terrain.of(load_scenario(write_scenario(tmp_path, data)))
    xy = local_points(seed=2, half=2500.0)
    geo = GeoFrame(latitude_deg=46.5, longitude_deg=8.0).to_geodetic(
        np.column_stack([xy, np.zeros(len(xy))])
    )
    expected = 1000 + 400 * (geo[:, 1] - 7.5) + 600 * (geo[:, 0] - 46.5)
    # integer heights in the file: half a metre of rounding either side
    assert np.abs(terrain(xy[:, 0], xy[:, 1]) - expected).max() < 0.6
    assert terrain.dem is not None and len(terrain.dem.sources) == 2


def test_voids_are_refused_or_filled(tmp_path: Path) -> None:
    holes = (slice(525, 532), slice(655, 665))  # near 46.56 N, 7.55 E: inside the area
    write_hgt(tmp_path, "N46E007", holes=holes)
    data = scenario_dict("N46E007.hgt")
    with pytest.raises(ScenarioError) as refused:
        load_scenario(write_scenario(tmp_path, data))
    assert refused.value.field == "terrain.dem"
    assert "no data" in str(refused.value) and "dem_voids: fill" in str(refused.value)
    data["terrain"]["dem_voids"] = "fill"
    terrain = Terrain.of(load_scenario(write_scenario(tmp_path, data)))
    assert terrain.dem is not None and terrain.dem.filled > 0
    grid = terrain.dem.heights_m
    assert np.isfinite(grid).all() and grid.min() > 900  # filled from the plane around
    lat, lon = 46 + 1 - 528 / 1200, 7 + 660 / 1200
    x, y, _ = GeoFrame(latitude_deg=46.55, longitude_deg=7.55).to_local([lat, lon, 0.0])
    assert float(terrain(x, y)) == pytest.approx(
        1000 + 400 * (lon - 7.5) + 600 * (lat - 46.5), abs=5
    )


def test_bad_hgt_name_and_size_are_refused(tmp_path: Path) -> None:
    (tmp_path / "tile.hgt").write_bytes(b"\0" * (2 * 1201 * 1201))
    with pytest.raises(ScenarioError, match="name gives its position"):
        load_dem([tmp_path / "tile.hgt"], latitude_deg=46.5, longitude_deg=7.5, core_m=(0, 0, 1, 1))
    (tmp_path / "N46E007.hgt").write_bytes(b"\0" * 1000)
    with pytest.raises(ScenarioError, match="neither an SRTM1"):
        load_dem(
            [tmp_path / "N46E007.hgt"], latitude_deg=46.5, longitude_deg=7.5, core_m=(0, 0, 1, 1)
        )


def _plan(scenario: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mission_planner", "plan", str(scenario), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.mark.parametrize(
    ("setup", "expected"),
    [
        ("missing", "no such file"),
        ("unreadable", "a text file, not a GeoTIFF or an SRTM .hgt tile"),
        ("elsewhere", "does not cover the planning area"),
    ],
)
@pytest.mark.slow
def test_a_bad_dem_exits_2_naming_the_file(tmp_path: Path, setup: str, expected: str) -> None:
    if setup == "unreadable":
        (tmp_path / "dem.tif").write_bytes(b"not a tiff at all" * 100)
    if setup == "elsewhere":
        write_geotiff_4326(tmp_path / "dem.tif")
    data = scenario_dict("dem.tif")
    if setup == "elsewhere":
        data["goal"] = [30000.0, 3000.0, 1500.0]  # 30 km east: beyond the 15 km file
    done = _plan(write_scenario(tmp_path, data), tmp_path / "out")
    assert done.returncode == 2, done.stderr
    assert "terrain.dem" in done.stderr and "dem.tif" in done.stderr
    assert expected in done.stderr
    assert "Traceback" not in done.stderr


def _source_bilinear(path: Path, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """The file's heights read with rasterio and interpolated bilinearly in its own pixel
    space: independent of the local grid the planner resamples onto."""
    from scipy.ndimage import map_coordinates

    with rasterio.open(path) as d:
        data = d.read(1).astype(float)
        inv = ~d.transform
        col = inv.a * lon + inv.b * lat + inv.c
        row = inv.d * lon + inv.e * lat + inv.f
    return np.asarray(map_coordinates(data, [row - 0.5, col - 0.5], order=1, mode="nearest"))


def hill_tiff(path: Path) -> None:
    res = 1 / 3600
    west, north = 7.45, 46.65
    n = int(0.2 / res)
    lon = west + res * (np.arange(n) + 0.5)
    lat = north - res * (np.arange(n) + 0.5)
    frame = GeoFrame(latitude_deg=46.55, longitude_deg=7.55)
    glon, glat = np.meshgrid(lon, lat)
    local = frame.to_local(np.stack([glat, glon, np.zeros_like(glat)], axis=-1))
    x, y = local[..., 0], local[..., 1]
    heights = 900 + 500 * np.exp(-(((x - 1500) / 700) ** 2) - ((y - 1500) / 700) ** 2)
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=n,
        height=n,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
        transform=from_origin(west, north, res, res),
    ) as out:
        out.write(heights.astype(np.float32), 1)


@pytest.mark.slow
def test_plan_over_a_dem_keeps_min_agl_above_the_file(tmp_path: Path) -> None:
    """A hill between start and goal: the smoothed path, sampled every 10 m, is at least
    min_agl_m above the file's own heights (read with rasterio, not through our grid)."""
    from mission_planner.mission.plan_file import read_plan_json
    from mission_planner.path.fillet import as_polyline

    hill_tiff(tmp_path / "hill.tif")
    data = scenario_dict("hill.tif")
    data["start"], data["goal"] = [0.0, 0.0, 1100.0], [3000.0, 3000.0, 1100.0]
    data["planner"] = {**data["planner"], "generations": 150, "population": 40}
    done = _plan(write_scenario(tmp_path, data), tmp_path / "out")
    assert done.returncode == 0, done.stdout + done.stderr
    plan = read_plan_json(tmp_path / "out" / "plan.json")
    path = as_polyline(plan.path_enu_m)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cuts = [np.linspace(0, 1, int(np.ceil(s / 10.0)) + 1)[:-1] for s in steps]
    dense = np.concatenate(
        [path[k] + t[:, None] * (path[k + 1] - path[k]) for k, t in enumerate(cuts)] + [path[-1:]]
    )
    geo = plan.scenario_spec.frame.geo.to_geodetic(dense)
    ground = _source_bilinear(tmp_path / "hill.tif", geo[:, 1], geo[:, 0])
    agl = dense[:, 2] - ground
    assert agl.min() >= 100.0 - 1e-6
    assert (dense[:, 2] > 1200).any()  # it did climb over the hill's shoulder or round it


def test_a_whole_tile_is_resampled_in_one_go(tmp_path: Path) -> None:
    """A margin reaching the whole tile: every node comes from the file (none left empty
    but the corners beyond its footprint), with the tile's heights."""
    write_hgt(tmp_path, "N46E007")
    grid = load_dem(
        [tmp_path / "N46E007.hgt"],
        latitude_deg=46.5,
        longitude_deg=7.5,
        core_m=(-1000, -1000, 1000, 1000),
        margin_m=200000,
    )
    x0, y0, x1, y1 = grid.extent_m
    assert x1 - x0 > 75000 and y1 - y0 > 110000
    assert grid.heights_m.min() == pytest.approx(500, abs=1)  # the south-west corner
    assert grid.heights_m.max() == pytest.approx(1500, abs=1)  # the north-east one


def test_the_scenario_copy_is_untouched(tmp_path: Path) -> None:
    write_geotiff_4326(tmp_path / "dem.tif")
    data = scenario_dict("dem.tif")
    before = copy.deepcopy(data)
    load_scenario(write_scenario(tmp_path, data))
    assert data == before


def test_the_resampled_grid_is_the_files_bilinear_and_its_edge_beyond(tmp_path: Path) -> None:
    """Every node inside the tile is the tile's own bilinear height (rasterio and scipy,
    not our kernel); a node beyond it (the margin's corners past the tile's curved
    footprint) holds the height at the tile's nearest edge pixel, so a ridge at the edge is
    not lowered by what lies past the data."""
    from mission_planner.geo import GeoFrame

    path = write_hgt(tmp_path, "N46E007")
    grid = load_dem(
        [path],
        latitude_deg=46.5,
        longitude_deg=7.95,
        core_m=(-1000, -1000, 1000, 1000),
        margin_m=200000,
    )
    rows, cols = grid.shape
    xs = grid.x0_m + grid.step_m * np.arange(0, cols, 5)
    ys = grid.y0_m + grid.step_m * np.arange(0, rows, 5)
    gx, gy = np.meshgrid(xs, ys)
    geo = GeoFrame(latitude_deg=46.5, longitude_deg=7.95).to_geodetic(
        np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=-1)
    )
    lat, lon = geo[:, 0], geo[:, 1]
    half = 0.5 / 1200  # pixel centres run from the tile's edges inwards by half a pixel
    inside = (lon >= 7.0 + half) & (lon <= 8.0 - half) & (lat >= 46.0 + half) & (lat <= 47 - half)
    beyond = (lon > 8.0 + 1e-3) | (lat > 47.0 + 1e-3) | (lat < 46.0 - 1e-3)
    assert inside.sum() > 1000 and beyond.sum() > 100
    got = grid.heights_m[::5, ::5].ravel()
    expected = _source_bilinear(path, lon, lat)  # mode="nearest": clamped to the edge
    assert np.abs(got[inside] - expected[inside]).max() < 0.01
    assert np.abs(got[beyond] - expected[beyond]).max() < 0.01


@given(
    st.integers(2, 6),
    st.integers(2, 6),
    st.integers(0, 2**32 - 1),
    st.floats(-50.0, 50.0),
    st.floats(-50.0, 50.0),
)
def test_one_points_bilinear_is_the_arrays(rows: int, cols: int, seed: int, x: float, y: float):
    """`bilinear_at` (the flight's, one point in floats) reads the grid as `bilinear` does,
    inside it and beyond its edges."""
    heights = np.random.default_rng(seed).uniform(-100.0, 3000.0, (rows, cols))
    one = bilinear_at(heights, -7.0, 3.0, 4.5, x, y)
    assert isinstance(one, float)
    assert one == pytest.approx(float(bilinear(heights, -7.0, 3.0, 4.5, x, y)), rel=1e-12, abs=1e-9)

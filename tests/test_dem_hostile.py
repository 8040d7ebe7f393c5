"""Hostile DEM files (#30), each built here with rasterio or numpy: files that make GDAL
read other files or URLs, headers that declare more than memory holds, odd tilings, file
system traps and broken georeferencing. Each is read as it should be or refused naming
the file (exit 2), never exit 3, never a hang; the memory cases run `uavplan` under an
address-space cap."""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import rasterio.shutil
from affine import Affine
from rasterio.control import GroundControlPoint
from test_dem import HOME, plane_lonlat, scenario_dict, write_geotiff_4326, write_scenario

from mission_planner.errors import ScenarioError
from mission_planner.geo import GeoFrame
from mission_planner.limits import MAX_DEM_FILES, MAX_DEM_NODES, MAX_DEM_WINDOW_PIXELS
from mission_planner.world import dem
from mission_planner.world.dem import load_dem

from helpers import ROOT

CAP_BYTES = 3 * 1024**3  # the address space the memory cases run in (a plan needs < 1.5)
WEST, NORTH, RES = 7.45, 46.65, 1 / 3600  # write_geotiff_4326's: 0.2 deg around home
SIDE = 720


def _cap() -> None:  # runs in the child, before exec
    resource.setrlimit(resource.RLIMIT_AS, (CAP_BYTES, CAP_BYTES))


def uavplan(*argv: str, capped: bool = False) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mission_planner", *argv],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
        timeout=300,  # a hang fails here, it does not stall the suite
        preexec_fn=_cap if capped else None,
    )


def quick(dem_files: Any, **terrain: Any) -> dict[str, Any]:
    """test_dem's scenario over `dem_files`, with a planner that takes seconds."""
    data = scenario_dict(dem_files)
    data["terrain"].update(terrain)
    data["planner"] = {**data["planner"], "population": 12, "generations": 8}
    return data


def plan(folder: Path, data: dict[str, Any], *, capped: bool = False) -> Any:
    return uavplan(
        "plan", str(write_scenario(folder, data)), "--out", str(folder / "out"), capped=capped
    )


def refused(
    done: subprocess.CompletedProcess[str], *expected: str, out: Path | None = None
) -> None:
    """Exit 2, one line on stderr holding each of `expected`; nothing written to `out`."""
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for text in expected:
        assert text in lines[0], lines[0]
    if out is not None:
        assert not (out / "plan.json").exists()


def read_local(path: Path, **over: Any) -> dem.DemGrid:
    """`path` read as the DEM of a plan from home over (-1, -1) to (3, 3) km."""
    args: dict[str, Any] = {
        "latitude_deg": HOME["latitude_deg"],
        "longitude_deg": HOME["longitude_deg"],
        "core_m": (-1000.0, -1000.0, 3000.0, 3000.0),
    }
    args.update(over)
    return load_dem([path], **args)


def geotiff(
    path: Path,
    data: np.ndarray | None = None,
    *,
    transform: Affine | None = None,
    crs: str | None = "EPSG:4326",
    **profile: Any,
) -> Path:
    """A GeoTIFF of `data` (bands first, or one band), by default write_geotiff_4326's
    place and pixel; `profile` passes to rasterio (dtype, nodata, tiling...)."""
    if data is None:
        data = np.full((SIDE, SIDE), 900.0, dtype=profile.get("dtype", "float32"))
    bands = data if data.ndim == 3 else data[None]
    options: dict[str, Any] = {
        "driver": "GTiff",
        "count": bands.shape[0],
        "height": bands.shape[1],
        "width": bands.shape[2],
        "dtype": str(bands.dtype),
        "crs": crs,
        "transform": transform or Affine(RES, 0.0, WEST, 0.0, -RES, NORTH),
    }
    options.update(profile)
    with rasterio.open(path, "w", **options) as out:
        out.write(bands)
    return path


# ------------------------------------------------------------ files that read other files


def vrt(target: str, *, raw: bool) -> str:
    """A VRT over `target`: a raw band reading its bytes as pixels, or a simple source."""
    geo = f"<SRS>EPSG:4326</SRS><GeoTransform>{WEST}, 0.002, 0, {NORTH}, 0, -0.002</GeoTransform>"
    if raw:
        band = (
            '<VRTRasterBand dataType="Byte" band="1" subClass="VRTRawRasterBand">'
            f'<SourceFilename relativetoVRT="0">{target}</SourceFilename>'
            "<ImageOffset>0</ImageOffset><PixelOffset>1</PixelOffset><LineOffset>0</LineOffset>"
            "</VRTRasterBand>"
        )
    else:
        band = (
            '<VRTRasterBand dataType="Float32" band="1"><SimpleSource>'
            f'<SourceFilename relativeToVRT="0">{target}</SourceFilename>'
            "<SourceBand>1</SourceBand></SimpleSource></VRTRasterBand>"
        )
    return f'<VRTDataset rasterXSize="100" rasterYSize="100">{geo}{band}</VRTDataset>\n'


@pytest.mark.parametrize("name", ["dem.vrt", "dem.tif"])
@pytest.mark.slow
def test_a_vrt_over_a_system_file_is_refused_by_name(tmp_path: Path, name: str) -> None:
    """A VRT whose raw band reads /etc/passwd was planned over (its bytes as heights);
    named .vrt or disguised as .tif, it is refused as what it is."""
    (tmp_path / name).write_text(vrt("/etc/passwd", raw=True))
    done = plan(tmp_path, quick(name))
    refused(
        done,
        "terrain.dem",
        str(tmp_path / name),
        "a GDAL virtual raster (VRT",
        "not a GeoTIFF or an SRTM .hgt tile",
        out=tmp_path / "out",
    )


class Listener:
    """A TCP listener on 127.0.0.1 that only counts the connections that arrived."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]

    def url(self, name: str) -> str:
        return f"http://127.0.0.1:{self.port}/{name}"

    def connections(self) -> int:
        """Connections queued since it opened (the kernel completes them unaccepted)."""
        self.sock.settimeout(0.5)
        count = 0
        try:
            while True:
                conn, _ = self.sock.accept()
                conn.close()
                count += 1
        except TimeoutError:
            return count

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def listener() -> Any:
    server = Listener()
    yield server
    server.close()


@pytest.mark.slow
def test_a_vrt_of_a_url_makes_no_request(tmp_path: Path, listener: Listener) -> None:
    """A VRT wrapping /vsicurl/ made HTTP requests before failing with exit 3; now GDAL
    never opens it, and nothing reaches the listener."""
    (tmp_path / "dem.vrt").write_text(vrt("/vsicurl/" + listener.url("dem.tif"), raw=False))
    done = plan(tmp_path, quick("dem.vrt"))
    refused(done, str(tmp_path / "dem.vrt"), "a GDAL virtual raster (VRT", out=tmp_path / "out")
    assert listener.connections() == 0


@pytest.mark.parametrize(
    "name",
    [
        "/vsicurl/{url}",
        "/vsizip//vsicurl/{url}/dem.tif",
        "GTIFF_RAW:/etc/passwd",
        'NETCDF:"dem.nc":z',
        "HDF5:/etc/passwd://z",
    ],
)
@pytest.mark.slow
def test_gdal_names_are_not_files(tmp_path: Path, listener: Listener, name: str) -> None:
    """GDAL's virtual file systems and connection strings, given as terrain.dem: refused
    as such, GDAL never given the name (nothing reaches the listener)."""
    done = plan(tmp_path, quick(name.format(url=listener.url("dem.tif"))))
    refused(done, "terrain.dem", "a GDAL virtual path or connection string", out=tmp_path / "out")
    assert listener.connections() == 0


def ascii_grid(folder: Path) -> Path:
    """An Esri ASCII grid with a .prj beside it: GDAL placed it by its sidecar."""
    geotiff(folder / "src.tif")
    path = folder / "dem.asc"
    with rasterio.open(folder / "src.tif") as src:
        rasterio.shutil.copy(src, path, driver="AAIGrid")
    return path


def png(folder: Path) -> Path:
    geotiff(folder / "src.tif", np.full((SIDE, SIDE), 200, dtype="uint8"))
    path = folder / "dem.png"
    with rasterio.open(folder / "src.tif") as src:
        rasterio.shutil.copy(src, path, driver="PNG")  # writes dem.png.aux.xml for its place
    return path


def envi(folder: Path) -> Path:
    """ENVI: raw pixels in one file, what they are in a .hdr beside it."""
    geotiff(folder / "src.tif")
    path = folder / "dem.bin"
    with rasterio.open(folder / "src.tif") as src:
        rasterio.shutil.copy(src, path, driver="ENVI")
    return path


@pytest.mark.parametrize(
    ("build", "kind"),
    [(ascii_grid, "an ASCII grid"), (png, "a PNG image"), (envi, "a file of unknown format")],
)
def test_other_formats_are_refused_as_what_they_are(
    tmp_path: Path, build: Callable[[Path], Path], kind: str
) -> None:
    """Formats GDAL reads with their sidecar files (these were all planned over): refused,
    the file and what it seems to be named."""
    path = build(tmp_path)
    with pytest.raises(ScenarioError) as error:
        read_local(path)
    assert error.value.field == "terrain.dem"
    assert str(path) in str(error.value) and kind in str(error.value)
    assert "not a GeoTIFF" in str(error.value)


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # its writing
def test_sidecar_files_are_not_read(tmp_path: Path) -> None:
    """A GeoTIFF without a CRS beside a .aux.xml giving one, and one without a geotransform
    beside a world file (.tfw): GDAL took both from the sidecars; now neither is read."""
    no_crs = geotiff(tmp_path / "nocrs.tif", crs=None)
    (tmp_path / "nocrs.tif.aux.xml").write_text(
        "<PAMDataset><SRS>EPSG:4326</SRS></PAMDataset>\n", encoding="utf-8"
    )
    with pytest.raises(ScenarioError, match="has no coordinate reference system"):
        read_local(no_crs)
    no_place = tmp_path / "noplace.tif"
    with rasterio.open(
        no_place,
        "w",
        driver="GTiff",
        width=SIDE,
        height=SIDE,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
    ) as out:
        out.write(np.full((1, SIDE, SIDE), 900.0, dtype="float32"))
    world = [RES, 0.0, 0.0, -RES, WEST + RES / 2, NORTH - RES / 2]
    (tmp_path / "noplace.tfw").write_text("\n".join(repr(v) for v in world) + "\n")
    with pytest.raises(ScenarioError, match="no usable geotransform"):
        read_local(no_place)


HGT_TILES = [("N46E007", 1201), ("S01W072", 3601), ("N00E000", 1201), ("S90W180", 1201)]


@pytest.mark.parametrize(("name", "side"), HGT_TILES)
@pytest.mark.slow
def test_an_srtm_tile_reads_as_gdal_reads_it(tmp_path: Path, name: str, side: int) -> None:
    """SRTM tiles are read by us (never given to GDAL): the same georeferencing, to the
    bit, and the same heights and voids as GDAL's SRTMHGT driver gives."""
    rng = np.random.default_rng(side)
    samples = rng.integers(-500, 4000, size=(side, side)).astype(">i2")
    samples[10:20, 30:35] = dem.HGT_VOID
    path = tmp_path / f"{name}.hgt"
    path.write_bytes(samples.tobytes())
    ours = dem._open_hgt(path)
    with rasterio.open(path) as gdal:
        assert gdal.driver == "SRTMHGT"
        assert tuple(ours.transform) == tuple(gdal.transform)
        assert ours.crs == gdal.crs
        assert (ours.width, ours.height) == (gdal.width, gdal.height)
        theirs = gdal.read(1, masked=True).astype(np.float64).filled(np.nan)
    np.testing.assert_array_equal(ours.read((0, side), (0, side)), theirs)


def test_an_srtm_tile_off_the_earth_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "N95E007.hgt"
    path.write_bytes(b"\0" * (2 * 1201 * 1201))
    with pytest.raises(
        ScenarioError, match="no SRTM tile has its south-west corner at latitude 95"
    ):
        read_local(path)


# ------------------------------------------------------------------------------- memory


def sparse_geotiff(path: Path, side: int, dtype: str, res: float, **profile: Any) -> Path:
    """A tiled GeoTIFF of side x side pixels centred on home, no tile written: a few kB
    on disk, whatever it declares."""
    west = HOME["longitude_deg"] - side * res / 2
    north = HOME["latitude_deg"] + side * res / 2
    options: dict[str, Any] = {
        "driver": "GTiff",
        "width": side,
        "height": side,
        "count": 1,
        "dtype": dtype,
        "crs": "EPSG:4326",
        "transform": Affine(res, 0.0, west, 0.0, -res, north),
        "tiled": True,
        "blockxsize": 256,
        "blockysize": 256,
        "compress": "deflate",
        "sparse_ok": True,
    }
    options.update(profile)
    with rasterio.open(path, "w", **options):
        pass
    return path


@pytest.mark.slow
def test_a_huge_sparse_geotiff_is_refused_by_plan_check_and_export(tmp_path: Path) -> None:
    """60000 x 60000 float32 in a few kB: `plan` allocated 16.2 GiB for it, `check` and
    `export` of a plan.json over it 20.7 GiB. Refused from its header, in a 3 GiB space."""
    big = sparse_geotiff(tmp_path / "big.tif", 60000, "float32", 1e-5)
    assert big.stat().st_size < 2 * 1024**2
    expected = ("terrain.dem", str(big), "declares 60000 x 60000 pixels of float32")
    refused(plan(tmp_path, quick("big.tif"), capped=True), *expected, out=tmp_path / "out")
    # A plan.json over a DEM that has since become the huge file: check and export read it.
    write_geotiff_4326(tmp_path / "dem.tif")
    first = plan(tmp_path, quick("dem.tif"))
    assert first.returncode in (0, 1), first.stderr
    plan_json = tmp_path / "out" / "plan.json"
    os.replace(big, tmp_path / "dem.tif")
    expected = ("terrain.dem", str(tmp_path / "dem.tif"), "declares 60000 x 60000 pixels")
    refused(uavplan("check", str(plan_json), capped=True), *expected)
    kml = tmp_path / "plan.kml"
    refused(uavplan("export", str(plan_json), "--out", str(kml), capped=True), *expected)
    assert not kml.exists()


@pytest.mark.slow
def test_only_the_window_under_the_grid_is_read(tmp_path: Path) -> None:
    """16000 x 16000 int16 (488 MB declared, within the limit; read whole with its mask
    and float copies it took some 4.6 GB): only the pixels under the grid are read, and
    the plan is made in a 3 GiB space."""
    sparse_geotiff(tmp_path / "wide.tif", 16000, "int16", 1 / 3600)
    done = plan(tmp_path, quick("wide.tif"), capped=True)
    assert done.returncode in (0, 1), done.stderr
    assert (tmp_path / "out" / "plan.json").exists()


@pytest.mark.slow
def test_a_window_past_the_limit_is_refused(tmp_path: Path) -> None:
    """The same file under a 100 km margin: 47 M pixels to read, refused before reading."""
    sparse_geotiff(tmp_path / "wide.tif", 16000, "int16", 1 / 3600)
    data = quick("wide.tif", dem_margin_m=100000, dem_spacing_m=100)
    refused(
        plan(tmp_path, data, capped=True),
        "terrain.dem",
        str(tmp_path / "wide.tif"),
        f"more than the {MAX_DEM_WINDOW_PIXELS:,} read from one file",
        out=tmp_path / "out",
    )


@pytest.mark.slow
def test_a_grid_of_too_many_nodes_is_refused_naming_the_spacing(tmp_path: Path) -> None:
    """dem_spacing_m: 1 over the planning area and its 2 km margin: 83 M nodes (some
    4 GB of grids), refused before any is allocated, naming the field and the limit."""
    write_geotiff_4326(tmp_path / "dem.tif")
    refused(
        plan(tmp_path, quick("dem.tif", dem_spacing_m=1), capped=True),
        "terrain.dem_spacing_m",
        f"nodes, more than {MAX_DEM_NODES:,}",
        "set terrain.dem_spacing_m to at least",
        out=tmp_path / "out",
    )


def test_one_huge_strip_is_refused(tmp_path: Path) -> None:
    """A 6000 x 6000 int16 file in one compressed strip: any pixel decodes all 72 MB."""
    path = geotiff(
        tmp_path / "strip.tif",
        np.zeros((6000, 6000), dtype="int16"),
        transform=Affine(RES / 8, 0.0, WEST, 0.0, -RES / 8, NORTH),
        blockysize=6000,
        compress="deflate",
    )
    with pytest.raises(ScenarioError, match=r"blocks \(strips or tiles\) of 6000 x 6000 pixels"):
        read_local(path)


def test_tiles_reaching_far_past_the_window_are_refused(tmp_path: Path) -> None:
    """77824 x 16 float32 (5 MB declared) in tiles of 4096 x 4096 (64 MB each, within the
    block limit): reading its one row of tiles decodes 18 or 19 of them, over 1.1 GB."""
    path = sparse_geotiff(
        tmp_path / "overhang.tif",
        77824,
        "float32",
        1e-6,
        height=16,
        transform=Affine(1e-6, 0.0, 7.52, 0.0, -0.006, 46.6),  # x -2.3 to 3.6 km of home
        blockxsize=4096,
        blockysize=4096,
    )
    core = (-2200.0, -500.0, 3500.0, 500.0)
    with pytest.raises(
        ScenarioError, match=r"in 1[89] blocks of 4096 x 4096 pixels, 1,[12]\d\d MB"
    ):
        read_local(path, spacing_m=20.0, core_m=core, margin_m=0.0)


def test_at_most_max_dem_files(tmp_path: Path) -> None:
    path = tmp_path / "dem.tif"
    write_geotiff_4326(path)
    with pytest.raises(ScenarioError, match=f"more than the {MAX_DEM_FILES}"):
        load_dem(
            [path] * (MAX_DEM_FILES + 1),
            latitude_deg=46.55,
            longitude_deg=7.55,
            core_m=(0.0, 0.0, 1.0, 1.0),
        )


def test_voids_too_large_to_fill_are_refused(tmp_path: Path) -> None:
    """dem_voids: fill of a void 7 km across on a 5 m grid (2 M void nodes): GDAL's fill
    costs about the void's area times its width (here some 10^9 steps, an hour); refused,
    named, before it starts."""
    data = np.full((SIDE, SIDE), 900.0, dtype="float32")
    data[214:441, 243:571] = -9999.0  # x and y from -2.5 to 4.5 km: the planning area
    path = geotiff(tmp_path / "void.tif", data, nodata=-9999.0)
    with pytest.raises(ScenarioError, match="too large to fill by interpolation") as error:
        read_local(path, voids="fill", spacing_m=5.0)
    assert error.value.field == "terrain.dem_voids"
    assert "void.tif" in str(error.value)


# ------------------------------------------------------------------ the file system


@pytest.mark.slow
def test_a_fifo_named_as_the_dem_is_refused_without_a_hang(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "dem.tif")
    refused(
        plan(tmp_path, quick("dem.tif")),
        "terrain.dem",
        str(tmp_path / "dem.tif"),
        "a FIFO (named pipe), expected a regular file",
        out=tmp_path / "out",
    )


def symlink_loop(folder: Path) -> Path:
    """loop.tif -> a -> dem.tif -> loop.tif."""
    (folder / "a").symlink_to("dem.tif")
    (folder / "loop.tif").symlink_to("a")
    (folder / "dem.tif").symlink_to("loop.tif")
    return folder / "loop.tif"


@pytest.mark.slow
def test_a_symlink_loop_named_by_the_scenario_is_refused(tmp_path: Path) -> None:
    """(The scenario's loader makes the name absolute first, for plan.json too: geo_input
    must leave a loop for the reader to refuse, not resolve it.)"""
    loop = symlink_loop(tmp_path)
    refused(
        plan(tmp_path, quick("loop.tif")),
        "terrain.dem",
        str(loop),
        "a symbolic link that loops",
        out=tmp_path / "out",
    )


@pytest.mark.slow
def test_a_symlink_loop_a_plan_json_names_is_refused(tmp_path: Path) -> None:
    """`check` of a plan.json whose DEM has since become a link that loops."""
    write_geotiff_4326(tmp_path / "dem.tif")
    assert plan(tmp_path, quick("dem.tif")).returncode in (0, 1)
    (tmp_path / "dem.tif").unlink()
    symlink_loop(tmp_path)
    refused(
        uavplan("check", str(tmp_path / "out" / "plan.json")),
        "terrain.dem",
        str(tmp_path / "dem.tif"),
        "a symbolic link that loops",
    )


# ------------------------------------------------------- headers, data and georeferencing


def truncated(folder: Path, keep: int | None) -> Path:
    """write_geotiff_4326's file cut to `keep` bytes (None: to half of them)."""
    write_geotiff_4326(folder / "dem.tif")
    raw = (folder / "dem.tif").read_bytes()
    (folder / "dem.tif").write_bytes(raw[: len(raw) // 2 if keep is None else keep])
    return folder / "dem.tif"


def rotated_plane(folder: Path, b: float, d: float) -> Path:
    """Heights plane_lonlat at each pixel's centre under a rotated or sheared transform
    (bilinear reading reproduces a plane exactly, whatever the pixel grid)."""
    t = Affine(RES, b, WEST, d, -RES, NORTH)
    cols, rows = np.meshgrid(np.arange(SIDE) + 0.5, np.arange(SIDE) + 0.5)
    lon, lat = t.a * cols + t.b * rows + t.c, t.d * cols + t.e * rows + t.f
    return geotiff(folder / "dem.tif", plane_lonlat(lon, lat).astype(np.float64), transform=t)


def with_voids(folder: Path, nodata: float) -> Path:
    data = np.full((SIDE, SIDE), 900.0, dtype="float32")
    data[355:365, 330:340] = nodata  # some 600 m west of home: in the planning area
    return geotiff(folder / "dem.tif", data, nodata=nodata)


def constant(folder: Path, dtype: str, value: Any) -> Path:
    return geotiff(folder / "dem.tif", np.full((SIDE, SIDE), value, dtype=dtype))


def a_pixel(folder: Path, value: float, *, dtype: str = "float32") -> Path:
    data = np.full((SIDE, SIDE), 900, dtype=dtype)
    data[360, 400] = value
    return geotiff(folder / "dem.tif", data)


def with_gcps(folder: Path) -> Path:
    path = folder / "dem.tif"
    gcps = [
        GroundControlPoint(row=0, col=0, x=WEST, y=NORTH),
        GroundControlPoint(row=0, col=SIDE, x=WEST + 0.2, y=NORTH),
        GroundControlPoint(row=SIDE, col=0, x=WEST, y=NORTH - 0.2),
    ]
    with rasterio.open(
        path, "w", driver="GTiff", width=SIDE, height=SIDE, count=1, dtype="float32"
    ) as out:
        out.write(np.full((1, SIDE, SIDE), 900.0, dtype="float32"))
        out.gcps = (gcps, rasterio.crs.CRS.from_epsg(4326))
    return path


REFUSED: list[tuple[str, Callable[[Path], Path], str]] = [
    ("truncated pixels", lambda f: truncated(f, None), "a truncated or corrupt GeoTIFF"),
    ("truncated header", lambda f: truncated(f, 16), "a TIFF that GDAL cannot open"),
    ("no CRS", lambda f: geotiff(f / "dem.tif", crs=None), "no coordinate reference system"),
    ("complex", lambda f: constant(f, "complex64", 900), "its samples are complex64"),
    ("two bands", lambda f: geotiff(f / "dem.tif", np.ones((2, 9, 9), "f4")), "2 bands"),
    ("inf pixel", lambda f: a_pixel(f, np.inf), "holds inf, not a height"),
    ("undeclared no data", lambda f: a_pixel(f, -9999.0), "holds -9999, not a height"),
    ("int64 pixel", lambda f: a_pixel(f, 2**40, dtype="int64"), "not a height"),
    (
        "1e-9 degree pixels",
        lambda f: geotiff(f / "dem.tif", transform=Affine(1e-9, 0, 7.55, 0, -1e-9, 46.55)),
        "does not cover the planning area",
    ),
    (
        "1e9 m pixels",
        lambda f: geotiff(
            f / "dem.tif", crs="EPSG:32632", transform=Affine(1e9, 0, -1e11, 0, -1e9, 1e11)
        ),
        "cannot be placed around home",
    ),
    (
        "1e9 degree pixels",
        lambda f: geotiff(f / "dem.tif", transform=Affine(1e9, 0, -1e11, 0, -1e9, 1e11)),
        "cannot be placed around home",
    ),
    (
        "no geotransform",
        lambda f: geotiff(f / "dem.tif", transform=Affine.identity()),
        "geotransform",
    ),
    ("control points", with_gcps, "no usable geotransform"),
    (
        "degenerate",
        lambda f: geotiff(f / "dem.tif", transform=Affine(RES, RES, WEST, RES, RES, NORTH)),
        "degenerate",
    ),
    ("NaN no data", lambda f: with_voids(f, np.nan), "no data at"),
    ("inf no data", lambda f: with_voids(f, np.inf), "no data at"),
]


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # the writing
@pytest.mark.parametrize(("label", "build", "expected"), REFUSED, ids=[r[0] for r in REFUSED])
def test_bad_rasters_are_refused_naming_the_file(
    tmp_path: Path, label: str, build: Callable[[Path], Path], expected: str
) -> None:
    path = build(tmp_path)
    with pytest.raises(ScenarioError) as error:
        read_local(path)
    assert error.value.field == "terrain.dem"
    assert expected in str(error.value)
    assert path.name in str(error.value)


@pytest.mark.slow
def test_bad_rasters_exit_2_from_the_command_line(tmp_path: Path) -> None:
    """A sample of the table through `uavplan plan` (the table runs in process): exit 2,
    one line, the file named."""
    for label, build, expected in REFUSED[:2] + REFUSED[9:10]:
        folder = tmp_path / label.replace(" ", "-")
        folder.mkdir()
        build(folder)
        refused(plan(folder, quick("dem.tif")), str(folder / "dem.tif"), expected)


@pytest.mark.parametrize(("b", "d"), [(RES / 10, RES / 10), (RES / 5, 0.0), (0.0, -RES / 7)])
def test_a_rotated_or_sheared_geotransform_reads_its_heights(
    tmp_path: Path, b: float, d: float
) -> None:
    grid = read_local(rotated_plane(tmp_path, b, d), margin_m=0.0)
    frame = GeoFrame(latitude_deg=46.55, longitude_deg=7.55)
    rows, cols = grid.shape
    gx, gy = np.meshgrid(
        grid.x0_m + grid.step_m * np.arange(cols), grid.y0_m + grid.step_m * np.arange(rows)
    )
    geo = frame.to_geodetic(np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=-1))
    expected = plane_lonlat(geo[:, 1], geo[:, 0]).reshape(gx.shape)
    assert np.abs(grid.heights_m - expected).max() < 0.01
    assert 20 < grid.step_m < 32


@pytest.mark.parametrize("nodata", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_no_data_are_voids_that_fill(tmp_path: Path, nodata: float) -> None:
    grid = read_local(with_voids(tmp_path, nodata), voids="fill")
    assert grid.filled > 0
    assert np.isfinite(grid.heights_m).all()
    assert np.allclose(grid.heights_m, 900.0)


@pytest.mark.parametrize(
    ("dtype", "value"),
    [("int8", -100), ("uint8", 200), ("uint16", 4000), ("int32", 8000), ("float64", 1234.5)],
)
def test_every_real_sample_type_reads_its_heights(tmp_path: Path, dtype: str, value: float) -> None:
    grid = read_local(constant(tmp_path, dtype, value))
    assert np.all(grid.heights_m == value)

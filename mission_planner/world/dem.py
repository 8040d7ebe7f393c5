"""Digital elevation models: GeoTIFF (any CRS GDAL can transform) and SRTM `.hgt` tiles,
read with rasterio, mosaicked and resampled once onto a regular local-metre grid.

The grid is in the project's local frame (`mission_planner.geo`: x east, y north, the
geodesic offset from home, i.e. an azimuthal-equidistant projection about home on WGS-84),
so everything downstream (the planner's raster, the checks, the flight's ground) reads the
same nodes with the one `bilinear` (below). Loading is the only file access; the result is
cached per process, since every stage asks `Terrain.of(scenario)` for it.

A DEM file is hostile until read: only a GeoTIFF (known by its magic bytes, opened by
GDAL's GTiff driver alone, with no sidecar file and no network) or an SRTM tile (known by
its name and exact size, read by us) is read; what its header declares is bounded before
anything is allocated by it, and only the window of pixels under the grid is read
(`mission_planner.limits`, docs/limits.md).
"""

from __future__ import annotations

import math
import os
import re
import stat
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, NoReturn

import numpy as np
from affine import Affine
from numba import njit
from numpy.typing import ArrayLike, NDArray
from rasterio._err import CPLE_BaseError  # what GDAL's errors are raised as

from mission_planner.errors import ScenarioError
from mission_planner.fileio import read_bytes_limited, regular_input
from mission_planner.limits import (
    MAX_ALTITUDE_M,
    MAX_DEM_BLOCK_BYTES,
    MAX_DEM_FILES,
    MAX_DEM_FILL_WORK,
    MAX_DEM_NODES,
    MAX_DEM_RASTER_BYTES,
    MAX_DEM_WINDOW_PIXELS,
    MIN_ALTITUDE_M,
)

Array = NDArray[np.float64]
Voids = Literal["refuse", "fill"]

# SRTM tiles: 1 x 1 degree, named by their south-west corner; 1 or 3 arc-seconds.
HGT_NAME = re.compile(r"^([NS])(\d{2})([EW])(\d{3})(?:\.SRTMGL[13])?\.hgt$", re.IGNORECASE)
HGT_SIDES = {3601: 1, 1201: 3}  # samples per side -> arc-seconds
HGT_VOID = -32768
DEFAULT_MARGIN_M = 2000.0


@dataclass(frozen=True, kw_only=True, eq=False)
class DemGrid:
    """Heights above mean sea level (m) on nodes `step_m` apart, rows going north and
    columns east, node [0, 0] at (x0_m, y0_m) in the local frame. `sources` are the files
    it was read from, `filled` the number of nodes that had no data and were filled."""

    x0_m: float
    y0_m: float
    step_m: float
    heights_m: Array
    sources: tuple[str, ...]
    filled: int = 0
    voids: Voids = "refuse"

    @property
    def shape(self) -> tuple[int, int]:
        rows, cols = self.heights_m.shape
        return rows, cols

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the nodes."""
        rows, cols = self.heights_m.shape
        return (
            self.x0_m,
            self.y0_m,
            self.x0_m + (cols - 1) * self.step_m,
            self.y0_m + (rows - 1) * self.step_m,
        )

    def __call__(self, x_m: ArrayLike, y_m: ArrayLike) -> Array:
        return bilinear(self.heights_m, self.x0_m, self.y0_m, self.step_m, x_m, y_m)

    def height_at(self, x_m: float, y_m: float) -> float:
        """One point's height, as `__call__` reads it (`bilinear_at`)."""
        return bilinear_at(self.heights_m, self.x0_m, self.y0_m, self.step_m, x_m, y_m)

    def describe(self) -> str:
        """Which DEM the heights come from, for mission files and messages."""
        names = ", ".join(Path(s).name for s in self.sources)
        return f"{names} (resampled to {self.step_m:.1f} m around home)"


def bilinear(
    heights: NDArray[np.float64],
    x0: float,
    y0: float,
    step: float,
    x: ArrayLike,
    y: ArrayLike,
) -> NDArray[np.float64]:
    """Bilinear interpolation of a grid of `heights` (rows go north, columns east) whose
    node [0, 0] is at (x0, y0) and whose nodes are `step` apart, in the same unit as x, y;
    outside the grid the edge value holds. The one interpolation of a height grid: the
    terrain's own grid and the planner's raster use it (the kernel mirrors it)."""
    rows, cols = heights.shape
    gx = np.clip((np.asarray(x, dtype=float) - x0) / step, 0.0, cols - 1.0)
    gy = np.clip((np.asarray(y, dtype=float) - y0) / step, 0.0, rows - 1.0)
    i0 = np.minimum(gx.astype(np.intp), cols - 2)
    j0 = np.minimum(gy.astype(np.intp), rows - 2)
    corners = heights[j0, i0], heights[j0, i0 + 1], heights[j0 + 1, i0], heights[j0 + 1, i0 + 1]
    return np.asarray(_blend(*corners, gx - i0, gy - j0))


def bilinear_at(
    heights: NDArray[np.float64], x0: float, y0: float, step: float, x: float, y: float
) -> float:
    """`bilinear` at one point, in plain floats: the flight reads the ground under the
    aircraft every control period, where numpy's cost per call on a scalar is tens of
    microseconds."""
    rows, cols = heights.shape
    gx = min(max((x - x0) / step, 0.0), cols - 1.0)
    gy = min(max((y - y0) / step, 0.0), rows - 1.0)
    i0, j0 = min(int(gx), cols - 2), min(int(gy), rows - 2)
    at = heights.item
    corners = at(j0, i0), at(j0, i0 + 1), at(j0 + 1, i0), at(j0 + 1, i0 + 1)
    return float(_blend(*corners, gx - i0, gy - j0))


def _blend(h00: Any, h10: Any, h01: Any, h11: Any, fx: Any, fy: Any) -> Any:
    """A cell's corner heights (west-south, east-south, west-north, east-north) blended at
    the fractions (fx, fy) across it: arrays or floats."""
    return (h00 * (1 - fx) + h10 * fx) * (1 - fy) + (h01 * (1 - fx) + h11 * fx) * fy


def aeqd_crs(latitude_deg: float, longitude_deg: float) -> Any:
    """The local frame as a CRS: azimuthal equidistant about home on WGS-84 (PROJ computes
    it with exact geodesics, as `mission_planner.geo` does with Vincenty's formulae)."""
    from rasterio.crs import CRS

    return CRS.from_proj4(
        f"+proj=aeqd +lat_0={latitude_deg!r} +lon_0={longitude_deg!r} +x_0=0 +y_0=0 "
        "+datum=WGS84 +units=m +no_defs"
    )


def _fail(message: str, *, field: str = "terrain.dem") -> ScenarioError:
    # Named for the scenario that asked by load_dem (the cache is shared between them).
    return ScenarioError(message, path="<scenario>", field=field)


# GDAL as the DEM reader uses it: no sidecar file looked for or read (.aux.xml, .ovr,
# .msk, world files: a directory is taken as empty, PAM is off), georeferencing from the
# TIFF's own tags only, no network (no /vsicurl/ name has an allowed extension, no retry,
# short timeouts; PROJ's grid downloads off, as they are by default), and a block cache
# of a few blocks. Above all GDAL never sees a name we were given: it opens the descriptor
# we opened and checked (/proc/self/fd/N), with the GTiff driver only, and a GeoTIFF
# names no other file.
GDAL_OPTIONS: dict[str, str | int] = {
    "GDAL_DISABLE_READDIR_ON_OPEN": "EMPTY_DIR",
    "GDAL_PAM_ENABLED": "NO",
    "GDAL_GEOREF_SOURCES": "INTERNAL",
    "CPL_VSIL_CURL_ALLOWED_EXTENSIONS": ".uavplan-reads-no-url",
    "GDAL_HTTP_MAX_RETRY": "0",
    "GDAL_HTTP_TIMEOUT": "1",
    "GDAL_HTTP_CONNECTTIMEOUT": "1",
    "PROJ_NETWORK": "OFF",
    "GDAL_CACHEMAX": 4 * MAX_DEM_BLOCK_BYTES,
}
_READ_BYTES = 2 * MAX_DEM_BLOCK_BYTES  # decoded blocks one read asks GDAL for (half its cache)

# Classic TIFF and BigTIFF, little- and big-endian: the only files given to GDAL.
TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
# What a file that is not a TIFF seems to be, for the message (first bytes -> kind).
_OTHER_FORMATS = (
    (b"CDF\x01", "a netCDF file"),
    (b"CDF\x02", "a netCDF file"),
    (b"\x89HDF\r\n\x1a\n", "an HDF5 (or netCDF-4) file"),
    (b"\x0e\x03\x13\x01", "an HDF4 file"),
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"\x00\x00\x00\x0cjP  ", "a JPEG 2000 image"),
    (b"PK\x03\x04", "a zip archive"),
    (b"\x1f\x8b", "a gzip file"),
    (b"SQLite format 3\x00", "an SQLite database (GeoPackage?)"),
)
# A GDAL name that is no file: a virtual file system (/vsicurl/, /vsizip/, ...) or a
# driver's connection string (GTIFF_RAW:, NETCDF:"f":v, HDF5:, WMS:, ...).
_GDAL_NAME = re.compile(r"(^|/)(vsi[a-z0-9_]*/|[A-Za-z][A-Za-z0-9_]*:)")


def _kind_of(head: bytes) -> str:
    """What a file whose first bytes are `head` seems to be (it is not a TIFF)."""
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if b"<VRTDataset" in head:
        return "a GDAL virtual raster (VRT: XML naming other files or URLs to read)"
    if text.startswith(b"<"):
        return "an XML or HTML file"
    for magic, kind in _OTHER_FORMATS:
        if head.startswith(magic):
            return kind
    if text[:5].lower() == b"ncols":
        return "an ASCII grid (.asc)"
    if not head:
        return "an empty file"
    if all(32 <= b < 127 or b in b"\t\r\n" for b in head[:512]):
        return "a text file"
    return "a file of unknown format"


class _Raster:
    """One DEM file, open: where its pixels are (crs, transform, width, height) and their
    heights, read by window. Pixel (r, c) holds the height at its centre."""

    path: str
    crs: Any
    transform: Affine
    width: int
    height: int

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) in the file's CRS: rasterio's, for a rotated
        transform the box around its four corners."""
        t, w, h = self.transform, self.width, self.height
        if t.b == 0 and t.d == 0:
            return (t.c, t.f + t.e * h, t.c + t.a * w, t.f)
        xs, ys = zip(*(_apply(t, x, y) for x, y in ((0, 0), (w, 0), (0, h), (w, h))), strict=True)
        return (min(xs), min(ys), max(xs), max(ys))

    def read(self, rows: tuple[int, int], cols: tuple[int, int]) -> Array:
        """Heights (m) of pixels [rows) x [cols), NaN where the file has no data; refused
        beyond MAX_DEM_WINDOW_PIXELS, and for a height no terrain has."""
        (r0, r1), (c0, c1) = rows, cols
        pixels = (r1 - r0) * (c1 - c0)
        if pixels > MAX_DEM_WINDOW_PIXELS:
            raise _fail(
                f"{self.path}: the grid (the planning area plus terrain.dem_margin_m) lies "
                f"over {c1 - c0} x {r1 - r0} = {pixels:,} of its pixels, more than the "
                f"{MAX_DEM_WINDOW_PIXELS:,} read from one file: give a coarser DEM (e.g. "
                "gdalwarp -tr), crop it, or a smaller terrain.dem_margin_m"
            )
        heights = self._read(r0, r1, c0, c1)
        wild = (heights < MIN_ALTITUDE_M) | (heights > MAX_ALTITUDE_M)  # NaN is neither
        if wild.any():
            j, i = (int(v) for v in np.argwhere(wild)[0])
            raise _fail(
                f"{self.path}: pixel (row {r0 + j}, column {c0 + i}) holds {heights[j, i]:g}, "
                f"not a height ({MIN_ALTITUDE_M:g} to {MAX_ALTITUDE_M:g} m): a no-data value "
                "the file does not declare? (declare it: gdal_edit -a_nodata VALUE)"
            )
        return heights

    def _read(self, r0: int, r1: int, c0: int, c1: int) -> Array:
        raise NotImplementedError

    def close(self) -> None:
        pass


@dataclass(eq=False)
class _Hgt(_Raster):
    """An SRTM tile: big-endian int16 heights, rows going south from its north edge, its
    place its name; -32768 is no data. Read whole by us (at most 26 MB), never by GDAL."""

    path: str
    crs: Any
    transform: Affine
    width: int
    height: int
    samples: NDArray[np.int16]

    def _read(self, r0: int, r1: int, c0: int, c1: int) -> Array:
        part = self.samples[r0:r1, c0:c1]
        heights = part.astype(np.float64)
        heights[part == HGT_VOID] = np.nan
        return heights


class _Tiff(_Raster):
    """A GeoTIFF open in GDAL through our descriptor `fd`; its header checked."""

    def __init__(self, path: str, fd: int, dataset: Any) -> None:
        self.path = path
        self.fd = fd
        self.dataset = dataset
        self.crs = dataset.crs
        self.transform = dataset.transform
        self.width = int(dataset.width)
        self.height = int(dataset.height)
        self.block = tuple(int(n) for n in dataset.block_shapes[0])  # rows, cols
        self.sample_bytes = np.dtype(dataset.dtypes[0]).itemsize

    def _read(self, r0: int, r1: int, c0: int, c1: int) -> Array:
        from rasterio.windows import Window

        bh, bw = self.block
        block_bytes = bh * bw * self.sample_bytes
        br0, br1 = r0 // bh, -(-r1 // bh)
        bc0, bc1 = c0 // bw, -(-c1 // bw)
        decoded = (br1 - br0) * (bc1 - bc0) * block_bytes
        if decoded > MAX_DEM_RASTER_BYTES:  # blocks reaching far past the window
            raise _fail(
                f"{self.path}: its window under the grid ({c1 - c0} x {r1 - r0} pixels) lies "
                f"in {(br1 - br0) * (bc1 - bc0):,} blocks of {bw} x {bh} pixels, "
                f"{_megabytes(decoded)} to decode, more than {_megabytes(MAX_DEM_RASTER_BYTES)}: "
                "rewrite it tiled (gdal_translate -co TILED=YES)"
            )
        heights = np.empty((r1 - r0, c1 - c0))
        # Whole blocks at a time, no more than half GDAL's cache holds: each block is
        # decoded once, however the file is striped or tiled.
        across = min(bc1 - bc0, max(1, _READ_BYTES // block_bytes))
        down = max(1, _READ_BYTES // (block_bytes * across))
        for br in range(br0, br1, down):
            rs, re_ = max(r0, br * bh), min(r1, (br + down) * bh)
            for bc in range(bc0, bc1, across):
                cs, ce = max(c0, bc * bw), min(c1, (bc + across) * bw)
                heights[rs - r0 : re_ - r0, cs - c0 : ce - c0] = self._chunk(
                    Window(cs, rs, ce - cs, re_ - rs)
                )
        return heights

    def _chunk(self, window: Any) -> Array:
        from rasterio.errors import RasterioError

        try:
            part = self.dataset.read(1, window=window, masked=True)
        except (RasterioError, CPLE_BaseError) as exc:
            raise _fail(
                f"{self.path}: cannot read its pixels ({_gdal_says(exc)}): a truncated or "
                "corrupt GeoTIFF"
            ) from None
        heights = np.ma.getdata(part).astype(np.float64)
        heights[np.ma.getmaskarray(part)] = np.nan
        return np.asarray(heights)

    def close(self) -> None:
        try:
            self.dataset.close()
        finally:
            os.close(self.fd)


def _apply(t: Affine, x: float, y: float) -> tuple[float, float]:
    """`t * (x, y)`, as Affine computes it (its tuple product is deprecated)."""
    return (x * t.a + y * t.b + t.c, x * t.d + y * t.e + t.f)


def _gdal_says(exc: BaseException) -> str:
    """GDAL's own words: rasterio raises "Read failed. See previous exception" from the
    CPLE error that has them."""
    while exc.__cause__ is not None:
        exc = exc.__cause__
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


def _megabytes(n: int) -> str:
    return f"{n / 1024**2:,.0f} MB"


def _refuse_gdal_names(path: Path) -> None:
    """A name GDAL would read as a URL, an archive member or a driver's connection string
    is refused as such (GDAL never sees our names, so it would be `no such file`)."""
    if not os.path.lexists(path) and _GDAL_NAME.search(str(path)):
        raise _fail(
            f"{path}: a GDAL virtual path or connection string (/vsi..., DRIVER:...), not a "
            "file: a DEM is a GeoTIFF or SRTM .hgt file on disk"
        )


def _checked_regular(path: Path) -> None:
    try:
        regular_input(path, what="DEM", error=ScenarioError)
    except ScenarioError as exc:
        raise _fail(f"{path}: {exc.problem}") from None


def _open(path: Path) -> _Raster:
    """The file at `path` (a regular file when `_absolute` checked it; opened so that a
    FIFO put there since never blocks), refused unless it is a GeoTIFF (its magic bytes)
    or an SRTM tile (its name and size), and unless its header is one a DEM can have."""
    if path.suffix.lower() == ".hgt":
        return _open_hgt(path)
    return _open_tiff(path)


def _open_hgt(path: Path) -> _Hgt:
    match = HGT_NAME.match(path.name)
    if not match:
        raise _fail(
            f"{path}: an SRTM tile's name gives its position, like N44W072.hgt (south-west "
            f"corner); found {path.name!r}"
        )
    ns, lat, ew, lon = match[1].upper(), int(match[2]), match[3].upper(), int(match[4])
    lat0 = lat if ns == "N" else -lat
    lon0 = lon if ew == "E" else -lon
    if not (-90 <= lat0 <= 89 and -180 <= lon0 <= 179):
        raise _fail(
            f"{path}: no SRTM tile has its south-west corner at latitude {lat0}, longitude "
            f"{lon0} (N89 to S90, E179 to W180)"
        )
    sides = {2 * n * n: n for n in HGT_SIDES}
    size = os.stat(path).st_size
    if size not in sides:
        raise _fail(
            f"{path}: {size} bytes is neither an SRTM1 (3601 x 3601) nor an SRTM3 "
            "(1201 x 1201) tile of 16-bit heights"
        )
    raw = read_bytes_limited(path, max_bytes=size, what="SRTM tile", error=ScenarioError)
    if len(raw) not in sides:  # changed since the stat
        raise _fail(f"{path}: changed while being read ({len(raw)} bytes)")
    n = sides[len(raw)]
    pixel = 1.0 / (n - 1)
    from rasterio.crs import CRS

    # GDAL's SRTMHGT georeferencing, to the bit (tests/test_dem_hostile.py): pixel
    # centres on whole multiples of the spacing, the tile's edge rows shared.
    return _Hgt(
        path=str(path),
        crs=CRS.from_epsg(4326),
        transform=Affine(pixel, 0.0, lon0 - 0.5 / (n - 1), 0.0, -pixel, lat0 + 1 + 0.5 / (n - 1)),
        width=n,
        height=n,
        samples=np.frombuffer(raw, dtype=">i2").reshape(n, n),
    )


def _open_tiff(path: Path) -> _Tiff:
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioError

    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise _fail(f"{path}: cannot read DEM: {exc.strerror}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # replaced since it was checked
            raise _fail(f"{path}: cannot read DEM: not a regular file")
        head = os.pread(fd, 1024, 0)
        if head[:4] not in TIFF_MAGIC:
            raise _fail(
                f"{path}: {_kind_of(head)}, not a GeoTIFF or an SRTM .hgt tile: a DEM is read "
                "from a GeoTIFF (convert it: gdal_translate -of GTiff) or a tile named like "
                "N44W072.hgt"
            )
        proc = f"/proc/self/fd/{fd}"
        name = proc if os.path.exists(proc) else str(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            try:
                dataset = rasterio.open(name, driver="GTiff")
            except (RasterioError, CPLE_BaseError) as exc:
                raise _fail(
                    f"{path}: a TIFF that GDAL cannot open as a GeoTIFF ({_gdal_says(exc)})"
                ) from None
    except BaseException:
        os.close(fd)
        raise
    raster = _Tiff(str(path), fd, dataset)
    try:
        _check_header(raster)
    except BaseException:
        raster.close()
        raise
    return raster


def _check_header(raster: _Tiff) -> None:
    """What the GeoTIFF declares, bounded before anything is allocated by it."""
    d, path = raster.dataset, raster.path
    if d.count != 1:
        raise _fail(
            f"{path}: {d.count} bands; a DEM has one, of heights (extract it: gdal_translate -b 1)"
        )
    dtype = np.dtype(d.dtypes[0])
    if dtype.kind not in "iuf":
        raise _fail(f"{path}: its samples are {d.dtypes[0]}, not heights (integers or reals)")
    declared = raster.width * raster.height * dtype.itemsize
    if declared > MAX_DEM_RASTER_BYTES:
        raise _fail(
            f"{path}: declares {raster.width} x {raster.height} pixels of {dtype.name} "
            f"({_megabytes(declared)}), more than the {_megabytes(MAX_DEM_RASTER_BYTES)} a DEM "
            "file may hold: crop it to the area (gdal_translate -projwin) or give tiles"
        )
    bh, bw = raster.block
    block_bytes = bh * bw * dtype.itemsize
    if block_bytes > MAX_DEM_BLOCK_BYTES:
        raise _fail(
            f"{path}: stored in blocks (strips or tiles) of {bw} x {bh} pixels "
            f"({_megabytes(block_bytes)} each, decoded whole to read any pixel), more than "
            f"{_megabytes(MAX_DEM_BLOCK_BYTES)}: rewrite it tiled (gdal_translate -co TILED=YES)"
        )
    t = raster.transform
    det = t.a * t.e - t.b * t.d
    if t.is_identity or not all(math.isfinite(v) for v in t[:6]) or not math.isfinite(det):
        how = "control points (GCPs)" if d.gcps[0] else "RPCs" if d.rpcs else None
        raise _fail(
            f"{path}: no usable geotransform (where its pixels are: {tuple(t[:6])})"
            + (f"; it is georeferenced by {how}: warp it first (gdalwarp)" if how else "")
        )
    if det == 0.0:
        raise _fail(f"{path}: its geotransform {tuple(t[:6])} is degenerate (pixels of no area)")
    if raster.crs is None:
        raise _fail(f"DEM {path} has no coordinate reference system")


def _to_frame(
    raster: _Raster, src: Any, dst: Any, xs: Sequence[float] | Array, ys: Sequence[float] | Array
) -> tuple[Array, Array]:
    """rasterio.warp.transform, a failure (a CRS PROJ cannot invert there, a latitude past
    the pole) refused naming the file."""
    from rasterio.errors import RasterioError
    from rasterio.warp import transform

    try:
        x, y = transform(src, dst, xs, ys)
    except (RasterioError, CPLE_BaseError, ValueError) as exc:
        raise _fail(f"{raster.path}: {_placement(raster)} ({_gdal_says(exc)})") from None
    return np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)


def _placement(raster: _Raster) -> str:
    t = raster.transform
    return (
        f"its pixels (origin {t.c:g}, {t.f:g}, size {t.a:g} x {t.e:g} in {_crs_name(raster.crs)}) "
        "cannot be placed around home"
    )


def _crs_name(crs: Any) -> str:
    try:
        epsg = crs.to_epsg()
    except ValueError:  # CRSError: a CRS PROJ cannot identify
        epsg = None
    return f"EPSG:{epsg}" if epsg else "its CRS"


def _footprint(raster: _Raster, dst_crs: Any) -> tuple[float, float, float, float]:
    """The box around the file's bounds in the local frame (edges densified, as
    rasterio.warp.transform_bounds does); refused when it is not finite."""
    from rasterio.errors import RasterioError
    from rasterio.warp import transform_bounds

    try:
        box = transform_bounds(raster.crs, dst_crs, *raster.bounds, densify_pts=21)
    except (RasterioError, CPLE_BaseError, ValueError) as exc:
        raise _fail(f"{raster.path}: {_placement(raster)} ({_gdal_says(exc)})") from None
    if not all(math.isfinite(v) for v in box):
        raise _fail(f"{raster.path}: {_placement(raster)} (it reaches {tuple(box)} m)")
    x0, y0, x1, y1 = (float(v) for v in box)
    return x0, y0, x1, y1


def load_dem(
    files: Sequence[str | Path],
    *,
    latitude_deg: float,
    longitude_deg: float,
    core_m: tuple[float, float, float, float],
    margin_m: float = DEFAULT_MARGIN_M,
    spacing_m: float | None = None,
    voids: Voids = "refuse",
    source: str = "<scenario>",
) -> DemGrid:
    """Read, mosaic and resample DEM files onto a local grid (cached: the same arguments
    and unchanged files return the same grid).

    `core_m` (x_min, y_min, x_max, y_max, local metres) is where the plan and its flight
    live: it must be covered by data; the grid spans it plus `margin_m` wherever the files
    reach. No data inside the core is refused (`voids="refuse"`) or filled by inverse-
    distance interpolation from the surrounding data (`"fill"`, GDAL's fillnodata); in the
    margin, beyond the files' coverage, the height at the nearest file's edge holds. `spacing_m`
    defaults to the finest file's pixel size. Raises ScenarioError naming the file."""
    try:
        if len(files) > MAX_DEM_FILES:
            raise _fail(f"{len(files)} files, more than the {MAX_DEM_FILES} a DEM may be read from")
        paths = tuple(_absolute(Path(f)) for f in files)
        stamps = tuple(_stamp(p) for p in paths)
        x0, y0, x1, y1 = (float(c) for c in core_m)
        return _load_cached(
            paths,
            stamps,
            float(latitude_deg),
            float(longitude_deg),
            (x0, y0, x1, y1),
            float(margin_m),
            None if spacing_m is None else float(spacing_m),
            voids,
        )
    except ScenarioError as exc:  # named for the scenario that asked (the cache is shared)
        raise ScenarioError(exc.problem, path=source, field=exc.field or "terrain.dem") from None


def _absolute(path: Path) -> str:
    """The file's absolute path, links resolved; a FIFO, a device, a directory or a link
    that loops refused by name first (resolving a loop raises; opening a FIFO blocks)."""
    _refuse_gdal_names(path)
    _checked_regular(path)
    try:
        return str(path.resolve())
    except (OSError, RuntimeError):  # replaced by a loop since the check
        return os.path.abspath(path)


def _stamp(path: str) -> tuple[int, int]:
    try:
        st = Path(path).stat()
    except OSError:
        return (-1, -1)
    return (st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=4)
def _load_cached(
    paths: tuple[str, ...],
    stamps: tuple[tuple[int, int], ...],
    latitude_deg: float,
    longitude_deg: float,
    core_m: tuple[float, float, float, float],
    margin_m: float,
    spacing_m: float | None,
    voids: Voids,
) -> DemGrid:
    del stamps  # part of the cache key only: a rewritten file is read again
    import rasterio

    if not paths:
        raise _fail("no DEM file given")
    with rasterio.Env(**GDAL_OPTIONS):
        rasters: list[_Raster] = []
        try:
            for p in paths:
                rasters.append(_open(Path(p)))
            return _mosaic(rasters, latitude_deg, longitude_deg, core_m, margin_m, spacing_m, voids)
        finally:
            for raster in rasters:
                raster.close()


def _mosaic(
    rasters: Sequence[_Raster],
    latitude_deg: float,
    longitude_deg: float,
    core_m: tuple[float, float, float, float],
    margin_m: float,
    spacing_m: float | None,
    voids: Voids,
) -> DemGrid:
    dst_crs = aeqd_crs(latitude_deg, longitude_deg)
    names = ", ".join(Path(r.path).name for r in rasters)
    step = spacing_m or min(_native_step_m(r, dst_crs) for r in rasters)
    xs, ys = _grid_axes(rasters, dst_crs, names, core_m, margin_m, step)
    cx0, cy0, cx1, cy1 = core_m
    in_core_x = (xs >= cx0 - step) & (xs <= cx1 + step)
    in_core_y = (ys >= cy0 - step) & (ys <= cy1 + step)
    in_core = in_core_y[:, None] & in_core_x[None, :]
    heights = _sampled_heights(rasters, dst_crs, xs, ys, in_core)
    if np.isnan(heights).all():
        raise _fail(f"DEM {names} has no data at all over the planning area")
    core_holes = np.isnan(heights) & in_core
    filled = int(core_holes.sum())
    if filled and voids == "refuse":
        _refuse_voids(core_holes, filled, xs, ys, latitude_deg, longitude_deg, names)
    if filled:
        from rasterio.fill import fillnodata

        valid = ~np.isnan(heights)
        reach = _fill_reach(valid, core_holes, filled, step, names)
        heights = fillnodata(
            np.where(valid, heights, 0.0), mask=valid.astype(np.uint8), max_search_distance=reach
        )
        heights[~valid & ~core_holes] = np.nan  # the margin is filled by the nearest below
    grid = np.asarray(heights, dtype=np.float64)
    if np.isnan(grid).any():
        grid = _nearest_fill(grid)
    return DemGrid(
        x0_m=float(xs[0]),
        y0_m=float(ys[0]),
        step_m=float(step),
        heights_m=grid,
        sources=tuple(r.path for r in rasters),
        filled=filled,
        voids=voids,
    )


def _grid_axes(
    rasters: Sequence[_Raster],
    dst_crs: Any,
    names: str,
    core_m: tuple[float, float, float, float],
    margin_m: float,
    step: float,
) -> tuple[Array, Array]:
    """The grid's node coordinates (x, y, metres from home): the planning area plus the
    margin, within the files' footprints. Refused when the files do not cover the planning
    area, or when the grid would have more than MAX_DEM_NODES nodes."""
    footprints = [_footprint(r, dst_crs) for r in rasters]
    fx0 = min(f[0] for f in footprints)
    fy0 = min(f[1] for f in footprints)
    fx1 = max(f[2] for f in footprints)
    fy1 = max(f[3] for f in footprints)
    cx0, cy0, cx1, cy1 = core_m
    if cx0 < fx0 or cy0 < fy0 or cx1 > fx1 or cy1 > fy1:
        raise _fail(
            f"DEM {names} does not cover the planning area (start, goal, home and the "
            f"planner's corridor: x {cx0:.0f} to {cx1:.0f} m, y {cy0:.0f} to {cy1:.0f} m "
            f"from home; the files reach x {fx0:.0f} to {fx1:.0f} m, y {fy0:.0f} to "
            f"{fy1:.0f} m)"
        )
    x0 = max(cx0 - margin_m, fx0)
    y0 = max(cy0 - margin_m, fy0)
    x1 = min(cx1 + margin_m, fx1)
    y1 = min(cy1 + margin_m, fy1)
    # Nodes on whole multiples of the step from home: the same grid whatever the extent.
    x0, y0 = math.floor(x0 / step) * step, math.floor(y0 / step) * step
    cols = max(math.ceil((x1 - x0) / step) + 1, 2)
    rows = max(math.ceil((y1 - y0) / step) + 1, 2)
    if rows * cols > MAX_DEM_NODES:  # refused before anything is sized by it
        coarser = step * math.sqrt(rows * cols / MAX_DEM_NODES)
        raise _fail(
            f"the grid of DEM {names} over the planning area plus terrain.dem_margin_m "
            f"({margin_m:g} m) at {step:.4g} m spacing would have {cols:,} x {rows:,} = "
            f"{rows * cols:,} nodes, more than {MAX_DEM_NODES:,}: set terrain.dem_spacing_m "
            f"to at least {math.ceil(coarser)} m or a smaller terrain.dem_margin_m",
            field="terrain.dem_spacing_m",
        )
    xs: Array = x0 + step * np.arange(cols, dtype=np.float64)
    ys: Array = y0 + step * np.arange(rows, dtype=np.float64)
    return xs, ys


def _sampled_heights(
    rasters: Sequence[_Raster], dst_crs: Any, xs: Array, ys: Array, in_core: NDArray[np.bool_]
) -> Array:
    """The files' heights at the grid's nodes, NaN where none has data: the first file
    that has data at a node wins."""
    rows, cols = len(ys), len(xs)
    heights = np.full((rows, cols), np.nan)
    edge = np.full((rows, cols), np.nan)  # beyond every file: the nearest file's edge
    edge_pixels = np.full((rows, cols), np.inf)
    for raster in rasters:
        if not np.isnan(heights).any():
            break
        part, beyond = _resample(raster, dst_crs, xs, ys)
        take = np.isnan(heights) & (beyond == 0.0)
        heights[take] = part[take]
        nearer = (beyond > 0.0) & (beyond < edge_pixels)
        edge[nearer] = part[nearer]
        edge_pixels[nearer] = beyond[nearer]
        del part, beyond, take, nearer
    # In the margin, a node no file reaches takes the height at the nearest file's edge;
    # in the core (inside the files' bounds but off a tilted footprint) it is a void.
    outside = np.isnan(heights) & np.isfinite(edge_pixels) & ~in_core
    heights[outside] = edge[outside]
    return heights


def _refuse_voids(
    core_holes: NDArray[np.bool_],
    filled: int,
    xs: Array,
    ys: Array,
    latitude_deg: float,
    longitude_deg: float,
    names: str,
) -> NoReturn:
    """The planning area has voids and terrain.dem_voids says refuse: name the first."""
    j, i = np.argwhere(core_holes)[0]
    from mission_planner.geo import GeoFrame

    lat, lon, _ = GeoFrame(latitude_deg=latitude_deg, longitude_deg=longitude_deg).to_geodetic(
        [xs[i], ys[j], 0.0]
    )
    raise _fail(
        f"DEM {names} has no data at {filled} of the "
        f"planning area's nodes (voids), e.g. at latitude {lat:.5f}, longitude {lon:.5f}: "
        "refused, since a void may hide a summit; set terrain.dem_voids: fill to fill "
        "them by interpolation from the surrounding data"
    )


def _fill_reach(
    valid: NDArray[np.bool_], holes: NDArray[np.bool_], voids: int, step: float, names: str
) -> int:
    """How far (nodes) GDAL's fillnodata searches for data: just past the void node
    farthest from any. Its search costs about that distance for every void node, so a fill
    of more than MAX_DEM_FILL_WORK node-steps is refused (a void that large is no longer
    interpolated but guessed)."""
    from scipy.ndimage import distance_transform_edt

    farthest = float(np.max(distance_transform_edt(~valid)[holes]))
    reach = math.ceil(farthest) + 1
    if voids * reach > MAX_DEM_FILL_WORK:
        raise _fail(
            f"DEM {names} has voids over {voids:,} of the planning area's nodes, the farthest "
            f"{farthest * step:,.0f} m from data: too large to fill by interpolation "
            f"({voids:,} x {reach:,} node-steps, more than {MAX_DEM_FILL_WORK:,}); give "
            "void-filled data (SRTM version 3, SRTMGL1) or another DEM over the voids",
            field="terrain.dem_voids",
        )
    return reach


def _native_step_m(raster: _Raster, dst_crs: Any) -> float:
    """A pixel's size in metres near the raster's centre in the local frame."""
    t = raster.transform
    cx, cy = raster.width / 2.0, raster.height / 2.0
    corners = [_apply(t, cx, cy), _apply(t, cx + 1, cy), _apply(t, cx, cy + 1)]
    x, y = _to_frame(raster, raster.crs, dst_crs, [c[0] for c in corners], [c[1] for c in corners])
    dx = math.hypot(x[1] - x[0], y[1] - y[0])
    dy = math.hypot(x[2] - x[0], y[2] - y[0])
    step = float(math.sqrt(dx * dy))
    if not (math.isfinite(step) and step > 0.0):
        raise _fail(f"{raster.path}: {_placement(raster)} (its pixel is {step:g} m)")
    return step


COORDINATE_STRIDE = 8
"""Source coordinates are transformed exactly every this many nodes and interpolated
linearly between (the mapping is smooth: a millimetre off over 8 nodes of 30 m)."""


def _resample(raster: _Raster, dst_crs: Any, xs: Array, ys: Array) -> tuple[Array, Array]:
    """The file's heights at the local nodes (xs east, ys north; rows going north),
    bilinear in the file's own pixels, and how many pixels beyond the file each node is
    (0 inside). Inside, NaN where the file has no data (a node next to a void is void);
    beyond, the height at the file's nearest edge. Only the pixels the nodes fall among
    are read."""
    k = COORDINATE_STRIDE
    step = float(xs[1] - xs[0]) if len(xs) > 1 else 1.0
    sub_x = xs[0] + step * k * np.arange(-(-len(xs) // k) + 1)
    sub_y = ys[0] + step * k * np.arange(-(-len(ys) // k) + 1)
    gx, gy = np.meshgrid(sub_x, sub_y)
    sx, sy = _to_frame(raster, dst_crs, raster.crs, gx.ravel(), gy.ravel())
    inv = ~raster.transform
    # pixel (r, c) of the file holds the value at its centre, (c + 0.5, r + 0.5)
    sub_col = np.reshape(inv.a * sx + inv.b * sy + inv.c, gx.shape) - 0.5
    sub_row = np.reshape(inv.d * sx + inv.e * sy + inv.f, gx.shape) - 0.5
    if not (np.isfinite(sub_col).all() and np.isfinite(sub_row).all()):
        raise _fail(
            f"{raster.path}: its CRS ({_crs_name(raster.crs)}) cannot express part of the grid "
            "(the planning area plus terrain.dem_margin_m): give a DEM in a CRS that covers it"
        )
    rows = _span(sub_row, raster.height)
    cols = _span(sub_col, raster.width)
    data = raster.read(rows, cols)
    heights = np.empty((len(ys), len(xs)))
    beyond = np.empty((len(ys), len(xs)))
    _resample_kernel(
        data, rows[0], cols[0], raster.height, raster.width, sub_row, sub_col, k, heights, beyond
    )
    return heights, beyond


def _span(positions: Array, n: int) -> tuple[int, int]:
    """The pixels [lo, hi) of an axis of `n` that bilinear reading at `positions` (and
    between them: each node's position is a convex mix of four) touches, clamped to the
    file as the kernel clamps, with a pixel either side for rounding."""
    low = math.floor(min(max(float(positions.min()), 0.0), n - 1.0))
    high = math.floor(min(max(float(positions.max()), 0.0), n - 1.0))
    lo = min(max(low - 1, 0), max(n - 2, 0))
    hi = max(min(high + 3, n), min(lo + 2, n))
    return lo, hi


@njit(cache=True)
def _resample_kernel(
    data: Array,
    row0: int,
    col0: int,
    n_rows: int,
    n_cols: int,
    sub_row: Array,
    sub_col: Array,
    k: int,
    heights: Array,
    beyond: Array,
) -> None:  # pragma: no cover - compiled; tests/test_dem.py checks it against rasterio
    """Node (j, i)'s pixel position is bilinear in the coarse grid of exact positions
    (node j / k, i / k); its height bilinear in the file's pixels at that position, clamped
    to the file's edge when beyond it (and `beyond` says by how many pixels). `data` holds
    the file's pixels from (row0, col0) on, of the file's n_rows x n_cols."""
    rows, cols = heights.shape
    for j in range(rows):
        cj = j // k
        v = (j - cj * k) / k
        for i in range(cols):
            ci = i // k
            u = (i - ci * k) / k
            r = (1 - v) * ((1 - u) * sub_row[cj, ci] + u * sub_row[cj, ci + 1]) + v * (
                (1 - u) * sub_row[cj + 1, ci] + u * sub_row[cj + 1, ci + 1]
            )
            c = (1 - v) * ((1 - u) * sub_col[cj, ci] + u * sub_col[cj, ci + 1]) + v * (
                (1 - u) * sub_col[cj + 1, ci] + u * sub_col[cj + 1, ci + 1]
            )
            out_r = max(-r, r - (n_rows - 1), 0.0)
            out_c = max(-c, c - (n_cols - 1), 0.0)
            out = max(out_r, out_c)
            beyond[j, i] = out if out > 1e-6 else 0.0  # rounding at the edge is inside
            r = min(max(r, 0.0), n_rows - 1.0)
            c = min(max(c, 0.0), n_cols - 1.0)
            r0 = min(int(r), n_rows - 2) if n_rows > 1 else 0
            c0 = min(int(c), n_cols - 2) if n_cols > 1 else 0
            fr = r - r0
            fc = c - c0
            r1 = min(r0 + 1, n_rows - 1) - row0
            c1 = min(c0 + 1, n_cols - 1) - col0
            r0 -= row0
            c0 -= col0
            heights[j, i] = (1 - fr) * ((1 - fc) * data[r0, c0] + fc * data[r0, c1]) + fr * (
                (1 - fc) * data[r1, c0] + fc * data[r1, c1]
            )


def _nearest_fill(grid: Array) -> Array:
    """Each node without data takes the height of the nearest node with data."""
    from scipy.ndimage import distance_transform_edt

    missing = np.isnan(grid)
    if missing.all():
        raise ValueError("the DEM has no data at all over the area")
    _, (jj, ii) = distance_transform_edt(missing, return_indices=True)
    return np.asarray(grid[jj, ii], dtype=np.float64)

"""Digital elevation models: GeoTIFF (any CRS GDAL can transform) and SRTM `.hgt` tiles,
read with rasterio, mosaicked and resampled once onto a regular local-metre grid.

The grid is in the project's local frame (`mission_planner.geo`: x east, y north, the
geodesic offset from home, i.e. an azimuthal-equidistant projection about home on WGS-84),
so everything downstream (the planner's raster, the checks, the flight's ground) reads the
same nodes with the one `terrain.bilinear`. Loading is the only file access; the result is
cached per process, since every stage asks `Terrain.of(scenario)` for it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from mission_planner.errors import ScenarioError

Array = NDArray[np.float64]
Voids = Literal["refuse", "fill"]

# SRTM tiles: 1 x 1 degree, named by their south-west corner; 1 or 3 arc-seconds.
HGT_NAME = re.compile(r"^([NS])(\d{2})([EW])(\d{3})(?:\.SRTMGL[13])?\.hgt$", re.IGNORECASE)
HGT_SIDES = {3601: 1, 1201: 3}  # samples per side -> arc-seconds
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
        from mission_planner.planning.terrain import bilinear

        return bilinear(self.heights_m, self.x0_m, self.y0_m, self.step_m, x_m, y_m)

    def describe(self) -> str:
        """Which DEM the heights come from, for mission files and messages."""
        names = ", ".join(Path(s).name for s in self.sources)
        return f"{names} (resampled to {self.step_m:.1f} m around home)"


def aeqd_crs(latitude_deg: float, longitude_deg: float) -> Any:
    """The local frame as a CRS: azimuthal equidistant about home on WGS-84 (PROJ computes
    it with exact geodesics, as `mission_planner.geo` does with Vincenty's formulae)."""
    from rasterio.crs import CRS

    return CRS.from_proj4(
        f"+proj=aeqd +lat_0={latitude_deg!r} +lon_0={longitude_deg!r} +x_0=0 +y_0=0 "
        "+datum=WGS84 +units=m +no_defs"
    )


def _fail(message: str, source: str) -> ScenarioError:
    return ScenarioError(message, path=source, field="terrain.dem")


def _check_hgt(path: Path, source: str) -> None:
    if not HGT_NAME.match(path.name):
        raise _fail(
            f"{path}: an SRTM tile's name gives its position, like N44W072.hgt (south-west "
            f"corner); found {path.name!r}",
            source,
        )
    size = path.stat().st_size
    sides = {2 * n * n: n for n in HGT_SIDES}
    if size not in sides:
        raise _fail(
            f"{path}: {size} bytes is neither an SRTM1 (3601 x 3601) nor an SRTM3 "
            "(1201 x 1201) tile of 16-bit heights",
            source,
        )


def _open(path: Path, source: str) -> Any:
    import rasterio
    from rasterio.errors import RasterioIOError

    if not path.is_file():
        raise _fail(f"cannot read DEM {path}: no such file", source)
    if path.suffix.lower() == ".hgt":
        _check_hgt(path, source)
    try:
        dataset = rasterio.open(path)
    except (RasterioIOError, OSError) as exc:
        raise _fail(
            f"cannot read DEM {path}: not a raster rasterio can open ({exc})", source
        ) from None
    if dataset.crs is None:
        dataset.close()
        raise _fail(f"DEM {path} has no coordinate reference system", source)
    return dataset


def _native_step_m(dataset: Any, dst_crs: Any) -> float:
    """A pixel's size in metres near the raster's centre in the local frame."""
    from rasterio.warp import transform

    t = dataset.transform
    cx, cy = dataset.width / 2.0, dataset.height / 2.0
    xs = [t.c + t.a * cx, t.c + t.a * (cx + 1), t.c + t.a * cx]
    ys = [t.f + t.e * cy, t.f + t.e * cy, t.f + t.e * (cy + 1)]
    x, y = transform(dataset.crs, dst_crs, xs, ys)
    dx = math.hypot(x[1] - x[0], y[1] - y[0])
    dy = math.hypot(x[2] - x[0], y[2] - y[0])
    return float(math.sqrt(dx * dy))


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
    paths = tuple(str(Path(f).resolve()) for f in files)
    stamps = tuple(_stamp(p) for p in paths)
    x0, y0, x1, y1 = (float(c) for c in core_m)
    try:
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
        raise ScenarioError(exc.problem, path=source, field="terrain.dem") from None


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
    source = "<scenario>"
    del stamps  # part of the cache key only: a rewritten file is read again
    from rasterio.warp import transform_bounds

    if not paths:
        raise _fail("no DEM file given", source)
    dst_crs = aeqd_crs(latitude_deg, longitude_deg)
    datasets = [_open(Path(p), source) for p in paths]
    try:
        footprints = [transform_bounds(d.crs, dst_crs, *d.bounds, densify_pts=21) for d in datasets]
        step = spacing_m or min(_native_step_m(d, dst_crs) for d in datasets)
        fx0 = min(f[0] for f in footprints)
        fy0 = min(f[1] for f in footprints)
        fx1 = max(f[2] for f in footprints)
        fy1 = max(f[3] for f in footprints)
        cx0, cy0, cx1, cy1 = core_m
        if cx0 < fx0 or cy0 < fy0 or cx1 > fx1 or cy1 > fy1:
            names = ", ".join(Path(p).name for p in paths)
            raise _fail(
                f"DEM {names} does not cover the planning area (start, goal, home and the "
                f"planner's corridor: x {cx0:.0f} to {cx1:.0f} m, y {cy0:.0f} to {cy1:.0f} m "
                f"from home; the files reach x {fx0:.0f} to {fx1:.0f} m, y {fy0:.0f} to "
                f"{fy1:.0f} m)",
                source,
            )
        x0 = max(cx0 - margin_m, fx0)
        y0 = max(cy0 - margin_m, fy0)
        x1 = min(cx1 + margin_m, fx1)
        y1 = min(cy1 + margin_m, fy1)
        # Nodes on whole multiples of the step from home: the same grid whatever the extent.
        x0, y0 = math.floor(x0 / step) * step, math.floor(y0 / step) * step
        cols = max(math.ceil((x1 - x0) / step) + 1, 2)
        rows = max(math.ceil((y1 - y0) / step) + 1, 2)
        xs = x0 + step * np.arange(cols)
        ys = y0 + step * np.arange(rows)
        in_core_x = (xs >= cx0 - step) & (xs <= cx1 + step)
        in_core_y = (ys >= cy0 - step) & (ys <= cy1 + step)
        in_core = in_core_y[:, None] & in_core_x[None, :]
        heights = np.full((rows, cols), np.nan)
        edge = np.full((rows, cols), np.nan)  # beyond every file: the nearest file's edge
        edge_pixels = np.full((rows, cols), np.inf)
        for dataset in datasets:  # the first file that has data at a node wins
            if not np.isnan(heights).any():
                break
            part, beyond = _resample(dataset, dst_crs, xs, ys)
            take = np.isnan(heights) & (beyond == 0.0)
            heights[take] = part[take]
            nearer = (beyond > 0.0) & (beyond < edge_pixels)
            edge[nearer] = part[nearer]
            edge_pixels[nearer] = beyond[nearer]
    finally:
        for dataset in datasets:
            dataset.close()
    # In the margin, a node no file reaches takes the height at the nearest file's edge;
    # in the core (inside the files' bounds but off a tilted footprint) it is a void.
    outside = np.isnan(heights) & np.isfinite(edge_pixels) & ~in_core
    heights[outside] = edge[outside]
    core_holes = np.isnan(heights) & in_core
    filled = int(core_holes.sum())
    if filled and voids == "refuse":
        j, i = np.argwhere(core_holes)[0]
        from mission_planner.geo import GeoFrame

        lat, lon, _ = GeoFrame(latitude_deg=latitude_deg, longitude_deg=longitude_deg).to_geodetic(
            [xs[i], ys[j], 0.0]
        )
        raise _fail(
            f"DEM {', '.join(Path(p).name for p in paths)} has no data at {filled} of the "
            f"planning area's nodes (voids), e.g. at latitude {lat:.5f}, longitude {lon:.5f}: "
            "refused, since a void may hide a summit; set terrain.dem_voids: fill to fill "
            "them by interpolation from the surrounding data",
            source,
        )
    if filled:
        from rasterio.fill import fillnodata

        valid = ~np.isnan(heights)
        heights = fillnodata(
            np.where(valid, heights, 0.0),
            mask=valid.astype(np.uint8),
            max_search_distance=max(rows, cols),
        )
        heights[~valid & ~core_holes] = np.nan  # the margin is filled by the nearest below
    grid = np.asarray(heights, dtype=np.float64)
    if np.isnan(grid).any():
        grid = _nearest_fill(grid)
    return DemGrid(
        x0_m=float(x0),
        y0_m=float(y0),
        step_m=float(step),
        heights_m=grid,
        sources=paths,
        filled=filled,
        voids=voids,
    )


COORDINATE_STRIDE = 8
"""Source coordinates are transformed exactly every this many nodes and interpolated
linearly between (the mapping is smooth: a millimetre off over 8 nodes of 30 m)."""


def _resample(dataset: Any, dst_crs: Any, xs: Array, ys: Array) -> tuple[Array, Array]:
    """The file's heights at the local nodes (xs east, ys north; rows going north),
    bilinear in the file's own pixels, and how many pixels beyond the file each node is
    (0 inside). Inside, NaN where the file has no data (a node next to a void is void);
    beyond, the height at the file's nearest edge."""
    from rasterio.warp import transform

    k = COORDINATE_STRIDE
    step = float(xs[1] - xs[0]) if len(xs) > 1 else 1.0
    sub_x = xs[0] + step * k * np.arange(-(-len(xs) // k) + 1)
    sub_y = ys[0] + step * k * np.arange(-(-len(ys) // k) + 1)
    gx, gy = np.meshgrid(sub_x, sub_y)
    sx, sy = transform(dst_crs, dataset.crs, gx.ravel(), gy.ravel())
    inv = ~dataset.transform
    sx, sy = np.asarray(sx), np.asarray(sy)
    # pixel (r, c) of the file holds the value at its centre, (c + 0.5, r + 0.5)
    sub_col = np.reshape(inv.a * sx + inv.b * sy + inv.c, gx.shape) - 0.5
    sub_row = np.reshape(inv.d * sx + inv.e * sy + inv.f, gx.shape) - 0.5
    data = dataset.read(1, masked=True).astype(np.float64).filled(np.nan)
    heights = np.empty((len(ys), len(xs)))
    beyond = np.empty((len(ys), len(xs)))
    _resample_kernel(data, sub_row, sub_col, k, heights, beyond)
    return heights, beyond


@njit(cache=True)
def _resample_kernel(
    data: Array, sub_row: Array, sub_col: Array, k: int, heights: Array, beyond: Array
) -> None:  # pragma: no cover - compiled; tests/test_dem.py checks it against rasterio
    """Node (j, i)'s pixel position is bilinear in the coarse grid of exact positions
    (node j / k, i / k); its height bilinear in `data` at that position, clamped to the
    file's edge when beyond it (and `beyond` says by how many pixels)."""
    n_rows, n_cols = data.shape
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
            r1 = min(r0 + 1, n_rows - 1)
            c1 = min(c0 + 1, n_cols - 1)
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

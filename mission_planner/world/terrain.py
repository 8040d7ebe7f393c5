"""Terrain height as a vectorised function of local position, in metres.

The height is the maximum of the scenario's components (Zheng et al. base function,
Gaussian peaks, height grid, each written in map units and scaled to metres here; and a
DEM, resampled in metres onto a local grid by `mission_planner.world.dem`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.world.dem import DemGrid, bilinear, bilinear_at, load_dem
from mission_planner.world.scenario import BaseTerrainSpec, PeakSpec, Scenario, TerrainSpec


@dataclass(frozen=True, eq=False)
class Terrain:
    """Callable terrain: `terrain(x_m, y_m)` -> height above mean sea level in metres."""

    spec: TerrainSpec
    metres_per_unit: float
    dem: DemGrid | None = None
    _grid: NDArray[np.float64] | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        grid = self.spec.grid
        if grid is not None:
            object.__setattr__(self, "_grid", np.asarray(grid.heights, dtype=float))

    @classmethod
    def of(cls, scenario: Scenario) -> Terrain:
        return cls(scenario.terrain, scenario.scale, dem=dem_of(scenario))

    @property
    def flat(self) -> bool:
        return (
            self.spec.base is None
            and not self.spec.peaks
            and self.spec.grid is None
            and self.dem is None
        )

    @property
    def dem_only(self) -> DemGrid | None:
        """The DEM when it is the whole terrain (no analytic component beside it)."""
        if self.spec.base is None and not self.spec.peaks and self.spec.grid is None:
            return self.dem
        return None

    def grid_nodes(
        self, corners_m: NDArray[np.float64], *, pad_nodes: int = 2
    ) -> tuple[float, float, float, NDArray[np.float64]] | None:
        """The DEM's own nodes over the box around `corners_m` (x0, y0, step, heights),
        when the DEM is the whole terrain: a raster of them is read exactly as the terrain
        is. None otherwise."""
        dem = self.dem_only
        if dem is None:
            return None
        rows, cols = dem.shape
        lo = corners_m.min(axis=0)
        hi = corners_m.max(axis=0)
        i0 = int(np.clip(np.floor((lo[0] - dem.x0_m) / dem.step_m) - pad_nodes, 0, cols - 2))
        j0 = int(np.clip(np.floor((lo[1] - dem.y0_m) / dem.step_m) - pad_nodes, 0, rows - 2))
        i1 = int(np.clip(np.ceil((hi[0] - dem.x0_m) / dem.step_m) + pad_nodes, i0 + 1, cols - 1))
        j1 = int(np.clip(np.ceil((hi[1] - dem.y0_m) / dem.step_m) + pad_nodes, j0 + 1, rows - 1))
        return (
            dem.x0_m + i0 * dem.step_m,
            dem.y0_m + j0 * dem.step_m,
            dem.step_m,
            dem.heights_m[j0 : j1 + 1, i0 : i1 + 1],
        )

    def feature_size_m(self) -> float:
        """The shortest horizontal feature of the terrain: sampling must be finer than this."""
        sizes = [np.inf]
        if self.spec.base is not None:
            # The base function's fastest term is f*r; its period is 2 pi / f in u-space.
            b = self.spec.base
            fastest = max(abs(b.d), abs(b.f), 1.0)
            sizes.append(2 * np.pi / fastest * b.wavelength)
        sizes.extend(min(p.spread) for p in self.spec.peaks)
        if self.spec.grid is not None:
            sizes.append(self.spec.grid.spacing)
        size = float(min(sizes)) * self.metres_per_unit
        if self.dem is not None:
            size = min(size, self.dem.step_m)
        return size

    def __call__(self, x_m: ArrayLike, y_m: ArrayLike) -> NDArray[np.float64]:
        s = self.metres_per_unit
        x = np.asarray(x_m, dtype=float) / s
        y = np.asarray(y_m, dtype=float) / s
        height: NDArray[np.float64] | None = None

        def combine(part: NDArray[np.float64]) -> None:
            nonlocal height
            height = part if height is None else np.maximum(height, part)

        if self.spec.base is not None:
            combine(_zheng(self.spec.base, x, y, np))
        if self.spec.peaks:
            combine(
                _peaks(self.spec.peaks, x, y, np, np.zeros(np.broadcast_shapes(x.shape, y.shape)))
            )
        if self.spec.grid is not None and self._grid is not None:
            grid = self.spec.grid
            combine(bilinear(self._grid, grid.origin[0], grid.origin[1], grid.spacing, x, y))
        if self.dem is not None:
            ground = self.dem(x_m, y_m)  # metres: read as stored, never rescaled
            return ground if height is None else np.maximum(height * s, ground)
        if height is None:
            return np.zeros(np.broadcast_shapes(x.shape, y.shape))
        return height * s

    def height_at(self, x_m: float, y_m: float) -> float:
        """One point's height, as `__call__` computes it, in plain floats: the flight asks
        for it every control period, where numpy's cost per call on a scalar would be most
        of the period's Python. The same formulas with `math`'s functions, the same
        bilinear reading (`dem.bilinear_at`)."""
        s = self.metres_per_unit
        x, y = x_m / s, y_m / s
        parts = []
        if self.spec.base is not None:
            parts.append(_zheng(self.spec.base, x, y, math))
        if self.spec.peaks:
            parts.append(_peaks(self.spec.peaks, x, y, math, 0.0))
        if self.spec.grid is not None and self._grid is not None:
            grid = self.spec.grid
            parts.append(
                bilinear_at(self._grid, grid.origin[0], grid.origin[1], grid.spacing, x, y)
            )
        height = max(parts) if parts else None
        if self.dem is not None:
            ground = self.dem.height_at(x_m, y_m)  # metres: read as stored, never rescaled
            return ground if height is None else max(height * s, ground)
        return 0.0 if height is None else height * s


def _zheng(base: BaseTerrainSpec, x: Any, y: Any, m: Any) -> Any:
    """Zheng's base function at map-unit (x, y), with the sin, cos and sqrt of `m` (numpy
    for arrays, math for one point)."""
    u, v = x / base.wavelength, y / base.wavelength
    r = m.sqrt(u * u + v * v)
    z = (
        m.sin(v + base.a)
        + base.b * m.sin(u)
        + base.c * m.cos(base.d * r)
        + (base.e + base.g) * m.cos(v)
        + base.f * m.sin(base.f * r)
    )
    return base.offset + base.amplitude * z


def _peaks(peaks: Sequence[PeakSpec], x: Any, y: Any, m: Any, zero: Any) -> Any:
    """The Gaussian peaks summed onto `zero` at map-unit (x, y), with the exp of `m`."""
    total = zero
    for p in peaks:
        dx = (x - p.center[0]) / p.spread[0]
        dy = (y - p.center[1]) / p.spread[1]
        total = total + p.height * m.exp(-(dx * dx) - dy * dy)
    return total


def planning_area_m(scenario: Scenario) -> tuple[float, float, float, float]:
    """Where the plan and its flight live, local metres (x_min, y_min, x_max, y_max):
    home, the start, the goal and the planner's corridor (lateral_range either side of
    the start-goal axis). A DEM must cover it."""
    s = scenario.scale
    start = np.asarray(scenario.start[:2], dtype=float) * s
    goal = np.asarray(scenario.goal[:2], dtype=float) * s
    axis = goal - start
    length = float(np.hypot(*axis))
    normal = np.array([-axis[1], axis[0]]) / length if length > 0 else np.zeros(2)
    lateral = scenario.planner.lateral_range * s
    points = np.array(
        [
            [0.0, 0.0],
            start + lateral * normal,
            start - lateral * normal,
            goal + lateral * normal,
            goal - lateral * normal,
        ]
    )
    lo, hi = points.min(axis=0), points.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def dem_of(scenario: Scenario) -> DemGrid | None:
    """The scenario's DEM on its local grid (None without one); loaded once per process."""
    spec = scenario.terrain
    if spec.dem is None:
        return None
    home = scenario.frame.home
    return load_dem(
        spec.dem,
        latitude_deg=home.latitude_deg,
        longitude_deg=home.longitude_deg,
        core_m=planning_area_m(scenario),
        margin_m=spec.dem_margin_m,
        spacing_m=spec.dem_spacing_m,
        voids=spec.dem_voids,
        source=scenario.source or "<scenario>",
    )

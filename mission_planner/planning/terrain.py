"""Terrain height as a vectorised function of local position, in metres.

The height is the maximum of the scenario's components (Zheng et al. base function,
Gaussian peaks, height grid), each written in map units and scaled to metres here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.planning.scenario import Scenario, TerrainSpec


@dataclass(frozen=True, eq=False)
class Terrain:
    """Callable terrain: `terrain(x_m, y_m)` -> height above mean sea level in metres."""

    spec: TerrainSpec
    metres_per_unit: float
    _grid: NDArray[np.float64] | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        grid = self.spec.grid
        if grid is not None:
            object.__setattr__(self, "_grid", np.asarray(grid.heights, dtype=float))

    @classmethod
    def of(cls, scenario: Scenario) -> Terrain:
        return cls(scenario.terrain, scenario.scale)

    @property
    def flat(self) -> bool:
        return self.spec.base is None and not self.spec.peaks and self.spec.grid is None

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
        return float(min(sizes)) * self.metres_per_unit

    def __call__(self, x_m: ArrayLike, y_m: ArrayLike) -> NDArray[np.float64]:
        s = self.metres_per_unit
        x = np.asarray(x_m, dtype=float) / s
        y = np.asarray(y_m, dtype=float) / s
        height: NDArray[np.float64] | None = None

        def combine(part: NDArray[np.float64]) -> None:
            nonlocal height
            height = part if height is None else np.maximum(height, part)

        base = self.spec.base
        if base is not None:
            u, v = x / base.wavelength, y / base.wavelength
            r = np.sqrt(u * u + v * v)
            z = (
                np.sin(v + base.a)
                + base.b * np.sin(u)
                + base.c * np.cos(base.d * r)
                + (base.e + base.g) * np.cos(v)
                + base.f * np.sin(base.f * r)
            )
            combine(base.offset + base.amplitude * z)
        if self.spec.peaks:
            peaks = np.zeros(np.broadcast_shapes(x.shape, y.shape))
            for p in self.spec.peaks:
                dx = (x - p.center[0]) / p.spread[0]
                dy = (y - p.center[1]) / p.spread[1]
                peaks = peaks + p.height * np.exp(-(dx * dx) - dy * dy)
            combine(peaks)
        if self.spec.grid is not None and self._grid is not None:
            grid = self.spec.grid
            combine(bilinear(self._grid, grid.origin[0], grid.origin[1], grid.spacing, x, y))
        if height is None:
            return np.zeros(np.broadcast_shapes(x.shape, y.shape))
        return height * s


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
    fx, fy = gx - i0, gy - j0
    h00 = heights[j0, i0]
    h10 = heights[j0, i0 + 1]
    h01 = heights[j0 + 1, i0]
    h11 = heights[j0 + 1, i0 + 1]
    return np.asarray((h00 * (1 - fx) + h10 * fx) * (1 - fy) + (h01 * (1 - fx) + h11 * fx) * fy)

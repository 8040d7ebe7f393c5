"""Genes <-> waypoints: n interior waypoints on planes perpendicular to the start-goal axis.

The rotated frame of the Duan-group planners: the horizontal start-goal axis is cut by n
equally spaced planes; waypoint k lies on plane k, at a signed lateral offset from the axis
(positive to the left, looking from start to goal) and an altitude. A solution is the
vector [offset_1, altitude_1, offset_2, altitude_2, ...] (D = 2n), held normalised to
[0, 1]^D: gene 0 is the lower bound, 1 the upper. Start and goal are fixed. Each plane
has its own altitude bounds (the planner narrows them to what the climb and dive limits
can reach from the start and the goal).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mission_planner.planning._kernels import decode_population


@dataclass(frozen=True, kw_only=True, eq=False)
class AxisEncoding:
    start_m: NDArray[np.float64]  # (3,) local metres
    goal_m: NDArray[np.float64]  # (3,)
    n_waypoints: int
    lateral_range_m: float  # offsets lie in [-range, +range]
    altitude_min_m: NDArray[np.float64]  # (n,) lowest altitude searched on each plane
    altitude_max_m: NDArray[np.float64]  # (n,)
    # Derived in __post_init__:
    axis_length_m: float = field(init=False)
    stations_m: NDArray[np.float64] = field(init=False, repr=False)  # (n,) plane positions
    _feet: NDArray[np.float64] = field(init=False, repr=False)  # (n, 2) planes on the axis
    _normal: NDArray[np.float64] = field(init=False, repr=False)  # (2,) unit, to the left

    def __post_init__(self) -> None:
        lo = np.broadcast_to(np.asarray(self.altitude_min_m, dtype=float), (self.n_waypoints,))
        hi = np.broadcast_to(np.asarray(self.altitude_max_m, dtype=float), (self.n_waypoints,))
        if np.any(hi <= lo):
            raise ValueError("altitude_max_m must be above altitude_min_m on every plane")
        object.__setattr__(self, "start_m", np.asarray(self.start_m, dtype=float))
        object.__setattr__(self, "goal_m", np.asarray(self.goal_m, dtype=float))
        object.__setattr__(self, "altitude_min_m", lo.copy())
        object.__setattr__(self, "altitude_max_m", hi.copy())
        axis = self.goal_m[:2] - self.start_m[:2]
        length = float(np.hypot(*axis))
        along = axis / length
        normal = np.array([-along[1], along[0]])
        stations = np.arange(1, self.n_waypoints + 1) / (self.n_waypoints + 1) * length
        # (n, 2) foot points of the planes on the axis.
        feet = self.start_m[:2] + stations[:, None] * along
        object.__setattr__(self, "_normal", normal)
        object.__setattr__(self, "_feet", feet)
        object.__setattr__(self, "axis_length_m", length)
        object.__setattr__(self, "stations_m", stations)

    @property
    def dimension(self) -> int:
        return 2 * self.n_waypoints

    def decode(self, genes: ArrayLike) -> NDArray[np.float64]:
        """(..., D) genes in [0, 1] -> (..., n + 2, 3) metres, start and goal included."""
        g = np.asarray(genes, dtype=float)
        flat = np.ascontiguousarray(g.reshape(-1, g.shape[-1]))
        points = decode_population(
            flat,
            self.start_m,
            self.goal_m,
            self._feet,
            self._normal,
            float(self.lateral_range_m),
            self.altitude_min_m,
            self.altitude_max_m,
        )
        return points.reshape(*g.shape[:-1], self.n_waypoints + 2, 3)

    def encode(self, waypoints_m: ArrayLike) -> NDArray[np.float64]:
        """Inverse of `decode` for waypoints that lie on the planes: (..., n + 2, 3) -> (..., D)."""
        w = np.asarray(waypoints_m, dtype=float)[..., 1:-1, :]
        offsets = np.sum((w[..., :2] - self._feet) * self._normal, axis=-1)
        genes = np.empty((*w.shape[:-2], self.dimension))
        genes[..., 0::2] = (offsets / self.lateral_range_m + 1.0) / 2.0
        genes[..., 1::2] = (w[..., 2] - self.altitude_min_m) / (
            self.altitude_max_m - self.altitude_min_m
        )
        return genes


@dataclass(frozen=True, kw_only=True, eq=False)
class PlaneEncoding:
    """Waypoints free in the plane: genes [x_1, y_1, z_1, x_2, ...] (D = 3n), each
    normalised over a box (`lower_m`, `upper_m`, both (3,): east, north, altitude).

    Unlike `AxisEncoding`, nothing ties waypoint k to a plane across the start-goal axis,
    so a path can go round and approach the goal from any side; the default planner seeds
    its population from graph-search routes decoded into this space."""

    start_m: NDArray[np.float64]  # (3,)
    goal_m: NDArray[np.float64]  # (3,)
    n_waypoints: int
    lower_m: NDArray[np.float64]  # (3,) the box's lowest east, north, altitude
    upper_m: NDArray[np.float64]  # (3,)

    def __post_init__(self) -> None:
        for name in ("start_m", "goal_m", "lower_m", "upper_m"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
        if np.any(self.upper_m <= self.lower_m):
            raise ValueError("upper_m must be above lower_m on every axis")

    @property
    def dimension(self) -> int:
        return 3 * self.n_waypoints

    def decode(self, genes: ArrayLike) -> NDArray[np.float64]:
        """(..., D) genes in [0, 1] -> (..., n + 2, 3) metres, start and goal included."""
        g = np.asarray(genes, dtype=float)
        batch = g.shape[:-1]
        inner = self.lower_m + g.reshape(*batch, self.n_waypoints, 3) * (
            self.upper_m - self.lower_m
        )
        ends = (
            np.broadcast_to(self.start_m, (*batch, 1, 3)),
            np.broadcast_to(self.goal_m, (*batch, 1, 3)),
        )
        return np.concatenate([ends[0], inner, ends[1]], axis=-2)

    def encode(self, waypoints_m: ArrayLike) -> NDArray[np.float64]:
        """Inverse of `decode`: (..., n + 2, 3) -> (..., D), clipped to the box."""
        w = np.asarray(waypoints_m, dtype=float)[..., 1:-1, :]
        genes = (w - self.lower_m) / (self.upper_m - self.lower_m)
        return np.clip(genes, 0.0, 1.0).reshape(*w.shape[:-2], self.dimension)

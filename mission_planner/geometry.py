"""Plan-view distance from points to segments, the one helper the checks, equation (4) and
the flight's scoring measure with (the planner's kernel mirrors it; tests agree them).

Horizontal throughout: only x and y (metres, or any one unit) of the inputs are read.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

DEGENERATE_SEGMENT_SQ = 1e-12
"""A segment whose squared horizontal length is at most this is treated as its start point."""


def point_segment_distance(
    points: ArrayLike, a: ArrayLike, b: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Horizontal distance from points to segments a-b, and the parameter t in [0, 1] of
    the nearest point a + t (b - a). Inputs are (..., 2) or (..., 3) arrays that broadcast
    against each other; outputs have their broadcast shape without the last axis."""
    p = np.asarray(points, dtype=float)[..., :2]
    a2 = np.asarray(a, dtype=float)[..., :2]
    ab = np.asarray(b, dtype=float)[..., :2] - a2
    ap = p - a2
    denom = np.sum(ab * ab, axis=-1)
    long_enough = denom > DEGENERATE_SEGMENT_SQ
    t = np.sum(ap * ab, axis=-1) / np.where(long_enough, denom, 1.0)
    t = np.where(long_enough, np.clip(t, 0.0, 1.0), 0.0)
    off = ap - t[..., None] * ab
    return np.asarray(np.hypot(off[..., 0], off[..., 1]), dtype=float), np.asarray(t, dtype=float)

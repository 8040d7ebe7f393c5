"""The axis encoding: genes <-> waypoints on the planes across the start-goal axis."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mission_planner.planning.encoding import AxisEncoding

ENC = AxisEncoding(
    start_m=np.array([0.0, 0.0, 1500.0]),
    goal_m=np.array([3250.0, 5000.0, 1500.0]),
    n_waypoints=10,
    lateral_range_m=2000.0,
    altitude_min_m=np.linspace(400, 500, 10),
    altitude_max_m=np.full(10, 2500.0),
)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (3, 20), elements=st.floats(0, 1)))
def test_round_trip(genes: np.ndarray) -> None:
    points = ENC.decode(genes)
    assert points.shape == (3, 12, 3)
    np.testing.assert_allclose(ENC.encode(points), genes, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(arrays(np.float64, (20,), elements=st.floats(0, 1)))
def test_waypoints_lie_on_equally_spaced_planes(genes: np.ndarray) -> None:
    points = ENC.decode(genes)
    axis = (ENC.goal_m - ENC.start_m)[:2]
    along = (points[:, :2] - ENC.start_m[:2]) @ axis / np.linalg.norm(axis)
    np.testing.assert_allclose(along, np.arange(12) / 11 * np.linalg.norm(axis), atol=1e-6)
    np.testing.assert_array_equal(points[0], ENC.start_m)
    np.testing.assert_array_equal(points[-1], ENC.goal_m)


def test_gene_bounds_map_to_the_search_box() -> None:
    low = ENC.decode(np.zeros(20))
    high = ENC.decode(np.ones(20))
    np.testing.assert_allclose(low[1:-1, 2], ENC.altitude_min_m)
    np.testing.assert_allclose(high[1:-1, 2], ENC.altitude_max_m)
    # Gene 0 is 2000 m to the right of the axis, gene 1 as far to its left.
    normal = np.array([-5000.0, 3250.0]) / np.hypot(3250, 5000)
    offsets = (high[1:-1, :2] - low[1:-1, :2]) @ normal
    np.testing.assert_allclose(offsets, 4000.0)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_plane_encoding_round_trip(n: int, seed: int) -> None:
    from mission_planner.planning.encoding import PlaneEncoding

    rng = np.random.default_rng(seed)
    lower = rng.uniform(-5000, 0, 3)
    enc = PlaneEncoding(
        start_m=rng.uniform(0, 100, 3),
        goal_m=rng.uniform(0, 100, 3),
        n_waypoints=n,
        lower_m=lower,
        upper_m=lower + rng.uniform(10, 9000, 3),
    )
    genes = rng.random((4, enc.dimension))
    points = enc.decode(genes)
    assert points.shape == (4, n + 2, 3) and enc.dimension == 3 * n
    np.testing.assert_allclose(points[:, 0], np.broadcast_to(enc.start_m, (4, 3)))
    np.testing.assert_allclose(points[:, -1], np.broadcast_to(enc.goal_m, (4, 3)))
    np.testing.assert_allclose(enc.encode(points), genes, atol=1e-9)
    assert np.all(points[:, 1:-1] >= enc.lower_m - 1e-9)
    assert np.all(points[:, 1:-1] <= enc.upper_m + 1e-9)

"""Point-to-polyline distances (route corridors, greedy information gain): the merged
straight runs of a dense plan give the distances of every segment."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.geometry import (
    drop_collinear,
    point_segment_distance,
    polyline_distance,
    segments_distance,
)


def _brute(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance from each point to each segment, the smallest (scalar code, no merging)."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(v) == 1:
        return np.hypot(*(points - v[0]).T)
    return np.array([min(point_segment_distance(p.tolist(), a.tolist(), b.tolist())
                         for a, b in zip(v[:-1], v[1:])) for p in points])


def _dense(corners: np.ndarray, per_leg: int) -> np.ndarray:
    """A plan as the planners return it: straight legs sampled every few millimetres."""
    legs = [np.linspace(a, b, per_leg, endpoint=False) for a, b in zip(corners[:-1], corners[1:])]
    return np.vstack([*legs, corners[-1:]])


coords = st.floats(-5.0, 15.0, allow_nan=False, allow_infinity=False)
corner_lists = st.lists(st.tuples(coords, coords), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(corner_lists, st.integers(1, 200), st.integers(0, 2**31 - 1))
def test_polyline_distance_is_the_nearest_segment_of_the_dense_plan(corners, per_leg, seed):
    corners = np.array(corners, dtype=float)
    plan = _dense(corners, per_leg) if len(corners) > 1 else corners
    points = np.random.default_rng(seed).uniform(-6.0, 16.0, (40, 2))
    brute = _brute(points, plan)
    np.testing.assert_allclose(polyline_distance(points, plan), brute, atol=1e-7)
    np.testing.assert_allclose(segments_distance(points, plan), brute, atol=1e-12)


def test_straight_runs_merge_to_their_corners_and_turns_stay():
    corners = np.array([[1.0, 1.0], [5.0, 2.0], [5.0, 8.0], [2.0, 3.0]])
    merged = drop_collinear(_dense(corners, 500))  # 1,501 points
    np.testing.assert_allclose(merged, corners, atol=1e-12)
    # A reversal is no straight run: going 0 -> 2 and back to 1 keeps the far end.
    back = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]])
    np.testing.assert_array_equal(drop_collinear(back), back)
    # Repeated points collapse to the two ends; a point stays a point.
    np.testing.assert_array_equal(drop_collinear(np.ones((5, 2))), np.ones((2, 2)))
    np.testing.assert_array_equal(drop_collinear(np.array([[3.0, 4.0]])), [[3.0, 4.0]])
    # A curve (no three points on a line) is kept whole.
    arc = np.c_[np.cos(np.linspace(0, 1, 50)), np.sin(np.linspace(0, 1, 50))]
    assert len(drop_collinear(arc)) == 50

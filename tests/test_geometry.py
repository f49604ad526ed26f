"""Point-to-polyline distances (route corridors, greedy information gain): the merged
straight runs of a dense plan give the distances of every segment."""

from __future__ import annotations

import numpy as np
import pytest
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


def _drop_collinear_numpy(vertices, tol_m=1e-9):
    # The array form of the merge (what the compiled one replaced), pass for pass.
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    while len(v) > 2:
        a, b, c = v[:-2], v[1:-1], v[2:]
        ac, ab = c - a, b - a
        den = np.einsum("ij,ij->i", ac, ac)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(den > 0, np.einsum("ij,ij->i", ab, ac) / den, 0.0)
        np.clip(t, 0.0, 1.0, out=t)
        off = ab - t[:, None] * ac
        cand = np.flatnonzero(np.einsum("ij,ij->i", off, off) <= tol_m * tol_m)
        if not len(cand):
            break
        starts = np.r_[True, np.diff(cand) > 1]
        run_start = cand[starts][np.cumsum(starts) - 1]
        v = np.delete(v, cand[(cand - run_start) % 2 == 0] + 1, axis=0)
    return v


@pytest.mark.parametrize("seed", range(6))
def test_compiled_merge_is_the_array_merge_to_the_bit(seed):
    rng = np.random.default_rng(seed)
    corners = rng.uniform(0, 10, (rng.integers(2, 6), 2))
    plan = _dense(corners, int(rng.integers(5, 300)))
    # Repeated points, points a hair off the line (1e-10 m: within the tolerance; 1e-8 m:
    # beyond it), and a tolerance of 1 mm on a noisy copy.
    plan = np.repeat(plan, rng.integers(1, 3, len(plan)), axis=0)
    jitter = plan + rng.choice([0.0, 1e-10, 1e-8], plan.shape)
    for v, tol in ((plan, 1e-9), (jitter, 1e-9), (jitter + rng.normal(0, 1e-4, plan.shape),
                                                   1e-3)):
        np.testing.assert_array_equal(drop_collinear(v, tol), _drop_collinear_numpy(v, tol))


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


def test_an_axis_is_validated_once_and_others_every_time():
    from lsrc_env.geometry import coordinate_axis

    axis = coordinate_axis([0.5, 1.5, 2.5], "x_m")
    assert not axis.flags.writeable
    assert coordinate_axis(axis, "x_m") is axis  # returned as is: read-only, validated
    # A read-only array that did not come from it is checked (and copied).
    raw = np.array([0.0, 1.0, 5.0])
    raw.setflags(write=False)
    with pytest.raises(ValueError, match="x_m must be uniformly spaced"):
        coordinate_axis(raw, "x_m")
    assert coordinate_axis(raw, "x_m", uniform=False) is not raw
    # Validated without the uniform check: checked again when uniformity is asked for.
    loose = coordinate_axis([0.0, 1.0, 5.0], "y_m", uniform=False)
    with pytest.raises(ValueError, match="y_m must be uniformly spaced"):
        coordinate_axis(loose, "y_m")
    # A writable array is copied and checked every time.
    w = np.array([0.0, 1.0, 2.0])
    out = coordinate_axis(w, "x_m")
    assert out is not w and coordinate_axis(w, "x_m") is not out
    with pytest.raises(ValueError, match="at least 4"):
        coordinate_axis(axis, "x_m", min_size=4)

"""The batched press and fit: the per-footstep path's readings for the same normals, a
footstep's reading independent of the batch, and the per-footstep path's errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.random import STREAM_NUGGET, STREAM_PACKING, STREAM_TRACE, normals, split_key
from lsrc_env.sensing.batched import press_and_fit, press_parameters
from lsrc_env.sensing.footstep import GAITS, SPIRIT_TOE, TRAVELER_TOE, measure_ground


class CounterRng:
    """Stands in for a numpy Generator in ``measure_ground``: the packing normal first (when
    the gait draws one), then the trace's 2T + 1, from the counters of one footstep."""

    def __init__(self, key: int, index: int) -> None:
        self.key, self.index = key, index

    def standard_normal(self, size=None):
        if size is None:
            return float(normals(self.key, self.index, STREAM_PACKING, 1)[0])
        return normals(self.key, self.index, STREAM_TRACE, size)


def _ground(rng, n):
    alpha = np.exp(rng.normal(0.2, 1.2, n))
    crust = np.where(rng.random(n) < 0.3, rng.uniform(0.5, 9.0, n), 0.0)
    return alpha, crust, np.where(crust > 0, rng.uniform(0.2, 1.5, n), 0.0)


def _batch(alpha, crust, thick, key, index, gait, toe=SPIRIT_TOE, nugget=0.0, floor=0.0):
    n = alpha.size
    k0, k1 = split_key(key)
    return press_and_fit(alpha, crust, thick, np.full(n, k0), np.full(n, k1),
                         np.asarray(index, dtype=np.int64), np.zeros(n, np.int64),
                         np.full(n, nugget), press_parameters(gait, toe), floor)


@pytest.mark.parametrize("gait", ["crawl_n_sense", "trot_walk"])
@pytest.mark.parametrize("toe", [SPIRIT_TOE, TRAVELER_TOE], ids=["spirit", "traveler"])
def test_batched_readings_are_measure_grounds_for_the_same_normals(gait, toe):
    g = GAITS[gait]
    alpha, crust, thick = _ground(np.random.default_rng(3), 120)
    key = 0xDEADBEEF12345
    index = np.arange(120) * 7 + 3
    a, r2 = _batch(alpha, crust, thick, key, index, g, toe)
    for f in range(120):
        (est,) = measure_ground(alpha[f:f + 1], crust[f:f + 1], thick[f:f + 1],
                                CounterRng(key, int(index[f])), g, toe)
        assert (a[f], r2[f]) == (est.alpha_ncm3, est.r2), f


def test_the_nugget_and_the_floor_are_the_environments_formulas():
    g = GAITS["trot_walk"]
    alpha, crust, thick = _ground(np.random.default_rng(4), 50)
    key, s = 99, 0.4
    a, r2 = _batch(alpha, crust, thick, key, np.arange(50), g, nugget=s, floor=0.01)
    z = normals(key, np.arange(50), STREAM_NUGGET, 1)[:, 0]
    # The C library's exp, as the compiled kernel calls it (numpy's vectorised exp may differ
    # in the last bit on some CPUs).
    under = np.array([a * math.exp(s * zf - 0.5 * s * s) for a, zf in zip(alpha, z)])
    b, q = _batch(under, crust, thick, key, np.arange(50), g)
    np.testing.assert_array_equal(a, np.maximum(b, 0.01))
    np.testing.assert_array_equal(r2, q)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(0.02, 30.0), st.integers(0, 2**31), st.integers(0, 3)),
                min_size=1, max_size=8))
def test_a_footsteps_reading_does_not_depend_on_its_batch(rows):
    g = GAITS["trot_walk"]
    keys = [1, 2**40 + 5, 2**63 + 11, 123456789]
    alpha = np.array([r[0] for r in rows])
    zero = np.zeros(alpha.size)
    index = np.array([r[1] for r in rows], dtype=np.int64)
    key_words = [split_key(keys[r[2]]) for r in rows]
    k0 = np.array([k[0] for k in key_words], dtype=np.uint64)
    k1 = np.array([k[1] for k in key_words], dtype=np.uint64)
    p = press_parameters(g, SPIRIT_TOE)
    lane = np.zeros(alpha.size, np.int64)
    a, r2 = press_and_fit(alpha, zero, zero, k0, k1, index, lane, zero, p)
    for f in range(alpha.size):
        one = press_and_fit(alpha[f:f + 1], zero[:1], zero[:1], k0[f:f + 1], k1[f:f + 1],
                            index[f:f + 1], lane[:1], zero[:1], p)
        assert (one[0][0], one[1][0]) == (a[f], r2[f])


def test_bad_ground_raises_the_per_footstep_errors():
    g = GAITS["trot_walk"]
    one, zero = np.ones(3), np.zeros(3)
    bad = one.copy()
    bad[1] = -1.0
    with pytest.raises(ValueError, match=r"alpha_ncm3 must be finite and > 0.*footstep 1"):
        _batch(bad, zero, zero, 1, [0, 1, 2], g)
    crust = zero.copy()
    crust[2] = 3.0
    with pytest.raises(ValueError, match="crust_thickness_cm must be > 0"):
        _batch(one, crust, zero, 1, [0, 1, 2], g)
    with pytest.raises(ValueError, match="finite and >= 0"):
        _batch(one, -one, zero, 1, [0, 1, 2], g)
    a, r2 = _batch(np.empty(0), np.empty(0), np.empty(0), 1, [], g)
    assert a.shape == r2.shape == (0,)

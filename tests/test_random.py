"""The counter-based normals: Philox's known answers, determinism, moments, independence
across keys and counters, and that a number does not depend on what is drawn with it."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from lsrc_env.random import (
    STREAM_LOCALISATION,
    STREAM_NUGGET,
    STREAM_PACKING,
    STREAM_TRACE,
    episode_key,
    fill_normals,
    normal_at,
    normal_pair,
    normals,
    philox4x32,
    split_key,
)


@numba.njit
def _philox(c, k):
    return np.array(philox4x32(c[0], c[1], c[2], c[3], k[0], k[1]))


@pytest.mark.parametrize("counter, key, expected", [
    # Random123's kat_vectors for philox4x32 with 10 rounds.
    ((0, 0, 0, 0), (0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
    ((0xFFFFFFFF,) * 4, (0xFFFFFFFF,) * 2, (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
    ((0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344), (0xA4093822, 0x299F31D0),
     (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1)),
])
def test_philox_gives_the_random123_known_answers(counter, key, expected):
    out = _philox(np.array(counter, np.uint64), np.array(key, np.uint64))
    assert [int(v) for v in out] == list(expected)


def test_normals_are_deterministic_and_fill_equals_one_at_a_time():
    k0, k1 = split_key(0x0123456789ABCDEF)
    out = np.empty(7)
    fill_normals(out, k0, k1, 42, STREAM_TRACE, 3)
    again = np.empty(7)
    fill_normals(again, k0, k1, 42, STREAM_TRACE, 3)
    np.testing.assert_array_equal(out, again)
    assert out.tolist() == [normal_at(k0, k1, 42, STREAM_TRACE, 3, j) for j in range(7)]
    assert normal_pair(k0, k1, 42, STREAM_TRACE, 3) == tuple(out[:2])
    np.testing.assert_array_equal(normals(0x0123456789ABCDEF, 42, STREAM_TRACE, 7, lane=3),
                                  out)


def test_normals_have_the_moments_and_distribution_of_a_standard_normal():
    z = normals(2024, np.arange(4000), STREAM_TRACE, 250).ravel()  # 1e6 normals
    n = z.size
    assert abs(z.mean()) < 5 / np.sqrt(n)
    assert abs(z.var() - 1) < 5 * np.sqrt(2 / n)
    assert abs(stats.skew(z)) < 5 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(z)) < 5 * np.sqrt(24 / n)
    assert stats.kstest(z, "norm").pvalue > 1e-3
    # Both halves of a Box-Muller pair, and the tails.
    assert stats.kstest(z[0::2], "norm").pvalue > 1e-3
    assert stats.kstest(z[1::2], "norm").pvalue > 1e-3
    assert abs((np.abs(z) > 3).mean() - 2 * stats.norm.sf(3)) < 5 * np.sqrt(0.0027 / n)


@pytest.mark.parametrize("other", ["key", "index", "stream", "lane", "pair half"])
def test_streams_of_neighbouring_keys_and_counters_are_uncorrelated(other):
    m = 200_000
    index = np.arange(m)
    base = normals(7, index, STREAM_PACKING, 2)
    if other == "key":
        b = normals(8, index, STREAM_PACKING, 2)[:, 0]
    elif other == "index":
        b = normals(7, index + 1, STREAM_PACKING, 2)[:, 0]
    elif other == "stream":
        b = normals(7, index, STREAM_NUGGET, 2)[:, 0]
    elif other == "lane":
        b = normals(7, index, STREAM_PACKING, 2, lane=1)[:, 0]
    else:
        b = base[:, 1]
    a = base[:, 0]
    assert abs(np.corrcoef(a, b)[0, 1]) < 5 / np.sqrt(m)
    # Independent, not only uncorrelated: the squares (a dependence of spread) too.
    assert abs(np.corrcoef(a * a, b * b)[0, 1]) < 5 / np.sqrt(m)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2**64 - 1), st.integers(0, 2**32 - 1),
                          st.sampled_from([STREAM_PACKING, STREAM_TRACE, STREAM_NUGGET,
                                           STREAM_LOCALISATION]),
                          st.integers(0, 7)), min_size=1, max_size=6),
       st.integers(1, 9))
def test_a_number_does_not_depend_on_what_is_drawn_with_it(rows, count):
    for stream in {r[2] for r in rows}:
        keys = [r[0] for r in rows]
        index = [r[1] for r in rows]
        lane = [r[3] for r in rows]
        batch = normals(keys, index, stream, count, lane=lane)
        for i, (key, idx, _, ln) in enumerate(rows):
            np.testing.assert_array_equal(batch[i], normals(key, idx, stream, count,
                                                            lane=ln))
            assert np.isfinite(batch[i]).all()


def test_episode_keys_follow_the_seed_sequence_and_bad_keys_are_refused():
    a = episode_key(np.random.SeedSequence(5).spawn(3)[1])
    assert a == episode_key(np.random.SeedSequence(5).spawn(3)[1])
    assert a != episode_key(np.random.SeedSequence(6).spawn(3)[1])
    assert 0 <= a < 2**64
    for bad in (-1, 2**64):
        with pytest.raises(ValueError, match="key"):
            split_key(bad)
    with pytest.raises(ValueError, match=">= 0"):
        normals(1, -1, STREAM_TRACE, 3)

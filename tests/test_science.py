"""Tests of lsrc_env.science: the science reward on the lab's real hypothesis data set, its
terms and normalisation, target selection, hypothesis files and resampling."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.mapping import IncrementalGP, MapFileError, MapGrid
from lsrc_env.science import (
    Hypothesis,
    ScienceWeights,
    discrepancy_z,
    load_hypothesis_npz,
    resample_to_grid,
    science_reward,
    select_targets,
)

DISCREPANCY_ONLY = ScienceWeights(discrepancy=1.0, fitness=0.0, information=0.0)


@pytest.fixture(scope="module")
def erodibility(data_dir):
    """The lassie-decisionmaking transect: 22 locations, 30 samples each, hypotheses H0/H1."""
    return scipy.io.loadmat(data_dir / "hypotheses" / "erodibility_dataset.mat")


def transect_maps(data, samples_key):
    """Krige the samples along the transect (location index as x in m) on a 0.25 m grid.

    GP settings come from the samples themselves: noise var = pooled within-location
    variance, signal var = total variance, length scale = one location spacing.
    """
    loc = data["x"].ravel().astype(float)
    y = data[samples_key]  # (30 samples, 22 locations)
    grid = MapGrid(np.arange(loc[0], loc[-1] + 1e-9, 0.25), np.array([0.0]))
    gp = IncrementalGP(grid.xy, length_scale_m=1.0, signal_var=float(y.var()),
                       noise_var=float(y.var(axis=0, ddof=1).mean()), prior_mean="running")
    xy = np.column_stack([np.tile(loc, y.shape[0]), np.zeros(y.size)])
    gp.add_batch(xy, y.ravel())
    h0 = resample_to_grid(loc, np.array([0.0]), data["ymean_H0"], grid.x_m, grid.y_m)
    return grid, gp.mean.reshape(grid.shape), gp.std.reshape(grid.shape), h0


def test_erodibility_file_is_what_the_test_assumes(erodibility):
    h0, h1 = erodibility["ymean_H0"].ravel(), erodibility["ymean_H1"].ravel()
    assert erodibility["y_H1"].shape == (30, 22) and erodibility["y_H0"].shape == (30, 22)
    np.testing.assert_array_equal(erodibility["x"].ravel(), np.arange(1, 23))
    differ = np.flatnonzero(np.abs(h1 - h0) > 1e-9) + 1  # 1-based locations
    np.testing.assert_array_equal(differ, np.arange(6, 14))  # H1 departs at locations 6-13
    assert np.argmax(np.abs(h1 - h0)) + 1 == 8  # by 6 units at location 8


def test_discrepancy_peaks_where_h1_departs_from_h0(erodibility):
    """Measurements drawn under H1, hypothesis = H0's mean: reward where they differ."""
    grid, mean, std, h0 = transect_maps(erodibility, "y_H1")
    x = grid.x_m
    z = discrepancy_z(mean, std, h0)[0]
    reward = science_reward(mean, std, hypothesis=h0, weights=DISCREPANCY_ONLY)[0]
    assert abs(x[np.argmax(z)] - 8.0) <= 1.0
    gap = np.abs(erodibility["ymean_H1"] - erodibility["ymean_H0"]).ravel()
    assert scipy.stats.spearmanr(z[::4], gap).statistic > 0.7  # z at the 22 locations
    core = (x >= 6) & (x <= 11)  # |H1 − H0| >= 2, i.e. >= 1.8 sample stds
    agree = (x <= 5) | (x >= 14)
    assert reward[core].min() > 0.99
    assert reward[agree].mean() < 0.1  # ≈ flat where the hypotheses agree
    assert reward[agree].max() < 0.6 < reward[core].min()
    first = select_targets(reward[None, :], grid.x_m, grid.y_m, k=3, min_spacing_m=3.0)[0]
    assert 6.0 <= first[0] <= 11.0


def test_discrepancy_is_flat_when_data_follow_the_hypothesis(erodibility):
    """Control: measurements drawn under H0 against H0 never reach the z0 = 2 sigma mark."""
    _, mean, std, h0 = transect_maps(erodibility, "y_H0")
    z = discrepancy_z(mean, std, h0)
    assert z.max() < ScienceWeights().discrepancy_scale
    reward = science_reward(mean, std, hypothesis=h0, weights=DISCREPANCY_ONLY)
    assert reward.max() < 1.0 - np.exp(-0.5)


def test_reward_terms_and_normalisation():
    mean = np.array([[1.0, 1.0, 3.0]])
    std = np.array([[0.0, 2.0, 0.5]])
    fit = np.array([[1.0, 0.2, 1.0]])
    info = science_reward(mean, std, weights=ScienceWeights(fitness=0, discrepancy=0))
    np.testing.assert_allclose(info, 1 - np.exp(-(std**2)))
    low_fit = science_reward(mean, std, fitness=fit,
                             weights=ScienceWeights(information=0, discrepancy=0))
    np.testing.assert_allclose(low_fit, 1 - fit)
    disc = science_reward(mean, std, hypothesis=np.ones((1, 3)), hypothesis_std=0.5,
                          weights=DISCREPANCY_ONLY)
    z = np.array([0.0, 0.0, 2.0 / np.sqrt(0.5)])
    np.testing.assert_allclose(disc[0], 1 - np.exp(-0.5 * (z / 2.0) ** 2))
    both = science_reward(mean, std, fitness=fit, weights=ScienceWeights(2.0, 1.0, 3.0))
    np.testing.assert_allclose(both, (1.0 * low_fit + 3.0 * info) / 4.0)  # no hypothesis term


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1),
       w=st.tuples(*[st.floats(0.01, 10)] * 3), scale=st.floats(0.1, 10))
def test_reward_is_bounded_and_monotone(seed, w, scale):
    rng = np.random.default_rng(seed)
    mean, h = rng.normal(1, 1, (2, 4, 5))
    std = rng.uniform(0, 3, (4, 5))
    fit = rng.uniform(0, 1, (4, 5))
    weights = ScienceWeights(*w, discrepancy_scale=scale)
    r = science_reward(mean, std, fitness=fit, hypothesis=h, weights=weights)
    assert np.all((r >= 0) & (r <= 1))
    # Lower fitness or a larger departure from the hypothesis never lowers the reward.
    assert np.all(science_reward(mean, std, fitness=fit * 0.5, hypothesis=h,
                                 weights=weights) >= r)
    away = mean + np.sign(mean - h)
    assert np.all(science_reward(away, std, fitness=fit, hypothesis=h, weights=weights) >= r)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"std": -np.ones((2, 2))}, "std must be >= 0"),
        ({"std": np.ones((2, 3))}, "shape of mean"),
        ({"fitness": np.full((2, 2), np.nan)}, "fitness contains NaN"),
        ({"hypothesis_std": 1.0}, "without a hypothesis"),
        ({"hypothesis": np.ones((2, 2)), "hypothesis_std": -1.0}, "hypothesis_std"),
        ({"weights": ScienceWeights(0.0, 0.0, 0.0)}, "all 0"),
    ],
)
def test_science_reward_rejects_bad_input(kwargs, match):
    args = {"mean": np.ones((2, 2)), "std": np.ones((2, 2)), **kwargs}
    with pytest.raises(ValueError, match=match):
        science_reward(**args)


def test_science_weights_validate():
    with pytest.raises(ValueError, match="fitness"):
        ScienceWeights(fitness=-1.0)
    with pytest.raises(ValueError, match="discrepancy_scale"):
        ScienceWeights(discrepancy_scale=0.0)


# ----------------------------------------------------------------------------- targets
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(0, 8), spacing=st.floats(0, 4))
def test_targets_respect_spacing_mask_and_order(seed, k, spacing):
    grid = MapGrid.from_extent(0, 6, 0, 4, 0.25)
    rng = np.random.default_rng(seed)
    reward = rng.uniform(0, 1, grid.shape)
    mask = rng.uniform(size=grid.shape) > 0.3
    t = select_targets(reward, grid.x_m, grid.y_m, k, spacing, mask)
    assert t.shape[1] == 2 and len(t) <= k
    iy, ix = grid.index_of(t)
    assert mask[iy, ix].all()
    assert np.all(np.diff(reward[iy, ix]) <= 0)  # best first
    d = np.hypot(*(t[:, None] - t[None]).transpose(2, 0, 1))
    assert np.all(d[~np.eye(len(t), dtype=bool)] >= spacing)
    if len(t) < k:  # stopped early only because no allowed cell is far enough from all
        free = mask.ravel().copy()
        for p in t:
            free &= np.hypot(*(grid.xy - p).T) >= max(spacing, 1e-12)
        assert not free.any()
    if len(t):  # the first target is the best allowed cell
        assert reward[iy[0], ix[0]] == reward[mask].max()


def test_targets_are_deterministic_on_ties_and_fewer_when_space_runs_out():
    x, y = np.arange(5.0), np.arange(3.0)
    flat = np.zeros((3, 5))
    t = select_targets(flat, x, y, k=3, min_spacing_m=2.0)
    np.testing.assert_array_equal(t, [[0, 0], [2, 0], [4, 0]])  # lowest row-major index first
    few = select_targets(flat, x, y, k=10, min_spacing_m=10.0)
    np.testing.assert_array_equal(few, [[0, 0]])
    none = select_targets(flat, x, y, k=2, min_spacing_m=1.0, mask=np.zeros((3, 5), bool))
    assert none.shape == (0, 2)
    with pytest.raises(ValueError, match="mask"):
        select_targets(flat, x, y, 2, 1.0, mask=np.ones((3, 5)))
    with pytest.raises(ValueError, match="k must be"):
        select_targets(flat, x, y, -1, 1.0)


# ----------------------------------------------------------------------------- hypotheses
def test_resample_is_exact_on_linear_fields_and_clamps_outside():
    xs, ys = np.array([0.0, 1.0, 3.0, 6.0]), np.array([-1.0, 2.0])
    field = 2.0 * xs[None, :] - 0.5 * ys[:, None] + 1.0
    xq, yq = np.linspace(0, 6, 13), np.linspace(-1, 2, 7)
    np.testing.assert_allclose(resample_to_grid(xs, ys, field, xq, yq),
                               2.0 * xq[None, :] - 0.5 * yq[:, None] + 1.0, atol=1e-12)
    out = resample_to_grid(xs, ys, field, np.array([-5.0, 10.0]), np.array([5.0]))
    np.testing.assert_allclose(out, [[field[1, 0], field[1, -1]]])
    transect = resample_to_grid(xs, np.array([0.0]), field[:1], xq, yq)  # 1-D hypothesis
    assert transect.shape == (7, 13) and np.all(transect == transect[0])


def test_hypothesis_npz_round_trip_and_errors(tmp_path, erodibility):
    loc = erodibility["x"].ravel().astype(float)
    np.savez(tmp_path / "h0.npz", x=loc, y=np.array([0.0]), mean=erodibility["ymean_H0"],
             std=np.full((1, 22), 0.5))
    hyp = load_hypothesis_npz(tmp_path / "h0.npz")
    assert isinstance(hyp, Hypothesis)
    mean, std = hyp.on_grid(loc, np.array([0.0, 1.0]))
    np.testing.assert_allclose(mean, np.repeat(erodibility["ymean_H0"], 2, axis=0))
    np.testing.assert_allclose(std, 0.5)
    np.savez(tmp_path / "nomean.npz", x=loc, y=np.array([0.0]))
    with pytest.raises(MapFileError, match=r"nomean\.npz.*'mean'"):
        load_hypothesis_npz(tmp_path / "nomean.npz")
    np.savez(tmp_path / "negstd.npz", x=loc, y=np.array([0.0]), mean=erodibility["ymean_H0"],
             std=-np.ones((1, 22)))
    with pytest.raises(MapFileError, match=r"negstd\.npz.*'std'"):
        load_hypothesis_npz(tmp_path / "negstd.npz")
    np.savez(tmp_path / "order.npz", x=loc[::-1], y=np.array([0.0]),
             mean=erodibility["ymean_H0"])
    with pytest.raises(MapFileError, match=r"order\.npz.*'x'.*increasing"):
        load_hypothesis_npz(tmp_path / "order.npz")

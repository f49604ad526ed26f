"""Tests of lsrc_env.mapping: incremental kriging against scikit-learn and closed forms,
per-measurement noise, hyperparameter fitting and its held-out check on real and simulated
data, map grids, the strength/fitness mapper, its npz files and figures.

``OMP_NUM_THREADS=1 .venv/bin/python tests/test_mapping.py`` prints the evaluation tables of
``docs/physics/mapping.md`` (fixed vs fitted hyperparameters, R² weighting; a few minutes).
"""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import rankdata, spearmanr
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from lsrc_env.mapping import (
    PAPER_HYPERPARAMETERS,
    Hyperparameters,
    IncrementalGP,
    MapFileError,
    MapGrid,
    StrengthMapper,
    cross_validate_hyperparameters,
    fit_hyperparameters,
    load_map_npz,
    log_marginal_likelihood,
    r2_noise_scale,
)
from lsrc_env.mapping import maps as maps_module
from lsrc_env.mapping.maps import (
    FITNESS_NOISE_VAR,
    FITNESS_PRIOR_MEAN,
    FITNESS_SIGNAL_VAR,
    HYPERPARAMETER_KEYS,
    R2_NOISE_FLOOR,
)

C, L_M, N = 5.0, 0.5, 0.2  # the paper's Table "GPR hyperparameters"


def sklearn_maps(xy, y, grid_xy, prior, length_m=L_M, signal_var=C, noise_var=N):
    """scikit-learn reference: mean and *latent* std (its std includes the white noise)."""
    kernel = (ConstantKernel(signal_var, "fixed") * RBF(length_m, "fixed")
              + WhiteKernel(noise_var, "fixed"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gpr = GaussianProcessRegressor(kernel, optimizer=None, alpha=0.0).fit(xy, y - prior)
        mean, std = gpr.predict(grid_xy, return_std=True)
    return mean + prior, np.sqrt(np.maximum(std**2 - noise_var, 0.0)), std


def random_problem(seed, n, extent=4.0, g=150):
    rng = np.random.default_rng(seed)
    grid = rng.uniform(0, extent, (g, 2))
    xy = rng.uniform(0, extent, (n, 2))
    y = 1.2 + np.sin(xy[:, 0]) + rng.normal(0, 0.4, n)
    return grid, xy, y


# ----------------------------------------------------------------------------- IncrementalGP
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40),
       prior=st.floats(-3, 3, allow_nan=False))
def test_incremental_equals_sklearn_fixed_prior(seed, n, prior):
    grid, xy, y = random_problem(seed, n)
    gp = IncrementalGP(grid, prior_mean=prior, capacity=2)
    for p, v in zip(xy, y):
        gp.add(p, v)
    mean, latent, _ = sklearn_maps(xy, y, grid, prior)
    np.testing.assert_allclose(gp.mean, mean, atol=1e-6, rtol=0)
    np.testing.assert_allclose(gp.std, latent, atol=1e-6, rtol=0)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40), split=st.integers(0, 40))
def test_running_mean_equals_sklearn_on_centred_data(seed, n, split):
    grid, xy, y = random_problem(seed, n)
    gp = IncrementalGP(grid, prior_mean="running")
    k = min(split, n)
    gp.add_batch(xy[:k], y[:k])  # a block, then single adds: the running mean moves each time
    for p, v in zip(xy[k:], y[k:]):
        gp.add(p, v)
    mean, latent, _ = sklearn_maps(xy, y, grid, y.mean())
    assert gp.prior_mean_value == pytest.approx(y.mean(), abs=1e-12)
    np.testing.assert_allclose(gp.mean, mean, atol=1e-6, rtol=0)
    np.testing.assert_allclose(gp.std, latent, atol=1e-6, rtol=0)


def test_predict_off_grid_matches_sklearn_and_grid_values():
    grid, xy, y = random_problem(7, 30)
    gp = IncrementalGP(grid, prior_mean=1.0)
    gp.add_batch(xy, y)
    q = np.random.default_rng(1).uniform(-1, 5, (4, 6, 2))
    mean, std = gp.predict(q)
    ref_mean, ref_std, _ = sklearn_maps(xy, y, q.reshape(-1, 2), 1.0)
    assert mean.shape == std.shape == (4, 6)
    np.testing.assert_allclose(mean.ravel(), ref_mean, atol=1e-9)
    np.testing.assert_allclose(std.ravel(), ref_std, atol=1e-9)
    on_grid = gp.predict(grid)
    np.testing.assert_allclose(on_grid[0], gp.mean, atol=1e-10)
    np.testing.assert_allclose(on_grid[1], gp.std, atol=1e-10)


def test_sklearn_std_includes_noise_latent_std_does_not():
    """Documented difference: sklearn's std never drops below sqrt(n); the latent std does."""
    grid = np.array([[1.0, 1.0]])
    xy = np.repeat(grid, 50, axis=0)
    y = np.full(50, 2.0)
    gp = IncrementalGP(grid, prior_mean=0.0)
    gp.add_batch(xy, y)
    _, latent, noisy = sklearn_maps(xy, y, grid, 0.0)
    assert noisy[0] > np.sqrt(N)
    assert gp.std[0] < 0.1 < np.sqrt(N)
    assert gp.std[0] == pytest.approx(latent[0], abs=1e-9)


@pytest.mark.parametrize("k", [1, 2, 7])
def test_coincident_measurements_closed_form(k):
    """k measurements at one point: var = C n / (k C + n), mean = m + kC/(kC + n) (ȳ − m)."""
    gp = IncrementalGP(np.array([[0.0, 0.0], [100.0, 0.0]]), prior_mean=1.5)
    values = np.linspace(0.5, 1.0, k)
    for v in values:
        gp.add(np.zeros(2), v)
    var = C * N / (k * C + N)
    assert gp.var[0] == pytest.approx(var, rel=1e-12)
    assert gp.mean[0] == pytest.approx(1.5 + k * C / (k * C + N) * (values.mean() - 1.5),
                                       rel=1e-12)
    # 100 m = 200 length scales away the data carry no information: the prior holds.
    assert gp.std[1] == pytest.approx(np.sqrt(C), abs=1e-12)
    assert gp.mean[1] == pytest.approx(1.5, abs=1e-12)


def test_std_falls_near_measurements_and_is_prior_far_away():
    grid = MapGrid.from_extent(0, 20, 0, 4, 0.25)
    gp = IncrementalGP(grid.xy, prior_mean=1.0)
    before = gp.std.copy()
    np.testing.assert_allclose(before, np.sqrt(C))
    line = np.column_stack([np.linspace(0.5, 3.5, 13), np.full(13, 2.0)])
    gp.add_batch(line, np.ones(13))
    dist = np.min(np.hypot(*(grid.xy[:, None, :] - line[None]).transpose(2, 0, 1)), axis=1)
    assert np.all(gp.std <= before + 1e-12)  # data never increase uncertainty
    # More data never hurt: var <= the var given only the nearest measurement,
    # C − ρ²C²/(C + n) with ρ = exp(−d²/(2l²)).
    rho = np.exp(-(dist**2) / (2 * L_M**2))
    assert np.all(gp.var <= C - rho**2 * C**2 / (C + N) + 1e-12)
    assert gp.std[dist < 0.2].max() < 0.4 * np.sqrt(C)
    np.testing.assert_allclose(gp.std[dist > 5.0], np.sqrt(C), atol=1e-9)


def test_noise_free_duplicates_are_guarded():
    gp = IncrementalGP(np.array([[0.0, 0.0], [0.3, 0.0]]), noise_var=0.0, prior_mean=0.0)
    for _ in range(3):
        gp.add(np.zeros(2), 2.0)
    gp.add_batch(np.zeros((2, 2)), np.array([2.0, 2.0]))
    assert np.all(np.isfinite(gp.mean)) and np.all(np.isfinite(gp.std))
    assert gp.mean[0] == pytest.approx(2.0, abs=1e-6)  # interpolates the (repeated) datum
    assert gp.std[0] < 1e-3


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_add_order_and_batching_do_not_matter(seed):
    grid, xy, y = random_problem(seed, 25)
    perm = np.random.default_rng(seed).permutation(25)
    a = IncrementalGP(grid, prior_mean="running")
    for p, v in zip(xy, y):
        a.add(p, v)
    b = IncrementalGP(grid, prior_mean="running", capacity=1)
    b.add_batch(xy[perm[:10]], y[perm[:10]])
    b.add_batch(xy[perm[10:]], y[perm[10:]])
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-10)
    np.testing.assert_allclose(a.std, b.std, atol=1e-10)
    assert a.n == b.n == 25


def test_copy_is_independent_and_reset_restores_prior():
    grid, xy, y = random_problem(3, 20)
    gp = IncrementalGP(grid, prior_mean=0.7)
    gp.add_batch(xy[:10], y[:10])
    snap = gp.copy()
    gp.add_batch(xy[10:], y[10:])
    ref = IncrementalGP(grid, prior_mean=0.7)
    ref.add_batch(xy[:10], y[:10])
    np.testing.assert_allclose(snap.mean, ref.mean, atol=1e-12)
    snap.add_batch(xy[10:], y[10:])  # the snapshot keeps working after the original moved on
    np.testing.assert_allclose(snap.mean, gp.mean, atol=1e-10)
    gp.reset()
    assert gp.n == 0
    np.testing.assert_allclose(gp.mean, 0.7)
    np.testing.assert_allclose(gp.std, np.sqrt(C))


@pytest.mark.parametrize("prior", ["running", 0.7])
def test_grid_weights_give_the_mean_and_var_and_are_read_only(prior):
    # The documented reading of grid_weights (what the env's compiled refresh relies on),
    # checked against scikit-learn's posterior on the same points.
    grid, xy, y = random_problem(5, 25)
    gp = IncrementalGP(grid, prior_mean=prior)
    for p, v in zip(xy, y):
        gp.add(p, v)  # one footstep at a time: the compiled grid pass of add_point
    w, var = gp.grid_weights
    m = gp.prior_mean_value
    mean = (m + w[0]) - m * w[1] if prior == "running" else m + w[0]
    assert w.shape == ((2 if prior == "running" else 1), grid.shape[0])
    ref_mean, ref_std, _ = sklearn_maps(xy, y, grid, y.mean() if prior == "running" else prior)
    np.testing.assert_allclose(mean, ref_mean, atol=1e-9)
    np.testing.assert_allclose(np.sqrt(np.maximum(var, 0)), ref_std, atol=1e-9)
    with pytest.raises(ValueError, match="read-only"):
        w[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        var[0] = 1.0
    gp.add(xy[0] + 0.1, 1.0)  # the views stay valid and follow the model (no copy)
    np.testing.assert_array_equal(gp.grid_weights[1], var)


def test_running_prior_is_undefined_without_data():
    gp = IncrementalGP(np.zeros((3, 2)), prior_mean="running")
    assert np.all(np.isnan(gp.mean))
    gp.add(np.array([5.0, 5.0]), 1.3)
    assert gp.prior_mean_value == 1.3


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda gp: gp.add(np.array([np.nan, 0.0]), 1.0), "NaN or infinite positions"),
        (lambda gp: gp.add(np.array([0.0, 0.0]), np.inf), "NaN or infinite measurements"),
        (lambda gp: gp.add(np.zeros(3), 1.0), r"shape \(2,\)"),
        (lambda gp: gp.add_batch(np.zeros((2, 2)), np.array([1.0, np.nan])),
         "NaN or infinite measurements"),
        (lambda gp: gp.add_batch(np.zeros((2, 2)), np.ones(3)), "must have shape"),
        (lambda gp: gp.predict(np.array([[0.0, np.inf]])), "NaN or infinite"),
    ],
)
def test_bad_measurements_raise_and_leave_model_unchanged(call, match):
    gp = IncrementalGP(np.zeros((2, 2)), prior_mean=1.0)
    with pytest.raises(ValueError, match=match):
        call(gp)
    assert gp.n == 0


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"length_scale_m": 0.0}, ValueError),
        ({"signal_var": -1.0}, ValueError),
        ({"noise_var": np.nan}, ValueError),
        ({"prior_mean": "zero"}, ValueError),
        ({"prior_mean": True}, TypeError),
        ({"capacity": 0}, ValueError),
    ],
)
def test_bad_hyperparameters_raise(kwargs, error):
    with pytest.raises(error):
        IncrementalGP(np.zeros((2, 2)), **kwargs)


# ----------------------------------------------------------------------------- per-point noise
def sklearn_heteroscedastic(xy, y, grid_xy, prior, noise, length_m=L_M, signal_var=C):
    """scikit-learn refit with per-point noise (``alpha``): mean and latent std on the grid."""
    kernel = ConstantKernel(signal_var, "fixed") * RBF(length_m, "fixed")
    gpr = GaussianProcessRegressor(kernel, optimizer=None, alpha=noise).fit(xy, y - prior)
    mean, std = gpr.predict(grid_xy, return_std=True)  # alpha is not in the predictive std
    return mean + prior, std


@pytest.mark.parametrize("prior", ["running", 0.9])
@pytest.mark.parametrize("tensor", [True, False])
def test_per_point_noise_equals_a_sklearn_refit(prior, tensor):
    rng = np.random.default_rng(11)
    grid = MapGrid.from_extent(0, 4, 0, 3, 0.2).xy if tensor else rng.uniform(0, 4, (120, 2))
    xy = rng.uniform(0, 4, (40, 2))
    y = 1.2 + np.sin(xy[:, 0]) + rng.normal(0, 0.4, 40)
    noise = rng.uniform(0.02, 1.0, 40)
    gp = IncrementalGP(grid, prior_mean=prior, capacity=4)
    for p, v, n in zip(xy[:15], y[:15], noise[:15]):
        gp.add(p, v, noise_var=n)  # footstep by footstep (add_point)
    gp.add_batch(xy[15:30], y[15:30], noise_var=noise[15:30])  # a block
    for p, v, n in zip(xy[30:], y[30:], noise[30:]):
        gp.add(p, v, noise_var=n)  # row appends on top of the block
    mean, latent = sklearn_heteroscedastic(xy, y, grid, y.mean() if prior == "running" else
                                           prior, noise)
    np.testing.assert_allclose(gp.mean, mean, atol=1e-9, rtol=0)
    np.testing.assert_allclose(gp.std, latent, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(gp.noise_vars, noise)
    q = rng.uniform(0, 4, (7, 2))
    ref_q = sklearn_heteroscedastic(xy, y, q, gp.prior_mean_value, noise)
    np.testing.assert_allclose(np.concatenate(gp.predict(q)), np.concatenate(ref_q), atol=1e-9)


def test_per_point_noise_closed_form_at_one_point():
    """Two readings at one point: precision adds, 1/var = 1/C + 1/n₁ + 1/n₂, and each reading
    is weighted by its precision."""
    gp = IncrementalGP(np.array([[0.0, 0.0]]), prior_mean=1.0)
    gp.add(np.zeros(2), 3.0, noise_var=0.1)
    gp.add(np.zeros(2), -1.0, noise_var=2.0)
    var = 1.0 / (1.0 / C + 1.0 / 0.1 + 1.0 / 2.0)
    assert gp.var[0] == pytest.approx(var, rel=1e-12)
    assert gp.mean[0] == pytest.approx(1.0 + var * (2.0 / 0.1 - 2.0 / 2.0), rel=1e-12)


def test_noise_var_equal_to_the_default_is_the_default_arithmetic():
    """Passing the model's own noise_var takes the same floating-point path as passing none,
    bit for bit (the environment's default footsteps pass none)."""
    grid, xy, y = random_problem(4, 30)
    a, b = IncrementalGP(grid, prior_mean="running"), IncrementalGP(grid, prior_mean="running")
    for p, v in zip(xy[:20], y[:20]):
        a.add(p, v)
        b.add(p, v, noise_var=N)
    a.add_batch(xy[20:], y[20:])
    b.add_batch(xy[20:], y[20:], noise_var=np.full(10, N))
    for wa, wb in zip(a.grid_weights, b.grid_weights):
        np.testing.assert_array_equal(wa, wb)
    np.testing.assert_array_equal(a.noise_vars, np.full(30, N))


def test_a_noisier_reading_pulls_the_map_less():
    grid = np.array([[0.0, 0.0]])
    quiet, loud = IncrementalGP(grid, prior_mean=1.0), IncrementalGP(grid, prior_mean=1.0)
    quiet.add(np.zeros(2), 3.0, noise_var=0.2)
    loud.add(np.zeros(2), 3.0, noise_var=2.0)
    assert 1.0 < loud.mean[0] < quiet.mean[0] < 3.0
    assert quiet.std[0] < loud.std[0] < np.sqrt(C)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda gp: gp.add(np.zeros(2), 1.0, noise_var=-0.1), "noise_var must be >= 0"),
        (lambda gp: gp.add(np.zeros(2), 1.0, noise_var=np.nan), "noise_var must be finite"),
        (lambda gp: gp.add_batch(np.zeros((2, 2)), np.ones(2), noise_var=np.ones(3)),
         r"noise_var must be a float or have shape \(2,\)"),
        (lambda gp: gp.add_batch(np.zeros((2, 2)), np.ones(2), noise_var=[0.1, -1.0]),
         "noise_var must be finite and >= 0"),
    ],
)
def test_bad_noise_var_raises_and_leaves_model_unchanged(call, match):
    gp = IncrementalGP(np.zeros((2, 2)), prior_mean=1.0)
    with pytest.raises(ValueError, match=match):
        call(gp)
    assert gp.n == 0


# ----------------------------------------------------------------------------- MapGrid
def test_map_grid_from_extent_cell_centres_and_row_major_xy():
    grid = MapGrid.from_extent(0.0, 15.0, 0.0, 10.0, 0.1)
    assert grid.shape == (100, 150) and grid.size == 15_000
    assert grid.x_m[0] == pytest.approx(0.05) and grid.x_m[-1] == pytest.approx(14.95)
    assert grid.extent == pytest.approx((0.0, 15.0, 0.0, 10.0))
    iy, ix = 37, 121
    assert tuple(grid.xy[iy * 150 + ix]) == (grid.x_m[ix], grid.y_m[iy])
    values = np.arange(grid.size, dtype=float)
    assert values.reshape(grid.shape)[iy, ix] == iy * 150 + ix


@settings(max_examples=25, deadline=None)
@given(x=st.floats(-5, 20), y=st.floats(-5, 15))
def test_index_of_finds_the_containing_cell_and_clamps(x, y):
    grid = MapGrid.from_extent(0.0, 15.0, 0.0, 10.0, 0.5)
    iy, ix = grid.index_of(np.array([x, y]))
    assert 0 <= ix < 30 and 0 <= iy < 20
    if 0 < x < 15 and 0 < y < 10:
        assert abs(grid.x_m[ix] - x) <= 0.25 + 1e-9 and abs(grid.y_m[iy] - y) <= 0.25 + 1e-9
    else:
        assert ix in (0, 29) or iy in (0, 19)


def test_map_grid_rejects_bad_axes():
    with pytest.raises(ValueError, match="strictly increasing"):
        MapGrid(np.array([0.0, 2.0, 1.0]), np.array([0.0]))
    with pytest.raises(ValueError, match="uniformly spaced"):
        MapGrid(np.array([0.0, 1.0, 3.0]), np.array([0.0]))
    with pytest.raises(ValueError, match="resolution_m"):
        MapGrid.from_extent(0, 1, 0, 1, 0.0)


# ----------------------------------------------------------------------------- StrengthMapper
def _traveler_r2(path):
    """R² of the lab's fixed-window linear fit (2.56 s < t < 9 s) of one real trace."""
    with open(path) as fh:
        header = [fh.readline() for _ in range(3)][2].strip().split(",")
    cols = (header.index("time"), header.index("toeforce_y"), header.index("toe_position_y"))
    t, force, toe_y = np.loadtxt(path, delimiter=",", skiprows=3, usecols=cols, unpack=True)
    w = (t > 2.56) & (t < 9.0)
    depth, f = -(toe_y[w] - toe_y[w][0]), force[w] - force[w][0]
    resid = f - np.polyval(np.polyfit(depth, f, 1), depth)
    return 1.0 - resid @ resid / np.sum((f - f.mean()) ** 2)


def test_fitness_defaults_match_the_real_penetration_traces(traveler_traces):
    """Noise var ≈ spread of R² between repeats; signal var ≈ departure of packings from 1."""
    r2 = {k: np.array([_traveler_r2(p) for p in v]) for k, v in traveler_traces.items()}
    assert 0.6 < r2["loose"].mean() < 0.75 < 0.85 < r2["dense"].mean() < 0.92  # data README
    within = np.mean([v.var(ddof=1) for v in r2.values()])
    between = np.mean([(FITNESS_PRIOR_MEAN - v.mean()) ** 2 for v in r2.values()])
    assert 0.5 < FITNESS_NOISE_VAR / within < 2.0
    assert 0.5 < FITNESS_SIGNAL_VAR / between < 2.0


def test_fitness_map_lower_where_low_r2_was_measured(traveler_traces):
    grid = MapGrid.from_extent(0, 6, 0, 2, 0.1)
    mapper = StrengthMapper(grid, prior_mean=1.0)
    loose = [_traveler_r2(p) for p in traveler_traces["loose"]]
    dense = [_traveler_r2(p) for p in traveler_traces["dense"]]
    for i, (a, b) in enumerate(zip(loose, dense)):
        mapper.add_measurement(np.array([1.0 + 0.1 * i, 1.0]), 0.6, r2=a)
        mapper.add_measurement(np.array([5.0 - 0.1 * i, 1.0]), 1.8, r2=b)
    fit = mapper.fitness_map()
    iy, ix_l = grid.index_of(np.array([1.1, 1.0]))
    _, ix_d = grid.index_of(np.array([4.9, 1.0]))
    assert fit[iy, ix_l] < fit[iy, ix_d] < fit[iy, 30] <= 1.0  # centre: unmeasured -> prior
    assert fit[iy, ix_l] == pytest.approx(np.mean(loose), abs=0.05)
    assert np.all((fit >= 0) & (fit <= 1))
    assert mapper.mean_map()[iy, ix_l] < mapper.mean_map()[iy, ix_d]


def test_fitness_map_is_clipped_and_negative_r2_counts_as_zero():
    grid = MapGrid.from_extent(0, 4, 0, 1, 0.1)
    mapper, zero = StrengthMapper(grid, prior_mean=1.0), StrengthMapper(grid, prior_mean=1.0)
    # Sharp contrasts make the kriging mean overshoot below 0 between the points.
    for x, r2 in ((1.05, -3.0), (1.45, 1.0), (1.85, 0.0)):
        mapper.add_measurement(np.array([x, 0.55]), 1.0, r2=r2)
        zero.add_measurement(np.array([x, 0.55]), 1.0, r2=max(r2, 0.0))
    assert mapper.fitness_gp.mean.min() < -0.1
    fit = mapper.fitness_map()
    assert fit.min() == 0.0 and fit.max() <= 1.0
    np.testing.assert_array_equal(fit, zero.fitness_map())  # r2 = -3 entered the GP as 0
    assert mapper.measurements[0, 3] == -3.0  # the raw value is kept
    with pytest.raises(ValueError, match="r2 must be <= 1"):
        mapper.add_measurement(np.array([1.0, 0.5]), 1.0, r2=1.5)
    with pytest.raises(ValueError, match="infinite"):
        mapper.add_measurement(np.array([1.0, 0.5]), 1.0, r2=float("inf"))
    assert mapper.n_measurements == 3


def test_unknown_r2_as_nan_updates_strength_but_not_fitness():
    """The measurement logs mark a missing R² with NaN; such rows feed only the α map."""
    grid = MapGrid.from_extent(0, 4, 0, 1, 0.25)
    mapper = StrengthMapper(grid, prior_mean=1.0)
    xy = np.array([[0.5, 0.5], [2.0, 0.5], [3.5, 0.5]])
    mapper.add_measurements(xy, np.array([0.5, 0.6, 0.7]), np.array([0.3, np.nan, 0.4]))
    mapper.add_measurement(np.array([2.0, 0.6]), 0.6, r2=float("nan"))
    assert mapper.n_measurements == 4 and mapper.alpha_gp.n == 4
    assert mapper.fitness_gp.n == 2
    np.testing.assert_array_equal(np.isnan(mapper.measurements[:, 3]), [0, 1, 0, 1])
    iy, ix = grid.index_of(np.array([2.0, 0.5]))
    assert mapper.fitness_map()[iy, ix] > 0.9  # 1.5 m (3 l) from any known R²: near prior 1


def _mapper_with_data(r2=True):
    grid = MapGrid.from_extent(0, 3, 0, 2, 0.25)
    mapper = StrengthMapper(grid, prior_mean=1.2)
    rng = np.random.default_rng(0)
    xy = rng.uniform([0, 0], [3, 2], (12, 2))
    mapper.add_measurements(xy[:6], rng.uniform(0.5, 2, 6), rng.uniform(0.5, 1, 6) if r2 else None)
    mapper.add_measurements(xy[6:], rng.uniform(0.5, 2, 6))
    return mapper


def test_npz_round_trip(tmp_path):
    mapper = _mapper_with_data()
    path = mapper.save_npz(tmp_path / "map.npz")
    data = load_map_npz(path)
    np.testing.assert_array_equal(data.x_m, mapper.grid.x_m)
    np.testing.assert_array_equal(data.y_m, mapper.grid.y_m)
    np.testing.assert_array_equal(data.mean, mapper.mean_map())
    np.testing.assert_array_equal(data.std, mapper.std_map())
    np.testing.assert_array_equal(data.fitness, mapper.fitness_map())
    rows = mapper.measurements
    assert rows.shape == (12, 4)
    np.testing.assert_array_equal(data.points_xy, rows[:, :2])
    np.testing.assert_array_equal(data.points_alpha_ncm3, rows[:, 2])
    assert np.isnan(data.points_r2[6:]).all() and np.isfinite(data.points_r2[:6]).all()
    np.testing.assert_array_equal(data.points_noise_var, np.full(12, N))
    assert data.hyperparameters == mapper.hyperparameters
    assert set(data.hyperparameters) == set(HYPERPARAMETER_KEYS)
    assert (data.hyperparameters["length_scale_m"], data.hyperparameters["prior_mean"],
            data.hyperparameters["fitted"]) == (L_M, 1.2, 0.0)
    no_r2 = _mapper_with_data(r2=False).save_npz(tmp_path / "no_r2.npz")
    assert load_map_npz(no_r2).fitness is None
    assert "fitness" not in np.load(no_r2).files
    # A file from before the GP settings were recorded still loads.
    old = {k: v for k, v in np.load(path).items()
           if not k.startswith("gp_") and k != "points_noise_var"}
    np.savez(tmp_path / "old.npz", **old)
    assert load_map_npz(tmp_path / "old.npz").hyperparameters is None
    assert load_map_npz(tmp_path / "old.npz").points_noise_var is None


def test_npz_write_is_atomic(tmp_path, monkeypatch):
    mapper = _mapper_with_data()
    path = tmp_path / "map.npz"
    mapper.save_npz(path)
    old = path.read_bytes()

    def broken_savez(fh, **arrays):
        fh.write(b"PK\x03\x04 half an archive")
        raise OSError("disk full")

    monkeypatch.setattr(maps_module.np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        mapper.save_npz(path)
    with pytest.raises(OSError, match="disk full"):
        mapper.save_npz(tmp_path / "new.npz")
    assert path.read_bytes() == old  # the previous file is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.npz"]  # no temp, no new file


def test_load_map_npz_names_file_and_key(tmp_path):
    good = dict(np.load(_mapper_with_data().save_npz(tmp_path / "good.npz")))
    missing = {k: v for k, v in good.items() if k != "std"}
    np.savez(tmp_path / "missing.npz", **missing)
    with pytest.raises(MapFileError, match=r"missing\.npz.*'std'"):
        load_map_npz(tmp_path / "missing.npz")
    np.savez(tmp_path / "shape.npz", **{**good, "mean": good["mean"].T})
    with pytest.raises(MapFileError, match=r"shape\.npz.*'mean'.*shape"):
        load_map_npz(tmp_path / "shape.npz")
    np.savez(tmp_path / "neg.npz", **{**good, "std": -good["std"]})
    with pytest.raises(MapFileError, match="'std'"):
        load_map_npz(tmp_path / "neg.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(MapFileError, match="junk"):
        load_map_npz(tmp_path / "junk.npz")


def test_mapper_reset_and_copy():
    mapper = _mapper_with_data()
    snap = mapper.copy()
    mapper.reset()
    assert mapper.n_measurements == 0 and snap.n_measurements == 12
    np.testing.assert_allclose(mapper.mean_map(), 1.2)
    np.testing.assert_allclose(mapper.fitness_map(), FITNESS_PRIOR_MEAN)
    snap.add_measurement(np.array([1.0, 1.0]), 1.0, r2=0.9)
    assert snap.measurements.shape == (13, 4) and mapper.measurements.shape == (0, 4)


# ----------------------------------------------------------------------------- figures
def test_map_figure_is_a_png_and_leaves_no_pyplot_state(tmp_path):
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from lsrc_env.mapping.plots import save_map_figure

    mapper = _mapper_with_data()
    g = mapper.grid
    open_before = plt.get_fignums()
    two = save_map_figure(tmp_path / "two.png", g.x_m, g.y_m, mapper.mean_map(),
                          mapper.std_map(), points_xy=mapper.measurements[:, :2])
    three = save_map_figure(tmp_path / "three.png", g.x_m, g.y_m, mapper.mean_map(),
                            mapper.std_map(), fitness=mapper.fitness_map())
    assert plt.get_fignums() == open_before
    h2, w2 = mpimg.imread(two).shape[:2]
    h3, w3 = mpimg.imread(three).shape[:2]
    assert h2 == h3 and w3 > w2 > h2  # panels side by side; a third panel widens it
    with pytest.raises(ValueError, match="expected"):
        save_map_figure(tmp_path / "bad.png", g.x_m, g.y_m, mapper.mean_map().T,
                        mapper.std_map())
    assert not (tmp_path / "bad.png").exists()


# ----------------------------------------------------------------------------- R² weighting
def test_r2_noise_scale_is_one_over_floored_r2():
    r2 = np.array([1.0, 0.5, 0.1, 0.05, -2.0, np.nan])
    np.testing.assert_allclose(r2_noise_scale(r2), [1.0, 2.0, 10.0, 10.0, 10.0, 1.0])
    assert r2_noise_scale(0.8) == pytest.approx(1.25) and r2_noise_scale(math.nan) == 1.0
    assert r2_noise_scale(0.2, floor=0.5) == 2.0
    for floor in (0.0, 1.5):
        with pytest.raises(ValueError, match="floor must be in"):
            r2_noise_scale(0.5, floor)


@pytest.mark.parametrize("prior", ["running", 1.1])
def test_mapper_r2_weighting_is_the_per_point_noise_model(prior):
    """Footstep by footstep (the shared strength+fitness update, the separate one after an
    unknown R²) and in a block, the strength map is the GP with noise n / max(R², floor),
    equal to a scikit-learn refit with that noise; the fitness map is unweighted."""
    rng = np.random.default_rng(8)
    grid = MapGrid.from_extent(0, 3, 0, 2, 0.1)
    xy = rng.uniform([0, 0], [3, 2], (30, 2))
    alpha = rng.uniform(0.3, 3.0, 30)
    r2 = rng.uniform(-0.2, 1.0, 30)
    r2[[4, 17]] = np.nan
    mapper = StrengthMapper(grid, prior_mean=prior, noise_from_r2=True)
    for p, a, f in zip(xy[:20], alpha[:20], r2[:20]):
        mapper.add_measurement(p, a, r2=f)
    mapper.add_measurements(xy[20:], alpha[20:], r2[20:])
    noise = N * r2_noise_scale(r2, R2_NOISE_FLOOR)
    np.testing.assert_array_equal(mapper.alpha_gp.noise_vars, noise)
    np.testing.assert_array_equal(mapper.noise_scales(), r2_noise_scale(r2))
    ref_mean, ref_std = sklearn_heteroscedastic(
        xy, alpha, grid.xy, alpha.mean() if prior == "running" else prior, noise)
    np.testing.assert_allclose(mapper.mean_map().ravel(), ref_mean, atol=1e-9)
    np.testing.assert_allclose(mapper.std_map().ravel(), ref_std, atol=1e-9)
    plain = StrengthMapper(grid, prior_mean=prior)
    plain.add_measurements(xy, alpha, r2)
    np.testing.assert_allclose(mapper.fitness_map(), plain.fitness_map(), atol=1e-12)
    assert not np.allclose(mapper.mean_map(), plain.mean_map(), atol=1e-3)


def test_r2_weighting_off_or_without_r2_leaves_the_maps_alone():
    grid, xy, alpha = MapGrid.from_extent(0, 3, 0, 2, 0.25), *random_problem(2, 12, 2.0)[1:]
    default = StrengthMapper(grid, prior_mean=1.0)
    weighted = StrengthMapper(grid, prior_mean=1.0, noise_from_r2=True)
    for m in (default, weighted):
        for p, a in zip(xy, alpha):
            m.add_measurement(p, a)  # no R²: nominal noise
    np.testing.assert_array_equal(default.mean_map(), weighted.mean_map())
    np.testing.assert_array_equal(default.std_map(), weighted.std_map())


def test_real_traveler_traces_poor_fits_get_more_noise(traveler_traces):
    """The weighting on the six real penetrometer traces (the estimator's own window): the
    loose traces fit worse and get more noise. What the traces also show (mapping note): their
    repeats agree *better* in α than the dense ones', so R² is not a repeat-noise gauge there."""
    from lsrc_env.sensing.estimator import estimate_penetration, read_traveler_trace
    from lsrc_env.sensing.footstep import TRAVELER_TOE

    est = {kind: [estimate_penetration(*(lambda t: (t.depth_m, t.force_n))(
        read_traveler_trace(p)), toe_area_cm2=TRAVELER_TOE.area_cm2) for p in paths]
        for kind, paths in traveler_traces.items()}
    r2 = {k: np.array([e.r2 for e in v]) for k, v in est.items()}
    alpha = {k: np.array([e.alpha_ncm3 for e in v]) for k, v in est.items()}
    scale = {k: r2_noise_scale(v) for k, v in r2.items()}
    assert scale["loose"].min() > scale["dense"].max() > 1.0
    assert 1.3 < scale["loose"].mean() < 1.7 and 1.05 < scale["dense"].mean() < 1.25
    assert alpha["loose"].std(ddof=1) < alpha["dense"].std(ddof=1)


# ----------------------------------------------------------------------------- hyperparameters
GENERATING = Hyperparameters(0.8, 2.0, 0.1)


def _gp_sample(seed, n=300, hp=GENERATING, prior=1.5, noise_scale=None):
    """Values drawn from the GP model ``hp`` itself at n random points of 6 m × 6 m."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 6, (n, 2))
    sq = np.sum((xy[:, None] - xy[None]) ** 2, axis=-1)
    cov = hp.signal_var * np.exp(-sq / (2 * hp.length_scale_m**2)) + 1e-9 * np.eye(n)
    scale = np.ones(n) if noise_scale is None else noise_scale(rng, n)
    y = prior + np.linalg.cholesky(cov) @ rng.normal(size=n)
    return xy, y + rng.normal(size=n) * np.sqrt(hp.noise_var * scale), scale


@pytest.mark.parametrize("prior", ["running", 0.4])
def test_log_marginal_likelihood_equals_sklearn(prior):
    xy, y, _ = _gp_sample(0, 60)
    hp = Hyperparameters(0.6, 3.0, 0.15)
    m = y.mean() if prior == "running" else prior
    kernel = (ConstantKernel(hp.signal_var, "fixed") * RBF(hp.length_scale_m, "fixed")
              + WhiteKernel(hp.noise_var, "fixed"))
    ref = GaussianProcessRegressor(kernel, optimizer=None, alpha=0.0).fit(xy, y - m)
    assert log_marginal_likelihood(xy, y, hp, prior) == pytest.approx(
        ref.log_marginal_likelihood_value_, rel=1e-12)
    scale = np.random.default_rng(1).uniform(0.5, 4.0, 60)
    kernel = ConstantKernel(hp.signal_var, "fixed") * RBF(hp.length_scale_m, "fixed")
    ref = GaussianProcessRegressor(kernel, alpha=hp.noise_var * scale, optimizer=None).fit(
        xy, y - m)
    assert log_marginal_likelihood(xy, y, hp, prior, scale) == pytest.approx(
        ref.log_marginal_likelihood_value_, rel=1e-12)


def test_fit_finds_sklearns_optimum():
    """Homoscedastic case, same bounds: scikit-learn's optimiser (L-BFGS-B, 5 restarts)
    reaches the same maximum."""
    xy, y, _ = _gp_sample(2, 80)
    fit = fit_hyperparameters(xy, y, n_restarts=3)
    kernel = (ConstantKernel(5.0, (1e-3, 1e3)) * RBF(0.5, (0.05, 20.0))
              + WhiteKernel(0.2, (1e-4, 1e2)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = GaussianProcessRegressor(kernel, n_restarts_optimizer=5, random_state=0,
                                       alpha=0.0).fit(xy, y - y.mean())
    assert fit.log_marginal_likelihood == pytest.approx(ref.log_marginal_likelihood_value_,
                                                        abs=1e-6)
    signal, length, noise = np.exp(ref.kernel_.theta)  # sklearn's order: C, l, n
    np.testing.assert_allclose(fit.fitted.as_tuple(), (length, signal, noise), rtol=1e-3)
    assert fit.converged and fit.at_bounds == () and fit.n_starts == 4
    assert fit.log_marginal_likelihood > fit.initial_log_marginal_likelihood


@pytest.mark.parametrize("seed", [0, 1])
def test_fit_recovers_the_generating_hyperparameters_with_noise_scales(seed):
    """Data whose noise is n·sᵢ with known sᵢ: the weighted fit finds n (and l, C, within
    their sampling spread at 300 points on 6 m × 6 m: C, the field's variance, is the least
    determined); ignoring the scales the fit has to inflate n and explains the data worse."""
    xy, y, scale = _gp_sample(seed, noise_scale=lambda rng, n: rng.uniform(1, 5, n))
    fit = fit_hyperparameters(xy, y, prior_mean=1.5, noise_scale=scale, n_restarts=1)
    l_m, signal, noise = fit.fitted.as_tuple()
    assert l_m == pytest.approx(0.8, rel=0.2) and noise == pytest.approx(0.1, rel=0.2)
    assert 0.4 < signal / 2.0 < 2.5
    plain = fit_hyperparameters(xy, y, prior_mean=1.5, n_restarts=1)
    assert plain.fitted.noise_var > 2 * noise
    assert plain.log_marginal_likelihood < fit.log_marginal_likelihood


def test_fit_refuses_or_subsamples_above_max_points():
    xy, y, _ = _gp_sample(1, 120)
    with pytest.raises(ValueError, match=r"120 measurements exceed max_points=50.*subsample"):
        fit_hyperparameters(xy, y, max_points=50)
    fit = fit_hyperparameters(xy, y, max_points=50, subsample=True, n_restarts=0)
    assert fit.subsampled and (fit.n_points, fit.n_used) == (120, 50)
    assert "random subset of the 120" in fit.summary()
    again = fit_hyperparameters(xy, y, max_points=50, subsample=True, n_restarts=0)
    assert again.fitted == fit.fitted  # seeded: reproducible


def test_fit_reports_values_on_a_bound():
    xy, y, _ = _gp_sample(4, 80)  # l = 0.8 m, outside the bounds below
    fit = fit_hyperparameters(xy, y, length_scale_bounds_m=(1.5, 3.0), n_restarts=0)
    assert fit.at_bounds == ("length_scale_m",) and fit.fitted.length_scale_m == 1.5
    assert "at a bound: length_scale_m" in fit.summary()
    pinned = fit_hyperparameters(xy, y, length_scale_bounds_m=(0.8, 0.8), n_restarts=0)
    assert pinned.fitted.length_scale_m == pytest.approx(0.8) and pinned.at_bounds == ()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length_scale_bounds_m": (2.0, 1.0)}, "length_scale_bounds_m"),
        ({"noise_var_bounds": (0.0, 1.0)}, "noise_var_bounds"),
        ({"n_restarts": -1}, "n_restarts"),
        ({"max_points": 1}, "max_points"),
        ({"prior_mean": "zero"}, "prior_mean"),
        ({"noise_scale": np.ones(3)}, "noise_scale"),
        ({"noise_scale": -np.ones(10)}, "noise_scale"),
    ],
)
def test_fit_bad_arguments_raise(kwargs, match):
    xy, y, _ = _gp_sample(0, 10)
    with pytest.raises(ValueError, match=match):
        fit_hyperparameters(xy, y, **kwargs)


def test_hyperparameters_validate():
    with pytest.raises(ValueError, match="length_scale_m must be finite and > 0"):
        Hyperparameters(0.0, 1.0, 0.1)
    with pytest.raises(ValueError, match="noise_var must be finite and >= 0"):
        Hyperparameters(1.0, 1.0, -0.1)
    with pytest.raises(TypeError, match="signal_var"):
        Hyperparameters(1.0, True, 0.1)
    assert Hyperparameters(1, 2, 0).as_tuple() == (1.0, 2.0, 0.0)


def test_cross_validation_folds_and_scores():
    """Group folds hold out whole groups; the scores are those of a direct prediction."""
    xy, y, _ = _gp_sample(5, 90)
    groups = np.repeat(np.arange(30), 3)
    cv = cross_validate_hyperparameters(xy, y, groups=groups, n_folds=3, rng=0, n_restarts=0)
    assert cv.rmse_fixed.shape == cv.log_loss_fitted.shape == (3,) and len(cv.fits) == 3
    assert sum(f.n_points for f in cv.fits) == 2 * 90  # each point trains in 2 of 3 folds
    assert np.all(cv.log_loss_fitted < cv.log_loss_fixed)
    with pytest.raises(ValueError, match="fewer than n_folds"):
        cross_validate_hyperparameters(xy, y, groups=np.arange(90) % 2, n_folds=3)
    with pytest.raises(ValueError, match="n_folds"):
        cross_validate_hyperparameters(xy, y, n_folds=1)


# ----------------------------------------------------------------------------- mapper refits
def _weighted_mapper(prior="running", fitness_length_scale_m=None, n=40):
    rng = np.random.default_rng(6)
    grid = MapGrid.from_extent(0, 3, 0, 2, 0.1)
    mapper = StrengthMapper(grid, prior_mean=prior, noise_from_r2=True,
                            fitness_length_scale_m=fitness_length_scale_m)
    xy = rng.uniform([0, 0], [3, 2], (n, 2))
    alpha = 1.0 + 0.6 * np.sin(2 * xy[:, 0]) + rng.normal(0, 0.1, n)
    r2 = rng.uniform(0.3, 1.0, n)
    r2[3] = np.nan
    mapper.add_measurements(xy, alpha, r2)
    return mapper, (xy, alpha, r2)


@pytest.mark.parametrize("prior", ["running", 1.0])
def test_set_hyperparameters_equals_a_new_mapper(prior):
    mapper, (xy, alpha, r2) = _weighted_mapper(prior)
    mapper.set_hyperparameters(length_scale_m=0.8, noise_var=0.05)
    fresh = StrengthMapper(mapper.grid, 0.8, 5.0, 0.05, prior_mean=prior, noise_from_r2=True)
    fresh.add_measurements(xy, alpha, r2)
    for a, b in ((mapper.mean_map(), fresh.mean_map()), (mapper.std_map(), fresh.std_map()),
                 (mapper.fitness_map(), fresh.fitness_map())):
        np.testing.assert_array_equal(a, b)
    assert mapper.fitness_gp.length_scale_m == 0.8  # follows α: built with None
    # Footsteps after the rebuild take the shared update and stay exact.
    extra = np.array([[1.5, 1.0], [0.2, 0.3]])
    for m in (mapper, fresh):
        for p in extra:
            m.add_measurement(p, 1.4, r2=0.6)
    np.testing.assert_allclose(mapper.mean_map(), fresh.mean_map(), atol=1e-12)
    np.testing.assert_array_equal(mapper.alpha_gp.noise_vars[-1], 0.05 / 0.6)
    own, _ = _weighted_mapper(prior, fitness_length_scale_m=0.3)
    before = own.fitness_map()
    own.set_hyperparameters(length_scale_m=0.8)
    assert own.fitness_gp.length_scale_m == 0.3
    np.testing.assert_array_equal(own.fitness_map(), before)


def test_fit_hyperparameters_rebuilds_the_strength_gp(tmp_path):
    mapper, (xy, alpha, r2) = _weighted_mapper(n=60)
    result = mapper.fit_hyperparameters(n_restarts=1)
    direct = fit_hyperparameters(xy, alpha, noise_scale=r2_noise_scale(r2), n_restarts=1)
    assert result.fitted == direct.fitted  # the mapper's data, prior and weights
    gp = mapper.alpha_gp
    assert (gp.length_scale_m, gp.signal_var, gp.noise_var) == result.fitted.as_tuple()
    assert mapper.hyperparameter_fit is result
    np.testing.assert_allclose(gp.noise_vars, result.fitted.noise_var * r2_noise_scale(r2))
    data = load_map_npz(mapper.save_npz(tmp_path / "fitted.npz"))
    assert data.hyperparameters["fitted"] == 1.0
    assert data.hyperparameters["noise_var"] == result.fitted.noise_var
    assert data.hyperparameters["noise_from_r2"] == 1.0
    np.testing.assert_array_equal(data.points_noise_var, gp.noise_vars)
    mapper.set_hyperparameters(signal_var=1.0)  # no longer the fitted values
    assert mapper.hyperparameter_fit is None and mapper.hyperparameters["fitted"] == 0.0
    with pytest.raises(ValueError, match="at least 2"):
        StrengthMapper(mapper.grid).fit_hyperparameters()


# ----------------------------------------------------------------------------- evaluation data
# Fixed vs fitted hyperparameters on real and simulated data: the tables of
# docs/physics/mapping.md. The tests below run small versions; `python tests/test_mapping.py`
# prints the full tables.
DATA = Path(__file__).parents[1] / "data"


def white_sands_flags():
    """The 95 White Sands penetration trials along their transects.

    The trials have no coordinates: only a site (L1-L3), a transect (T1, T2) and a flag
    number along it, and the flag spacing is not recorded. Positions are therefore flag
    numbers (1 unit = one flag spacing, not metres) with the four transects 100 units apart
    (independent); values are log10 of the loading slope ``avgStiffness`` [N/m], which spans
    109 to 24,021 N/m.

    Returns:
        ``(xy (N, 2), log10 slope (N,), place (N,))``, place = transect and flag (repeated
        trials at one flag share it).
    """
    with open(DATA / "white_sands" / "penetration_aggregate.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["filenames"]]  # skip the ",,,," separators
    transect = np.array([r["trial_IDs"].split("F")[0] for r in rows])
    flag = np.array([float(r["flagNums"]) for r in rows])
    line = np.unique(transect, return_inverse=True)[1].ravel()
    xy = np.column_stack([flag, 100.0 * line])
    place = np.array([f"{t}F{f:g}" for t, f in zip(transect, flag)])
    return xy, np.log10([float(r["avgStiffness"]) for r in rows]), place


def hypotheses_transect(hypothesis, samples_per_location):
    """Shear-strength samples along the hypotheses transect (``erodibility_dataset.mat``):
    22 locations x = 1..22 (the file's units) with 30 samples each, drawn by the lab's code
    around the mean of hypothesis ``"H0"`` or ``"H1"``; the first ``samples_per_location``.

    Returns:
        ``(xy (N, 2) with y = 0, values (N,), location index (N,))``.
    """
    mat = scipy.io.loadmat(DATA / "hypotheses" / "erodibility_dataset.mat")
    x = mat["x"].ravel().astype(float)
    y = mat[f"y_{hypothesis}"][:samples_per_location]  # (samples, 22)
    k = y.shape[0]
    return (np.column_stack([np.tile(x, k), np.zeros(x.size * k)]), y.ravel(),
            np.tile(np.arange(x.size), k))


def ames_zigzag_xy(step_m=0.12, legs=6):
    """A scout's zig-zag over the 4 m × 6 m testbed: ``legs`` diagonal legs between x = 0.25
    and 3.75 m, each rising 5.5/legs m in y, a footstep every ``step_m`` (the crawl gait's
    step). Returns ``(xy (n, 2) [m], leg (n,))``."""
    ys = np.linspace(0.25, 5.75, legs + 1)
    xy, leg = [], []
    for i in range(legs):
        a = np.array([0.25 if i % 2 == 0 else 3.75, ys[i]])
        b = np.array([3.75 if i % 2 == 0 else 0.25, ys[i + 1]])
        length = float(np.linalg.norm(b - a))
        k = int(length // step_m)
        xy.append(a + (b - a) * (np.arange(k) * step_m / length)[:, None])
        leg += [i] * k
    return np.vstack(xy), np.array(leg)


def _auc(score, positive):
    """Area under the ROC curve of ``score`` for the boolean ``positive`` (Mann-Whitney)."""
    ranks = rankdata(score)
    n_pos = int(positive.sum())
    return (ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * (positive.size - n_pos))


AMES_VARIANTS = ("fixed", "fixed+R²", "fitted", "fitted+R²")


def ames_zigzag_trial(seed, prior="scenario", resolution_m=0.1):
    """One zig-zag walk over ``ames_lhs1`` (texture seed ``seed``, sensor seed 1000 + seed,
    crawl gait, Spirit's toe), mapped with the paper's kernel or a fitted one, with or without
    R² weighting.

    Returns:
        ``{variant: {metric: value}}``: ``spearman`` (map mean vs the true α over the map
        cells), ``auc_sifted`` (−mean as a score for the cells of sifted 1 m squares),
        ``log_loss`` and ``rmse`` of the footsteps held out a leg at a time (6 folds), and
        the fitted ``l``, ``C``, ``n`` (the paper's for the fixed variants).
    """
    from lsrc_env.scenarios import make_scenario
    from lsrc_env.sensing import measure_footstep

    field = make_scenario("ames_lhs1", seed)
    sensor = np.random.default_rng(1000 + seed)
    xy, leg = ames_zigzag_xy()
    est = [measure_footstep(field, p, sensor, gait="crawl_n_sense") for p in xy]
    alpha = np.array([e.alpha_ncm3 for e in est])
    r2 = np.array([e.r2 for e in est])
    grid = MapGrid.from_extent(*field.extent, resolution_m)
    truth = field.alpha_at(grid.xy)
    cell = field.meta["cell_size_m"]
    iy, ix = (np.floor(grid.xy[:, 1] / cell).astype(int), np.floor(grid.xy[:, 0] / cell)
              .astype(int))
    sifted = field.meta["preparation"][iy, ix] == "sifted"
    prior_mean = field.prior_mean_ncm3 if prior == "scenario" else prior
    out = {}
    for variant in AMES_VARIANTS:
        mapper = StrengthMapper(grid, prior_mean=prior_mean, noise_from_r2=variant.endswith("R²"))
        mapper.add_measurements(xy, alpha, r2)
        if variant.startswith("fitted"):
            mapper.fit_hyperparameters(rng=seed)
        mean = mapper.alpha_gp.mean
        hp = mapper.hyperparameters
        out[variant] = {"spearman": float(spearmanr(mean, truth)[0]),
                        "auc_sifted": float(_auc(-mean, sifted)),
                        "l": hp["length_scale_m"], "C": hp["signal_var"], "n": hp["noise_var"]}
    for weighted in (False, True):
        cv = cross_validate_hyperparameters(
            xy, alpha, groups=leg, n_folds=int(leg.max()) + 1, prior_mean=prior_mean,
            noise_scale=r2_noise_scale(r2) if weighted else None, rng=seed)
        suffix = "+R²" if weighted else ""
        for variant, loss, rmse in ((f"fixed{suffix}", cv.log_loss_fixed, cv.rmse_fixed),
                                    (f"fitted{suffix}", cv.log_loss_fitted, cv.rmse_fitted)):
            out[variant]["log_loss"] = float(loss.mean())
            out[variant]["rmse"] = float(rmse.mean())
    return out


# ----------------------------------------------------------------------------- evaluation tests
def test_white_sands_trials_fitted_noise_matches_the_repeats():
    """Flag units (no coordinates): the fitted noise is the spread of repeated trials at one
    flag, neighbouring flags are nearly independent (l below 1.5 flag spacings), and the fit
    predicts held-out flags with a lower log loss than the paper's values taken literally."""
    xy, values, place = white_sands_flags()
    assert values.size == 95 and np.unique(place).size == 89
    fit = fit_hyperparameters(xy, values)
    groups = [values[place == p] for p in np.unique(place)]
    repeat_var = np.mean([g.var(ddof=1) for g in groups if g.size > 1])  # 6 repeated flags
    assert 0.5 < fit.fitted.noise_var / repeat_var < 2.0
    assert fit.fitted.length_scale_m < 1.5
    cv = cross_validate_hyperparameters(xy, values, groups=place, rng=0, n_restarts=1)
    assert cv.log_loss_fitted.mean() < cv.log_loss_fixed.mean()


@pytest.mark.parametrize("hypothesis", ["H0", "H1"])
def test_hypotheses_transect_fit_finds_the_noise_and_predicts_unvisited_locations(hypothesis):
    xy, values, location = hypotheses_transect(hypothesis, samples_per_location=10)
    fit = fit_hyperparameters(xy, values, n_restarts=1)
    within = np.mean([values[location == k].var(ddof=1) for k in range(22)])
    assert fit.fitted.noise_var == pytest.approx(within, rel=0.2)
    cv = cross_validate_hyperparameters(xy, values, groups=location, rng=0, n_restarts=1)
    assert np.all(cv.rmse_fitted < cv.rmse_fixed)  # every fold of held-out locations
    assert np.all(cv.log_loss_fitted < cv.log_loss_fixed)


def test_hypotheses_transect_h1_is_rougher_than_h0():
    """H1's mean rises over 3 locations, H0's over 9: the fitted length scales say so."""
    fits = {h: fit_hyperparameters(*hypotheses_transect(h, 10)[:2], n_restarts=1)
            for h in ("H0", "H1")}
    assert fits["H1"].fitted.length_scale_m < 0.5 * fits["H0"].fitted.length_scale_m


@pytest.mark.parametrize("seed", [0, 1])
def test_ames_zigzag_fitted_kernel_predicts_held_out_legs_better(seed):
    """On the simulated scout walk the fitted kernel predicts held-out legs of footsteps
    with a lower log loss; R² weighting barely changes the map (most footsteps fit with
    R² > 0.9). Ranking the true ground is reported, not asserted (mapping note: no
    significant gain)."""
    trial = ames_zigzag_trial(seed)
    assert trial["fitted"]["log_loss"] < trial["fixed"]["log_loss"] - 0.2
    assert trial["fitted+R²"]["log_loss"] < trial["fixed+R²"]["log_loss"] - 0.2
    assert abs(trial["fixed+R²"]["spearman"] - trial["fixed"]["spearman"]) < 0.01
    assert trial["fixed"]["l"] == L_M and trial["fitted"]["l"] != L_M


# ----------------------------------------------------------------------------- lsrc map
def test_lsrc_map_fits_hyperparameters_and_records_them(tmp_path, capsys):
    from lsrc_env.cli import main
    from lsrc_env.sensing.logs import write_alpha_csv

    xy, y, _ = _gp_sample(7, 120, prior=6.0)
    assert y.min() > 0  # a log holds strengths
    r2 = np.random.default_rng(7).uniform(0.4, 1.0, 120)
    write_alpha_csv(tmp_path / "log.csv", xy, y, r2=r2)
    argv = ["map", "--log", str(tmp_path / "log.csv"), "--resolution", "0.25"]
    assert main([*argv, "--out", str(tmp_path / "plain.npz")]) == 0
    assert main([*argv, "--fit-hyperparameters", "--noise-from-r2", "--fit-restarts", "1",
                 "--out", str(tmp_path / "fit.npz")]) == 0
    out = capsys.readouterr().out
    assert "weighted by R^2" in out and "fitted by maximum marginal likelihood" in out
    plain, fitted = load_map_npz(tmp_path / "plain.npz"), load_map_npz(tmp_path / "fit.npz")
    assert plain.hyperparameters["fitted"] == 0.0 and plain.hyperparameters["noise_var"] == N
    ref = fit_hyperparameters(xy, y, prior_mean=y.mean(), noise_scale=r2_noise_scale(r2),
                              n_restarts=1)
    h = fitted.hyperparameters
    assert (h["length_scale_m"], h["signal_var"], h["noise_var"]) == pytest.approx(
        ref.fitted.as_tuple(), rel=1e-9)
    assert h["fitted"] == h["noise_from_r2"] == 1.0
    assert f"l = {ref.fitted.length_scale_m:.4g} m" in out
    np.testing.assert_allclose(fitted.points_noise_var, ref.fitted.noise_var
                               * r2_noise_scale(r2), rtol=1e-9)


def test_lsrc_map_r2_weighting_needs_r2(tmp_path, capsys):
    from lsrc_env.cli import main
    from lsrc_env.sensing.logs import write_alpha_csv

    write_alpha_csv(tmp_path / "log.csv", np.array([[0.0, 0.0], [1.0, 1.0]]),
                    np.array([1.0, 2.0]))
    assert main(["map", "--log", str(tmp_path / "log.csv"), "--noise-from-r2",
                 "--out", str(tmp_path / "m.npz")]) == 2
    assert "--noise-from-r2 needs R^2 values" in capsys.readouterr().err
    assert not (tmp_path / "m.npz").exists()


# ----------------------------------------------------------------------------- tables
def _interval(values, higher_is_better):
    """Paired differences: mean [95 % t-interval], and in how many pairs the variant won."""
    from lsrc_env.stats import t_interval

    mean, lo, hi, n = t_interval(values)
    wins = int(np.sum(values > 0 if higher_is_better else values < 0))
    return f"{mean:+.3f} [{lo:+.3f}, {hi:+.3f}] {wins}/{n}"


def _print_fit_costs():
    import time

    from scipy.spatial.distance import pdist, squareform

    from lsrc_env.mapping.hyperparameters import _neg_lml

    print("Cost on one core: N random points on 10 m × 15 m (wall-clock, one run each)")
    print("| N | one likelihood evaluation | fit: 4 starts (evaluations) | fit: 1 start "
          "(evaluations) | set_hyperparameters on 40 × 60 cells |")
    print("|---|---|---|---|---|")
    grid = MapGrid.from_extent(0, 10, 0, 15, 0.25)
    for n in (100, 250, 500, 1000):
        rng = np.random.default_rng(0)
        xy = rng.uniform([0, 0], [10, 15], (n, 2))
        y = 1.2 + 0.5 * np.sin(xy[:, 0]) + rng.normal(0, 0.2, n)
        args = (squareform(pdist(xy, "sqeuclidean")), y - y.mean(), np.ones(n))
        t0 = time.perf_counter()
        _neg_lml(np.log(PAPER_HYPERPARAMETERS.as_tuple()), *args)
        t1 = time.perf_counter()
        full = fit_hyperparameters(xy, y)
        t2 = time.perf_counter()
        one = fit_hyperparameters(xy, y, n_restarts=0)
        t3 = time.perf_counter()
        mapper = StrengthMapper(grid, prior_mean="running")
        mapper.add_measurements(xy, y)
        t4 = time.perf_counter()
        mapper.set_hyperparameters(*full.fitted.as_tuple())
        t5 = time.perf_counter()
        print(f"| {n} | {1e3 * (t1 - t0):.1f} ms | {t2 - t1:.2f} s ({full.evaluations}) | "
              f"{t3 - t2:.2f} s ({one.evaluations}) | {1e3 * (t5 - t4):.0f} ms |")


def _print_real_data_tables():
    print("Real data: k-fold held-out RMSE and mean log loss [nats], fixed (paper values) vs "
          "fitted on the training folds; l, C, n fitted on all the data")
    print("| data | N | folds held out | fitted l, C, n | RMSE fixed | RMSE fitted | "
          "log loss fixed | log loss fitted |")
    print("|---|---|---|---|---|---|---|---|")
    xy, values, place = white_sands_flags()
    sets = [("White Sands, log10 k [N/m], flag units", xy, values, place, "places (flags)", {}),
            ("  same, no spatial term (l pinned at 0.05)", xy, values, place, "places (flags)",
             {"length_scale_bounds_m": (0.05, 0.05)})]
    for h in ("H0", "H1"):
        xy_h, v_h, loc = hypotheses_transect(h, 30)
        sets.append((f"hypotheses transect {h}, shear strength", xy_h, v_h, loc,
                     "locations", {}))
    for name, xy, values, groups, held, kwargs in sets:
        fit = fit_hyperparameters(xy, values, **kwargs)
        cv = cross_validate_hyperparameters(xy, values, groups=groups, rng=0, **kwargs)
        f = fit.fitted
        print(f"| {name} | {values.size} | 5 folds of {held} | {f.length_scale_m:.3g}, "
              f"{f.signal_var:.3g}, {f.noise_var:.3g} | {cv.rmse_fixed.mean():.3f} | "
              f"{cv.rmse_fitted.mean():.3f} | {cv.log_loss_fixed.mean():.3f} | "
              f"{cv.log_loss_fitted.mean():.3f} |")
    xy, values, place = white_sands_flags()
    groups = [values[place == p] for p in np.unique(place)]
    repeats = [g for g in groups if g.size > 1]
    print(f"White Sands: {len(repeats)} flags with repeated trials, pooled repeat variance "
          f"{np.mean([g.var(ddof=1) for g in repeats]):.4f} (log10 units²)")
    for h in ("H0", "H1"):
        _, v, loc = hypotheses_transect(h, 30)
        print(f"hypotheses {h}: within-location variance "
              f"{np.mean([v[loc == k].var(ddof=1) for k in range(22)]):.3f}")

    from lsrc_env.sensing.estimator import estimate_penetration, read_traveler_trace
    from lsrc_env.sensing.footstep import TRAVELER_TOE

    print("\nReal Traveler traces: the estimator's k, α and R², and the R² noise factor")
    print("| trace | packing | k [N/m] | α [N/cm³] | R² | 1/max(R², 0.1) |")
    print("|---|---|---|---|---|---|")
    alpha = {}
    for path in sorted((DATA / "traveler_penetration").glob("*.csv")):
        trace = read_traveler_trace(path)
        est = estimate_penetration(trace.depth_m, trace.force_n,
                                   toe_area_cm2=TRAVELER_TOE.area_cm2)
        packing = "loose" if path.name.startswith("GB_V0565") else "dense"
        alpha.setdefault(packing, []).append(est.alpha_ncm3)
        print(f"| {path.name[:20]} | {packing} | {est.k_n_per_m:.1f} | {est.alpha_ncm3:.3f} | "
              f"{est.r2:.3f} | {r2_noise_scale(est.r2):.3f} |")
    for packing, values in alpha.items():
        v = np.array(values)
        std = v.std(ddof=1)
        print(f"{packing}: α repeat std {std:.3f} N/cm³ (CV {std / v.mean():.1%})")


def _print_ames_tables(seeds=range(10)):
    for prior in ("scenario", "running"):
        trials = [ames_zigzag_trial(seed, prior) for seed in seeds]
        print(f"\names_lhs1 zig-zag ({len(ames_zigzag_xy()[0])} footsteps), prior mean "
              f"{prior}, {len(trials)} seeds: mean and paired difference to 'fixed' "
              "[95% t-interval]")
        print("| variant | fitted l, C, n (median) | Spearman | Δ | AUC sifted | Δ | "
              "held-out log loss | Δ | held-out RMSE | Δ |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for variant in AMES_VARIANTS:
            col = {k: np.array([t[variant][k] for t in trials]) for k in trials[0][variant]}
            base = {k: np.array([t["fixed"][k] for t in trials]) for k in trials[0]["fixed"]}
            cells = [f"{np.median(col['l']):.3g}, {np.median(col['C']):.3g}, "
                     f"{np.median(col['n']):.3g}"]
            for k in ("spearman", "auc_sifted", "log_loss", "rmse"):
                diff = "" if variant == "fixed" else _interval(
                    col[k] - base[k], higher_is_better=k in ("spearman", "auc_sifted"))
                cells += [f"{col[k].mean():.3f}", diff]
            print(f"| {variant} | " + " | ".join(cells) + " |")


def _print_ames_readings(seeds=range(10)):
    """R² and reading error of the walk's footsteps by preparation class (all seeds)."""
    from lsrc_env.scenarios import make_scenario
    from lsrc_env.sensing import measure_footstep

    xy, _ = ames_zigzag_xy()
    rows = []
    for seed in seeds:
        field = make_scenario("ames_lhs1", seed)
        sensor = np.random.default_rng(1000 + seed)
        cell = field.meta["cell_size_m"]
        prep = field.meta["preparation"][(xy[:, 1] // cell).astype(int),
                                         (xy[:, 0] // cell).astype(int)]
        for p, c in zip(xy, prep):
            est = measure_footstep(field, p, sensor)
            rows.append((c, est.r2, est.alpha_ncm3 - float(field.alpha_at(p))))
    r2 = np.array([r[1] for r in rows])
    q = np.quantile(r2, [0.1, 0.25, 0.5, 0.75, 0.9])
    print(f"\names walk footsteps ({len(rows)}): R² quantiles 10/25/50/75/90 % = "
          + ", ".join(f"{v:.3f}" for v in q))
    for c in ("sifted", "raked", "tamped"):
        sel = [r for r in rows if r[0] == c]
        err = np.array([r[2] for r in sel])
        print(f"  {c}: {len(sel)} footsteps, median R² {np.median([r[1] for r in sel]):.3f}, "
              f"share R² < 0.9 {np.mean([r[1] < 0.9 for r in sel]):.2f}, reading error "
              f"(α̂ − α) mean {err.mean():+.3f}, RMS {np.sqrt(np.mean(err**2)):.3f} N/cm³")


def _print_restart_modes(seeds=range(10)):
    """Whether the restarts' seed decides the optimum: the ames walks, running prior."""
    from lsrc_env.scenarios import make_scenario
    from lsrc_env.sensing import measure_footstep

    xy, _ = ames_zigzag_xy()
    differ = []
    for seed in seeds:
        field = make_scenario("ames_lhs1", seed)
        sensor = np.random.default_rng(1000 + seed)
        alpha = np.array([measure_footstep(field, p, sensor).alpha_ncm3 for p in xy])
        a, b = (fit_hyperparameters(xy, alpha, rng=g) for g in (0, seed))
        if abs(a.log_marginal_likelihood - b.log_marginal_likelihood) > 1e-3:
            differ.append(f"seed {seed}: l = {a.fitted.length_scale_m:.3f} m (log lik. "
                          f"{a.log_marginal_likelihood:.2f}) vs {b.fitted.length_scale_m:.3f} m "
                          f"({b.log_marginal_likelihood:.2f})")
    print(f"\names walks, running prior, restarts seeded 0 vs s: different optima in "
          f"{len(differ)}/{len(seeds)}: " + "; ".join(differ))


if __name__ == "__main__":
    from lsrc_env import limit_blas_threads

    limit_blas_threads(1)
    print(f"fixed = the paper's {PAPER_HYPERPARAMETERS}")
    _print_fit_costs()
    _print_real_data_tables()
    _print_ames_tables()
    _print_ames_readings()
    _print_restart_modes()

"""Tests of lsrc_env.mapping: incremental kriging against scikit-learn and closed forms,
map grids, the strength/fitness mapper, its npz files and figures."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from lsrc_env.mapping import IncrementalGP, MapFileError, MapGrid, StrengthMapper, load_map_npz
from lsrc_env.mapping import maps as maps_module
from lsrc_env.mapping.maps import FITNESS_NOISE_VAR, FITNESS_PRIOR_MEAN, FITNESS_SIGNAL_VAR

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
    no_r2 = _mapper_with_data(r2=False).save_npz(tmp_path / "no_r2.npz")
    assert load_map_npz(no_r2).fitness is None
    assert "fitness" not in np.load(no_r2).files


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

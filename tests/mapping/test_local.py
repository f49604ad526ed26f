"""Tests of lsrc_env.mapping.local: the local (tiled) kriging against the exact GP.

The stated bound (docs/local_mapper.md): with the default radius (14 length scales, 7 m for
the paper's l = 0.5 m) the posterior mean is within 1e-3 N/cm³ of the exact GP's at every
cell and every stage of a walk, and the latent std is never below the exact one (round-off
aside). The properties run on a field much longer than the radius, on dense lanes and
clumps, with a fixed and a running prior and with per-measurement noise. The cost tests
check by construction that a footstep's work and storage do not depend on the field's size.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.errors import TooLargeError
from lsrc_env.mapping import IncrementalGP, MapGrid, StrengthMapper
from lsrc_env.mapping.local import (
    RADIUS_LENGTH_SCALES,
    LocalGP,
    add_point_local,
    default_radius_m,
    default_tile_m,
)

BOUND_NCM3 = 1e-3
"""The stated bound on |Δmean| against the exact GP [N/cm³]."""
STD_ROUNDOFF = 1e-9
"""How far below the exact std round-off may leave the local std [N/cm³]."""

#: 32 m x 5 m: more than four radii (7 m) long, so most cells are exact on a strict subset
#: of the data.
LONG = MapGrid.from_extent(0.0, 32.0, 0.0, 5.0, 0.25)


def lanes(rng, spacing_m: float, step_m: float, extent=(0.0, 32.0, 0.0, 5.0)) -> np.ndarray:
    """(n, 2) boustrophedon footsteps: lanes along x ``spacing_m`` apart, a footstep every
    ``step_m``, with 2 cm of placement jitter."""
    x0, x1, y0, y1 = extent
    pts = []
    for j, y in enumerate(np.arange(y0 + spacing_m / 2, y1, spacing_m)):
        xs = np.arange(x0 + step_m / 2, x1, step_m)
        pts.append(np.column_stack([xs[::-1] if j % 2 else xs, np.full(xs.size, y)]))
    pts = np.vstack(pts)
    return pts + rng.normal(0.0, 0.02, pts.shape)


def clumps(rng, k: int, per: int) -> np.ndarray:
    """(k·per, 2) footsteps in k tight clumps (0.2 m spread) along the field."""
    centres = np.column_stack([rng.uniform(1.0, 31.0, k), rng.uniform(1.0, 4.0, k)])
    return np.repeat(centres, per, axis=0) + rng.normal(0.0, 0.2, (k * per, 2))


def field_values(rng, pts: np.ndarray, base: float) -> np.ndarray:
    """Strengths [N/cm³]: ``base`` plus ±2 N/cm³ patches (sharp edges, the worst case for a
    smooth kernel) and 0.3 N/cm³ of reading noise."""
    patch = 2.0 * np.sign(np.sin(0.7 * pts[:, 0]) * np.cos(0.9 * pts[:, 1]))
    return base + patch + rng.normal(0.0, 0.3, len(pts))


def assert_within_bound(local: LocalGP, exact: IncrementalGP, where: str) -> None:
    dmean = np.abs(local.mean - exact.mean).max()
    assert dmean <= BOUND_NCM3, f"{where}: max |Δmean| = {dmean:.3g} N/cm³"
    dstd = (local.std - exact.std).min()
    assert dstd >= -STD_ROUNDOFF, f"{where}: local std below exact by {-dstd:.3g}"


# ---------------------------------------------------------------- the bound
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["lanes", "clumps"]),
       prior=st.sampled_from(["running", 1.0, 4.0]), noisy=st.booleans(),
       spacing=st.sampled_from([0.5, 0.75, 1.0]), step=st.sampled_from([0.25, 0.4]))
def test_local_mean_within_the_bound_and_std_never_below_exact(seed, kind, prior, noisy,
                                                               spacing, step):
    rng = np.random.default_rng(seed)
    pts = lanes(rng, spacing, step) if kind == "lanes" else clumps(rng, 12, 40)
    vals = field_values(rng, pts, base=3.0)
    noise = rng.uniform(0.02, 1.0, len(pts)) if noisy else None
    exact = IncrementalGP(LONG.xy, prior_mean=prior)
    local = LocalGP(LONG, prior_mean=prior)
    # The first footsteps one by one (the env's path), the rest in blocks; the bound holds at
    # every stage of the walk, not only at the end.
    k = 30
    for i in range(k):
        nv = None if noise is None else float(noise[i])
        exact.add(pts[i], vals[i], nv)
        local.add(pts[i], vals[i], nv)
    assert_within_bound(local, exact, f"after {k} footsteps")
    for block in np.array_split(np.arange(k, len(pts)), 3):
        nv = None if noise is None else noise[block]
        exact.add_batch(pts[block], vals[block], nv)
        local.add_batch(pts[block], vals[block], nv)
        assert_within_bound(local, exact, f"after {block[-1] + 1} footsteps")
    assert local.n == exact.n == len(pts)
    assert local.prior_mean_value == pytest.approx(exact.prior_mean_value, abs=1e-12)


def test_the_bound_is_not_vacuous_a_short_radius_breaks_it():
    """The same walk with a radius of 2 l errs far beyond the bound: the check can fail."""
    rng = np.random.default_rng(3)
    pts = lanes(rng, 0.5, 0.25)
    vals = field_values(rng, pts, base=3.0)
    exact = IncrementalGP(LONG.xy, prior_mean=1.0)
    exact.add_batch(pts, vals)
    short = LocalGP(LONG, prior_mean=1.0, radius_m=1.0, tile_m=2.0)
    short.add_batch(pts, vals)
    assert np.abs(short.mean - exact.mean).max() > 10 * BOUND_NCM3
    # Fewer data can only leave more uncertainty.
    assert (short.std - exact.std).min() >= -STD_ROUNDOFF
    assert (short.std - exact.std).max() > 1e-3


def test_a_radius_covering_the_field_is_the_exact_gp():
    """Every tile then holds every footstep: the tiling itself adds only round-off."""
    rng = np.random.default_rng(4)
    grid = MapGrid.from_extent(0.0, 6.0, 0.0, 4.0, 0.25)
    pts = np.column_stack([rng.uniform(0, 6, 150), rng.uniform(0, 4, 150)])
    vals = rng.normal(2.0, 1.0, 150)
    noise = rng.uniform(0.05, 0.5, 150)
    for prior in ("running", 2.5):
        exact = IncrementalGP(grid.xy, prior_mean=prior)
        local = LocalGP(grid, prior_mean=prior, radius_m=20.0, tile_m=1.0)  # 24 tiles
        for p, v, nv in zip(pts[:50], vals[:50], noise[:50]):
            exact.add(p, v, nv)
            local.add(p, v, nv)
        exact.add_batch(pts[50:], vals[50:], noise[50:])
        local.add_batch(pts[50:], vals[50:], noise[50:])
        assert local.tile_count == 24
        np.testing.assert_allclose(local.mean, exact.mean, rtol=0, atol=1e-9)
        np.testing.assert_allclose(local.std, exact.std, rtol=0, atol=1e-9)
        w_l, var_l = local.grid_weights
        w_e, var_e = exact.grid_weights
        assert w_l.shape == w_e.shape and var_l.shape == var_e.shape
        assert not w_l.flags.writeable
        q = rng.uniform(0, 6, (20, 2))
        for a, b in zip(local.predict(q), exact.predict(q)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(local.noise_vars, exact.noise_vars)
        np.testing.assert_array_equal(local.positions, exact.positions)


def test_running_prior_moves_cells_far_from_all_data_by_the_change_of_the_mean():
    grid = MapGrid.from_extent(0.0, 40.0, 0.0, 4.0, 0.5)
    local = LocalGP(grid, prior_mean="running")
    assert np.isnan(local.prior_mean_value) and np.isnan(local.mean).all()
    local.add(np.array([1.0, 1.0]), 2.0)
    local.add(np.array([1.5, 1.0]), 4.0)
    far = grid.xy[:, 0] > 30.0  # beyond every tile that holds data
    np.testing.assert_allclose(local.mean[far], 3.0, atol=1e-12)
    np.testing.assert_allclose(local.std[far], np.sqrt(5.0), atol=1e-12)


# ---------------------------------------------------------------- cost and memory
def _walk(grid: MapGrid, pts: np.ndarray, **kwargs) -> tuple[LocalGP, list[int], list[int]]:
    """Feed ``pts`` one by one; the cells touched and the tile bytes after each footstep."""
    gp = LocalGP(grid, prior_mean=2.0, **kwargs)
    touched, stored = [], []
    for i, p in enumerate(pts):
        gp.add(p, 2.0 + np.sin(i))
        touched.append(gp.cells_touched)
        stored.append(gp.tile_bytes())
    return gp, touched, stored


def test_footstep_cost_and_storage_do_not_depend_on_the_field_size():
    """The same local walk (a corner of the field) on a 10 m and a 100 m field touches the
    same cells and stores the same bytes footstep by footstep, and maps the same."""
    rng = np.random.default_rng(5)
    pts = lanes(rng, 0.5, 0.25, extent=(1.0, 4.0, 1.0, 3.0))
    small = MapGrid.from_extent(0.0, 10.0, 0.0, 10.0, 0.25)
    big = MapGrid.from_extent(0.0, 100.0, 0.0, 100.0, 0.25)
    kw = dict(radius_m=3.0, tile_m=2.0)
    gp_s, touched_s, stored_s = _walk(small, pts, **kw)
    gp_b, touched_b, stored_b = _walk(big, pts, **kw)
    assert touched_s == touched_b and stored_s == stored_b
    assert gp_s.tile_count == gp_b.tile_count
    # A footstep touches a bounded number of cells, far fewer than the big field holds.
    per_step = np.diff(touched_b)
    assert per_step.max() <= ((2 * 3.0 + 3 * 2.0) / 0.25) ** 2 < big.size / 50
    # The maps agree where the walk is; beyond the tiles the big field is the prior.
    box = gp_b.take_changes()
    assert box is None  # the first read after construction: any cell may have changed
    n_s = small.shape[1]
    mean_s = gp_s.mean.reshape(small.shape)
    mean_b = gp_b.mean.reshape(big.shape)[: small.shape[0], :n_s]
    np.testing.assert_array_equal(mean_s[:24, :24], mean_b[:24, :24])
    assert np.abs(mean_s[:24, :24] - 2.0).max() > 0.1  # the walk did map something
    far = big.xy[:, 0] > 20.0
    assert np.all(gp_b.mean[far] == 2.0) and np.all(gp_b.std[far] == np.sqrt(5.0))


def test_default_tiles_cost_the_same_on_100_m_and_1_km_fields():
    """With the default radius and tiles, on 1 m grids: the 1 km field's footstep work and
    tile storage equal the 100 m field's."""
    rng = np.random.default_rng(6)
    pts = lanes(rng, 1.0, 0.5, extent=(2.0, 8.0, 2.0, 6.0))
    _, touched_h, stored_h = _walk(MapGrid.from_extent(0.0, 100.0, 0.0, 100.0, 1.0), pts)
    gp_k, touched_k, stored_k = _walk(MapGrid.from_extent(0.0, 1000.0, 0.0, 1000.0, 1.0), pts)
    assert touched_h == touched_k and stored_h == stored_k
    assert gp_k.tile_bytes() < 1e-2 * gp_k.map_bytes()


def test_take_changes_reports_the_touched_box_then_nothing():
    grid = MapGrid.from_extent(0.0, 60.0, 0.0, 60.0, 0.5)
    gp = LocalGP(grid, prior_mean=1.0, radius_m=2.0, tile_m=4.0)
    assert gp.take_changes() is None
    assert gp.take_changes() == (0, 0, 0, 0)
    gp.add(np.array([30.1, 30.1]), 2.0)
    iy0, iy1, ix0, ix1 = gp.take_changes()
    assert (iy1 - iy0) * (ix1 - ix0) < grid.size / 10
    changed = np.flatnonzero(gp.mean != 1.0)
    iy, ix = np.divmod(changed, grid.shape[1])
    assert iy.min() >= iy0 and iy.max() < iy1 and ix.min() >= ix0 and ix.max() < ix1
    assert gp.take_changes() == (0, 0, 0, 0)



def test_take_changed_tiles_reports_each_tile_not_the_box_spanning_them():
    grid = MapGrid.from_extent(0.0, 60.0, 0.0, 60.0, 0.5)
    gp = LocalGP(grid, prior_mean=1.0, radius_m=2.0, tile_m=4.0)
    assert gp.take_changed_tiles() is None and gp.take_changed_tiles() == []
    gp.add(np.array([5.1, 5.1]), 2.0)
    gp.add(np.array([54.1, 54.1]), 3.0)
    tiles = gp.take_changed_tiles()
    assert tiles == sorted(gp.tile_boxes()) and 2 <= len(tiles) <= 8
    cells = sum((iy1 - iy0) * (ix1 - ix0) for iy0, iy1, ix0, ix1 in tiles)
    assert cells < grid.size / 20  # the box spanning both would be most of the grid
    changed = np.zeros(grid.shape, dtype=bool)
    for iy0, iy1, ix0, ix1 in tiles:
        changed[iy0:iy1, ix0:ix1] = True
    assert (gp.mean.reshape(grid.shape)[~changed] == 1.0).all()
    # Either call starts a new count of both.
    assert gp.take_changes() == (0, 0, 0, 0) and gp.take_changed_tiles() == []
    gp.add(np.array([30.1, 30.1]), 2.0)
    assert gp.take_changes() != (0, 0, 0, 0) and gp.take_changed_tiles() == []

def test_tile_boxes_are_the_cells_off_the_prior():
    """Outside the boxes of the tiles holding data a running-prior mean is exactly the prior
    (what the env's incremental refresh fills the rest of the grid with)."""
    grid = MapGrid.from_extent(0.0, 60.0, 0.0, 60.0, 0.5)
    gp = LocalGP(grid, prior_mean="running", radius_m=2.0, tile_m=4.0)
    assert gp.tile_boxes() == []
    gp.add_batch(np.array([[30.1, 30.1], [10.0, 50.0], [31.0, 29.0]]), np.array([2.0, 5.0, 1.0]))
    boxes = gp.tile_boxes()
    assert len(boxes) == gp.tile_count >= 2
    inside = np.zeros(grid.shape, dtype=bool)
    for iy0, iy1, ix0, ix1 in boxes:
        assert not inside[iy0:iy1, ix0:ix1].any()  # disjoint
        inside[iy0:iy1, ix0:ix1] = True
    mean = gp.mean.reshape(grid.shape)
    assert (mean[~inside] == gp.prior_mean_value).all() and inside.mean() < 0.1
    assert (np.abs(mean[inside] - gp.prior_mean_value) > 0.1).any()

# ---------------------------------------------------------------- interface
def test_copy_is_independent_and_reset_forgets():
    gp = LocalGP(MapGrid.from_extent(0.0, 20.0, 0.0, 4.0, 0.25), prior_mean="running")
    gp.add_batch(np.array([[1.0, 1.0], [2.0, 1.0]]), np.array([1.0, 3.0]))
    snap = gp.copy()
    before = snap.mean.copy()
    gp.add(np.array([1.5, 1.2]), 10.0)
    np.testing.assert_array_equal(snap.mean, before)
    snap.add(np.array([1.5, 1.2]), 10.0)
    np.testing.assert_array_equal(snap.mean, gp.mean)
    gp.reset()
    assert gp.n == 0 and gp.tile_count == 0 and gp.tile_bytes() == 0
    assert np.all(gp.std == np.sqrt(5.0))


def test_shared_update_equals_separate_updates():
    """add_point_local on two GPs (the mapper's strength and fitness maps) equals adding to
    each alone."""
    grid = MapGrid.from_extent(0.0, 30.0, 0.0, 3.0, 0.25)
    rng = np.random.default_rng(7)
    pts = lanes(rng, 1.0, 0.5, extent=(0.0, 30.0, 0.0, 3.0))
    a1, f1 = LocalGP(grid, prior_mean="running"), LocalGP(grid, 0.5, 0.05, 0.0025, 1.0)
    a2, f2 = a1.copy(), f1.copy()
    for x, y in pts.tolist():
        add_point_local((a1, f1), x, y, (2.0 + np.sin(x), 0.9), (0.3, None))
        a2.add(np.array([x, y]), 2.0 + np.sin(x), 0.3)
        f2.add(np.array([x, y]), 0.9)
    np.testing.assert_allclose(a1.mean, a2.mean, atol=1e-12)
    np.testing.assert_allclose(f1.std, f2.std, atol=1e-12)


def test_defaults_follow_the_length_scale():
    assert default_radius_m(0.5) == RADIUS_LENGTH_SCALES * 0.5 == 7.0
    assert default_tile_m(7.0) == 14.0
    gp = LocalGP(MapGrid.from_extent(0.0, 10.0, 0.0, 10.0, 0.5), length_scale_m=0.25)
    assert gp.radius_m == 3.5 and gp.tile_m == 7.0
    assert "LocalGP(" in repr(gp) and "radius_m=3.5" in repr(gp)


# ---------------------------------------------------------------- errors
GRID = MapGrid.from_extent(0.0, 4.0, 0.0, 4.0, 0.5)


@pytest.mark.parametrize("kwargs, match", [
    ({"radius_m": 0.0}, "radius_m must be > 0"),
    ({"radius_m": -1.0}, "radius_m must be > 0"),
    ({"radius_m": float("nan")}, "radius_m must be finite"),
    ({"tile_m": 0.0}, "tile_m must be > 0"),
    ({"length_scale_m": -0.5}, "length_scale_m must be > 0"),
    ({"noise_var": -0.1}, "noise_var must be >= 0"),
    ({"prior_mean": "mean"}, "prior_mean must be a float or 'running'"),
    ({"capacity": 0}, "capacity must be a positive int"),
])
def test_bad_settings_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LocalGP(GRID, **kwargs)


def test_a_grid_that_is_not_a_tensor_grid_is_refused():
    with pytest.raises(ValueError, match="tensor grid.*IncrementalGP"):
        LocalGP(np.random.default_rng(0).uniform(0, 1, (10, 2)))
    with pytest.raises(ValueError, match=r"a \(G, 2\) array of cell centres.*got shape \(3, 3\)"):
        LocalGP(np.zeros((3, 3)))
    # MapGrid.xy is accepted as the grid itself.
    assert LocalGP(GRID.xy).shape == GRID.shape


def test_bad_measurements_are_refused_and_leave_the_model_as_it_was():
    gp = LocalGP(GRID)
    with pytest.raises(ValueError, match=r"xy must have shape \(2,\)"):
        gp.add(np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="NaN or infinite positions"):
        gp.add(np.array([np.nan, 0.0]), 1.0)
    with pytest.raises(ValueError, match="NaN or infinite measurements"):
        gp.add(np.zeros(2), np.inf)
    with pytest.raises(ValueError, match="noise_var must be >= 0"):
        gp.add(np.zeros(2), 1.0, -1.0)
    with pytest.raises(ValueError, match=r"values must have shape \(2,\)"):
        gp.add_batch(np.zeros((2, 2)), np.zeros(3))
    with pytest.raises(ValueError, match=r"xy must have shape \(m, 2\)"):
        gp.add_batch(np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="noise_var must be finite and >= 0"):
        gp.add_batch(np.zeros((2, 2)), np.zeros(2), np.array([0.1, -0.1]))
    assert gp.n == 0 and gp.tile_count == 0
    with pytest.raises(ValueError, match=r"xq must have shape \(\.\.\., 2\)"):
        gp.predict(np.zeros(3))


def test_a_grid_beyond_the_memory_limit_is_refused_before_allocating():
    axis = np.arange(0.5, 1e5, 1.0)  # 100 km at 1 m: 1e10 cells (MapGrid refuses it first)
    with pytest.raises(TooLargeError, match="the maps of a local GP"):
        LocalGP(SimpleNamespace(x_m=axis, y_m=axis))


# ---------------------------------------------------------------- the mapper
def test_strength_mapper_local_agrees_with_exact_within_the_bound():
    rng = np.random.default_rng(8)
    pts = lanes(rng, 0.5, 0.25)
    alpha = field_values(rng, pts, base=3.0)
    r2 = rng.uniform(0.3, 1.0, len(pts))
    maps = {}
    for method in ("exact", "local"):
        mapper = StrengthMapper(LONG, prior_mean="running", noise_from_r2=True, method=method)
        for i in range(40):
            mapper.add_measurement(pts[i], alpha[i], r2[i])
        mapper.add_measurements(pts[40:], alpha[40:], r2[40:])
        maps[method] = mapper
    exact, local = maps["exact"], maps["local"]
    assert isinstance(local.alpha_gp, LocalGP) and isinstance(local.fitness_gp, LocalGP)
    assert isinstance(exact.alpha_gp, IncrementalGP)
    assert np.abs(local.mean_map() - exact.mean_map()).max() <= BOUND_NCM3
    assert (local.std_map() - exact.std_map()).min() >= -STD_ROUNDOFF
    assert np.abs(local.fitness_map() - exact.fitness_map()).max() <= BOUND_NCM3
    np.testing.assert_array_equal(local.measurements, exact.measurements)
    # A rebuild keeps the method.
    local.set_hyperparameters(noise_var=0.3)
    assert isinstance(local.alpha_gp, LocalGP) and local.alpha_gp.noise_var == 0.3


def test_strength_mapper_refuses_an_unknown_method():
    with pytest.raises(ValueError, match="method must be one of 'exact', 'local', got 'fast'"):
        StrengthMapper(GRID, method="fast")
    assert StrengthMapper(GRID).method == "exact"


# ---------------------------------------------------------------- the environment
def _scouted_maps(config: str, method: str, overrides: dict, waypoints: list) -> tuple:
    """Step the config's scout along ``waypoints`` (cyclically) until its budget is spent;
    the mapper and the belief's mean layer at the end."""
    from lsrc_env.env.core import ScoutRoverCore

    core = ScoutRoverCore(config, overrides={**overrides, "rovers": [],
                                             "map": {"method": method}})
    core.reset(seed=3)
    k, steps = 0, 0
    while core.alive("scout_0"):
        d = np.asarray(waypoints[k]) - core.scout_state("scout_0").pos_m
        if np.hypot(*d) < 0.3:
            k = (k + 1) % len(waypoints)
            continue
        core.step({"scout_0": (d / np.abs(d).max()).astype(np.float32)})
        steps += 1
        assert steps < 5000, "the scout's budget was never spent"
    assert np.isfinite(core.state()).all()
    return core.episode.mapper, core.belief.mean_ncm3.copy()


@pytest.mark.parametrize("config, overrides, waypoints, tiles", [
    # A shipped config as it is: its 10 m x 15 m field is one tile (under 1.5 T across).
    ("white_sands", {}, [(x, y) for y in np.arange(0.5, 15.0, 0.5)
                         for x in ((0.5, 9.5) if round(2 * y) % 2 else (9.5, 0.5))], 1),
    # The procedural config on a 40 m x 10 m field: three tiles, most cells exact on a strict
    # subset of the footsteps, 0.5 m lanes.
    ("procedural", {"scenario": {"procedural": {"width_m": 40.0}}},
     [(x, y) for y in np.arange(1.0, 9.0, 0.5)
      for x in ((1.0, 39.0) if round(2 * y) % 2 else (39.0, 1.0))], 3),
])
def test_the_env_maps_with_the_local_method_within_the_bound(config, overrides, waypoints,
                                                            tiles):
    exact, _ = _scouted_maps(config, "exact", overrides, waypoints)
    local, layer = _scouted_maps(config, "local", overrides, waypoints)
    assert isinstance(local.alpha_gp, LocalGP) and local.alpha_gp.tile_count == tiles
    assert isinstance(exact.alpha_gp, IncrementalGP)
    assert local.n_measurements == exact.n_measurements > 500
    np.testing.assert_array_equal(local.measurements, exact.measurements)
    assert np.abs(local.mean_map() - exact.mean_map()).max() <= BOUND_NCM3
    assert (local.std_map() - exact.std_map()).min() >= -STD_ROUNDOFF
    # The observation layers follow the local map.
    np.testing.assert_array_equal(layer, local.mean_map())

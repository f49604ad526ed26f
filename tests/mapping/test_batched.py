"""BatchedGP (lsrc_env.mapping.batched): N fields' kriging in one call.

- accuracy: the maps equal IncrementalGP's (one field at a time, the same data) to 1e-10 in
  float64 and 2e-4 in float32 (absolute: N/cm³ for strength with C = 5, R² units for
  fitness with C = 0.05) over 1,600 footsteps along dense boustrophedon lanes on the shipped
  10 m × 15 m grid at 0.25 m, with both prior kinds and per-measurement noise;
- the bit rule (numpy backend): a field's maps are bit-identical alone and in any batch,
  masked-out fields are untouched bit for bit, and numpy's stacked matmul (what the rule
  rests on) gives each slice the bits of its own product;
- the torch backend equals the numpy backend (1e-10 in float64) on the CPU, and on CUDA
  where there is one;
- memory estimates against the arrays' sizes, and clear errors for bad inputs.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.errors import TooLargeError
from lsrc_env.mapping import batched
from lsrc_env.mapping.batched import BatchedGP, batched_gp_bytes
from lsrc_env.mapping.gp import IncrementalGP
from lsrc_env.mapping.maps import (
    FITNESS_NOISE_VAR,
    FITNESS_SIGNAL_VAR,
    MapGrid,
    r2_noise_scale,
)

GRID = MapGrid.from_extent(0.0, 10.0, 0.0, 15.0, 0.25)  # nx = 40, ny = 60: the shipped grid
SIGNAL = (5.0, FITNESS_SIGNAL_VAR)
NOISE = (0.2, FITNESS_NOISE_VAR)
CHECKPOINTS = (1, 50, 400, 1600)
TOL64, TOL32 = 1e-10, 2e-4


def torch_devices() -> list[str]:
    torch = pytest.importorskip("torch")
    return ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def lanes(n: int = 1600, step_m: float = 0.1, spacing_m: float = 1.0) -> np.ndarray:
    """(n, 2) footsteps of a boustrophedon walk: lanes along x across the 10 m width,
    ``spacing_m`` apart in y, ``step_m`` between footsteps (also along the turns)."""
    x = np.arange(step_m / 2, 10.0, step_m)
    points = []
    for i, y in enumerate(np.arange(spacing_m / 2, 15.0, spacing_m)):
        xs = x if i % 2 == 0 else x[::-1]
        if points:
            turn = np.arange(step_m, spacing_m - step_m / 2, step_m)
            points += [(xs[0], y - spacing_m + d) for d in turn]
        points += [(xi, y) for xi in xs]
    out = np.array(points)
    assert len(out) >= n
    return out[:n]


def field_data(seed: int, n: int = 1600):
    """Footsteps and their (α, R²) on a smooth field with noise; field 0 walks the lanes,
    others the lanes reversed with a 2 cm jitter."""
    rng = np.random.default_rng(seed)
    xy = lanes(n)
    if seed:
        xy = xy[::-1] + rng.normal(0.0, 0.02, xy.shape)
    alpha = 1.5 + 0.6 * np.sin(0.7 * xy[:, 0]) * np.cos(0.4 * xy[:, 1]) + rng.normal(0, 0.3, n)
    r2 = np.clip(0.85 - 0.2 * np.cos(0.5 * xy[:, 0]) + rng.normal(0.0, 0.05, n), 0.0, 1.0)
    return xy, np.column_stack([alpha, r2])


def reference_maps(xy, values, noise, priors, checkpoints):
    """IncrementalGP's (mean, std) per checkpoint, each (2, ny, nx): the strength and fitness
    GPs of StrengthMapper, fed the same footsteps (``noise``: (n, 2) or None)."""
    gps = [IncrementalGP(GRID.xy, 0.5, c, v, p, capacity=checkpoints[-1])
           for c, v, p in zip(SIGNAL, NOISE, priors)]
    out, start = [], 0
    for stop in checkpoints:
        for k, gp in enumerate(gps):
            gp.add_batch(xy[start:stop], values[start:stop, k],
                         None if noise is None else noise[start:stop, k])
        start = stop
        out.append((np.stack([gp.mean for gp in gps]).reshape(2, *GRID.shape),
                    np.stack([gp.std for gp in gps]).reshape(2, *GRID.shape)))
    return out


def run_batched(priors, checkpoints=CHECKPOINTS, n_fields=2, **kwargs):
    """Feed fields 0..n_fields-1 their footsteps (field 1 with R²-weighted strength noise)
    in calls of up to 50 steps; returns (maps per checkpoint per field, inputs)."""
    data = [field_data(f, checkpoints[-1]) for f in range(n_fields)]
    xy = np.stack([d[0] for d in data])
    values = np.stack([d[1] for d in data])
    noise = np.broadcast_to(np.array(NOISE), values.shape).copy()
    noise[1, :, 0] = NOISE[0] * r2_noise_scale(values[1, :, 1])
    gp = BatchedGP(GRID.x_m, GRID.y_m, n_fields, 0.5, SIGNAL, NOISE, priors,
                   capacity=checkpoints[-1], **kwargs)
    maps, start = [], 0
    mask = np.ones(n_fields, bool)
    for stop in checkpoints:
        for a in range(start, stop, 50):
            b = min(a + 50, stop)
            gp.add_many(mask, xy[:, a:b], values[:, a:b], noise[:, a:b])
        start = stop
        maps.append([(gp.to_numpy(gp.mean(f)), gp.to_numpy(gp.std(f)))
                     for f in range(n_fields)])
    return maps, (xy, values, noise)


def max_diff(maps, reference) -> float:
    return max(float(np.abs(a - b).max()) for (m, s), (rm, rs) in zip(maps, reference)
               for a, b in ((m, rm), (s, rs)))


@pytest.fixture(scope="module")
def lanes_float64():
    return run_batched(("running", 1.0))


@pytest.fixture(scope="module")
def lanes_reference(lanes_float64):
    _, (xy, values, noise) = lanes_float64
    return [reference_maps(xy[f], values[f], noise[f], ("running", 1.0), CHECKPOINTS)
            for f in range(xy.shape[0])]


# --------------------------------------------------------------------------- accuracy
def test_equals_incremental_gp_along_dense_lanes_float64(lanes_float64, lanes_reference):
    maps, _ = lanes_float64
    for f, reference in enumerate(lanes_reference):
        assert max_diff([m[f] for m in maps], reference) <= TOL64, f


def test_other_prior_kinds_equal_incremental_gp():
    priors = (1.2, "running")
    maps, (xy, values, noise) = run_batched(priors, (1, 60, 300), n_fields=2)
    for f in range(2):
        ref = reference_maps(xy[f], values[f], noise[f], priors, (1, 60, 300))
        assert max_diff([m[f] for m in maps], ref) <= TOL64, f


def test_float32_is_within_2e4_of_incremental_gp(lanes_reference):
    maps, _ = run_batched(("running", 1.0), dtype="float32")
    for f, reference in enumerate(lanes_reference):
        assert max_diff([m[f] for m in maps], reference) <= TOL32, f


def test_prior_maps_before_any_data():
    gp = BatchedGP(GRID.x_m, GRID.y_m, 2)
    mean, std = gp.mean(), gp.std()
    assert mean.shape == std.shape == (2, 2, *GRID.shape)
    assert np.isnan(mean[:, 0]).all() and np.all(mean[:, 1] == 1.0)  # running / fixed prior
    assert np.allclose(std[:, 0], np.sqrt(5.0)) and np.allclose(std[:, 1], np.sqrt(0.05))


# ---------------------------------------------------------------------------- the bit rule
@pytest.mark.parametrize("stack", [1, 2, 3, 8, 33])
def test_numpy_stacked_matmul_gives_each_slice_its_own_bits(stack):
    """The rule's foundation on this machine: a slice of np.matmul's stack gets the bits
    of its own product, whatever the stack size and the slice's place in memory."""
    rng = np.random.default_rng(stack)
    for width in (16, 48, 416):
        table = rng.standard_normal((stack, width, 120))
        ex = rng.standard_normal((stack, width, 40))
        out = np.matmul(table.transpose(0, 2, 1), ex)
        for i in range(stack):
            flat = np.empty(table[i].size + 1)  # an 8-byte offset, as in the work buffer
            shifted = flat[1:].reshape(width, 120)
            shifted[:] = table[i]
            alone = np.matmul(shifted.T[None], ex[i: i + 1])[0]
            assert np.array_equal(out[i], alone), (width, i)


def _maps(gp, f):
    return gp.mean(f), gp.var(f)


@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_a_field_is_bit_identical_alone_and_in_any_batch(data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), "seed"))
    n_batch = data.draw(st.integers(2, 7), "N")
    place = data.draw(st.integers(0, n_batch - 1), "place")
    steps = data.draw(st.integers(1, 70), "target steps")
    dtype = data.draw(st.sampled_from(["float64", "float32"]), "dtype")
    with_noise = data.draw(st.booleans(), "per-measurement noise")
    small_work = data.draw(st.booleans(), "small work buffer")  # groups of 1 or 2 fields
    columns = steps + data.draw(st.integers(0, 30), "extra columns")
    capacity = 140
    mask = rng.random((n_batch, columns)) < rng.random((n_batch, 1))
    mask[place] = False
    mask[place, np.sort(rng.choice(columns, steps, replace=False))] = True
    xy = rng.uniform([0, 0], [10, 15], (n_batch, columns, 2))
    values = np.stack([rng.normal(1.5, 0.5, (n_batch, columns)),
                       rng.uniform(0, 1, (n_batch, columns))], -1)
    noise = (rng.uniform(0.1, 0.5, values.shape) * np.array(NOISE) if with_noise else None)
    prefill = rng.integers(0, 40, n_batch)
    prefill[place] = 0

    with pytest.MonkeyPatch.context() as patch:
        if small_work:
            patch.setattr(batched, "NUMPY_WORK_BYTES", 100_000)
        batch = BatchedGP(GRID.x_m, GRID.y_m, n_batch, capacity=capacity, dtype=dtype)
    pre_mask = np.arange(40)[None, :] < prefill[:, None]
    pre_xy = rng.uniform([0, 0], [10, 15], (n_batch, 40, 2))
    batch.add_many(pre_mask, pre_xy, rng.normal(1.5, 0.5, (n_batch, 40, 2)))
    batch.add_many(mask, xy, values, noise)

    alone = BatchedGP(GRID.x_m, GRID.y_m, 1, capacity=capacity, dtype=dtype)
    own = mask[place]
    alone.add_many(np.ones(1, bool), xy[place: place + 1, own], values[place: place + 1, own],
                   None if noise is None else noise[place: place + 1, own])
    for got, want in zip(_maps(batch, place), _maps(alone, 0)):
        assert np.array_equal(got, want)


def test_masked_fields_are_untouched_bit_for_bit():
    rng = np.random.default_rng(5)
    gp = BatchedGP(GRID.x_m, GRID.y_m, 4, capacity=80)
    gp.add_many(np.ones(4, bool), rng.uniform([0, 0], [10, 15], (4, 30, 2)),
                rng.normal(1, 0.3, (4, 30, 2)))
    engine = gp._engine
    state = ("pos", "sum", "packed", "zeta", "ex", "ey", "w", "latent")
    before = {name: getattr(engine, name).copy() for name in state}
    maps = [gp.mean(f) for f in (1, 3)], [gp.std(f) for f in (1, 3)]
    mask = np.array([True, False, True, False])
    xy = np.full((4, 2), np.nan)  # masked-out rows may hold anything
    xy[mask] = [[1.0, 2.0], [3.0, 4.0]]
    values = np.where(mask[:, None], np.ones((4, 2)), np.inf)
    for _ in range(20):
        gp.add(mask, xy, values)
    assert gp.n.tolist() == [50, 30, 50, 30]
    for name, old in before.items():
        for f in (1, 3):
            assert np.array_equal(getattr(engine, name)[f], old[f]), name
    for got, want in zip(([gp.mean(f) for f in (1, 3)], [gp.std(f) for f in (1, 3)]), maps):
        assert all(np.array_equal(a, b) for a, b in zip(got, want))


def test_reset_fields_return_to_the_prior_and_refill_like_new_ones():
    rng = np.random.default_rng(2)
    xy = rng.uniform([0, 0], [10, 15], (3, 40, 2))
    values = rng.normal(1.5, 0.4, (3, 40, 2))
    gp = BatchedGP(GRID.x_m, GRID.y_m, 3, capacity=64)
    gp.add_many(np.ones(3, bool), xy, values)
    kept = gp.mean(2)
    gp.reset(np.array([True, True, False]))
    assert gp.n.tolist() == [0, 0, 40]
    assert np.isnan(gp.mean(0)[0]).all() and np.allclose(gp.std(0)[0], np.sqrt(5.0))
    assert np.array_equal(gp.mean(2), kept)
    gp.add_many(np.array([True, False, False]), xy[:, :25], values[:, :25])
    fresh = BatchedGP(GRID.x_m, GRID.y_m, 1, capacity=64)
    fresh.add_many(np.ones(1, bool), xy[:1, :25], values[:1, :25])
    assert np.array_equal(gp.mean(0), fresh.mean(0)) and np.array_equal(gp.std(0), fresh.std(0))


def test_select_copies_fields():
    rng = np.random.default_rng(4)
    gp = BatchedGP(GRID.x_m, GRID.y_m, 3, capacity=40)
    gp.add_many(np.ones(3, bool), rng.uniform([0, 0], [10, 15], (3, 20, 2)),
                rng.normal(1.5, 0.4, (3, 20, 2)))
    copy = gp.select([2, 0, 2])
    assert copy.n.tolist() == [20, 20, 20]
    assert np.array_equal(copy.mean(1), gp.mean(0)) and np.array_equal(copy.std(2), gp.std(2))
    step = np.array([[5.0, 5.0]] * 3), np.ones((3, 2))
    copy.add(np.ones(3, bool), *step)
    gp.add(np.ones(3, bool), *step)
    assert np.array_equal(copy.mean(0), gp.mean(2))


# ------------------------------------------------------------------------ shared factors
def test_proportional_maps_share_one_factor_and_the_result():
    signal, noise = (5.0, 0.05), (0.2, 0.002)  # equal noise/signal: proportional kernels
    rng = np.random.default_rng(8)
    xy = rng.uniform([0, 0], [10, 15], (2, 120, 2))
    values = np.stack([rng.normal(1.5, 0.4, (2, 120)), rng.uniform(0, 1, (2, 120))], -1)
    shared = BatchedGP(GRID.x_m, GRID.y_m, 2, 0.5, signal, noise, capacity=122)
    apart = BatchedGP(GRID.x_m, GRID.y_m, 2, 0.5, signal, noise, capacity=122,
                      share_factor=False)
    assert (shared.n_factors, apart.n_factors) == (1, 2)
    assert shared.nbytes < apart.nbytes
    for gp in (shared, apart):
        gp.add_many(np.ones(2, bool), xy, values)
    ref = [IncrementalGP(GRID.xy, 0.5, c, v, p, 120) for c, v, p in zip(signal, noise,
                                                                       ("running", 1.0))]
    for k, r in enumerate(ref):
        r.add_batch(xy[1], values[1, :, k])
        assert np.abs(shared.mean(1)[k].ravel() - r.mean).max() <= TOL64
        assert np.abs(shared.std(1)[k].ravel() - r.std).max() <= TOL64
    assert np.abs(shared.mean() - apart.mean()).max() <= 1e-12
    # Per-measurement noise in the same proportion keeps the factor shared; other noise not.
    step = np.array([[1.0, 1.0], [2.0, 2.0]]), np.ones((2, 2))
    shared.add(np.ones(2, bool), *step, noise_var=np.array([[0.4, 0.004], [0.2, 0.002]]))
    with pytest.raises(ValueError, match="field 1.*share_factor=False"):
        shared.add(np.ones(2, bool), *step, noise_var=np.array([[0.4, 0.004], [0.2, 0.003]]))
    with pytest.raises(ValueError, match="proportional kernels"):
        BatchedGP(GRID.x_m, GRID.y_m, 1, share_factor=True)  # the paper's maps: 0.04, 0.05


# --------------------------------------------------------------------------------- torch
@pytest.fixture(scope="module")
def lanes_600():
    return run_batched(("running", 1.0), (1, 50, 300, 600), n_fields=2)


@pytest.mark.parametrize("device", torch_devices())
def test_torch_equals_numpy_over_whole_runs(device, lanes_600):
    numpy_maps, _ = lanes_600
    torch_maps, _ = run_batched(("running", 1.0), (1, 50, 300, 600), n_fields=2,
                                backend="torch", device=device)
    for f in range(2):
        assert max_diff([m[f] for m in torch_maps], [m[f] for m in numpy_maps]) <= TOL64


@pytest.mark.parametrize("device", torch_devices())
def test_torch_float32_is_within_2e4_of_incremental_gp(device, lanes_600):
    _, (xy, values, noise) = lanes_600
    maps, _ = run_batched(("running", 1.0), (1, 50, 300, 600), n_fields=2, backend="torch",
                          device=device, dtype="float32")
    for f in range(2):
        ref = reference_maps(xy[f], values[f], noise[f], ("running", 1.0), (1, 50, 300, 600))
        assert max_diff([m[f] for m in maps], ref) <= TOL32


@pytest.mark.parametrize("device", torch_devices())
def test_torch_takes_device_tensors_and_returns_them(device):
    torch = pytest.importorskip("torch")
    dev = torch.device(device)
    rng = np.random.default_rng(3)
    xy, values = rng.uniform([0, 0], [10, 15], (3, 2)), rng.normal(1.5, 0.4, (3, 2))
    mask = np.array([True, False, True])
    gp = BatchedGP(GRID.x_m, GRID.y_m, 3, capacity=8, backend="torch", device=dev)
    gp.add(torch.as_tensor(mask, device=dev), torch.as_tensor(xy, device=dev),
           torch.as_tensor(values, device=dev))
    ref = BatchedGP(GRID.x_m, GRID.y_m, 3, capacity=8)
    ref.add(mask, xy, values)
    mean = gp.mean()
    assert isinstance(mean, torch.Tensor) and mean.device.type == dev.type
    assert np.abs(gp.to_numpy(mean) - ref.mean())[mask].max() <= TOL64
    assert np.isnan(gp.to_numpy(gp.mean(1))[0]).all()
    with pytest.raises(ValueError, match="values of field 2"):
        gp.add(mask, xy, np.where(np.arange(3)[:, None] == 2, np.nan, values))
    copy = gp.select([2])
    assert np.array_equal(gp.to_numpy(copy.std(0)), gp.to_numpy(gp.std(2)))
    gp.reset()
    assert gp.n.tolist() == [0, 0, 0]


# -------------------------------------------------------------------------------- memory
def _measured(gp) -> int:
    """Bytes of every array the model and its engine hold (found, not listed)."""
    total = 0
    for obj in (gp, gp._engine):
        for value in vars(obj).values():
            if isinstance(value, np.ndarray):
                total += value.nbytes
            elif hasattr(value, "element_size"):
                total += value.element_size() * value.numel()
    return total


CONFIGS = [dict(n_fields=3, capacity=50, dtype="float64", priors=("running", 1.0)),
           dict(n_fields=2, capacity=200, dtype="float32", priors=(1.0, 2.0)),
           dict(n_fields=40, capacity=17, dtype="float64", priors=("running", "running"))]


@pytest.mark.parametrize("backend", ["numpy", "torch"])
@pytest.mark.parametrize("config", CONFIGS)
def test_memory_estimate_matches_the_arrays(backend, config):
    if backend == "torch":
        pytest.importorskip("torch")
    gp = BatchedGP(GRID.x_m, GRID.y_m, config["n_fields"], prior_mean=config["priors"],
                   capacity=config["capacity"], backend=backend, dtype=config["dtype"])
    running = sum(p == "running" for p in config["priors"])
    estimate = batched_gp_bytes(config["n_fields"], config["capacity"], GRID.x_m.size,
                                GRID.y_m.size, 2, config["dtype"], False,
                                running_maps=running, backend=backend)
    measured = _measured(gp)
    assert measured == gp.nbytes
    assert measured / 1.3 <= estimate <= 1.3 * measured


def test_a_batch_of_1024_fields_of_400_footsteps_fits_in_2_gib():
    # The module docstring's figure: 1024 × 400 × 2 maps in float64 on the shipped grid.
    assert batched_gp_bytes(1024, 400, 40, 60, 2, "float64") <= 2 * 1024**3


def test_too_big_a_batch_is_refused_naming_n_capacity_and_bytes(monkeypatch):
    monkeypatch.setenv("LSRC_MEMORY_LIMIT_GIB", "0.5")
    with pytest.raises(TooLargeError, match=r"N = 4096 fields with capacity 400 .* GiB"):
        BatchedGP(GRID.x_m, GRID.y_m, 4096, capacity=400)


# -------------------------------------------------------------------------------- errors
@pytest.fixture()
def small():
    return BatchedGP(GRID.x_m, GRID.y_m, 3, capacity=2)


OK_XY, OK_VALUES = np.ones((3, 2)), np.ones((3, 2))


@pytest.mark.parametrize("call, match", [
    (lambda gp: gp.add(np.ones(4, bool), OK_XY, OK_VALUES), r"mask must have shape \(3,\)"),
    (lambda gp: gp.add(np.ones(3), OK_XY, OK_VALUES), "mask must be a bool array"),
    (lambda gp: gp.add(np.ones(3, bool), np.ones((3, 3)), OK_VALUES), r"xy must have shape"),
    (lambda gp: gp.add(np.ones(3, bool), OK_XY, np.ones((3, 1))), r"values must have shape"),
    (lambda gp: gp.add(np.ones(3, bool), [[0, 0], [0, np.nan], [0, 0]], OK_VALUES),
     "xy of field 1 contains NaN"),
    (lambda gp: gp.add(np.ones(3, bool), OK_XY, [[0, 0], [0, 0], [np.inf, 0]]),
     "values of field 2 contains NaN or infinite"),
    (lambda gp: gp.add(np.ones(3, bool), OK_XY, OK_VALUES, [[0.1, 0.1], [-1, 0.1], [1, 1]]),
     "noise_var of field 1 must be finite and >= 0"),
    (lambda gp: gp.add(np.ones(3, bool), OK_XY, OK_VALUES, np.ones((3, 3))),
     "noise_var must have shape"),
    (lambda gp: gp.add_many(np.ones(3, bool), np.ones((3, 3, 2)), np.ones((3, 3, 2))),
     "field 0 is full: it holds 0 measurements and 3 more would exceed its capacity of 2"),
    (lambda gp: gp.add_many(np.ones((3, 2), bool), np.ones((3, 3, 2)), np.ones((3, 3, 2))),
     r"mask must have shape \(N,\)"),
    (lambda gp: gp.mean(3), r"field must be an int in \[0, 3\)"),
    (lambda gp: gp.select([0, 3]), r"indices must lie in \[0, 3\)"),
])
def test_bad_inputs_raise_clear_errors_and_change_nothing(small, call, match):
    with pytest.raises(ValueError, match=match):
        call(small)
    assert small.n.tolist() == [0, 0, 0]
    assert np.isnan(small.mean()[:, 0]).all()


def test_a_full_field_is_named_with_the_capacity(small):
    mask = np.array([False, True, False])
    small.add(mask, OK_XY, OK_VALUES)
    small.add(mask, OK_XY + 1, OK_VALUES)
    with pytest.raises(ValueError, match="field 1 is full: it holds 2 measurements .* "
                       "capacity of 2"):
        small.add(np.ones(3, bool), OK_XY, OK_VALUES)
    assert small.n.tolist() == [0, 2, 0]


@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_a_singular_update_is_refused_and_changes_nothing(backend):
    # Noise-free near-duplicates in float32: round-off soon makes 1 + r − uᵀu <= 0.
    if backend == "torch":
        pytest.importorskip("torch")
    gp = BatchedGP(GRID.x_m, GRID.y_m, 2, 0.5, (5.0,), (0.0,), ("running",), capacity=8,
                   backend=backend, dtype="float32")
    for i in range(8):
        n, mean = gp.n, gp.to_numpy(gp.mean())
        try:
            gp.add(np.ones(2, bool), [[1.0 + i, 1.0], [1.0, 1.0 + 1e-4 * i]], np.ones((2, 1)))
        except ValueError as err:
            assert "field 1: the update is numerically singular" in str(err)
            assert np.array_equal(gp.n, n) and np.array_equal(gp.to_numpy(gp.mean()), mean)
            break
    else:
        pytest.fail("the near-duplicates were never refused")


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(n_fields=0), ValueError, "n_fields must be a positive int"),
    (dict(capacity=0), ValueError, "capacity must be a positive int"),
    (dict(signal_var=(5.0, -1.0)), ValueError, r"signal_var\[1\] must be finite and > 0"),
    (dict(noise_var=(0.2,) * 3), ValueError, "noise_var must have one entry per map"),
    (dict(prior_mean=("mean", 1.0)), ValueError, "prior_mean.0. must be a float or 'running'"),
    (dict(length_scale_m=0.0), ValueError, "length_scale_m must be finite and > 0"),
    (dict(length_scale_m=1e-200), ValueError, "too short"),
    (dict(backend="jax"), ValueError, "backend must be 'numpy' or 'torch'"),
    (dict(dtype="float16"), ValueError, "dtype must be float64 or float32"),
    (dict(device="cuda"), ValueError, "numpy backend runs on the CPU"),
    (dict(share_factor=1), TypeError, "share_factor must be None, True or False"),
    (dict(x_m=[0.0, 0.0]), ValueError, "x_m must be strictly increasing"),
])
def test_bad_settings_raise(kwargs, error, match):
    args = dict(x_m=GRID.x_m, y_m=GRID.y_m, n_fields=2) | kwargs
    with pytest.raises(error, match=match):
        BatchedGP(**args)

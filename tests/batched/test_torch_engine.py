"""The torch engine: the numpy engine's episodes on torch tensors (float64 within 1e-10 on
every step, float32 within 2e-4), its Philox words and uniforms bit for bit and its normals
to round-off, a field's results independent of its batch, masked fields untouched, and the
numpy engine's errors (plus clear ones for a bad device or dtype)."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch")

from lsrc_env.batched import (  # noqa: E402
    BatchedScoutCoverage,
    TorchScoutCoverage,
    torch_engine,
    torch_random,
)
from lsrc_env.random import normals, philox4x32  # noqa: E402

# A 10 m budget: whole episodes in ~50-60 steps (budget spent, or truncated at 60 steps
# when a field keeps walking into the edge).
KW = dict(overrides={"scouts": [{"budget_m": 10.0}]}, max_episode_steps=60)
_ENGINES: dict = {}


def _pair(n: int, dtype=torch.float64):
    """A numpy and a torch engine of n fields (built once per (n, dtype): resets with seeds
    make every use independent)."""
    key = (n, dtype)
    if key not in _ENGINES:
        _ENGINES[key] = (BatchedScoutCoverage(n, **KW), TorchScoutCoverage(n, dtype=dtype, **KW))
    return _ENGINES[key]


def _host(x) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def _assert_obs(ref: np.ndarray, got, tol: float) -> None:
    """Observations within ``tol``, except float32 values one unit in the last place apart
    (a float64 difference of round-off rounding to the other side of a float32 boundary)."""
    got = _host(got)
    assert got.dtype == np.float32 and got.shape == ref.shape
    diff = np.abs(got.astype(float) - ref.astype(float))
    ulp = np.spacing(np.abs(ref)).astype(float)
    bad = (diff > tol) & (diff > ulp)
    assert not bad.any(), (diff.max(), np.argwhere(bad)[:5])
    assert ((diff > tol).sum() <= max(3, ref.size // 1000))


def _assert_step(ra, rb, tol: float) -> None:
    """One step's (obs, rewards, terminated, truncated, infos) of both engines."""
    _assert_obs(ra[0], rb[0], tol)
    np.testing.assert_allclose(_host(rb[1]), ra[1], rtol=0, atol=tol)
    np.testing.assert_array_equal(_host(rb[2]), ra[2])
    np.testing.assert_array_equal(_host(rb[3]), ra[3])
    assert set(rb[4]) == set(ra[4])
    for key, value in ra[4].items():
        np.testing.assert_allclose(_host(rb[4][key]), value, rtol=0, atol=tol, err_msg=key)


def _actions(rng: np.random.Generator, heading: np.ndarray, n: int) -> np.ndarray:
    """Random actions, beyond the unit square, some fields holding a heading (which walks
    them into the field's edge: out-of-bounds commands)."""
    acts = rng.uniform(-2.0, 2.0, (n, 2))
    hold = rng.uniform(size=n) < 0.6
    acts[hold] = heading[hold]
    return acts


def _run(n: int, seed: int, action_seed: int, steps: int, dtype, tol: float) -> int:
    """Both engines over ``steps`` steps with autoreset of finished fields (reset_mask) and
    random masks; every step compared. Returns the number of resets in the middle."""
    a, b = _pair(n, dtype)
    seeds = [seed + 7 * i for i in range(n)]
    _assert_obs(a.reset(seed=seeds)[0], b.reset(seed=seeds)[0], tol)
    rng = np.random.default_rng(action_seed)
    heading = rng.uniform(-3.0, 3.0, (n, 2))
    resets = 0
    for t in range(steps):
        fin = a.finished()
        np.testing.assert_array_equal(_host(b.finished()), fin)
        if fin.any():
            again = [int(rng.integers(2**31)) for _ in range(n)]
            opts = {"reset_mask": fin}
            ra, rb = a.reset(seed=again, options=opts), b.reset(seed=again, options=opts)
            _assert_obs(ra[0], rb[0], tol)
            resets += int(fin.sum())
        mask = None if rng.uniform() < 0.6 else rng.uniform(size=n) < 0.7
        acts = _actions(rng, heading, n)
        given_acts = torch.as_tensor(acts) if t % 2 else acts
        _assert_step(a.step(acts, mask), b.step(given_acts, mask), tol)
    return resets


# ---------------------------------------------------------------------- equivalence
@settings(max_examples=16, deadline=None, suppress_health_check=list(HealthCheck))
@given(n=st.sampled_from([1, 3, 8]), seed=st.integers(0, 2**20),
       action_seed=st.integers(0, 2**20))
def test_float64_engine_equals_numpy_engine_on_every_step(n, seed, action_seed):
    """Whole episodes and the next ones (autoreset by reset_mask in the middle), random
    masks, actions as numpy arrays and tensors: within 1e-10 on every step."""
    resets = _run(n, seed, action_seed, 90, torch.float64, 1e-10)
    assert resets >= 1  # 90 steps outlast every episode (at most 60 steps)


@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
@given(n=st.sampled_from([1, 3]), seed=st.integers(0, 2**20))
def test_float32_engine_is_within_2e4_of_numpy_engine(n, seed):
    _run(n, seed, seed + 1, 70, torch.float32, 2e-4)


def test_a_fields_results_do_not_depend_on_its_batch():
    """Field 1 of a batch of 3 (its neighbours stepped with other actions) equals the same
    episode alone (to round-off: the torch backend of BatchedGP is not bitwise
    batch-independent)."""
    batch = TorchScoutCoverage(3, **KW)
    alone = TorchScoutCoverage(1, **KW)
    ob, _ = batch.reset(seed=[5, 40, 6])
    oa, _ = alone.reset(seed=[40])
    torch.testing.assert_close(ob[1:2], oa, rtol=0, atol=0)
    rng = np.random.default_rng(2)
    while not bool(alone.finished().all()):
        acts = rng.uniform(-1.5, 1.5, (3, 2))
        rb = batch.step(acts, ~_host(batch.finished()))
        ra = alone.step(acts[1:2])
        torch.testing.assert_close(rb[0][1:2], ra[0], rtol=0, atol=1e-12)
        torch.testing.assert_close(rb[1][1:2], ra[1], rtol=0, atol=1e-12)
        assert bool(rb[2][1]) == bool(ra[2][0]) and bool(rb[3][1]) == bool(ra[3][0])
        for key in ra[4]:
            torch.testing.assert_close(rb[4][key][1:2], ra[4][key], rtol=0, atol=1e-12)


def test_masked_fields_are_left_unchanged():
    eng = TorchScoutCoverage(3, **KW)
    eng.reset(seed=9)
    rng = np.random.default_rng(0)
    for _ in range(3):
        eng.step(rng.uniform(-1, 1, (3, 2)))
    ts = eng.tstate
    before = {name: getattr(ts, name).clone() for name in ts.names}
    obs = eng.observations.clone()
    mask = np.array([True, False, True])
    _, rew, term, trunc, _ = eng.step(rng.uniform(-1, 1, (3, 2)), mask)
    torch.testing.assert_close(eng.observations[1], obs[1], rtol=0, atol=0)
    assert float(rew[1]) == 0.0 and not bool(term[1]) and not bool(trunc[1])
    for name, old in before.items():
        new = getattr(ts, name)
        row = (old[:, 1], new[:, 1]) if name == "terms" else (old[1], new[1])
        assert torch.equal(*row) or torch.allclose(*row, equal_nan=True, rtol=0, atol=0), name
    assert not torch.equal(eng.observations[0], obs[0])  # the stepped ones moved


# ---------------------------------------------------------------------- noise
@numba.njit
def _words(c, k):
    out = np.empty((c.shape[0], 4), dtype=np.uint64)
    for i in range(c.shape[0]):
        w = philox4x32(c[i, 0], c[i, 1], c[i, 2], c[i, 3], k[i, 0], k[i, 1])
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w
    return out


@pytest.mark.parametrize("counter, key, expected", [
    # Random123's kat_vectors for philox4x32 with 10 rounds (as tests/test_random.py).
    ((0, 0, 0, 0), (0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
    ((0xFFFFFFFF,) * 4, (0xFFFFFFFF,) * 2, (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
    ((0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344), (0xA4093822, 0x299F31D0),
     (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1)),
])
def test_torch_philox_gives_the_random123_known_answers(counter, key, expected):
    words = torch_random.philox4x32(*(torch.tensor(v) for v in (*counter, *key)))
    assert [int(w) for w in words] == list(expected)


def test_torch_philox_words_and_uniforms_are_the_numba_ones_bit_for_bit():
    rng = np.random.default_rng(3)
    c = rng.integers(0, 2**32, (4000, 4), dtype=np.uint64)
    c[:10] = 0xFFFFFFFF  # the largest words (the products' top bits)
    k = rng.integers(0, 2**32, (4000, 2), dtype=np.uint64)
    ref = _words(c, k)
    got = torch_random.philox4x32(*(torch.as_tensor(c[:, j].astype(np.int64)) for j in
                                    range(4)), *(torch.as_tensor(k[:, j].astype(np.int64))
                                                 for j in range(2)))
    np.testing.assert_array_equal(np.stack([_host(w) for w in got], 1).astype(np.uint64), ref)
    u1, u2 = torch_random.uniforms(torch.as_tensor(k[:, 0].astype(np.int64)),
                                   torch.as_tensor(k[:, 1].astype(np.int64)),
                                   torch.as_tensor(c[:, 0].astype(np.int64)),
                                   torch.as_tensor(c[:, 1].astype(np.int64)), 3,
                                   torch.as_tensor(c[:, 3].astype(np.int64)))
    cc = c.copy()
    cc[:, 2] = 3
    w = _words(cc, k)
    ref_u1 = ((w[:, 0] >> 5).astype(float) * 67108864.0 + (w[:, 1] >> 6).astype(float)
              + 0.5) / 9007199254740992.0
    ref_u2 = ((w[:, 2] >> 5).astype(float) * 67108864.0 + (w[:, 3] >> 6).astype(float)
              + 0.5) / 9007199254740992.0
    np.testing.assert_array_equal(_host(u1), ref_u1)
    np.testing.assert_array_equal(_host(u2), ref_u2)


@pytest.mark.parametrize("stream", [0, 1, 2, 3])
def test_torch_normals_equal_lsrc_random_to_round_off(stream):
    """Box-Muller of the bit-equal uniforms: torch's log/sqrt/cos/sin are not glibc's, so
    most normals are the same floats and the rest a few units in the last place off."""
    keys = np.array([0, 1, 0x0123456789ABCDEF, 2**64 - 1, 2024], dtype=np.uint64)
    index = np.array([0, 5, 42, 2**31, 7])
    lane = np.array([0, 1, 3, 0, 2])
    ref = normals(keys, index, stream, 301, lane=lane)
    got = _host(torch_random.normals(keys, index, stream, 301, lane=lane))
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-15)
    assert (got == ref).mean() > 0.9


# ---------------------------------------------------------------------- errors
def test_bad_actions_raise_the_numpy_engines_errors():
    a, b = _pair(3)
    a.reset(seed=0)
    b.reset(seed=0)
    bad = [np.zeros((2, 2)), np.zeros(3), [[0.0, 0.0]] * 2 + [[0.0]], np.array([["a", "b"]] * 3),
           np.array([[0.0, 0.0], [np.nan, 1.0], [0.0, np.inf]]), np.ones((3, 2), dtype=bool),
           "left"]
    for acts in bad:
        with pytest.raises((TypeError, ValueError)) as ref:
            a.step(acts)
        with pytest.raises(ref.type) as got:
            b.step(acts)
        assert str(got.value) == str(ref.value)
    with pytest.raises(ValueError, match=r"field\(s\) \[1, 2\]"):
        b.step(torch.tensor([[0.0, 0.0], [np.nan, 1.0], [0.0, np.inf]]))
    with pytest.raises(ValueError, match=r"shape \(3, 2\)"):
        b.step(torch.zeros(3))
    with pytest.raises(TypeError, match="dtype torch.bool"):
        b.step(torch.ones((3, 2), dtype=torch.bool))


def test_masks_and_fields_may_be_tensors():
    a, b = _pair(3)
    a.reset(seed=4)
    b.reset(seed=4)
    acts = np.full((3, 2), 0.5)
    mask = np.array([True, False, True])
    _assert_step(a.step(acts, mask), b.step(torch.as_tensor(acts), torch.as_tensor(mask)), 1e-10)
    opts = {"reset_mask": np.array([False, True, False])}
    ra = a.reset(seed=[None, 77, None], options=opts)
    rb = b.reset(seed=[None, 77, None], options={"reset_mask": torch.tensor([False, True, False])})
    _assert_obs(ra[0], rb[0], 1e-10)
    a.reset_fields(np.array([0]))
    b.reset_fields(torch.tensor([0]))
    assert bool(b.tstate.cycle[0] == 0) and int(a.state.cycle[0]) == 0


def test_step_before_reset_and_after_the_end_raise():
    eng = TorchScoutCoverage(2, **KW)
    with pytest.raises(RuntimeError, match=r"before reset\(\) of field\(s\) \[0, 1\]"):
        eng.step(np.zeros((2, 2)))
    eng.reset(seed=1)
    while not bool(eng.finished()[0]):
        eng.step(np.ones((2, 2)), np.array([True, False]))
    with pytest.raises(RuntimeError, match=r"finished episodes of field\(s\) \[0\]"):
        eng.step(np.zeros((2, 2)))


def test_bad_device_dtype_and_missing_torch_are_clear(monkeypatch):
    with pytest.raises(ValueError, match="device must be a torch device"):
        TorchScoutCoverage(1, device="gpu0", **KW)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="cannot be used here"):
            TorchScoutCoverage(1, device="cuda", **KW)
    for dtype in (torch.float16, torch.int64, "double", np.float64):
        with pytest.raises(ValueError, match="dtype must be torch.float64 or torch.float32"):
            TorchScoutCoverage(1, dtype=dtype, **KW)
    monkeypatch.setattr(torch_engine, "torch", None)
    with pytest.raises(ImportError, match=r"pip install lsrc_env\[rl\]"):
        TorchScoutCoverage(1, **KW)


def test_memory_estimate_and_repr():
    eng = TorchScoutCoverage(2, **KW)
    eng.reset(seed=0)
    assert eng.nbytes() <= eng.estimate_bytes()
    assert set(eng.estimate_parts()) == {"state", "ground", "maps", "buffers", "device"}
    assert "device=cpu" in repr(eng)


def test_torch_hypot_and_sqrt_are_numpys_to_the_bit():
    """The walk's norms: glibc's hypot (numpy's and numba's) and the correctly rounded
    square root, where torch's own differ in the last bit."""
    from lsrc_env.batched.torch_math import hypot, sqrt_rn

    rng = np.random.default_rng(0)
    for scale in (1.0, 0.05, 30.0):
        x, y = rng.normal(size=(2, 200_000)) * scale
        x[:100] = 0.0
        y[100:200] = 0.0
        y[200:300] = x[200:300] * 1e-17  # ay <= ax·2⁻⁵⁴
        np.testing.assert_array_equal(_host(hypot(torch.as_tensor(x), torch.as_tensor(y))),
                                      np.hypot(x, y))
        s = np.abs(x)
        np.testing.assert_array_equal(_host(sqrt_rn(torch.as_tensor(s))), np.sqrt(s))


# ---------------------------------------------------------------------- press on the device
def _grounds(f: int, seed: int):
    rng = np.random.default_rng(seed)
    alpha = np.exp(rng.uniform(np.log(0.05), np.log(50.0), f))
    crust = np.where(rng.uniform(size=f) < 0.5, rng.uniform(0.0, 100.0, f), 0.0)
    thick = np.where(crust > 0, rng.uniform(0.05, 1.5, f), 0.0)
    k0, k1 = rng.integers(0, 2**32, (2, f), dtype=np.uint64)
    index = rng.integers(0, 1000, f)
    nugget = np.where(rng.uniform(size=f) < 0.5, 0.755, 0.0)
    return alpha, crust, thick, k0, k1, index, np.zeros(f, dtype=np.int64), nugget


def _tensors(*arrays):
    return [torch.as_tensor(a.astype(np.int64) if a.dtype == np.uint64 else a)
            for a in arrays]


def test_device_press_and_fit_equals_the_numba_kernel():
    """α̂ to round-off on every footstep (crust, nugget, packing); R² too except at the
    hinge's ties: where two partitions give the same onset (a sample with zero leverage),
    the kernel's first minimum depends on the last bit of the noise (torch's log/cos/sin),
    and R² counts that sample or not (≈0.25 % of footsteps, measured)."""
    from lsrc_env.batched.torch_press import PressAndFit
    from lsrc_env.env.dynamics import MIN_READING_NCM3
    from lsrc_env.sensing.batched import press_and_fit

    a, _ = _pair(1)
    press = PressAndFit(a._press, MIN_READING_NCM3, torch.device("cpu"))
    args = _grounds(600, 4)
    ref_alpha, ref_r2 = press_and_fit(*args, a._press, MIN_READING_NCM3)
    alpha, r2, ok = press(*_tensors(*args))
    assert bool(ok)
    np.testing.assert_allclose(_host(alpha), ref_alpha, rtol=1e-12, atol=0)
    close = np.abs(_host(r2) - ref_r2) <= 1e-10
    assert close.mean() >= 0.98, close.mean()


def test_device_press_flags_the_grounds_the_kernel_refuses():
    from lsrc_env.batched.torch_press import PressAndFit
    from lsrc_env.env.dynamics import MIN_READING_NCM3

    a, _ = _pair(1)
    press = PressAndFit(a._press, MIN_READING_NCM3, torch.device("cpu"))
    args = list(_grounds(3, 5))
    for alpha, crust, thick in ((-1.0, 0.0, 0.0), (1.0, 5.0, 0.0), (np.nan, 0.0, 0.0)):
        args[0][1], args[1][1], args[2][1] = alpha, crust, thick
        got_alpha, _, ok = press(*_tensors(*args))
        assert not bool(ok) and np.isnan(_host(got_alpha)[1])


def test_engine_with_device_press_equals_numpy_engine_but_fitness_ties():
    """press='device': every stage on the device. Within 1e-10 on every step but the
    fitness window (R² at the hinge's ties, above; the strength map does not read R² with
    map.noise_from_r2 off, the default)."""
    a = _pair(3)[0]
    b = TorchScoutCoverage(3, press="device", **KW)
    fit = a.layout["map/fitness"]
    rest = np.r_[0:fit.start, fit.stop:a.obs_size]
    for seed in (3, 30):
        oa, _ = a.reset(seed=seed)
        ob, _ = b.reset(seed=seed)
        rng = np.random.default_rng(seed)
        fin = np.zeros(3, dtype=bool)
        while not fin.all():
            acts = rng.uniform(-1.5, 1.5, (3, 2))
            ra, rb = a.step(acts, ~fin), b.step(acts, ~fin)
            got = _host(rb[0])
            np.testing.assert_allclose(got[:, rest], ra[0][:, rest], rtol=0, atol=1e-10)
            np.testing.assert_allclose(got[:, fit.start:fit.stop], ra[0][:, fit.start:fit.stop],
                                       rtol=0, atol=1e-2)
            _assert_step((ra[0][:, rest], *ra[1:]), (got[:, rest], *rb[1:]), 1e-10)
            fin |= ra[2] | ra[3]
    with pytest.raises(ValueError, match="press must be 'auto', 'host' or 'device'"):
        TorchScoutCoverage(1, press="gpu", **KW)
    assert TorchScoutCoverage(1, **KW).press == "host"  # auto on the CPU


@pytest.mark.parametrize("kwargs", [
    dict(config="configs/ames_lhs1.yaml", overrides={"scouts": [{"budget_m": 3.0}]}),
    dict(overrides={"scouts": [{"budget_m": 5.0}], "observation": {"layout": "shared"}}),
    dict(overrides={"scouts": [{"budget_m": 5.0}],
                    "map": {"noise_from_r2": True, "prior_mean": 1.5}}),
], ids=["ames_lhs1", "shared_layout", "r2_noise_fixed_prior"])
def test_other_configs_equal_numpy_engine(kwargs):
    a = BatchedScoutCoverage(3, max_episode_steps=60, **kwargs)
    b = TorchScoutCoverage(3, max_episode_steps=60, **kwargs)
    _assert_obs(a.reset(seed=1)[0], b.reset(seed=1)[0], 1e-10)
    rng = np.random.default_rng(0)
    fin = np.zeros(3, dtype=bool)
    while not fin.all():
        acts = rng.uniform(-1.5, 1.5, (3, 2))
        ra = a.step(acts, ~fin)
        _assert_step(ra, b.step(acts, ~fin), 1e-10)
        fin |= ra[2] | ra[3]

"""The batched engine: N fields equal N single envs (bit for bit with the single env's maps,
to round-off with BatchedGP's), a field's trajectory independent of its batch, clear errors
on bad input, and the memory estimate and guard."""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lsrc_env.batched import BatchedScoutCoverage
from lsrc_env.errors import TooLargeError, memory_limit_bytes
from lsrc_env.terrain.fields import RegolithField
from lsrc_env.views.gymnasium import ScoutCoverageEnv
from lsrc_env.views.vector import ScoutCoverageVectorEnv

# Short budgets: whole episodes (budget spent) in 10-25 steps.
CONFIGS = {
    "white_sands": dict(overrides={"scouts": [{"gait": "trot_walk", "budget_m": 2.0}]},
                        max_episode_steps=60),
    "ames_lhs1": dict(config="configs/ames_lhs1.yaml",
                      overrides={"scouts": [{"budget_m": 1.5}]}, max_episode_steps=60),
}


def _maps(engine: BatchedScoutCoverage, i: int):
    """Field i's float64 mean and std maps and its float32 layers (a step computes them for
    the windows it reads; ``field_maps`` computes the whole maps)."""
    return engine.field_maps(i)


def _with_gp(kwargs, gp: str) -> dict:
    """``kwargs`` with ``map.gp`` set in its overrides."""
    return {**kwargs, "overrides": {**kwargs.get("overrides", {}), "map": {"gp": gp}}}


def _run_against_singles(kwargs, maps, n=3, seed=21, single_gp="incremental"):
    """Step the engine and n single envs (``map.gp: single_gp``) over whole episodes with
    the same actions; yield per step (engine results, single results, engine, singles)."""
    engine = BatchedScoutCoverage(n, maps=maps, **kwargs)
    singles = [ScoutCoverageEnv(**_with_gp(kwargs, single_gp)) for _ in range(n)]
    obs, _ = engine.reset(seed=seed)
    s_obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    yield (obs, None, None, None), (s_obs, None, None, None), engine, singles
    rng = np.random.default_rng(5)
    finished = np.zeros(n, dtype=bool)
    while not finished.all():
        acts = rng.uniform(-1.0, 1.0, (n, 2))
        acts[1] *= 0.3  # field 1 walks slowly
        obs, rew, term, trunc, infos = engine.step(acts, ~finished)
        rows = [env.step(acts[i]) if not finished[i] else (s_obs[i], 0.0, False, False, {})
                for i, env in enumerate(singles)]
        s_obs = np.stack([r[0] for r in rows])
        single = (s_obs, np.array([r[1] for r in rows]), np.array([r[2] for r in rows]),
                  np.array([r[3] for r in rows]))
        yield (obs, rew, term, trunc), single, engine, singles
        finished |= term | trunc


@pytest.mark.parametrize("name, maps, single_gp", [
    ("white_sands", "batched", "batched"), ("ames_lhs1", "batched", "batched"),
    ("white_sands", "loop", "incremental"), ("ames_lhs1", "loop", "incremental"),
], ids=["white_sands", "ames_lhs1", "white_sands-loop_maps", "ames_lhs1-loop_maps"])
def test_engine_equals_single_envs_bit_for_bit(name, maps, single_gp):
    """The engine (default maps: BatchedGP) equals N single envs with ``map.gp: batched``
    (a BatchedGP of one field) to the bit over whole episodes — observations, rewards,
    terminations, truncations, the float64 maps and the float32 layers; and with
    maps='loop' (one StrengthMapper per field) it equals the default single env
    (``map.gp: incremental``) to the bit: every other stage is the batched one in both."""
    steps = 0
    for (obs, rew, term, trunc), single, engine, singles in _run_against_singles(
            CONFIGS[name], maps, single_gp=single_gp):
        np.testing.assert_array_equal(obs, single[0])
        if rew is not None:
            steps += 1
            np.testing.assert_array_equal(rew, single[1])
            np.testing.assert_array_equal(term, single[2])
            np.testing.assert_array_equal(trunc, single[3])
        for i, env in enumerate(singles):
            mean, std, layers = _maps(engine, i)
            belief = env.core.belief
            np.testing.assert_array_equal(mean, belief.mean_ncm3)
            np.testing.assert_array_equal(std, belief.std_ncm3)
            np.testing.assert_array_equal(layers, belief.padded)
    assert steps >= 8
    assert engine.state.done.all()  # every episode ran to its end (budget spent)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_engine_equals_default_single_envs_to_round_off(name):
    """Against the default single env (``map.gp: incremental``, IncrementalGP pairs) the
    engine's BatchedGP kriging agrees to round-off, not to the bit: terminations and
    truncations are equal, maps and rewards within 1e-10 (measured: 2e-14 over 150 steps
    of the shipped field), observations within 1e-6."""
    for (obs, rew, term, trunc), single, engine, singles in _run_against_singles(
            CONFIGS[name], "batched"):
        np.testing.assert_allclose(obs, single[0], rtol=0, atol=1e-6)
        if rew is not None:
            np.testing.assert_allclose(rew, single[1], rtol=0, atol=1e-10)
            np.testing.assert_array_equal(term, single[2])
            np.testing.assert_array_equal(trunc, single[3])
        for i, env in enumerate(singles):
            mean, std, _ = _maps(engine, i)
            np.testing.assert_allclose(mean, env.core.belief.mean_ncm3, rtol=0, atol=1e-10)
            np.testing.assert_allclose(std, env.core.belief.std_ncm3, rtol=0, atol=1e-10)


def test_vector_env_of_one_is_the_single_env():
    """N = 1: ScoutCoverageVectorEnv(1) is ScoutCoverageEnv with ``map.gp: batched`` to the
    bit, over an episode and the autoreset after it."""
    kwargs = CONFIGS["white_sands"]
    vec = ScoutCoverageVectorEnv(1, **kwargs)
    env = ScoutCoverageEnv(**_with_gp(kwargs, "batched"))
    obs, _ = vec.reset(seed=4)
    np.testing.assert_array_equal(obs[0], env.reset(seed=4)[0])
    ends = 0
    for act in np.random.default_rng(1).uniform(-1, 1, (40, 1, 2)):
        obs, rew, term, trunc, _ = vec.step(act)
        if ends == 0:
            e_obs, e_rew, e_term, e_trunc, _ = env.step(act[0])
            np.testing.assert_array_equal(obs[0], e_obs)
            assert (rew[0], term[0], trunc[0]) == (e_rew, e_term, e_trunc)
        ends += int(term[0] or trunc[0])
    assert ends >= 1


def test_single_env_with_batched_gp_refuses_refits():
    from lsrc_env.config import ConfigError

    with pytest.raises((ConfigError, ValueError), match="fit_every"):
        ScoutCoverageEnv(overrides={"map": {"gp": "batched", "fit_every": 5}})


# ------------------------------------------------------------ batch independence
TARGET_SEED = 1234
KW = CONFIGS["white_sands"]


def _target_trajectory(neighbours: list[int], at: int, kwargs=KW, steps=30):
    """Field ``at`` of a vector env (next-step autoreset) seeded TARGET_SEED among
    neighbours seeded ``neighbours``, each with its own actions; returns the target's
    observations, rewards, ends, maps and info rewards over its first episode."""
    seeds = list(neighbours)
    seeds.insert(at, TARGET_SEED)
    n = len(seeds)
    vec = ScoutCoverageVectorEnv(n, **kwargs, backend="batched")
    obs, _ = vec.reset(seed=seeds)
    target_actions = np.random.default_rng(0).uniform(-1, 1, (steps, 2))
    others = np.random.default_rng(sum(seeds) + 7 * n)
    out = [obs[at].copy()]
    for t in range(steps):
        acts = others.uniform(-1, 1, (n, 2)) * others.choice([0.0, 0.2, 1.0], (n, 1))
        acts[at] = target_actions[t]
        obs, rew, term, trunc, infos = vec.step(acts)
        mean, std, layers = _maps(vec.engine, at)
        out += [obs[at].copy(), rew[at], term[at], trunc[at], infos["reward/info"][at],
                mean.copy(), std.copy(), layers.copy()]
        if term[at] or trunc[at]:
            break
    return out


def _assert_same_trajectory(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


_ALONE = {}


def _alone():
    if "t" not in _ALONE:
        _ALONE["t"] = _target_trajectory([], 0)
    return _ALONE["t"]


@pytest.mark.parametrize("neighbours, at", [
    ([3, 9], 1),
    ([1, 2, 3, 4, 5, 6, 7], 5),
    ([TARGET_SEED + 1] * 7, 0),
], ids=["batch_of_3", "batch_of_8", "batch_of_8_same_neighbours"])
def test_a_fields_trajectory_does_not_depend_on_its_batch(neighbours, at):
    """Field seeded s with its actions: bit-identical observations, rewards, ends, info
    terms, float64 maps and layers alone and in batches of 3 and 8 whose other fields walk,
    stand still, end and autoreset at other times."""
    _assert_same_trajectory(_target_trajectory(neighbours, at), _alone())


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_fields_trajectory_does_not_depend_on_its_batch_hypothesis(data):
    neighbours = data.draw(st.lists(st.integers(0, 2**31), min_size=0, max_size=7))
    at = data.draw(st.integers(0, len(neighbours)))
    _assert_same_trajectory(_target_trajectory(neighbours, at), _alone())


# ------------------------------------------------------------ bad input
def test_bad_actions_raise_clear_errors_naming_what_is_wrong():
    engine = BatchedScoutCoverage(3, **KW)
    with pytest.raises(RuntimeError, match=r"before reset\(\) of field\(s\) \[0, 1, 2\]"):
        engine.step(np.zeros((3, 2)))
    engine.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*got shape \(3, 3\)"):
        engine.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*got shape \(2,\)"):
        engine.step(np.zeros(2))
    bad = np.zeros((3, 2))
    bad[2, 1] = np.nan
    bad[0, 0] = np.inf
    with pytest.raises(ValueError, match=r"finite; field\(s\) \[0, 2\]"):
        engine.step(bad)
    with pytest.raises(TypeError, match="real numbers"):
        engine.step(np.full((3, 2), "0.5"))
    with pytest.raises(TypeError, match="real numbers"):
        engine.step([[0.1, 0.2], [0.3]])
    # Nothing was stepped by the refused calls.
    assert (engine.state.cycle == 0).all()
    vec = ScoutCoverageVectorEnv(2, **KW)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"finite; sub-env\(s\) \[1\]"):
        vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(ValueError, match="maps must be"):
        BatchedScoutCoverage(2, maps="torch")
    with pytest.raises(ValueError, match="backend must be one of"):
        ScoutCoverageVectorEnv(2, backend="gpu")
    with pytest.raises(ValueError, match="observation.route_aware"):
        BatchedScoutCoverage(2, route_aware=True)


def _two_widths(rng: np.random.Generator) -> RegolithField:
    """A uniform field 6 or 8 m wide (drawn): fields of two grids."""
    x = np.arange(0.05, float(rng.choice([6.0, 8.0])), 0.1)
    y = np.arange(0.05, 5.0, 0.1)
    return RegolithField("two_widths", x, y, np.full((y.size, x.size), 2.0))


def test_fields_of_another_grid_are_refused_naming_the_field_and_the_loop_backend():
    engine = BatchedScoutCoverage(6, field_generator=_two_widths, max_episode_steps=5)
    with pytest.raises(ValueError, match=r"field \d's field is \d+ x 50 cells.*backend='loop'"):
        engine.reset(seed=0)


# ------------------------------------------------------------ memory
def _measured_bytes(n: int, kwargs) -> tuple[float, float]:
    """(estimate, tracemalloc peak of building, resetting and stepping the engine)."""
    BatchedScoutCoverage(1, **kwargs).reset(seed=0)  # compile and import outside the trace
    gc.collect()
    tracemalloc.start()
    try:
        engine = BatchedScoutCoverage(n, **kwargs)
        engine.reset(seed=0)
        acts = np.random.default_rng(0).uniform(-1, 1, (n, 2))
        for _ in range(3):
            engine.step(acts)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return engine.estimate_bytes(), float(peak)


@pytest.mark.parametrize("n, kwargs", [
    (2, {}),  # the shipped coverage field, its full budget (n_max = 1602 footsteps)
    (8, KW),
    (64, {"overrides": {"scouts": [{"budget_m": 25.0}]}}),
], ids=["shipped_n2", "short_n8", "budget25_n64"])
def test_memory_estimate_is_within_1_3x_of_measured(n, kwargs):
    estimate, measured = _measured_bytes(n, kwargs)
    assert measured / 1.3 <= estimate <= 1.3 * measured, (estimate, measured)


def test_memory_guard_names_the_limit_and_the_factors(monkeypatch):
    """N = 1,024 on the shipped coverage field with its full budget (1,602 footsteps per
    episode: 20 MiB of exact Cholesky factors per field, 21.5 GiB in all) is refused before
    anything is allocated, naming the limit and the knob; with a 25 m budget (102 footsteps)
    N = 1,024 fits the default 4 GiB limit."""
    with pytest.raises(TooLargeError, match=r"1024 fields \(21 MiB per field, of which the "
                       r"exact maps' two Cholesky factors for n_max = 1602 footsteps.*limit "
                       r"4\.0 GiB.*shorter budget_m"):
        BatchedScoutCoverage(1024)
    engine = BatchedScoutCoverage(1024, overrides={"scouts": [{"budget_m": 25.0}]})
    assert engine.estimate_bytes() < memory_limit_bytes()
    del engine
    monkeypatch.setenv("LSRC_MEMORY_LIMIT_GIB", "0.1")
    with pytest.raises(TooLargeError, match=r"8 sub-envs \(2\d MiB per sub-env.*limit 102 MiB"):
        ScoutCoverageVectorEnv(8)


# ------------------------------------------------------------ no Python loop over fields
def _python_calls_per_step(n: int, steps: int = 6) -> list[int]:
    """Python function calls (sys.setprofile 'call' events) of each engine.step of n fields
    with the same seed and actions (so the fields take the same branches)."""
    import sys

    engine = BatchedScoutCoverage(n, **KW)
    engine.reset(seed=[7] * n)
    acts = np.random.default_rng(2).uniform(-1, 1, (steps, 2))
    calls = [0]

    def count(frame, event, arg):
        if event == "call":
            calls[0] += 1

    counts = []
    for a in acts:
        batch = np.repeat(a[None], n, axis=0)
        calls[0] = 0
        sys.setprofile(count)
        try:
            engine.step(batch)
        finally:
            sys.setprofile(None)
        counts.append(calls[0])
    return counts


def test_the_step_path_has_no_python_loop_over_fields():
    """One engine.step makes as many Python calls for 16 and 64 fields as for one (128 with
    a footstep, 19 without): every stage is one compiled or array call over the fields.
    Past a few dozen fields BatchedGP runs its GEMM in cache-sized blocks of fields, a loop
    over blocks, not fields."""
    _python_calls_per_step(1, steps=2)  # numba's dispatch of the first calls
    one = _python_calls_per_step(1)
    assert _python_calls_per_step(16) == _python_calls_per_step(64) == one
    assert max(one) < 200
    # 256 fields: BatchedGP's GEMM runs in a few more blocks (measured: 137 calls vs 128).
    assert max(np.subtract(_python_calls_per_step(256), one)) <= 20

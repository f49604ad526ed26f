"""The vectorised scout view: step-for-step equal to the single env, Gymnasium's batch
spaces and autoreset conventions, action errors, and the stacked ground lookup."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.env.ground import GroundStack
from lsrc_env.terrain.fields import RegolithField
from lsrc_env.views.gymnasium import ScoutCoverageEnv
from lsrc_env.views.vector import ScoutCoverageVectorEnv
from lsrc_env.views.vector_loop import LoopScoutCoverageVectorEnv
from lsrc_env.views.vector_loop import read_grounds as _read_grounds

# A short budget (1 m: spent after 5-10 random trot steps) and a short time limit, so that
# both kinds of episode end, and autoresets, happen early.
SHORT = {"scouts": [{"gait": "trot_walk", "budget_m": 1.0}]}


@dataclass(frozen=True)
class PatchyField:
    """A textured field with a crust patch whose extent is drawn from the rng (6 or 8 m
    wide), so fields of one batch may lie on different grids (picklable generator)."""

    def __call__(self, rng: np.random.Generator) -> RegolithField:
        width = float(rng.choice([6.0, 8.0]))
        x = np.arange(0.05, width, 0.1)
        y = np.arange(0.05, 5.0, 0.1)
        alpha = np.exp(rng.normal(0.3, 0.6, (y.size, x.size)))
        crust = np.zeros_like(alpha)
        crust[10:20, 10:30] = rng.uniform(2.0, 9.0)
        return RegolithField("patchy", x, y, alpha, crust_strength_ncm2=crust,
                             crust_thickness_cm=np.where(crust > 0, 0.5, 0.0))


def _single_next_step(envs, seed, actions):
    """Reference: independent ScoutCoverageEnv instances under next-step autoreset, stepped
    one by one (sub-env i seeded seed + i)."""
    out = [env.reset(seed=seed + i) for i, env in enumerate(envs)]
    records = [(np.stack([o for o, _ in out]), None, None, None)]
    done = [False] * len(envs)
    for act in actions:
        rows = []
        for i, env in enumerate(envs):
            if done[i]:
                obs, _ = env.reset()
                rows.append((obs, 0.0, False, False))
                done[i] = False
            else:
                obs, reward, terminated, truncated, _ = env.step(act[i])
                rows.append((obs, reward, terminated, truncated))
                done[i] = terminated or truncated
        records.append(tuple(np.array(col) for col in zip(*rows)))
    return records


@pytest.mark.parametrize("kwargs, backend", [
    (dict(overrides=SHORT, max_episode_steps=12), "batched-loop-maps"),
    (dict(config="configs/ames_lhs1.yaml", max_episode_steps=9), "batched-loop-maps"),
    (dict(overrides=SHORT, max_episode_steps=12), "batched"),
    (dict(config="configs/ames_lhs1.yaml", max_episode_steps=9), "batched"),
    (dict(overrides=SHORT, max_episode_steps=12), "loop"),
    (dict(field_generator=PatchyField(), max_episode_steps=10), "loop"),
], ids=["white_sands-loop_maps", "ames_lhs1-loop_maps", "white_sands", "ames_lhs1",
        "white_sands-loop", "patchy_grids-loop"])
def test_vector_env_equals_single_envs_step_for_step(kwargs, backend):
    """Every backend equals N single envs bit for bit: the batched engine equals single envs
    that map through BatchedGP (``map.gp: batched``; against the default IncrementalGP it
    agrees to round-off, ~1e-14: tests/batched/test_engine.py bounds that), the others the
    default single envs."""
    n, steps = 3, 40
    vec = ScoutCoverageVectorEnv(n, **kwargs, backend=backend)
    ground = vec.engine.ground if hasattr(vec, "engine") else vec._ground
    single_kwargs = dict(kwargs)
    if backend == "batched":
        ov = dict(kwargs.get("overrides") or {})
        ov["map"] = {**ov.get("map", {}), "gp": "batched"}
        single_kwargs["overrides"] = ov
    singles = [ScoutCoverageEnv(**single_kwargs) for _ in range(n)]
    actions = np.random.default_rng(7).uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    actions[:, 1] *= 0.05  # sub-env 1 barely walks: truncated, where the others terminate
    expected = _single_next_step(singles, 11, actions)
    obs, _ = vec.reset(seed=11)
    np.testing.assert_array_equal(obs, expected[0][0])
    ends, stacked = 0, set()
    for t, act in enumerate(actions, start=1):
        obs, rewards, terminations, truncations, _ = vec.step(act)
        stacked.update(ground._stacked.tolist())
        e_obs, e_rew, e_term, e_trunc = expected[t]
        np.testing.assert_array_equal(obs, e_obs, err_msg=f"step {t}")
        np.testing.assert_array_equal(rewards, e_rew, err_msg=f"step {t}")
        np.testing.assert_array_equal(terminations, e_term, err_msg=f"step {t}")
        np.testing.assert_array_equal(truncations, e_trunc, err_msg=f"step {t}")
        ends += int(terminations.sum() + truncations.sum())
    assert ends >= n  # every sub-env went through at least one autoreset
    if "overrides" in kwargs:  # both kinds of ending happened
        assert any(r[2].any() for r in expected[1:]) and any(r[3].any() for r in expected[1:])
    # Fields on the first field's grid are read from the stack, the others one by one.
    assert stacked == ({True, False} if "field_generator" in kwargs else {True})


def test_same_step_autoreset_matches_gymnasium_sync_vector_env():
    n = 2
    vec = ScoutCoverageVectorEnv(n, overrides=SHORT, max_episode_steps=12,
                                 autoreset_mode="SameStep")
    sync = gym.vector.SyncVectorEnv(
        [lambda: ScoutCoverageEnv(overrides=SHORT, max_episode_steps=12)] * n,
        autoreset_mode=AutoresetMode.SAME_STEP)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    for a, b in zip(vec.reset(seed=3), sync.reset(seed=3)):
        _assert_same(a, b)
    finals = 0
    for act in np.random.default_rng(2).uniform(-1, 1, (30, n, 2)):
        out_v, out_s = vec.step(act), sync.step(act)
        for a, b in zip(out_v, out_s):
            _assert_same(a, b)
        finals += int(out_v[4].get("_final_obs", np.zeros(n, bool)).sum())
    assert finals >= n


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert a.shape == b.shape
        for x, y in zip(a, b):
            _assert_same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


def test_spaces_are_the_batched_single_spaces_and_infos_are_arrays():
    vec = ScoutCoverageVectorEnv(4, max_episode_steps=20)
    single = ScoutCoverageEnv(max_episode_steps=20)
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert vec.observation_space == batch_space(single.observation_space, 4)
    assert vec.action_space == batch_space(single.action_space, 4)
    assert vec.observation_space.shape == (4, single.observation_space.shape[0])
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, infos = vec.reset(seed=0)
    assert obs in vec.observation_space
    obs, rewards, terms, truncs, infos = vec.step(vec.action_space.sample())
    assert obs in vec.observation_space and obs.dtype == np.float32
    assert rewards.shape == terms.shape == truncs.shape == (4,)
    assert terms.dtype == truncs.dtype == bool
    for key in ("walked_m", "footsteps", "budget_left_m"):
        assert infos[key].shape == (4,) and infos[f"_{key}"].all()
    assert (infos["walked_m"] > 0).all() and infos["footsteps"].dtype.kind == "i"


def test_reset_seeds_sub_env_i_with_seed_plus_i_and_reset_mask_resets_only_those():
    vec = ScoutCoverageVectorEnv(3, max_episode_steps=50)
    obs, _ = vec.reset(seed=[4, 9, 2])
    for i, seed in enumerate((4, 9, 2)):
        np.testing.assert_array_equal(obs[i], ScoutCoverageEnv(max_episode_steps=50)
                                      .reset(seed=seed)[0])
    for _ in range(5):
        obs, *_ = vec.step(np.full((3, 2), 0.7))
    mask = np.array([False, True, False])
    new, infos = vec.reset(seed=[None, 9, None], options={"reset_mask": mask})
    np.testing.assert_array_equal(new[[0, 2]], obs[[0, 2]])
    np.testing.assert_array_equal(new[1], ScoutCoverageEnv(max_episode_steps=50)
                                  .reset(seed=9)[0])
    np.testing.assert_array_equal(infos["_walked_m"], mask)
    assert infos["walked_m"][1] == 0.0


def test_disabled_autoreset_requires_an_explicit_reset():
    vec = ScoutCoverageVectorEnv(2, overrides=SHORT, max_episode_steps=4,
                                 autoreset_mode=AutoresetMode.DISABLED)
    vec.reset(seed=1)
    for _ in range(4):
        *_, truncs, _ = vec.step(np.zeros((2, 2)))
    assert truncs.all()
    with pytest.raises(RuntimeError, match=r"sub-env\(s\) \[0, 1\] ended"):
        vec.step(np.zeros((2, 2)))
    vec.reset(options={"reset_mask": np.array([True, True])})
    vec.step(np.zeros((2, 2)))


def test_bad_actions_and_arguments_raise_clear_errors():
    vec = ScoutCoverageVectorEnv(3, max_episode_steps=10)
    with pytest.raises(RuntimeError, match="before reset"):
        vec.step(np.zeros((3, 2)))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*got shape \(3, 3\)"):
        vec.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*got shape \(2, 2\)"):
        vec.step(np.zeros((2, 2)))
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    bad[2, 1] = np.inf
    with pytest.raises(ValueError, match=r"finite; sub-env\(s\) \[1, 2\]"):
        vec.step(bad)
    with pytest.raises(TypeError, match="numeric"):
        vec.step([["a", "b"]] * 3)
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        ScoutCoverageVectorEnv(0)
    with pytest.raises(TypeError, match="num_envs must be an int"):
        ScoutCoverageVectorEnv(2.0)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        ScoutCoverageVectorEnv(1, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match="list of 3 seeds"):
        vec.reset(seed=[1, 2])


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0, 9.0), st.floats(-1.0, 6.0)), min_size=1,
                max_size=12), st.integers(0, 2**32 - 1))
def test_stacked_ground_lookup_returns_the_fields_own_values(points, seed):
    rng = np.random.default_rng(seed)
    fields = [PatchyField()(rng) for _ in range(2)]
    f0 = fields[0]
    fields.append(RegolithField("plain", f0.x_m, f0.y_m, f0.alpha_ncm3[::-1].copy()))  # no crust
    stack = GroundStack(3)
    for i, f in enumerate(fields):
        stack.load(i, f)

    @dataclass
    class Plan:  # what _read_grounds needs of a StepPlan
        points_xy: np.ndarray

    pts = np.array(points)
    plans = {i: Plan(pts + 0.1 * i) for i in range(3)}

    @dataclass
    class Env:  # the fallback path reads a field whose grid is not the stack's
        core: object

    class Core:
        def __init__(self, field):
            self.field = field

        def read_ground(self, xy):
            return self.field.alpha_at(xy), *self.field.crust_at(xy)

    out = _read_grounds(stack, [Env(Core(f)) for f in fields], plans)
    for i, f in enumerate(fields):
        alpha, strength, thickness = out[i]
        np.testing.assert_array_equal(alpha, f.alpha_at(plans[i].points_xy))
        s, h = f.crust_at(plans[i].points_xy)
        np.testing.assert_array_equal(strength, s)
        np.testing.assert_array_equal(thickness, h)


@pytest.mark.parametrize("scenario", ["white_sands", "ames_lhs1", "ames_chrono", "procedural"])
def test_ground_stack_reads_every_scenario_as_its_field_does(scenario):
    from lsrc_env.scenarios import make_scenario

    field = make_scenario(scenario, np.random.default_rng(1))
    stack = GroundStack(1)
    stack.load(0, field)
    xmin, xmax, ymin, ymax = field.extent
    pts = np.random.default_rng(2).uniform([xmin - 1, ymin - 1], [xmax + 1, ymax + 1],
                                           (500, 2))
    values = stack.read(pts, 0)
    strength, thickness = field.crust_at(pts)
    np.testing.assert_array_equal(values[:, 0], field.alpha_at(pts))
    np.testing.assert_array_equal(values[:, 1], strength)
    np.testing.assert_array_equal(values[:, 2], thickness)
    # Reading a step's few points at a time gives the same floats.
    few = np.concatenate([stack.read(pts[j:j + 3], 0) for j in range(0, len(pts), 3)])
    np.testing.assert_array_equal(few, values)


def test_the_local_mapper_runs_on_the_loop_and_the_engine_refuses_it():
    # The engine maps exactly: a config asking for the local mapper must not be stepped by
    # it with exact maps (auto picks the per-env loop, whose single envs map locally).
    local = dict(overrides={**SHORT, "map": {"method": "local"}}, max_episode_steps=12)
    vec = ScoutCoverageVectorEnv(2, **local)
    assert isinstance(vec, LoopScoutCoverageVectorEnv)
    vec.reset(seed=0)
    assert type(vec.envs[0].core.episode.mapper.alpha_gp).__name__ == "LocalGP"
    with pytest.raises(ValueError, match="map.method: local"):
        ScoutCoverageVectorEnv(2, **local, backend="batched")


def test_device_and_dtype_belong_to_the_torch_backend():
    with pytest.raises(ValueError, match="device= is the torch engine's"):
        ScoutCoverageVectorEnv(2, overrides=SHORT, device="cpu")
    with pytest.raises(ValueError, match="dtype= is the torch engine's"):
        ScoutCoverageVectorEnv(2, overrides=SHORT, backend="loop", dtype="float32")

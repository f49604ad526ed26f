"""The Gymnasium views: registration, the env checker, determinism, and what each rewards."""

from __future__ import annotations

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from helpers import UniformField

import lsrc_env  # noqa: F401  (registers the ids)
from lsrc_env.env.belief import N_MAP_CHANNELS
from lsrc_env.planning.coverage import inset_region
from lsrc_env.robots import get_rover
from lsrc_env.views.gymnasium import RoverNavEnv, ScoutCoverageEnv

IDS = ("lsrc/ScoutCoverage-v0", "lsrc/RoverNav-v0")
SMALL = {"scenario": {"name": "ames_lhs1"}}


def episode(env, seed: int, action_seed: int, steps: int = 10_000) -> list[tuple]:
    rng = np.random.default_rng(action_seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-1, 1, 2).astype(np.float32))
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return out


def assert_same_episode(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:] == y[1:]


@pytest.mark.parametrize("env_id", IDS)
def test_registered_views_pass_the_gymnasium_env_checker(env_id):
    env = gym.make(env_id, overrides=SMALL, max_episode_steps=30, render_mode="rgb_array")
    check_env(env.unwrapped)
    assert env.unwrapped.spec.id == env_id
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("cls", (ScoutCoverageEnv, RoverNavEnv))
def test_views_are_deterministic_under_reset_seed_and_picklable(cls):
    # An RHex: the wheeled rover is stranded on most of the Ames testbed (its truth's
    # critical strength is 2.3 N/cm³), the episode would end before the truncation tested.
    env = cls(overrides={**SMALL, "rovers": [{"type": "rhex"}]}, max_episode_steps=40)
    clone = pickle.loads(pickle.dumps(env))
    first = episode(env, seed=3, action_seed=1)
    assert len(first) == 41  # truncated at max_episode_steps (neither view ends earlier here)
    assert first[-1][3] and not first[-1][2]
    assert_same_episode(first, episode(clone, seed=3, action_seed=1))
    assert_same_episode(first, episode(env, seed=3, action_seed=1))
    alpha = env.core.episode.field.alpha_ncm3.copy()
    episode(env, seed=4, action_seed=1, steps=1)
    assert not np.allclose(alpha, env.core.episode.field.alpha_ncm3)


def test_spaces_are_flat_boxes_with_the_compact_layout():
    k = 11
    scout = ScoutCoverageEnv(overrides={"observation": {"window_cells": k}})
    rover = RoverNavEnv(overrides={**SMALL, "observation": {"window_cells": k}})
    assert scout.observation_space.shape == (5 + N_MAP_CHANNELS * k * k,)
    assert rover.observation_space.shape == (7 + N_MAP_CHANNELS * k * k,)
    for env in (scout, rover):
        assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        assert env.observation_space.dtype == np.float32
        assert (env.observation_space.low == -1).all() and (env.observation_space.high == 1).all()


def test_config_path_and_time_limit_through_gymnasium_make():
    env = gym.make("lsrc/ScoutCoverage-v0", config="configs/ames_lhs1.yaml",
                   max_episode_steps=12)
    assert env.unwrapped.core.cfg.scenario.name == "ames_lhs1"
    assert env.unwrapped.core.gaits[0].name == "crawl_n_sense"
    env.reset(seed=0)
    for step in range(1, 13):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        assert truncated == (step == 12) and not terminated


# ---------------------------------------------------------------- ScoutCoverage-v0
def test_scout_coverage_has_one_scout_and_only_virtual_rovers():
    env = ScoutCoverageEnv(overrides={"scouts": [{"gait": "trot_walk"}, {"gait": "trot_walk"}]})
    env.reset(seed=0)
    core = env.core
    assert core.agent_names == ["scout_0"] and core.episode.rovers == []
    # The configured rover, virtual.
    assert len(core.episode.routes_xy) == 1 and len(core.belief.risk) == 1
    # White Sands: the virtual rover's goals are the scenario's crust patches.
    np.testing.assert_array_equal(core.episode.routes_xy[0][1:],
                                  core.episode.field.meta["crust_centres_xy"])


def test_scout_coverage_pays_more_for_scouting_the_rover_route():
    """The same walk, footsteps and noise; only its distance from the (virtual) rover's
    route differs: along the route the reward is higher."""
    ov = {"rovers": [{"type": "wheeled", "start_xy": [1.0, 2.0]}],
          "science": {"targets_xy": [[19.0, 2.0]]}, "rewards": {"scout": {"w_route": 2.0}}}

    def total(y_m: float) -> float:
        env = ScoutCoverageEnv(overrides={**ov, "scouts": [{"start_xy": [1.0, y_m]}]},
                               field_generator=UniformField(1.0))
        env.reset(seed=0)
        return sum(env.step(np.array([1.0, 0.0], np.float32))[1] for _ in range(40))

    on_route, far = total(2.0), total(8.0)
    assert on_route > 1.5 * far > 0


def test_scout_coverage_terminates_when_the_budget_is_spent():
    env = ScoutCoverageEnv(overrides={"scouts": [{"budget_m": 3.0}]})
    env.reset(seed=0)
    per_step = env.core.gaits[0].speed_mps * env.core.cfg.limits.dt_s
    steps = 0
    terminated = False
    while not terminated:
        *_, terminated, truncated, info = env.step(np.array([0.0, 1.0], np.float32))
        steps += 1
    assert steps == math.ceil(3.0 / per_step) and not truncated
    assert info["budget_left_m"] == pytest.approx(0.0)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2, np.float32))


# ---------------------------------------------------------------- RoverNav-v0
def test_rover_nav_starts_on_a_scouted_map():
    env = RoverNavEnv(overrides=SMALL)
    obs, info = env.reset(seed=0)
    core = env.core
    assert core.agent_names == ["scout_0", "rover_0"] and core.episode.cycle == 0
    assert core.episode.mapper.n_measurements > 80 and core.episode.t_s > 0
    region = inset_region(core.extent)
    inside = ((core.episode.grid.xy[:, 0] > region[0]) & (core.episode.grid.xy[:, 0] < region[1])
              & (core.episode.grid.xy[:, 1] > region[2]) & (core.episode.grid.xy[:, 1] < region[3]))
    prior_std = math.sqrt(core.cfg.map.signal_var)
    # Lanes ~1.2 m apart with the paper's 0.5 m length scale: tight on the lanes, looser
    # between them, everywhere below the prior.
    assert core.episode.mapper.std_map().ravel()[inside].mean() < 0.5 * prior_std
    assert core.episode.mapper.std_map().ravel()[inside].max() < 0.8 * prior_std
    _, std_at_steps = core.episode.mapper.alpha_gp.predict(core.episode.mapper.measurements[:, :2])
    assert std_at_steps.max() < 0.3 * prior_std
    assert info["path_length_m"] == 0.0 and env.observation_space.contains(obs)


def test_rover_nav_scouted_map_warns_of_soft_ground_that_then_traps_the_rover():
    """Closed loop: the scout's measurements make the rover's own risk channel read the soft
    ground as dangerous, and the true soft ground does immobilise it."""
    crit = get_rover("wheeled").critical_alpha_ncm3
    ov = {"rovers": [{"type": "wheeled", "start_xy": [2.0, 5.0]}],
          "science": {"targets_xy": [[18.0, 5.0]]}, "map": {"prior_mean": "running"}}
    survey = {"survey_region": [0.25, 6.0, 2.0, 8.0], "survey_lane_spacing_m": 0.5}
    firm = RoverNavEnv(overrides=ov, field_generator=UniformField(3.0), **survey)
    k2 = firm.core.window**2
    # P(stuck) around the rover: low. Its largest cell is 0.02-0.10 over seeds 0-7 with the
    # counter-based sensor noise, so the bound is 0.15.
    assert firm.reset(seed=0)[0][-k2:].max() < 0.15
    # 0.4 α* of the model (0.093 N/cm³ empty) is below the truth's α* (0.044) too.
    env = RoverNavEnv(overrides=ov, field_generator=UniformField(0.4 * crit), **survey)
    obs, _ = env.reset(seed=0)
    # Every cell in view is above the obstacle threshold. (With the paper's noise variance,
    # 0.2 (N/cm³)², the map cannot tell 0.04 from α* = 0.09 more sharply than P ≈ 0.55.)
    assert obs[-k2:].min() > env.core.cfg.risk.threshold
    for _ in range(60):
        *_, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and info["stuck"]


def test_rover_nav_reaches_its_goals_on_firm_ground():
    ov = {"rovers": [{"type": "wheeled", "start_xy": [2.0, 5.0]}],
          "science": {"targets_xy": [[6.0, 5.0], [6.0, 8.0]]}}
    env = RoverNavEnv(overrides=ov, field_generator=UniformField(3.0))
    obs, _ = env.reset(seed=0)
    diag = math.hypot(20.0, 10.0)
    total = 0.0
    for _ in range(200):
        goal_vec = obs[4:6] * diag  # goal vector from the observation
        cmd = goal_vec / max(np.linalg.norm(goal_vec), 1e-9)
        obs, reward, terminated, truncated, info = env.step(cmd.astype(np.float32))
        total += reward
        if terminated or truncated:
            break
    assert terminated and not info["stuck"] and info["goals_reached"] == 2
    assert total > 2 * env.core.cfg.rewards.rover.w_science


def test_make_vec_builds_the_batch_scout_env():
    """gym.make_vec(..., vectorization_mode="vector_entry_point") is lsrc_env.views.vector's batch
    env, and it steps like the class built directly."""
    from lsrc_env.views.vector import ScoutCoverageVectorEnv

    made = gym.make_vec("lsrc/ScoutCoverage-v0", num_envs=2,
                        vectorization_mode="vector_entry_point")
    direct = ScoutCoverageVectorEnv(2)
    assert isinstance(made, ScoutCoverageVectorEnv)
    actions = np.random.default_rng(0).uniform(-1, 1, (5, 2, 2)).astype(np.float32)
    a, _ = made.reset(seed=3)
    b, _ = direct.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    for act in actions:
        a, ra, *_ = made.step(act)
        b, rb, *_ = direct.step(act)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(ra, rb)

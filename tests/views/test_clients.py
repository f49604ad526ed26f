"""Other clients of the environment: the shared observation layout, SuperSuit, TorchRL and
RLlib.

The per-role layout (the default) is compared with an episode recorded before the shared
layout existed (``tests/fixtures/per_role_episode.npz``; re-record it with
``python tests/views/test_clients.py --record`` only when the observations change on purpose).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import record_episode

from lsrc_env import scout_rover_v0
from lsrc_env.config import ConfigError
from lsrc_env.env.observer import Observer

FIXTURES = Path(__file__).parents[1] / "fixtures"
REFERENCE_EPISODE = FIXTURES / "per_role_episode.npz"
#: The recorded episode: Ames LHS-1 (one crawling scout, two RHex rovers), 5 × 5 windows,
#: seed 3, 150 steps of uniform random actions from ``default_rng(0)``; rover_0 is
#: immobilised at step 146.
#: Re-recorded (``python tests/views/test_clients.py --record``) when random rover starts moved
#: onto firm ground (2026-12-23: the same layout, other starts), and when the truth's physics,
#: the sensor's packing factor and the sensor noise's stream (counter-based,
#: lsrc_env.random) changed (2026-12-24: the same layout, other values).
REFERENCE_ENV = dict(config="ames_lhs1", n_rovers=2,
                     overrides={"observation": {"window_cells": 5}})
REFERENCE_STEPS = 150




# ---------------------------------------------------------------- the shared layout
def test_per_role_layout_is_the_recorded_episode():
    """The per-role layout is the layout of e922186 (the fixture re-recorded 2026-12-23 when
    random rover starts moved to firm ground, and 2026-12-24 when the truth and the sensor
    changed; the layout code unchanged): on the machine that
    recorded the fixture the episode matches bit for bit; on another CPU the LAPACK/numba
    kernels round differently and the fitness and std windows move by up to ~3e-4 (measured
    on an AMD EPYC host, 2026-12-23), so the comparison allows 1e-3 on observations and
    state (a moved or re-scaled block changes them by O(0.1-1)) and 1e-6 on rewards (the
    rover rewards read float32 risk windows: 3.7e-9 apart at the end of the episode on an
    AMD EPYC host, 2026-12-24; a wrong reward term is off by O(1e-2)). The default and the
    explicit option are the same episode bit for bit in one process."""
    with np.load(REFERENCE_EPISODE) as ref:
        recorded = {k: ref[k] for k in ref.files}
    episodes = [record_episode(scout_rover_v0.parallel_env(**REFERENCE_ENV, obs_layout=layout),
                               steps=REFERENCE_STEPS)
                for layout in (None, "per_role")]  # the default and the explicit option
    for key in recorded:
        np.testing.assert_array_equal(episodes[0][key], episodes[1][key], err_msg=key)
    episode = episodes[0]
    assert sorted(episode) == sorted(recorded)
    for key, value in recorded.items():
        assert episode[key].dtype == value.dtype and episode[key].shape == value.shape, key
        tol = dict(rtol=0, atol=1e-6) if key.startswith("reward/") else dict(rtol=0, atol=1e-3)
        np.testing.assert_allclose(episode[key], value, err_msg=key, **tol)
    # The recording covers an agent's death and a changing map.
    assert len(recorded["reward/rover_0"]) < len(recorded["reward/rover_1"]) == REFERENCE_STEPS
    assert np.ptp(recorded["obs/scout_0"][:, 5:30], axis=0).max() > 0


def _episodes_in_both_layouts(steps: int = 40):
    envs = {lay: scout_rover_v0.parallel_env(**REFERENCE_ENV, obs_layout=lay)
            for lay in ("per_role", "shared")}
    return envs, {lay: record_episode(env, steps=steps) for lay, env in envs.items()}


def test_shared_layout_is_one_space_and_one_meaning_for_every_agent():
    envs, episodes = _episodes_in_both_layouts()
    per_role, shared = envs["per_role"], envs["shared"]
    agents = shared.possible_agents
    k = 5
    layout = shared.observation_layout(agents[0])
    assert layout.names[:10] == ["is_scout", "is_rover", "x", "y", "vx", "vy", "budget_left",
                                 "goal_dx", "goal_dy", "goals_left"]
    for a in agents:
        assert shared.observation_layout(a) == layout
        assert shared.observation_space(a).shape == (10 + 4 * k * k,) == (layout.size,)
    # Every observation of the episode lies in its space; state unchanged by the layout.
    ep_shared, ep_role = episodes["shared"], episodes["per_role"]
    for a in agents:
        space = shared.observation_space(a)
        assert all(space.contains(o) for o in ep_shared[f"obs/{a}"])
        np.testing.assert_array_equal(ep_shared[f"reward/{a}"], ep_role[f"reward/{a}"])
    assert shared.state_space.contains(ep_shared["state"])
    np.testing.assert_array_equal(ep_shared["state"], ep_role["state"])
    # Each named block holds what the per-role block of that name holds; the blocks a role
    # lacks are 0; the role flag is one-hot.
    for a in agents:
        scout = a.startswith("scout")
        own = per_role.observation_layout(a)
        for o_shared, o_role in zip(ep_shared[f"obs/{a}"], ep_role[f"obs/{a}"]):
            s, r = layout.split(o_shared), own.split(o_role)
            assert (s["is_scout"], s["is_rover"]) == ((1.0, 0.0) if scout else (0.0, 1.0))
            for name in layout.names[2:]:
                if name in r:
                    np.testing.assert_array_equal(s[name], r[name], err_msg=f"{a} {name}")
                else:
                    assert s[name] == 0.0, (a, name)
    # Not vacuous: the scout's budget and a rover's goal vector move during the episode.
    budget = ep_shared["obs/scout_0"][:, layout["budget_left"]]
    goal = ep_shared["obs/rover_0"][:, layout["goal_dx"]]
    assert budget[-1] < budget[0] and np.ptp(goal) > 0


def test_shared_layout_passes_the_pettingzoo_parallel_api_test():
    from pettingzoo.test import parallel_api_test

    parallel_api_test(scout_rover_v0.parallel_env("ames_lhs1", obs_layout="shared",
                                                  max_cycles=30), num_cycles=30)


def test_unknown_layout_is_named():
    with pytest.raises(ConfigError, match=r"observation\.layout: .*'per_role' or 'shared'"):
        scout_rover_v0.parallel_env("ames_lhs1", obs_layout="padded")
    with pytest.raises(ValueError, match=r"observation layout must be one of"):
        Observer(5, [0.1], [0.5], [0], layout="padded")


def test_render_takes_its_own_mode_and_refuses_another():
    env = scout_rover_v0.parallel_env("ames_lhs1", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    np.testing.assert_array_equal(env.render("rgb_array"), frame)
    np.testing.assert_array_equal(env.render(None), frame)
    with pytest.raises(ValueError, match=r"render\(mode='human'\) differs from this env's "
                                         r"render_mode 'rgb_array'"):
        env.render("human")


# ---------------------------------------------------------------- SuperSuit
#: The clients' episode: the reference env with rover_1 set down on the softest Ames cell
#: (0.02 N/cm³ at (2.875, 1.625) m), so that it is immobilised within the 30 steps.
CLIENT_ENV = dict(config="ames_lhs1", obs_layout="shared", max_cycles=30, overrides={
    "observation": {"window_cells": 5},
    "rovers": [{"type": "rhex", "payload_kg": 40.0, "start_xy": [0.5, 0.5]},
               {"type": "rhex", "payload_kg": 40.0, "start_xy": [2.875, 1.625]}]})
SHARED_SIZE = 10 + 4 * 5 * 5


def _random_actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-1, 1, (n, 2)).astype(np.float32)


def test_supersuit_vector_env_keeps_dead_agents_and_resets_at_the_episode_end():
    import supersuit as ss

    from lsrc_env.training.clients import black_death

    venv = ss.pettingzoo_env_to_vec_env_v1(black_death(scout_rover_v0.parallel_env(
        **CLIENT_ENV)))
    ref = scout_rover_v0.parallel_env(**CLIENT_ENV)  # the same episode without wrappers
    agents = ref.possible_agents
    assert venv.num_envs == len(agents) == 3
    assert venv.observation_space == ref.observation_space("rover_0")
    obs, _ = venv.reset(seed=3)
    ref_obs, _ = ref.reset(seed=3)
    np.testing.assert_array_equal(obs, np.stack([ref_obs[a] for a in agents]))
    rng = np.random.default_rng(0)
    dead_seen = False
    for t in range(1, 31):
        acts = _random_actions(rng, 3)
        live = list(ref.agents)
        ref_obs, ref_rew, ref_term, ref_trunc, _ = ref.step(
            {a: acts[i] for i, a in enumerate(agents) if a in live})
        obs, rew, term, trunc, infos = venv.step(acts)
        assert rew.dtype == np.float32 and np.isfinite(obs).all()
        np.testing.assert_allclose(rew, [ref_rew.get(a, 0.0) for a in agents], rtol=1e-6)
        if t < 30:
            assert not (term.any() or trunc.any())
            for i, a in enumerate(agents):
                if a in ref_obs:
                    np.testing.assert_array_equal(obs[i], ref_obs[a])
                else:  # finished before this step: black death
                    dead_seen = True
                    assert not obs[i].any() and rew[i] == 0.0
    # Step 30 is max_cycles: the live agents are truncated, the finished ones terminated,
    # and the vector env has reset (the first observation of the next episode).
    assert not ref.agents
    finished_early = [a for a in agents if a not in ref_trunc]
    assert dead_seen and finished_early == ["rover_1"]
    assert list(trunc) == [a not in finished_early for a in agents]
    assert list(term) == [a in finished_early for a in agents]
    assert all("terminal_observation" in infos[i] for i, a in enumerate(agents)
               if a not in finished_early)
    nxt, _ = ref.reset()
    np.testing.assert_array_equal(obs, np.stack([nxt[a] for a in agents]))


def test_supersuit_black_death_v3_never_ends_an_episode_here():
    # Why lsrc_env.training.clients.black_death exists: SuperSuit 3.11.0's black_death_v3
    # ends an episode only when every agent is terminated AND truncated. If this test
    # fails, SuperSuit has released the fix and black_death_v3 can be used directly.
    import supersuit as ss

    venv = ss.pettingzoo_env_to_vec_env_v1(ss.black_death_v3(scout_rover_v0.parallel_env(
        **CLIENT_ENV)))
    venv.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        _, _, term, trunc, _ = venv.step(_random_actions(rng, 3))
        assert not (term.any() or trunc.any())
    with pytest.raises(RuntimeError, match="finished episode"):
        venv.step(_random_actions(rng, 3))


def test_supersuit_sb3_ppo_shares_one_policy_over_every_agent():
    import supersuit as ss
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    from lsrc_env.training.clients import black_death

    env = black_death(scout_rover_v0.parallel_env(**CLIENT_ENV))
    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0,
                                 base_class="stable_baselines3")
    venv.venv.reset(seed=0)  # SuperSuit's SB3 wrapper cannot seed: ConcatVecEnv has no seed()
    set_random_seed(0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=96, n_epochs=2, device="cpu",
                policy_kwargs={"net_arch": [32, 32]})
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(384)  # two rollouts of 32 steps x 6 agent slots (2 envs x 3 agents)
    assert venv.num_envs == 6 and model.num_timesteps == 384
    assert model.observation_space.shape == (SHARED_SIZE,)
    after = list(model.policy.parameters())
    assert all(torch.isfinite(p).all() for p in after)
    assert any(not torch.equal(a, b) for a, b in zip(before, after))
    # 64 steps per env copy: two 30-step episodes each, reset by the vector env.
    actions, _ = model.predict(venv.reset(), deterministic=True)
    assert actions.shape == (6, 2) and np.isfinite(actions).all()


# ---------------------------------------------------------------- TorchRL
def _torchrl_env(group_map=None, **kwargs):
    from torchrl.envs import PettingZooWrapper

    return PettingZooWrapper(env=scout_rover_v0.parallel_env(**{**CLIENT_ENV, **kwargs}),
                             use_mask=True, done_on_any=False, seed=3, group_map=group_map)


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")
def test_torchrl_wrapper_groups_by_role_and_rewards_are_the_envs():
    import torch

    env = _torchrl_env(obs_layout="per_role")  # groups from the names: scout_*, rover_*
    assert env.group_map == {"scout": ["scout_0"], "rover": ["rover_0", "rover_1"]}
    torch.manual_seed(0)
    td = env.rollout(35, break_when_any_done=False)  # an episode end (30) and a reset
    assert td["scout", "observation"].shape == (35, 1, 5 + 4 * 25)
    assert td["rover", "observation"].shape == (35, 2, 7 + 4 * 25)
    assert td["rover", "action"].shape == (35, 2, 2)
    assert td["next", "rover", "reward"].shape == (35, 2, 1)
    assert td["rover", "mask"].shape == (35, 2)
    done = td["next", "done"].reshape(-1)
    assert done.nonzero().reshape(-1).tolist() == [29]  # the whole episode, not one agent
    # Replayed in the plain env (TorchRL seeds with reset(seed=3) and then resets again),
    # the actions give the rollout's rewards and observations.
    ref = scout_rover_v0.parallel_env(**{**CLIENT_ENV, "obs_layout": "per_role"})
    ref.reset(seed=3)
    obs, _ = ref.reset()
    groups = env.group_map
    for t in range(30):
        for g, names in groups.items():
            for j, a in enumerate(names):
                if a in ref.agents:
                    assert bool(td[g, "mask"][t, j])
                    np.testing.assert_array_equal(td[g, "observation"][t, j].numpy(), obs[a])
        acts = {a: td[g, "action"][t, j].numpy() for g, names in groups.items()
                for j, a in enumerate(names) if a in ref.agents}
        obs, rew, *_ = ref.step(acts)
        for g, names in groups.items():
            for j, a in enumerate(names):
                if a in rew:
                    assert float(td["next", g, "reward"][t, j, 0]) == pytest.approx(
                        rew[a], rel=1e-6, abs=1e-7)
    assert not ref.agents  # the replay ended where the rollout's episode did


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")
def test_torchrl_one_group_on_the_shared_layout():
    import torch
    from torchrl.envs.libs.pettingzoo import MarlGroupMapType

    env = _torchrl_env(group_map=MarlGroupMapType.ALL_IN_ONE_GROUP)
    assert env.group_map == {"agents": ["scout_0", "rover_0", "rover_1"]}
    torch.manual_seed(0)
    td = env.rollout(10, break_when_any_done=False)
    obs = td["agents", "observation"]
    assert obs.shape == (10, 3, SHARED_SIZE) and torch.isfinite(obs).all()
    assert (obs.abs() <= 1).all()
    layout = scout_rover_v0.parallel_env(**CLIENT_ENV).observation_layout("rover_0")
    role = obs[:, :, layout["is_scout"]].squeeze(-1), obs[:, :, layout["is_rover"]].squeeze(-1)
    assert role[0].tolist() == [[1.0, 0.0, 0.0]] * 10 and role[1].tolist() == [[0.0, 1.0, 1.0]] * 10


# ---------------------------------------------------------------- RLlib
RLLIB_ENV = {"config": "ames_lhs1", "max_cycles": 30, "n_rovers": 2,
             "overrides": {"observation": {"window_cells": 5}}}


@pytest.mark.ray
def test_rllib_wrapper_spaces_rewards_and_render():
    pytest.importorskip("ray.rllib")
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from lsrc_env.training.rllib import RLlibSettings, env_creator, resolved_env_config

    for policies, size in (("per_role", {"scout_0": 105, "rover_0": 107}),
                           ("shared", {"scout_0": SHARED_SIZE, "rover_0": SHARED_SIZE})):
        settings = RLlibSettings(env=RLLIB_ENV, policies=policies)
        env = env_creator(resolved_env_config(settings))
        assert {a: env.observation_space[a].shape[0] for a in size} == size
        ref = scout_rover_v0.parallel_env(**RLLIB_ENV,
                                          obs_layout="shared" if policies == "shared" else None)
        obs, _ = env.reset(seed=3)
        ref_obs, _ = ref.reset(seed=3)
        rng = np.random.default_rng(0)
        for _ in range(30):
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in ref.agents}
            obs, rew, term, trunc, _ = env.step(acts)
            ref_obs, ref_rew, ref_term, ref_trunc, _ = ref.step(acts)
            assert rew == ref_rew and set(obs) == set(ref_obs)
            assert all(np.array_equal(obs[a], ref_obs[a]) for a in obs)
            assert all(env.observation_space[a].contains(o) for a, o in obs.items())
        assert term["__all__"] or trunc["__all__"]  # the episode's end, for RLlib
    # RLlib's render() calls render(self.render_mode), None on the wrapper: the env's own
    # mode renders (a TypeError before render took a mode).
    frames = ParallelPettingZooEnv(scout_rover_v0.parallel_env(**RLLIB_ENV,
                                                               render_mode="rgb_array"))
    frames.reset(seed=0)
    frame = frames.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3
    np.testing.assert_array_equal(frame, frames.par_env.render())


@pytest.mark.ray
def test_rllib_episode_ends_when_the_last_step_terminates_one_agent_and_truncates_another():
    pytest.importorskip("ray.rllib")
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from lsrc_env.training.rllib_env import RLlibParallelEnv

    # The scout's budget (0.25 m at 0.025 m per step) runs out on step 10 = max_cycles.
    kwargs = dict(config="ames_lhs1", max_cycles=10, overrides={"scouts": [
        {"gait": "crawl_n_sense", "start_xy": [0.25, 0.25], "budget_m": 0.25}]})
    ends = {}
    for wrapper in (ParallelPettingZooEnv, RLlibParallelEnv):
        env = wrapper(scout_rover_v0.parallel_env(**kwargs))
        env.reset(seed=0)
        for _ in range(10):
            _, _, term, trunc, _ = env.step({a: np.array([1.0, 0.0], np.float32)
                                             for a in env.par_env.agents})
        assert not env.par_env.agents
        assert (term["scout_0"], trunc["scout_0"], term["rover_0"], trunc["rover_0"]) == (
            True, False, False, True)
        ends[wrapper.__name__] = term["__all__"], trunc["__all__"]
    # RLlib's own wrapper would go on stepping the finished env; ours ends the episode.
    assert ends == {"ParallelPettingZooEnv": (False, False), "RLlibParallelEnv": (False, True)}


@pytest.mark.ray
def test_rllib_ppo_config_policies_and_runners():
    pytest.importorskip("ray.rllib")
    from lsrc_env.training.rllib import (
        RLlibSettings,
        policy_for_role,
        ppo_config,
        shared_policy,
    )

    assert [policy_for_role(a) for a in ("scout_0", "rover_0", "rover_12")] == [
        "scout", "rover", "rover"]
    with pytest.raises(ValueError, match="'drone_0' is neither scout_<i> nor rover_<i>"):
        policy_for_role("drone_0")
    per_role = ppo_config(RLlibSettings(env=RLLIB_ENV, num_env_runners=3,
                                        train_batch_size=600, minibatch_size=100))
    assert per_role.is_multi_agent and set(per_role.policies) == {"scout", "rover"}
    assert per_role.policy_mapping_fn is policy_for_role
    assert (per_role.num_env_runners, per_role.train_batch_size_per_learner,
            per_role.minibatch_size) == (3, 600, 100)
    assert per_role.env_config["config"]["observation"]["layout"] == "per_role"
    shared = ppo_config(RLlibSettings(env=RLLIB_ENV, policies="shared"))
    assert set(shared.policies) == {"shared"} and shared.policy_mapping_fn is shared_policy
    assert shared.env_config["config"]["observation"]["layout"] == "shared"


@pytest.mark.parametrize("kwargs, message", [
    (dict(policies="mixed"), r"policies must be one of \['per_role', 'shared'\], got 'mixed'"),
    (dict(total_timesteps=0), r"total_timesteps must be an integer >= 1, got 0"),
    (dict(num_env_runners=-1), r"num_env_runners must be an integer >= 0"),
    (dict(minibatch_size=500, train_batch_size=100), r"minibatch_size \(500\) must be at most"),
    (dict(lr=0.0), r"lr must be a number in \(0, 1\], got 0.0"),
    (dict(gamma=float("nan")), r"gamma must be a number in \[0, 1\]"),
    (dict(hiddens=(64, 0)), r"hiddens must be 1 to 6 layer sizes >= 1"),
    (dict(env={"config": "ames_lhs1", "render_mode": "human"}), r"env\['render_mode'\] cannot"),
    (dict(policies="shared", env={"obs_layout": "per_role"}), r"needs the shared observation"),
    (dict(time_limit_s=0.0), r"time_limit_s must be a number in \(0, inf\], got 0.0"),
])
def test_rllib_settings_name_what_is_wrong(kwargs, message):
    from lsrc_env.training.rllib import RLlibSettings

    with pytest.raises(ValueError, match=message):
        RLlibSettings(**kwargs)



def test_train_rllib_goals_and_entropy_reach_the_env_config_and_ppo():
    import argparse

    from lsrc_env.cli.rllib import add_parser, settings_from_args
    from lsrc_env.training.rllib import resolved_env_config

    p = argparse.ArgumentParser()
    add_parser(p.add_subparsers())
    base = ["train-rllib", "--config", "team_procedural", "--max-cycles", "30"]
    args = p.parse_args(base + ["--goals", "allocated", "--entropy-coeff", "0.01"])
    settings = settings_from_args(args)
    assert settings.entropy_coeff == 0.01
    env = resolved_env_config(settings)["config"]
    assert env["science"]["goal_assignment"] == "allocated"
    default = resolved_env_config(settings_from_args(p.parse_args(base)))["config"]
    assert default["science"]["goal_assignment"] == "every"  # the config's
    with pytest.raises(SystemExit):
        p.parse_args(base + ["--goals", "nearest"])


@pytest.mark.ray
def test_train_rllib_gamma_reaches_ppo_and_is_checked(capsys):
    import argparse

    from lsrc_env.cli.rllib import add_parser, settings_from_args
    from lsrc_env.training.rllib import ppo_config

    p = argparse.ArgumentParser()
    add_parser(p.add_subparsers())
    base = ["train-rllib", "--config", "team_patient", "--max-cycles", "30"]
    settings = settings_from_args(p.parse_args(base + ["--gamma", "0.999"]))
    assert settings.gamma == 0.999 and ppo_config(settings).gamma == 0.999
    assert settings_from_args(p.parse_args(base)).gamma == 0.99
    for bad in ("0", "1.5", "nan"):
        with pytest.raises(SystemExit):
            p.parse_args(base + ["--gamma", bad])
        assert "--gamma must be" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.ray
def test_rllib_ppo_learns_checkpoints_and_reloads(ray_local, tmp_path, monkeypatch):
    # ~60 s on 2 shared cores, mostly RLlib's import and build; the default suite's short
    # form is test_rllib_wrapper_spaces_rewards_and_render and the PPO config test.
    from lsrc_env.cli import main as lsrc
    from lsrc_env.training.rllib import (
        RLlibSettings,
        TeamPolicy,
        module_weights,
        ppo_config,
        save_checkpoint,
    )

    settings = RLlibSettings(env=RLLIB_ENV, train_batch_size=150, minibatch_size=75,
                             num_epochs=2, hiddens=(32, 32), seed=0)
    algo = ppo_config(settings).build_algo()
    try:
        before = module_weights(algo)
        steps = 0
        while steps < 300:
            steps = algo.train()["num_env_steps_sampled_lifetime"]
        after = module_weights(algo)
        assert set(after) == {"scout", "rover"}
        for policy, weights in after.items():
            assert all(np.isfinite(w).all() for w in weights.values())
            assert any(not np.array_equal(w, before[policy][k]) for k, w in weights.items())
        ckpt = save_checkpoint(algo, tmp_path / "ckpt", settings.policies)
    finally:
        algo.stop()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no leftovers
    team = TeamPolicy.from_checkpoint(ckpt)
    for policy, module in team.modules.items():
        loaded = module.get_state()
        for k, w in after[policy].items():
            np.testing.assert_array_equal(np.asarray(loaded[k]), w)
    env = scout_rover_v0.parallel_env(**RLLIB_ENV)
    obs, _ = env.reset(seed=0)
    acts = team.act(obs)
    assert all(env.action_space(a).contains(acts[a]) for a in obs)
    env.step(acts)

    # The command line, shared policy, on the same Ray instance (left running).
    out = tmp_path / "run"
    assert lsrc(["train-rllib", "--config", "ames_lhs1", "--max-cycles", "30",
                 "--policies", "shared", "--timesteps", "200", "--batch-size", "100",
                 "--minibatch-size", "50", "--epochs", "1", "--hiddens", "16",
                 "--checkpoint-every", "100", "--out", str(out), "--quiet"]) == 0
    assert ray_local.is_initialized()
    rows = (out / "progress.csv").read_text().splitlines()
    assert rows[0].split(",")[-1] == "return_mean/shared" and len(rows) == 3
    assert [int(r.split(",")[1]) for r in rows[1:]] == [100, 200]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step_100", "step_200"]
    team = TeamPolicy.from_checkpoint(out / "final")
    assert team.policies == "shared" and set(team.modules) == {"shared"}
    assert (out / "learning_curve.png").stat().st_size > 0

    # A time limit ends the run after its first iteration, with the final checkpoint; a
    # relative --out (RLlib itself saves to absolute paths only) gets a step checkpoint.
    monkeypatch.chdir(tmp_path)
    timed = tmp_path / "timed"
    assert lsrc(["train-rllib", "--config", "ames_lhs1", "--max-cycles", "30",
                 "--timesteps", "100000", "--batch-size", "100", "--minibatch-size", "50",
                 "--epochs", "1", "--hiddens", "16", "--time-limit", "0.001",
                 "--checkpoint-every", "50", "--out", "timed", "--quiet"]) == 0
    assert [p.name for p in (timed / "checkpoints").iterdir()] == ["step_100"]
    assert len((timed / "progress.csv").read_text().splitlines()) == 2
    assert TeamPolicy.from_checkpoint("timed/final").policies == "per_role"
    shared_env = scout_rover_v0.parallel_env("ames_lhs1", max_cycles=30, obs_layout="shared")
    obs, _ = shared_env.reset(seed=0)
    assert all(shared_env.action_space(a).contains(x) for a, x in team.act(obs).items())


def test_checkpoint_folder_is_replaced_only_when_complete(tmp_path):
    from lsrc_env.training.rllib import save_checkpoint

    class Algo:
        def __init__(self, fail: bool) -> None:
            self.fail = fail

        def save_to_path(self, path: str) -> None:
            (Path(path) / "state.pkl").write_text("new")
            if self.fail:
                raise OSError("disk full")

    dest = tmp_path / "final"
    save_checkpoint(Algo(False), dest, "per_role")
    assert (dest / "state.pkl").read_text() == "new"
    (dest / "state.pkl").write_text("old")
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(Algo(True), dest, "per_role")
    assert (dest / "state.pkl").read_text() == "old"  # the previous checkpoint is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["final"]
    save_checkpoint(Algo(False), dest, "shared")
    assert (dest / "state.pkl").read_text() == "new"
    assert '"shared"' in (dest / "lsrc_policies.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["final"]


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    from lsrc_env.fileio import atomic_write

    episode = record_episode(scout_rover_v0.parallel_env(**REFERENCE_ENV), steps=REFERENCE_STEPS)
    atomic_write(REFERENCE_EPISODE, lambda fh: np.savez_compressed(fh, **episode))
    print(f"wrote {REFERENCE_EPISODE}: {sorted(episode)}")

"""Other clients of the environment: the shared observation layout, SuperSuit, TorchRL and
RLlib.

The per-role layout (the default) is compared with an episode recorded before the shared
layout existed (``tests/fixtures/per_role_episode.npz``; re-record it with
``python tests/test_clients.py --record`` only when the observations change on purpose).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from lsrc_env import scout_rover_v0
from lsrc_env.config import ConfigError
from lsrc_env.env.observer import Observer

FIXTURES = Path(__file__).parent / "fixtures"
REFERENCE_EPISODE = FIXTURES / "per_role_episode.npz"
#: The recorded episode: Ames LHS-1 (one crawling scout, two RHex rovers), 5 × 5 windows,
#: seed 3, 60 steps of uniform random actions from ``default_rng(0)``; rover_1 is
#: immobilised at step 20.
REFERENCE_ENV = dict(config="ames_lhs1", n_rovers=2,
                     overrides={"observation": {"window_cells": 5}})


def record_episode(env, seed: int = 3, steps: int = 60) -> dict[str, np.ndarray]:
    """Every agent's observations (T_a + 1, n_a) and rewards (T_a,), and the final state,
    of ``steps`` steps of seeded uniform random actions."""
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=seed)
    observations = {a: [o] for a, o in obs.items()}
    rewards: dict[str, list[float]] = {a: [] for a in obs}
    for _ in range(steps):
        if not env.agents:
            break
        obs, rew, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        for a in obs:
            observations[a].append(obs[a])
            rewards[a].append(rew[a])
    return {**{f"obs/{a}": np.array(v) for a, v in observations.items()},
            **{f"reward/{a}": np.array(v) for a, v in rewards.items()},
            "state": env.state()}


# ---------------------------------------------------------------- the shared layout
def test_per_role_layout_is_the_recorded_episode_bit_for_bit():
    with np.load(REFERENCE_EPISODE) as ref:
        recorded = {k: ref[k] for k in ref.files}
    for layout in (None, "per_role"):  # the default and the explicit option
        episode = record_episode(scout_rover_v0.parallel_env(**REFERENCE_ENV,
                                                             obs_layout=layout))
        assert sorted(episode) == sorted(recorded)
        for key, value in recorded.items():
            assert episode[key].dtype == value.dtype, key
            np.testing.assert_array_equal(episode[key], value, err_msg=key)
    # The recording covers an agent's death and a changing map.
    assert len(recorded["reward/rover_1"]) < len(recorded["reward/rover_0"]) == 60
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


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    from lsrc_env.fileio import atomic_write

    episode = record_episode(scout_rover_v0.parallel_env(**REFERENCE_ENV))
    atomic_write(REFERENCE_EPISODE, lambda fh: np.savez_compressed(fh, **episode))
    print(f"wrote {REFERENCE_EPISODE}: {sorted(episode)}")

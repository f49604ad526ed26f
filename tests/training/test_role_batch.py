"""Cooperative training on the team batch: ``ScoutRoleBatchVecEnv`` gives SB3 what
``ScoutRoleVecEnv``'s copies give, bit for bit, and ``train.py`` builds it by default."""

from functools import partial

import numpy as np
import pytest

from lsrc_env.config import ConfigError
from lsrc_env.training.adapter import ScoutRoleBatchVecEnv, ScoutRoleVecEnv
from lsrc_env.training.config import train_config_from_dict
from lsrc_env.training.envs import make_train_vec_env
from lsrc_env.training.imitation import collect_expert
from lsrc_env.training.seeds import Split, episode_seed
from lsrc_env.views.pettingzoo import ScoutRoverParallelEnv

# 10-step scout episodes (2 m at full trot); an RHex the truth strands on soft ground.
SMALL = {"scenario": {"name": "procedural", "resolution_m": 0.25,
                      "procedural": {"width_m": 6.0, "height_m": 6.0}},
         "scouts": [{"gait": "trot_walk", "budget_m": 2.0}],
         "rovers": [{"type": "rhex", "payload_kg": 40.0}],
         "limits": {"max_cycles": 200}}


def assert_same_step(a, b, step):
    for x, y in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(x, y, err_msg=f"step {step}")
    for ia, ib in zip(a[3], b[3]):
        assert ia.keys() == ib.keys(), f"step {step}: {ia.keys() ^ ib.keys()}"
        for key, va in ia.items():
            np.testing.assert_array_equal(va, ib[key], err_msg=f"step {step}: info {key}")


@pytest.mark.parametrize("maps, rover_agent", [("per_field", "closed_loop"),
                                               ("batched", "closed_loop"),
                                               ("per_field", "waiting")])
def test_the_batch_gives_the_copies_episodes_bit_for_bit(maps, rover_agent):
    kw = dict(rover_planner="grid", rover_agent=rover_agent, w_team=1.0, rover_wait_steps=3,
              run_seed=4)
    # Batched maps are the copies' episodes with BatchedGP's arithmetic (map.gp: batched).
    copy_cfg = SMALL if maps == "per_field" else {**SMALL, "map": {"gp": "batched"}}
    copies = ScoutRoleVecEnv([partial(ScoutRoverParallelEnv, overrides=copy_cfg)] * 3, **kw)
    batch = ScoutRoleBatchVecEnv(None, 3, maps=maps, overrides=SMALL, **kw)
    assert batch.batch.maps == maps
    np.testing.assert_array_equal(copies.reset(), batch.reset())
    assert batch.reset_infos == copies.reset_infos
    rng = np.random.default_rng(1)
    ends, goals = 0, 0
    for k in range(90):
        act = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        ra, rb = copies.step(act), batch.step(act)
        assert_same_step(ra, rb, k)
        ends += int(ra[2].sum())
        goals += sum(info.get("rover_reward", 0.0) != 0.0 for info in ra[3])
        assert batch.last_seeds == copies.last_seeds
        assert batch.reset_infos == copies.reset_infos
    # Every field went through several episodes (resets inside the batch), the rovers were
    # paid for something.
    assert ends >= 3 * 5 and goals > 0
    # Field i's current episode is episode k of train stream i of run seed 4.
    assert batch.last_seeds == [episode_seed(Split.TRAIN, 4, i, k - 1)
                                for i, k in enumerate(batch.slot_seeds._episode)]


def test_the_expert_data_of_the_batch_is_the_copies():
    kw = dict(rover_planner="grid", rover_agent="closed_loop", w_team=1.0)
    cfg = {**SMALL, "observation": {"route_aware": True}}  # the route leader reads it
    copies = ScoutRoleVecEnv([partial(ScoutRoverParallelEnv, overrides=cfg)] * 2, **kw)
    batch = ScoutRoleBatchVecEnv(None, 2, maps="per_field", overrides=cfg, **kw)
    got = collect_expert(batch, "route_leader", 60, 0.99, progress=False)
    want = collect_expert(copies, "route_leader", 60, 0.99, progress=False)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
    assert np.abs(got[1]).max() > 0.1  # the expert walked


def _train_cfg(**env):
    return train_config_from_dict({
        "n_envs": 2, "env": {"mode": "cooperative", "config": "procedural", "overrides": SMALL,
                             "budget_m": 2.0, "max_episode_steps": 30, **env},
        "ppo": {"n_steps": 16, "batch_size": 16}}, source="<test>")


def test_train_py_builds_the_batch_by_default_and_copies_on_request():
    venv = make_train_vec_env(_train_cfg()).venv
    assert type(venv) is ScoutRoleBatchVecEnv and venv.batch.maps == "per_field"
    copies = make_train_vec_env(_train_cfg(vectorization="copies")).venv
    assert type(copies) is ScoutRoleVecEnv
    np.testing.assert_array_equal(venv.reset(), copies.reset())
    act = np.full((2, 2), 0.5, dtype=np.float32)
    for k in range(12):
        assert_same_step(copies.step(act), venv.step(act), k)


def test_subprocess_is_refused_for_cooperative_training_by_name():
    with pytest.raises(ConfigError, match="env.vectorization: subprocess is for env.mode: "
                                          "coverage"):
        _train_cfg(vectorization="subprocess")


def test_a_short_ppo_run_trains_on_the_batch():
    from stable_baselines3 import PPO

    venv = make_train_vec_env(_train_cfg())
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, device="cpu",
                seed=0, policy_kwargs={"net_arch": [8]})
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(64)
    assert model.num_timesteps == 64
    assert any(not np.array_equal(b.numpy(), p.detach().numpy())
               for b, p in zip(before, model.policy.parameters()))

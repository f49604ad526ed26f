"""The VMAS-style batch of scout-rover fields (ScoutRoverBatchEnv), its TorchRL env and RLlib's
vector path on it: every field is the parallel env's episode, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from lsrc_env import scout_rover_v0
from lsrc_env.views.team_batch import ScoutRoverBatchEnv

# Two RHex rovers on the Ames field: 30-step episodes, a rover can be immobilised or reach its
# goals before the end (an agent that finishes while its field goes on).
ENV = dict(config="ames_lhs1", max_cycles=30, overrides={
    "observation": {"window_cells": 5},
    "rovers": [{"type": "rhex", "payload_kg": 40.0, "start_xy": [0.5, 0.5]},
               {"type": "rhex", "payload_kg": 40.0, "start_xy": [2.875, 1.625]}]})


def _actions(rng, agents, n):
    # Beyond the unit disc and out of the field at times: clipped as the single env clips.
    return {a: rng.uniform(-1.5, 1.5, (n, 2)) for a in agents}


def _gp_batched(env):
    return {**env, "overrides": {**env["overrides"], "map": {"gp": "batched"}}}


@pytest.mark.parametrize("maps", ["batched", "per_field"])
def test_each_field_is_the_parallel_env_bit_for_bit_across_autoresets(maps):
    # maps="batched": one BatchedGP update of every field's footsteps a step, the parallel
    # env with map.gp: batched to the bit; per_field: the parallel env as configured.
    n = 3
    batch = ScoutRoverBatchEnv(n, autoreset_mode="next_step", maps=maps, **ENV)
    assert batch.agents == ["scout_0", "rover_0", "rover_1"] and batch.maps == maps
    obs, _ = batch.reset(seed=11)
    assert (batch.shared_maps is not None) == (maps == "batched")
    ref_env = _gp_batched(ENV) if maps == "batched" else ENV
    singles = [scout_rover_v0.parallel_env(**ref_env) for _ in range(n)]
    ref = [s.reset(seed=11 + i)[0] for i, s in enumerate(singles)]
    for i in range(n):
        for a in batch.agents:
            np.testing.assert_array_equal(obs[a][i], ref[i][a])
    rng = np.random.default_rng(0)
    finished_early = resets = 0
    for _ in range(75):  # two and a half episodes per field
        acts = _actions(rng, batch.agents, n)
        was_done = batch.done()
        obs, rew, term, trunc, infos = batch.step(acts)
        for i, env in enumerate(singles):
            if was_done[i]:  # next-step autoreset: the field's next episode, reward 0
                ref_obs, _ = env.reset()
                resets += 1
                for a in batch.agents:
                    np.testing.assert_array_equal(obs[a][i], ref_obs[a])
                    assert rew[a][i] == 0.0 and not term[a][i] and not trunc[a][i]
                assert batch.autoreset[i]
                continue
            live = list(env.agents)
            o, r, te, tr, inf = env.step({a: acts[a][i] for a in live})
            for a in batch.agents:
                assert batch.acted[a][i] == (a in live)
                if a in live:
                    np.testing.assert_array_equal(obs[a][i], o[a])
                    assert rew[a][i] == r[a] and term[a][i] == te[a] and trunc[a][i] == tr[a]
                    assert infos[a]["footsteps" if a.startswith("scout") else "stuck"][i] == \
                        inf[a]["footsteps" if a.startswith("scout") else "stuck"]
                else:  # finished earlier in a field that goes on: reward 0, flag kept
                    assert rew[a][i] == 0.0 and (term[a][i] or trunc[a][i])
                    finished_early += 1
            assert batch.done()[i] == (not env.agents)
    assert resets >= 2 * n
    assert finished_early > 0  # the case was exercised
    if maps == "batched":  # the fields mapped through the shared maps
        assert batch.shared_maps.gp._n.tolist() == [
            env.core.episode.mapper.n_measurements for env in batch.envs]
        assert min(batch.shared_maps.gp._n) > 0


def test_maps_batched_is_refused_where_one_batchedgp_cannot_map():
    with pytest.raises(ValueError, match="maps='batched' cannot map map.method: local"):
        ScoutRoverBatchEnv(2, maps="batched", **{**ENV, "overrides": {
            **ENV["overrides"], "map": {"method": "local"}}})
    auto = ScoutRoverBatchEnv(2, **{**ENV, "overrides": {**ENV["overrides"],
                                                         "map": {"fit_every": 5}}})
    assert auto.maps == "per_field"
    with pytest.raises(ValueError, match="maps must be one of"):
        ScoutRoverBatchEnv(2, maps="shared", **ENV)


def test_a_finished_field_waits_for_its_reset_without_autoreset():
    batch = ScoutRoverBatchEnv(2, maps="per_field", **ENV)
    batch.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(30):
        batch.step(_actions(rng, batch.agents, 2))
    assert batch.done().all()
    before = batch.observations()
    obs, rew, term, trunc, _ = batch.step(_actions(rng, batch.agents, 2))
    for a in batch.agents:
        np.testing.assert_array_equal(obs[a], before[a])
        assert (rew[a] == 0).all() and (term[a] | trunc[a]).all()
    # reset_mask resets only field 1 (what TorchRL's "_reset" asks), with its own seed
    batch.reset(seed=[None, 7], options={"reset_mask": np.array([False, True])})
    assert batch.done().tolist() == [True, False]
    ref, _ = scout_rover_v0.parallel_env(**ENV).reset(seed=7)
    for a in batch.agents:
        np.testing.assert_array_equal(batch.observations()[a][1], ref[a])
    first = batch.reset_at(0, seed=3)
    ref, _ = scout_rover_v0.parallel_env(**ENV).reset(seed=3)
    assert all(np.array_equal(first[a], ref[a]) for a in batch.agents)
    assert not batch.done().any()


def _with(**rows):
    """Every agent's zeros of 2 fields, with ``rows`` replacing some (None: left out)."""
    def make(agents):
        acts = {a: np.zeros((2, 2)) for a in agents}
        for k, v in rows.items():
            if v is None:
                acts.pop(k)
            else:
                acts[k] = v
        return acts
    return make


@pytest.mark.parametrize("make, error, message", [
    (lambda agents: "not a dict", TypeError, "must be a dict"),
    (_with(rover_0=None), ValueError, r"no actions for agent\(s\) \['rover_0'\]"),
    (_with(ghost=np.zeros((2, 2))), ValueError, "unknown agent"),
    (_with(scout_0=np.zeros((2, 3))), ValueError,
     r"actions\['scout_0'\] must have shape \(2, 2\).*got shape \(2, 3\)"),
    (_with(rover_1=np.array([[0.0, 0.0], [np.nan, 0.0]])), ValueError,
     r"actions\['rover_1'\] must be finite; field\(s\) \[1\]"),
    (_with(scout_0=np.array([["a", "b"], ["c", "d"]])), TypeError, "real numbers"),
])
def test_bad_actions_name_the_agent_and_field_before_anything_moves(make, error, message):
    batch = ScoutRoverBatchEnv(2, **ENV)
    batch.reset(seed=0)
    cycles = [env.core.episode.cycle for env in batch.envs]
    with pytest.raises(error, match=message):
        batch.step(make(batch.agents))
    assert [env.core.episode.cycle for env in batch.envs] == cycles


def test_construction_and_reset_errors_are_named():
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        ScoutRoverBatchEnv(0, **ENV)
    with pytest.raises(TypeError, match="num_envs must be an int"):
        ScoutRoverBatchEnv(2.0, **ENV)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        ScoutRoverBatchEnv(1, autoreset_mode="same_step", **ENV)
    with pytest.raises(ValueError, match="does not render"):
        ScoutRoverBatchEnv(1, render_mode="rgb_array", **ENV)
    batch = ScoutRoverBatchEnv(2, **ENV)
    with pytest.raises(RuntimeError, match="never reset"):
        batch.step({a: np.zeros((2, 2)) for a in batch.agents})
    with pytest.raises(IndexError, match=r"field index must be an int in \[0, 2\)"):
        batch.reset_at(2)
    with pytest.raises(ValueError, match="seed must be None or an int >= 0"):
        batch.reset(seed=[0, -1])
    with pytest.raises(ValueError, match="list of 2 seeds"):
        batch.reset(seed=[0])
    with pytest.raises(KeyError, match="unknown agent"):
        batch.observation_space("rover_9")


# ---------------------------------------------------------------- TorchRL
def test_torchrl_env_passes_its_spec_check_and_replays_as_the_batch():
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    from lsrc_env.training.torchrl_team import ScoutRoverTorchRLEnv

    env = ScoutRoverTorchRLEnv(3, seed=5, obs_layout="per_role", **ENV)
    assert env.group_map == {"scout": ["scout_0"], "rover": ["rover_0", "rover_1"]}
    check_env_specs(env)
    env.set_seed(5)
    torch.manual_seed(0)
    td = env.rollout(65, break_when_any_done=False)  # partial resets at 30 and 60 per field
    assert td.shape == (3, 65)
    assert td["rover", "observation"].shape == (3, 65, 2, 7 + 4 * 25)
    assert td["next", "scout", "reward"].shape == (3, 65, 1, 1)
    done = td["next", "done"].squeeze(-1)
    assert done.sum(dim=1).tolist() == [2, 2, 2]  # each field ends its episodes itself
    # Field 2 replayed in the plain parallel env from the same seed: same rewards.
    ref = scout_rover_v0.parallel_env(**{**ENV, "obs_layout": "per_role"})
    obs, _ = ref.reset(seed=5 + 2)
    names = {"scout": ["scout_0"], "rover": ["rover_0", "rover_1"]}
    for t in range(30):
        acts = {}
        for g, agents in names.items():
            for j, a in enumerate(agents):
                if a in ref.agents:
                    assert bool(td[g, "mask"][2, t, j])
                    np.testing.assert_array_equal(td[g, "observation"][2, t, j].numpy(),
                                                  obs[a])
                    acts[a] = td[g, "action"][2, t, j].numpy().astype(float)
        obs, rew, *_ = ref.step(acts)
        for g, agents in names.items():
            for j, a in enumerate(agents):
                if a in rew:
                    assert float(td["next", g, "reward"][2, t, j, 0]) == pytest.approx(
                        rew[a], rel=1e-6, abs=1e-7)
    assert not ref.agents and bool(done[2, 29])


def test_torchrl_one_group_needs_one_observation_size():
    pytest.importorskip("torchrl")
    from lsrc_env.training.torchrl_team import ScoutRoverTorchRLEnv

    with pytest.raises(ValueError, match="mixes observation sizes"):
        ScoutRoverTorchRLEnv(2, group_map="all_in_one", obs_layout="per_role", **ENV)
    with pytest.raises(ValueError, match="group_map must be one of"):
        ScoutRoverTorchRLEnv(2, group_map="by_team", **ENV)
    env = ScoutRoverTorchRLEnv(2, group_map="all_in_one", obs_layout="shared", **ENV)
    td = env.rollout(4)
    assert td["agents", "observation"].shape == (2, 4, 3, 10 + 4 * 25)


# ---------------------------------------------------------------- RLlib
def test_rllib_batched_vector_env_gives_what_rllibs_sync_one_gives():
    pytest.importorskip("ray.rllib")
    from ray.rllib.env.vector.sync_vector_multi_agent_env import SyncVectorMultiAgentEnv

    from lsrc_env.training.rllib import env_creator
    from lsrc_env.training.rllib_vector import BatchedVectorMultiAgentEnv

    # The batch maps every field in one BatchedGP: RLlib's envs with map.gp: batched are the
    # same episodes to the bit.
    n = 2
    ours = BatchedVectorMultiAgentEnv(n, ENV)
    assert ours.batch.maps == "batched"
    theirs = SyncVectorMultiAgentEnv([lambda: env_creator(_gp_batched(ENV))] * n)
    assert ours.single_observation_spaces == theirs.single_observation_spaces
    a_obs, _ = ours.reset(seed=4)
    b_obs, _ = theirs.reset(seed=4)
    rng = np.random.default_rng(2)
    ended = 0
    for _ in range(70):
        for x, y in zip(a_obs, b_obs):
            assert x.keys() == y.keys()
            assert all(np.array_equal(x[k], y[k]) for k in x)
        acts = [{a: rng.uniform(-1, 1, 2) for a in obs} for obs in b_obs]
        a_obs, a_rew, a_term, a_trunc, _ = ours.step(acts)
        b_obs, b_rew, b_term, b_trunc, _ = theirs.step(acts)
        for i in range(n):
            assert dict(a_rew[i]) == dict(b_rew[i])
            assert dict(a_term[i]) == dict(b_term[i]) and dict(a_trunc[i]) == dict(b_trunc[i])
            ended += a_term[i]["__all__"] or a_trunc[i]["__all__"]
    assert ended >= 2 * n
    with pytest.raises(ValueError, match="list of 2 dicts"):
        ours.step([{}])


@pytest.mark.ray
def test_rllib_ppo_on_the_batched_runner_learns_as_on_the_sync_one(ray_local):
    from lsrc_env.training.rllib import RLlibSettings, module_weights, ppo_config

    weights = {}
    for vec in ("sync", "batched"):
        # sync on map.gp: batched, the arithmetic the batch maps every field with
        s = RLlibSettings(env=_gp_batched(ENV) if vec == "sync" else ENV,
                          train_batch_size=150, minibatch_size=75, num_epochs=1,
                          hiddens=(16,), seed=0, num_envs_per_env_runner=3,
                          vectorization=vec)
        algo = ppo_config(s).build_algo()
        try:
            assert algo.train()["num_env_steps_sampled_lifetime"] >= 150
            weights[vec] = module_weights(algo)
            assert type(algo.env_runner.env).__name__ == (
                "BatchedVectorMultiAgentEnv" if vec == "batched" else "SyncVectorMultiAgentEnv")
        finally:
            algo.stop()
    for policy, w in weights["sync"].items():
        for k, v in w.items():
            np.testing.assert_array_equal(weights["batched"][policy][k], v)


@pytest.mark.parametrize("truth", ["terramechanics", "risk_model"])
def test_every_fields_rovers_of_a_slot_step_in_one_call(truth, monkeypatch):
    # The team (two scouts; a wheeled rover and an RHex on White Sands' crusts): with the
    # terramechanics truth each rover slot's vehicles step once a step for all fields
    # (advance_many), and every field is still the parallel env to the bit.
    from lsrc_env.terramechanics.vehicles import RHexVehicle, WheeledVehicle

    env = dict(config="team", max_cycles=40, overrides={"truth": {"model": truth}})
    n = 3
    batch = ScoutRoverBatchEnv(n, maps="per_field", **env)
    assert batch._rover_slots_batched == (truth == "terramechanics")
    calls = []
    for cls in (WheeledVehicle, RHexVehicle):
        def spy(self, states, *args, _orig=cls.advance_many):
            calls.append(states.shape[0])
            return _orig(self, states, *args)
        monkeypatch.setattr(cls, "advance_many", spy)
    singles = [scout_rover_v0.parallel_env(**env) for _ in range(n)]
    obs, _ = batch.reset(seed=5)
    for i, s in enumerate(singles):
        s.reset(seed=5 + i)
    rng = np.random.default_rng(2)
    steps = 0
    for _ in range(40):
        if batch.done().all():
            break
        acts = _actions(rng, batch.agents, n)
        calls.clear()
        obs, rew, term, trunc, infos = batch.step(acts)
        moving = 0
        for i, s in enumerate(singles):
            if not s.agents:
                continue
            live = list(s.agents)
            moving += sum(a.startswith("rover") for a in live)
            o, r, te, tr, inf = s.step({a: acts[a][i] for a in live})
            for a in live:
                np.testing.assert_array_equal(obs[a][i], o[a])
                assert rew[a][i] == r[a] and term[a][i] == te[a]
                if a.startswith("rover"):
                    assert infos[a]["slip"][i] == inf[a]["slip"] or np.isnan(inf[a]["slip"])
        if truth == "terramechanics":  # one call per slot, every moving rover in one
            assert len(calls) <= 2 and sum(calls) == moving
        else:
            assert calls == []
        steps += 1
    assert steps >= 30
    moved = [env.core.episode.rovers[0].path_length_m for env in batch.envs]
    assert min(moved) > 0  # the rovers drove

"""The batched training VecEnv: the subprocess path's episodes, SB3's conventions, train.py."""

from functools import partial
from pathlib import Path

import numpy as np
import pytest

from lsrc_env.config import ConfigError
from lsrc_env.training.batched_vec import BatchedCoverageVecEnv
from lsrc_env.training.config import env_config, load_train_config, train_config_from_dict
from lsrc_env.training.envs import make_coverage_env, make_train_vec_env
from lsrc_env.training.policies import load_model
from lsrc_env.training.seeds import Split, episode_seed, split_of

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "train_scout.yaml"


def short_config(gp: str, **changes):
    """The smoke training config with episodes of ~10-14 steps: a 2 m budget ends some by
    termination, 12 steps truncate the others."""
    cfg = load_train_config(CONFIG).with_smoke()
    data = cfg.model_dump()
    data["env"].update(budget_m=2.0, max_episode_steps=12, overrides={"map": {"gp": gp}})
    return train_config_from_dict({**data, "n_envs": 3, **changes})


def dummy_reference(cfg):
    """The subprocess path's envs (SplitSeeds over ScoutCoverageEnv), in this process."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    ecfg = env_config(cfg)
    return DummyVecEnv([partial(make_coverage_env, ecfg, Split.TRAIN, cfg.seed, i)
                        for i in range(cfg.n_envs)])


def run_both(cfg, steps: int, seed: int | None):
    ref, bat = dummy_reference(cfg), BatchedCoverageVecEnv(env_config(cfg), cfg.n_envs,
                                                           Split.TRAIN, run_seed=cfg.seed)
    rng = np.random.default_rng(7)
    rows = []
    for venv in (ref, bat):
        if seed is not None:
            venv.seed(seed)
        rows.append([venv.reset(), [], venv.get_attr("last_seed")])
    for _ in range(steps):
        act = rng.uniform(-1.2, 1.2, (cfg.n_envs, 2)).astype(np.float32)
        for row, venv in zip(rows, (ref, bat)):
            venv.step_async(act)
            row[1].append(venv.step_wait() + (venv.get_attr("last_seed"),))
    return rows


@pytest.mark.parametrize("gp", ["batched", "incremental"])
def test_same_episodes_as_the_dummy_vec_env_of_split_seeds(gp):
    """Whole episodes with autoresets: bit for bit with map.gp batched, to 1e-9 with the
    default incremental kriging (the engine's BatchedGP is equal to round-off)."""
    cfg = short_config(gp)
    (obs0_r, steps_r, seeds0_r), (obs0_b, steps_b, seeds0_b) = run_both(cfg, 40, seed=5)
    exact = gp == "batched"
    close = (np.testing.assert_array_equal if exact
             else partial(np.testing.assert_allclose, rtol=0, atol=1e-9))
    close(obs0_b, obs0_r)
    assert seeds0_b == seeds0_r == [episode_seed(Split.TRAIN, 5 + i, i, 0) for i in range(3)]
    terminated = truncated = 0
    for (o_r, r_r, d_r, i_r, s_r), (o_b, r_b, d_b, i_b, s_b) in zip(steps_r, steps_b):
        assert o_b.dtype == o_r.dtype == np.float32 and r_b.dtype == r_r.dtype
        close(o_b, o_r)
        close(r_b, r_r)
        np.testing.assert_array_equal(d_b, d_r)
        assert s_b == s_r
        for a, b in zip(i_r, i_b):
            assert sorted(a) == sorted(b)
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            assert a["footsteps"] == b["footsteps"]
            close(np.float64(b["walked_m"]), np.float64(a["walked_m"]))
            if "terminal_observation" in a:
                close(b["terminal_observation"], a["terminal_observation"])
                terminated += not a["TimeLimit.truncated"]
                truncated += a["TimeLimit.truncated"]
    # The run covered both ends of an episode, and the seeds moved on to later episodes.
    assert terminated > 0 and truncated > 0
    assert all(split_of(s) == Split.TRAIN for s in steps_b[-1][-1])
    assert steps_b[-1][-1] != seeds0_b


def test_without_seed_call_the_streams_are_keyed_by_the_run_seed():
    cfg = short_config("batched", seed=11)
    (obs_r, _, seeds_r), (obs_b, _, seeds_b) = run_both(cfg, 0, seed=None)
    assert seeds_b == seeds_r == [episode_seed(Split.TRAIN, 11, i, 0) for i in range(3)]
    np.testing.assert_array_equal(obs_b, obs_r)


def test_sb3_conventions():
    venv = BatchedCoverageVecEnv(env_config(short_config("batched")), 2, run_seed=0)
    obs = venv.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (2, venv.engine.obs_size)
    assert venv.observation_space.contains(obs[0])
    assert sorted(venv.reset_infos[0]) == sorted(venv.engine.infos())
    assert venv.env_is_wrapped(object) == [False, False]
    with pytest.raises(AttributeError, match="no per-env attribute 'field'"):
        venv.get_attr("field")
    with pytest.raises(RuntimeError, match="without step_async"):
        venv.step_wait()
    obs2, rew, dones, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert obs2 is not venv.engine.observations and rew.dtype == np.float32
    assert dones.dtype == bool and len(infos) == 2 and not dones.any()
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 2), np.nan, dtype=np.float32))


def test_vectorization_key_is_validated_and_unsupported_configs_are_named():
    with pytest.raises(ConfigError, match=r"env.vectorization.*'batched', 'subprocess' or "
                                          r"'copies'"):
        train_config_from_dict({"env": {"vectorization": "threads"}})
    cfg = short_config("batched")
    route = train_config_from_dict({**cfg.model_dump(), "env": {
        **cfg.env.model_dump(), "overrides": {"observation": {"route_aware": True}}}})
    with pytest.raises(ConfigError, match=r"(?s)vectorization: batched cannot.*route_aware"
                                          r".*set env.vectorization: subprocess"):
        make_train_vec_env(route)
    sub = train_config_from_dict({**route.model_dump(), "n_envs": 1, "env": {
        **route.env.model_dump(), "vectorization": "subprocess"}})
    venv = make_train_vec_env(sub)
    try:
        assert type(venv.venv).__name__ == "DummyVecEnv"
    finally:
        venv.close()
    assert type(make_train_vec_env(cfg).venv) is BatchedCoverageVecEnv
    copies = train_config_from_dict({**route.model_dump(), "n_envs": 2, "env": {
        **route.env.model_dump(), "vectorization": "copies"}})
    venv = make_train_vec_env(copies)  # in this process, a config the engine refuses
    try:
        assert type(venv.venv).__name__ == "DummyVecEnv" and venv.num_envs == 2
    finally:
        venv.close()


def test_a_short_ppo_run_of_train_py_on_the_batched_env_saves_a_model_that_loads(tmp_path):
    from test_train import import_train

    train = import_train()
    cfg = short_config("incremental", total_timesteps=300, out_dir=str(tmp_path),
                       policy={"net_arch": [16], "activation": "tanh"},
                       ppo={"n_steps": 50, "batch_size": 50, "n_epochs": 1},
                       eval={"every_steps": 10_000, "episodes": 1},
                       checkpoint={"every_steps": 10_000, "save_replay_buffer": False})
    assert cfg.env.vectorization == "batched"
    final = train.train(cfg, progress=False)
    model = load_model(final)
    assert model.num_timesteps == 300  # 2 rollouts of 50 steps x 3 envs
    act = model.predict(np.zeros(model.observation_space.shape, np.float32))[0]
    assert act.shape == (2,)
    rows = (tmp_path / "monitor_0.monitor.csv").read_text().splitlines()[2:]
    assert len(rows) >= 3 * (100 // 12)  # 100 steps per env, episodes of at most 12


def test_the_subprocess_path_of_train_py_steps_the_same_episodes():
    """make_train_vec_env's SubprocVecEnv (forkserver) and the batched env, seeded as PPO
    seeds them: the same fields, observations and ends (the subprocess path returns float64
    rewards, the batched one float32 as DummyVecEnv)."""
    cfg = short_config("incremental", n_envs=2)
    sub = train_config_from_dict({**cfg.model_dump(), "env": {
        **cfg.env.model_dump(), "vectorization": "subprocess"}})
    venvs = [make_train_vec_env(c) for c in (sub, cfg)]
    try:
        assert type(venvs[0].venv).__name__ == "SubprocVecEnv"
        rng = np.random.default_rng(3)
        obs = []
        for v in venvs:
            v.seed(9)
            obs.append(v.reset())
        np.testing.assert_allclose(obs[1], obs[0], rtol=0, atol=1e-9)
        ends = 0
        for _ in range(30):
            act = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
            (o_s, r_s, d_s, i_s), (o_b, r_b, d_b, i_b) = (v.step(act) for v in venvs)
            np.testing.assert_allclose(o_b, o_s, rtol=0, atol=1e-9)
            np.testing.assert_allclose(r_b, r_s.astype(np.float32), rtol=1e-6, atol=1e-9)
            np.testing.assert_array_equal(d_b, d_s)
            ends += int(d_s.sum())
        assert ends >= 2
        assert venvs[0].get_attr("last_seed") == venvs[1].get_attr("last_seed")
    finally:
        for v in venvs:
            v.close()


def test_train_py_refuses_a_config_the_engine_cannot_step_before_writing(tmp_path, capsys):
    from test_train import import_train

    train = import_train()
    out = tmp_path / "run"
    assert train.main(["--smoke", "--no-progress", "--out", str(out), "--set",
                       "env.overrides={observation: {route_aware: true}}"]) == 2
    err = capsys.readouterr().err
    assert "observation.route_aware" in err and "env.vectorization: subprocess" in err
    assert not out.exists()
    assert train.main(["--smoke", "--set", "env.vectorization=ray"]) == 2
    assert "env.vectorization" in capsys.readouterr().err

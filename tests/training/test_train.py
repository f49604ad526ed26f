"""train.py: config validation, the smoke run (model loads and acts), resume, SAC buffers."""

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from lsrc_env.config import ConfigError
from lsrc_env.training.config import (
    env_config,
    load_train_config,
    train_config_from_dict,
)
from lsrc_env.training.policies import load_model
from lsrc_env.views.gymnasium import ScoutCoverageEnv

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "train_scout.yaml"


def run_train(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "train.py"), "--config", str(CONFIG),
                           "--no-progress", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


def import_train():
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --------------------------------------------------------------------------- config
def test_shipped_config_and_its_smoke_version_validate():
    cfg = load_train_config(CONFIG)
    smoke = cfg.with_smoke()
    assert cfg.algo == "ppo" and cfg.n_envs == 2
    assert smoke.total_timesteps < 5000 < cfg.total_timesteps
    assert smoke.smoke == {}


@pytest.mark.parametrize("data, key, allowed", [
    ({"algoo": "ppo"}, "algoo", "algo, seed, total_timesteps"),
    ({"env": {"rewards": {"w_inf": 1.0}}}, "env.rewards.w_inf", "w_out_of_bounds, w_info"),
    ({"ppo": {"nsteps": 8}}, "ppo.nsteps", "learning_rate, n_steps"),
    ({"env": {"cooperative": {"planner": "grid"}}}, "env.cooperative.planner", "rover_planner"),
])
def test_unknown_key_is_named_with_the_allowed_keys(data, key, allowed):
    with pytest.raises(ConfigError) as err:
        train_config_from_dict(data, source="t.yaml")
    msg = str(err.value)
    assert f"{key}: unknown key" in msg and allowed in msg and "t.yaml" in msg


def test_bad_values_and_bad_smoke_overrides_fail_at_load():
    with pytest.raises(ConfigError, match="n_envs"):
        train_config_from_dict({"n_envs": 0})
    with pytest.raises(ConfigError, match="algo"):
        train_config_from_dict({"algo": "dqn"})
    with pytest.raises(ConfigError, match=r"ppo.batch_size \(4096\) must be at most"):
        train_config_from_dict({"ppo": {"batch_size": 4096, "n_steps": 1024}, "n_envs": 2})
    # A typo in the smoke section is caught when the file is loaded, not at --smoke time.
    with pytest.raises(ConfigError, match=r"(?s)t.yaml \(smoke\).*eval.episods: unknown key"):
        train_config_from_dict({"smoke": {"eval": {"episods": 1}}}, source="t.yaml")


def first_step_reward(w_info: float, w_effort: float, action) -> float:
    cfg = train_config_from_dict({"env": {"rewards": {"w_info": w_info, "w_effort": w_effort}}})
    env = ScoutCoverageEnv(config=env_config(cfg))
    env.reset(seed=1)
    return env.step(np.asarray(action, dtype=np.float32))[1]


def test_reward_weights_budget_and_episode_length_reach_the_env():
    cfg = train_config_from_dict({"env": {"budget_m": 12.5, "max_episode_steps": 77,
                                          "rewards": {"w_route": 5.0}}})
    env = ScoutCoverageEnv(config=env_config(cfg))
    assert env.core.cfg.rewards.scout.w_route == 5.0
    assert env.core.episode.scouts[0].budget_m == 12.5 and env.max_episode_steps == 77
    # The weights act on the reward: effort is w_effort·|a|², information scales with w_info.
    walk = [0.6, 0.8]
    info = first_step_reward(1.0, 0.0, walk)
    assert info > 0
    assert first_step_reward(1.0, 0.5, walk) == pytest.approx(info - 0.5, abs=1e-9)
    assert first_step_reward(2.0, 0.0, walk) == pytest.approx(2.0 * info, rel=1e-12)


# --------------------------------------------------------------------------- smoke + resume
@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("smoke")
    proc = run_train("--smoke", "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def test_smoke_writes_a_model_that_loads_and_acts(smoke_run):
    model = load_model(smoke_run / "final_model.zip")
    smoke = load_train_config(CONFIG).with_smoke()
    assert model.num_timesteps == smoke.total_timesteps
    env = ScoutCoverageEnv(config=env_config(smoke))
    obs, _ = env.reset(seed=0)
    total = 0.0
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(action)
        obs, reward, term, trunc, _ = env.step(action)
        total += reward
        if term or trunc:
            break
    assert np.isfinite(total)
    # Checkpoints at the configured interval, validation rows, TensorBoard, figure.
    steps = sorted(int(p.stem.split("_")[1]) for p in (smoke_run / "checkpoints").glob("*.zip"))
    assert steps == list(range(smoke.checkpoint.every_steps, smoke.total_timesteps + 1,
                               smoke.checkpoint.every_steps))
    with (smoke_run / "eval.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["timesteps"] == "0" and rows[-1]["timesteps"] == str(smoke.total_timesteps)
    assert list(smoke_run.glob("tb/*/events.out.tfevents.*"))
    assert (smoke_run / "learning_curve.png").stat().st_size > 10_000
    assert not list(smoke_run.glob(".*tmp*"))  # the atomic save left no temporary file


def one_env_smoke(out: Path, **changes):
    """The smoke config with one env (in this process), writing to ``out``."""
    cfg = load_train_config(CONFIG).with_smoke()
    return train_config_from_dict({**cfg.model_dump(), "n_envs": 1, "out_dir": str(out),
                                   **changes})


def test_resume_continues_the_step_count(tmp_path):
    train = import_train()
    first = tmp_path / "first"
    cfg = one_env_smoke(first, total_timesteps=512,
                        checkpoint={"every_steps": 256, "save_replay_buffer": False})
    train.train(cfg, progress=False)
    (tmp_path / "resume.yaml").write_text(yaml.safe_dump(cfg.model_dump()))
    ckpt = first / "checkpoints" / "ppo_256_steps.zip"
    # Resume into the same folder (eval.csv continues)...
    assert train.main(["--config", str(tmp_path / "resume.yaml"), "--resume", str(ckpt),
                       "--total-steps", "1024", "--no-progress"]) == 0
    assert load_model(first / "final_model.zip").num_timesteps == 1024
    # ...and into another one, whose TensorBoard logs stay in that folder.
    other = tmp_path / "other"
    assert train.main(["--config", str(tmp_path / "resume.yaml"), "--resume", str(ckpt),
                       "--total-steps", "512", "--out", str(other), "--no-progress"]) == 0
    assert list(other.glob("tb/*/events.out.tfevents.*"))
    with (first / "eval.csv").open() as fh:
        steps = [int(r["timesteps"]) for r in csv.DictReader(fh)]
    # The first run's rows (start, end), then the resumed run's from 256 (not 0) to 1024.
    assert steps == [0, 512, 256, 1024]
    assert (first / "monitor_256.monitor.csv").exists()
    # Only the resumed run passes 768 steps: its checkpoints carry the continued count.
    assert (first / "checkpoints" / "ppo_768_steps.zip").exists()


def test_command_line_errors_exit_2(tmp_path, capsys):
    train = import_train()
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo: ppo\nn_env: 2\n")
    assert train.main(["--config", str(bad)]) == 2
    assert "n_env: unknown key" in capsys.readouterr().err
    assert train.main(["--smoke", "--out", str(tmp_path), "--resume",
                       str(tmp_path / "no.zip")]) == 2
    assert "no such checkpoint" in capsys.readouterr().err
    assert train.main(["--smoke", "--total-steps", "0"]) == 2
    assert "total_timesteps" in capsys.readouterr().err
    assert train.main(["--smoke", "--set", "env.budgett=3"]) == 2
    assert "env.budgett: unknown key" in capsys.readouterr().err
    assert train.main(["--smoke", "--set", "n_envs"]) == 2
    assert "--set takes KEY=VALUE" in capsys.readouterr().err


def test_sac_in_one_process_saves_and_reloads_its_replay_buffer(tmp_path):
    """SAC with n_envs: 1; resume restores the replay buffer of a checkpoint."""
    train = import_train()
    cfg = one_env_smoke(tmp_path, algo="sac", total_timesteps=400,
                        checkpoint={"every_steps": 300, "save_replay_buffer": True},
                        eval={"every_steps": 400, "episodes": 1})
    final = train.train(cfg, progress=False)
    ckpt = tmp_path / "checkpoints" / "sac_300_steps.zip"
    assert train.replay_buffer_path(ckpt).exists()
    assert train.replay_buffer_path(final).exists()
    from lsrc_env.training.envs import make_train_vec_env

    venv = make_train_vec_env(cfg)
    try:
        model = train.load_for_resume(cfg, ckpt, venv)
        # SB3 runs callbacks before storing the step's transition: 299 of 300 are saved.
        assert model.num_timesteps == 300 and model.replay_buffer.size() == 299
    finally:
        venv.close()
    assert load_model(final).num_timesteps == 400

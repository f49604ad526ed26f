"""The training-at-scale recipe (configs/train_scale.yaml): its boustrophedon warm start on
the coverage task (DART noise, whole episodes, discounted returns), its settings, and its
TorchRL path (the env on the torch engine against the numpy engine, the backend)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from lsrc_env.agents.policies import BoustrophedonPolicy
from lsrc_env.config import ConfigError
from lsrc_env.training.config import env_config, load_train_config, train_config_from_dict
from lsrc_env.training.envs import make_coverage_env
from lsrc_env.training.imitation import collect_coverage_expert
from lsrc_env.training.seeds import Split

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "train_scale.yaml"


def small_envs(n=2, budget_m=6.0):
    cfg = load_train_config(CONFIG).with_smoke()
    cfg = train_config_from_dict({**cfg.model_dump(), "env": {**cfg.env.model_dump(),
                                                              "budget_m": budget_m}})
    ecfg = env_config(cfg)
    return [make_coverage_env(ecfg, Split.TRAIN, 0, i) for i in range(n)]


def test_the_recipe_is_at_scale_on_the_batched_engine_from_the_teacher():
    cfg = load_train_config(CONFIG)
    # the scale: at least 50x the 100k PPO steps a seed of the first recipes
    assert cfg.total_timesteps >= 50 * 100_000
    assert cfg.env.mode == "coverage" and cfg.env.vectorization == "batched"
    assert cfg.n_envs >= 32
    assert cfg.pretrain.expert == "boustrophedon" and cfg.pretrain.noise > 0
    smoke = cfg.with_smoke()
    assert smoke.total_timesteps < 10_000 and smoke.pretrain.steps < 1_000


def test_the_expert_records_its_own_commands_over_whole_episodes():
    """Without noise the labels are the boustrophedon's commands on the very observations
    recorded (replayed from a fresh policy on the same episode), the episodes are whole and
    the returns are their discounted sums (γ = 1: the first step's return is the episode's)."""
    envs = small_envs()
    episodes = []
    obs, act, ret = collect_coverage_expert(envs, "boustrophedon", 50, 1.0, progress=False,
                                            episodes=episodes)
    assert len(obs) >= 50 and obs.shape[1] == envs[0].observation_space.shape[0]
    lengths = []
    # replay: env 0's first episode, env 1's first, ... (round robin over the copies)
    replay = small_envs()
    start = 0
    for k, ep in enumerate(episodes):
        env = replay[k % len(replay)]
        o, _ = env.reset()
        core = env.unwrapped.core
        scout = core.scout_names[0]
        policy = BoustrophedonPolicy()
        policy.reset(core.episode_context(scout, env.last_seed))
        t, done = start, False
        while not done:
            np.testing.assert_allclose(o, obs[t], atol=1e-6)
            a = np.asarray(policy.act(o, core.estimated_maps(scout)), dtype=np.float32)
            np.testing.assert_allclose(a, act[t], atol=1e-6)
            o, _, term, trunc, _ = env.step(a)
            done = term or trunc
            t += 1
        assert ret[start] == pytest.approx(ep["return"], abs=1e-4)
        lengths.append(t - start)
        start = t
    assert start == len(obs)  # whole episodes, nothing cut
    assert len(set(lengths)) >= 1 and min(lengths) > 5


def test_dart_noise_moves_the_walk_but_not_the_labels():
    clean = collect_coverage_expert(small_envs(1), "boustrophedon", 30, 0.99, progress=False)
    noisy = collect_coverage_expert(small_envs(1), "boustrophedon", 30, 0.99, progress=False,
                                    noise=0.3, seed=1)
    n = min(len(clean[0]), len(noisy[0]))
    # the noisy walk leaves the clean one (the scout's position is the first two entries) ...
    assert np.abs(clean[0][:n, :2] - noisy[0][:n, :2]).max() > 1e-3
    # ... while each label is still an expert command: the unit disc, not a noisy one
    assert np.hypot(*noisy[1].T).max() <= 1.0 + 1e-6
    assert np.hypot(*clean[1].T).max() <= 1.0 + 1e-6
    # and the clean walk is steered at full speed between its waypoints
    assert np.median(np.hypot(*clean[1].T)) == pytest.approx(1.0, abs=1e-3)


def test_bad_expert_settings_are_named():
    with pytest.raises(ValueError, match="unknown coverage expert 'route_leader'"):
        collect_coverage_expert(small_envs(1), "route_leader", 10, 0.99, progress=False)
    with pytest.raises(ValueError, match="noise must be >= 0"):
        collect_coverage_expert(small_envs(1), "boustrophedon", 10, 0.99, progress=False,
                                noise=-0.1)
    data = yaml.safe_load(CONFIG.read_text())
    data["env"]["mode"] = "cooperative"
    with pytest.raises(ConfigError, match="pretrain.expert 'boustrophedon' needs .*coverage"):
        train_config_from_dict(data)
    data = yaml.safe_load(CONFIG.read_text())
    data["pretrain"]["noise"] = -1
    with pytest.raises(ConfigError, match="pretrain.noise"):
        train_config_from_dict(data)
    # the batched engine takes many fields; one process per env does not
    assert train_config_from_dict({"n_envs": 1024}).n_envs == 1024
    with pytest.raises(ConfigError, match="n_envs 100 with env.vectorization: subprocess"):
        train_config_from_dict({"n_envs": 100, "env": {"vectorization": "subprocess"}})
    with pytest.raises(ConfigError, match="n_envs"):
        train_config_from_dict({"n_envs": 1025})


def test_the_smoke_recipe_starts_from_the_clone(tmp_path):
    """train.py --smoke on the recipe: pretrain.json names the boustrophedon and its own
    episodes; the curve's first row is the warm-started policy at step 0."""
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "--config", str(CONFIG),
                           "--smoke", "--no-progress", "--out", str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads((tmp_path / "pretrain.json").read_text())
    smoke = load_train_config(CONFIG).with_smoke()
    assert report["expert"] == "boustrophedon" and report["steps"] >= smoke.pretrain.steps
    assert report["expert_episodes"] >= 1 and np.isfinite(report["expert_mean_return"])
    rows = (tmp_path / "eval.csv").read_text().splitlines()
    assert rows[1].startswith("0,") and rows[-1].startswith(f"{smoke.total_timesteps},")


# --------------------------------------------------------------------------- the TorchRL path
def test_the_torchrl_env_has_the_batched_vecenvs_episodes():
    """ScoutCoverageTorchRLEnv (torch engine, float64) and BatchedCoverageVecEnv (numpy
    engine) under the same actions: equal rewards, ends and observations over episodes with
    partial resets, every slot drawing the same training-split fields."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    from lsrc_env.training.batched_vec import BatchedCoverageVecEnv
    from lsrc_env.training.torchrl_coverage import ScoutCoverageTorchRLEnv

    cfg = load_train_config(CONFIG).with_smoke()
    ecfg = env_config(cfg)
    n = 3
    tenv = ScoutCoverageTorchRLEnv(n, ecfg, run_seed=4, dtype=torch.float64)
    check_env_specs(tenv)
    tenv = ScoutCoverageTorchRLEnv(n, ecfg, run_seed=4, dtype=torch.float64)
    venv = BatchedCoverageVecEnv(ecfg, n, Split.TRAIN, run_seed=4)
    rng = np.random.default_rng(0)
    td = tenv.reset()
    obs = venv.reset()
    np.testing.assert_allclose(td["observation"].numpy(), obs, atol=1e-6)
    ends = 0
    for _ in range(130):
        a = rng.uniform(-1.2, 1.2, (n, 2)).astype(np.float32)  # beyond the box: clipped
        td["action"] = torch.as_tensor(a)
        stepped, td = tenv.step_and_maybe_reset(td)
        obs, rew, done, infos = venv.step(np.clip(a, -1, 1))
        np.testing.assert_allclose(stepped["next", "reward"][:, 0].numpy(), rew, atol=1e-8)
        np.testing.assert_array_equal(stepped["next", "done"][:, 0].numpy(), done)
        nxt = stepped["next", "observation"].numpy()
        for i in range(n):
            want = infos[i]["terminal_observation"] if done[i] else obs[i]
            np.testing.assert_allclose(nxt[i], want, atol=1e-6)
        np.testing.assert_allclose(td["observation"].numpy(), obs, atol=1e-6)  # reset rows
        ends += int(done.sum())
    assert ends >= 3
    assert tenv.last_seed == venv.last_seed


def test_the_torchrl_backend_runs_the_recipe(tmp_path):
    """train.py --backend torchrl on the recipe's smoke version: the warm start, the curve's
    files and a policy file that acts; a config it cannot run is named (exit 2)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from lsrc_env.training.torchrl_policy import GaussianActor

    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "--backend", "torchrl",
                           "--config", str(CONFIG), "--smoke", "--no-progress", "--out",
                           str(tmp_path / "run")], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = tmp_path / "run"
    smoke = load_train_config(CONFIG).with_smoke()
    assert json.loads((out / "pretrain.json").read_text())["expert"] == "boustrophedon"
    rows = (out / "progress.csv").read_text().splitlines()
    assert rows[0] == "frames,wall_s,frames_per_s,episodes,mean_train_return"
    assert int(rows[-1].split(",")[0]) >= smoke.total_timesteps
    ckpts = sorted((out / "checkpoints").glob("policy_*_steps.pt"))
    assert ckpts and all(c.with_name(c.stem + ".env.yaml").is_file() for c in ckpts)
    assert int(ckpts[0].stem.split("_")[1]) >= smoke.checkpoint.every_steps
    evals = (out / "eval.csv").read_text().splitlines()
    assert evals[1].startswith("0,") and len(evals) >= 3
    saved = torch.load(out / "final_policy.pt")
    actor = GaussianActor(saved["n_obs"], saved["net_arch"], saved["activation"])
    actor.load_state_dict(saved["actor"])
    # the warm start set the log std; PPO moved it at most a little in the smoke steps
    assert abs(float(actor.log_std.detach().mean()) - smoke.pretrain.log_std) < 0.2
    # lsrc evaluate takes the policy file like a MODEL.zip: its env beside it, its mean action
    from lsrc_env.training.policies import load_policy

    policy = load_policy(str(out / "final_policy.pt"))
    assert policy.env_config == env_config(smoke) and policy.rover_plans == "line"
    obs = np.random.default_rng(0).uniform(-1, 1, saved["n_obs"]).astype(np.float32)
    with torch.no_grad():
        want = np.clip(actor(torch.as_tensor(obs))[0].numpy(), -1, 1)
    np.testing.assert_allclose(policy.act(obs, None), want, atol=1e-6)
    ev = subprocess.run([sys.executable, "-m", "lsrc_env.cli", "evaluate", "--policy",
                         str(out / "final_policy.pt"), "boustrophedon", "--episodes", "2",
                         "--budgets", "10", "--out", str(tmp_path / "ev"), "--no-progress"],
                        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert ev.returncode == 0, ev.stderr[-2000:]
    summary = json.loads((tmp_path / "ev" / "summary.json").read_text())
    assert "final_policy" in json.dumps(summary)
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="junk.pt: not a torch file"):
        load_policy(str(tmp_path / "junk.pt"))
    torch.save({"actor": {}}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="other.pt: not a policy file of train.py --backend "
                                         "torchrl .missing n_obs"):
        load_policy(str(tmp_path / "other.pt"))
    bad = subprocess.run([sys.executable, str(ROOT / "train.py"), "--backend", "torchrl",
                          "--config", str(ROOT / "configs" / "train_outcome.yaml"), "--smoke",
                          "--no-progress", "--out", str(tmp_path / "bad")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2
    assert "torchrl backend runs env.mode: coverage" in bad.stderr


def test_seed_margins_are_the_curve_over_the_teacher_on_its_fields(tmp_path):
    from lsrc_env.training.plots import plot_seed_margins, seed_margins

    dirs = []
    for k, (base, rows) in enumerate([(25.0, [(0, 24.5, 5.0), (1000, 31.0, 3.0)]),
                                      (20.0, [(0, 20.5, 4.0), (1000, 27.5, 2.0)])]):
        d = tmp_path / f"s{k}"
        d.mkdir()
        (d / "eval_baselines.json").write_text(json.dumps(
            {"boustrophedon": {"mean_return": base}, "random": {"mean_return": -1.0}}))
        (d / "eval.csv").write_text("timesteps,wall_s,mean_return,std_return,mean_walked_m\n"
                                    + "".join(f"{t},1.0,{m},{s},40.0\n" for t, m, s in rows))
        dirs.append(d)
    t, m, s = seed_margins(dirs[0])
    np.testing.assert_allclose(t, [0, 1000])
    np.testing.assert_allclose(m, [-0.5, 6.0])
    np.testing.assert_allclose(s, [5.0, 3.0])
    np.testing.assert_allclose(seed_margins(dirs[1], "random")[1], [21.5, 28.5])
    fig = plot_seed_margins(dirs, tmp_path / "m.png", labels=["a", "b"])
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    np.testing.assert_allclose(lines["b"].get_ydata(), [0.5, 7.5])
    assert (tmp_path / "m.png").stat().st_size > 5_000
    with pytest.raises(ConfigError, match="no 'greedy_ig' baseline"):
        seed_margins(dirs[0], "greedy_ig")
    (dirs[1] / "eval.csv").write_text("timesteps,mean_return\n0,abc\n")
    with pytest.raises(ConfigError, match="eval.csv: malformed row"):
        seed_margins(dirs[1])
    with pytest.raises(ConfigError, match="no such file"):
        seed_margins(tmp_path)


# --------------------------------------------------------------------------- shipped models
SHIPPED = sorted((ROOT / "models" / "coverage_scale").glob("*.zip"))


def test_the_shipped_scale_scouts_are_the_recipes_and_act_in_their_env():
    """models/coverage_scale: three seeds, each on the card, trained by the shipped recipe
    (only seed and output folder differ), its environment still the one the recipe builds,
    and a policy that loads and acts in the coverage env."""
    from lsrc_env.training.policies import load_policy
    from lsrc_env.views.gymnasium import ScoutCoverageEnv

    assert [p.stem for p in SHIPPED] == ["scale_seed1", "scale_seed2", "scale_seed3"]
    card = (ROOT / "models" / "coverage_scale" / "README.md").read_text(encoding="utf-8")
    recipe = load_train_config(CONFIG)
    for path in SHIPPED:
        assert path.stem in card
        trained = load_train_config(path.with_suffix(".train.yaml"))
        mine = trained.model_dump(exclude={"out_dir"})
        theirs = {**recipe.model_dump(exclude={"out_dir"}), "seed": mine["seed"]}
        assert mine == theirs, path.name
        assert mine["seed"] == int(path.stem.removeprefix("scale_seed"))
        policy = load_policy(str(path))
        assert policy.env_config == env_config(recipe), path.name
        assert policy.rover_plans == "line"  # coverage training: no live plans
        env = ScoutCoverageEnv(config=policy.env_config)
        obs, _ = env.reset(seed=0)
        core = env.unwrapped.core
        scout = core.scout_names[0]
        policy.reset(core.episode_context(scout, 0))
        act = policy.act(obs, core.estimated_maps(scout))
        assert act.shape == (2,) and np.all(np.abs(act) <= 1 + 1e-6)


def test_device_errors_are_named_before_any_work(tmp_path, capsys):
    """--device: an unusable device with the torchrl backend, and any device with the sb3
    backend, exit 2 naming --device; nothing is written."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    out = tmp_path / "run"
    assert train.main(["--backend", "torchrl", "--config", str(CONFIG), "--smoke",
                       "--device", "no_such_device", "--out", str(out)]) == 2
    assert "--device: device must be a torch device" in capsys.readouterr().err
    assert train.main(["--config", str(CONFIG), "--smoke", "--device", "cpu",
                       "--out", str(out)]) == 2
    assert "--device is for --backend torchrl" in capsys.readouterr().err
    assert not out.exists()


def test_the_torchrl_backend_resumes_from_its_checkpoint(tmp_path, capsys):
    """--resume with the torchrl backend: the checkpoint's weights, optimizer and frame
    count, new training fields (streams re-keyed at seed + frames), the run's files
    continued; a file it cannot continue is named (exit 2)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    import importlib.util

    from lsrc_env.training.config import merge_train_overrides
    from lsrc_env.training.seeds import SlotSeeds
    from lsrc_env.training.torchrl_coverage import TorchRLPPO, train_torchrl

    out = tmp_path / "run"
    cfg = merge_train_overrides(load_train_config(CONFIG).with_smoke(), {
        "total_timesteps": 1024, "n_envs": 2, "out_dir": str(out),
        "ppo": {"n_steps": 128, "batch_size": 128}, "pretrain": {"steps": 100, "epochs": 2},
        "checkpoint": {"every_steps": 512}, "eval": {"every_steps": 512}})
    train_torchrl(cfg, progress=False)
    ckpt = out / "checkpoints" / "policy_512_steps.pt"
    saved = torch.load(ckpt, weights_only=True)
    assert saved["frames"] == 512 and saved["optimizer"]["state"]
    trainer = TorchRLPPO(cfg)
    trainer.resume(ckpt)
    assert trainer.frames == 512
    for name, value in trainer.raw.state_dict().items():
        assert torch.equal(value, saved["actor"][name])
    steps = [s["step"] for s in trainer._opt.state_dict()["state"].values()]
    assert steps and all(float(s) == float(saved["optimizer"]["state"][0]["step"])
                         for s in steps)
    fresh = SlotSeeds(Split.TRAIN, cfg.seed + 512, 2).next([0, 1])
    assert trainer.env.last_seed == fresh  # new fields of the train split
    trainer.close()
    # Resume into the same folder (as after a crash past 512 steps) to 1,280 frames.
    before = (out / "eval.csv").read_text().splitlines()
    train_torchrl(merge_train_overrides(cfg, {"total_timesteps": 1280}), progress=False,
                  resume=ckpt)
    evals = (out / "eval.csv").read_text().splitlines()
    assert evals[:len(before)] == before
    at_512 = [r for r in before if r.startswith("512,")][0].split(",")
    again = evals[len(before)].split(",")
    # the resumed run's first row is the checkpoint's own policy on the same fields
    assert again[0] == "512" and again[2:] == at_512[2:]
    frames = [int(r.split(",")[0]) for r in (out / "progress.csv").read_text().splitlines()[1:]]
    assert frames[-3:] == [768, 1024, 1280]
    assert torch.load(out / "final_policy.pt", weights_only=True)["frames"] == 1280

    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    base = ["--backend", "torchrl", "--config", str(CONFIG), "--smoke", "--no-progress",
            "--out", str(tmp_path / "other")]
    assert train.main([*base, "--resume", str(tmp_path / "model.zip")]) == 2
    assert "the torchrl backend continues from its own policy files" in capsys.readouterr().err
    assert train.main([*base, "--resume", str(tmp_path / "none.pt")]) == 2
    assert "no such checkpoint" in capsys.readouterr().err
    assert train.main([*base, "--set", "policy.net_arch=[32]", "--resume", str(ckpt)]) == 2
    assert "its net_arch is [128, 128], the config's [32] (policy.net_arch)" in \
        capsys.readouterr().err
    torch.save({"actor": saved["actor"]}, tmp_path / "old.pt")
    assert train.main([*base, "--resume", str(tmp_path / "old.pt")]) == 2
    assert "not a resumable policy file" in capsys.readouterr().err
    assert not (tmp_path / "other").exists()

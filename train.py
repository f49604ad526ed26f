"""Train a scout policy with stable-baselines3 (PPO or SAC), or the whole team with RLlib.

    python train.py [--config configs/train_scout.yaml] [--smoke] [--resume CHECKPOINT.zip]
                    [--total-steps N] [--out DIR] [--set KEY=VALUE ...] [--no-progress]
    python train.py --backend rllib [lsrc train-rllib's options]

``--backend rllib`` trains every agent of the parallel env with RLlib's multi-agent PPO,
locally or on a Ray cluster; the options after it are those of ``lsrc train-rllib``
(:mod:`lsrc_env.cli.rllib`, :mod:`lsrc_env.training.rllib`). The default backend, ``sb3``,
is what follows.

The config (``configs/train_scout.yaml``, validated: an unknown key is an error naming it)
picks the algorithm, seeds, total steps, network, reward weights (passed into the env
config), vectorised envs and the evaluation and checkpoint schedule. ``env.mode: coverage``
trains on ``lsrc/ScoutCoverage-v0``: ``n_envs`` fields of one batched engine in this process
(``env.vectorization: batched``, the default, ``lsrc_env.training.batched_vec``) or ``n_envs``
env copies in subprocesses (``subprocess``), the same episodes either way; ``cooperative``
trains the scout inside the PettingZoo env with scripted rovers (``lsrc_env.training.adapter``).
Training fields come from the train split of :mod:`lsrc_env.training.seeds`, validation
from the validation split; ``lsrc evaluate`` uses the test split.

Outputs in ``out_dir``: ``config.yaml`` (resolved), ``tb/`` (TensorBoard),
``checkpoints/<algo>_<N>_steps.zip`` (and the SAC replay buffer), ``monitor_<start>.monitor.csv``
(training episodes), ``eval.csv`` + ``eval_baselines.json`` (validation),
``final_model.zip`` (written atomically) with ``final_model.env.yaml`` (the resolved env
config it learned in, which ``lsrc evaluate`` reads) and ``learning_curve.png``.

``--resume PATH`` loads a checkpoint (and its replay buffer for SAC, if saved) and trains
on to ``total_timesteps``, continuing the step count (``reset_num_timesteps=False``); with
``--backend torchrl`` PATH is one of its policy files (``checkpoints/policy_<N>_steps.pt``
or ``final_policy.pt``: the actor, critic and optimizer states and the frame count).
``--smoke`` applies the config's ``smoke`` overrides (a few thousand steps, for tests).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import yaml

from lsrc_env.config import ConfigError, parse_yaml
from lsrc_env.errors import clip_text
from lsrc_env.fileio import atomic_write_text, check_outputs, staged_outputs
from lsrc_env.training.config import (
    TrainConfig,
    drives_after,
    env_config,
    load_train_config,
    merge_train_overrides,
)
from lsrc_env.training.envs import limit_threads
from lsrc_env.training.policies import model_env_path
from lsrc_env.training.seeds import Split, episode_seeds


def replay_buffer_path(model_path: Path) -> Path:
    """Where the replay buffer of a saved model lives (SB3's checkpoint naming for
    ``<algo>_<N>_steps.zip``, ``<stem>_replay_buffer.pkl`` otherwise)."""
    stem = model_path.stem
    if stem.endswith("_steps"):
        algo, rest = stem.split("_", 1)
        return model_path.with_name(f"{algo}_replay_buffer_{rest}.pkl")
    return model_path.with_name(f"{stem}_replay_buffer.pkl")


def build_model(cfg: TrainConfig, venv, tb_dir: Path):
    """A fresh PPO or SAC model for ``cfg`` on ``venv``."""
    import torch
    from stable_baselines3 import PPO, SAC

    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[cfg.policy.activation]
    kwargs = dict(policy="MlpPolicy", env=venv, seed=cfg.seed, device="cpu", verbose=0,
                  tensorboard_log=str(tb_dir),
                  policy_kwargs={"net_arch": list(cfg.policy.net_arch), "activation_fn": act})
    if cfg.algo == "ppo":
        return PPO(**kwargs, **cfg.ppo.model_dump())
    return SAC(**kwargs, **cfg.sac.model_dump())


def load_for_resume(cfg: TrainConfig, path: Path, venv, tb_dir: Path | None = None):
    """A checkpoint of ``cfg.algo`` attached to ``venv``, with its SAC replay buffer;
    TensorBoard logs go to ``tb_dir`` (the checkpoint's own log folder if None)."""
    from stable_baselines3 import PPO, SAC

    extra = {} if tb_dir is None else {"tensorboard_log": str(tb_dir)}
    model = (PPO if cfg.algo == "ppo" else SAC).load(path, env=venv, device="cpu", **extra)
    buf = replay_buffer_path(path)
    if cfg.algo == "sac" and buf.is_file():
        model.load_replay_buffer(buf)
    # New training fields after the resume point, still from the train split.
    venv.seed(cfg.seed + model.num_timesteps)
    return model


def model_outputs(path: Path, replay_buffer: bool) -> list[Path]:
    """What :func:`save_atomic` writes: the model, its env config (``NAME.env.yaml``) and,
    with ``replay_buffer``, the SAC replay buffer."""
    return [path, model_env_path(path), *([replay_buffer_path(path)] if replay_buffer else [])]


def save_atomic(model, path: Path, env_yaml: str, replay_buffer: bool) -> None:
    """Save ``model``, the env config it learned in (``env_yaml``, YAML text) and a SAC
    replay buffer under temporary names, then rename them all together."""
    buffers = replay_buffer and hasattr(model, "replay_buffer")
    with staged_outputs(*model_outputs(path, buffers)) as tmps:
        model.save(tmps[0])
        tmps[1].write_text(env_yaml, encoding="utf-8")
        if buffers:
            model.save_replay_buffer(tmps[2])


def warm_start(cfg: TrainConfig, model, out: Path, progress: bool = True) -> dict:
    """The ``pretrain`` section: collect the expert in a copy of the training env, fit the
    policy to it (:mod:`lsrc_env.training.imitation`); writes ``out/pretrain.json``."""
    import json

    from lsrc_env.training.envs import make_train_vec_env
    from lsrc_env.training.imitation import (
        collect_expert,
        coverage_expert_data,
        pretrain_policy,
        pretrain_report,
    )

    t0 = time.perf_counter()
    pre = cfg.pretrain
    episodes: list[dict] = []
    if cfg.env.mode == "coverage":
        obs, act, ret = coverage_expert_data(cfg, progress, episodes)
    else:
        data_env = make_train_vec_env(cfg).venv  # the ScoutRoleVecEnv under the monitor
        try:
            obs, act, ret = collect_expert(data_env, pre.expert, pre.steps, cfg.ppo.gamma,
                                           progress=progress, episodes=episodes)
        finally:
            data_env.close()
    t1 = time.perf_counter()
    losses = pretrain_policy(model, obs, act, ret, pre.epochs, pre.learning_rate,
                             pre.log_std, seed=cfg.seed, progress=progress)
    report = pretrain_report(pre.expert, obs, ret, episodes, t1 - t0, time.perf_counter() - t1,
                             losses)
    atomic_write_text(out / "pretrain.json", json.dumps(report, indent=2) + "\n")
    return report


def train(cfg: TrainConfig, resume: Path | None = None, progress: bool = True) -> Path:
    """Train (or resume) according to ``cfg``; returns the final model's path."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from lsrc_env.training.callbacks import SeededEval, TqdmProgress
    from lsrc_env.training.envs import coverage_vectorization, make_train_vec_env
    from lsrc_env.training.plots import plot_learning_curve, plot_outcome_curves
    from lsrc_env.views.gymnasium import ScoutCoverageEnv

    t0 = time.perf_counter()
    if resume is not None and not resume.is_file():
        raise FileNotFoundError(2, "no such checkpoint", str(resume))
    if cfg.env.mode == "coverage":
        coverage_vectorization(cfg)  # a config the batched engine refuses fails here
    out = Path(cfg.out_dir)
    final = out / "final_model.zip"
    # Refused now, not after hours of training.
    check_outputs([out / "config.yaml", out / "learning_curve.png",
                   *model_outputs(final, cfg.algo == "sac" and cfg.checkpoint.save_replay_buffer)],
                  [p for p in (resume,) if p is not None])
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.yaml", yaml.safe_dump(cfg.model_dump(), sort_keys=False))
    start = 0
    if resume is not None:
        from stable_baselines3.common.save_util import load_from_zip_file

        start = int(load_from_zip_file(resume, load_data=True)[0]["num_timesteps"])
    venv = make_train_vec_env(cfg, monitor_path=out / f"monitor_{start}")
    try:
        model = (load_for_resume(cfg, resume, venv, out / "tb") if resume is not None
                 else build_model(cfg, venv, out / "tb"))
        if resume is None and cfg.pretrain.expert != "none":
            warm_start(cfg, model, out, progress)
        remaining = cfg.total_timesteps - model.num_timesteps
        callbacks = CallbackList([
            TqdmProgress(cfg.total_timesteps, disable=not progress),
            CheckpointCallback(save_freq=max(cfg.checkpoint.every_steps // cfg.n_envs, 1),
                               save_path=str(out / "checkpoints"), name_prefix=cfg.algo,
                               save_replay_buffer=cfg.checkpoint.save_replay_buffer),
            SeededEval(ScoutCoverageEnv(config=env_config(cfg)),
                       episode_seeds(Split.VALIDATION, cfg.eval.episodes, cfg.seed),
                       cfg.eval.every_steps, out / "eval.csv", out / "eval_baselines.json"),
        ])
        if remaining > 0:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=resume is None,
                        tb_log_name=cfg.algo, progress_bar=False)
        # The environment the model learned in, beside it: `lsrc evaluate` runs on it (and
        # takes its observation settings for another --config).
        save_atomic(model, final,
                    yaml.safe_dump(env_config(cfg).model_dump(mode="json"), sort_keys=False),
                    replay_buffer=cfg.checkpoint.save_replay_buffer)
    finally:
        venv.close()
    plot_learning_curve(out, out / "learning_curve.png")
    if drives_after(cfg):
        plot_outcome_curves(out, out / "outcome_curve.png")
    print(f"{cfg.algo}: {model.num_timesteps} steps ({cfg.n_envs} envs, seed {cfg.seed}) in "
          f"{time.perf_counter() - t0:.0f} s -> {final}")
    return final


def _deep_set(overrides: dict, item: str) -> dict:
    """``overrides`` with ``"a.b.c=VALUE"`` set (VALUE parsed as YAML)."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set takes KEY=VALUE with a dotted KEY, got {item!r}")
    *parents, last = key.split(".")
    node = overrides
    for part in parents:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {item!r}: {part!r} is set to a value already")
    node[last] = parse_yaml(text, f"--set {clip_text(item)}", what="value")
    return overrides


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    backend = argparse.ArgumentParser(add_help=False)
    backend.add_argument("--backend", choices=("sb3", "rllib", "torchrl"), default="sb3")
    known, rest = backend.parse_known_args(argv)
    if known.backend == "rllib":
        from lsrc_env.cli import main as lsrc_main

        return lsrc_main(["train-rllib", *rest])
    p = argparse.ArgumentParser(prog="train.py", description=__doc__.splitlines()[0])
    p.add_argument("--backend", choices=("sb3", "rllib", "torchrl"), default="sb3",
                   help="sb3 (default): the options below; torchrl: the same coverage "
                        "recipe (PPO, pretrain, eval) with TorchRL on the torch engine "
                        "(--device); rllib: multi-agent PPO on RLlib, with the options of "
                        "'lsrc train-rllib' (train.py --backend rllib -h)")
    p.add_argument("--device", default=None,
                   help="torchrl backend: where the engine, the policy and the PPO updates "
                        "run (cpu (default), cuda, cuda:1)")
    p.add_argument("--config", default="configs/train_scout.yaml", help="training YAML")
    p.add_argument("--smoke", action="store_true", help="apply the config's smoke overrides")
    p.add_argument("--resume", type=Path, default=None,
                   help="checkpoint to continue: a .zip of the sb3 backend, a policy .pt of "
                        "the torchrl backend")
    p.add_argument("--total-steps", type=int, default=None,
                   help="override total_timesteps (the target step count, resumed or not)")
    p.add_argument("--out", default=None, help="override out_dir")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any config key by its dotted path (value in YAML), e.g. "
                        "--set env.mode=cooperative --set ppo.learning_rate=1e-4")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    limit_threads()
    try:
        cfg = load_train_config(args.config)
        if args.smoke:
            cfg = cfg.with_smoke()
        upd = {k: v for k, v in (("total_timesteps", args.total_steps), ("out_dir", args.out))
               if v is not None}
        for item in args.set:
            upd = _deep_set(upd, item)
        if upd:
            cfg = merge_train_overrides(cfg, upd, source="command line")
        if args.backend == "torchrl":
            if args.resume is not None and args.resume.suffix != ".pt":
                raise ConfigError(f"--resume {args.resume}: the torchrl backend continues "
                                  f"from its own policy files (checkpoints/policy_N_steps.pt "
                                  f"or final_policy.pt), not {args.resume.suffix or 'this'}")
            from lsrc_env.batched.torch_engine import check_device
            from lsrc_env.training.torchrl_coverage import train_torchrl

            try:  # a device this machine lacks fails here, not after the warm start
                device = check_device(args.device or "cpu")
            except ValueError as err:
                raise ConfigError(f"--device: {err}") from None
            train_torchrl(cfg, device=device, progress=not args.no_progress,
                          resume=args.resume)
        else:
            if args.device is not None:
                raise ConfigError("--device is for --backend torchrl (the sb3 backend "
                                  "trains on the CPU)")
            train(cfg, resume=args.resume, progress=not args.no_progress)
    except (ConfigError, FileNotFoundError) as err:
        print(f"train.py: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

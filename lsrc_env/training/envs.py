"""Environment factories for training (picklable, so ``SubprocVecEnv`` can start them)."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from lsrc_env.config import ConfigError, EnvConfig
from lsrc_env.training.config import TrainConfig, drives_after, env_config
from lsrc_env.training.seeds import Split, SplitSeeds

__all__ = ["coverage_vectorization", "limit_threads", "make_coverage_env",
           "make_train_vec_env", "rollout_return"]


def limit_threads() -> None:
    """One BLAS and one torch thread in this process (many small products: on 2 cores
    extra threads only synchronise)."""
    import torch

    from lsrc_env import limit_blas_threads

    limit_blas_threads(1)
    torch.set_num_threads(1)


def make_coverage_env(env_cfg: EnvConfig, split: Split, run_seed: int, stream: int):
    """``lsrc/ScoutCoverage-v0`` on ``env_cfg`` drawing its episodes from ``split``.

    Episodes are truncated at ``env_cfg.limits.max_cycles`` steps by the view itself.
    """
    from lsrc_env.views.gymnasium import ScoutCoverageEnv

    limit_threads()
    return SplitSeeds(ScoutCoverageEnv(config=env_cfg), split, run_seed=run_seed, stream=stream)


def coverage_vectorization(cfg: TrainConfig, ecfg: EnvConfig | None = None) -> str:
    """``cfg.env.vectorization``, checked against the env config it steps.

    Raises:
        ConfigError: ``batched`` on an env config the batched engine does not step, naming
            the option and the fix (``env.vectorization: subprocess``).
    """
    from lsrc_env.batched import BatchedScoutCoverage
    from lsrc_env.batched.engine import scout_coverage_config

    if cfg.env.vectorization == "batched":
        why = BatchedScoutCoverage.unsupported(scout_coverage_config(ecfg or env_config(cfg)))
        if why:
            raise ConfigError(f"env.vectorization: batched cannot step this env config "
                              f"({why}); set env.vectorization: subprocess")
    return cfg.env.vectorization


def make_train_vec_env(cfg: TrainConfig, monitor_path: str | Path | None = None):
    """The training VecEnv of ``cfg`` (train-split seeds), wrapped in a ``VecMonitor``.

    ``env.mode: coverage`` runs ``n_envs`` ScoutCoverage-v0 episodes: with
    ``env.vectorization: batched`` as the fields of one batched engine in this process
    (:class:`~lsrc_env.training.batched_vec.BatchedCoverageVecEnv`), with ``subprocess`` as
    env copies in subprocesses when ``n_envs > 1`` (``DummyVecEnv`` for one), with
    ``copies`` as env copies in this process, the same episodes every way. ``cooperative``
    runs ``n_envs`` scout-rover fields with scripted rovers in this process: ``batched`` as
    one team batch (:class:`~lsrc_env.training.adapter.ScoutRoleBatchVecEnv`, each field's
    own mapper), ``copies`` as parallel envs
    (:class:`~lsrc_env.training.adapter.ScoutRoleVecEnv`), the same episodes bit for bit.

    Raises:
        ConfigError: ``env.vectorization: batched`` on a config the engine does not step.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    ecfg = env_config(cfg)
    if cfg.env.mode == "coverage" and coverage_vectorization(cfg, ecfg) == "batched":
        from lsrc_env.training.batched_vec import BatchedCoverageVecEnv

        venv = BatchedCoverageVecEnv(ecfg, cfg.n_envs, Split.TRAIN, run_seed=cfg.seed)
    elif cfg.env.mode == "coverage":
        fns = [partial(make_coverage_env, ecfg, Split.TRAIN, cfg.seed, i)
               for i in range(cfg.n_envs)]
        venv = (SubprocVecEnv(fns, start_method="forkserver")
                if cfg.n_envs > 1 and cfg.env.vectorization == "subprocess"
                else DummyVecEnv(fns))
    else:
        from lsrc_env.training.adapter import ScoutRoleBatchVecEnv, ScoutRoleVecEnv
        from lsrc_env.views.pettingzoo import ScoutRoverParallelEnv

        co = cfg.env.cooperative
        kwargs = dict(rover_planner=co.rover_planner, rover_wait_steps=co.rover_wait_steps,
                      replan_every=co.replan_every, w_team=co.w_team,
                      rover_agent=co.rover_agent,
                      unknown_std_fraction=co.unknown_std_fraction,
                      w_outcome=co.w_outcome, rover_time_s=co.rover_time_s,
                      w_plan=co.w_plan, plan_clearance_m=co.plan_clearance_m,
                      gamma=cfg.ppo.gamma if cfg.algo == "ppo" else cfg.sac.gamma,
                      # drive_after: the env's max_cycles leaves room for the drives
                      max_learner_steps=cfg.env.max_episode_steps if drives_after(cfg) else None,
                      split=Split.TRAIN, run_seed=cfg.seed)
        if cfg.env.vectorization == "batched":
            # Each field's own mapper: one BatchedMaps for all was 0.90-1.07x as fast here
            # (the scripted rovers and the core's per-field stages dominate;
            # benchmarks/closed_loop_training.py) and would change the arithmetic.
            venv = ScoutRoleBatchVecEnv(ecfg, cfg.n_envs, maps="per_field", **kwargs)
        else:
            venv = ScoutRoleVecEnv([partial(ScoutRoverParallelEnv, config=ecfg)] * cfg.n_envs,
                                   **kwargs)
    # drive_after: each training episode's rover outcome in the monitor file (its columns)
    keywords = ("rover_success", "rover_stuck") if drives_after(cfg) else ()
    return VecMonitor(venv, filename=None if monitor_path is None else str(monitor_path),
                      info_keywords=keywords)


def rollout_return(env, policy, seed: int) -> tuple[float, float]:
    """One episode of a ScoutCoverage-v0 ``env`` under a :class:`ScoutPolicy`.

    Returns:
        ``(return, walked_m)``: the summed scout reward and the distance walked.
    """
    core = env.unwrapped.core
    obs, _ = env.reset(seed=seed)
    scout = core.scout_names[0]
    policy.reset(core.episode_context(scout, seed))
    total, done, info = 0.0, False, {}
    while not done:
        obs, reward, term, trunc, info = env.step(
            np.asarray(policy.act(obs, core.estimated_maps(scout)), dtype=np.float32))
        total += float(reward)
        done = term or trunc
    return total, float(info.get("walked_m", 0.0))

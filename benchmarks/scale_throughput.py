"""PPO throughput of the training-at-scale recipe: SB3 on the numpy engine vs TorchRL on the
torch engine.

Both run ``configs/train_scale.yaml`` (the coverage task on procedural fields, 40 m budget,
MLP 128-128, PPO rollouts of ``n_steps`` per env, ``n_epochs`` passes of ``batch_size``
minibatches) with ``n_envs`` fields:

- **sb3**: ``train.py``'s path, ``stable_baselines3.PPO`` on
  :class:`~lsrc_env.training.batched_vec.BatchedCoverageVecEnv` (the numpy engine, this
  process);
- **torchrl**: ``train.py --backend torchrl``'s path,
  :class:`~lsrc_env.training.torchrl_coverage.TorchRLPPO` (TorchRL's collector, GAE and
  ``ClipPPOLoss`` on :class:`~lsrc_env.training.torchrl_coverage.ScoutCoverageTorchRLEnv`,
  the torch engine in float32 on ``--device``).

Timed: ``--batches`` PPO iterations (collection and update) per round, env-steps/s, medians
over ``--repeats`` interleaved rounds after one warm-up iteration each (no warm start, no
evaluation). The ratio torchrl / sb3 is of the same run. Threads pinned to 1.

``--rllib`` adds **rllib**: RLlib's PPO (new API stack) with one local env runner stepping
``n_envs`` ScoutCoverage-v0 copies (RLlib takes the Gymnasium env, not the engine).

The last line is ``RESULT device=<device> sb3_<N>=<steps/s> torchrl_<N>=<steps/s>
ratio_<N>=<float> ...`` (and ``rllib_<N>``, ``rllib_ratio_<N>`` with ``--rllib``).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/scale_throughput.py [--n-envs 64 256] [--batches 2]
        [--repeats 3] [--device cpu] [--rllib] [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from _harness import median, parse_args, pin_threads, result, speedup, versions

ROOT = Path(__file__).resolve().parents[1]


def config(n_envs: int, n_steps: int):
    from lsrc_env.training.config import load_train_config, merge_train_overrides

    cfg = load_train_config(ROOT / "configs" / "train_scale.yaml")
    return merge_train_overrides(cfg, {
        "n_envs": n_envs, "pretrain": {"expert": "none"},
        "ppo": {"n_steps": n_steps, "batch_size": min(cfg.ppo.batch_size, n_steps * n_envs)}})


class SB3:
    def __init__(self, cfg) -> None:
        import torch
        from stable_baselines3 import PPO

        from lsrc_env.training.envs import make_train_vec_env

        self.venv = make_train_vec_env(cfg)
        self.model = PPO("MlpPolicy", self.venv, seed=cfg.seed, device="cpu", verbose=0,
                         policy_kwargs={"net_arch": list(cfg.policy.net_arch),
                                        "activation_fn": torch.nn.Tanh},
                         **cfg.ppo.model_dump())
        self.per_batch = cfg.n_envs * cfg.ppo.n_steps

    def run(self, batches: int) -> float:
        t0 = time.perf_counter()
        self.model.learn(batches * self.per_batch, reset_num_timesteps=False,
                         progress_bar=False)
        return time.perf_counter() - t0

    def close(self) -> None:
        self.venv.close()


class TorchRL:
    def __init__(self, cfg, device: str) -> None:
        from lsrc_env.training.torchrl_coverage import TorchRLPPO

        self.trainer = TorchRLPPO(cfg, device)
        self.per_batch = self.trainer.frames_per_batch

    def run(self, batches: int) -> float:
        t0 = time.perf_counter()
        for _ in range(batches):
            self.trainer.step()
        return time.perf_counter() - t0

    def close(self) -> None:
        self.trainer.close()


class RLlib:
    """RLlib's PPO (new API stack) on ScoutCoverage-v0 copies: one local env runner stepping
    ``n_envs`` single envs as its gymnasium vector env (RLlib takes the Gymnasium env, not
    the batched engine), the same batch, minibatch, epochs and net."""

    def __init__(self, cfg) -> None:
        import ray
        from ray.rllib.algorithms.ppo import PPOConfig
        from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
        from ray.rllib.core.rl_module.rl_module import RLModuleSpec
        from ray.tune.registry import register_env

        from lsrc_env.training.config import env_config

        register_env("lsrc_scale_coverage", _make_coverage)
        if not ray.is_initialized():
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                     logging_level="ERROR")
        p = cfg.ppo
        self.per_batch = cfg.n_envs * p.n_steps
        model = DefaultModelConfig(fcnet_hiddens=list(cfg.policy.net_arch),
                                   fcnet_activation=cfg.policy.activation,
                                   head_fcnet_hiddens=[])
        self.algo = (
            PPOConfig()
            .environment("lsrc_scale_coverage",
                         env_config=env_config(cfg).model_dump(mode="json"))
            .env_runners(num_env_runners=0, num_envs_per_env_runner=cfg.n_envs)
            .training(train_batch_size_per_learner=self.per_batch,
                      minibatch_size=p.batch_size, num_epochs=p.n_epochs, lr=p.learning_rate,
                      gamma=p.gamma, lambda_=p.gae_lambda, clip_param=p.clip_range)
            .rl_module(rl_module_spec=RLModuleSpec(model_config=model))
            .debugging(seed=cfg.seed)).build_algo()

    def run(self, batches: int) -> float:
        t0 = time.perf_counter()
        for _ in range(batches):
            self.algo.train()
        return time.perf_counter() - t0

    def close(self) -> None:
        import ray

        self.algo.stop()
        ray.shutdown()


def _make_coverage(env_cfg):
    from lsrc_env.training.envs import limit_threads
    from lsrc_env.views.gymnasium import ScoutCoverageEnv

    limit_threads()
    return ScoutCoverageEnv(config=dict(env_cfg))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n-envs", type=int, nargs="+", default=[64, 256])
    p.add_argument("--n-steps", type=int, default=128, help="PPO n_steps per env (128)")
    p.add_argument("--batches", type=int, default=2, help="PPO iterations per round (2)")
    p.add_argument("--repeats", type=int, default=3, help="interleaved rounds (3)")
    p.add_argument("--device", default="cpu", help="the torchrl path's device (cpu)")
    p.add_argument("--rllib", action="store_true",
                   help="also time RLlib's PPO on ScoutCoverage-v0 copies (starts Ray)")
    args = parse_args(p, argv, quick={"n_steps": 16, "batches": 1, "repeats": 1,
                                      "n_envs": [8]})
    pin_threads(1)
    from lsrc_env.training.envs import limit_threads

    limit_threads()
    print(versions("numpy", "numba", "torch", "torchrl", "stable_baselines3"))
    runs = {}
    for n in args.n_envs:
        cfg = config(n, args.n_steps)
        for kind in ("sb3", "torchrl") + (("rllib",) if args.rllib else ()):
            t0 = time.perf_counter()
            runs[kind, n] = {"sb3": SB3, "rllib": RLlib}[kind](cfg) if kind != "torchrl" \
                else TorchRL(cfg, args.device)
            runs[kind, n].run(1)  # warm-up: numba, the first resets
            print(f"built {kind} x {n} and warmed up in {time.perf_counter() - t0:.1f} s",
                  flush=True)
    times = {key: [] for key in runs}
    for _ in range(args.repeats):
        for key, run in runs.items():
            times[key].append(run.run(args.batches))
    for run in runs.values():
        run.close()
    rate = {key: args.batches * runs[key].per_batch / median(t) for key, t in times.items()}
    print(f"{'n_envs':>6} {'path':<8} {'PPO env-steps/s (median)':>25} {'rounds':>7}")
    for (kind, n), r in rate.items():
        print(f"{n:>6} {kind:<8} {r:>25.0f} {len(times[kind, n]):>7}")
    out = {}
    for n in args.n_envs:
        ratio = speedup(times["sb3", n], times["torchrl", n])
        out[f"sb3_{n}"] = round(rate["sb3", n], 1)
        out[f"torchrl_{n}"] = round(rate["torchrl", n], 1)
        out[f"ratio_{n}"] = round(ratio, 3)
        print(f"n_envs {n}: torchrl ({args.device}) is {ratio:.2f}x the sb3 path's PPO "
              f"steps/s ({args.batches} iterations of {args.n_steps} steps per env a round, "
              f"medians over {args.repeats} rounds)")
        if ("rllib", n) in rate:
            out[f"rllib_{n}"] = round(rate["rllib", n], 1)
            out[f"rllib_ratio_{n}"] = round(speedup(times["sb3", n], times["rllib", n]), 3)
            print(f"n_envs {n}: rllib (env copies) is {out[f'rllib_ratio_{n}']:.2f}x the sb3 "
                  f"path's PPO steps/s")
    result(device=args.device, **out)


if __name__ == "__main__":
    main()

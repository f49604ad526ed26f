"""PPO training throughput of ``train.py``'s coverage env: subprocess envs vs the batched engine.

Both venvs are what ``lsrc_env.training.envs.make_train_vec_env`` builds for the shipped
``configs/train_scout.yaml`` (procedural fields, 40 m budget, episodes up to 400 steps) with
``n_envs`` slots: ``env.vectorization: subprocess`` (``n_envs`` ScoutCoverage-v0 copies in
forkserver subprocesses, spread over the machine's cores) and ``batched`` (the fields of
one :class:`~lsrc_env.batched.BatchedScoutCoverage` in this process, one core). On each a PPO
model of the shipped policy (MLP 128-128) learns ``--rollouts`` rollouts of ``--n-steps``
steps per env, one epoch per update (so the env, not the update, dominates); env-steps per
second of ``model.learn`` (collection and update), medians over ``--repeats`` interleaved
rounds on the same models (env start-up, subprocesses included, is outside the timing). The
ratio batched / subprocess is measured in the same run. Threads pinned to 1 per process
(``_harness.pin_threads``, inherited by the subprocesses).

``--n-envs 2 8 32`` (default; 2 is the shipped config's): at 32 the subprocess path would
start 32 torch processes on the shared cores, so it runs only with ``--subprocess-32``.

The last line is ``RESULT batched_2=<steps/s> subprocess_2=<steps/s> ratio_2=<float>
batched_8=... subprocess_8=... ratio_8=... batched_32=...`` (ratio: batched / subprocess).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/train_throughput.py [--n-envs 2 8 32] [--n-steps 128]
        [--rollouts 2] [--repeats 3] [--subprocess-32] [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from _harness import median, parse_args, pin_threads, result, speedup, versions

ROOT = Path(__file__).resolve().parents[1]


def build(vectorization: str, n_envs: int, n_steps: int, seed: int = 0):
    """``(venv, PPO model)`` of the shipped config with ``n_envs`` slots."""
    import torch
    from stable_baselines3 import PPO

    from lsrc_env.training.config import load_train_config, merge_train_overrides
    from lsrc_env.training.envs import make_train_vec_env

    cfg = merge_train_overrides(load_train_config(ROOT / "configs" / "train_scout.yaml"), {
        "n_envs": n_envs, "seed": seed, "env": {"vectorization": vectorization},
        "ppo": {"n_steps": n_steps, "batch_size": min(256, n_steps * n_envs), "n_epochs": 1}})
    venv = make_train_vec_env(cfg)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": list(cfg.policy.net_arch),
                               "activation_fn": torch.nn.Tanh}, **cfg.ppo.model_dump())
    return venv, model


def learn_s(model, steps: int) -> float:
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False, progress_bar=False)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n-envs", type=int, nargs="+", default=[2, 8, 32])
    p.add_argument("--n-steps", type=int, default=128, help="PPO n_steps per env (128)")
    p.add_argument("--rollouts", type=int, default=2, help="rollouts per round (2)")
    p.add_argument("--repeats", type=int, default=3, help="interleaved rounds (3)")
    p.add_argument("--subprocess-32", action="store_true",
                   help="also time 32 subprocess envs (32 torch processes)")
    args = parse_args(p, argv, quick={"n_steps": 32, "rollouts": 1, "repeats": 1,
                                      "n_envs": [2]})
    pin_threads(1)
    from lsrc_env.training.envs import limit_threads

    limit_threads()
    print(versions("numpy", "numba", "torch", "stable_baselines3", "gymnasium"))
    runs = {}
    for n in args.n_envs:
        kinds = ["batched"] + (["subprocess"] if n <= 16 or args.subprocess_32 else [])
        for kind in kinds:
            t0 = time.perf_counter()
            runs[kind, n] = build(kind, n, args.n_steps)
            learn_s(runs[kind, n][1], args.n_steps * n)  # warm-up rollout (numba, resets)
            print(f"built {kind} x {n} and warmed up in {time.perf_counter() - t0:.1f} s",
                  flush=True)
    times = {key: [] for key in runs}
    for _ in range(args.repeats):
        for (kind, n), (_, model) in runs.items():
            times[kind, n].append(learn_s(model, args.rollouts * args.n_steps * n))
    for venv, _ in runs.values():
        venv.close()
    rate = {key: args.rollouts * args.n_steps * key[1] / median(t) for key, t in times.items()}
    print(f"{'n_envs':>6} {'vectorization':<13} {'PPO env-steps/s (median)':>25} {'rounds':>7}")
    for (kind, n), r in rate.items():
        print(f"{n:>6} {kind:<13} {r:>25.0f} {len(times[kind, n]):>7}")
    out = {}
    for n in args.n_envs:
        out[f"batched_{n}"] = round(rate["batched", n], 1)
        if ("subprocess", n) in rate:
            ratio = speedup(times["subprocess", n], times["batched", n])
            out[f"subprocess_{n}"] = round(rate["subprocess", n], 1)
            out[f"ratio_{n}"] = round(ratio, 3)
            print(f"n_envs {n}: batched is {ratio:.2f}x the subprocess path's PPO steps/s "
                  f"({args.rollouts} rollouts of {args.n_steps} steps per env per round, "
                  f"medians over {args.repeats} rounds)")
    result(**out)


if __name__ == "__main__":
    main()

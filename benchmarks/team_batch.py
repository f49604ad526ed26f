"""N scout-rover fields through the VMAS-style batch vs N parallel envs, and RLlib's sampling
on its batched runner vs its own sync vector env.

Contenders, over whole episodes (the shipped ``white_sands`` team: one scout, one wheeled
rover, 60 kg; ``max_cycles`` 60 so that every round ends and restarts episodes; uniform random
actions in the unit square):

- ``batch_<N>``: :class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv` ``(N)`` with
  next-step autoreset and its default ``maps="batched"`` (every field's kriging update in one
  BatchedGP call a step), field-steps per second (one step of every field is N field-steps);
- ``perfield_<N>``: the same batch with ``maps="per_field"`` (each field's own incremental
  GP: only the ground read is one call);
- ``loop_<N>``: N ``scout_rover_v0.parallel_env`` stepped one after another (reset when their
  episode ends), field-steps per second;
- with ``--rllib`` (imports Ray): ``EnvRunner.sample`` of RLlib's PPO (random initial
  policy) with ``vectorization="sync"`` and ``"batched"`` at N envs per runner, env steps per
  second of sampling.

The batch reads every field's TRUE ground in one call and (``maps="batched"``) maps every
field's footsteps in one BatchedGP update and every field's rover of a slot in one
terramechanics call; the walk, presses, layers, the rovers' bookkeeping and the rewards
still run per field. Interleaved rounds, medians, one
thread. The last line is ``RESULT batch_<N>=… perfield_<N>=… loop_<N>=… ratio_<N>=…
[rllib_sync_<N>=… rllib_batched_<N>=…]`` (ratio: batch / loop).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/team_batch.py [--quick] [--rllib]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _harness import median, parse_args, pin_threads, result
from lsrc_env import scout_rover_v0
from lsrc_env.views.team_batch import ScoutRoverBatchEnv

ENV = dict(config="white_sands", max_cycles=60)


def run_batch(n: int, steps: int, seed: int, maps: str = "batched") -> float:
    """Seconds for ``steps`` steps of a batch of ``n`` fields (``maps``: one BatchedMaps of
    every field, or each field's own mapper)."""
    batch = ScoutRoverBatchEnv(n, autoreset_mode="next_step", maps=maps, **ENV)
    batch.reset(seed=seed)
    rng = np.random.default_rng(seed)
    acts = [{a: rng.uniform(-1, 1, (n, 2)) for a in batch.agents} for _ in range(steps)]
    t0 = time.perf_counter()
    for a in acts:
        batch.step(a)
    return time.perf_counter() - t0


def run_loop(n: int, steps: int, seed: int) -> float:
    """Seconds for ``steps`` steps of ``n`` parallel envs, one after another."""
    envs = [scout_rover_v0.parallel_env(**ENV) for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    rng = np.random.default_rng(seed)
    agents = list(envs[0].possible_agents)
    acts = [{a: rng.uniform(-1, 1, (n, 2)) for a in agents} for _ in range(steps)]
    t0 = time.perf_counter()
    for a in acts:
        for i, env in enumerate(envs):
            if not env.agents:
                env.reset()
                continue
            env.step({name: a[name][i] for name in env.agents})
    return time.perf_counter() - t0


def run_rllib(n: int, steps: int, vectorization: str) -> float:
    """Env steps per second of one runner's ``sample`` at ``n`` envs."""
    from lsrc_env.training.rllib import RLlibSettings, ppo_config

    s = RLlibSettings(env=ENV, train_batch_size=steps, minibatch_size=min(128, steps),
                      num_epochs=1, hiddens=(64, 64), num_envs_per_env_runner=n,
                      vectorization=vectorization)
    algo = ppo_config(s).build_algo()
    try:
        runner = algo.env_runner
        runner.sample(num_timesteps=n * 4)  # warm up
        t0 = time.perf_counter()
        runner.sample(num_timesteps=steps)
        return steps / (time.perf_counter() - t0)
    finally:
        algo.stop()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16, 64])
    p.add_argument("--steps", type=int, default=150, help="steps per round (default 150)")
    p.add_argument("--repeats", type=int, default=3, help="rounds (default 3)")
    p.add_argument("--rllib", action="store_true", help="also time RLlib's sampling")
    p.add_argument("--max-cycles", type=int, default=60,
                   help="episode length (default 60; longer episodes map more footsteps "
                        "per field, where the kriging dominates)")
    args = parse_args(p, argv, quick={"sizes": [1, 4], "steps": 40, "repeats": 1})
    pin_threads(1)
    ENV["max_cycles"] = args.max_cycles
    times = {(k, n): [] for n in args.sizes for k in ("batch", "perfield", "loop")}
    for r in range(args.repeats):
        for n in args.sizes:
            times["batch", n].append(run_batch(n, args.steps, r))
            times["perfield", n].append(run_batch(n, args.steps, r, "per_field"))
            times["loop", n].append(run_loop(n, args.steps, r))
    out: dict[str, float] = {}
    print(f"{'N':>5} {'batch field-steps/s':>20} {'per-field maps':>15} "
          f"{'loop field-steps/s':>19} {'batch/loop':>11}")
    for n in args.sizes:
        b = n * args.steps / median(times["batch", n])
        pf = n * args.steps / median(times["perfield", n])
        lo = n * args.steps / median(times["loop", n])
        print(f"{n:>5} {b:>20.1f} {pf:>15.1f} {lo:>19.1f} {b / lo:>11.2f}")
        out.update({f"batch_{n}": round(b, 1), f"perfield_{n}": round(pf, 1),
                    f"loop_{n}": round(lo, 1), f"ratio_{n}": round(b / lo, 3)})
    if args.rllib:
        import ray

        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False,
                 logging_level="ERROR")
        n = max(args.sizes)
        rates = {"sync": [], "batched": []}
        for _ in range(args.repeats):
            for vec in rates:
                rates[vec].append(run_rllib(n, max(args.steps * 4, 4 * n), vec))
        ray.shutdown()
        for vec, r in rates.items():
            print(f"RLlib sampling, {vec:>7}, {n} envs per runner: {median(r):.1f} env-steps/s")
            out[f"rllib_{vec}_{n}"] = round(median(r), 1)
    print(f"{args.steps} steps per round, medians over {args.repeats} rounds, one thread, "
          f"config {ENV['config']}, max_cycles {ENV['max_cycles']}")
    result(**out)


if __name__ == "__main__":
    main()

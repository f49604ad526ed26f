"""Steps per second of closed-loop cooperative training's env (``ScoutRoleVecEnv`` with
``rover_agent="closed_loop"`` on the pockets task), with the route layer's corridor (the map
cells within ``observation.route_corridor_m`` of a rover's route) computed three ways in one
run:

- **kernel** (the package): :func:`lsrc_env.env.routes.corridor_mask`, each segment of the
  route visiting only the cells near it (compiled);
- **merged**: the distance from every cell to the route
  (:func:`lsrc_env.geometry.polyline_distance`, straight runs merged first), thresholded;
- **per segment**: the same from every segment as the planner returns it
  (:func:`~lsrc_env.geometry.segments_distance`).

The env is ``configs/train_closed_loop.yaml``'s (pockets, a 40 m budget, 300-step episodes,
its rewards and cooperative rover), built as ``train.py`` builds it; the scout is the route
leader (the recipe's imitation expert), so the rover re-plans as in training. The
package's variant runs at batch sizes ``--sizes`` (what ``n_envs`` gives ``train.py``: a
``ScoutRoleBatchVecEnv`` of that many fields, ``env.vectorization: batched``, and beside it
the ``ScoutRoleVecEnv`` of that many copies, ``copies``: the same episodes), the two older
corridors at batch 1. A round steps the
same episodes at every batch size (``lcm(sizes)`` run seeds, ``--steps`` steps from each
reset: one whole episode and the start of the next); rounds interleave the variants, and the
table reports medians over ``--repeats`` rounds. Threads pinned to 1
(``_harness.pin_threads``). The per-segment corridor is the route layer as it was when the
closed-loop training env ran 113 steps/s; the rest of the env and the planner are today's in
every variant, so the ratio to it understates the change since. The last line is ``RESULT
steps_per_s=<best field-steps/s> batch_size=<its batch size> steps_per_s_<n>=...
batch_vs_copies_<n>=... speedup_vs_merged=<float> speedup_vs_per_segment=<float>
merged_steps_per_s=<float> per_segment_steps_per_s=<float>``.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/closed_loop_training.py [--steps 300] [--repeats 3]
        [--sizes 1 2 4] [--quick]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from _harness import median, parse_args, pin_threads, result, speedup

ROOT = Path(__file__).resolve().parents[1]


def by_distance(distance):
    """A corridor from the distance of every cell to every route (the layer before the
    kernel), with ``distance(points (G, 2), vertices (k, 2)) -> (G,)``."""
    def corridor(x_m, y_m, routes, radius_m):
        xx, yy = np.meshgrid(x_m, y_m)
        xy = np.column_stack([xx.ravel(), yy.ravel()])
        inside = np.zeros(xy.shape[0], dtype=bool)
        for route in routes:
            inside |= distance(xy, route) <= radius_m
        return inside.reshape(len(y_m), len(x_m))

    return corridor


TRAIN_CONFIG = "configs/train_closed_loop.yaml"


def run(steps: int, seeds: list[int], corridor, n: int = 1,
        vectorization: str = "batched") -> float:
    """Seconds for ``steps`` steps of the closed-loop training env of ``TRAIN_CONFIG`` (the
    VecEnv ``train.py`` builds of it, a route-leader scout per slot) over the
    run seeds ``seeds`` (consecutive), ``n`` copies at a time, with ``corridor`` as the route
    layer's corridor. Copy ``j`` of a chunk starting at seed ``s`` draws the episodes of run
    seed ``s + j``, so every batch size steps the same episodes. ``vectorization``: the
    config's ``env.vectorization`` (``batched``: one team batch, ``copies``: parallel envs)."""
    import lsrc_env.env.routes as routes
    from lsrc_env.agents.route_leader import RouteLeaderScout
    from lsrc_env.training.config import load_train_config
    from lsrc_env.training.envs import make_train_vec_env

    cfg = load_train_config(ROOT / TRAIN_CONFIG).model_copy(update={"n_envs": n})
    cfg = cfg.model_copy(update={"env": cfg.env.model_copy(
        update={"vectorization": vectorization})})
    saved = routes.corridor_mask
    routes.corridor_mask = corridor
    total = 0.0
    try:
        for c in range(0, len(seeds), n):
            venv = make_train_vec_env(cfg)  # train.py's VecEnv (in a VecMonitor)
            venv.seed(seeds[c])
            obs = venv.reset()
            leaders = []
            for env in venv.venv.envs:
                x0, x1, y0, y1 = env.core.episode.field.extent
                leaders.append(RouteLeaderScout(env.observation_layout("scout_0"),
                                                math.hypot(x1 - x0, y1 - y0)))
            t0 = time.perf_counter()
            for _ in range(steps):
                acts = np.stack([lead.act(o) for lead, o in zip(leaders, obs)])
                obs, _, done, _ = venv.step(acts.astype(np.float32))
                for lead, d in zip(leaders, done):
                    if d:
                        lead.reset()
            total += time.perf_counter() - t0
    finally:
        routes.corridor_mask = saved
    return total


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=300,
                   help="env steps per copy (default 300: the config's episode length)")
    p.add_argument("--repeats", type=int, default=3, help="rounds (default 3)")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4],
                   help="batch sizes (env copies per VecEnv) of the package's variant "
                        "(default 1 2 4)")
    args = parse_args(p, argv, quick={"steps": 60, "repeats": 1, "sizes": [1, 2]})
    pin_threads(1)
    from lsrc_env.env.routes import corridor_mask
    from lsrc_env.geometry import polyline_distance, segments_distance

    per_round = math.lcm(*args.sizes)  # episodes (run seeds) a round, the same for every n
    variants = {"merged": by_distance(polyline_distance),
                "per segment": by_distance(segments_distance)}
    times = {name: [] for name in variants}
    sized = {n: [] for n in args.sizes}
    copies = {n: [] for n in args.sizes}
    run(20, [10_000], corridor_mask)  # warm-up: compiled kernels loaded, caches filled
    for r in range(args.repeats):
        seeds = list(range(r * per_round, (r + 1) * per_round))
        for n in args.sizes:
            sized[n].append(run(args.steps, seeds, corridor_mask, n))
            copies[n].append(run(args.steps, seeds, corridor_mask, n, "copies"))
        for name, fn in variants.items():
            times[name].append(run(args.steps, seeds, fn))
    field_steps = per_round * args.steps
    rates = {n: field_steps / median(t) for n, t in sized.items()}
    best = max(rates, key=rates.get)
    print(f"{'variant':<22} {'field-steps/s (median)':>22} {'rounds':>7}")
    for n, rate in rates.items():
        print(f"{f'package, batch {n}':<22} {rate:>22.1f} {args.repeats:>7}")
        print(f"{f'copies, batch {n}':<22} {field_steps / median(copies[n]):>22.1f} "
              f"{args.repeats:>7}")
    for name in variants:
        print(f"{name + ', batch 1':<22} {field_steps / median(times[name]):>22.1f} "
              f"{args.repeats:>7}")
    out = dict(steps_per_s=round(rates[best], 1), batch_size=best)
    out.update({f"steps_per_s_{n}": round(rate, 1) for n, rate in rates.items()})
    out.update({f"batch_vs_copies_{n}": round(speedup(copies[n], sized[n]), 3)
                for n in args.sizes})
    if 1 in sized:
        vs_merged = speedup(times["merged"], sized[1])
        vs_segments = speedup(times["per segment"], sized[1])
        print(f"at batch 1 the package is {vs_merged:.2f}x as fast as merged distances and "
              f"{vs_segments:.2f}x as per-segment ones")
        out.update(speedup_vs_merged=round(vs_merged, 3),
                   speedup_vs_per_segment=round(vs_segments, 3))
    out.update(merged_steps_per_s=round(field_steps / median(times["merged"]), 1),
               per_segment_steps_per_s=round(field_steps / median(times["per segment"]), 1))
    print(f"{per_round} episodes of {args.steps} steps a round ({TRAIN_CONFIG}), medians over "
          f"{args.repeats} rounds; best batch size {best}: {rates[best]:.1f} field-steps/s")
    result(**out)


if __name__ == "__main__":
    main()

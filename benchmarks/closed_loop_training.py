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

The scout is the route leader (the imitation expert of ``configs/train_closed_loop.yaml``),
so the rover re-plans as in training. The package's variant runs at batch sizes
``--sizes`` (``ScoutRoleVecEnv`` of that many copies, what ``n_envs`` gives ``train.py``),
the two older corridors at batch 1. Each round resets every variant with the same seed and
runs ``--steps`` steps from the reset (the first 300 steps hold most of an episode's
re-plans: the scout maps, the rover re-plans on every change of risk along its route);
rounds interleave the variants, and the table reports medians over ``--repeats`` rounds.
Threads pinned to 1 (``_harness.pin_threads``). The per-segment corridor is the route
layer as it was when the closed-loop training env ran 113 steps/s; the rest of the env
and the planner are today's in every variant, so the ratio to it understates the change
since. The last line is ``RESULT steps_per_s=<best field-steps/s> batch_size=<its batch
size> steps_per_s_<n>=... speedup_vs_merged=<float> speedup_vs_per_segment=<float>
merged_steps_per_s=<float> per_segment_steps_per_s=<float>``.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/closed_loop_training.py [--steps 300] [--repeats 5]
        [--sizes 1 2 4] [--quick]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from _harness import median, parse_args, pin_threads, result, speedup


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


def run(steps: int, seed: int, corridor, n: int = 1) -> float:
    """Seconds for ``steps`` steps of ``n`` copies of the closed-loop training env (one
    ``ScoutRoleVecEnv`` of ``n`` slots, a route-leader scout per slot) with ``corridor`` as the
    route layer's corridor."""
    import lsrc_env.env.routes as routes
    from lsrc_env.agents.route_leader import RouteLeaderScout
    from lsrc_env.config import resolve_config
    from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv
    from lsrc_env.training.adapter import ScoutRoleVecEnv

    saved = routes.corridor_mask
    routes.corridor_mask = corridor
    try:
        cfg = resolve_config("pockets", None)
        venv = ScoutRoleVecEnv([lambda: ScoutRoverParallelEnv(config=cfg)] * n,
                               rover_agent="closed_loop", rover_planner="grid", w_team=1.0)
        venv.seed(seed)
        obs = venv.reset()
        leaders = []
        for env in venv.envs:
            x0, x1, y0, y1 = env.core.episode.field.extent
            leaders.append(RouteLeaderScout(env.observation_layout("scout_0"),
                                            math.hypot(x1 - x0, y1 - y0)))
        t0 = time.perf_counter()
        for _ in range(steps):
            acts = np.stack([lead.act(o) for lead, o in zip(leaders, obs)]).astype(np.float32)
            obs, _, done, _ = venv.step(acts)
            for lead, d in zip(leaders, done):
                if d:
                    lead.reset()
        return time.perf_counter() - t0
    finally:
        routes.corridor_mask = saved


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=300, help="env steps per round (default 300)")
    p.add_argument("--repeats", type=int, default=5, help="rounds (default 5)")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4],
                   help="batch sizes (env copies per VecEnv) of the package's variant "
                        "(default 1 2 4)")
    args = parse_args(p, argv, quick={"steps": 60, "repeats": 2, "sizes": [1, 2]})
    pin_threads(1)
    from lsrc_env.env.routes import corridor_mask
    from lsrc_env.geometry import polyline_distance, segments_distance

    variants = {"merged": by_distance(polyline_distance),
                "per segment": by_distance(segments_distance)}
    times = {name: [] for name in variants}
    sized = {n: [] for n in args.sizes}
    for r in range(args.repeats):
        for n in args.sizes:
            sized[n].append(run(args.steps, r, corridor_mask, n))
        for name, fn in variants.items():
            times[name].append(run(args.steps, r, fn))
    times["kernel"] = sized[1] if 1 in sized else None
    rates = {n: n * args.steps / median(t) for n, t in sized.items()}
    best = max(rates, key=rates.get)
    print(f"{'variant':<22} {'field-steps/s (median)':>22} {'rounds':>7}")
    for n, rate in rates.items():
        print(f"{f'package, batch {n}':<22} {rate:>22.1f} {args.repeats:>7}")
    for name in variants:
        print(f"{name + ', batch 1':<22} {args.steps / median(times[name]):>22.1f} "
              f"{args.repeats:>7}")
    out = dict(steps_per_s=round(rates[best], 1), batch_size=best)
    out.update({f"steps_per_s_{n}": round(rate, 1) for n, rate in rates.items()})
    if times["kernel"] is not None:
        vs_merged = speedup(times["merged"], times["kernel"])
        vs_segments = speedup(times["per segment"], times["kernel"])
        print(f"at batch 1 the package is {vs_merged:.2f}x as fast as merged distances and "
              f"{vs_segments:.2f}x as per-segment ones ({args.steps} steps per round, medians "
              f"over {args.repeats} rounds)")
        out.update(speedup_vs_merged=round(vs_merged, 3),
                   speedup_vs_per_segment=round(vs_segments, 3))
    out.update(merged_steps_per_s=round(args.steps / median(times["merged"]), 1),
               per_segment_steps_per_s=round(args.steps / median(times["per segment"]), 1))
    print(f"best batch size {best}: {rates[best]:.1f} field-steps/s")
    result(**out)


if __name__ == "__main__":
    main()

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
so the rover re-plans as in training. Each round resets both variants with the same seed
and runs ``--steps`` steps; rounds interleave the variants, and the table reports medians
over ``--repeats`` rounds. Threads pinned to 1 (``_harness.pin_threads``). One env (batch
size 1). The last line is ``RESULT steps_per_s=<float> batch_size=1
speedup_vs_merged=<float> speedup_vs_per_segment=<float> merged_steps_per_s=<float>
per_segment_steps_per_s=<float>``.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/closed_loop_training.py [--steps 300] [--repeats 5]
        [--quick]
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


def run(steps: int, seed: int, corridor) -> float:
    """Seconds for ``steps`` steps of the closed-loop training env with ``corridor`` as the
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
        venv = ScoutRoleVecEnv([lambda: ScoutRoverParallelEnv(config=cfg)],
                               rover_agent="closed_loop", rover_planner="grid", w_team=1.0)
        venv.seed(seed)
        obs = venv.reset()
        env = venv.envs[0]
        x0, x1, y0, y1 = env.core.episode.field.extent
        leader = RouteLeaderScout(env.observation_layout("scout_0"),
                                  math.hypot(x1 - x0, y1 - y0))
        t0 = time.perf_counter()
        for _ in range(steps):
            obs, _, done, _ = venv.step(leader.act(obs[0])[None, :].astype(np.float32))
            if done[0]:
                leader.reset()
        return time.perf_counter() - t0
    finally:
        routes.corridor_mask = saved


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=300, help="env steps per round (default 300)")
    p.add_argument("--repeats", type=int, default=5, help="rounds (default 5)")
    args = parse_args(p, argv, quick={"steps": 60, "repeats": 2})
    pin_threads(1)
    from lsrc_env.env.routes import corridor_mask
    from lsrc_env.geometry import polyline_distance, segments_distance

    variants = {"kernel": corridor_mask, "merged": by_distance(polyline_distance),
                "per segment": by_distance(segments_distance)}
    times = {name: [] for name in variants}
    for r in range(args.repeats):
        for name, fn in variants.items():
            times[name].append(run(args.steps, r, fn))
    print(f"{'route corridor':<14} {'steps/s (median)':>17} {'rounds':>7}")
    for name, t in times.items():
        print(f"{name:<14} {args.steps / median(t):>17.1f} {len(t):>7}")
    vs_merged = speedup(times["merged"], times["kernel"])
    vs_segments = speedup(times["per segment"], times["kernel"])
    print(f"the kernel is {vs_merged:.2f}x as fast as merged distances and {vs_segments:.2f}x "
          f"as per-segment ones ({args.steps} steps per round, medians over {args.repeats} "
          f"rounds, one env)")
    result(steps_per_s=round(args.steps / median(times["kernel"]), 1), batch_size=1,
           speedup_vs_merged=round(vs_merged, 3), speedup_vs_per_segment=round(vs_segments, 3),
           merged_steps_per_s=round(args.steps / median(times["merged"]), 1),
           per_segment_steps_per_s=round(args.steps / median(times["per segment"]), 1))


if __name__ == "__main__":
    main()

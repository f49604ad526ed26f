"""How robust is the main job's outcome? Run the default mission over many seeds.

For each seed: does the naive rover reach the first goal and get immobilised before the
second, while the potential-field rover reaches every goal (the paper's field result)? The
grid planner (A* on the risk cost) drives from the same scouted state and is reported beside
it, separately: ``paper_outcome`` counts the main job's own pair (naive, potential field).

BLAS/OpenMP pinned to one thread (``_harness.pin_threads``). About 1.5 min on 2 shared cores;
``--quick`` runs seeds 0-3 only (a check that it runs; the README figure is 13 seeds).

Run: ``.venv/bin/python benchmarks/mission_seeds.py [--seeds 13] [--config C] [--quick]``
Last line: ``RESULT paper_outcome=<k>/<n> grid_outcome=<k>/<n>`` (grid: the same outcome with
the grid planner in place of the potential field).
"""

from __future__ import annotations

import argparse

import numpy as np

from _harness import parse_args, pin_threads, result
from lsrc_env.missions.config import load_mission
from lsrc_env.missions.run import run_mission


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=13, help="seeds 0..N-1 (default 13)")
    p.add_argument("--config", default="configs/white_sands.yaml")
    args = parse_args(p, quick={"seeds": 4})
    pin_threads(1)
    _, mission = load_mission(args.config)
    planners = list(dict.fromkeys([*mission.planners, "grid"]))
    mission = mission.model_copy(update={"planners": planners})
    ok = ok_grid = 0
    print(f"{'seed':>4} {'naive goals':>11} {'stuck':>5} {'pf goals':>8} {'stuck':>5} "
          f"{'paper':>5} {'grid goals':>10} {'stuck':>5} {'grid ok':>7}  targets (m)")
    for seed in range(args.seeds):
        out = run_mission(args.config, seed=seed, out_dir=None, progress=False,
                          mission=mission)
        by = {r.planner: r for r in out["results"]}
        n, s, g = by["naive"], by["potential_field"], by["grid"]
        stalls = n.goals_reached == 1 and n.stuck
        good = stalls and s.goals_reached == s.goals_total and not s.stuck
        good_grid = stalls and g.goals_reached == g.goals_total and not g.stuck
        ok += good
        ok_grid += good_grid
        print(f"{seed:>4} {n.goals_reached:>9}/{n.goals_total} {str(n.stuck):>5} "
              f"{s.goals_reached:>6}/{s.goals_total} {str(s.stuck):>5} {str(good):>5} "
              f"{g.goals_reached:>8}/{g.goals_total} {str(g.stuck):>5} {str(good_grid):>7}  "
              f"{np.round(out['targets_xy'], 2).tolist()}")
    result(paper_outcome=f"{ok}/{args.seeds}", grid_outcome=f"{ok_grid}/{args.seeds}")


if __name__ == "__main__":
    main()

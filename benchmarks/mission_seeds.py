"""How robust is the main job's outcome? Run the default mission over many seeds.

For each seed: does the naive rover reach the first goal and get immobilised before the
second, while the potential-field rover reaches every goal (the paper's field result)?

Run: ``.venv/bin/python benchmarks/mission_seeds.py [--seeds 13] [--config C]``
Last line: ``RESULT paper_outcome=<k>/<n>``.
"""

from __future__ import annotations

import argparse

import numpy as np

from lsrc_env import limit_blas_threads
from lsrc_env.mission import run_mission


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=13, help="seeds 0..N-1 (default 13)")
    p.add_argument("--config", default="configs/white_sands.yaml")
    args = p.parse_args()
    limit_blas_threads(1)
    ok = 0
    print(f"{'seed':>4} {'naive goals':>11} {'stuck':>5} {'safe goals':>10} {'stuck':>5} "
          f"{'paper':>5}  targets (m)")
    for seed in range(args.seeds):
        out = run_mission(args.config, seed=seed, out_dir=None, progress=False)
        by = {r.planner: r for r in out["results"]}
        n, s = by["naive"], by["potential_field"]
        good = (n.goals_reached == 1 and n.stuck and s.goals_reached == s.goals_total
                and not s.stuck)
        ok += good
        print(f"{seed:>4} {n.goals_reached:>9}/{n.goals_total} {str(n.stuck):>5} "
              f"{s.goals_reached:>8}/{s.goals_total} {str(s.stuck):>5} {str(good):>5}  "
              f"{np.round(out['targets_xy'], 2).tolist()}")
    print(f"RESULT paper_outcome={ok}/{args.seeds}")


if __name__ == "__main__":
    main()

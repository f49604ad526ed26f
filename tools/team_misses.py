"""Trace a trained team's misses: what its rovers did on the fields where a target was
missed with no rover immobilised (the episodes that ran out the clock).

Reads an ``lsrc evaluate-team`` CSV, replays the first ``--n`` such episodes of the trained
team ``--team`` (labels ``NAME_K`` of its runs) with the checkpoints ``--checkpoints``
(``{k}`` is the run's number) and prints, for each rover short of a goal: the goal, its
distance at the end and at its closest, the path length and how far it moved in the last
100 s. The replay is the evaluation's episode to the bit
(:func:`lsrc_env.training.team_eval.play_learned_episode`).

Usage::

    python tools/team_misses.py out/team_guided/eval_s18/team_evaluation.csv \\
        --team guided --config team_guided --checkpoints out/team_guided/seed{k}/final
"""

from __future__ import annotations

import argparse
import csv

import numpy as np


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", help="team_evaluation.csv of lsrc evaluate-team")
    parser.add_argument("--team", required=True, help="the trained team's name")
    parser.add_argument("--config", required=True, help="the env config it was evaluated on")
    parser.add_argument("--checkpoints", required=True,
                        help="checkpoint folder of run k, with {k} for its number")
    parser.add_argument("--goals", default="allocated", choices=("every", "allocated"))
    parser.add_argument("--max-cycles", type=int, default=1000)
    parser.add_argument("--n", type=int, default=6, help="episodes to replay")
    args = parser.parse_args(argv)

    from lsrc_env.config import resolve_config
    from lsrc_env.training.rllib import TeamPolicy
    from lsrc_env.training.team_eval import play_learned_episode

    with open(args.csv, newline="") as f:
        rows = list(csv.DictReader(f))
    cases = [(r["policy"], int(r["seed"])) for r in rows
             if r["policy"].startswith(args.team + "_")
             and int(r["targets_reached"]) < int(r["targets_total"]) and not int(r["immobilised"])]
    print(f"{len(cases)} episodes of {args.team} missed a target with no rover immobilised; "
          f"replaying {min(args.n, len(cases))}")
    cfg = resolve_config(args.config, {"limits": {"max_cycles": args.max_cycles}})
    policies: dict[str, TeamPolicy] = {}
    window = round(100.0 / cfg.limits.dt_s)
    for label, seed in cases[:args.n]:
        k = label.rsplit("_", 1)[1]
        if k not in policies:
            policies[k] = TeamPolicy.from_checkpoint(args.checkpoints.format(k=k))
        core, _ = play_learned_episode(cfg, policies[k], seed, args.goals)
        for name in core.rover_names:
            r = core.rover_state(name)
            if r.goal_idx >= len(r.goals_xy):
                continue
            goal = r.goals_xy[r.goal_idx]
            t = r.log.table()
            xy = np.column_stack([t["x_m"], t["y_m"]])
            d = np.linalg.norm(xy - goal, axis=1)
            moved = np.ptp(xy[-window:], axis=0).max()
            print(f"{label} field {seed}: {name} goal ({goal[0]:.2f}, {goal[1]:.2f}) m, "
                  f"{'stuck' if r.stuck else 'free'}; at the end {d[-1]:.2f} m from it, "
                  f"closest {d.min():.2f} m; drove {r.path_length_m:.1f} m, moved within "
                  f"{moved:.2f} m in the last 100 s")


if __name__ == "__main__":
    main()

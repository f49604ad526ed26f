"""Pair two trained teams evaluated in separate ``lsrc evaluate-team`` runs on the same fields.

Each run's ``team_evaluation.csv`` holds a trained team's runs as ``NAME_1, NAME_2, ...``;
two teams trained on different configs (different observations) cannot share one
``evaluate-team`` call, but on the same ``--eval-seed`` and ``--episodes`` they play the same
fields (the heuristic rows agree to the bit, which this checks). The difference is taken per
field, of the means over each team's runs, and its interval is a bootstrap over fields::

    python tools/team_pair.py out/team_approach/eval_s19/team_evaluation.csv approach \\
        out/team_guided/eval_s19/team_evaluation.csv guided
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from lsrc_env.stats import stratified_bootstrap

METRICS = ("targets_share", "immobilised_share")


def per_field(path: Path, team: str) -> tuple[dict[str, dict[str, float]], dict]:
    """``{metric: {field seed: mean over the team's runs}}`` and the heuristic rows
    ``{(policy, seed): row}`` of one evaluation CSV."""
    runs: dict = defaultdict(lambda: defaultdict(list))
    heuristic = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            name = row["policy"]
            if name.startswith("heuristic_"):
                heuristic[name, row["seed"]] = row
            elif name.rsplit("_", 1)[0] == team:
                for m in METRICS:
                    runs[m][row["seed"]].append(float(row[m]))
    if not runs:
        raise SystemExit(f"{path}: no rows of a trained team {team!r} (its runs are named "
                         f"{team}_1, {team}_2, ...)")
    return {m: {s: float(np.mean(v)) for s, v in by.items()} for m, by in runs.items()}, heuristic


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv_a", type=Path)
    ap.add_argument("team_a")
    ap.add_argument("csv_b", type=Path)
    ap.add_argument("team_b")
    args = ap.parse_args(argv)
    a, ha = per_field(args.csv_a, args.team_a)
    b, hb = per_field(args.csv_b, args.team_b)
    seeds = sorted(set(a[METRICS[0]]) & set(b[METRICS[0]]))
    if not seeds or set(a[METRICS[0]]) != set(b[METRICS[0]]):
        raise SystemExit("the two evaluations did not play the same fields (--eval-seed and "
                         "--episodes must match)")
    common = set(ha) & set(hb)
    differ = [k for k in common if ha[k] != hb[k]]
    if differ:
        raise SystemExit(f"the heuristic rows differ on {len(differ)} of {len(common)} "
                         f"(policy, field) pairs: not the same fields or not the same code")
    print(f"{args.team_a} - {args.team_b} on the same {len(seeds)} fields "
          f"(per-field means over each team's runs; bootstrap over fields; "
          f"{len(common)} heuristic rows agree):")
    for m in METRICS:
        d = [a[m][s] - b[m][s] for s in seeds]
        est, lo, hi, n = stratified_bootstrap([d], statistic="mean")
        print(f"  {m}: {args.team_a} {np.mean([a[m][s] for s in seeds]):.3f}, "
              f"{args.team_b} {np.mean([b[m][s] for s in seeds]):.3f}, "
              f"difference {est:+.3f} [{lo:+.3f}, {hi:+.3f}] (n = {n})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What the rovers' planner guides (``observation.rover_guide``) cost a team env step.

The `team_guided` config with the guide on and off (the same fields, the same random
actions from one generator for every agent), whole episodes of ``--steps`` steps from
``--seeds`` seeds, each agent observed every step as a policy would; the two variants are
interleaved per repeat and the medians compared. The guide's cost is its grid routes (one per
rover every ``guide_replan_s`` and at each new goal) and the per-step look-ahead.

Threads: BLAS/OpenMP pinned to 1.

Usage::

    python benchmarks/rover_guide.py [--repeats 5] [--steps 300] [--seeds 3] [--quick]
"""

from __future__ import annotations

import argparse

import numpy as np

from _harness import interleaved, median, parse_args, pin_threads, ratio, result


def episodes(guide: bool, steps: int, seeds: int):
    """A function running ``seeds`` episodes of ``steps`` steps; returns the steps done."""
    from lsrc_env.env.core import ScoutRoverCore

    core = ScoutRoverCore("team_guided", {"observation": {"rover_guide": guide},
                                          "limits": {"max_cycles": steps}})

    def run() -> int:
        rng, done = np.random.default_rng(0), 0
        for seed in range(seeds):
            core.reset(seed=seed)
            for _ in range(steps):
                acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in core.agent_names
                        if core.alive(a)}
                if not acts:
                    break
                for a in acts:
                    core.observe(a)
                core.step(acts)
                done += 1
        return done

    return run


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seeds", type=int, default=3)
    args = parse_args(parser, argv, quick={"repeats": 2, "steps": 60, "seeds": 1})
    pin_threads(1)
    runs = {"plain": episodes(False, args.steps, args.seeds),
            "guided": episodes(True, args.steps, args.seeds)}
    counts = {name: fn() for name, fn in runs.items()}
    if counts["plain"] != counts["guided"]:
        raise SystemExit(f"the variants took different steps: {counts}")
    times = interleaved(runs, args.repeats, target_s=0.0)
    per_step = {name: [t / counts[name] for t in ts] for name, ts in times.items()}
    for name, ts in per_step.items():
        print(f"{name:>7}: {median(ts) * 1e3:.3f} ms a step (median of {args.repeats}, "
              f"{counts[name]} steps a repeat)")
    result(ms_per_step_plain=median(per_step["plain"]) * 1e3,
           ms_per_step_guided=median(per_step["guided"]) * 1e3,
           guided_vs_plain=ratio(per_step["guided"], per_step["plain"]))


if __name__ == "__main__":
    main()

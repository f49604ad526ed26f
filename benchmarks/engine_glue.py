"""The batched engine's time per field-step outside the map update (the "glue": walk, ground
read, press and fit, localisation, layers, rewards, windows), at N fields, and optionally the
same of another checkout in the same run.

``BatchedScoutCoverage(N)`` on the shipped coverage field with a 10 m budget, reset with a
seed and stepped ``--steps`` times with uniform random actions (no autoreset inside the timed
steps: resets are not in the figure); the map update (``engine.maps.update``) is timed on its
own and subtracted. Process CPU time (what a shared machine distorts least), one thread.
With ``--src DIR`` every round also runs this script's measurement in a subprocess on the
checkout ``DIR`` (``PYTHONPATH=DIR``), alternating with this tree, so a change is measured
before/after in one run. Medians over ``--repeats`` rounds.

The last line is ``RESULT glue_us_per_field_step=<float> num_fields=<N>
[src_glue_us_per_field_step=<float> ratio_src=<src / this>]``.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/engine_glue.py [--fields 1024]
[--steps 30] [--repeats 3] [--src DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _harness import median, parse_args, pin_threads, result


def measure(n: int, steps: int) -> float:
    """µs per field-step of ``steps`` engine steps at ``n`` fields, the map update
    excluded."""
    from lsrc_env.batched.engine import BatchedScoutCoverage

    engine = BatchedScoutCoverage(n, overrides={"scouts": [{"budget_m": 10.0}]})
    spent = [0.0]
    update = engine.maps.update

    def timed(*args, **kwargs):
        t0 = time.process_time()
        try:
            return update(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - t0

    engine.maps.update = timed
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 2))
    engine.reset(seed=0)
    for a in actions[:3]:  # compiled kernels loaded
        engine.step(a)
    engine.reset(seed=1)
    spent[0] = 0.0
    t0 = time.process_time()
    for a in actions:
        engine.step(a)
    return (time.process_time() - t0 - spent[0]) / (steps * n) * 1e6


def measure_src(src: str, n: int, steps: int) -> float:
    """:func:`measure` in a subprocess on the checkout ``src``."""
    code = (f"import sys; sys.path.insert(1, {str(Path(__file__).parent)!r}); "
            f"import engine_glue as g, lsrc_env; "
            f"assert lsrc_env.__file__.startswith({str(Path(src).resolve())!r}), "
            f"lsrc_env.__file__; print(g.measure({n}, {steps}))")
    env = {**os.environ, "PYTHONPATH": src, "OMP_NUM_THREADS": "1"}
    # cwd = the checkout: ``python -c`` puts the working folder first on sys.path.
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=src, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fields", type=int, default=1024, help="N (default 1024)")
    p.add_argument("--steps", type=int, default=30, help="timed steps (default 30)")
    p.add_argument("--repeats", type=int, default=3, help="rounds (default 3)")
    p.add_argument("--src", default=None, help="another checkout to time in the same run")
    args = parse_args(p, argv, quick={"fields": 64, "steps": 10, "repeats": 1})
    pin_threads(1)
    here, there = [], []
    for _ in range(args.repeats):
        if args.src:
            there.append(measure_src(args.src, args.fields, args.steps))
        here.append(measure(args.fields, args.steps))
    out = dict(glue_us_per_field_step=round(median(here), 2), num_fields=args.fields)
    print(f"glue at N = {args.fields}: {median(here):.2f} µs per field-step (median of "
          f"{args.repeats} rounds of {args.steps} steps, process CPU time)")
    if args.src:
        print(f"{args.src}: {median(there):.2f} µs per field-step")
        out.update(src_glue_us_per_field_step=round(median(there), 2),
                   ratio_src=round(median(there) / median(here), 3))
    result(**out)


if __name__ == "__main__":
    main()

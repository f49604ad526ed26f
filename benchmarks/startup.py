"""Cold start: the main job's time with no numba cache, after the install's warm-up, and warm.

Each run is ``lsrc mission --config white_sands --no-figures`` in a fresh subprocess, wall
clock, with ``NUMBA_CACHE_DIR`` pointing at a folder of this run:

- ``cold``: an empty cache (every kernel compiled during the mission);
- ``first``: the same empty start, but ``python -m lsrc_env.warmup`` (what ``make install``
  runs) first: the first ``make run`` after an install; the warm-up's own time is printed;
- ``warm``: the cache filled by an earlier run (a second ``make run``).

Medians over ``--repeats`` (each repeat has its own empty cache folder). With
``--frames``, also the frame rate of ``render()`` in ``rgb_array`` mode (the default env,
medians over 200 frames after 50 steps). Last line ``RESULT cold_s=… first_s=… warm_s=…``
(and ``frames_per_s=…``).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/startup.py [--repeats 3] [--frames]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

from _harness import median, parse_args, pin_threads, result

MISSION = [sys.executable, "-m", "lsrc_env.cli", "mission", "--config", "white_sands",
           "--no-figures"]


def _timed(cmd: list[str], cache: str, cwd: str) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=cwd, check=True, capture_output=True)
    return time.perf_counter() - t0


def frames_per_s(frames: int = 200) -> float:
    """Median rate of ``render()`` (rgb_array) on the default env after 50 random steps."""
    import numpy as np

    from lsrc_env import scout_rover_v0

    env = scout_rover_v0.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    env.render()
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        env.render()
        times.append(time.perf_counter() - t0)
    return 1.0 / median(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3, help="repeats (default 3)")
    p.add_argument("--frames", action="store_true", help="also time render()")
    args = parse_args(p, quick={"repeats": 1})
    pin_threads(1)
    cold, first, warm, warmup = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            out = os.path.join(tmp, f"out{k}")
            cache_a, cache_b = os.path.join(tmp, f"a{k}"), os.path.join(tmp, f"b{k}")
            cold.append(_timed([*MISSION, "--out", out], cache_a, tmp))
            warm.append(_timed([*MISSION, "--out", out], cache_a, tmp))
            warmup.append(_timed([sys.executable, "-m", "lsrc_env.warmup"], cache_b, tmp))
            first.append(_timed([*MISSION, "--out", out], cache_b, tmp))
    print(f"main job (lsrc mission --config white_sands --no-figures), wall clock, medians of "
          f"{args.repeats}:")
    print(f"  cold (no cache)                  {median(cold):6.1f} s")
    print(f"  first after the install warm-up  {median(first):6.1f} s  (warm-up itself "
          f"{median(warmup):.1f} s, at install)")
    print(f"  warm (second run)                {median(warm):6.1f} s")
    fields = dict(cold_s=median(cold), first_s=median(first), warm_s=median(warm))
    if args.frames:
        fps = frames_per_s()
        print(f"render(): {fps:.0f} frames/s (rgb_array, default env)")
        fields["frames_per_s"] = fps
    result(**fields)


if __name__ == "__main__":
    main()

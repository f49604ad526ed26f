"""Frames per second of ``render()`` (rgb_array) against MPE2's ``simple_spread``, and the
main job's cold and warm start, in one run.

**Frames.** What is timed is what a viewer or a video recorder sees: ``env.step`` (not
timed) with uniform random actions drawn before the loop, then one timed ``env.render()``.
Each round resets (``seed``), takes ``--lead`` steps rendered but not timed (mid-episode:
the maps hold footsteps, the trails are long), then times ``--frames`` steps (resetting
if an episode ends). Rows:

- ``scout_rover_v0`` default (``parallel_env()``: White Sands, 1 trot scout, 1 wheeled
  rover; 656 × 816 frames at the default 240-pixel panels): the scout measures at most
  steps, so most frames recolour the map cells whose colour changed;
- the same with 2 rovers (one more P(stuck) panel);
- the default env rendered again without a step (the cached frame: copy, markers);
- ``mpe2.simple_spread_vN`` (N = 3, continuous; the newest vN installed, 700 × 700 frames
  drawn with pygame) in ``render_mode="rgb_array"``, the baseline.

Rounds interleave the rows, so load from other processes hits all of them alike; the
table gives medians over ``--repeats`` rounds of wall-clock and of process CPU time (the
second is what a shared machine distorts least), and the first frame of a fresh env (the
static matplotlib background is drawn then, once per layout). BLAS/OpenMP pinned to one
thread.

**Start.** ``lsrc mission --no-figures`` (the main job, default config) in a fresh
subprocess, wall clock: ``cold`` with an empty ``NUMBA_CACHE_DIR`` (a folder of this run:
every numba kernel compiled), then ``warm`` again with the cache that run filled; medians
over ``--start-repeats`` (each with its own empty cache; 0 skips them).

Last line ``RESULT frames_per_s=… mpe2_frames_per_s=… cold_s=… warm_s=… cpu_frames_per_s=…
ratio_vs_mpe2=… first_frame_ms=… mpe2_env=…`` (frames: wall clock, default env).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/render_speed.py [--frames 200] [--repeats 5]
        [--lead 50] [--start-repeats 2] [--quick]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _harness import median, parse_args, pin_threads, result, versions
from env_throughput import simple_spread

DEFAULT = "scout_rover_v0 default (1 scout, 1 rover)"
TWO = "scout_rover_v0 1 scout + 2 rovers"
AGAIN = "scout_rover_v0 default, rendered again"
MPE = "mpe2 simple_spread N=3 (pygame)"


def _make(name: str):
    if name == MPE:
        return simple_spread()[0].parallel_env(N=3, continuous_actions=True,
                                               render_mode="rgb_array")
    from lsrc_env import scout_rover_v0

    rovers = {"rovers": [{"type": "wheeled"}, {"type": "wheeled"}]} if name == TWO else None
    return scout_rover_v0.parallel_env(overrides=rovers, render_mode="rgb_array")


def _actions(env, steps: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    return [{a: rng.uniform(s.low, s.high).astype(np.float32) for a, s in spaces.items()}
            for _ in range(steps)]


def _round(env, actions: list[dict], seed: int, again: bool, lead: int
           ) -> tuple[float, float]:
    """(wall s, CPU s) per frame: the means over the renders after the first ``lead``
    steps (rendered, not timed)."""
    env.reset(seed=seed)
    env.render()
    wall = cpu = 0.0
    for k, act in enumerate(actions):
        if not env.agents:
            env.reset()
        env.step({a: act[a] for a in env.agents})
        if again:
            env.render()
        if k < lead:
            env.render()
            continue
        w0, c0 = time.perf_counter(), time.process_time()
        frame = env.render()
        wall += time.perf_counter() - w0
        cpu += time.process_time() - c0
    assert frame.dtype == np.uint8 and frame.ndim == 3
    timed = len(actions) - lead
    return wall / timed, cpu / timed


MISSION = [sys.executable, "-m", "lsrc_env.cli", "mission", "--no-figures"]


def _mission_s(cache: str, out: str, cwd: str) -> float:
    """Wall time of the main job in a fresh subprocess with numba's cache in ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    run = subprocess.run([*MISSION, "--out", out], env=env, cwd=cwd, capture_output=True,
                         text=True)
    elapsed = time.perf_counter() - t0
    if run.returncode != 0:
        raise RuntimeError(f"{' '.join(MISSION[2:])} failed ({run.returncode}):\n"
                           f"{run.stderr[-2000:]}")
    return elapsed


def _start_s(repeats: int) -> tuple[float, float]:
    """Medians (cold s, warm s) of the main job: empty numba cache, then the same again."""
    cold, warm = [], []
    with tempfile.TemporaryDirectory(prefix="render_speed_") as tmp:
        for k in range(repeats):
            cache, out = os.path.join(tmp, f"numba{k}"), os.path.join(tmp, f"out{k}")
            cold.append(_mission_s(cache, out, tmp))
            warm.append(_mission_s(cache, out, tmp))
    return median(cold), median(warm)


def _first_frame_s(name: str) -> tuple[float, tuple[int, ...]]:
    env = _make(name)
    env.reset(seed=0)
    t0 = time.perf_counter()
    frame = env.render()
    return time.perf_counter() - t0, frame.shape


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=200, help="timed frames per round (200)")
    p.add_argument("--repeats", type=int, default=5, help="rounds (default 5)")
    p.add_argument("--lead", type=int, default=50,
                   help="steps rendered but not timed at the start of a round (50)")
    p.add_argument("--start-repeats", type=int, default=2,
                   help="cold/warm runs of the main job (default 2; 0 skips them)")
    args = parse_args(p, quick={"frames": 60, "repeats": 2, "start_repeats": 1})
    for name in ("frames", "repeats"):
        if getattr(args, name) < 1:
            p.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.lead < 0 or args.start_repeats < 0:
        p.error(f"--lead and --start-repeats must be >= 0, got {args.lead}, "
                f"{args.start_repeats}")
    pin_threads(1)
    module = simple_spread()[1]
    print(f"{versions('mpe2', 'pygame-ce', 'matplotlib', 'numpy')}; baseline mpe2.{module}")
    names = [DEFAULT, TWO, AGAIN, MPE]
    first = {n: _first_frame_s(n) for n in (DEFAULT, TWO, MPE)}  # also warms imports up
    envs = {n: _make(n) for n in names}
    for n, env in envs.items():
        _round(env, _actions(env, 10, 99), 99, n == AGAIN, 0)  # warm-up: caches, layouts
    times: dict[str, tuple[list[float], list[float]]] = {n: ([], []) for n in names}
    for k in range(args.repeats):
        for n in names if k % 2 == 0 else names[::-1]:
            env = envs[n]
            wall, cpu = _round(env, _actions(env, args.lead + args.frames, k), k,
                               n == AGAIN, args.lead)
            times[n][0].append(wall)
            times[n][1].append(cpu)
    fps = {n: (1.0 / median(w), 1.0 / median(c)) for n, (w, c) in times.items()}
    print(f"render(), rgb_array, after each step from step {args.lead}; medians of "
          f"{args.repeats} rounds of {args.frames} frames")
    print(f"{'':44s} {'frame':>10s} {'frames/s':>9s} {'CPU f/s':>8s} {'vs mpe2':>8s} "
          f"{'first ms':>9s}")
    for n in names:
        shape = first.get(n, first[DEFAULT])[1]
        first_ms = f"{1e3 * first[n][0]:9.0f}" if n in first else f"{'':9s}"
        print(f"{n:44s} {shape[0]:4d} x {shape[1]:3d} {fps[n][0]:9.0f} {fps[n][1]:8.0f} "
              f"{fps[n][0] / fps[MPE][0]:8.2f} {first_ms}")
    cold = warm = float("nan")
    if args.start_repeats:
        cold, warm = _start_s(args.start_repeats)
        print(f"main job ({' '.join(MISSION[3:])}, fresh subprocess), wall clock, medians "
              f"of {args.start_repeats}: cold (empty numba cache) {cold:.1f} s, warm "
              f"{warm:.1f} s")
    result(frames_per_s=fps[DEFAULT][0], mpe2_frames_per_s=fps[MPE][0], cold_s=cold,
           warm_s=warm, cpu_frames_per_s=fps[DEFAULT][1],
           ratio_vs_mpe2=fps[DEFAULT][0] / fps[MPE][0],
           first_frame_ms=1e3 * first[DEFAULT][0], mpe2_env=module)


if __name__ == "__main__":
    main()

"""Steps per second of ``scout_rover_v0`` against MPE2's ``simple_spread_v3``, in one run.

Each configuration runs seeded random actions for ``--steps`` environment steps (resetting
when an episode ends) and the table reports the median over ``--repeats`` rounds; rounds
interleave the configurations, so load from other processes hits all of them alike. The
ratio column is steps/s relative to ``simple_spread_v3`` (N=3, continuous actions).

``--src DIR`` additionally times the scout-rover env of another checkout (e.g. the previous
commit unpacked with ``git archive HEAD~1 | tar -x -C DIR``) in a subprocess, so an
optimisation is measured before/after in the same run.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/env_throughput.py [--steps 400] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

SCOUT_ROVER = {
    "scout_rover 1 scout + 1 rover": None,
    "scout_rover 1 scout + 2 rovers": {"rovers": [{"type": "wheeled", "payload_kg": 60.0},
                                                  {"type": "rhex", "payload_kg": 40.0}]},
}


def _time_steps(env, steps: int, seed: int) -> float:
    """Wall time of ``steps`` parallel steps with seeded uniform random actions."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    t0 = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step({a: rng.uniform(spaces[a].low, spaces[a].high).astype(np.float32)
                  for a in env.agents})
    return time.perf_counter() - t0


class _GymAsParallel:
    """A single-agent Gymnasium env behind the two parallel-API calls the timer uses."""

    def __init__(self, env) -> None:
        self.env, self.agents, self.possible_agents = env, [], ["agent"]

    def action_space(self, agent: str):
        return self.env.action_space

    def reset(self, seed: int | None = None):
        self.agents = ["agent"]
        return self.env.reset(seed=seed)

    def step(self, actions: dict):
        out = self.env.step(actions["agent"])
        if out[2] or out[3]:
            self.agents = []
        return out


def _make(name: str):
    if name == "mpe2 simple_spread_v3 N=3":
        from mpe2 import simple_spread_v3

        return simple_spread_v3.parallel_env(N=3, continuous_actions=True, max_cycles=100)
    if name == GYM_SCOUT:
        from lsrc_env.gym_views import ScoutCoverageEnv

        return _GymAsParallel(ScoutCoverageEnv(max_episode_steps=1000))
    from lsrc_env import scout_rover_v0

    return scout_rover_v0.parallel_env(overrides=SCOUT_ROVER[name], max_cycles=1000)


GYM_SCOUT = "gymnasium lsrc/ScoutCoverage-v0"


def _worker(names: list[str], steps: int, repeats: int) -> dict[str, list[float]]:
    envs = {n: _make(n) for n in names}
    for env in envs.values():  # warm-up: imports, cached tables, first allocations
        _time_steps(env, 20, seed=99)
    out: dict[str, list[float]] = {n: [] for n in names}
    for r in range(repeats):
        for n, env in envs.items():
            out[n].append(steps / _time_steps(env, steps, seed=r))
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=400, help="steps per round (default 400)")
    p.add_argument("--repeats", type=int, default=5, help="rounds (default 5)")
    p.add_argument("--src", default=None, help="another checkout to time as 'before'")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    names = ["mpe2 simple_spread_v3 N=3", *SCOUT_ROVER, GYM_SCOUT]
    if args.worker:
        print(json.dumps(_worker(list(SCOUT_ROVER), args.steps, args.repeats)))
        return
    before: dict[str, list[float]] = {}
    if args.src:
        env = {**os.environ, "PYTHONPATH": args.src}
        res = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker",
                              "--steps", str(args.steps), "--repeats", str(args.repeats)],
                             env=env, cwd=args.src, capture_output=True, text=True, check=True)
        before = {f"{k} (before)": v for k, v in json.loads(res.stdout).items()}
    now = _worker(names, args.steps, args.repeats)
    rows = {**now, **before}
    base = statistics.median(now[names[0]])
    print(f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, "
          f"{args.steps} steps x {args.repeats} rounds, medians")
    print(f"{'environment':<42} {'steps/s':>9} {'ratio':>7}")
    for n, v in rows.items():
        med = statistics.median(v)
        print(f"{n:<42} {med:>9.0f} {med / base:>7.3f}")


if __name__ == "__main__":
    main()

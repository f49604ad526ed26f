"""Per-stage costs of one ``scout_rover_v0`` step, and whether two checkouts' episodes agree.

What ``benchmarks/env_throughput.py`` measures as a whole, split into the stages an
optimisation round changes, timed in situ: the default env with 2 wheeled rovers (the
throughput benchmark's env) after 30 steps, each stage called ``--calls`` times, median of
``--repeats`` repeats, hot cache:

* ``refresh``: the observation layers after a footstep (``_refresh_maps`` with the maps marked
  changed);
* ``ground read``: the true ground at a step's 3 points (1 footstep, 2 rovers);
* ``gp add``: one footstep into a fresh strength + fitness mapper on the env's grid, averaged
  over its first 120 footsteps;
* ``observe``: one rover's and the scout's observation; ``move rover``: one rover's step;
* ``validate``: the three agents' actions; ``sense``: one footstep's simulated press, noise
  and fit (``measure_ground``, the scout's gait, 0.8 N/cm³, no crust);
* ``step``: process CPU time per step of whole 400-step rounds with random actions (median
  of 15 rounds).

``--src DIR`` runs the same in a subprocess on another checkout (e.g. an earlier commit
unpacked with ``git archive REV | tar -x -C DIR``) and prints both columns.
``--compare-episodes`` (with ``--src``) also records 24 episodes × 300 steps in both trees
(White Sands with 2 wheeled rovers and the default rover, Ames LHS-1 with an RHex, and every
other shipped environment config: ames_lhs1, ames_chrono, procedural, pockets, team; seeds
0–2; random actions from one generator) and prints how many values (observations, rewards,
final states) were compared and how many differ.

Threads: BLAS/OpenMP pinned to 1 (``lsrc_env.limit_blas_threads``).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/env_stages.py [--src DIR [--compare-episodes]]
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
import timeit

import numpy as np

from _harness import result

TWO_ROVERS = {"rovers": [{"type": "wheeled"}, {"type": "wheeled"}]}
EPISODE_CONFIGS = (("config", TWO_ROVERS), ("config", None),
                   ("overrides", {"scenario": {"name": "ames_lhs1"}, "rovers": [{"type": "rhex"}]}),
                   # Every other shipped environment config, by name.
                   ("config", "ames_lhs1"), ("config", "ames_chrono"), ("config", "procedural"),
                   ("config", "pockets"), ("config", "team"))


def _median_us(fn, calls: int, repeats: int) -> float:
    return statistics.median(timeit.repeat(fn, number=calls, repeat=repeats)) / calls * 1e6


def measure(calls: int, repeats: int) -> dict[str, float]:
    """Stage costs [µs] of the checkout this process imports."""
    from lsrc_env import limit_blas_threads, scout_rover_v0
    from lsrc_env.mapping.maps import StrengthMapper
    from lsrc_env.sensing.footstep import SPIRIT_TOE, measure_ground

    limit_blas_threads()
    env = scout_rover_v0.parallel_env(config=TWO_ROVERS)
    env.reset(seed=0)
    core = env.core
    for _ in range(30):
        env.step({a: np.array([0.1, 0.1]) for a in env.agents})
    act = np.array([0.01, 0.01])
    points = np.array([[1.0, 2.0], [2.0, 3.0], [3.0, 3.0]])
    alpha, none = np.array([0.8]), np.zeros(1)  # one footstep's ground, no crust

    # The stages by their name in this tree or in the tree before the rovers' bookkeeping
    # moved into the dynamics (``--src`` may point at either).
    refresh = core.belief.refresh
    # The episode's own generator in trees before the counter-based noise (lsrc_env.random).
    rng_sensor = getattr(core.episode, "rng_sensor", None) or np.random.default_rng(0)
    under = core.read_ground(np.array(core.rover_dynamics.contact_points(core.episode.rovers[0],
                                                                         0)))
    if callable(core._drive):  # the core kept the rovers' bookkeeping
        def move_rover():
            core._drive(0, act, 0.5, under)

        def validate():
            core._validate_actions({a: act for a in core.agent_names}, core.agent_names)
    else:
        from lsrc_env.env.actions import check_actions

        def move_rover():
            core._drive.step(core.episode, 0, act, 0.5, core.extent, under)

        def validate():
            check_actions({a: act for a in core.agent_names}, core.agent_names, core._index)

    def read_ground():
        core.read_ground(points)

    footsteps = np.random.default_rng(0).uniform([0, 0], [10, 15], (120, 2))

    def gp_adds():
        mapper = StrengthMapper(core.episode.grid)
        for p in footsteps:
            mapper.add_measurement(p, 1.0, 0.9)

    out = {
        "refresh": _median_us(refresh, calls, repeats),
        "ground read": _median_us(read_ground, calls, repeats),
        "gp add": _median_us(gp_adds, max(1, calls // 500), repeats) / len(footsteps),
        "observe rover": _median_us(lambda: core.observe("rover_0"), calls, repeats),
        "observe scout": _median_us(lambda: core.observe("scout_0"), calls, repeats),
        "move rover": _median_us(move_rover, calls, repeats),
        "validate": _median_us(validate, calls, repeats),
        "sense": _median_us(lambda: measure_ground(alpha, none, none, rng_sensor,
                                                   gait=core.gaits[0], toe=SPIRIT_TOE),
                            calls, repeats),
    }
    env = scout_rover_v0.parallel_env(config=TWO_ROVERS)
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents}
               for _ in range(400)]

    def episode(seed: int) -> None:
        env.reset(seed=seed)
        for a in actions:
            if not env.agents:
                env.reset(seed=seed + 1000)
            env.step({k: a[k] for k in env.agents})

    episode(0)
    times = []
    for seed in range(15):
        t = time.process_time()
        episode(seed)
        times.append(time.process_time() - t)
    out["step (CPU)"] = statistics.median(times) / len(actions) * 1e6
    return out


def record_episodes(path: str) -> None:
    """Pickle the observations, rewards and final states of the comparison episodes."""
    from lsrc_env import scout_rover_v0

    records = []
    for kind, cfg in EPISODE_CONFIGS:
        env = scout_rover_v0.parallel_env(**({kind: cfg} if cfg is not None else {}))
        rng = np.random.default_rng(0)
        for seed in range(3):
            obs, _ = env.reset(seed=seed)
            rec = [obs]
            for _ in range(300):
                if not env.agents:
                    break
                o, r, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
                rec.append((o, r))
            rec.append(env.state())
            records.append(rec)
    tmp = path + ".tmp"
    with open(tmp, "wb") as fh:
        pickle.dump(records, fh)
    os.replace(tmp, path)


def _flatten(x, out: list[np.ndarray]) -> None:
    if isinstance(x, dict):
        for k in sorted(x):
            _flatten(x[k], out)
    elif isinstance(x, (tuple, list)):
        for v in x:
            _flatten(v, out)
    else:
        out.append(np.atleast_1d(np.asarray(x, dtype=float)))


def compare_episodes(path_a: str, path_b: str) -> tuple[int, int, float]:
    """``(values, unequal, max |difference|)`` of two recordings (same structure required)."""
    flat = []
    for path in (path_a, path_b):
        with open(path, "rb") as fh:
            values: list[np.ndarray] = []
            _flatten(pickle.load(fh), values)
            flat.append(values)
    if [v.shape for v in flat[0]] != [v.shape for v in flat[1]]:
        raise SystemExit("the recordings differ in structure (episode lengths or agents)")
    a, b = (np.concatenate(v) for v in flat)
    return a.size, int(np.count_nonzero(a != b)), float(np.max(np.abs(a - b)))


def _worker(args: argparse.Namespace) -> None:
    result = measure(args.calls, args.repeats)
    if args.record:
        record_episodes(args.record)
    print(json.dumps(result))


def _run_src(src: str, args: argparse.Namespace, record: str | None) -> dict[str, float]:
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--calls", str(args.calls),
           "--repeats", str(args.repeats)] + (["--record", record] if record else [])
    out = subprocess.run(cmd, env={**os.environ, "PYTHONPATH": src}, cwd=src, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--src", default=None, help="another checkout, timed as 'other'")
    p.add_argument("--compare-episodes", action="store_true",
                   help="with --src: compare recorded episodes of both trees")
    p.add_argument("--calls", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--record", default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.compare_episodes and not args.src:
        p.error("--compare-episodes needs --src")
    if args.worker:
        _worker(args)
        return
    from _harness import pin_threads

    pin_threads(1)
    print(f"medians of {args.repeats} repeats")
    with tempfile.TemporaryDirectory() as tmp:
        mine_rec = os.path.join(tmp, "this.pkl") if args.compare_episodes else None
        other_rec = os.path.join(tmp, "other.pkl") if args.compare_episodes else None
        other = _run_src(args.src, args, other_rec) if args.src else None
        here = _run_src(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), args,
                        mine_rec)
        print(f"{'stage':16s} {'this tree µs':>13s}" + (f" {'other µs':>9s} {'other/this':>10s}"
                                                         if other else ""))
        for stage, us in here.items():
            line = f"{stage:16s} {us:13.1f}"
            if other:
                line += f" {other[stage]:9.1f} {other[stage] / us:10.2f}"
            print(line)
        fields = {"step_cpu_us": here["step (CPU)"]}
        if other:
            fields["step_cpu_ratio_other_this"] = other["step (CPU)"] / here["step (CPU)"]
        if args.compare_episodes:
            n, unequal, maxdiff = compare_episodes(other_rec, mine_rec)
            fields |= {"episode_values": n, "unequal": unequal, "max_abs_diff": f"{maxdiff:.3g}"}
        result(**fields)


if __name__ == "__main__":
    main()

"""N ScoutCoverage fields stepped by the batched engine vs N single envs, N = 1 … 1,024.

Contenders, over whole episodes (next-step autoreset, so every field runs its episodes to the
end and starts new ones) on the shipped coverage field (White Sands, 10 m × 15 m, map 40 × 60
cells at 0.25 m) with a 10 m scout budget (about 40 footsteps and 50-80 steps an episode:
the exact maps of N = 1,024 fields fit the memory limit; the shipped 400 m budget needs 21 MiB
of factors per field, see ``docs/batched.md``), uniform random actions in the unit square:

- ``lsrc_exact_<N>``: :class:`~lsrc_env.views.vector.ScoutCoverageVectorEnv` ``(N)``, the
  batched engine with exact kriging of every field (BatchedGP, numpy backend), one call per
  stage over the N fields, field-steps per second;
- ``single``: independent :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` instances
  stepped one after another (what N single envs cost: N times one env), field-steps per
  second (min(N, 16) envs are timed; the rate does not depend on N);
- ``glue``: the engine's time per field-step outside the map update and the autoresets
  (walk, ground read, press and fit, localisation, layers, rewards, windows and the vector
  API), measured in the same runs by timing ``engine.maps.update`` and
  ``engine.reset_fields``; ``reset``: the autoresets' time per field-step (drawing each new
  field from the scenario generator, per field Python: not batched);
- VMAS ``sampling`` (``vmas.make_env("sampling", num_envs=N)``, random actions) only if
  ``vmas`` is importable; skipped otherwise (it is not a dependency).

Interleaved rounds (every contender at every N once per round), medians over rounds, one
thread. The last line is ``RESULT lsrc_exact_1=… lsrc_exact_16=… … single_env_steps_per_s=…
glue_us_per_field_step=… reset_us_per_field_step=… speedup_<N>=…`` (field-steps/s; glue
and reset in µs per field-step at the largest N).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/vector_scale.py [--quick]`` (about 3
minutes on one thread; ``--quick``: N = 1, 16, 64 and one short round, to see that it runs).
"""

from __future__ import annotations

import argparse
import importlib.util
import time

import numpy as np

from _harness import median, parse_args, pin_threads, result, versions
from lsrc_env.batched.engine import BatchedScoutCoverage
from lsrc_env.errors import TooLargeError, format_bytes
from lsrc_env.views.gymnasium import ScoutCoverageEnv
from lsrc_env.views.vector import ScoutCoverageVectorEnv

KWARGS = dict(overrides={"scouts": [{"budget_m": 10.0}]})
SINGLE_MAX = 16


def _timed(obj, name: str, spent: list, slot: int) -> None:
    """Wrap ``obj.name`` to add its wall time to ``spent[slot]``."""
    fn = getattr(obj, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[slot] += time.perf_counter() - t0

    setattr(obj, name, timed)


def time_vector(n: int, steps: int, seed: int) -> tuple[float, float, float]:
    """(field-steps/s, µs per field-step outside the map update and the autoresets, µs per
    field-step in autoresets) of the vector env."""
    vec = ScoutCoverageVectorEnv(n, **KWARGS, backend="batched")
    spent = [0.0, 0.0]
    _timed(vec.engine.maps, "update", spent, 0)
    _timed(vec.engine, "reset_fields", spent, 1)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    vec.reset(seed=seed)
    vec.step(actions[0])  # warm
    spent[:] = [0.0, 0.0]
    t0 = time.perf_counter()
    for act in actions[1:]:
        vec.step(act)
    wall = time.perf_counter() - t0
    field_steps = n * (steps - 1)
    return (field_steps / wall, (wall - sum(spent)) / field_steps * 1e6,
            spent[1] / field_steps * 1e6)


def time_singles(n: int, steps: int, seed: int) -> float:
    """Field-steps/s of min(n, SINGLE_MAX) single envs stepped one after another."""
    k = min(n, SINGLE_MAX)
    envs = [ScoutCoverageEnv(**KWARGS) for _ in range(k)]
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, k, 2)).astype(np.float32)
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    t0 = time.perf_counter()
    for act in actions:
        for i, env in enumerate(envs):
            _, _, term, trunc, _ = env.step(act[i])
            if term or trunc:
                env.reset()
    return k * steps / (time.perf_counter() - t0)


def time_vmas(n: int, steps: int) -> float | None:
    """Env-steps/s of VMAS's ``sampling`` scenario (None if vmas is not importable)."""
    if importlib.util.find_spec("vmas") is None:
        return None
    import torch
    import vmas

    env = vmas.make_env("sampling", num_envs=n, device="cpu", continuous_actions=True)
    env.reset()
    acts = [torch.rand(n, 2) * 2 - 1 for _ in env.agents]
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(acts)
    return n * steps / (time.perf_counter() - t0)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 64, 256, 1024])
    parser.add_argument("--steps", type=int, default=150, help="steps per timed run")
    parser.add_argument("--rounds", type=int, default=3)
    args = parse_args(parser, argv, quick=dict(sizes=[1, 16, 64], steps=40, rounds=1))
    pin_threads(1)
    print(versions("numpy", "numba", "gymnasium"))
    sizes = []
    for n in args.sizes:
        try:
            probe = BatchedScoutCoverage(n, **KWARGS)
        except TooLargeError as err:
            print(f"N = {n}: skipped ({err})")
            continue
        print(f"N = {n}: estimated memory {format_bytes(probe.estimate_bytes())}, "
              f"n_max = {probe.capacity} footsteps")
        del probe
        sizes.append(n)
    # Warm the compiled kernels outside the timing.
    time_vector(2, 5, 0)
    time_singles(1, 5, 0)
    runs: dict[str, dict[int, list[float]]] = {k: {n: [] for n in sizes}
                                               for k in ("vector", "glue", "reset", "single",
                                                         "vmas")}
    t_start = time.perf_counter()
    for r in range(args.rounds):
        for n in sizes:
            rate, glue, reset = time_vector(n, args.steps, 100 + r)
            runs["vector"][n].append(rate)
            runs["glue"][n].append(glue)
            runs["reset"][n].append(reset)
            runs["single"][n].append(time_singles(n, args.steps, 100 + r))
            vm = time_vmas(n, args.steps)
            if vm is not None:
                runs["vmas"][n].append(vm)
        print(f"round {r + 1}/{args.rounds} done ({time.perf_counter() - t_start:.0f} s)")
    if not any(runs["vmas"].values()):
        print("VMAS: not importable, skipped")
    print(f"\n{'N':>6} {'lsrc exact [field-steps/s]':>27} {'N single envs':>14} "
          f"{'speed-up':>9} {'glue [us/field-step]':>21} {'reset [us/field-step]':>22} "
          f"{'VMAS sampling':>14}")
    values: dict[str, object] = {}
    singles = [v for n in sizes for v in runs["single"][n]]
    for n in sizes:
        vec, single = median(runs["vector"][n]), median(runs["single"][n])
        vm = median(runs["vmas"][n]) if runs["vmas"][n] else None
        print(f"{n:>6} {vec:>27.0f} {single:>14.0f} {vec / single:>9.2f} "
              f"{median(runs['glue'][n]):>21.1f} {median(runs['reset'][n]):>22.1f} "
              f"{'-' if vm is None else f'{vm:.0f}':>14}")
        values[f"lsrc_exact_{n}"] = round(vec, 1)
    values["single_env_steps_per_s"] = round(median(singles), 1)
    values["glue_us_per_field_step"] = round(median(runs["glue"][sizes[-1]]), 2)
    values["reset_us_per_field_step"] = round(median(runs["reset"][sizes[-1]]), 2)
    for n in sizes:
        values[f"speedup_{n}"] = round(median(runs["vector"][n]) / median(runs["single"][n]),
                                       2)
    print(f"\n(medians of {args.rounds} interleaved rounds, {args.steps} steps each; glue at "
          f"N = {sizes[-1]}; total {time.perf_counter() - t_start:.0f} s)")
    result(**values)


if __name__ == "__main__":
    main()

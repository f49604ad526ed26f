"""Cost of one footstep and memory of the map, exact vs local kriging, by field size.

The same walk on every field: 0.5 m lanes, a footstep every 0.25 m, over the 9 m x 9 m
square [0.5, 9.5]² in a corner of the field (648 footsteps, 8 per m², the densest walk the
package ships). The first ``PRELOAD`` footsteps go in as one batch, the rest one by one as
the environment adds them (``add_point`` / ``add_point_local`` on the strength and fitness
GPs of a :class:`~lsrc_env.mapping.maps.StrengthMapper`, the fitness GP with its own
settings); each of those is timed, and the table reports the median [µs].

Fields: 10 m and 100 m squares on the environment's 0.25 m grid for both methods; the 1 km
square only for the local method and on a 1 m grid (16 million cells at 0.25 m would hold
256-384 MB of maps per GP; the exact GP would need its (n, G) update over a million cells per
footstep), with the 100 m field on the same 1 m grid beside it for comparison.

Memory columns: ``tiles`` is what the footsteps add to the local GPs (their tiles'
factors, weights and kernel tables: the RESULT's ``local_bytes``); ``maps`` the grid
arrays every model holds (the mean weights and variance, O(G)); for the exact GPs the
arrays they hold (factor, tables, grid copy and maps). ``max|dmean|`` is the local map's
largest difference from the exact one after the walk [N/cm³] (where both were run).

The second table is the whole environment on the shipped configs of each size:
``procedural`` (10 m, exact mapper), ``procedural_100m`` and ``procedural_1km`` (local mapper;
docs/big_fields.md). The scout walks a boustrophedon of 1 m lanes over a 30 m x 10 m region from
its start (clipped to the field) while the rover waits; ``ENV_STEPS`` steps after
``ENV_WARMUP`` are timed, each a :meth:`~lsrc_env.env.core.ScoutRoverCore.step` and an
observation of every agent, and the table gives the median [µs] over all of them (the
RESULT's ``env_step_us``; most steps map a footstep), the mean, the mean of the steps that
mapped one, and the reset [s]. ``env MB`` is
the peak traced memory (tracemalloc) of building the env, a reset and 100 of those steps, in a
separate pass; ``estimate MB`` is :func:`lsrc_env.config.episode_bytes`, what the memory guard
checks.

BLAS and OpenMP pinned to one thread (``_harness.pin_threads``). The last line is
``RESULT local_us_10m=… local_us_100m=… local_us_1km=… exact_us_10m=… exact_us_100m=…
local_bytes_10m=… local_bytes_1km=… env_step_us_10m=… env_step_us_100m=… env_step_us_1km=…
env_bytes_10m=… env_bytes_100m=… env_bytes_1km=…``.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/field_scale.py`` (about two minutes).
"""

from __future__ import annotations

import time
import tracemalloc
from types import SimpleNamespace

import numpy as np

from _harness import median, pin_threads, result, versions
from lsrc_env.agents.boustrophedon import BoustrophedonScout
from lsrc_env.config import episode_bytes
from lsrc_env.env.core import ScoutRoverCore
from lsrc_env.mapping.gp import IncrementalGP
from lsrc_env.mapping.local import LocalGP
from lsrc_env.mapping.maps import MapGrid, StrengthMapper

PRELOAD = 600
FIELDS = (  # (label, side [m], grid resolution [m], methods)
    ("10m", 10.0, 0.25, ("exact", "local")),
    ("100m", 100.0, 0.25, ("exact", "local")),
    ("100m@1m", 100.0, 1.0, ("local",)),
    ("1km@1m", 1000.0, 1.0, ("local",)),
)
ENV_CONFIGS = (("10m", "procedural"), ("100m", "procedural_100m"), ("1km", "procedural_1km"))
# 420 steps of 0.2 m: 84 m, inside the 10 m field's 99 m boustrophedon (the scout walks on).
ENV_WARMUP, ENV_STEPS = 20, 400


def walk() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, 2) footsteps, their strengths [N/cm³] and R² (seeded)."""
    rng = np.random.default_rng(0)
    pts = []
    for j, y in enumerate(np.arange(0.75, 9.5, 0.5)):
        xs = np.arange(0.625, 9.5, 0.25)
        pts.append(np.column_stack([xs[::-1] if j % 2 else xs, np.full(xs.size, y)]))
    pts = np.vstack(pts) + rng.normal(0.0, 0.02, (sum(p.shape[0] for p in pts), 2))
    alpha = 3.0 + 2.0 * np.sign(np.sin(0.7 * pts[:, 0])) + rng.normal(0.0, 0.3, len(pts))
    return pts, alpha, rng.uniform(0.5, 1.0, len(pts))


def held_bytes(gp: IncrementalGP | LocalGP) -> tuple[int, int]:
    """``(footstep storage, grid maps)`` of one GP [bytes]."""
    if isinstance(gp, LocalGP):
        return gp.tile_bytes(), gp.map_bytes()
    arrays = [v for v in vars(gp).values() if isinstance(v, np.ndarray)]
    return int(sum(a.nbytes for a in arrays)), 0


def run(side_m: float, res_m: float, method: str) -> dict:
    pts, alpha, r2 = walk()
    grid = MapGrid.from_extent(0.0, side_m, 0.0, side_m, res_m)
    mapper = StrengthMapper(grid, prior_mean=2.0, method=method)
    mapper.add_measurements(pts[:PRELOAD], alpha[:PRELOAD], r2[:PRELOAD])
    times = []
    for i in range(PRELOAD, len(pts)):
        t0 = time.perf_counter()
        mapper.add_measurement(pts[i], alpha[i], r2[i])
        times.append(time.perf_counter() - t0)
    store, maps = (sum(v) for v in zip(held_bytes(mapper.alpha_gp),
                                       held_bytes(mapper.fitness_gp)))
    return {"us": 1e6 * median(times), "store": store, "maps": maps, "cells": grid.size,
            "mean": mapper.mean_map(), "n": mapper.n_measurements,
            "tiles": getattr(mapper.alpha_gp, "tile_count", "-")}


def _env_walk(core: ScoutRoverCore):
    """A function doing one env step of the scout's boustrophedon (rovers waiting) and an
    observation of every agent; returns whether the step mapped a footstep."""
    core.reset(seed=1)
    x0, y0 = core.scout_state("scout_0").pos_m
    xmin, xmax, ymin, ymax = core.extent
    region = (max(x0, xmin + 0.5), min(x0 + 30.0, xmax - 0.5),
              max(y0, ymin + 0.5), min(y0 + 10.0, ymax - 0.5))
    scout = BoustrophedonScout(region, 1.0, along="x",
                               max_step_m=core.gaits[0].speed_mps * core.cfg.limits.dt_s)
    axes = SimpleNamespace(x_m=core.episode.grid.x_m, y_m=core.episode.grid.y_m)
    obs = {a: core.observe(a) for a in core.agent_names}
    wait = np.zeros(2, np.float32)

    def step() -> bool:
        n = core.episode.mapper.n_measurements
        acts = {a: wait for a in core.rover_names}
        acts["scout_0"] = scout.act(obs["scout_0"], axes).astype(np.float32)
        core.step(acts)
        for a in core.agent_names:
            obs[a] = core.observe(a)
        return core.episode.mapper.n_measurements > n

    return step


def run_env(config: str) -> dict:
    """Mean step cost [µs], reset [s] and peak traced memory [bytes] of the env on
    ``config``."""
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    core = ScoutRoverCore(config)
    step = _env_walk(core)
    for _ in range(100):
        step()
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    del core, step
    core = ScoutRoverCore(config)
    t0 = time.perf_counter()
    step = _env_walk(core)
    reset_s = time.perf_counter() - t0
    for _ in range(ENV_WARMUP):
        step()
    times, mapped = [], []
    for _ in range(ENV_STEPS):
        t0 = time.perf_counter()
        mapped.append(step())
        times.append(time.perf_counter() - t0)
    times, mapped = np.array(times), np.array(mapped)
    if mapped.mean() < 0.7:  # a footstep every 0.25 m at 0.2 m a step: ~80 %
        raise RuntimeError(f"{config}: only {mapped.mean():.0%} of the timed steps mapped a "
                           "footstep (the walk ended early?)")
    grid = core.episode.grid
    return {"us": 1e6 * float(np.median(times)), "us_mean": 1e6 * times.mean(),
            "us_footstep": 1e6 * times[mapped].mean(),
            "reset_s": reset_s, "bytes": peak, "estimate": episode_bytes(core.cfg),
            "cells": grid.size, "field_cells": core.episode.field.alpha_ncm3.size,
            "method": core.cfg.map.method, "n": core.episode.mapper.n_measurements}


def main() -> None:
    pin_threads(1)
    print(versions("numpy", "scipy"))
    print(f"{'field':>9} {'cells':>9} {'method':>6} {'n':>4} {'tiles':>5} "
          f"{'us/footstep':>11} {'tiles/storage MB':>16} {'maps MB':>10} {'max|dmean|':>10}")
    out = {}
    for label, side, res, methods in FIELDS:
        runs = {m: run(side, res, m) for m in methods}
        for m, r in runs.items():
            maps = f"{r['maps'] / 1e6:.2f}" if m == "local" else "in storage"
            diff = (f"{np.abs(r['mean'] - runs['exact']['mean']).max():.1e}"
                    if m == "local" and "exact" in runs else "-")
            print(f"{label:>9} {r['cells']:>9} {m:>6} {r['n']:>4} {r['tiles']!s:>5} "
                  f"{r['us']:>11.0f} {r['store'] / 1e6:>16.2f} {maps:>10} "
                  f"{diff:>10}", flush=True)
            out[m, label] = r
    print()
    print(f"{'env':>16} {'field cells':>11} {'map cells':>9} {'method':>6} {'n':>4} "
          f"{'reset s':>7} {'us/step':>8} {'mean':>6} {'us/footstep-step':>16} {'env MB':>7} "
          f"{'estimate MB':>11}")
    env = {}
    for label, config in ENV_CONFIGS:
        r = env[label] = run_env(config)
        print(f"{config:>16} {r['field_cells']:>11} {r['cells']:>9} {r['method']:>6} "
              f"{r['n']:>4} {r['reset_s']:>7.2f} {r['us']:>8.0f} {r['us_mean']:>6.0f} "
              f"{r['us_footstep']:>16.0f} "
              f"{r['bytes'] / 1e6:>7.0f} {r['estimate'] / 1e6:>11.0f}", flush=True)
    result(local_us_10m=out["local", "10m"]["us"], local_us_100m=out["local", "100m"]["us"],
           local_us_1km=out["local", "1km@1m"]["us"], exact_us_10m=out["exact", "10m"]["us"],
           exact_us_100m=out["exact", "100m"]["us"],
           local_bytes_10m=out["local", "10m"]["store"],
           local_bytes_1km=out["local", "1km@1m"]["store"],
           **{f"env_step_us_{k}": env[k]["us"] for k, _ in ENV_CONFIGS},
           **{f"env_bytes_{k}": env[k]["bytes"] for k, _ in ENV_CONFIGS})


if __name__ == "__main__":
    main()

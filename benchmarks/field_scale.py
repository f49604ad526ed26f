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

BLAS and OpenMP pinned to one thread (``_harness.pin_threads``). The last line is
``RESULT local_us_10m=… local_us_100m=… local_us_1km=… exact_us_10m=… exact_us_100m=…
local_bytes_10m=… local_bytes_1km=…``.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/field_scale.py`` (about a minute).
"""

from __future__ import annotations

import time

import numpy as np

from _harness import median, pin_threads, result, versions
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
    result(local_us_10m=out["local", "10m"]["us"], local_us_100m=out["local", "100m"]["us"],
           local_us_1km=out["local", "1km@1m"]["us"], exact_us_10m=out["exact", "10m"]["us"],
           exact_us_100m=out["exact", "100m"]["us"],
           local_bytes_10m=out["local", "10m"]["store"],
           local_bytes_1km=out["local", "1km@1m"]["store"])


if __name__ == "__main__":
    main()

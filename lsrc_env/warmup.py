"""Compile the package's numba kernels ahead of use (``python -m lsrc_env.warmup``).

The kernels (footstep press and fit, GP mean, observation layers, ground reads, the
terramechanics wheel and leg steps, one or many at a time, and tables) are compiled with
``cache=True`` on their first call and cached on disk beside their modules (or in
``NUMBA_CACHE_DIR``). A first run that finds no cache spends most of its time compiling;
``make install`` runs this module once so that the first ``make run`` is as fast as the
second (``benchmarks/startup.py`` measures both). It drives a few steps of every kind of
episode: the kernels that run are the ones a user's episode runs.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["warm_up"]


def warm_up() -> float:
    """Run one short episode of each rover type and truth, and a map and a risk map; returns
    the seconds it took (compiling, or loading the cache)."""
    from lsrc_env import limit_blas_threads, scout_rover_v0
    from lsrc_env.mapping.maps import MapGrid, StrengthMapper
    from lsrc_env.risk import risk_maps
    from lsrc_env.robots import get_rover, make_vehicle

    limit_blas_threads(1)
    t0 = time.perf_counter()
    for config, truth in (("white_sands", "terramechanics"), ("ames_lhs1", "terramechanics"),
                          ("ames_lhs1", "risk_model")):
        env = scout_rover_v0.parallel_env(config, overrides={"truth": {"model": truth}},
                                          n_rovers=1)
        env.reset(seed=0)
        for _ in range(8):
            env.step({a: np.array([0.6, 0.8]) for a in env.agents})
    mapper = StrengthMapper(MapGrid.from_extent(0.0, 2.0, 0.0, 2.0, 0.1), prior_mean=1.0)
    mapper.add_measurements(np.array([[0.5, 0.5], [1.5, 1.5]]), np.array([1.0, 2.0]),
                            np.array([0.9, 0.8]))
    risk_maps(mapper.mean_map(), mapper.std_map(), get_rover("wheeled", 20.0))
    # The team batch steps every field's rovers of a slot in one call (advance_many).
    for name in ("wheeled", "rhex"):
        vehicle = make_vehicle(name, 20.0)
        c = vehicle.n_contacts
        vehicle.advance_many(np.zeros((2, c)), np.ones((2, c)), np.full(2, 0.1), 0.2,
                             np.zeros(2))
    return time.perf_counter() - t0


def main() -> None:
    print(f"lsrc_env: numba kernels compiled or loaded from the cache in {warm_up():.1f} s")


if __name__ == "__main__":
    main()

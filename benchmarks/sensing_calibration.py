"""Print the sensing calibration tables quoted in the README (docs/notes/sensing.md).

- the Ames stiff-ground bias: Traveler truth -> simulated scout reading per class and gait;
- the calibration curve (noise-free reading against true strength);
- crusts: reading and R² with and without a brittle crust;
- cost of one footstep (simulate + estimate, and the environment's ``measure_ground``) against
  np.polyfit on the same trace, and the first footstep of the process (numba compiles the
  kernels, or loads them from its disk cache, on first use).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sensing_calibration.py``
"""

from __future__ import annotations

import time

import numpy as np

from lsrc_env import limit_blas_threads
from lsrc_env.sensing import _kernels
from lsrc_env.sensing.estimator import estimate_penetration
from lsrc_env.sensing.footstep import (
    SPIRIT_TOE,
    apparent_alpha_ncm3,
    measure_ground,
    simulate_footstep,
)

GAITS = ("crawl_n_sense", "trot_walk")
AMES = (("tamped", 5.07, "1.80 ± 0.24"), ("raked", 1.34, "1.21 ± 0.23"),
        ("sifted", 0.51, "0.60 ± 0.25"))
CURVE = (0.05, 0.1, 0.3, 0.51, 1.0, 1.34, 2.0, 3.0, 5.07, 8.38, 20.0, 100.0)
CRUSTS = ((0.3, 0.0, 0.0), (0.3, 8.0, 0.5), (1.2, 0.0, 0.0), (1.2, 10.0, 0.88),
          (1.2, 19.0, 0.88), (1.2, 40.0, 0.88), (17.0, 19.0, 0.88), (0.1, 0.0, 0.0))


def readings(alpha: float, gait: str, n: int, rng, crust=(0.0, 0.0)) -> np.ndarray:
    out = np.empty((n, 2))
    for i in range(n):
        tr = simulate_footstep(alpha, rng, gait=gait, crust_strength_ncm2=crust[0],
                               crust_thickness_cm=crust[1])
        e = estimate_penetration(tr.depth_m, tr.force_n, SPIRIT_TOE.area_cm2)
        out[i] = e.alpha_ncm3, e.r2
    return out


def _median_call(fn, *args, **kwargs) -> float:
    """Median seconds per call of ``fn(*args, **kwargs)`` over 7 repeats of 200 calls."""
    ts = []
    for _ in range(7):
        t = time.perf_counter()
        for _ in range(200):
            fn(*args, **kwargs)
        ts.append((time.perf_counter() - t) / 200)
    return float(np.median(ts))


def main() -> None:
    limit_blas_threads(1)
    t = time.perf_counter()
    tr = simulate_footstep(1.34, np.random.default_rng(0))
    estimate_penetration(tr.depth_m, tr.force_n, SPIRIT_TOE.area_cm2)
    first_s = time.perf_counter() - t
    cached = all(not k.stats.cache_misses for k in (_kernels.press_trace, _kernels.fit_press))
    rng = np.random.default_rng(0)  # the tables' draws
    print("Ames stiff-ground bias (Spirit toe, 300 noisy footsteps per cell class)")
    print(f"{'class':>7} {'truth':>6} {'paper scout':>12}  " + "  ".join(
        f"{g + ' noise-free':>24} {'simulated':>14} {'R2':>5}" for g in GAITS))
    for name, alpha, paper in AMES:
        cells = []
        for g in GAITS:
            r = readings(alpha, g, 300, rng)
            free = float(apparent_alpha_ncm3(alpha, g))
            cells.append(f"{free:>24.3f} {r[:, 0].mean():>7.2f} ± {r[:, 0].std():.3f} "
                         f"{r[:, 1].mean():>5.3f}")
        print(f"{name:>7} {alpha:>6.2f} {paper:>12}  " + "  ".join(cells))

    print("\nCalibration curve: noise-free reading [N/cm³] for true α")
    print("alpha          " + " ".join(f"{a:>6g}" for a in CURVE))
    for g in GAITS:
        print(f"{g:<14} " + " ".join(f"{v:>6.3f}" for v in apparent_alpha_ncm3(CURVE, g)))

    print("\nCrusts: mean reading and R² of 100 noisy footsteps")
    print(f"{'alpha':>6} {'crust':>6} {'h_cm':>5}  " + "  ".join(f"{g:>22}" for g in GAITS))
    for alpha, sigma, h in CRUSTS:
        cells = []
        for g in GAITS:
            r = readings(alpha, g, 100, rng, (sigma, h))
            cells.append(f"{r[:, 0].mean():>10.2f} / R2 {r[:, 1].mean():.2f}")
        print(f"{alpha:>6g} {sigma:>6g} {h:>5g}  " + "  ".join(f"{c:>22}" for c in cells))

    print("\nCost per footstep (median of 7 x 200 calls)")
    ground = np.array([1.34]), np.array([0.0]), np.array([0.0])
    for g in GAITS:
        tr = simulate_footstep(1.34, rng, gait=g)
        base = _median_call(np.polyfit, tr.depth_m, tr.force_n, 1)
        sim = _median_call(simulate_footstep, 1.34, rng, gait=g)
        est = _median_call(estimate_penetration, tr.depth_m, tr.force_n, SPIRIT_TOE.area_cm2)
        env = _median_call(measure_ground, *ground, rng, g)
        print(f"{g:<14} polyfit {1e6 * base:6.0f} us   simulate {1e6 * sim:6.0f} us "
              f"({sim / base:.1f}x)   estimate {1e6 * est:6.0f} us ({est / base:.1f}x)   "
              f"measure_ground {1e6 * env:6.0f} us ({env / base:.1f}x)   "
              f"samples {tr.t_s.size}")
    print(f"first footstep of this process: {first_s:.2f} s (numba kernels "
          f"{'loaded from the disk cache' if cached else 'compiled'})")


if __name__ == "__main__":
    main()

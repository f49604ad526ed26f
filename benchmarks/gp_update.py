"""Cost of one map update: exact incremental kriging vs a scikit-learn refit.

One "update" = add one measurement and refresh the full-grid mean and latent std on a
100 × 150 grid (G = 15,000 cells, 0.1 m over 15 m × 10 m), with n measurements already in the
model. Incremental: :class:`lsrc_env.mapping.gp.IncrementalGP` (row append to L and V).
Reference: ``GaussianProcessRegressor(ConstantKernel(5) * RBF(0.5) + WhiteKernel(0.2),
optimizer=None)`` refit on all n + 1 points, then ``predict(grid, return_std=True)``; its std
includes the white noise, so the latent std compared is sqrt(std² − 0.2).

Both sides run in the same process with BLAS and OpenMP pinned to one thread
(``_harness.pin_threads``), medians over repeats. Prior mean "running" (sklearn is fitted
on y − mean(y)). The last line is ``RESULT speedup_n1000=<float> max_abs_diff=<float>``
(max over all n, mean and std).

Run: ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/gp_update.py``
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from _harness import Stopwatch, median, pin_threads, result, speedup, versions
from lsrc_env.mapping.gp import IncrementalGP
from lsrc_env.mapping.maps import MapGrid

SIZES = (100, 500, 1000, 2000)
INC_REPEATS = 30
SK_REPEATS = {100: 5, 500: 3, 1000: 3, 2000: 2}
LENGTH_M, SIGNAL_VAR, NOISE_VAR = 0.5, 5.0, 0.2


def _per_block(n: int) -> int:
    """Incremental adds timed after each sklearn repeat at size n."""
    return -(-INC_REPEATS // SK_REPEATS[n])


def sklearn_update(xy: np.ndarray, y: np.ndarray, grid_xy: np.ndarray
                   ) -> tuple[float, np.ndarray, np.ndarray]:
    """Refit + predict; returns (seconds, mean (G,), latent std (G,))."""
    kernel = (ConstantKernel(SIGNAL_VAR, "fixed") * RBF(LENGTH_M, "fixed")
              + WhiteKernel(NOISE_VAR, "fixed"))
    with Stopwatch() as sw:
        prior = y.mean()
        gpr = GaussianProcessRegressor(kernel, optimizer=None, alpha=0.0).fit(xy, y - prior)
        mean, std = gpr.predict(grid_xy, return_std=True)
        mean += prior
    return sw.wall_s, mean, np.sqrt(np.maximum(std**2 - NOISE_VAR, 0.0))


def incremental_update(gp: IncrementalGP, xy: np.ndarray, value: float
                       ) -> tuple[float, np.ndarray, np.ndarray]:
    """Add one measurement + refresh maps; returns (seconds, mean (G,), std (G,))."""
    with Stopwatch() as sw:
        gp.add(xy, value)
        mean, std = gp.mean, gp.std
    return sw.wall_s, mean, std


def main() -> None:
    grid = MapGrid.from_extent(0.0, 15.0, 0.0, 10.0, 0.1)
    rng = np.random.default_rng(0)
    n_total = max(SIZES) + max(_per_block(n) * SK_REPEATS[n] for n in SIZES)
    xy = rng.uniform([0.0, 0.0], [15.0, 10.0], size=(n_total, 2))
    alpha = 1.2 + 0.5 * np.sin(xy[:, 0]) * np.cos(0.7 * xy[:, 1]) + rng.normal(0, 0.3, n_total)

    pin_threads(1)
    print(f"GP update benchmark: grid {grid.shape[0]} x {grid.shape[1]} (G = {grid.size}), "
          f"kernel {SIGNAL_VAR}*RBF({LENGTH_M}) + White({NOISE_VAR}), prior mean 'running'; "
          f"reference {versions('scikit-learn')}")
    print(f"{'n':>5} {'incremental ms':>15} {'sklearn ms':>11} {'speedup':>8} "
          f"{'reps inc/sk':>11} {'max|dmean|':>11} {'max|dstd|':>10}")
    gp = IncrementalGP(grid.xy, LENGTH_M, SIGNAL_VAR, NOISE_VAR, "running", capacity=n_total)
    speedups: dict[int, float] = {}
    worst = 0.0
    for n in SIZES:
        gp.add_batch(xy[gp.n:n], alpha[gp.n:n])  # the model now holds exactly xy[:n]
        t_sk, t_inc, d_mean, d_std = [], [], 0.0, 0.0
        # Interleave the two sides so that load from other processes hits both alike.
        for _ in range(SK_REPEATS[n]):
            m = gp.n + 1
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                seconds, sk_mean, sk_std = sklearn_update(xy[:m], alpha[:m], grid.xy)
            t_sk.append(seconds)
            for j in range(_per_block(n)):
                seconds, mean, std = incremental_update(gp, xy[gp.n], alpha[gp.n])
                t_inc.append(seconds)
                if j == 0:  # same m points as the sklearn refit just before
                    d_mean = max(d_mean, float(np.abs(mean - sk_mean).max()))
                    d_std = max(d_std, float(np.abs(std - sk_std).max()))
        speedups[n] = speedup(t_sk, t_inc)
        worst = max(worst, d_mean, d_std)
        print(f"{n:>5} {1e3 * median(t_inc):>15.2f} {1e3 * median(t_sk):>11.1f} "
              f"{speedups[n]:>8.1f} {len(t_inc):>5}/{len(t_sk):<5} {d_mean:>11.2e} "
              f"{d_std:>10.2e}")
    print(f"incremental: median over {INC_REPEATS} consecutive adds from n on (the model grows "
          "by one each), interleaved with the sklearn repeats; diffs compare an add with the "
          "sklearn refit on the same points")
    result(speedup_n1000=f"{speedups[1000]:.1f}", max_abs_diff=f"{worst:.3e}")


if __name__ == "__main__":
    main()

"""How well does the simulated scout's kriged map rank the 24 Ames cells of Traveler's table?

Footsteps: the ``ames_lhs1`` mission's scout (Crawl N' Sense, the config's zig-zag; the
mission's ``scouted_episode``) for seeds 0..S-1: positions where the scout believes it
stepped and its readings α̂ [N/cm³]. Per variant, the kriged map's mean over each 1 m cell
(a 5 × 5 lattice inside it) against the table's 24 values (Table A.1), as a Spearman rank
correlation:

- **in-sample**: kriged from every footstep;
- **held out**: each cell predicted from the footsteps outside it (24 folds, one per cell);
  a fitted kernel is fitted on the fold's own footsteps, so nothing of the cell it predicts
  is used. This is the score of each change.

Variants, one change at a time from the shipped map:

- ``shipped``: the paper's kernel C·RBF(l) + n, l = 0.5 m, C = 5, n = 0.2 (fixed), prior the
  running mean of the readings (the package's defaults; scikit-learn's GP, the map's mean);
- ``fitted``: the same kernel family, hyperparameters by maximum marginal likelihood;
- ``debiased``: the readings mapped back through the inverse of the crawling toe's calibration
  curve (``apparent_alpha_ncm3``, clamped to 0.02–20 N/cm³) before the fitted kriging: the
  under-reading of tamped ground undone;
- ``prior_zero``: the fitted kernel with a zero prior mean (the unexplored ground reads 0);
- ``matern``: a Matérn ν = 3/2 kernel, fitted (rougher than the RBF);
- ``anisotropic``: RBF with separate x and y length scales, fitted (the cells are prepared in
  rows);
- ``log``: kriging log α̂ (fitted), the map exp(mean) (strength is log-normal across classes).

Spearman's ρ only sees the order, so a monotone bias (the toe's saturating reading) changes
it only through the noise it amplifies; what limits the ranking is the tamped cells, which
all read 1.7–1.9 N/cm³ whatever their true 4–8 N/cm³ (the toe compliance), so their order is
noise.

BLAS/OpenMP pinned to one thread. Run:
``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/ames_ranking.py [--seeds 3] [--quick]``
(~3 min; ``--quick``: one seed). Last line: ``RESULT spearman_shipped=… spearman_fitted=…
spearman_shipped_heldout=… spearman_fitted_heldout=… best_heldout=<variant>:<rho>`` (means
over the seeds).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from scipy.stats import spearmanr
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern, WhiteKernel

from _harness import parse_args, pin_threads, result
from lsrc_env.missions.scout_first import scouted_episode
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.sensing import apparent_alpha_ncm3

TABLE = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)
NY, NX = TABLE.shape
VARIANTS = ("shipped", "fitted", "debiased", "prior_zero", "matern", "anisotropic", "log")
_LATTICE = (np.arange(5) + 0.5) / 5.0
_CURVE_ALPHA = np.geomspace(0.02, 20.0, 2000)
_CURVE_READ = apparent_alpha_ncm3(_CURVE_ALPHA, gait="crawl_n_sense")


def footsteps(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) believed footstep positions [m] and (N,) readings [N/cm³] of the mission's
    scout on ``ames_lhs1`` (episode ``seed``)."""
    env = scouted_episode("ames_lhs1", seed, progress=False)[0]
    log = env.footstep_log().table()
    return np.column_stack([log["x_m"], log["y_m"]]), np.asarray(log["alpha_ncm3"])


def _kernel(variant: str):
    fixed = "fixed" if variant == "shipped" else (1e-3, 1e3)
    if variant == "matern":
        core = Matern(length_scale=0.5, length_scale_bounds=(0.05, 20.0), nu=1.5)
    elif variant == "anisotropic":
        core = RBF(length_scale=[0.5, 0.5], length_scale_bounds=(0.05, 20.0))
    else:
        core = RBF(length_scale=0.5, length_scale_bounds="fixed" if variant == "shipped"
                   else (0.05, 20.0))
    noise = WhiteKernel(0.2, noise_level_bounds=fixed if variant == "shipped" else (1e-4, 10.0))
    return ConstantKernel(5.0, constant_value_bounds=fixed) * core + noise


def cell_means(variant: str, xy: np.ndarray, reading: np.ndarray,
               cells: list[tuple[int, int]]) -> np.ndarray:
    """The variant's kriged mean averaged over each cell of ``cells`` [N/cm³]."""
    y = reading.copy()
    if variant == "debiased":
        y = np.interp(np.clip(y, _CURVE_READ[0], _CURVE_READ[-1]), _CURVE_READ, _CURVE_ALPHA)
    if variant == "log":
        y = np.log(np.maximum(y, 1e-3))
    prior = 0.0 if variant == "prior_zero" else float(y.mean())
    gp = GaussianProcessRegressor(kernel=_kernel(variant), normalize_y=False,
                                  optimizer=None if variant == "shipped" else "fmin_l_bfgs_b",
                                  n_restarts_optimizer=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(xy, y - prior)
    pts = np.array([[ix + ox, iy + oy] for iy, ix in cells for oy in _LATTICE for ox in _LATTICE])
    mean = gp.predict(pts) + prior
    if variant == "log":
        mean = np.exp(mean)
    return mean.reshape(len(cells), -1).mean(axis=1)


def scores(xy: np.ndarray, reading: np.ndarray, variant: str) -> tuple[float, float]:
    """(in-sample ρ, held-out ρ) of one variant on one seed's footsteps."""
    cells = [(iy, ix) for iy in range(NY) for ix in range(NX)]
    truth = np.array([TABLE[c] for c in cells])
    inside = cell_means(variant, xy, reading, cells)
    held = np.empty(len(cells))
    cell_of = np.floor(xy).astype(int)
    for k, (iy, ix) in enumerate(cells):
        keep = ~((cell_of[:, 0] == ix) & (cell_of[:, 1] == iy))
        held[k] = cell_means(variant, xy[keep], reading[keep], [(iy, ix)])[0]
    return float(spearmanr(inside, truth)[0]), float(spearmanr(held, truth)[0])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=3)
    args = parse_args(p, quick={"seeds": 1})
    pin_threads(1)
    table = {v: [] for v in VARIANTS}
    print("Spearman rank correlation of the kriged cell means with Traveler's 24 cells "
          "(in-sample / held out: each cell predicted without its own footsteps)")
    print("  seed  footsteps  " + "  ".join(f"{v:>17s}" for v in VARIANTS))
    for seed in range(args.seeds):
        xy, reading = footsteps(seed)
        row = {v: scores(xy, reading, v) for v in VARIANTS}
        for v in VARIANTS:
            table[v].append(row[v])
        print(f"  {seed:4d}  {len(reading):9d}  " + "  ".join(
            f"{row[v][0]:8.3f} /{row[v][1]:7.3f}" for v in VARIANTS), flush=True)
    mean = {v: np.mean(np.array(table[v]), axis=0) for v in VARIANTS}
    print("  mean             " + "  ".join(f"{mean[v][0]:8.3f} /{mean[v][1]:7.3f}"
                                             for v in VARIANTS))
    base = mean["fitted"][1]
    print("\nChange against the fitted kernel, held out: " + ", ".join(
        f"{v} {mean[v][1] - base:+.3f}" for v in VARIANTS if v != "fitted"))
    read = apparent_alpha_ncm3(TABLE, gait="crawl_n_sense")
    tamped = TABLE >= 4.0
    print(f"What the scout's toe reads of the 24 cells (noise-free): rho with the table "
          f"{spearmanr(read.ravel(), TABLE.ravel())[0]:.3f}; the tamped cells "
          f"({TABLE[tamped].min():.2f}-{TABLE[tamped].max():.2f} N/cm^3) read "
          f"{read[tamped].min():.2f}-{read[tamped].max():.2f}")
    best = max(VARIANTS, key=lambda v: mean[v][1])
    result(spearman_shipped=f"{mean['shipped'][0]:.3f}",
           spearman_fitted=f"{mean['fitted'][0]:.3f}",
           spearman_shipped_heldout=f"{mean['shipped'][1]:.3f}",
           spearman_fitted_heldout=f"{mean['fitted'][1]:.3f}",
           best_heldout=f"{best}:{mean[best][1]:.3f}")


if __name__ == "__main__":
    main()

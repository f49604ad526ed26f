"""Science reward map and science-target selection (SPEC §6).

Following the paper and the lab's prior work (Liu et al. 2023), ground is scientifically
valuable where the measurements *disagree with a prior hypothesis*, where the linear granular
model *fits poorly* (low R²: crusts, cohesion, ice, layering), and where the map is still
*uncertain*. :func:`science_reward` combines three terms, each in [0, 1]:

- discrepancy ``1 − exp(−z² / (2 z₀²))`` with ``z = |μ − h| / sqrt(σ² + σ_h²)``: the GP mean μ
  against the hypothesis h, in units of the combined latent uncertainty (σ the map's latent
  std, σ_h the hypothesis' own std). ``z₀`` (default 2, "two sigma") sets how large a
  departure counts: z = z₀ gives 0.39, z = 2 z₀ gives 0.86, while deviations consistent with
  noise (z ≲ 1) stay ≲ 0.12, so the term is nearly flat where the hypothesis holds. It
  saturates (≈ 1) beyond z ≈ 4 z₀; :func:`discrepancy_z` ranks such large departures;
- low fitness ``1 − R̄²`` from the fitness map (R̄² clipped to [0, 1]);
- information ``1 − exp(−σ²)`` with σ² the latent variance in (N/cm³)² (the paper's prior
  variance C = 5 gives 0.993 on unexplored ground; a well-measured cell with σ² ≈ 0.1 gives
  0.1).

The reward is the weighted mean of the terms that are available (no hypothesis: no
discrepancy term; no fitness map: no fitness term), so it lies in [0, 1] for any weights.
Targets (:func:`select_targets`) are greedy reward peaks at least ``min_spacing_m`` apart.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from lsrc_env.mapping.maps import MapFileError, read_map_arrays

__all__ = [
    "Hypothesis",
    "ScienceWeights",
    "discrepancy_z",
    "load_hypothesis_npz",
    "resample_to_grid",
    "science_reward",
    "select_targets",
]


@dataclass(frozen=True)
class ScienceWeights:
    """Relative weights of the science-reward terms (renormalised over the terms present).

    Attributes:
        discrepancy: weight of the hypothesis-discrepancy term.
        fitness: weight of the low-model-fitness term 1 − R̄².
        information: weight of the information term 1 − exp(−σ²).
        discrepancy_scale: z₀, the normalised discrepancy (in combined std) that scores
            1 − e^{−1/2} ≈ 0.39.
    """

    discrepancy: float = 1.0
    fitness: float = 1.0
    information: float = 1.0
    discrepancy_scale: float = 2.0

    def __post_init__(self) -> None:
        for name in ("discrepancy", "fitness", "information"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"ScienceWeights.{name} must be finite and >= 0, got {value}")
        if not np.isfinite(self.discrepancy_scale) or self.discrepancy_scale <= 0:
            raise ValueError(f"ScienceWeights.discrepancy_scale must be finite and > 0, got "
                             f"{self.discrepancy_scale}")


def _map(values: np.ndarray, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (ny, nx) map, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have the shape of mean {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def discrepancy_z(mean: np.ndarray, std: np.ndarray, hypothesis: np.ndarray,
                  hypothesis_std: np.ndarray | float = 0.0) -> np.ndarray:
    """Normalised discrepancy ``|μ − h| / sqrt(σ² + σ_h²)`` (dimensionless), shape of mean.

    A combined std of exactly 0 (only possible with noise-free kriging and an exact
    hypothesis) is floored at 1e-12 of the map's units so the ratio stays finite.
    """
    sigma = np.sqrt(np.square(std) + np.square(hypothesis_std))
    return np.abs(mean - hypothesis) / np.maximum(sigma, 1e-12)


def science_reward(
    mean: np.ndarray,
    std: np.ndarray,
    fitness: np.ndarray | None = None,
    hypothesis: np.ndarray | None = None,
    hypothesis_std: np.ndarray | float | None = None,
    weights: ScienceWeights | None = None,
) -> np.ndarray:
    """Science reward map in [0, 1] (see the module docstring for the terms).

    Args:
        mean: (ny, nx) GP mean of α, N/cm³ (or the hypothesis' quantity, same units).
        std: (ny, nx) latent GP std, same units, >= 0.
        fitness: (ny, nx) R² map (clipped to [0, 1]), or None.
        hypothesis: (ny, nx) hypothesis map h in the units of ``mean``, or None.
        hypothesis_std: std of the hypothesis, scalar or (ny, nx), >= 0; None means 0.
            Only allowed with ``hypothesis``.
        weights: term weights; default :class:`ScienceWeights` ().

    Returns:
        (ny, nx) reward.

    Raises:
        ValueError: on mismatched shapes, NaN/inf, negative std, or all active weights 0.
    """
    weights = ScienceWeights() if weights is None else weights
    if not isinstance(weights, ScienceWeights):
        raise TypeError(f"weights must be a ScienceWeights, got {type(weights).__name__}")
    mu = _map(mean, "mean")
    sd = _map(std, "std", mu.shape)
    if np.any(sd < 0):
        raise ValueError("std must be >= 0")
    terms: list[tuple[float, np.ndarray]] = [(weights.information, 1.0 - np.exp(-sd**2))]
    if fitness is not None:
        r2 = np.clip(_map(fitness, "fitness", mu.shape), 0.0, 1.0)
        terms.append((weights.fitness, 1.0 - r2))
    if hypothesis is not None:
        h = _map(hypothesis, "hypothesis", mu.shape)
        h_sd = np.asarray(0.0 if hypothesis_std is None else hypothesis_std, dtype=float)
        if h_sd.ndim:
            h_sd = _map(h_sd, "hypothesis_std", mu.shape)
        if not np.all(np.isfinite(h_sd)) or np.any(h_sd < 0):
            raise ValueError("hypothesis_std must be finite and >= 0")
        z = discrepancy_z(mu, sd, h, h_sd) / weights.discrepancy_scale
        terms.append((weights.discrepancy, 1.0 - np.exp(-0.5 * z**2)))
    elif hypothesis_std is not None:
        raise ValueError("hypothesis_std given without a hypothesis")
    total = sum(w for w, _ in terms)
    if total <= 0:
        raise ValueError("the weights of the available reward terms are all 0")
    return sum(w * term for w, term in terms) / total


def select_targets(
    reward: np.ndarray,
    x_m: np.ndarray,
    y_m: np.ndarray,
    k: int,
    min_spacing_m: float,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Greedy reward peaks at least ``min_spacing_m`` apart.

    Repeatedly takes the highest-reward allowed cell and excludes every cell closer than
    ``min_spacing_m`` to it. Ties go to the lowest row-major index (smaller y, then smaller
    x), so the result is deterministic.

    Args:
        reward: (ny, nx) reward map (finite).
        x_m: (nx,) and y_m: (ny,) cell-centre coordinates in metres.
        k: maximum number of targets (>= 0).
        min_spacing_m: minimum distance between targets in metres (>= 0).
        mask: (ny, nx) bool, True where a target is allowed (e.g. not an obstacle); None
            allows every cell.

    Returns:
        (k', 2) target positions ``(x, y)`` in metres, k' <= k, best first; fewer than k when
        the allowed cells run out.
    """
    r = _map(reward, "reward")
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    if x.shape != (r.shape[1],) or y.shape != (r.shape[0],):
        raise ValueError(f"x_m and y_m must have shapes ({r.shape[1]},) and ({r.shape[0]},) "
                         f"to match reward {r.shape}, got {x.shape} and {y.shape}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ValueError(f"k must be an int >= 0, got {k!r}")
    if not np.isfinite(min_spacing_m) or min_spacing_m < 0:
        raise ValueError(f"min_spacing_m must be finite and >= 0, got {min_spacing_m}")
    allowed = np.ones(r.shape, dtype=bool) if mask is None else np.asarray(mask)
    if allowed.dtype != bool or allowed.shape != r.shape:
        raise ValueError(f"mask must be a bool array of shape {r.shape}, got "
                         f"{allowed.dtype} {allowed.shape}")
    xx, yy = np.meshgrid(x, y)
    cx, cy = xx.ravel(), yy.ravel()
    score = np.where(allowed, r, -np.inf).ravel()
    targets: list[tuple[float, float]] = []
    while len(targets) < k:
        best = int(np.argmax(score))  # first maximum: lowest row-major index on ties
        if score[best] == -np.inf:
            break
        targets.append((cx[best], cy[best]))
        near = np.hypot(cx - cx[best], cy - cy[best]) < min_spacing_m
        score[near] = -np.inf
        score[best] = -np.inf  # min_spacing_m = 0 still never repeats a cell
    return np.array(targets, dtype=float).reshape(-1, 2)


def _interp_axis(src: np.ndarray, values: np.ndarray, dst: np.ndarray, axis: int) -> np.ndarray:
    """Linear interpolation of ``values`` along ``axis`` from ``src`` to ``dst``; clamps."""
    if src.size == 1:
        return np.repeat(values, dst.size, axis=axis)
    q = np.clip(dst, src[0], src[-1])
    hi = np.clip(np.searchsorted(src, q, side="right"), 1, src.size - 1)
    lo = hi - 1
    t = (q - src[lo]) / (src[hi] - src[lo])
    shape = [1, 1]
    shape[axis] = dst.size
    t = t.reshape(shape)
    return np.take(values, lo, axis=axis) * (1 - t) + np.take(values, hi, axis=axis) * t


def resample_to_grid(x_src: np.ndarray, y_src: np.ndarray, values: np.ndarray,
                     x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Bilinear resampling of a (ny_src, nx_src) map onto cell centres ``(y_m, x_m)``.

    Source axes need only be strictly increasing (not uniform). Target points outside the
    source extent take the nearest edge value; an axis of length 1 is constant along it (a
    1-D transect hypothesis applies across the whole other axis).

    Returns:
        (len(y_m), len(x_m)) array.
    """
    xs, ys = np.asarray(x_src, float), np.asarray(y_src, float)
    vals = np.asarray(values, dtype=float)
    if vals.shape != (ys.size, xs.size):
        raise ValueError(f"values must have shape (len(y_src), len(x_src)) = "
                         f"{(ys.size, xs.size)}, got {vals.shape}")
    for name, axis in (("x_src", xs), ("y_src", ys)):
        if axis.ndim != 1 or not np.all(np.isfinite(axis)) or np.any(np.diff(axis) <= 0):
            raise ValueError(f"{name} must be a finite, strictly increasing 1-D array")
    xq, yq = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
    if xq.ndim != 1 or yq.ndim != 1 or not np.all(np.isfinite(xq)) or not np.all(
        np.isfinite(yq)
    ):
        raise ValueError("x_m and y_m must be finite 1-D arrays of cell centres")
    return _interp_axis(ys, _interp_axis(xs, vals, xq, axis=1), yq, axis=0)


@dataclass(frozen=True, eq=False)
class Hypothesis:
    """A prior hypothesis map h(x, y) with optional std, in the units of the map it tests.

    Attributes:
        x_m: (nx,) and y_m: (ny,) strictly increasing coordinates in metres.
        mean: (ny, nx) hypothesised value. std: (ny, nx) std of the hypothesis, or None (0).
    """

    x_m: np.ndarray
    y_m: np.ndarray
    mean: np.ndarray
    std: np.ndarray | None = None

    def on_grid(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``(mean, std)`` resampled onto the cell centres of a map; std None if absent."""
        mean = resample_to_grid(self.x_m, self.y_m, self.mean, x_m, y_m)
        std = None if self.std is None else resample_to_grid(self.x_m, self.y_m, self.std,
                                                             x_m, y_m)
        return mean, std


def load_hypothesis_npz(path: str | os.PathLike) -> Hypothesis:
    """Read a hypothesis npz with keys ``x`` (nx,), ``y`` (ny,), ``mean`` (ny, nx), optional
    ``std`` (ny, nx).

    Raises:
        MapFileError: naming the file and the missing or bad key (also for NaN values or a
            negative std).
    """
    arrays = read_map_arrays(path, ("mean",), ("std",), uniform_axes=False)
    for key in ("mean", "std"):
        if key in arrays and not np.all(np.isfinite(arrays[key])):
            raise MapFileError(f"{path}: key {key!r} contains NaN or infinite values")
    if "std" in arrays and np.any(arrays["std"] < 0):
        raise MapFileError(f"{path}: key 'std' must be >= 0")
    return Hypothesis(arrays["x"], arrays["y"], arrays["mean"], arrays.get("std"))

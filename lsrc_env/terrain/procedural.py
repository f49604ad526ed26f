"""Procedural regolith fields: generator objects and composable layers (Jumanji style).

A generator is called with a ``numpy.random.Generator`` and returns a
:class:`~lsrc_env.terrain.fields.RegolithField`; the same seed gives the identical field.
Bases draw the strength map; layers modify a field (soft pockets, crusts, elevation);
:class:`Layered` composes a base with layers and gives each part its own child generator,
so adding a layer never changes what the base draws::

    gen = Layered(GaussianRandomField(GridSpec(10, 10, 0.1)), (SoftPockets(), Crusts()))
    field = gen(np.random.default_rng(7))

Strength variation is log-normal: log α is a Gaussian random field with the RBF kernel of
the mapping GP (SPEC §4), exp(−r²/(2l²)), sampled on the grid by circulant embedding
(FFT on a padded torus), O(G log G) instead of an O(G³) Cholesky factorisation.

The module also holds the calibrated material classes (SPEC §3, §8) that both the
procedural defaults and the paper scenarios draw from.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy import fft as sfft
from scipy.optimize import brentq

from lsrc_env.terrain.fields import RegolithField

# ---------------------------------------------------------------------------------------------
# Calibrated material classes
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LogNormal:
    """A log-normal distribution of a positive quantity, by its median and log-std.

    Attributes:
        median: exp(E[log X]), in the quantity's unit.
        sigma_log: std of log X (dimensionless), >= 0.
    """

    median: float
    sigma_log: float

    def __post_init__(self) -> None:
        if not np.isfinite(self.median) or self.median <= 0:
            raise ValueError(f"median must be finite and > 0, got {self.median}")
        if not np.isfinite(self.sigma_log) or self.sigma_log < 0:
            raise ValueError(f"sigma_log must be finite and >= 0, got {self.sigma_log}")

    @property
    def mean(self) -> float:
        """Arithmetic mean, median · exp(σ²/2)."""
        return float(self.median * np.exp(0.5 * self.sigma_log**2))

    def from_scores(self, scores: np.ndarray) -> np.ndarray:
        """Map standard-normal scores (any shape) to values of this distribution."""
        return self.median * np.exp(self.sigma_log * np.asarray(scores, dtype=float))


# White Sands, March 2023: 95 Traveler penetrations on interdune/crust ground
# (tests/data/white_sands/penetration_aggregate.csv). α = avgStiffness [N/m] / 100 / 1.266 cm²;
# log α passes Shapiro-Wilk (p = 0.87). Fit: median = exp(mean log α), sigma = std(log α, ddof=1).
WHITE_SANDS_ALPHA_NCM3 = LogNormal(median=17.02, sigma_log=1.085)
# Of that spread, the part between repeated presses at one flag (11 flags pressed twice,
# pooled within-flag std of log α, 11 degrees of freedom) is the ground varying at the toe's
# scale: the nugget. A wheel's ~100 cm² footprint averages it out; the field at 0.1 m cells
# carries the rest, sqrt(1.085² − 0.755²) = 0.779, and a scout's press meets the nugget
# again (``RegolithField.meta["nugget_sigma_log"]``).
WHITE_SANDS_NUGGET_SIGMA_LOG = 0.755
WHITE_SANDS_SPATIAL_SIGMA_LOG = float(np.sqrt(WHITE_SANDS_ALPHA_NCM3.sigma_log**2
                                              - WHITE_SANDS_NUGGET_SIGMA_LOG**2))
# Crust breaking stress = avgYield (mean force of the yield peaks, N) / 1.266 cm². Its upper
# tail is cut off near 42 N (the leg's force range), so the fit matches quantiles, not moments:
# median, and sigma = ln(Q75/Q25) / 1.349 (Q25 = 8.64, Q75 = 25.24 N/cm²).
WHITE_SANDS_CRUST_STRENGTH_NCM2 = LogNormal(median=19.01, sigma_log=0.795)
# Median avgStickSlip (depth loaded between a force minimum and the next yield peak): the depth
# over which the crust carries load before it breaks, used as its thickness.
WHITE_SANDS_CRUST_THICKNESS_CM = 0.88
# Loose slip-face sand is not in those trials (they were run on interdune/crust ground). The
# lab's loosest packings bound it: Traveler loose glass beads read 39-41 N/m -> 0.31 N/cm³, the
# paper's fluidised bed spans 0.039-0.204 N/cm³. Median 0.10, 5-95 % range 0.061-0.164 N/cm³.
LOOSE_SAND_ALPHA_NCM3 = LogNormal(median=0.10, sigma_log=0.30)


@dataclass(frozen=True)
class Preparation:
    """A prepared-regolith class of the Ames LHS-1 testbed (SPEC §8).

    Attributes:
        name: "tamped", "raked" or "sifted".
        low_ncm3, high_ncm3: range of 1 m cell means of this class [N/cm³].
        traveler_mean_ncm3, traveler_std_ncm3: Traveler ground truth over the class [N/cm³].
    """

    name: str
    low_ncm3: float
    high_ncm3: float
    traveler_mean_ncm3: float
    traveler_std_ncm3: float

    @property
    def cv(self) -> float:
        """Coefficient of variation of the Traveler ground truth, std / mean."""
        return self.traveler_std_ncm3 / self.traveler_mean_ncm3


AMES_PREPARATIONS = (
    Preparation("sifted", 0.3, 1.0, 0.51, 0.47),
    Preparation("raked", 1.0, 4.0, 1.34, 0.35),
    Preparation("tamped", 4.0, 8.4, 5.07, 1.79),
)


def preparation_of(alpha_ncm3: float,
                   preparations: tuple[Preparation, ...] = AMES_PREPARATIONS) -> Preparation:
    """The class whose range holds a cell mean: the highest ``low_ncm3`` not above it.

    Values below every range (the table's 0.28) fall into the lowest class.
    """
    ordered = sorted(preparations, key=lambda p: p.low_ncm3)
    chosen = ordered[0]
    for prep in ordered:
        if alpha_ncm3 >= prep.low_ncm3:
            chosen = prep
    return chosen


# ---------------------------------------------------------------------------------------------
# Grids, random fields and shared building blocks
# ---------------------------------------------------------------------------------------------


def whole_cells(length_m: float, resolution_m: float, name: str) -> int:
    """Number of grid cells of size ``resolution_m`` in ``length_m``; ValueError unless whole."""
    count = round(length_m / resolution_m)
    if count < 2 or abs(count * resolution_m - length_m) > 1e-9 * max(length_m, 1.0):
        raise ValueError(f"resolution_m = {resolution_m} m must divide {name} = {length_m} m "
                         f"into a whole number (>= 2) of cells")
    return count


@dataclass(frozen=True)
class GridSpec:
    """A grid of square cells covering [0, width_m] × [0, height_m].

    Attributes:
        width_m: extent in x [m]. height_m: extent in y [m].
        resolution_m: cell size [m]; must divide both extents into whole cells.
    """

    width_m: float = 10.0
    height_m: float = 10.0
    resolution_m: float = 0.1

    def __post_init__(self) -> None:
        for name in ("width_m", "height_m", "resolution_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise TypeError(f"{name} must be a number, got {type(value).__name__}")
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        whole_cells(self.width_m, self.resolution_m, "width_m")
        whole_cells(self.height_m, self.resolution_m, "height_m")

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return (whole_cells(self.height_m, self.resolution_m, "height_m"),
                whole_cells(self.width_m, self.resolution_m, "width_m"))

    @property
    def x_m(self) -> np.ndarray:
        """(nx,) cell-centre x [m]."""
        return (np.arange(self.shape[1]) + 0.5) * self.resolution_m

    @property
    def y_m(self) -> np.ndarray:
        """(ny,) cell-centre y [m]."""
        return (np.arange(self.shape[0]) + 0.5) * self.resolution_m

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x, y)`` cell-centre coordinates [m], each (ny, nx)."""
        return np.meshgrid(self.x_m, self.y_m)


def _check_rng(rng: Any) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


# The RBF covariance falls to exp(-12.5) ≈ 4e-6 at 5 length scales: padding the torus by that
# much makes the wrap-around error of the circulant embedding negligible (< 1e-4).
_PAD_LENGTH_SCALES = 5.0


def gaussian_random_field(shape: tuple[int, int], resolution_m: float, length_scale_m: float,
                          rng: np.random.Generator) -> np.ndarray:
    """Zero-mean, unit-variance stationary GRF with the RBF covariance exp(−r²/(2l²)).

    Circulant embedding: the covariance is laid out on a torus padded by five length scales,
    its eigenvalues are one FFT (the kernel is separable, so two 1-D FFTs), and a complex
    white-noise field coloured by their square roots transforms to a sample.

    Args:
        shape: ``(ny, nx)`` grid cells.
        resolution_m: cell size [m].
        length_scale_m: RBF length scale l [m].
        rng: source of randomness.

    Returns:
        (ny, nx) standard-normal scores correlated as exp(−r²/(2l²)).
    """
    _check_rng(rng)
    ny, nx = (int(n) for n in shape)
    if ny < 1 or nx < 1:
        raise ValueError(f"shape must be two positive cell counts, got {shape}")
    for name, value in (("resolution_m", resolution_m), ("length_scale_m", length_scale_m)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be finite and > 0, got {value}")
    pad = int(np.ceil(_PAD_LENGTH_SCALES * length_scale_m / resolution_m)) + 1
    # Every lag inside the crop must be exact, and the kernel must also have decayed by half
    # the torus (else a grid much smaller than l leaves percent-level negative eigenvalues).
    my, mx = (sfft.next_fast_len(max(n + pad, 2 * pad)) for n in (ny, nx))

    def axis_eigenvalues(m: int) -> np.ndarray:
        lag = np.minimum(np.arange(m), m - np.arange(m)) * resolution_m
        return sfft.fft(np.exp(-0.5 * (lag / length_scale_m) ** 2)).real

    amplitude = np.outer(axis_eigenvalues(my), axis_eigenvalues(mx))
    # Truncating the kernel at the torus edge leaves eigenvalues of order -1e-6: clip them.
    # In place, the operations of sqrt(clip(λ, 0) / (my·mx)) and of amplitude · (a + i b)
    # (a real factor times a complex number multiplies each part): the same floats with a
    # third of the whole-torus temporaries (a 1 km field at 0.5 m has 4 million cells).
    np.clip(amplitude, 0.0, None, out=amplitude)
    amplitude /= my * mx
    np.sqrt(amplitude, out=amplitude)
    noise = rng.standard_normal((2, my, mx))
    coloured = np.empty((my, mx), dtype=complex)
    np.multiply(amplitude, noise[0], out=coloured.real)
    np.multiply(amplitude, noise[1], out=coloured.imag)
    del noise, amplitude
    sample = sfft.fft2(coloured, overwrite_x=True)
    return np.ascontiguousarray(sample.real[:ny, :nx])


def taper(distance_m: np.ndarray, radius_m: float, edge_m: float) -> np.ndarray:
    """Smooth membership weight: 1 within ``radius_m``, raised-cosine to 0 over ``edge_m``."""
    if edge_m <= 0:
        return (np.asarray(distance_m) <= radius_m).astype(float)
    u = np.clip((np.asarray(distance_m, dtype=float) - radius_m) / edge_m, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * u))


def _cell_blocks(array: np.ndarray, cell_px: int) -> np.ndarray:
    """View a (cy·p, cx·p) grid as (cy, cx, p·p) blocks of one cell each."""
    cy, cx = array.shape[0] // cell_px, array.shape[1] // cell_px
    return array.reshape(cy, cell_px, cx, cell_px).transpose(0, 2, 1, 3).reshape(cy, cx, -1)


_MAX_LOG_AMPLITUDE = 20.0


def _log_amplitude_for_cv(scores: np.ndarray, cv: float) -> float:
    """σ such that exp(σ·scores) has coefficient of variation ``cv`` over these samples."""
    if cv == 0:
        return 0.0

    def excess(sigma: float) -> float:
        values = np.exp(sigma * (scores - scores.max()))
        return values.std() / values.mean() - cv

    if excess(_MAX_LOG_AMPLITUDE) < 0:
        raise ValueError(f"cell_cv = {cv} is beyond what a cell of {scores.size} grid cells "
                         f"can hold; use a finer resolution_m")
    return float(brentq(excess, 0.0, _MAX_LOG_AMPLITUDE, xtol=1e-10))


def textured_cells(cell_mean_ncm3: np.ndarray, cell_cv: np.ndarray, cell_px: int,
                   scores: np.ndarray) -> np.ndarray:
    """Prepared cells: correlated log-normal texture with a set mean and CV in every cell.

    Within each cell the GRF scores are standardised and the log amplitude is solved so the
    cell's CV is exactly its class CV (a 1 m cell holds only a few correlation areas, so the
    nominal σ = sqrt(ln(1 + CV²)) would leave the realised CV scattered by tens of percent);
    then the cell is rescaled so its mean is exactly the prescribed mean.

    Args:
        cell_mean_ncm3: (cy, cx) prescribed cell means [N/cm³], > 0.
        cell_cv: (cy, cx) coefficient of variation inside each cell, >= 0.
        cell_px: grid cells per prepared cell along each axis.
        scores: (cy·cell_px, cx·cell_px) correlated standard-normal scores.

    Returns:
        (cy·cell_px, cx·cell_px) α [N/cm³].
    """
    means = np.asarray(cell_mean_ncm3, dtype=float)
    cvs = np.broadcast_to(np.asarray(cell_cv, dtype=float), means.shape)
    if means.ndim != 2 or np.any(~np.isfinite(means)) or np.any(means <= 0):
        raise ValueError("cell_mean_ncm3 must be a 2-D array of finite values > 0")
    if np.any(~np.isfinite(cvs)) or np.any(cvs < 0):
        raise ValueError("cell_cv must be finite and >= 0")
    if scores.shape != (means.shape[0] * cell_px, means.shape[1] * cell_px):
        raise ValueError(f"scores must have shape {means.shape} × cell_px = "
                         f"{(means.shape[0] * cell_px, means.shape[1] * cell_px)}, "
                         f"got {scores.shape}")
    blocks = _cell_blocks(scores, cell_px)
    spread = blocks.std(axis=-1, keepdims=True)
    standard = (blocks - blocks.mean(axis=-1, keepdims=True)) / np.where(spread > 0, spread, 1)
    out = np.empty_like(standard)
    for iy, ix in np.ndindex(means.shape):
        cell = standard[iy, ix]
        sigma = _log_amplitude_for_cv(cell, cvs[iy, ix])
        values = np.exp(sigma * (cell - cell.max()))
        out[iy, ix] = values * (means[iy, ix] / values.mean())
    cy, cx = means.shape
    return out.reshape(cy, cx, cell_px, cell_px).transpose(0, 2, 1, 3).reshape(
        cy * cell_px, cx * cell_px)


def patch_window(x_m: np.ndarray, y_m: np.ndarray, cx: float, cy: float,
                 reach_m: float) -> tuple[slice, slice]:
    """``(rows, cols)`` of the cells whose centres lie within ``reach_m`` of (cx, cy) in x and
    in y (a conservative box: a patch's taper is exactly 0 outside it).

    Args:
        x_m: (nx,) increasing cell-centre x [m]. y_m: (ny,) increasing cell-centre y [m].
        cx, cy: the patch centre [m]. reach_m: its radius plus its rim [m].
    """
    # One cell of margin either side: the box only has to contain the disc.
    cols = slice(max(int(np.searchsorted(x_m, cx - reach_m)) - 1, 0),
                 min(int(np.searchsorted(x_m, cx + reach_m, side="right")) + 1, len(x_m)))
    rows = slice(max(int(np.searchsorted(y_m, cy - reach_m)) - 1, 0),
                 min(int(np.searchsorted(y_m, cy + reach_m, side="right")) + 1, len(y_m)))
    return rows, cols


def crust_patches(x: np.ndarray, y: np.ndarray, centres_xy: np.ndarray, radii_m: np.ndarray,
                  thickness_cm: np.ndarray, strength: LogNormal, edge_m: float,
                  scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Disc-shaped crusts: textured breaking stress inside, thickness tapering at the rim.

    Each patch is computed in its own box of cells (:func:`patch_window`), where its taper
    is not 0, so the cost is the patches' area, not their count times the grid.

    Args:
        x, y: (ny, nx) cell-centre coordinates [m], or the (nx,) and (ny,) axes.
        centres_xy: (k, 2) patch centres [m]. radii_m: (k,) full-thickness radii [m].
        thickness_cm: (k,) thickness at full weight [cm].
        strength: distribution of the breaking stress [N/cm²] (pixel level).
        edge_m: width of the rim over which the thickness tapers to zero [m].
        scores: (ny, nx) correlated standard-normal scores for the stress texture.

    Returns:
        ``(strength_ncm2, thickness_cm)``, each (ny, nx), 0 outside the patches.
    """
    x_m, y_m = (x[0], y[:, 0]) if np.ndim(x) == 2 else (np.asarray(x), np.asarray(y))
    weight = np.zeros((len(y_m), len(x_m)))
    thickness = np.zeros_like(weight)
    for (cx, cy), radius, depth in zip(centres_xy, radii_m, thickness_cm, strict=True):
        box = patch_window(x_m, y_m, cx, cy, radius + max(edge_m, 0.0))
        w = taper(np.hypot(x_m[box[1]][None, :] - cx, y_m[box[0]][:, None] - cy), radius,
                  edge_m)
        np.maximum(thickness[box], depth * w, out=thickness[box])
        np.maximum(weight[box], w, out=weight[box])
    return np.where(weight > 0, strength.from_scores(scores), 0.0), thickness


# ---------------------------------------------------------------------------------------------
# Generators and layers
# ---------------------------------------------------------------------------------------------


class FieldGenerator(abc.ABC):
    """Draws a :class:`RegolithField` from a ``numpy.random.Generator``."""

    @abc.abstractmethod
    def __call__(self, rng: np.random.Generator) -> RegolithField:
        """Draw a field; the same generator state gives the identical field."""


class Layer(abc.ABC):
    """Modifies a field (adds pockets, crusts, elevation, ...)."""

    @abc.abstractmethod
    def apply(self, field: RegolithField, rng: np.random.Generator) -> RegolithField:
        """Return a new field with this layer applied."""


def _uniform_points(field: RegolithField, count: int, rng: np.random.Generator) -> np.ndarray:
    xmin, xmax, ymin, ymax = field.extent
    return np.column_stack([rng.uniform(xmin, xmax, count), rng.uniform(ymin, ymax, count)])


def _check_range(name: str, bounds: tuple[float, float], *, positive: bool = True) -> None:
    low, high = bounds
    if not (np.isfinite(low) and np.isfinite(high)) or low > high or (positive and low <= 0):
        raise ValueError(f"{name} must be a (low, high) pair with "
                         f"{'0 < ' if positive else ''}low <= high, got {bounds}")


def _check_patches(layer: Layer, second_range: str) -> None:
    """Validate a patch layer's ``count``, ``radius_m``, ``edge_m`` and one more range."""
    if not isinstance(layer.count, int) or layer.count < 0:
        raise ValueError(f"count must be an int >= 0, got {layer.count!r}")
    _check_range("radius_m", layer.radius_m)
    _check_range(second_range, getattr(layer, second_range))
    if layer.edge_m < 0:
        raise ValueError(f"edge_m must be >= 0, got {layer.edge_m}")


@dataclass(frozen=True)
class GaussianRandomField(FieldGenerator):
    """Log-normal strength with the mapping GP's RBF correlation: α = median·exp(σ·g).

    The defaults span the sifted-to-tamped range of the Ames testbed (5-95 %: 0.5-4.7 N/cm³)
    at the GP's length scale, so a map's error measures the estimator, not a kernel mismatch.
    The prior mean is the distribution mean, median·exp(σ²/2).

    Attributes:
        grid: the grid. median_ncm3: median α [N/cm³]. sigma_log: std of log α.
        length_scale_m: RBF length scale of log α [m] (SPEC §4: 0.5 m). name: field name.
    """

    grid: GridSpec = field(default_factory=GridSpec)
    median_ncm3: float = 1.5
    sigma_log: float = 0.7
    length_scale_m: float = 0.5
    name: str = "grf"

    def __post_init__(self) -> None:
        LogNormal(self.median_ncm3, self.sigma_log)
        if not np.isfinite(self.length_scale_m) or self.length_scale_m <= 0:
            raise ValueError(f"length_scale_m must be finite and > 0, got {self.length_scale_m}")

    def __call__(self, rng: np.random.Generator) -> RegolithField:
        law = LogNormal(self.median_ncm3, self.sigma_log)
        scores = gaussian_random_field(self.grid.shape, self.grid.resolution_m,
                                       self.length_scale_m, rng)
        return RegolithField(name=self.name, x_m=self.grid.x_m, y_m=self.grid.y_m,
                             alpha_ncm3=law.from_scores(scores), prior_mean_ncm3=law.mean)


@dataclass(frozen=True)
class CellPatchwork(FieldGenerator):
    """Prepared cells like the Ames testbed: a random preparation per cell.

    Each cell draws a class (``weights``, default equal), a cell mean log-uniform in the
    class range, and a correlated log-normal texture with the class's Traveler CV
    (:func:`textured_cells`). Prior mean: the expected cell mean.

    Attributes:
        grid: the grid; its extents must be whole numbers of cells.
        cell_size_m: side of a prepared cell [m]; a whole number of grid cells.
        preparations: the classes. weights: class probabilities (None: equal).
        texture_length_scale_m: RBF length scale of the in-cell texture [m].
        name: field name.
    """

    grid: GridSpec = field(default_factory=lambda: GridSpec(6.0, 6.0, 0.05))
    cell_size_m: float = 1.0
    preparations: tuple[Preparation, ...] = AMES_PREPARATIONS
    weights: tuple[float, ...] | None = None
    texture_length_scale_m: float = 0.15
    name: str = "patchwork"

    def __post_init__(self) -> None:
        cell_px = whole_cells(self.cell_size_m, self.grid.resolution_m, "cell_size_m")
        ny, nx = self.grid.shape
        if ny % cell_px or nx % cell_px:
            raise ValueError(f"cell_size_m = {self.cell_size_m} m must tile the grid "
                             f"({self.grid.width_m} × {self.grid.height_m} m) exactly")
        if not self.preparations:
            raise ValueError("preparations must hold at least one class")
        if self.weights is not None:
            weights = np.asarray(self.weights, dtype=float)
            if (weights.shape != (len(self.preparations),) or np.any(weights < 0)
                    or not np.isclose(weights.sum(), 1.0)):
                raise ValueError(f"weights must be {len(self.preparations)} non-negative "
                                 f"probabilities summing to 1, got {self.weights}")

    def _probabilities(self) -> np.ndarray:
        if self.weights is None:
            return np.full(len(self.preparations), 1.0 / len(self.preparations))
        return np.asarray(self.weights, dtype=float)

    def __call__(self, rng: np.random.Generator) -> RegolithField:
        _check_rng(rng)
        cell_px = whole_cells(self.cell_size_m, self.grid.resolution_m, "cell_size_m")
        ny, nx = self.grid.shape
        cells = (ny // cell_px, nx // cell_px)
        kind = rng.choice(len(self.preparations), size=cells, p=self._probabilities())
        low = np.array([p.low_ncm3 for p in self.preparations])[kind]
        high = np.array([p.high_ncm3 for p in self.preparations])[kind]
        means = np.exp(rng.uniform(np.log(low), np.log(high)))
        cvs = np.array([p.cv for p in self.preparations])[kind]
        scores = gaussian_random_field(self.grid.shape, self.grid.resolution_m,
                                       self.texture_length_scale_m, rng)
        # E[X] of a log-uniform X on [a, b] is (b - a) / ln(b / a).
        class_means = np.array([(p.high_ncm3 - p.low_ncm3) / np.log(p.high_ncm3 / p.low_ncm3)
                                if p.high_ncm3 > p.low_ncm3 else p.low_ncm3
                                for p in self.preparations])
        return RegolithField(
            name=self.name, x_m=self.grid.x_m, y_m=self.grid.y_m,
            alpha_ncm3=textured_cells(means, cvs, cell_px, scores),
            prior_mean_ncm3=float(self._probabilities() @ class_means),
            meta={"cell_size_m": self.cell_size_m,
                  "preparation": np.array([p.name for p in self.preparations])[kind]})


@dataclass(frozen=True)
class SoftPockets(Layer):
    """Low-strength blobs (loose pockets) blended into log α.

    Inside a pocket log α = log α_pocket; over the ``edge_m`` rim it blends back to the
    base. Centres are uniform over the field, radii uniform, α_pocket log-uniform. Appends
    the centres to ``meta["soft_pocket_centres_xy"]``.

    Attributes:
        count: number of pockets. radius_m: (low, high) core radius [m].
        alpha_ncm3: (low, high) pocket strength [N/cm³]. edge_m: blend rim width [m].
    """

    count: int = 3
    radius_m: tuple[float, float] = (0.3, 0.8)
    alpha_ncm3: tuple[float, float] = (0.05, 0.3)
    edge_m: float = 0.3

    def __post_init__(self) -> None:
        _check_patches(self, "alpha_ncm3")

    def apply(self, field: RegolithField, rng: np.random.Generator) -> RegolithField:
        _check_rng(rng)
        centres = _uniform_points(field, self.count, rng)
        radii = rng.uniform(*self.radius_m, self.count)
        pocket_alpha = np.exp(rng.uniform(*np.log(self.alpha_ncm3), self.count))
        x_m, y_m = field.x_m, field.y_m
        log_alpha = np.log(field.alpha_ncm3)
        # Each pocket in its own box of cells: outside it the taper is 0 and log α unchanged.
        for (cx, cy), radius, alpha in zip(centres, radii, pocket_alpha, strict=True):
            box = patch_window(x_m, y_m, cx, cy, radius + max(self.edge_m, 0.0))
            w = taper(np.hypot(x_m[box[1]][None, :] - cx, y_m[box[0]][:, None] - cy), radius,
                      self.edge_m)
            log_alpha[box] = (1.0 - w) * log_alpha[box] + w * np.log(alpha)
        meta = dict(field.meta)
        meta["soft_pocket_centres_xy"] = np.concatenate(
            [meta.get("soft_pocket_centres_xy", np.empty((0, 2))), centres])
        return replace(field, alpha_ncm3=np.exp(log_alpha), meta=meta)


@dataclass(frozen=True)
class Crusts(Layer):
    """Brittle crust patches (salt or microbial, White Sands calibration by default).

    Discs with a textured breaking stress and a thickness tapering over the rim; the
    granular α underneath is unchanged. Where crusts overlap existing ones the larger value
    wins. Appends the centres to ``meta["crust_centres_xy"]`` (the science targets).

    Attributes:
        count: number of patches. radius_m: (low, high) full-thickness radius [m].
        strength_ncm2: breaking-stress distribution [N/cm²] at pixel level.
        thickness_cm: (low, high) patch thickness [cm]. edge_m: rim width [m].
        texture_length_scale_m: RBF length scale of the stress texture [m].
    """

    count: int = 2
    radius_m: tuple[float, float] = (0.4, 0.8)
    strength_ncm2: LogNormal = WHITE_SANDS_CRUST_STRENGTH_NCM2
    thickness_cm: tuple[float, float] = (0.5 * WHITE_SANDS_CRUST_THICKNESS_CM,
                                         2.0 * WHITE_SANDS_CRUST_THICKNESS_CM)
    edge_m: float = 0.2
    texture_length_scale_m: float = 0.2

    def __post_init__(self) -> None:
        _check_patches(self, "thickness_cm")

    def apply(self, field: RegolithField, rng: np.random.Generator) -> RegolithField:
        _check_rng(rng)
        centres = _uniform_points(field, self.count, rng)
        radii = rng.uniform(*self.radius_m, self.count)
        thickness = rng.uniform(*self.thickness_cm, self.count)
        scores = gaussian_random_field(field.shape, field.resolution_m,
                                       self.texture_length_scale_m, rng)
        strength, depth = crust_patches(field.x_m, field.y_m, centres, radii, thickness,
                                        self.strength_ncm2, self.edge_m, scores)
        if field.crust_strength_ncm2 is not None:
            strength = np.maximum(strength, field.crust_strength_ncm2)
            depth = np.maximum(depth, field.crust_thickness_cm)
        meta = dict(field.meta)
        meta["crust_centres_xy"] = np.concatenate(
            [meta.get("crust_centres_xy", np.empty((0, 2))), centres])
        return replace(field, crust_strength_ncm2=strength, crust_thickness_cm=depth, meta=meta)


@dataclass(frozen=True)
class Elevation(Layer):
    """Rolling topography: a long-length-scale GRF added to the elevation.

    Attributes:
        std_m: standard deviation of the added relief [m].
        length_scale_m: RBF length scale [m]. base_m: constant datum added [m].
    """

    std_m: float = 0.3
    length_scale_m: float = 3.0
    base_m: float = 0.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.std_m) or self.std_m < 0:
            raise ValueError(f"std_m must be finite and >= 0, got {self.std_m}")
        if not np.isfinite(self.length_scale_m) or self.length_scale_m <= 0:
            raise ValueError(f"length_scale_m must be finite and > 0, got {self.length_scale_m}")
        if not np.isfinite(self.base_m):
            raise ValueError(f"base_m must be finite, got {self.base_m}")

    def apply(self, field: RegolithField, rng: np.random.Generator) -> RegolithField:
        relief = self.base_m + self.std_m * gaussian_random_field(
            field.shape, field.resolution_m, self.length_scale_m, rng)
        if field.elevation_m is not None:
            relief = relief + field.elevation_m
        return replace(field, elevation_m=relief)


@dataclass(frozen=True)
class Layered(FieldGenerator):
    """A base generator followed by layers, each drawing from its own child generator.

    The child generators come from ``rng.spawn``, so adding, removing or re-ordering layers
    leaves the draws of the other parts unchanged. The field's ``meta["generator"]`` holds
    this generator's ``repr``.

    Attributes:
        base: the generator of the strength map. layers: applied in order.
    """

    base: FieldGenerator
    layers: tuple[Layer, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.base, FieldGenerator):
            raise TypeError(f"base must be a FieldGenerator, got {type(self.base).__name__}")
        for layer in self.layers:
            if not isinstance(layer, Layer):
                raise TypeError(f"layers must be Layer objects, got {type(layer).__name__}")

    def __call__(self, rng: np.random.Generator) -> RegolithField:
        base_rng, *layer_rngs = _check_rng(rng).spawn(1 + len(self.layers))
        result = self.base(base_rng)
        for layer, child in zip(self.layers, layer_rngs, strict=True):
            result = layer.apply(result, child)
        return replace(result, meta={**result.meta, "generator": repr(self)})

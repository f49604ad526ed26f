"""Exact incremental Gaussian-process regression (kriging) on a fixed grid.

The paper's kernel (SPEC §4, paper Eq. 1 and Table "GPR hyperparameters") is

    k(a, b) = C · exp(−‖a − b‖² / (2 l²)) + n · [a = b],

with fixed hyperparameters l = 0.5 m, n = 0.2 (a *variance*, scikit-learn's
``WhiteKernel(noise_level=0.2)``) and C = 5. The maps are refreshed after every footstep, so
instead of refitting, :class:`IncrementalGP` keeps the Cholesky factor ``L`` of
``K(X, X) + n I`` (n × n, packed) and the grid's mean weights and latent variance; a new
measurement x appends a row ``[cᵀ, l₂₂]`` to L (``c = L⁻¹ K(X, x)``) and changes the grid maps
by the new row ``v = (K(x, grid) − K(x, X) K⁻¹ K(X, grid)) / l₂₂`` of ``L⁻¹ K(X, grid)``:
``var −= v²``, ``mean += a·v``. The result is the exact posterior (it equals a full refit to
round-off; the tests compare it with scikit-learn at 1e-6).

Per-measurement noise. Each measurement may carry its own noise variance nᵢ (``add(...,
noise_var=...)``, ``add_batch(..., noise_var=...)``): the factor is then that of
``K(X, X) + diag(nᵢ)``. Only the diagonal entry of the appended row changes
(``l₂₂² = C + nᵢ − cᵀc``), so the update is the same row append at the same cost. Without it
every measurement gets the model's ``noise_var`` and the arithmetic is exactly that of a
homoscedastic model. :mod:`lsrc_env.mapping.hyperparameters` fits l, C and n by maximum
likelihood.

Cost of one measurement (the environment adds one per footstep). ``L⁻¹ K(X, grid)`` (n × G)
is not stored: its new row needs ``K(grid, X) β`` with ``β = K⁻¹ K(X, x)`` (two triangular
solves, O(n²)). On a tensor grid (``MapGrid.xy``) the kernel factorises,
``K(x_i, grid)[iy, ix] = C · ey_i[iy] · ex_i[ix]``, so the whole row, ``K(x, grid)`` minus
that product and divided by l₂₂, is one small GEMM ``(γ ⊙ Ey)ᵀ Ex`` ((m·ny) × (n + 1) × nx for
m maps) over the data and the new point with coefficients ``γ = [−β; 1]·C/l₂₂``, from tables
of n × (nx + ny) factors: compute-bound, instead of a memory-bound pass over n·G stored
doubles, and no separate pass for the prior term or the scaling. On any other point set the
kernel rows are stored (n × G). :func:`add_point` updates several GPs that share the
measurement positions (the strength and fitness maps of one footstep) with one set of factors
and one GEMM. The std is not stored: the square root of G cells is taken only when
:attr:`IncrementalGP.std` is read.

Prior mean. A zero prior mean makes unexplored ground read as α ≈ 0 ("very soft"), so the prior
mean is explicit: a float (e.g. the scenario prior) or ``"running"`` (the mean of the data seen
so far). With ``w_y = Vᵀ L⁻¹ y`` and ``w_1 = Vᵀ L⁻¹ 1`` (V = L⁻¹ K(X, grid)) accumulated
incrementally, the posterior mean for any prior mean m is ``m + w_y − m · w_1``, so a running
mean that changes with every measurement stays exact without revisiting old data; a fixed
prior accumulates ``w_y − m · w_1`` alone.

Memory. Every allocation that grows with the input is estimated before it is made
(:func:`storage_bytes`, :func:`block_bytes`) and refused above the limit of
:func:`lsrc_env.errors.check_memory`; a batch of m measurements is added in blocks whose
working arrays stay under :data:`BLOCK_BYTES` (an unblocked update of m measurements holds an
(n + m) × m × ny array: 5,000 footsteps on a 100-row grid would ask for 19 GiB).

Uncertainty. :attr:`IncrementalGP.std` is the *latent* standard deviation (the uncertainty of
the underlying field, white noise excluded). scikit-learn's ``predict(return_std=True)`` with a
``WhiteKernel`` in the kernel includes the noise variance, so its std never falls below √n
(≈ 0.447 for n = 0.2); latent var = sklearn var − n.
"""

from __future__ import annotations

import copy as _copy
import math
from typing import Literal

import numpy as np
from scipy.linalg import cholesky, solve_triangular
from scipy.linalg.blas import dtpsv
from scipy.spatial.distance import cdist

from lsrc_env.errors import check_memory
from lsrc_env.mapping._kernels import gp_mean

__all__ = ["BLOCK_BYTES", "IncrementalGP", "MIN_DIAG_FRACTION", "add_point", "block_bytes",
           "block_size", "diagonal_term", "storage_bytes"]

MIN_DIAG_FRACTION = 1e-8
"""Floor on the diagonal term, as a fraction of ``signal_var``.

With ``noise_var = 0`` (noise-free interpolation) two measurements at the same position make
``K`` singular; the diagonal is therefore ``max(noise_var, MIN_DIAG_FRACTION · signal_var)``.
For any realistic noise (the paper's 0.2 against C = 5) the floor is inactive.
"""

_INITIAL_CAPACITY = 64
_FLOAT_BYTES = 8

BLOCK_BYTES = 128 * 1024**2
"""Working memory of one block of :meth:`IncrementalGP.add_batch` [bytes]: a larger batch
is added in blocks of as many measurements as fit (the result is the same posterior)."""

_KNOB = "use a coarser map grid (a larger resolution, a smaller extent) or fewer measurements"


def storage_bytes(capacity: int, grid_cells: int, table_width: int) -> float:
    """Memory an :class:`IncrementalGP` holds with room for ``capacity`` measurements [bytes].

    Args:
        capacity: measurement slots. grid_cells: G, the grid's points.
        table_width: floats of kernel table per measurement: nx + ny on a tensor grid, G
            otherwise.
    """
    per_measurement = 6 + table_width + 0.5 * (capacity + 1)  # x, y, values, L⁻¹y, ...; L
    # The grid copy (2 G), mean weights (up to 2 G), variance, and the mean or std map read.
    return float(_FLOAT_BYTES * (capacity * per_measurement + 6.0 * grid_cells))


def block_bytes(n: int, m: int, grid_cells: int, ny: int | None) -> float:
    """Working memory of one block update adding ``m`` measurements to ``n`` [bytes].

    Args:
        n: measurements already in the model. m: measurements in the block.
        grid_cells: G. ny: grid rows on a tensor grid (None: another point set).

    The arrays: K(X, new) and its two solves (3 n·m), the Schur block and its factor (2 m²),
    the coefficients (3 (n + m)·m), the new rows of L⁻¹K(X, grid) and their square (2 m·G),
    on a tensor grid the weighted factor table ((n + m)·m·ny), and for m > 1 the dense
    factor of the triangular solves (n²).
    """
    n, m = float(n), float(m)
    work = 3 * n * m + 2 * m * m + 3 * (n + m) * m + 2 * m * grid_cells
    if ny is not None:
        work += (n + m) * m * ny
    if m > 1:
        work += n * n
    return _FLOAT_BYTES * work


def block_size(n_total: int, grid_cells: int, ny: int | None) -> int:
    """The most measurements one block of a batch update may add so that its working arrays
    (:func:`block_bytes` without the dense factor, at the largest model of the batch,
    ``n_total`` measurements) fit in :data:`BLOCK_BYTES`; at least 1."""
    lo, hi = 1, max(int(n_total), 1)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        dense = _FLOAT_BYTES * float(n_total - mid) ** 2
        if block_bytes(n_total - mid, mid, grid_cells, ny) - dense <= BLOCK_BYTES:
            lo = mid
        else:
            hi = mid - 1
    return lo


def diagonal_term(noise_var: float | np.ndarray, signal_var: float) -> float | np.ndarray:
    """The diagonal entry of K + diag(n) for measurement noise ``noise_var`` (a float or an
    array), floored at :data:`MIN_DIAG_FRACTION` · ``signal_var`` (see there)."""
    return np.maximum(noise_var, MIN_DIAG_FRACTION * signal_var) if isinstance(
        noise_var, np.ndarray) else max(noise_var, MIN_DIAG_FRACTION * signal_var)


def _packed_size(n: int) -> int:
    """Number of entries of an n × n lower triangle."""
    return n * (n + 1) // 2


def _as_points(xy: np.ndarray, name: str) -> np.ndarray:
    """Validate an array of positions of shape (..., 2) and return it as float (m, 2)."""
    arr = np.asarray(xy, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2) holding (x, y) in metres, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite positions")
    return arr.reshape(-1, 2)


def _finite_float(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return float(value)


def _positive_float(value: float, name: str, allow_zero: bool = False) -> float:
    value = _finite_float(value, name)
    if value < 0.0 or (value == 0.0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value}")
    return value


def _tensor_axes(grid: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(x (nx,), y (ny,))`` if the (G, 2) points are the row-major tensor grid of two axes
    (``grid[iy * nx + ix] == (x[ix], y[iy])``, as ``MapGrid.xy``), else None."""
    xs, ys = np.unique(grid[:, 0]), np.unique(grid[:, 1])
    if xs.size * ys.size != grid.shape[0]:
        return None
    tensor = np.column_stack([np.tile(xs, ys.size), np.repeat(ys, xs.size)])
    return (xs, ys) if np.array_equal(tensor, grid) else None


def kernel_exponent(length_scale_m: float) -> float:
    """The unit SE kernel's exponent per m², ``−1/(2 l²)`` [1/m²].

    Raises:
        ValueError: l so short or long that ``exp(−d²/(2 l²))`` cannot be represented.
    """
    try:
        scale = -0.5 / length_scale_m**2
    except (OverflowError, ZeroDivisionError):  # l² beyond a float either way
        scale = math.nan
    if not (math.isfinite(scale) and scale < 0):
        raise ValueError(f"length_scale_m = {length_scale_m:g} m is too "
                         f"{'short' if length_scale_m < 1 else 'long'} for the kernel "
                         "exp(-d² / (2 l²)) to be represented")
    return scale


def check_prior_mean(prior_mean: float | str) -> float | Literal["running"]:
    """A GP's prior mean: a finite float or ``"running"`` (ValueError otherwise)."""
    if isinstance(prior_mean, str):
        if prior_mean != "running":
            raise ValueError(f"prior_mean must be a float or 'running', got {prior_mean!r}")
        return "running"
    return _finite_float(prior_mean, "prior_mean")


def check_capacity(capacity: int) -> int:
    """A GP's initial room for measurements: a positive int (ValueError otherwise)."""
    if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
        raise ValueError(f"capacity must be a positive int, got {capacity!r}")
    return int(capacity)


def check_measurement(xy, value, noise_var) -> tuple[float, float, float, float | None]:
    """One measurement's checked ``(x, y, value, noise_var)`` (see :meth:`IncrementalGP.add`).

    Raises:
        ValueError: ``xy`` not of shape (2,), NaN/infinite position or value, a value that
            is not one number, a negative or non-finite ``noise_var``.
    """
    pos = np.asarray(xy, dtype=float)
    if pos.shape != (2,):
        raise ValueError(f"xy must have shape (2,), got {pos.shape}")
    x, y = float(pos[0]), float(pos[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError("xy contains NaN or infinite positions")
    val = np.asarray(value, dtype=float)
    if val.shape not in ((), (1,)):
        raise ValueError(f"value must be one number, got shape {val.shape}")
    val = float(val.reshape(()))
    if not math.isfinite(val):
        raise ValueError("values contains NaN or infinite measurements")
    if noise_var is not None:
        noise_var = _positive_float(noise_var, "noise_var", allow_zero=True)
    return x, y, val, noise_var


def check_measurements(xy, values, noise_var) -> tuple[np.ndarray, np.ndarray,
                                                       np.ndarray | None]:
    """m measurements' checked ``(positions (m, 2), values (m,), noise variances (m,) or
    None)`` (see :meth:`IncrementalGP.add_batch`).

    Raises:
        ValueError: bad shapes, NaN/infinite positions or values, a negative or non-finite
            ``noise_var``.
    """
    pos = np.asarray(xy, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"xy must have shape (m, 2), got {pos.shape}")
    vals = np.asarray(values, dtype=float)
    if vals.shape != (pos.shape[0],):
        raise ValueError(f"values must have shape ({pos.shape[0]},) to match xy, "
                         f"got {vals.shape}")
    if not np.all(np.isfinite(pos)):
        raise ValueError("xy contains NaN or infinite positions")
    if not np.all(np.isfinite(vals)):
        raise ValueError("values contains NaN or infinite measurements")
    m = pos.shape[0]
    noise = None
    if noise_var is not None:
        noise = np.broadcast_to(np.asarray(noise_var, dtype=float), (m,)) if np.ndim(
            noise_var) == 0 else np.asarray(noise_var, dtype=float)
        if noise.shape != (m,):
            raise ValueError(f"noise_var must be a float or have shape ({m},) to match xy, "
                             f"got {noise.shape}")
        if not np.all(np.isfinite(noise) & (noise >= 0.0)):
            raise ValueError("noise_var must be finite and >= 0 for every measurement")
    return pos, vals, noise


class IncrementalGP:
    """Exact kriging of a scalar field on a fixed set of grid points, updated per measurement.

    Args:
        grid_xy: (G, 2) grid positions in metres (e.g. ``MapGrid.xy``).
        length_scale_m: RBF length scale l in metres (paper: 0.5).
        signal_var: constant factor C, the prior variance of the field in value units² (paper: 5).
        noise_var: white-noise variance n of one measurement in value units² (paper: 0.2),
            used for every measurement added without its own ``noise_var``. 0 is allowed
            (interpolation); see :data:`MIN_DIAG_FRACTION`.
        prior_mean: a float (explicit prior, e.g. the scenario's prior mean) or ``"running"``
            (the mean of all values added so far). With ``"running"`` and no data, the mean is
            undefined and reported as NaN; pass a float if a map is needed before the first
            measurement.
        capacity: initial number of measurement slots; storage doubles when exceeded, so this
            is only a hint that avoids re-allocation when the final count is known.

    Memory: on a tensor grid (``MapGrid.xy``) the kernel's 1-D factors, capacity × (nx + ny)
    float64 (1000 measurements on a 100 × 150 grid: 2 MB); on any other point set the kernel
    rows, capacity × G (120 MB for the same count and G).
    """

    def __init__(
        self,
        grid_xy: np.ndarray,
        length_scale_m: float = 0.5,
        signal_var: float = 5.0,
        noise_var: float = 0.2,
        prior_mean: float | Literal["running"] = "running",
        capacity: int = _INITIAL_CAPACITY,
    ) -> None:
        grid = np.asarray(grid_xy, dtype=float)
        if grid.ndim != 2 or grid.shape[1] != 2 or grid.shape[0] == 0:
            raise ValueError(f"grid_xy must have shape (G, 2) with G >= 1, got {grid.shape}")
        if not np.all(np.isfinite(grid)):
            raise ValueError("grid_xy contains NaN or infinite positions")
        self._grid = grid.copy()  # own copy: freezing it must not freeze the caller's array
        self._grid.setflags(write=False)
        self._axes = _tensor_axes(self._grid)
        self.length_scale_m = _positive_float(length_scale_m, "length_scale_m")
        self.signal_var = _positive_float(signal_var, "signal_var")
        self.noise_var = _positive_float(noise_var, "noise_var", allow_zero=True)
        self._diag = diagonal_term(self.noise_var, self.signal_var)
        self._exp_scale = kernel_exponent(self.length_scale_m)
        self.prior_mean: float | Literal["running"] = check_prior_mean(prior_mean)
        check_capacity(capacity)
        if self._axes is not None:
            self._axes_xy = np.concatenate(self._axes)  # [x (nx) | y (ny)]
        self._check_storage(int(capacity))
        self._allocate(int(capacity))
        self.reset()

    # ------------------------------------------------------------------ storage
    def _tables(self) -> tuple[str, ...]:
        """Names of the per-measurement arrays (one row or entry per measurement)."""
        return ("_x", "_y", "_noise", "_a_y", "_a_1", "_unit_kxg")

    def _table_width(self) -> int:
        return sum(a.size for a in self._axes) if self._axes is not None else self._grid.shape[0]

    def _check_storage(self, capacity: int, extra_bytes: float = 0.0) -> None:
        """Refuse storage for ``capacity`` measurements (plus ``extra_bytes`` of work) above
        the memory limit, before anything is allocated."""
        g = self._grid.shape[0]
        check_memory(storage_bytes(capacity, g, self._table_width()) + extra_bytes,
                     f"a GP map of {g} grid points with room for {capacity} measurements", _KNOB)

    def _allocate(self, capacity: int) -> None:
        self._x = np.empty((capacity, 2))
        self._y = np.empty(capacity)
        self._noise = np.empty(capacity)  # noise variance of each measurement
        # L packed row by row: row i at [i(i+1)/2, (i+1)(i+2)/2). The first n rows are then a
        # contiguous prefix, so solves never copy a strided (n, n) slice of a larger buffer.
        self._chol = np.empty(_packed_size(capacity))
        self._a_y = np.empty(capacity)  # L⁻¹ y
        self._a_1 = np.empty(capacity)  # L⁻¹ 1
        # K(x_i, grid) / C: on a tensor grid its factors [ex | ey] (K[iy, ix] = C·ey[iy]·ex[ix]),
        # else the row itself.
        self._unit_kxg = np.empty((capacity, self._table_width()))

    def _grow(self, needed: int) -> None:
        capacity = self._x.shape[0]
        if needed <= capacity:
            return
        n = self._n
        new_capacity = max(2 * capacity, needed)
        # The old buffers live until they are copied: both count.
        self._check_storage(new_capacity, storage_bytes(capacity, 0, self._table_width()))
        old = {name: getattr(self, name) for name in (*self._tables(), "_chol")}
        self._allocate(new_capacity)
        for name in self._tables():
            getattr(self, name)[:n] = old[name][:n]
        self._chol[: _packed_size(n)] = old["_chol"][: _packed_size(n)]

    def reset(self) -> None:
        """Forget all measurements (the buffers are kept for reuse)."""
        g = self._grid.shape[0]
        self._n = 0
        self._sum_y = 0.0
        # Mean weights: [w_y, w_1] for a running prior, [w_y − m·w_1] for a fixed prior m.
        self._w = np.zeros((2 if self.prior_mean == "running" else 1, g))
        self._var = np.full(g, self.signal_var)

    def copy(self) -> IncrementalGP:
        """Independent snapshot holding only the used rows."""
        new = _copy.copy(self)
        n = self._n
        for name in self._tables():
            setattr(new, name, getattr(self, name)[:n].copy())
        new._chol = self._chol[: _packed_size(n)].copy()
        new._w, new._var = self._w.copy(), self._var.copy()
        return new

    # ------------------------------------------------------------------ kernel
    def _kernel(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Noise-free covariance C·exp(−‖a−b‖²/(2l²)) between (p, 2) and (q, 2) points."""
        sq = cdist(a, b, "sqeuclidean")
        sq *= self._exp_scale
        np.exp(sq, out=sq)
        sq *= self.signal_var
        return sq

    def _store_unit_rows(self, start: int, pos: np.ndarray) -> None:
        """Write the rows of ``_unit_kxg`` of the points ``pos`` (m, 2) at ``start``: K(p, grid)
        / C, as its 1-D factors [ex | ey] on a tensor grid."""
        m = pos.shape[0]
        out = self._unit_kxg[start:start + m]
        if self._axes is None:
            out[:] = self._kernel(pos, self._grid) / self.signal_var
            return
        nx = self._axes[0].size
        if m == 1:  # a footstep: two subtractions instead of np.repeat (the same floats)
            np.subtract(self._axes[0], pos[0, 0], out=out[0, :nx])
            np.subtract(self._axes[1], pos[0, 1], out=out[0, nx:])
        else:
            np.subtract(self._axes_xy[None, :], np.repeat(pos, (nx, self._axes[1].size), axis=1),
                        out=out)
        out *= out
        out *= self._exp_scale
        np.exp(out, out=out)

    def _combine(self, coef: np.ndarray) -> np.ndarray:
        """(m, G) ``Σᵢ coef[i, j] K(xᵢ, grid) / C`` over the first r rows of the table, for
        ``coef`` (r, m): e.g. a new row of ``L⁻¹ K(X, grid)`` from the coefficients of the old
        measurements and of the new one.

        On a tensor grid ``K(xᵢ, grid)[iy, ix] = C · eyᵢ[iy] · exᵢ[ix]``, so this is one GEMM
        ``(coef ⊙ Ey)ᵀ Ex`` of (m·ny) × r × nx from the factor tables: no r × G array is
        stored or read, and the result comes out in (m, ny, nx) order.
        """
        r, m = coef.shape
        table = self._unit_kxg[:r]
        if self._axes is None:
            return coef.T @ table
        nx = self._axes[0].size
        weighted = (coef[:, :, None] * table[:, None, nx:]).reshape(r, -1)  # (r, m·ny)
        return (weighted.T @ table[:, :nx]).reshape(m, -1)

    def _solve_chol(self, rhs: np.ndarray, trans: bool = False) -> np.ndarray:
        """L⁻¹ rhs (``trans``: L⁻ᵀ rhs) for rhs of shape (n, m)."""
        n = self._n
        if n == 0:
            return rhs
        if rhs.shape[1] == 1:
            # Row-packed lower L is column-packed upper Lᵀ, so L x = b is the transposed solve.
            return dtpsv(n, self._chol, rhs[:, 0], lower=0, trans=int(not trans))[:, None]
        # Row by row: np.tril_indices would add two n(n + 1)/2 index arrays (2n² floats' worth).
        dense = np.zeros((n, n))
        for i in range(n):
            start = _packed_size(i)
            dense[i, : i + 1] = self._chol[start: start + i + 1]
        return solve_triangular(dense, rhs, lower=True, trans=int(trans), check_finite=False)

    # ------------------------------------------------------------------ updates
    def add(self, xy: np.ndarray, value: float, noise_var: float | None = None) -> None:
        """Add one measurement.

        Args:
            xy: (2,) position in metres.
            value: measured value (e.g. α in N/cm³).
            noise_var: noise variance of this measurement in value units² (>= 0); None: the
                model's :attr:`noise_var`.

        Raises:
            ValueError: if ``xy`` does not have shape (2,), anything is NaN/infinite or
                ``noise_var`` is negative.
        """
        x, y, val, noise_var = check_measurement(xy, value, noise_var)
        self._add_one(x, y, val, noise_var)

    def _add_one(self, x: float, y: float, value: float, noise_var: float | None) -> None:
        """One validated measurement (:func:`add_point` for this GP alone)."""
        add_point((self,), x, y, (value,), None if noise_var is None else (noise_var,))

    def add_batch(self, xy: np.ndarray, values: np.ndarray,
                  noise_var: np.ndarray | float | None = None) -> None:
        """Add m measurements at once (a block update of L; exact).

        Cost O(n²·m + n·m·G + m²·G) for n measurements already in the model; for a single
        measurement this is the O(n²) + O(n·G) row append. The measurements go in blocks
        whose working arrays fit in :data:`BLOCK_BYTES`; the memory the update needs is
        checked before anything is allocated.

        Args:
            xy: (m, 2) positions in metres.
            values: (m,) measured values.
            noise_var: (m,) noise variances of the measurements in value units² (>= 0), or
                one float for all of them; None: the model's :attr:`noise_var`.

        Raises:
            ValueError: on bad shapes, NaN/infinite positions or values, or a negative or
                non-finite ``noise_var``.
            TooLargeError: the update would need more memory than the limit
                (:func:`lsrc_env.errors.check_memory`).
        """
        pos, vals, noise = check_measurements(xy, values, noise_var)
        m = pos.shape[0]
        if m == 0:
            return
        n = self._n
        g = self._grid.shape[0]
        ny = None if self._axes is None else self._axes[1].size
        block = block_size(n + m, g, ny)
        capacity = self._x.shape[0]
        grown = 0.0 if n + m <= capacity else storage_bytes(max(2 * capacity, n + m), 0,
                                                            self._table_width())
        check_memory(storage_bytes(capacity, g, self._table_width()) + grown
                     + block_bytes(n + m - block, block, g, ny),
                     f"the GP update of {n} + {m} measurements on {g} grid points", _KNOB)
        self._grow(n + m)
        for start in range(0, m, block):
            sl = slice(start, start + block)
            self._add_block(pos[sl], vals[sl], None if noise is None else noise[sl])

    def _add_block(self, pos: np.ndarray, vals: np.ndarray, noise: np.ndarray | None) -> None:
        """One validated block of m measurements (room for them already allocated)."""
        m = pos.shape[0]
        if m == 1:
            self._add_one(float(pos[0, 0]), float(pos[0, 1]), float(vals[0]),
                          None if noise is None else float(noise[0]))
            return
        n = self._n
        # Bordered Cholesky: [[L, 0], [Cᵀ, L22]] factors [[K, k], [kᵀ, k_new + nI]].
        cross = self._solve_chol(self._kernel(self._x[:n], pos))  # (n, m)
        schur = self._kernel(pos, pos)
        schur[np.diag_indices(m)] += (self._diag if noise is None
                                      else diagonal_term(noise, self.signal_var))
        schur -= cross.T @ cross
        l22 = cholesky(schur, lower=True, check_finite=False)
        # The new rows of V: L22⁻¹ cov(new points, grid | data), with cov = K(new, grid) −
        # K(new, data) K⁻¹ K(data, grid) = C·[−β; I]ᵀ [K(data, grid); K(new, grid)] / C.
        beta = self._solve_chol(cross, trans=True)  # (n, m)
        self._store_unit_rows(n, pos)
        coef = np.vstack([-beta, np.eye(m)])
        coef = self.signal_var * solve_triangular(l22, coef.T, lower=True, check_finite=False).T
        v_new = self._combine(coef)
        a_y = solve_triangular(l22, vals - cross.T @ self._a_y[:n], lower=True,
                               check_finite=False)
        a_1 = solve_triangular(l22, 1.0 - cross.T @ self._a_1[:n], lower=True,
                               check_finite=False)

        sl = slice(n, n + m)
        self._x[sl], self._y[sl] = pos, vals
        self._noise[sl] = self.noise_var if noise is None else noise
        rows = np.hstack([cross.T, l22])  # (m, n + m), lower-triangular part is L's new rows
        for i in range(m):
            self._chol[_packed_size(n + i): _packed_size(n + i + 1)] = rows[i, : n + i + 1]
        self._a_y[sl], self._a_1[sl] = a_y, a_1
        self._w += self._mean_coefficients(a_y, a_1) @ v_new
        self._var -= np.einsum("ij,ij->j", v_new, v_new)
        self._sum_y += float(vals.sum())
        self._n = n + m

    def _mean_coefficients(self, a_y, a_1) -> np.ndarray:
        """What each row of ``_w`` gains per new row of V, from the new entries of L⁻¹y and
        L⁻¹1 (floats, or (m,) arrays for m new rows): (2,) or (2, m) for a running prior,
        (1,) or (1, m) for a fixed one."""
        if self.prior_mean == "running":
            return np.array([a_y, a_1])
        return np.array([a_y - self.prior_mean * a_1])

    # ------------------------------------------------------------------ results
    @property
    def n(self) -> int:
        """Number of measurements in the model."""
        return self._n

    @property
    def grid_xy(self) -> np.ndarray:
        """(G, 2) grid positions in metres (read-only)."""
        return self._grid

    @property
    def positions(self) -> np.ndarray:
        """(n, 2) measurement positions in metres (copy)."""
        return self._x[: self._n].copy()

    @property
    def values(self) -> np.ndarray:
        """(n,) measured values (copy)."""
        return self._y[: self._n].copy()

    @property
    def noise_vars(self) -> np.ndarray:
        """(n,) noise variance of each measurement in value units² (copy): the ``noise_var``
        it was added with, or the model's :attr:`noise_var`."""
        return self._noise[: self._n].copy()

    @property
    def grid_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(w, var)``: the grid state behind :attr:`mean` and :attr:`var`, as read-only views
        (no copy; they follow later measurements until :meth:`reset`), for compiled consumers
        such as the environment's layer refresh.

        ``w`` is (r, G): for a running prior r = 2 and mean = (m + w[0]) − m·w[1], for a fixed
        prior r = 1 and mean = m + w[0], with m = :attr:`prior_mean_value`. ``var`` is the
        (G,) latent variance before clipping at 0 (round-off can leave it slightly below).
        """
        w, var = self._w.view(), self._var.view()
        w.flags.writeable = var.flags.writeable = False
        return w, var

    @property
    def prior_mean_value(self) -> float:
        """The prior mean in effect: the fixed value, or the running data mean (NaN if none)."""
        if self.prior_mean == "running":
            return self._sum_y / self._n if self._n else float("nan")
        return self.prior_mean

    @property
    def mean(self) -> np.ndarray:
        """(G,) posterior mean on the grid, in value units."""
        return gp_mean(self._w, float(self.prior_mean_value))

    @property
    def var(self) -> np.ndarray:
        """(G,) latent posterior variance on the grid (noise excluded), value units²."""
        return np.maximum(self._var, 0.0)

    @property
    def std(self) -> np.ndarray:
        """(G,) latent posterior standard deviation (noise excluded), value units.

        Equals √signal_var far from all measurements. Unlike scikit-learn's
        ``predict(return_std=True)`` it does not include the white noise, so it falls towards 0
        (not √noise_var) where measurements are dense.
        """
        return np.sqrt(self.var)

    def predict(self, xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and latent std at arbitrary points (not necessarily on the grid).

        Cost O(n²·m) for m query points.

        Args:
            xq: (..., 2) query positions in metres.

        Returns:
            ``(mean, std)``, each of shape ``xq.shape[:-1]``; std is latent (noise excluded).

        Raises:
            ValueError: if ``xq`` is not (..., 2) or contains NaN/infinite positions.
        """
        arr = np.asarray(xq, dtype=float)
        pts = _as_points(arr, "xq")
        n = self._n
        w = self._solve_chol(self._kernel(self._x[:n], pts))  # (n, m)
        m = self.prior_mean_value
        mean = m + w.T @ self._a_y[:n] - m * (w.T @ self._a_1[:n])
        var = np.maximum(self.signal_var - np.einsum("ij,ij->j", w, w), 0.0)
        shape = arr.shape[:-1]
        return mean.reshape(shape), np.sqrt(var).reshape(shape)

    def __repr__(self) -> str:
        return (f"IncrementalGP(G={self._grid.shape[0]}, n={self._n}, "
                f"length_scale_m={self.length_scale_m}, signal_var={self.signal_var}, "
                f"noise_var={self.noise_var}, prior_mean={self.prior_mean!r})")


def add_point(gps: tuple[IncrementalGP, ...], x: float, y: float,
              values: tuple[float, ...],
              noise_vars: tuple[float | None, ...] | None = None) -> None:
    """Add one measurement at ``(x, y)`` to one or more GPs, ``values[k]`` to ``gps[k]``.

    The GPs must share the grid, the length scale and every measurement position so far
    (e.g. :class:`~lsrc_env.mapping.maps.StrengthMapper`'s strength and fitness maps, fed
    the same footsteps); each keeps its own C, noise and prior. The kernel factors, the
    distances to the data and one GEMM then serve all of them, which is what a footstep
    costs in the environment. ``noise_vars[k]`` is the measurement's noise variance in
    ``gps[k]`` (None, or ``noise_vars`` None: that GP's ``noise_var``). Arguments are not
    checked (callers validate).

    The block update of :meth:`IncrementalGP.add_batch` for m = 1, with the triangular
    solves as BLAS dtpsv on the packed factor.
    """
    first = gps[0]
    n = first._n
    if noise_vars is None:
        noises = [gp.noise_var for gp in gps]
        diags = [gp._diag for gp in gps]
    else:
        noises = [gp.noise_var if v is None else v for gp, v in zip(gps, noise_vars)]
        diags = [gp._diag if v is None else diagonal_term(v, gp.signal_var)
                 for gp, v in zip(gps, noise_vars)]
    for gp in gps:
        gp._grow(n + 1)
    first._store_unit_rows(n, np.array([[x, y]]))
    unit = first._unit_kxg[n]
    for gp in gps[1:]:
        gp._unit_kxg[n] = unit
    # The new row of V of GP k, Σᵢ coef[i, k] K(xᵢ, grid) / C: −βₖ·Cₖ/l₂₂ for the data,
    # Cₖ/l₂₂ for the new point.
    coef = np.empty((n + 1, len(gps)))
    if n:
        data = first._x[:n]
        unit_data = (data[:, 0] - x) ** 2
        unit_data += (data[:, 1] - y) ** 2
        unit_data *= first._exp_scale
        np.exp(unit_data, out=unit_data)  # K(data, new point) / C
        crosses, l22s = [], []
        for k, gp in enumerate(gps):
            cross = dtpsv(n, gp._chol, unit_data * gp.signal_var, lower=0, trans=1)
            l22 = math.sqrt(gp.signal_var + diags[k] - float(cross @ cross))
            beta = dtpsv(n, gp._chol, cross, lower=0, trans=0)  # K⁻¹ K(data, point)
            np.multiply(beta, -gp.signal_var / l22, out=coef[:n, k])
            crosses.append(cross)
            l22s.append(l22)
    else:
        l22s = [math.sqrt(gp.signal_var + diag) for gp, diag in zip(gps, diags)]
    coef[n] = [gp.signal_var / l22 for gp, l22 in zip(gps, l22s)]
    for k, (gp, value, l22, v) in enumerate(zip(gps, values, l22s, first._combine(coef))):
        if n:
            cross = crosses[k]
            a_y = (value - float(cross @ gp._a_y[:n])) / l22
            a_1 = (1.0 - float(cross @ gp._a_1[:n])) / l22
            gp._chol[_packed_size(n): _packed_size(n) + n] = cross
        else:
            a_y, a_1 = value / l22, 1.0 / l22
        gp._chol[_packed_size(n + 1) - 1] = l22
        gp._x[n] = (x, y)
        gp._y[n] = value
        gp._noise[n] = noises[k]
        gp._a_y[n], gp._a_1[n] = a_y, a_1
        gp._w += gp._mean_coefficients(a_y, a_1)[:, None] * v
        v *= v
        gp._var -= v
        gp._sum_y += value
        gp._n = n + 1

"""Local kriging for big fields: square tiles, each exact on the data within a radius R.

:class:`~lsrc_env.mapping.gp.IncrementalGP` is exact, and a footstep costs it O(n² + n·G)
for n footsteps and G map cells: on a 1 km field G is millions and every footstep rewrites
every cell. :class:`LocalGP` has its interface (``add``, ``add_batch``, per-measurement
noise, a fixed or ``"running"`` prior, ``mean``/``var``/``std``/``grid_weights``,
``predict``, ``copy``, ``reset``), and is exact on *local* data:

- the grid is cut into square tiles of side T (``tile_m``, whole cells, counted from the
  grid's first cell; the last tile of a row or column takes the remainder, 0.5 T to 1.5 T);
- each tile's cells carry the exact posterior of the GP conditioned on the measurements
  within R (``radius_m``) of the tile (of the box spanned by its cell centres), under the
  same kernel and the same prior mean. Every cell is therefore exact on a superset of the
  data within R of it;
- a measurement at x joins the tiles within R of x (created when the first one does), and
  each of them appends one row to its own packed Cholesky factor, as
  :func:`~lsrc_env.mapping.gp.add_point` does on the whole grid: the cells outside those
  tiles are not touched.

Prior mean. The tiles use the GP's prior mean, the global one: a float, or with
``"running"`` the mean of *all* measurements so far, as the exact GP. Each tile keeps the
weights ``w_y = Vᵀ L⁻¹ y`` and ``w_1 = Vᵀ L⁻¹ 1`` of its own data, so that the mean
``m + w_y − m·w_1`` of every cell is exact for the current m without revisiting a tile: a
running prior moves the mean of every cell by a computable amount (far from all data by
exactly Δm), the weights only change near the new measurement.

Error bound (with the default R = :data:`RADIUS_LENGTH_SCALES` · l, 7 m for the paper's
l = 0.5 m). The std is never below the exact GP's (conditioning on a subset of the data
never lowers the variance; round-off aside, 1e-12). The mean differs from the exact GP's by
the influence of the measurements beyond R, and how far a measurement's influence reaches
is a property of the posterior, not of the prior kernel: the prior covariance falls below
1e-3 · C at l·√(2 ln 1000) ≈ 3.7 l (1.9 m), but in dense data each measurement shifts its
neighbours' fit, which shifts theirs, so the mean's response to a footstep decays
exponentially, exp(−d/λ), not as exp(−d²/2l²). λ is the inverse imaginary part of the
nearest complex pole of the smoother's transfer function S(ω)/(S(ω) + n/ρ), S the kernel's
spectral density: λ ≈ √2 · l · √(ln Q)/π with Q = 2π C l² ρ / n, for ρ measurements per m²
of noise variance n. λ is proportional to l and grows only with the root of the log of the
density and of C/n, so R = λ · ln(A / tol) for a tolerance tol on |Δmean|, with A the size
of the data's residuals about the prior. Measured (``docs/local_mapper.md``) on the densest
walk the package ships (0.5 m lanes, a footstep every 0.25 m: ρ = 8 /m², C = 5, n = 0.2 or
per-footstep n from 0.02 to 1, ±2 N/cm³ patches 2.5 N/cm³ off a fixed prior or about a
running one, 40 m field, worst cell at six stages of the walk): max |Δmean| 6e-3, 6e-4,
7e-5, 2e-5 and 8e-7 N/cm³ at R = 3, 4, 5, 6 and 7 m, about a factor 10 per metre
(λ ≈ 0.43 m ≈ 0.9 l; the continuum estimate above gives 0.56 m). The default R = 14 l
(7 m) keeps the stated 1e-3 with a factor of about 1000 to spare; R = 8 l would meet it with
a factor 1.6. This is a measured bound for that regime, not a theorem: much denser data, a
smaller noise or larger residuals need a larger R (λ grows slowly with each, as above).
``radius_m`` scales with ``length_scale_m`` unless set in metres.

Cost of one measurement: for each of the k ≈ (T + 2R)² / T² tiles within R of it, two
triangular solves on the tile's factor, O(n_t²), and one GEMM over the tile's cells; n_t,
the measurements within R of a tile, is bounded by the local density times the area
(T + 2R)², never by the field's size. Memory: the grid maps (the mean weights and the
variance, 3 G floats for a running prior, 2 G for a fixed one) and, per tile that holds data,
its packed factor (n_t²/2 floats) and kernel factor table (n_t·(tx + ty) floats): only the
tiles near the walked ground exist. A measurement is stored once per tile it joins, so on a
small field, where every tile holds every measurement, the local GP costs more than the
exact one (a field under 1.5 T across is a single tile, the exact GP's work). The default
T = 2R: at a uniform density the factor work and storage per footstep go as k · n_t² ∝
(T + 2R)⁴ / T², least at T = 2R (measured on 1 m lanes, 3,800 footsteps, R = 7 m: 2.7 ms and
112 MB of tiles at T = 14 m, 2.7 ms and 175 MB at 7 m, 3.2 ms and 292 MB at 3.5 m).
"""

from __future__ import annotations

import copy as _copy
import math
from typing import Literal

import numpy as np
from scipy.linalg import cholesky, solve_triangular
from scipy.linalg.blas import dtpsv

from lsrc_env.errors import check_memory
from lsrc_env.geometry import UniformGrid, axis_spacing, coordinate_axis
from lsrc_env.mapping._kernels import gp_mean
from lsrc_env.mapping.gp import (
    BLOCK_BYTES,
    _as_points,
    _packed_size,
    _positive_float,
    _tensor_axes,
    check_capacity,
    check_measurement,
    check_measurements,
    check_prior_mean,
    diagonal_term,
    kernel_exponent,
)

__all__ = ["RADIUS_LENGTH_SCALES", "TILE_RADII", "LocalGP", "add_point_local",
           "default_radius_m", "default_tile_m", "union_box"]

RADIUS_LENGTH_SCALES = 14.0
"""Default radius R of the data a tile is exact on, in kernel length scales (module
docstring: 7 m for l = 0.5 m keeps the mean within 1e-3 N/cm³ of the exact GP over a
walk of 0.5 m lanes, measured 8e-7)."""

TILE_RADII = 2.0
"""Default tile side T as a multiple of R (module docstring: the least factor work and
storage per footstep at a uniform density)."""

_INITIAL_TILE_CAPACITY = 32
_FLOAT_BYTES = 8
_KNOB = ("use a coarser map grid (a larger map.resolution_m), a smaller radius_m "
         "or fewer measurements")

Box = tuple[int, int, int, int]
"""A box of map cells ``(iy0, iy1, ix0, ix1)``: rows ``iy0:iy1``, columns ``ix0:ix1``."""


def default_radius_m(length_scale_m: float) -> float:
    """The default data radius of a tile [m]: :data:`RADIUS_LENGTH_SCALES` · l."""
    return RADIUS_LENGTH_SCALES * float(length_scale_m)


def default_tile_m(radius_m: float) -> float:
    """The default tile side [m]: :data:`TILE_RADII` · R."""
    return TILE_RADII * float(radius_m)


def union_box(a: Box | None, b: Box | None) -> Box | None:
    """The smallest box holding boxes ``a`` and ``b`` (an empty box, ``iy0 == iy1``, holds
    nothing; None is every cell)."""
    if a is None or b is None:
        return None
    if a[0] >= a[1] or a[2] >= a[3]:
        return b
    if b[0] >= b[1] or b[2] >= b[3]:
        return a
    return (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))


class _Tile:
    """One tile's cells and the exact GP state of the data within R of it.

    ``xy`` (cap, 2) the tile's measurements; ``chol`` L of K + diag(n) packed row by row;
    ``a_y``, ``a_1``: L⁻¹y and L⁻¹1; ``table`` (cap, tx + ty): each measurement's kernel on
    the tile's cells as 1-D factors ``[ex | ey]`` (K[iy, ix] / C = ey[iy] · ex[ix]).
    """

    __slots__ = ("r0", "r1", "c0", "c1", "n", "xy", "chol", "a_y", "a_1", "table")

    def __init__(self, r0: int, r1: int, c0: int, c1: int, capacity: int) -> None:
        self.r0, self.r1, self.c0, self.c1 = r0, r1, c0, c1
        self.n = 0
        self._allocate(capacity)

    def _allocate(self, capacity: int) -> None:
        self.xy = np.empty((capacity, 2))
        self.chol = np.empty(_packed_size(capacity))
        self.a_y = np.empty(capacity)
        self.a_1 = np.empty(capacity)
        self.table = np.empty((capacity, (self.c1 - self.c0) + (self.r1 - self.r0)))

    @property
    def capacity(self) -> int:
        return self.xy.shape[0]

    @staticmethod
    def bytes_for(capacity: int, width: int) -> float:
        """Storage of a tile with room for ``capacity`` measurements [bytes]."""
        return _FLOAT_BYTES * (capacity * (4.0 + width) + _packed_size(capacity))

    def nbytes(self) -> int:
        return self.xy.nbytes + self.chol.nbytes + self.a_y.nbytes + self.a_1.nbytes \
            + self.table.nbytes

    def grow(self, capacity: int) -> None:
        n, old = self.n, (self.xy, self.chol, self.a_y, self.a_1, self.table)
        self._allocate(capacity)
        self.xy[:n], self.a_y[:n], self.a_1[:n], self.table[:n] = (old[0][:n], old[2][:n],
                                                                   old[3][:n], old[4][:n])
        self.chol[:_packed_size(n)] = old[1][:_packed_size(n)]

    def copy(self) -> _Tile:
        new = _copy.copy(self)
        n = self.n
        new.xy, new.a_y, new.a_1, new.table = (self.xy[:n].copy(), self.a_y[:n].copy(),
                                               self.a_1[:n].copy(), self.table[:n].copy())
        new.chol = self.chol[:_packed_size(n)].copy()
        return new

    def dense_factor(self) -> np.ndarray:
        """(n, n) L, unpacked row by row."""
        n = self.n
        dense = np.zeros((n, n))
        for i in range(n):
            start = _packed_size(i)
            dense[i, : i + 1] = self.chol[start: start + i + 1]
        return dense


class LocalGP:
    """Kriging on a tensor grid, each tile exact on the data within ``radius_m`` of it
    (module docstring); the interface of :class:`~lsrc_env.mapping.gp.IncrementalGP`.

    Args:
        grid: the map grid: a :class:`~lsrc_env.geometry.UniformGrid` (e.g. a ``MapGrid``)
            or its (G, 2) row-major cell centres (``MapGrid.xy``).
        length_scale_m, signal_var, noise_var, prior_mean: the kernel and the prior, as in
            :class:`~lsrc_env.mapping.gp.IncrementalGP`.
        capacity: initial number of measurement slots (grows by doubling).
        radius_m: R [m], > 0: each tile is exact on the measurements within R of it. None:
            :func:`default_radius_m` (14 l), the radius of the stated bound.
        tile_m: T [m], > 0, the tile side (rounded to whole cells, at least one). None:
            :func:`default_tile_m` (2R).

    Raises:
        ValueError: a grid that is not a tensor grid of uniform axes, or a bad value.
        TooLargeError: the grid maps would not fit in the memory limit.
    """

    def __init__(
        self,
        grid: UniformGrid | np.ndarray,
        length_scale_m: float = 0.5,
        signal_var: float = 5.0,
        noise_var: float = 0.2,
        prior_mean: float | Literal["running"] = "running",
        capacity: int = 64,
        radius_m: float | None = None,
        tile_m: float | None = None,
    ) -> None:
        if hasattr(grid, "x_m") and hasattr(grid, "y_m"):
            xs, ys = grid.x_m, grid.y_m
            self._grid_obj = grid
        else:
            pts = np.asarray(grid, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
                raise ValueError(f"grid must be a UniformGrid or a (G, 2) array of cell "
                                 f"centres with G >= 1, got shape {pts.shape}")
            if not np.all(np.isfinite(pts)):
                raise ValueError("grid contains NaN or infinite positions")
            axes = _tensor_axes(pts)
            if axes is None:
                raise ValueError("LocalGP needs a row-major tensor grid (grid[iy * nx + ix] == "
                                 "(x[ix], y[iy]), as MapGrid.xy); use IncrementalGP for any "
                                 "other point set")
            xs, ys = axes
            self._grid_obj = None
        self._x_axis = coordinate_axis(xs, "the grid's x axis", min_size=1)
        self._y_axis = coordinate_axis(ys, "the grid's y axis", min_size=1)
        self._dx, self._dy = axis_spacing(self._x_axis), axis_spacing(self._y_axis)
        self.length_scale_m = _positive_float(length_scale_m, "length_scale_m")
        self.signal_var = _positive_float(signal_var, "signal_var")
        self.noise_var = _positive_float(noise_var, "noise_var", allow_zero=True)
        self._diag = diagonal_term(self.noise_var, self.signal_var)
        self._exp_scale = kernel_exponent(self.length_scale_m)
        self.prior_mean: float | Literal["running"] = check_prior_mean(prior_mean)
        capacity = check_capacity(capacity)
        self.radius_m = (default_radius_m(self.length_scale_m) if radius_m is None
                         else _positive_float(radius_m, "radius_m"))
        self.tile_m = (default_tile_m(self.radius_m) if tile_m is None
                       else _positive_float(tile_m, "tile_m"))
        nx, ny = self._x_axis.size, self._y_axis.size
        # Tiles of T (whole cells) from the grid's first cell; the remainder at the far edge
        # joins the last tile when it is under half a tile, so every tile is 0.5 T to 1.5 T
        # across (a field under 1.5 T across is one tile) and a tile's cells do not depend
        # on how far the field extends beyond it.
        self._tile_cols = max(1, round(self.tile_m / self._dx))
        self._tile_rows = max(1, round(self.tile_m / self._dy))
        self._ntx = max(1, round(nx / self._tile_cols))
        self._nty = max(1, round(ny / self._tile_rows))
        # Each tile column's and row's box of cell centres [m].
        cols = np.arange(self._ntx) * self._tile_cols
        rows = np.arange(self._nty) * self._tile_rows
        self._col_lo = self._x_axis[cols].tolist()
        self._col_hi = self._x_axis[np.append(cols[1:], nx) - 1].tolist()
        self._row_lo = self._y_axis[rows].tolist()
        self._row_hi = self._y_axis[np.append(rows[1:], ny) - 1].tolist()
        rows_maps = 2 if self.prior_mean == "running" else 1
        check_memory(_FLOAT_BYTES * (rows_maps + 2.0) * nx * ny,
                     f"the maps of a local GP on {ny} x {nx} cells", _KNOB)
        self._w = np.zeros((rows_maps, ny, nx))
        self._var = np.full((ny, nx), self.signal_var)
        self._x = np.empty((capacity, 2))
        self._y = np.empty(capacity)
        self._noise = np.empty(capacity)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all measurements (the tiles are dropped, the maps reset to the prior)."""
        self._n = 0
        self._sum_y = 0.0
        self._tiles: dict[int, _Tile] = {}
        self._tile_bytes = 0.0
        self._w[...] = 0.0
        self._var[...] = self.signal_var
        self._changed: Box | None = None  # every cell
        self._changed_tiles: set[Box] | None = None  # the tiles' boxes (None: every cell)
        self._cells_touched = 0

    def copy(self) -> LocalGP:
        """Independent snapshot (tiles and maps copied, only the used rows)."""
        new = _copy.copy(self)
        n = self._n
        new._x, new._y, new._noise = self._x[:n].copy(), self._y[:n].copy(), \
            self._noise[:n].copy()
        new._tiles = {k: t.copy() for k, t in self._tiles.items()}
        new._tile_bytes = float(sum(t.nbytes() for t in new._tiles.values()))
        new._w, new._var = self._w.copy(), self._var.copy()
        new._changed_tiles = None if self._changed_tiles is None else set(self._changed_tiles)
        return new

    def take_changes(self) -> Box | None:
        """The box of cells whose weights or variance changed since the last call (or since
        the model was built or reset), and start a new count.

        Returns:
            ``(iy0, iy1, ix0, ix1)``, rows ``iy0:iy1`` and columns ``ix0:ix1``; an empty
            box ``(0, 0, 0, 0)`` when nothing changed; None when any cell may have (the model
            was built or reset since). A running prior also moves the mean of the cells
            outside the box (by ``Δm · (1 − w_1)``): the caller compares
            :attr:`prior_mean_value`.
        """
        box, self._changed = self._changed, (0, 0, 0, 0)
        self._changed_tiles = set()
        return box

    def take_changed_tiles(self) -> list[Box] | None:
        """As :meth:`take_changes`, but the boxes of the changed tiles one by one (disjoint;
        an empty list when nothing changed, None when any cell may have): two footsteps far
        apart change two small boxes, not the box spanning both. Starts a new count of
        both."""
        tiles, self._changed_tiles = self._changed_tiles, set()
        self._changed = (0, 0, 0, 0)
        return None if tiles is None else sorted(tiles)

    def _grow_global(self, needed: int) -> None:
        capacity = self._x.shape[0]
        if needed <= capacity:
            return
        new = max(2 * capacity, needed)
        check_memory(_FLOAT_BYTES * 4.0 * (new + capacity) + self._tile_bytes,
                     f"a local GP with room for {new} measurements", _KNOB)
        n = self._n
        x, y, noise = self._x, self._y, self._noise
        self._x, self._y, self._noise = np.empty((new, 2)), np.empty(new), np.empty(new)
        self._x[:n], self._y[:n], self._noise[:n] = x[:n], y[:n], noise[:n]

    def _append_global(self, pos: np.ndarray, vals: np.ndarray, noise: np.ndarray) -> None:
        n, m = self._n, pos.shape[0]
        self._grow_global(n + m)
        self._x[n:n + m], self._y[n:n + m], self._noise[n:n + m] = pos, vals, noise
        self._sum_y += float(vals.sum())
        self._n = n + m

    # ------------------------------------------------------------------ tiles
    def _keys_near(self, x: float, y: float) -> list[int]:
        """Keys of the tiles whose box of cell centres lies within R of ``(x, y)``."""
        r = self.radius_m
        x0, y0 = float(self._x_axis[0]), float(self._y_axis[0])
        # A superset of the tile columns and rows by index, then the exact box distance.
        b_lo = max(0, math.floor((x - r - x0) / self._dx / self._tile_cols))
        b_hi = min(self._ntx - 1, math.floor((x + r - x0) / self._dx / self._tile_cols))
        a_lo = max(0, math.floor((y - r - y0) / self._dy / self._tile_rows))
        a_hi = min(self._nty - 1, math.floor((y + r - y0) / self._dy / self._tile_rows))
        keys = []
        r2 = r * r
        for a in range(a_lo, a_hi + 1):
            lo, hi = self._row_lo[a], self._row_hi[a]
            dy = lo - y if y < lo else (y - hi if y > hi else 0.0)
            dy *= dy
            if dy > r2:
                continue
            for b in range(b_lo, b_hi + 1):
                lo, hi = self._col_lo[b], self._col_hi[b]
                dx = lo - x if x < lo else (x - hi if x > hi else 0.0)
                if dx * dx + dy <= r2:
                    keys.append(a * self._ntx + b)
        return keys

    def _tile(self, key: int) -> _Tile:
        tile = self._tiles.get(key)
        if tile is None:
            a, b = divmod(key, self._ntx)
            r0, c0 = a * self._tile_rows, b * self._tile_cols
            r1 = self._y_axis.size if a == self._nty - 1 else r0 + self._tile_rows
            c1 = self._x_axis.size if b == self._ntx - 1 else c0 + self._tile_cols
            nbytes = _Tile.bytes_for(_INITIAL_TILE_CAPACITY, (r1 - r0) + (c1 - c0))
            self._check_tiles(nbytes)
            tile = self._tiles[key] = _Tile(r0, r1, c0, c1, _INITIAL_TILE_CAPACITY)
            self._tile_bytes += nbytes
        return tile

    def _check_tiles(self, extra_bytes: float) -> None:
        check_memory(self._tile_bytes + extra_bytes + self.map_bytes(),
                     f"a local GP of {len(self._tiles) + 1} tiles", _KNOB)

    def _grow_tile(self, tile: _Tile, needed: int) -> None:
        if needed <= tile.capacity:
            return
        new = max(2 * tile.capacity, needed)
        width = tile.table.shape[1]
        old, grown = _Tile.bytes_for(tile.capacity, width), _Tile.bytes_for(new, width)
        self._check_tiles(grown)  # the old buffers live until copied
        tile.grow(new)
        self._tile_bytes += grown - old

    def _unit_row(self, tile: _Tile, x: float, y: float, out: np.ndarray) -> None:
        """Write K((x, y), tile cells) / C as its factors [ex | ey] into ``out``."""
        tx = tile.c1 - tile.c0
        np.subtract(self._x_axis[tile.c0:tile.c1], x, out=out[:tx])
        np.subtract(self._y_axis[tile.r0:tile.r1], y, out=out[tx:])
        out *= out
        out *= self._exp_scale
        np.exp(out, out=out)

    def _mark(self, tile: _Tile) -> None:
        self._cells_touched += (tile.r1 - tile.r0) * (tile.c1 - tile.c0)
        box = (tile.r0, tile.r1, tile.c0, tile.c1)
        self._changed = union_box(self._changed, box)
        if self._changed_tiles is not None:
            self._changed_tiles.add(box)

    def _mean_coefficients(self, a_y, a_1) -> np.ndarray:
        """What each row of the mean weights gains per new row of V (gp.py's)."""
        if self.prior_mean == "running":
            return np.array([a_y, a_1])
        return np.array([a_y - self.prior_mean * a_1])

    # ------------------------------------------------------------------ updates
    def add(self, xy: np.ndarray, value: float, noise_var: float | None = None) -> None:
        """Add one measurement (as :meth:`IncrementalGP.add
        <lsrc_env.mapping.gp.IncrementalGP.add>`).

        Raises:
            ValueError: if ``xy`` does not have shape (2,), anything is NaN/infinite or
                ``noise_var`` is negative.
        """
        x, y, val, noise_var = check_measurement(xy, value, noise_var)
        add_point_local((self,), x, y, (val,), None if noise_var is None else (noise_var,))

    def add_batch(self, xy: np.ndarray, values: np.ndarray,
                  noise_var: np.ndarray | float | None = None) -> None:
        """Add m measurements at once (as :meth:`IncrementalGP.add_batch
        <lsrc_env.mapping.gp.IncrementalGP.add_batch>`): each tile takes the ones within R
        of it in one block update of its factor.

        Raises:
            ValueError: on bad shapes, NaN/infinite positions or values, or a negative or
                non-finite ``noise_var``.
            TooLargeError: the update would need more memory than the limit.
        """
        pos, vals, noise = check_measurements(xy, values, noise_var)
        m = pos.shape[0]
        if noise is None:
            noise = np.full(m, self.noise_var)
        if m == 0:
            return
        if m == 1:
            add_point_local((self,), float(pos[0, 0]), float(pos[0, 1]), (float(vals[0]),),
                            None if noise_var is None else (float(noise[0]),))
            return
        members: dict[int, list[int]] = {}
        for i, (x, y) in enumerate(pos.tolist()):
            for key in self._keys_near(x, y):
                members.setdefault(key, []).append(i)
        self._append_global(pos, vals, noise)
        diag = diagonal_term(noise, self.signal_var)
        for key, idx in members.items():
            tile = self._tile(key)
            sel = np.asarray(idx)
            self._grow_tile(tile, tile.n + sel.size)
            # Blocks whose working arrays fit BLOCK_BYTES (the dense factor, n_t² floats,
            # is needed once per block).
            width = tile.table.shape[1]
            cells = (tile.r1 - tile.r0) * (tile.c1 - tile.c0)
            step = max(1, int(BLOCK_BYTES / _FLOAT_BYTES
                              / (3.0 * (tile.n + sel.size) + width + 2.0 * cells)))
            for start in range(0, sel.size, step):
                part = sel[start:start + step]
                self._tile_add_block(tile, pos[part], vals[part], diag[part])
            self._mark(tile)

    def _kernel(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """C·exp(−‖a−b‖²/(2l²)) between (p, 2) and (q, 2) points."""
        sq = (a[:, None, 0] - b[None, :, 0]) ** 2
        sq += (a[:, None, 1] - b[None, :, 1]) ** 2
        sq *= self._exp_scale
        np.exp(sq, out=sq)
        sq *= self.signal_var
        return sq

    def _tile_add_block(self, tile: _Tile, pos: np.ndarray, vals: np.ndarray,
                        diag: np.ndarray) -> None:
        """Bordered Cholesky update of one tile by m measurements (gp.py's block update on
        the tile's cells); room already allocated."""
        n, m = tile.n, pos.shape[0]
        check_memory(_FLOAT_BYTES * (float(n) * n + 4.0 * (n + m) * m
                                     + 2.0 * m * (tile.r1 - tile.r0) * (tile.c1 - tile.c0))
                     + self._tile_bytes + self.map_bytes(),
                     f"the update of a local GP tile of {n} + {m} measurements", _KNOB)
        if n:
            dense = tile.dense_factor()
            cross = solve_triangular(dense, self._kernel(tile.xy[:n], pos), lower=True,
                                     check_finite=False)
        else:
            dense, cross = None, np.zeros((0, m))
        schur = self._kernel(pos, pos)
        schur[np.diag_indices(m)] += diag
        schur -= cross.T @ cross
        l22 = cholesky(schur, lower=True, check_finite=False)
        beta = (solve_triangular(dense, cross, lower=True, trans=1, check_finite=False)
                if n else cross)
        for i in range(m):
            self._unit_row(tile, float(pos[i, 0]), float(pos[i, 1]), tile.table[n + i])
        coef = np.vstack([-beta, np.eye(m)])
        coef = self.signal_var * solve_triangular(l22, coef.T, lower=True,
                                                  check_finite=False).T
        v_new = _combine(coef, tile.table[:n + m], tile.c1 - tile.c0)  # (m, ty, tx)
        a_y = solve_triangular(l22, vals - cross.T @ tile.a_y[:n], lower=True,
                               check_finite=False)
        a_1 = solve_triangular(l22, 1.0 - cross.T @ tile.a_1[:n], lower=True,
                               check_finite=False)
        tile.xy[n:n + m] = pos
        rows = np.hstack([cross.T, l22])
        for i in range(m):
            tile.chol[_packed_size(n + i): _packed_size(n + i + 1)] = rows[i, : n + i + 1]
        tile.a_y[n:n + m], tile.a_1[n:n + m] = a_y, a_1
        cells = (slice(None), slice(tile.r0, tile.r1), slice(tile.c0, tile.c1))
        self._w[cells] += np.tensordot(self._mean_coefficients(a_y, a_1), v_new, axes=1)
        v_new *= v_new
        self._var[cells[1:]] -= v_new.sum(axis=0)
        tile.n = n + m

    # ------------------------------------------------------------------ results
    @property
    def n(self) -> int:
        """Number of measurements in the model."""
        return self._n

    @property
    def grid_xy(self) -> np.ndarray:
        """(G, 2) grid positions in metres (read-only; built on first read)."""
        if self._grid_obj is not None:
            return self._grid_obj.xy
        xy = getattr(self, "_grid_xy", None)
        if xy is None:
            xy = np.column_stack([np.tile(self._x_axis, self._y_axis.size),
                                  np.repeat(self._y_axis, self._x_axis.size)])
            xy.setflags(write=False)
            self._grid_xy = xy
        return xy

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)`` of the grid."""
        return self._var.shape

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
        """(n,) noise variance of each measurement (copy)."""
        return self._noise[: self._n].copy()

    @property
    def grid_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(w (r, G), var (G,))`` as read-only views, as
        :attr:`IncrementalGP.grid_weights <lsrc_env.mapping.gp.IncrementalGP.grid_weights>`."""
        g = self._var.size
        w, var = self._w.reshape(self._w.shape[0], g), self._var.reshape(g)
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
        return gp_mean(self.grid_weights[0], float(self.prior_mean_value))

    @property
    def var(self) -> np.ndarray:
        """(G,) latent posterior variance on the grid (noise excluded)."""
        return np.maximum(self._var.ravel(), 0.0)

    @property
    def std(self) -> np.ndarray:
        """(G,) latent posterior standard deviation (noise excluded)."""
        return np.sqrt(self.var)

    @property
    def tile_count(self) -> int:
        """Tiles that hold data."""
        return len(self._tiles)

    def tile_boxes(self) -> list[Box]:
        """The boxes of cells of the tiles that hold data (disjoint); every other cell has
        weights 0 and the prior variance: its mean is exactly the prior mean."""
        return [(t.r0, t.r1, t.c0, t.c1) for t in self._tiles.values()]

    @property
    def cells_touched(self) -> int:
        """Map cells rewritten by the updates since the model was built or reset, counted
        once per tile update (the work of the grid maps; a footstep adds the cells of the
        tiles within R of it, however large the field)."""
        return self._cells_touched

    def tile_bytes(self) -> int:
        """Memory of the tiles that hold data [bytes]: their factors, weights, positions and
        kernel tables (what the footsteps add; the grid maps are :meth:`map_bytes`)."""
        return int(sum(t.nbytes() for t in self._tiles.values()))

    def map_bytes(self) -> int:
        """Memory of the grid maps (mean weights and variance) [bytes]."""
        return self._w.nbytes + self._var.nbytes

    def storage_bytes(self) -> int:
        """Memory the model holds [bytes]: the grid maps, the tiles, the measurements."""
        return int(self.map_bytes() + sum(t.nbytes() for t in self._tiles.values())
                   + self._x.nbytes + self._y.nbytes + self._noise.nbytes)

    def predict(self, xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and latent std at arbitrary points: each point is predicted by the
        tile of its map cell (the nearest cell for a point off the grid), so it is exact on
        the data within R of that tile. Cost O(n_t²) per point.

        Args:
            xq: (..., 2) query positions in metres.

        Returns:
            ``(mean, std)``, each of shape ``xq.shape[:-1]``.
        """
        arr = np.asarray(xq, dtype=float)
        pts = _as_points(arr, "xq")
        prior = self.prior_mean_value
        mean = np.full(len(pts), prior)
        var = np.full(len(pts), self.signal_var)
        ix = np.clip(np.rint((pts[:, 0] - self._x_axis[0]) / self._dx), 0,
                     self._x_axis.size - 1).astype(np.intp)
        iy = np.clip(np.rint((pts[:, 1] - self._y_axis[0]) / self._dy), 0,
                     self._y_axis.size - 1).astype(np.intp)
        keys = (np.minimum(iy // self._tile_rows, self._nty - 1) * self._ntx
                + np.minimum(ix // self._tile_cols, self._ntx - 1))
        for key in np.unique(keys).tolist():
            tile = self._tiles.get(key)
            if tile is None or tile.n == 0:
                continue
            sel = np.flatnonzero(keys == key)
            n = tile.n
            w = solve_triangular(tile.dense_factor(), self._kernel(tile.xy[:n], pts[sel]),
                                 lower=True, check_finite=False)
            mean[sel] = prior + w.T @ tile.a_y[:n] - prior * (w.T @ tile.a_1[:n])
            var[sel] = self.signal_var - np.einsum("ij,ij->j", w, w)
        shape = arr.shape[:-1]
        return mean.reshape(shape), np.sqrt(np.maximum(var, 0.0)).reshape(shape)

    def __repr__(self) -> str:
        return (f"LocalGP(shape={self.shape}, n={self._n}, radius_m={self.radius_m:g}, "
                f"tile_m={self.tile_m:g}, tiles={len(self._tiles)}, "
                f"length_scale_m={self.length_scale_m}, signal_var={self.signal_var}, "
                f"noise_var={self.noise_var}, prior_mean={self.prior_mean!r})")


def _combine(coef: np.ndarray, table: np.ndarray, tx: int) -> np.ndarray:
    """(m, ty, tx) ``Σᵢ coef[i, k] K(xᵢ, tile cells) / C`` from the factor table (r, tx + ty)
    and ``coef`` (r, m): one GEMM ``(coef ⊙ Ey)ᵀ Ex`` (gp.py's ``_combine`` on a tile)."""
    r, m = coef.shape
    ty = table.shape[1] - tx
    weighted = (coef[:, :, None] * table[:, None, tx:]).reshape(r, m * ty)
    return (weighted.T @ table[:, :tx]).reshape(m, ty, tx)


def add_point_local(gps: tuple[LocalGP, ...], x: float, y: float, values: tuple[float, ...],
                    noise_vars: tuple[float | None, ...] | None = None) -> None:
    """Add one measurement at ``(x, y)`` to one or more local GPs, ``values[k]`` to
    ``gps[k]`` (:func:`lsrc_env.mapping.gp.add_point` for :class:`LocalGP`).

    The GPs must share the grid, the tiles (radius and tile side), the length scale and
    every measurement position so far (a mapper's strength and fitness maps): the tiles,
    the distances to their data and one GEMM per tile then serve all of them. Arguments are
    not checked (callers validate).
    """
    first = gps[0]
    if noise_vars is None:
        noises = [gp.noise_var for gp in gps]
        diags = [gp._diag for gp in gps]
    else:
        noises = [gp.noise_var if v is None else v for gp, v in zip(gps, noise_vars)]
        diags = [gp._diag if v is None else diagonal_term(v, gp.signal_var)
                 for gp, v in zip(gps, noise_vars)]
    point = np.array([[x, y]])
    for gp, value, noise in zip(gps, values, noises):
        gp._append_global(point, np.array([value]), np.array([noise]))
    m = len(gps)
    signal = [gp.signal_var for gp in gps]
    coef_rows = [None] * m
    for key in first._keys_near(x, y):
        tiles = [gp._tile(key) for gp in gps]
        t0 = tiles[0]
        n = t0.n
        for gp, tile in zip(gps, tiles):
            gp._grow_tile(tile, n + 1)
        first._unit_row(t0, x, y, t0.table[n])
        coef = np.empty((n + 1, m))
        if n:
            data = t0.xy[:n]
            unit = (data[:, 0] - x) ** 2
            unit += (data[:, 1] - y) ** 2
            unit *= first._exp_scale
            np.exp(unit, out=unit)  # K(data, point) / C
        for k, tile in enumerate(tiles):
            c = signal[k]
            if n:
                cross = dtpsv(n, tile.chol, unit * c, lower=0, trans=1)  # L⁻¹ K(data, point)
                l22 = math.sqrt(c + diags[k] - float(cross @ cross))
                beta = dtpsv(n, tile.chol, cross, lower=0, trans=0)  # K⁻¹ K(data, point)
                np.multiply(beta, -c / l22, out=coef[:n, k])
                a_y = (values[k] - float(cross @ tile.a_y[:n])) / l22
                a_1 = (1.0 - float(cross @ tile.a_1[:n])) / l22
                tile.chol[_packed_size(n): _packed_size(n) + n] = cross
            else:
                l22 = math.sqrt(c + diags[k])
                a_y, a_1 = values[k] / l22, 1.0 / l22
            coef[n, k] = c / l22
            tile.chol[_packed_size(n + 1) - 1] = l22
            tile.a_y[n], tile.a_1[n] = a_y, a_1
            coef_rows[k] = (a_y, a_1)
            if k:
                tile.table[n] = t0.table[n]
            tile.xy[n] = (x, y)
            tile.n = n + 1
        v = _combine(coef, t0.table[:n + 1], t0.c1 - t0.c0)
        for k, (gp, tile) in enumerate(zip(gps, tiles)):
            vk = v[k]
            w = gp._w[:, tile.r0:tile.r1, tile.c0:tile.c1]
            mc = gp._mean_coefficients(*coef_rows[k])
            for row in range(mc.shape[0]):
                w[row] += mc[row] * vk
            vk *= vk
            gp._var[tile.r0:tile.r1, tile.c0:tile.c1] -= vk
            gp._mark(tile)

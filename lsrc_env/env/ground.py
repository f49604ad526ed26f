"""The TRUE ground under footsteps and rovers: one bilinear read of a stack of fields.

A step reads the true field at its footsteps (strength, crust strength, crust thickness)
and under its rovers (strength). Through ``RegolithField.alpha_at`` and ``crust_at`` that is
three interpolation calls, each with its own argument checks and index arithmetic; the
:class:`GroundStack` keeps the three layers of one or more fields as one array and reads
them all at once, in one compiled loop (numba; a step reads 1–4 points, where numpy's ~25
calls or a Python-float loop cost 5–20 µs of overhead). The loop repeats the arithmetic of
``RegolithField._interpolate`` operation for operation (bilinear between cell centres,
fractional indices clipped to the grid), so the values are the floats ``alpha_at`` /
``crust_at`` return (``tests/test_vector.py`` checks this on random fields and points, inside
and outside the extent).
"""

from __future__ import annotations

import numba
import numpy as np

from lsrc_env.terrain.fields import RegolithField

__all__ = ["GroundStack"]

_NO_SLOTS = np.empty(0, dtype=np.intp)


@numba.njit(cache=True, error_model="numpy")
def _read_points(cells: np.ndarray, x0: float, y0: float, step: float, nx: int, ny: int,
                 points_xy: np.ndarray, slots: np.ndarray, slot: int) -> np.ndarray:
    """(k, 3) bilinear reads of the stacked ``cells`` at ``points_xy`` (k, 2): point j on slot
    ``slots[j]``, or all on ``slot`` when ``slots`` is empty."""
    k = points_xy.shape[0]
    out = np.empty((k, 3))
    for j in range(k):
        fx = (points_xy[j, 0] - x0) / step
        fx = min(max(fx, 0.0), float(nx - 1))
        fy = (points_xy[j, 1] - y0) / step
        fy = min(max(fy, 0.0), float(ny - 1))
        ix = min(int(fx), nx - 2)
        iy = min(int(fy), ny - 2)
        tx = fx - ix
        ty = fy - iy
        s = slots[j] if slots.size else slot
        row = (s * ny + iy) * nx + ix
        for c in range(3):
            bottom = cells[row, c] * (1.0 - tx) + cells[row + 1, c] * tx
            top = cells[row + nx, c] * (1.0 - tx) + cells[row + nx + 1, c] * tx
            out[j, c] = bottom * (1.0 - ty) + top * ty
    return out


class GroundStack:
    """Strength, crust strength and crust thickness of ``num_fields`` fields on one grid.

    Slot ``i`` holds a field after :meth:`load`; a field on another grid than the first
    loaded one (or with a single cell along an axis) is not stacked (:meth:`stacked` is
    False) and must be read through its own methods.

    Args:
        num_fields: number of slots.
    """

    def __init__(self, num_fields: int) -> None:
        # (num_fields · ny · nx, 3): one row of the three layers per cell, so a corner of
        # every point is one row gather.
        self._cells: np.ndarray | None = None
        self._grid: tuple[np.ndarray, np.ndarray] | None = None
        self._axes: tuple[float, float, float, int, int] | None = None  # see _read_one
        self._stacked = np.zeros(num_fields, dtype=bool)

    def load(self, i: int, field: RegolithField) -> None:
        """Put ``field`` into slot ``i`` (a new episode's field)."""
        x_m, y_m = field.x_m, field.y_m
        if self._grid is None:
            self._grid = (x_m.copy(), y_m.copy())
            self._cells = np.zeros((self._stacked.size * y_m.size * x_m.size, 3))
            if x_m.size > 1 and y_m.size > 1:
                # The scalar path's constants, as the array path computes them.
                self._axes = (float(x_m[0]), float(y_m[0]),
                              float((x_m[-1] - x_m[0]) / (x_m.size - 1)), x_m.size, y_m.size)
        if not (np.array_equal(x_m, self._grid[0]) and np.array_equal(y_m, self._grid[1])
                and x_m.size > 1 and y_m.size > 1):
            self._stacked[i] = False
            return
        g = x_m.size * y_m.size
        cells = self._cells[i * g: (i + 1) * g]
        cells[:, 0] = field.alpha_ncm3.ravel()
        if field.crust_strength_ncm2 is None:
            cells[:, 1:] = 0.0
        else:
            cells[:, 1] = field.crust_strength_ncm2.ravel()
            cells[:, 2] = field.crust_thickness_cm.ravel()
        self._stacked[i] = True

    def stacked(self, i: int) -> bool:
        """Whether slot ``i`` can be read here."""
        return bool(self._stacked[i])

    def read(self, points_xy: np.ndarray, slots: np.ndarray | int) -> np.ndarray:
        """(k, 3) ``[alpha_ncm3, crust_strength_ncm2, crust_thickness_cm]`` at ``points_xy``
        (k, 2), point j on the field of slot ``slots[j]`` (or all on one slot); points
        outside the extent read the nearest edge, as ``RegolithField.alpha_at``."""
        x0, y0, step, nx, ny = self._axes
        pts = np.asarray(points_xy).reshape(-1, 2)
        if pts.dtype != np.float64 or not pts.flags.c_contiguous:
            pts = np.ascontiguousarray(pts, dtype=np.float64)
        if isinstance(slots, (int, np.integer)):
            return _read_points(self._cells, x0, y0, step, nx, ny, pts, _NO_SLOTS, int(slots))
        return _read_points(self._cells, x0, y0, step, nx, ny, pts,
                            np.asarray(slots, dtype=np.intp), 0)

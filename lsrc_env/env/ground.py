"""The TRUE ground under footsteps and rovers: one bilinear read of a stack of fields.

A step reads the true field at its footsteps (strength, crust strength, crust thickness)
and under its rovers (strength). Through ``RegolithField.alpha_at`` and ``crust_at`` that is
three interpolation calls, each with its own argument checks and index arithmetic; the
:class:`GroundStack` keeps the three layers of one or more fields as one array and reads
them all at once. It repeats the arithmetic of ``RegolithField._interpolate`` operation for
operation (bilinear between cell centres, fractional indices clipped to the grid), so the
values are the floats ``alpha_at`` / ``crust_at`` return (``tests/test_vector.py`` checks
this on random fields and points, inside and outside the extent).
"""

from __future__ import annotations

import numpy as np

from lsrc_env.terrain.fields import RegolithField

__all__ = ["GroundStack"]

# Up to this many points a read runs in Python floats: a step reads 1–4 points, where the
# ~25 numpy calls of the array path cost more than the arithmetic (same floats either way).
_SCALAR_POINTS = 8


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
        k = len(points_xy)
        if k <= _SCALAR_POINTS:
            per_point = [int(slots)] * k if np.ndim(slots) == 0 else np.asarray(slots).tolist()
            return np.array([self._read_one(x, y, slot) for (x, y), slot in
                             zip(points_xy.tolist(), per_point)]).reshape(-1, 3)
        x_m, y_m = self._grid
        nx, ny = x_m.size, y_m.size
        step = float((x_m[-1] - x_m[0]) / (x_m.size - 1))  # RegolithField.resolution_m
        # np.clip(·, 0, n - 1) as min(max(·)): the same floats without np.clip's overhead.
        fx = np.minimum(np.maximum((points_xy[..., 0] - x_m[0]) / step, 0.0), nx - 1)
        fy = np.minimum(np.maximum((points_xy[..., 1] - y_m[0]) / step, 0.0), ny - 1)
        ix = np.minimum(fx.astype(np.intp), nx - 2)
        iy = np.minimum(fy.astype(np.intp), ny - 2)
        tx = (fx - ix)[:, None]
        ty = (fy - iy)[:, None]
        cells = self._cells
        row = (np.asarray(slots) * ny + iy) * nx + ix  # the corner (iy, ix) of each point
        bottom = cells[row] * (1.0 - tx) + cells[row + 1] * tx
        top = cells[row + nx] * (1.0 - tx) + cells[row + nx + 1] * tx
        return bottom * (1.0 - ty) + top * ty

    def _read_one(self, x: float, y: float, slot: int) -> list[float]:
        """:meth:`read` of one point in Python floats, operation for operation."""
        x0, y0, step, nx, ny = self._axes
        fx = min(max((x - x0) / step, 0.0), float(nx - 1))
        fy = min(max((y - y0) / step, 0.0), float(ny - 1))
        ix, iy = min(int(fx), nx - 2), min(int(fy), ny - 2)
        tx, ty = fx - ix, fy - iy
        row = (slot * ny + iy) * nx + ix
        (b0, b1), (t0, t1) = (self._cells[row:row + 2].tolist(),
                              self._cells[row + nx:row + nx + 2].tolist())
        return [(p * (1.0 - tx) + q * tx) * (1.0 - ty) + (u * (1.0 - tx) + v * tx) * ty
                for p, q, u, v in zip(b0, b1, t0, t1)]

"""The true regolith field: strength, crusts and elevation on a uniform grid.

A :class:`RegolithField` is the ground truth that the environment uses to simulate physics
(footstep force traces, rover slip) and to score maps. Agents never see it.

Grid convention (docs/DESIGN.md): arrays are indexed ``[iy, ix]`` with shape ``(ny, nx)``;
``x_m`` and ``y_m`` are cell-centre coordinates in metres, uniformly spaced with the same
spacing in x and y, increasing. Points are arrays of shape ``(..., 2)`` holding ``(x, y)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from lsrc_env.geometry import UniformGrid, axis_spacing, coordinate_axis

_SPACING_RTOL = 1e-6


def _grid_array(values: Any, name: str, shape: tuple[int, int], *, positive: bool = False,
                nonnegative: bool = False) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape (ny, nx) = {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite everywhere")
    if positive and np.any(array <= 0):
        raise ValueError(f"{name} must be > 0 everywhere (min {array.min():.3g})")
    if nonnegative and np.any(array < 0):
        raise ValueError(f"{name} must be >= 0 everywhere (min {array.min():.3g})")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class RegolithField:
    """Ground-truth regolith on a uniform grid.

    Attributes:
        name: Scenario or generator name.
        x_m: (nx,) cell-centre x coordinates [m], uniform, increasing.
        y_m: (ny,) cell-centre y coordinates [m], uniform, increasing, same spacing as x.
        alpha_ncm3: (ny, nx) true penetration resistance per unit area α_z [N/cm³], > 0.
        crust_strength_ncm2: (ny, nx) breaking stress of a brittle surface crust [N/cm²],
            0 where there is none; ``None`` for a field without crusts.
        crust_thickness_cm: (ny, nx) crust thickness [cm], 0 where there is none; given
            together with ``crust_strength_ncm2``.
        elevation_m: (ny, nx) surface elevation [m]; ``None`` for a flat field.
        prior_mean_ncm3: the scenario's prior mean of α for kriging [N/cm³]. ``None`` (for
            hand-built fields) takes the field-wide mean of ``alpha_ncm3``.
        meta: scenario metadata, e.g. ``start_xy`` (2,) and ``crust_centres_xy`` (k, 2) [m].

    Arrays are copied on construction and made read-only: the truth cannot be edited by
    accident. Use ``dataclasses.replace`` to derive a modified field (it re-validates).
    """

    name: str
    x_m: np.ndarray
    y_m: np.ndarray
    alpha_ncm3: np.ndarray
    crust_strength_ncm2: np.ndarray | None = None
    crust_thickness_cm: np.ndarray | None = None
    elevation_m: np.ndarray | None = None
    prior_mean_ncm3: float | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name must be a non-empty str, got {self.name!r}")
        x_m, y_m = coordinate_axis(self.x_m, "x_m"), coordinate_axis(self.y_m, "y_m")
        dx, dy = axis_spacing(x_m), axis_spacing(y_m)
        if abs(dx - dy) > _SPACING_RTOL * dx:
            raise ValueError(f"x_m and y_m must have the same spacing (square cells), got "
                             f"{dx:.6g} m and {dy:.6g} m")
        shape = (y_m.size, x_m.size)
        alpha = _grid_array(self.alpha_ncm3, "alpha_ncm3", shape, positive=True)
        if (self.crust_strength_ncm2 is None) != (self.crust_thickness_cm is None):
            raise ValueError("crust_strength_ncm2 and crust_thickness_cm must be given together "
                             "(both arrays or both None)")
        if self.crust_strength_ncm2 is not None:
            strength = _grid_array(self.crust_strength_ncm2, "crust_strength_ncm2", shape,
                                   nonnegative=True)
            thickness = _grid_array(self.crust_thickness_cm, "crust_thickness_cm", shape,
                                    nonnegative=True)
            object.__setattr__(self, "crust_strength_ncm2", strength)
            object.__setattr__(self, "crust_thickness_cm", thickness)
        if self.elevation_m is not None:
            object.__setattr__(self, "elevation_m",
                               _grid_array(self.elevation_m, "elevation_m", shape))
        prior = float(alpha.mean()) if self.prior_mean_ncm3 is None else self.prior_mean_ncm3
        if not isinstance(prior, (int, float, np.floating)) or isinstance(prior, bool):
            raise TypeError(f"prior_mean_ncm3 must be a number, got {type(prior).__name__}")
        if not np.isfinite(prior) or prior <= 0:
            raise ValueError(f"prior_mean_ncm3 must be finite and > 0, got {prior}")
        if not isinstance(self.meta, dict):
            raise TypeError(f"meta must be a dict, got {type(self.meta).__name__}")
        object.__setattr__(self, "x_m", x_m)
        object.__setattr__(self, "y_m", y_m)
        object.__setattr__(self, "alpha_ncm3", alpha)
        object.__setattr__(self, "prior_mean_ncm3", float(prior))

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)``."""
        return self.alpha_ncm3.shape

    @cached_property
    def grid(self) -> UniformGrid:
        """The field's :class:`~lsrc_env.geometry.UniformGrid` (extent, cell lookup, points)."""
        return UniformGrid(self.x_m, self.y_m)

    @property
    def resolution_m(self) -> float:
        """Cell size [m] (the same in x and y)."""
        return axis_spacing(self.x_m)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the cell edges [m] (matplotlib ``extent`` order)."""
        return self.grid.extent

    def _interpolate(self, grid: np.ndarray, xy: Any) -> np.ndarray:
        """Bilinear interpolation of a (ny, nx) grid at points (..., 2), clamped to the edge.

        Index arithmetic only (this runs inside ``env.step``): the fractional index of each
        point is clipped to the grid, so points outside take the value of the nearest edge.
        """
        points = np.asarray(xy, dtype=float)
        if points.ndim == 0 or points.shape[-1] != 2:
            raise ValueError(f"xy must have shape (..., 2) holding (x, y) in metres, got "
                             f"shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("xy must be finite")
        ny, nx = grid.shape
        step = self.resolution_m
        fx = np.clip((points[..., 0] - self.x_m[0]) / step, 0.0, nx - 1)
        fy = np.clip((points[..., 1] - self.y_m[0]) / step, 0.0, ny - 1)
        ix = np.minimum(fx.astype(np.intp), nx - 2)
        iy = np.minimum(fy.astype(np.intp), ny - 2)
        tx = fx - ix
        ty = fy - iy
        bottom = grid[iy, ix] * (1.0 - tx) + grid[iy, ix + 1] * tx
        top = grid[iy + 1, ix] * (1.0 - tx) + grid[iy + 1, ix + 1] * tx
        return bottom * (1.0 - ty) + top * ty

    def alpha_at(self, xy: Any) -> np.ndarray:
        """True strength at points.

        Args:
            xy: (..., 2) points ``(x, y)`` [m]; points outside the grid clamp to the edge.

        Returns:
            (...) α_z [N/cm³], bilinear between cell centres.
        """
        return self._interpolate(self.alpha_ncm3, xy)

    def crust_at(self, xy: Any) -> tuple[np.ndarray, np.ndarray]:
        """Crust breaking stress and thickness at points.

        Args:
            xy: (..., 2) points ``(x, y)`` [m].

        Returns:
            ``(strength_ncm2, thickness_cm)``, each (...), bilinear; zeros without crusts.
        """
        if self.crust_strength_ncm2 is None:
            zeros = np.zeros_like(self.alpha_at(xy))
            return zeros, zeros.copy()
        return (self._interpolate(self.crust_strength_ncm2, xy),
                self._interpolate(self.crust_thickness_cm, xy))

    @cached_property
    def _slope_deg(self) -> np.ndarray:
        if self.elevation_m is None:
            slope = np.zeros(self.shape)
        else:
            dz_dy, dz_dx = np.gradient(self.elevation_m, self.resolution_m)
            slope = np.degrees(np.arctan(np.hypot(dz_dx, dz_dy)))
        slope.setflags(write=False)
        return slope

    def slope_deg(self) -> np.ndarray:
        """Surface inclination [degrees], (ny, nx), from central differences of elevation.

        Zero everywhere for a field without elevation. Computed once and cached (read-only).
        """
        return self._slope_deg

    def slope_at(self, xy: Any) -> np.ndarray:
        """Surface inclination [degrees] at points (..., 2), bilinear, clamped to the edge."""
        return self._interpolate(self._slope_deg, xy)

    def cell_mean(self, xmin: float, xmax: float, ymin: float, ymax: float) -> float:
        """Mean α [N/cm³] over the grid cells whose centres lie in [xmin, xmax) × [ymin, ymax).

        Half-open bounds, so adjacent boxes partition the cells between them.

        Raises:
            ValueError: if the box holds no cell centre.
        """
        in_x = (self.x_m >= xmin) & (self.x_m < xmax)
        in_y = (self.y_m >= ymin) & (self.y_m < ymax)
        if not in_x.any() or not in_y.any():
            raise ValueError(f"box x [{xmin}, {xmax}) × y [{ymin}, {ymax}) m holds no cell "
                             f"centre of the field (extent {self.extent})")
        return float(self.alpha_ncm3[np.ix_(in_y, in_x)].mean())

"""Planar geometry shared by every stage: uniform grids and distances to segments.

One grid convention holds across the package (docs/DESIGN.md): arrays are indexed
``[iy, ix]`` with shape ``(ny, nx)``; ``x_m`` (nx,) and ``y_m`` (ny,) are cell-centre
coordinates in metres, uniformly spaced, increasing; points are arrays of shape ``(..., 2)``
holding ``(x, y)`` in metres. :class:`UniformGrid` holds that geometry (axis validation,
extent, cell index, cell-centre points); fields, maps, planning maps and the environment
use it instead of repeating the arithmetic.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numba
import numpy as np

from lsrc_env.errors import check_memory, shown

__all__ = ["UniformGrid", "axis_spacing", "cell_edges", "coordinate_axis", "drop_collinear",
           "point_segment_distance", "points_xy", "polyline_distance", "segment_distance",
           "segments_distance"]

_SPACING_RTOL = 1e-6
#: id -> (weak reference, checked uniform) of the axes coordinate_axis returned (read-only).
_VALIDATED: dict[int, tuple[weakref.ref, bool]] = {}
#: The least memory a map on a grid takes per cell [bytes]: one float64 layer.
_GRID_BYTES_PER_CELL = 8


def coordinate_axis(values: Any, name: str, min_size: int = 2,
                    uniform: bool = True) -> np.ndarray:
    """A validated cell-centre axis: 1-D, finite, strictly increasing, uniformly spaced.

    Args:
        values: the cell centres [m].
        name: the argument's name, for the error message.
        min_size: fewest centres allowed (1 allows a single-cell axis).
        uniform: require uniform spacing (to 1e-6 of the mean step).

    Returns:
        A read-only float64 copy; an axis this function returned before is returned as is
        (read-only, so still valid: the grids, maps and planners built per step from one
        map's axes validate them once).

    Raises:
        ValueError: naming ``name`` and what is wrong.
    """
    if isinstance(values, np.ndarray) and not values.flags.writeable:
        seen = _VALIDATED.get(id(values))
        if (seen is not None and seen[0]() is values and (seen[1] or not uniform)
                and values.size >= min_size):
            return values
    axis = np.array(values, dtype=float)
    if axis.ndim != 1 or axis.size < min_size:
        raise ValueError(f"{name} must be a 1-D array of at least {min_size} cell centre"
                         f"{'s' if min_size > 1 else ''}, got shape {axis.shape}")
    if not np.all(np.isfinite(axis)):
        raise ValueError(f"{name} must be finite")
    if axis.size > 1:
        # Finite centres near the float limit can still span, or reach with their outer
        # half cells, beyond it: every length and area of the grid would be inf.
        with np.errstate(over="ignore", invalid="ignore"):
            span = float(axis[-1]) - float(axis[0])
            half = 0.5 * span / (axis.size - 1)
            edges = (float(axis[0]) - half, float(axis[-1]) + half)
        if not all(math.isfinite(v) for v in (span, *edges)):
            raise ValueError(f"{name} spans {float(axis[0]):g}..{float(axis[-1]):g} m: its "
                             "cells reach beyond the largest float")
        steps = np.diff(axis)
        spacing = float(steps.mean())
        if spacing <= 0 or np.any(steps <= 0):
            raise ValueError(f"{name} must be strictly increasing")
        if uniform and np.max(np.abs(steps - spacing)) > _SPACING_RTOL * spacing:
            raise ValueError(f"{name} must be uniformly spaced (steps range "
                             f"{steps.min():.6g}..{steps.max():.6g} m)")
    axis.setflags(write=False)
    key = id(axis)
    _VALIDATED[key] = (weakref.ref(axis, lambda _, key=key: _VALIDATED.pop(key, None)),
                       uniform or axis.size < 2)
    return axis


def axis_spacing(centres: np.ndarray) -> float:
    """Cell size [m] of a uniform cell-centre axis: its mean step (1.0 for a single cell,
    where it is unused)."""
    n = len(centres)
    return float((centres[-1] - centres[0]) / (n - 1)) if n > 1 else 1.0


def cell_edges(centres: np.ndarray) -> tuple[float, float]:
    """``(lo, hi)`` outer cell edges [m] of a uniform cell-centre axis (±0 for one cell)."""
    half = 0.5 * axis_spacing(centres) if len(centres) > 1 else 0.0
    return float(centres[0] - half), float(centres[-1] + half)


@dataclass(frozen=True, eq=False)
class UniformGrid:
    """Cell centres of a uniform grid and the arithmetic on them.

    Attributes:
        x_m: (nx,) cell-centre x [m], uniformly spaced, increasing.
        y_m: (ny,) cell-centre y [m].

    A single-cell axis is allowed (its extent is the centre itself, ±0). The spacing of an
    axis is its mean step ``(c[-1] − c[0]) / (n − 1)`` (:func:`axis_spacing`).
    """

    x_m: np.ndarray
    y_m: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_m", coordinate_axis(self.x_m, "x_m", min_size=1))
        object.__setattr__(self, "y_m", coordinate_axis(self.y_m, "y_m", min_size=1))

    @classmethod
    def from_extent(cls, xmin: float, xmax: float, ymin: float, ymax: float,
                    resolution_m: float) -> UniformGrid:
        """Grid whose cells tile ``[xmin, xmax] × [ymin, ymax]`` (cell edges, metres).

        The number of cells per axis is ``round(width / resolution_m)`` (at least 1), so the
        actual spacing can differ slightly from ``resolution_m`` when the extent is not a
        multiple of it.

        Raises:
            ValueError: an empty or non-finite extent, or ``resolution_m`` not finite > 0.
        """
        bounds = np.array([xmin, xmax, ymin, ymax], dtype=float)
        with np.errstate(over="ignore"):
            spans = bounds[[1, 3]] - bounds[[0, 2]]  # inf for an extent wider than a float
        if not np.all(np.isfinite(bounds)) or not np.all(np.isfinite(spans)) \
                or xmax <= xmin or ymax <= ymin:
            raise ValueError(f"extent must be finite with xmin < xmax and ymin < ymax (a width "
                             f"and height a float can hold), got "
                             f"({float(xmin):g}, {float(xmax):g}, {float(ymin):g}, "
                             f"{float(ymax):g})")
        if not (isinstance(resolution_m, (int, float, np.floating, np.integer))
                and math.isfinite(resolution_m) and resolution_m > 0):
            raise ValueError(f"resolution_m must be finite and > 0, got {resolution_m!r}")

        # Counted in floats first: a fine resolution over a wide extent can be more cells
        # than an int or the memory holds (inf when the ratio overflows).
        with np.errstate(over="ignore"):
            counts = np.maximum(spans / float(resolution_m), 1.0)
        check_memory(float(counts[0]) * float(counts[1]) * _GRID_BYTES_PER_CELL,
                     f"a grid of {counts[0]:.3g} x {counts[1]:.3g} cells",
                     "use a coarser resolution or a smaller extent")

        def centres(lo: float, hi: float) -> np.ndarray:
            count = max(1, round((hi - lo) / resolution_m))
            return lo + (np.arange(count) + 0.5) * ((hi - lo) / count)

        return cls(centres(xmin, xmax), centres(ymin, ymax))

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return (self.y_m.size, self.x_m.size)

    @property
    def size(self) -> int:
        """Number of cells G = ny·nx."""
        return self.y_m.size * self.x_m.size

    @cached_property
    def spacing_m(self) -> tuple[float, float]:
        """Cell size ``(dx, dy)`` [m] (1.0 along a single-cell axis, where it is unused)."""
        return axis_spacing(self.x_m), axis_spacing(self.y_m)

    @cached_property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the cell edges [m] (matplotlib ``extent`` order)."""
        return (*cell_edges(self.x_m), *cell_edges(self.y_m))

    @cached_property
    def xy(self) -> np.ndarray:
        """(G, 2) cell centres [m], row-major: ``xy[iy * nx + ix]`` (read-only)."""
        xx, yy = np.meshgrid(self.x_m, self.y_m)
        xy = np.stack([xx.ravel(), yy.ravel()], axis=1)
        xy.setflags(write=False)
        return xy

    def cell_index(self, xy: Any) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``(iy, ix)`` (int arrays of shape ``xy.shape[:-1]``) of the cells holding
        points ``xy`` (..., 2) [m]; points outside the grid map to the nearest edge cell.

        Raises:
            ValueError: ``xy`` not of shape (..., 2) or not finite.
        """
        pts = np.asarray(xy, dtype=float)
        if pts.ndim == 0 or pts.shape[-1] != 2:
            raise ValueError(f"xy must have shape (..., 2) holding (x, y) in metres, got "
                             f"shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("xy contains NaN or infinite positions")
        dx, dy = self.spacing_m
        ix = np.clip(np.rint((pts[..., 0] - self.x_m[0]) / dx), 0, self.x_m.size - 1)
        iy = np.clip(np.rint((pts[..., 1] - self.y_m[0]) / dy), 0, self.y_m.size - 1)
        return iy.astype(np.intp), ix.astype(np.intp)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """:meth:`cell_index` of one point in Python floats (per-step use): ``(iy, ix)``."""
        dx, dy = self.spacing_m
        ny, nx = self.y_m.size, self.x_m.size
        ix = round((x - float(self.x_m[0])) / dx)
        iy = round((y - float(self.y_m[0])) / dy)
        return min(max(iy, 0), ny - 1), min(max(ix, 0), nx - 1)

    def contains(self, xy: Any) -> np.ndarray:
        """Whether points (..., 2) [m] lie inside the extent (edges included)."""
        xy = np.asarray(xy, dtype=float)
        xmin, xmax, ymin, ymax = self.extent
        return ((xy[..., 0] >= xmin) & (xy[..., 0] <= xmax)
                & (xy[..., 1] >= ymin) & (xy[..., 1] <= ymax))


def points_xy(value: Any, name: str, min_points: int = 0) -> np.ndarray:
    """``value`` as a float (k, 2) array of finite positions [m], k >= ``min_points`` (the one
    check of every list of points a user hands in: goals, plans, waypoints, starts).

    Raises:
        ValueError: not numeric, not of shape (k, 2), fewer than ``min_points`` points, or a
            NaN/inf coordinate; the message names ``name``.
    """
    rows = f"k >= {min_points}" if min_points else "k"
    try:
        pts = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite ({rows}, 2) array of positions [m], got "
                         f"{shown(value)}") from None
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < min_points:
        raise ValueError(f"{name} must be a finite ({rows}, 2) array of positions [m], got "
                         f"shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError(f"{name} must be a finite ({rows}, 2) array of positions [m], got "
                         f"NaN or inf")
    return pts


def point_segment_distance(p, a, b) -> float:
    """Distance [m] from one point ``p`` (2,) to the segment ``a``–``b``, in Python floats.

    For per-step use (a rover's goal check): sequences of two floats in, a float out.
    """
    abx, aby = b[0] - a[0], b[1] - a[1]
    denom = abx * abx + aby * aby
    t = 0.0 if denom == 0 else min(max(((p[0] - a[0]) * abx + (p[1] - a[1]) * aby) / denom,
                                       0.0), 1.0)
    return math.hypot(p[0] - a[0] - t * abx, p[1] - a[1] - t * aby)


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from points (G, 2) to the segment ``a``–``b`` (each (2,))."""
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(points)) if denom == 0 else np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.hypot(*(points - (a + t[:, None] * ab)).T)


def drop_collinear(vertices: np.ndarray, tol_m: float = 1e-9) -> np.ndarray:
    """The polyline ``vertices`` (k, 2) without the vertices that lie within ``tol_m`` of the
    segment joining their neighbours (straight runs of a densely sampled plan, repeated
    points), first and last kept.

    Vertices are dropped in passes, never two neighbours in one pass, so each pass moves the
    polyline by at most ``tol_m`` (a dense plan of a thousand points needs about ten passes):
    distances to the result differ from distances to ``vertices`` by at most ``tol_m`` per
    pass. Returns (k' <= k, 2). Compiled (:func:`_drop_collinear`): the route layer merges a
    rover's plan whenever its route moves.
    """
    v = np.ascontiguousarray(np.asarray(vertices, dtype=float).reshape(-1, 2))
    if len(v) <= 2:
        return v
    return v[_drop_collinear(v, float(tol_m) * float(tol_m))]


@numba.njit(cache=True, error_model="numpy")
def _drop_collinear(v: np.ndarray, tol2: float) -> np.ndarray:
    # The indices of the kept vertices. A pass tests every interior vertex b of the current
    # polyline against its neighbours a, c: t = clip(ab·ac / |ac|², 0, 1) (0 where a = c),
    # off = ab − t·ac, a candidate where |off|² <= tol²; in every run of consecutive
    # candidates the 1st, 3rd, ... are dropped. The sums are written in the order numpy's
    # two-column einsum adds them, so the result does not depend on the compiler.
    idx = np.arange(v.shape[0])
    m = v.shape[0]
    cand = np.zeros(m, dtype=np.bool_)
    while m > 2:
        found = False
        for i in range(m - 2):
            a, b, c = idx[i], idx[i + 1], idx[i + 2]
            acx, acy = v[c, 0] - v[a, 0], v[c, 1] - v[a, 1]
            abx, aby = v[b, 0] - v[a, 0], v[b, 1] - v[a, 1]
            den = acx * acx + acy * acy
            t = (abx * acx + aby * acy) / den if den > 0 else 0.0
            t = min(max(t, 0.0), 1.0)
            ox, oy = abx - t * acx, aby - t * acy
            cand[i] = ox * ox + oy * oy <= tol2
            found |= cand[i]
        if not found:
            break
        out, run = 0, 0
        for i in range(m):
            j = i - 1  # vertex i is interior vertex j of the pass
            if 0 <= j < m - 2 and cand[j]:
                run += 1
                if run % 2 == 1:
                    continue  # dropped: the 1st, 3rd, ... of its run
            else:
                run = 0
            idx[out] = idx[i]
            out += 1
        m = out
    return idx[:m].copy()


def polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance [m] from points (G, 2) to the polyline through ``vertices`` (k, 2).

    The polyline's straight runs are merged first (:func:`drop_collinear`, 1 nm tolerance:
    a dense plan of a thousand points along a few straight legs costs a few segments).
    """
    return segments_distance(points, drop_collinear(vertices))


def segments_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance [m] from points (G, 2) to the nearest segment of ``vertices`` (k, 2), every
    segment as given (no merging; :func:`polyline_distance` merges straight runs first)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(vertices) == 1:
        return np.hypot(*(points - vertices[0]).T)
    d = np.full(len(points), np.inf)
    for a, b in zip(vertices[:-1], vertices[1:]):
        d = np.minimum(d, segment_distance(points, a, b))
    return d

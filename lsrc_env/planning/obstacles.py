"""Obstacle polygons from a binary risk map, and the potential field's closest-boundary query.

Each 8-connected group of occupied cells becomes one obstacle: the exact union of its cell
squares (a shapely Polygon, or a MultiPolygon where cells touch only at corners). For the
planner's inner loop the boundaries are also kept as numpy arrays of edges, so one query
for all obstacles is a handful of vectorised array operations (no shapely call per time
step); the tests check the query against shapely.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from scipy import ndimage

from lsrc_env.planning.base import PlanningMaps

__all__ = ["ObstacleSet", "grid_polygons"]


def grid_polygons(obstacle: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> list:
    """Polygons of the occupied cells of a binary map, one per 8-connected component.

    Args:
        obstacle: (ny, nx) bool, True = occupied.
        x_m: (nx,) uniformly spaced cell-centre x [m].
        y_m: (ny,) uniformly spaced cell-centre y [m].

    Returns:
        Shapely Polygons/MultiPolygons (exact unions of cell squares, collinear vertices
        removed), in the order of the components' first cells in row-major order.
    """
    obstacle = np.asarray(obstacle, dtype=bool)
    dx, dy = x_m[1] - x_m[0], y_m[1] - y_m[0]
    x_edge = np.append(x_m - dx / 2, x_m[-1] + dx / 2)
    y_edge = np.append(y_m - dy / 2, y_m[-1] + dy / 2)
    labels, count = ndimage.label(obstacle, structure=np.ones((3, 3), dtype=bool))
    if count == 0:
        return []
    # Horizontal runs of one label: one box per run keeps the union small.
    padded = np.pad(labels, ((0, 0), (1, 1)))
    change = padded[:, 1:] != padded[:, :-1]
    row_s, col_s = np.nonzero(change[:, :-1] & (padded[:, 1:-1] > 0))
    row_e, col_e = np.nonzero(change[:, 1:] & (padded[:, 1:-1] > 0))
    run_label = labels[row_s, col_s]
    boxes = shapely.box(x_edge[col_s], y_edge[row_s], x_edge[col_e + 1], y_edge[row_s + 1])
    order = np.argsort(run_label, kind="stable")
    bounds = np.searchsorted(run_label[order], np.arange(1, count + 2))
    polygons = [shapely.union_all(boxes[order[bounds[i]:bounds[i + 1]]]) for i in range(count)]
    return list(shapely.simplify(polygons, 0.0))


class ObstacleSet:
    """Obstacle polygons with a fast closest-boundary query.

    All boundary edges sit in flat arrays, obstacle i owning slots [i W, (i + 1) W) (padded
    to the longest boundary W), so one query is a few array operations over all of them.
    Inside or outside follows from the closest boundary point and the outward normal there
    (the edge normal, or at a vertex the normalised sum of its two edge normals), which is
    exact for polygons in 2-D and needs no second pass over the edges.

    Args:
        polygons: shapely Polygons or MultiPolygons, one per obstacle.
        min_distance_m: floor on the reported distance [m], so that 1/D² stays finite on a
            boundary and inside an obstacle.

    Attributes:
        polygons: the obstacles, as given.
        union: their union (prepared), for intersection tests.
    """

    def __init__(self, polygons: Sequence, min_distance_m: float = 1e-3) -> None:
        if not (math.isfinite(min_distance_m) and min_distance_m > 0):
            raise ValueError(f"min_distance_m must be a positive finite number, got "
                             f"{min_distance_m!r}")
        polygons = list(polygons)
        for i, poly in enumerate(polygons):
            if not isinstance(poly, (shapely.Polygon, shapely.MultiPolygon)) or poly.is_empty:
                raise TypeError(f"polygons[{i}] must be a non-empty shapely Polygon or "
                                f"MultiPolygon, got {type(poly).__name__}")
        self.polygons = polygons
        self.min_distance_m = float(min_distance_m)
        self.union = shapely.union_all(polygons) if polygons else shapely.Polygon()
        shapely.prepare(self.union)
        per_obstacle = [_edges(poly) for poly in polygons]
        width = max((e.shape[1] for e in per_obstacle), default=1)
        store = np.zeros((5, len(polygons), width, 2))
        for i, e in enumerate(per_obstacle):
            # Pads repeat the first vertex as zero-length edges: a real boundary point with
            # that vertex's normal, so they never change a result.
            store[:, i] = e[:, :1]
            store[1, i] = 0.0
            store[:, i, : e.shape[1]] = e
        self._width = width
        self._offsets = np.arange(len(polygons)) * width
        # Flat (m * W,) component arrays: the query is then a few 1-D numpy operations.
        flat = store.reshape(5, -1, 2)
        self._ax, self._ay = flat[0].T
        self._abx, self._aby = flat[1].T
        # Row 3e + j: outward normal of edge e on the edge (j = 0), at its start vertex
        # (j = 1), at its end vertex (j = 2).
        self._normals = flat[2:].transpose(1, 0, 2).reshape(-1, 2)
        length_sq = self._abx**2 + self._aby**2
        safe = np.where(length_sq > 0, length_sq, 1.0)
        self._inv_len_sq = np.where(length_sq > 0, 1.0 / safe, 0.0)

    @classmethod
    def from_grid(cls, obstacle: np.ndarray, x_m: np.ndarray, y_m: np.ndarray,
                  min_distance_m: float = 1e-3) -> ObstacleSet:
        """Obstacles from a binary (ny, nx) map on cell centres ``x_m`` (nx,), ``y_m`` (ny,)."""
        return cls(grid_polygons(obstacle, x_m, y_m), min_distance_m)

    @classmethod
    def from_maps(cls, maps: PlanningMaps, min_distance_m: float = 1e-3) -> ObstacleSet:
        """Obstacles from the obstacle layer of planning maps."""
        return cls.from_grid(maps.obstacle, maps.x_m, maps.y_m, min_distance_m)

    def __len__(self) -> int:
        return len(self.polygons)

    def __repr__(self) -> str:
        return (f"ObstacleSet({len(self)} obstacles, {self._width} edges max, "
                f"min_distance_m={self.min_distance_m})")

    def closest_boundary(self, xy: np.ndarray, margin_m: float = 0.0,
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance to, and repulsion direction from, each obstacle's closest boundary point.

        Args:
            xy: (..., 2) query points [m].
            margin_m: subtracted from the distance [m], as if each obstacle were grown by
                this much, while the direction stays that from the true boundary (so
                inside the margin it still points away from the obstacle, never deeper).

        Returns:
            ``distance_m`` (..., m): distance to the boundary minus ``margin_m``, floored
            at ``min_distance_m``; the floor itself for points inside the obstacle, so that
            its push is strongest.
            ``normal`` (..., m, 2): unit vector from the closest boundary point to the point
            when outside; from the point toward the closest boundary point (the way out)
            when inside; the outward normal when on the boundary.
            ``inside`` (..., m): whether the point lies inside each obstacle.
        """
        xy = np.asarray(xy, dtype=float)
        lead, m = xy.shape[:-1], len(self.polygons)
        px, py = xy.reshape(-1, 2).T
        rx = px[:, None] - self._ax
        ry = py[:, None] - self._ay
        t = (rx * self._abx + ry * self._aby) * self._inv_len_sq
        np.clip(t, 0.0, 1.0, out=t)
        ex = rx - t * self._abx  # from the closest point of each edge to the query point
        ey = ry - t * self._aby
        dist_sq = ex * ex + ey * ey
        k = dist_sq.reshape(px.size, m, self._width).argmin(axis=-1) + self._offsets
        flat = k + (np.arange(px.size) * self._ax.size)[:, None]
        ex, ey, t, dist_sq = (v.ravel()[flat] for v in (ex, ey, t, dist_sq))
        # The outward normal where the closest point lies: on the edge or at a vertex.
        edge = self._normals[3 * k + (t <= 0.0) + 2 * (t >= 1.0)]
        inside = ex * edge[..., 0] + ey * edge[..., 1] < 0.0
        dist = np.sqrt(dist_sq)
        on_boundary = dist <= 1e-12
        scale = np.where(inside, -1.0, 1.0) / np.where(on_boundary, 1.0, dist)
        normal = np.where(on_boundary[..., None], edge,
                          np.stack([ex * scale, ey * scale], axis=-1))
        distance = np.where(inside, self.min_distance_m,
                            np.maximum(dist - margin_m, self.min_distance_m))
        return (distance.reshape(*lead, m), normal.reshape(*lead, m, 2),
                inside.reshape(*lead, m))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether points (..., 2) [m] lie inside each obstacle: (..., m) bool."""
        return self.closest_boundary(xy)[2]

    def intersects(self, geometries: np.ndarray) -> np.ndarray:
        """Whether each shapely geometry touches or enters any obstacle: (n,) bool."""
        if not self.polygons:
            return np.zeros(np.shape(geometries), dtype=bool)
        return shapely.intersects(self.union, geometries)

    def hit_segments(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """Whether segments from ``a_xy`` (n, 2) to ``b_xy`` (n, 2) [m] touch any obstacle."""
        return self.intersects(shapely.linestrings(np.stack([a_xy, b_xy], axis=-2)))


def _edges(geometry) -> np.ndarray:
    """Boundary edges of a polygonal geometry, (5, E, 2): start points, edge vectors, outward
    unit normals, and outward normals at each edge's start and end vertex (the normalised
    sum of the two edge normals there)."""
    rings = []
    for part in shapely.get_parts(shapely.orient_polygons(geometry)):
        for ring in [part.exterior, *part.interiors]:
            xy = shapely.get_coordinates(ring)
            vec = np.diff(xy, axis=0)
            # Exteriors run counter-clockwise and holes clockwise, so the right-hand normal
            # points out of the obstacle.
            n = np.stack([vec[:, 1], -vec[:, 0]], axis=1)
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            vertex = n + np.roll(n, 1, axis=0)
            norm = np.linalg.norm(vertex, axis=1, keepdims=True)
            vertex = np.where(norm > 1e-12, vertex / np.where(norm > 1e-12, norm, 1.0), n)
            rings.append(np.stack([xy[:-1], vec, n, vertex, np.roll(vertex, -1, axis=0)]))
    return np.concatenate(rings, axis=1)

"""The rovers' current routes and what is still unmapped along them (route-aware scouts).

A rover's *route* is the plan it is following (:meth:`ScoutRoverCore.set_plan`), from the
plan vertex nearest the rover on, or, without a plan, the straight line from the rover
through its remaining goals; a virtual rover (ScoutCoverage) never moves, so its route is
its plan or its start→goals line; a rover at the end of a plan that stopped short of its
goals is back on the straight line. A rover that is done (immobilised, or every goal reached)
has no route.

:class:`RouteLayer` turns the routes and the team's std layer into the route channel of the
scouts' windows: inside a corridor of half-width ``corridor_m`` around any route the
observation's std channel (std / √C, clipped to 1), 0 elsewhere and outside the field; and
finds the nearest *unmapped* route cell (std / √C above ``unmapped_std``) to a point.
Everything is read from the estimated maps and the rovers' kinematics, never the truth.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lsrc_env.env.belief import TeamBelief
from lsrc_env.env.types import EpisodeState
from lsrc_env.geometry import drop_collinear

__all__ = ["RouteLayer", "corridor_mask", "current_routes"]


@numba.njit(cache=True, error_model="numpy")
def _mark_corridor(x0: float, dx: float, nx: int, y0: float, dy: float, ny: int,
                   vertices: np.ndarray, radius: float, inside: np.ndarray) -> None:
    # Each segment visits only the cells of its bounding box grown by the radius, with the
    # exact point-to-segment distance of geometry.segment_distance.
    for s in range(vertices.shape[0] - 1):
        ax, ay = vertices[s, 0], vertices[s, 1]
        bx, by = vertices[s + 1, 0], vertices[s + 1, 1]
        abx, aby = bx - ax, by - ay
        denom = abx * abx + aby * aby
        i0 = max(int(math.floor((min(ax, bx) - radius - x0) / dx)), 0)
        i1 = min(int(math.ceil((max(ax, bx) + radius - x0) / dx)), nx - 1)
        j0 = max(int(math.floor((min(ay, by) - radius - y0) / dy)), 0)
        j1 = min(int(math.ceil((max(ay, by) + radius - y0) / dy)), ny - 1)
        for j in range(j0, j1 + 1):
            py = y0 + j * dy
            for i in range(i0, i1 + 1):
                if inside[j, i]:
                    continue
                px = x0 + i * dx
                t = 0.0
                if denom > 0:
                    t = min(max(((px - ax) * abx + (py - ay) * aby) / denom, 0.0), 1.0)
                if math.hypot(px - (ax + t * abx), py - (ay + t * aby)) <= radius:
                    inside[j, i] = True


def corridor_mask(x_m: np.ndarray, y_m: np.ndarray, routes, radius_m: float) -> np.ndarray:
    """(ny, nx) bool: the cells of the uniform grid with centres ``x_m`` (nx,), ``y_m`` (ny,)
    within ``radius_m`` [m] of any route (each (k >= 1, 2) metres; straight runs merged first,
    :func:`~lsrc_env.geometry.drop_collinear`). Each segment checks only the cells near it, so
    the cost follows the routes' length, not the grid's size times their vertex count."""
    nx, ny = len(x_m), len(y_m)
    inside = np.zeros((ny, nx), dtype=np.bool_)
    dx = float(x_m[1] - x_m[0]) if nx > 1 else 1.0
    dy = float(y_m[1] - y_m[0]) if ny > 1 else 1.0
    for route in routes:
        v = drop_collinear(np.asarray(route, dtype=float))
        if len(v) == 1:
            v = np.vstack([v, v])
        _mark_corridor(float(x_m[0]), dx, nx, float(y_m[0]), dy, ny, v, float(radius_m), inside)
    return inside


def current_routes(state: EpisodeState) -> list[np.ndarray]:
    """Every configured rover's current route (module docstring), each (m >= 2, 2) [m];
    rovers without one are left out."""
    routes = []
    plans = state.plans_xy or [None] * len(state.routes_xy)
    for i, planned in enumerate(plans):
        if i < len(state.rovers):
            r = state.rovers[i]
            if r.done:
                continue
            pos = r.pos_m
            route = None
            if planned is not None:
                j = int(np.argmin(np.hypot(*(planned - pos).T)))
                route = planned[j:]
            if route is None or len(route) < 2:  # no plan, or at the end of one short of a goal
                route = np.vstack([pos, r.goals_xy[r.goal_idx:]])
        else:  # a virtual rover
            route = planned if planned is not None else state.routes_xy[i]
        if len(route) >= 2:
            routes.append(route)
    return routes


class RouteLayer:
    """The route channel and the nearest unmapped route cell (module docstring).

    Args:
        window_cells: k, the side of the observation windows (the layer is padded by k // 2).
        corridor_m: half-width of the corridor around a route [m], > 0.
        unmapped_std: std / √C above which a route cell counts as unmapped, in (0, 1).

    Raises:
        ValueError: a corridor or threshold out of range.
    """

    def __init__(self, window_cells: int, corridor_m: float, unmapped_std: float) -> None:
        if not corridor_m > 0:
            raise ValueError(f"route corridor_m must be > 0, got {corridor_m}")
        if not 0 < unmapped_std < 1:
            raise ValueError(f"route unmapped_std must be in (0, 1), got {unmapped_std}")
        self.window = window_cells
        self.corridor_m = float(corridor_m)
        self.unmapped_std = float(unmapped_std)
        self._key: tuple | None = None
        self.padded = np.zeros((window_cells, window_cells), dtype=np.float32)
        self._xy = np.zeros((0, 2))
        self._unmapped_xy = np.zeros((0, 2))

    def reset(self, state: EpisodeState) -> None:
        """Take the episode's map grid (the layer is rebuilt on the next :meth:`update`)."""
        grid = state.grid
        p = self.window // 2
        ny, nx = grid.shape
        self._xy = np.array(grid.xy)
        self._interior = (slice(p, p + ny), slice(p, p + nx))
        self.padded = np.zeros((ny + 2 * p, nx + 2 * p), dtype=np.float32)
        self._key = None

    def update(self, state: EpisodeState, belief: TeamBelief) -> None:
        """Rebuild the layer if the routes or the maps changed since the last call."""
        routes = current_routes(state)
        route_key = tuple(r.tobytes() for r in routes)
        key = (belief.version, route_key)
        if key == self._key:
            return
        ny, nx = state.grid.shape
        if self._key is None or self._key[1] != route_key:  # the corridor moved
            grid = state.grid
            self._inside = corridor_mask(grid.x_m, grid.y_m, routes, self.corridor_m).ravel()
        self._key = key
        inside = self._inside
        std = belief.padded[1][self._interior].ravel()  # std / √C, clipped to 1 (float32)
        layer = np.where(inside, std, np.float32(0.0)).astype(np.float32)
        self.padded[self._interior] = layer.reshape(ny, nx)
        self._unmapped_xy = self._xy[inside & (std > self.unmapped_std)]

    def grid(self) -> np.ndarray:
        """(ny, nx) route channel over the whole map (a view; as of the last update)."""
        return self.padded[self._interior]

    def window_at(self, iy: int, ix: int) -> np.ndarray:
        """(k, k) route channel centred on cell ``(iy, ix)`` (a view)."""
        k = self.window
        return self.padded[iy:iy + k, ix:ix + k]

    def nearest_unmapped(self, x: float, y: float) -> tuple[float, float] | None:
        """Offset [m] from ``(x, y)`` to the nearest unmapped route cell's centre, or None when
        every route cell is mapped (or there is no route)."""
        pts = self._unmapped_xy
        if not len(pts):
            return None
        d = pts - (x, y)
        j = int(np.argmin(np.einsum("ij,ij->i", d, d)))
        return float(d[j, 0]), float(d[j, 1])

"""Grid planner: Dijkstra on an 8-connected grid with a risk cost, then a smooth timed path.

Cost per metre of a cell = 1 + w_risk · p_stuck + w_slip · slip (a missing layer adds
nothing); an edge between neighbouring cells costs its length times the mean of the two
cells' costs. Obstacle cells are impassable by default (or cost ``obstacle_cost_per_m``);
a diagonal step needs both cells beside it passable, so the path never squeezes between
cells that touch only at a corner. A rover that starts inside an obstacle region (a cell
newly marked as obstacle under it) takes the shortest way out of it.

The cell path is then shortened by string pulling (a shortcut replaces a stretch of the
path only if it touches no obstacle and costs no more), its corners are rounded with the
largest fillet (up to ``max_fillet_radius_m``) that stays clear of obstacles, and it is
timed for a point mass with the speed and acceleration limits (and, optionally, the
estimated speed map), stopping at each goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import shapely
from scipy import ndimage
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from lsrc_env.planning.base import (
    W_RISK,
    Path,
    Planner,
    PlanningMaps,
    check_positive,
    fillet_tangent_m,
    register_planner,
    time_parametrise,
    turning_angles,
)
from lsrc_env.planning.obstacles import ObstacleSet

__all__ = ["GridPlanner", "cell_route", "cost_per_m"]

_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
# Cost per metre inside the obstacle region a rover starts in (see GridPlanner._plan).
_ESCAPE_COST_PER_M = 1e3
# Opposite-direction string-pulling passes after the first (see _taut).
_TAUT_PASSES = 3
# Fillet radii tried, as fractions of the largest that fits: halve until clear.
_FILLET_FRACTIONS = 0.5 ** np.arange(8)


def cost_per_m(maps: PlanningMaps, w_risk: float, w_slip: float) -> np.ndarray:
    """Traversal cost per metre (ny, nx) of each cell, >= 1 (obstacles not included)."""
    cost = np.ones(maps.shape)
    if maps.p_stuck is not None:
        cost += w_risk * maps.p_stuck
    if maps.slip is not None:
        cost += w_slip * maps.slip
    return cost


@register_planner("grid")
@dataclass(frozen=True)
class GridPlanner(Planner):
    """Risk-weighted shortest paths on the map grid, visited goal by goal.

    Args:
        w_risk: weight of p_stuck in the cost per metre (10: a cell with p_stuck = 0.5
            costs as much as 6 m of safe ground per metre).
        w_slip: weight of the predicted slip in the cost per metre.
        obstacle_cost_per_m: cost per metre of obstacle cells; None (default) makes them
            impassable.
        max_fillet_radius_m: largest corner fillet [m]; 0 keeps sharp corners (the rover
            then stops at each).
        use_speed_map: cap the speed by the maps' ``speed_mps`` layer.
        max_speed_mps: speed limit [m/s] (paper: 1).
        max_accel_mps2: acceleration limit [m/s²] (paper: 1).
        dt_s: sample interval [s] (paper: 0.01).

    The path's ``info`` holds ``reason`` ("complete" or "goal i unreachable", the path then
    ending at goal i - 1), ``leg_cost`` (the Dijkstra cost of each planned leg, in metres of
    safe ground), ``n_vertices`` and ``fillet_radius_m`` of the smoothed polyline.
    """

    w_risk: float = W_RISK
    w_slip: float = 0.0
    obstacle_cost_per_m: float | None = None
    max_fillet_radius_m: float = 1.0
    use_speed_map: bool = False
    max_speed_mps: float = 1.0
    max_accel_mps2: float = 1.0
    dt_s: float = 0.01

    def __post_init__(self) -> None:
        check_positive(max_speed_mps=self.max_speed_mps, max_accel_mps2=self.max_accel_mps2,
                       dt_s=self.dt_s)
        for name in ("w_risk", "w_slip", "max_fillet_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.obstacle_cost_per_m is not None:
            check_positive(obstacle_cost_per_m=self.obstacle_cost_per_m)

    def _plan(self, start_xy: np.ndarray, goals_xy: np.ndarray, maps: PlanningMaps) -> Path:
        if self.use_speed_map and maps.speed_mps is None:
            raise ValueError("use_speed_map=True needs maps.speed_mps")
        cost = cost_per_m(maps, self.w_risk, self.w_slip)
        passable = ~maps.obstacle
        if self.obstacle_cost_per_m is not None:
            cost = np.where(maps.obstacle, self.obstacle_cost_per_m, cost)
            passable = np.ones_like(passable)
        start_cell = maps.cell_index(start_xy)
        if not passable[start_cell]:
            # A rover on a cell newly marked as obstacle may drive off it: its obstacle
            # region becomes passable at a cost that makes the way out the shortest one.
            labels, _ = ndimage.label(~passable, structure=np.ones((3, 3), dtype=bool))
            region = labels == labels[start_cell]
            passable |= region
            cost = np.where(region, _ESCAPE_COST_PER_M, cost)
        graph = _grid_graph(cost, passable, maps.resolution_m)
        obstacles = ObstacleSet.from_maps(maps)
        blocking = obstacles if self.obstacle_cost_per_m is None else None

        nx = maps.shape[1]
        points = np.vstack([start_xy, goals_xy])
        iy, ix = maps.cell_index(points)
        cells = iy * nx + ix
        dist, pred = dijkstra(graph, directed=True, indices=cells[:-1], return_predecessors=True)
        vertices, goal_vertex, leg_costs = [start_xy[None, :]], [], []
        reason = "complete"
        for leg in range(len(goals_xy)):
            if not np.isfinite(dist[leg, cells[leg + 1]]):
                reason = f"goal {leg} unreachable"
                break
            chain = _chain(pred[leg], cells[leg], cells[leg + 1])
            centres = np.column_stack([maps.x_m[chain % nx], maps.y_m[chain // nx]])
            raw = np.vstack([points[leg], centres[1:-1], points[leg + 1]])
            leg_vertices = _taut(raw, maps, cost, blocking)
            vertices.append(leg_vertices[1:])
            goal_vertex.append(sum(len(v) for v in vertices) - 1)
            leg_costs.append(float(dist[leg, cells[leg + 1]]))
        vertices = np.vstack(vertices)
        radii = _fillet_radii(vertices, np.array(goal_vertex, dtype=int),
                              self.max_fillet_radius_m, obstacles, maps, cost)
        speed_cap = ((lambda xy: maps.sample(maps.speed_mps, xy)) if self.use_speed_map
                     else None)
        path = time_parametrise(vertices, radii, self.max_speed_mps, self.max_accel_mps2,
                                self.dt_s, goals_total=len(goals_xy),
                                goal_vertex=np.array(goal_vertex, dtype=int),
                                speed_cap=speed_cap)
        path.info.update(reason=reason, leg_cost=leg_costs, n_vertices=len(vertices),
                         fillet_radius_m=radii)
        return path


def cell_route(maps: PlanningMaps, start_xy: np.ndarray, goal_xy: np.ndarray, *,
               obstacle_cost_per_m: float, w_risk: float = W_RISK) -> tuple[np.ndarray, bool]:
    """The risk-weighted shortest route from ``start_xy`` to ``goal_xy`` (each (2,) metres)
    through the cells of ``maps``: the raw Dijkstra chain of :class:`GridPlanner` (8-connected,
    cost per metre 1 + ``w_risk`` · P(stuck)), without its smoothing and timing, with
    obstacle cells passable at ``obstacle_cost_per_m`` so that a route always exists.

    Returns:
        ``(xy, crosses)``: the route ((m, 2) metres: the start, the cell centres between,
        the goal) and whether any of its cells is an obstacle.
    """
    cost = np.where(maps.obstacle, obstacle_cost_per_m, cost_per_m(maps, w_risk, 0.0))
    graph = _grid_graph(cost, np.ones(maps.shape, dtype=bool), maps.resolution_m)
    nx = maps.shape[1]
    (iy0, iy1), (ix0, ix1) = maps.cell_index(np.array([start_xy, goal_xy], dtype=float))
    source, target = int(iy0 * nx + ix0), int(iy1 * nx + ix1)
    _, pred = dijkstra(graph, directed=True, indices=source, return_predecessors=True)
    chain = _chain(pred, source, target)
    iy, ix = chain // nx, chain % nx
    xy = np.vstack([start_xy, np.column_stack([maps.x_m[ix], maps.y_m[iy]])[1:-1], goal_xy])
    return xy, bool(maps.obstacle[iy, ix].any())


def _grid_graph(cost: np.ndarray, passable: np.ndarray,
                resolution_m: tuple[float, float]) -> csr_array:
    """Directed 8-connected graph over cells (row-major), edges only into passable cells."""
    ny, nx = cost.shape
    dx, dy = resolution_m
    index = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, weights = [], [], []
    for di, dj in _NEIGHBOURS:
        src = (slice(max(-di, 0), ny - max(di, 0)), slice(max(-dj, 0), nx - max(dj, 0)))
        dst = (slice(max(di, 0), ny + min(di, 0)), slice(max(dj, 0), nx + min(dj, 0)))
        ok = passable[src] & passable[dst]
        if di and dj:
            # No corner cutting: both cells beside the diagonal must be passable too.
            side_a = (src[0], dst[1])
            side_b = (dst[0], src[1])
            ok &= passable[side_a] & passable[side_b]
        length = math.hypot(di * dy, dj * dx)
        rows.append(index[src][ok])
        cols.append(index[dst][ok])
        weights.append(length * 0.5 * (cost[src][ok] + cost[dst][ok]))
    return csr_array((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                     shape=(ny * nx, ny * nx))


def _chain(predecessors: np.ndarray, source: int, target: int) -> np.ndarray:
    """Cell indices from ``source`` to ``target`` along a Dijkstra predecessor array."""
    chain = [target]
    while chain[-1] != source:
        chain.append(int(predecessors[chain[-1]]))
    return np.array(chain[::-1])


def _segment_costs(a: np.ndarray, b: np.ndarray, maps: PlanningMaps,
                   cost: np.ndarray) -> np.ndarray:
    """Cost (n,) of straight segments ``a`` → ``b`` (n, 2): length times the mean cost per
    metre of the cells under points at most a quarter cell apart.

    One compiled pass (:func:`_segment_costs_kernel`) computing what
    ``np.linalg.norm(b - a, axis=1) * maps.sample(cost, _points_on(a, b, maps)).mean(axis=1)``
    computes, float for float (tested): the string pulling calls it thousands of times a
    plan."""
    x_m, y_m = maps.x_m, maps.y_m
    dx, dy = maps.resolution_m
    return _segment_costs_kernel(np.ascontiguousarray(a, dtype=float),
                                 np.ascontiguousarray(b, dtype=float), float(x_m[0]), dx,
                                 x_m.size, float(y_m[0]), dy, y_m.size, 0.25 * min(dx, dy),
                                 cost)


@numba.njit(cache=True, error_model="numpy")
def _block_sum(v: np.ndarray, lo: int, n: int) -> float:
    # numpy's pairwise_sum of v[lo:lo + n] for n <= 128: in order below 8, else eight running
    # sums combined as a tree, then the rest in order.
    if n < 8:
        res = 0.0
        for i in range(n):
            res += v[lo + i]
        return res
    r0, r1, r2, r3 = v[lo], v[lo + 1], v[lo + 2], v[lo + 3]
    r4, r5, r6, r7 = v[lo + 4], v[lo + 5], v[lo + 6], v[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += v[lo + i]
        r1 += v[lo + i + 1]
        r2 += v[lo + i + 2]
        r3 += v[lo + i + 3]
        r4 += v[lo + i + 4]
        r5 += v[lo + i + 5]
        r6 += v[lo + i + 6]
        r7 += v[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += v[lo + i]
        i += 1
    return res


@numba.njit(cache=True, error_model="numpy")
def _pairwise_sum(v: np.ndarray) -> float:
    # numpy's pairwise summation of v (its add.reduce along a contiguous row): blocks of up
    # to 128 (_block_sum), longer runs halved (the first half a multiple of 8) and the halves'
    # sums added. Walked with an explicit stack: numba's cache cannot hold a recursive
    # function.
    n = v.shape[0]
    if n <= 128:
        return _block_sum(v, 0, n)
    los = np.empty(64, np.int64)
    ns = np.empty(64, np.int64)
    phase = np.empty(64, np.int64)
    sums = np.empty(64)
    sp, rp = 1, 0
    los[0], ns[0], phase[0] = 0, n, 0
    while sp:
        lo, m = los[sp - 1], ns[sp - 1]
        if m <= 128:
            sums[rp] = _block_sum(v, lo, m)
            rp += 1
            sp -= 1
            continue
        half = m // 2
        half -= half % 8
        if phase[sp - 1] == 0:  # the first half
            phase[sp - 1] = 1
            los[sp], ns[sp], phase[sp] = lo, half, 0
            sp += 1
        elif phase[sp - 1] == 1:  # the second half
            phase[sp - 1] = 2
            los[sp], ns[sp], phase[sp] = lo + half, m - half, 0
            sp += 1
        else:  # both done: their sum
            rp -= 1
            sums[rp - 1] = sums[rp - 1] + sums[rp]
            sp -= 1
    return sums[0]


@numba.njit(cache=True, error_model="numpy")
def _segment_costs_kernel(a: np.ndarray, b: np.ndarray, x0: float, dx: float, nx: int,
                          y0: float, dy: float, ny: int, quarter_cell: float,
                          cost: np.ndarray) -> np.ndarray:
    # The floats of: the segments' norms; _sample_count and np.linspace(0, 1, count + 1);
    # the points a + u (b − a) of _points_on; UniformGrid.cell_index (round half to even,
    # clipped to the grid); the row means (pairwise sums over count + 1, then divided).
    n = a.shape[0]
    length = np.empty(n)
    longest = -np.inf
    for i in range(n):
        ddx, ddy = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
        length[i] = math.sqrt(ddx * ddx + ddy * ddy)
        longest = max(longest, length[i])
    count = max(int(math.ceil(longest / quarter_cell)), 1)
    s = count + 1
    u = np.empty(s)
    step = 1.0 / count
    for k in range(s):
        u[k] = k * step + 0.0
    u[s - 1] = 1.0
    row = np.empty(s)
    out = np.empty(n)
    for i in range(n):
        ax, ay = a[i, 0], a[i, 1]
        ddx, ddy = b[i, 0] - ax, b[i, 1] - ay
        for k in range(s):
            ix = min(max(np.rint((ax + u[k] * ddx - x0) / dx), 0.0), nx - 1.0)
            iy = min(max(np.rint((ay + u[k] * ddy - y0) / dy), 0.0), ny - 1.0)
            row[k] = cost[int(iy), int(ix)]
        out[i] = length[i] * (_pairwise_sum(row) / s)
    return out


def _string_pull(raw: np.ndarray, maps: PlanningMaps, cost: np.ndarray,
                 blocking: ObstacleSet | None) -> np.ndarray:
    """Greedy shortcutting of a polyline (n, 2): from each kept vertex, jump to the last
    vertex before the first shortcut that hits ``blocking`` or costs more than the path."""
    n = raw.shape[0]
    if n <= 2:
        return raw
    along = np.concatenate([[0.0], np.cumsum(_segment_costs(raw[:-1], raw[1:], maps, cost))])
    keep = [0]
    i = 0
    while i < n - 1:
        best = i + 1
        j0, batch = i + 2, 16
        while j0 < n:
            # Shortcuts are tested in growing batches: usually many succeed before one fails.
            j = np.arange(j0, min(j0 + batch, n))
            batch *= 2
            a = np.repeat(raw[i][None, :], j.size, axis=0)
            ok = _segment_costs(a, raw[j], maps, cost) <= (along[j] - along[i]) * (1 + 1e-9)
            if blocking is not None:
                ok &= ~blocking.hit_segments(a, raw[j])
            if not ok.all():
                first_bad = int(np.argmin(ok))
                best = int(j[first_bad - 1]) if first_bad > 0 else best
                break
            best = int(j[-1])
            j0 = best + 1
        keep.append(best)
        i = best
    return raw[keep]


def _densify(vertices: np.ndarray, spacing_m: float) -> np.ndarray:
    """The polyline with extra vertices so that no segment is longer than ``spacing_m``."""
    seg = np.diff(vertices, axis=0)
    pieces = np.maximum(np.ceil(np.linalg.norm(seg, axis=1) / spacing_m).astype(int), 1)
    u = np.concatenate([np.arange(k) / k for k in pieces])
    start = np.repeat(np.arange(seg.shape[0]), pieces)
    return np.vstack([vertices[start] + u[:, None] * seg[start], vertices[-1:]])


def _taut(raw: np.ndarray, maps: PlanningMaps, cost: np.ndarray,
          blocking: ObstacleSet | None) -> np.ndarray:
    """Shorten a cell path by string pulling, alternating direction on the densified
    result: a single pass bends where the cell path happened to turn, which on an
    8-connected grid is anywhere along a run of equal-cost moves; the opposite pass then
    pulls each bend back to the corner that causes it. Every pass keeps or lowers the cost.
    """
    path = _string_pull(raw, maps, cost, blocking)
    spacing = min(maps.resolution_m)
    for _ in range(_TAUT_PASSES):
        path = _string_pull(_densify(path, spacing)[::-1], maps, cost, blocking)[::-1]
    return path


def _fillet_radii(vertices: np.ndarray, goal_vertex: np.ndarray, max_radius_m: float,
                  obstacles: ObstacleSet, maps: PlanningMaps, cost: np.ndarray) -> np.ndarray:
    """Largest fillet radius (n,) [m] at each interior non-goal vertex, up to
    ``max_radius_m``, whose corner triangle (tangent point, vertex, tangent point) touches
    no obstacle and no cell dearer than the dearest on the two legs it cuts; 0 where none
    fits (a sharp corner, where the rover stops)."""
    n = vertices.shape[0]
    radii = np.zeros(n)
    if n < 3 or max_radius_m == 0:
        return radii
    angle = turning_angles(vertices)
    seg_len = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    interior = np.arange(1, n - 1)
    turning = interior[np.abs(angle[interior]) > 1e-9]
    turning = turning[~np.isin(turning, goal_vertex)]
    if turning.size == 0:
        return radii
    # Neighbouring fillets share a segment: each may use half of it.
    room = 0.5 * np.minimum(seg_len[turning - 1], seg_len[turning])
    r_fit = np.minimum(max_radius_m, room / np.tan(np.abs(angle[turning]) / 2))
    unit_in = (vertices[turning] - vertices[turning - 1]) / seg_len[turning - 1, None]
    unit_out = (vertices[turning + 1] - vertices[turning]) / seg_len[turning, None]
    pending = np.ones(turning.size, dtype=bool)
    for fraction in _FILLET_FRACTIONS:
        r = r_fit * fraction
        tangent = fillet_tangent_m(r, angle[turning])[:, None]
        corner = np.stack([vertices[turning] - tangent * unit_in, vertices[turning],
                           vertices[turning] + tangent * unit_out], axis=1)
        legs = np.concatenate([_points_on(corner[:, 0], corner[:, 1], maps),
                               _points_on(corner[:, 1], corner[:, 2], maps)], axis=1)
        inner = _points_in_triangles(corner, maps)
        cheap = (maps.sample(cost, inner).max(axis=1)
                 <= maps.sample(cost, legs).max(axis=1) * (1 + 1e-9))
        accept = pending & cheap & ~obstacles.intersects(shapely.polygons(corner))
        radii[turning[accept]] = r[accept]
        pending &= ~accept
        if not pending.any():
            break
    return radii


def _sample_count(length_m: np.ndarray, maps: PlanningMaps) -> int:
    """Samples per unit parameter so that points are at most a quarter cell apart."""
    return max(int(math.ceil(np.max(length_m) / (0.25 * min(maps.resolution_m)))), 1)


def _points_on(a: np.ndarray, b: np.ndarray, maps: PlanningMaps) -> np.ndarray:
    """Points (n, s, 2) along segments ``a`` → ``b`` (n, 2), at most a quarter cell apart."""
    count = _sample_count(np.linalg.norm(b - a, axis=1), maps)
    u = np.linspace(0.0, 1.0, count + 1)
    return a[:, None, :] + u[None, :, None] * (b - a)[:, None, :]


def _points_in_triangles(corners: np.ndarray, maps: PlanningMaps) -> np.ndarray:
    """Points (n, s, 2) covering triangles (n, 3, 2), at most a quarter cell apart."""
    count = _sample_count(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), maps)
    i, j = np.meshgrid(np.arange(count + 1), np.arange(count + 1))
    keep = i + j <= count
    w1, w2 = i[keep] / count, j[keep] / count
    base, e1, e2 = corners[:, 1], corners[:, 0] - corners[:, 1], corners[:, 2] - corners[:, 1]
    return (base[:, None, :] + w1[None, :, None] * e1[:, None, :]
            + w2[None, :, None] * e2[:, None, :])

"""Planner interface, the maps a planner sees, the path it returns, and a planner registry.

A planner sees only :class:`PlanningMaps` built from the *estimated* (scouted) maps, never
the true regolith field; the environment executes the returned :class:`Path` on the truth.

Adding a planner takes a subclass with a ``_plan`` hook and a decorator::

    @register_planner("straight_line")
    @dataclass(frozen=True)
    class StraightLine(Planner):
        speed_mps: float = 0.5

        def _plan(self, start_xy, goals_xy, maps):
            xy = np.vstack([start_xy, goals_xy])
            return time_parametrise(xy, np.zeros(len(xy)), self.speed_mps, 1.0, 0.01,
                                    goals_total=len(goals_xy))

    planner = get_planner("straight_line", speed_mps=0.8)

``Planner.plan`` validates the inputs, times ``_plan`` and fills ``Path.planning_time_s``.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar

import numba
import numpy as np

from lsrc_env.errors import format_extent
from lsrc_env.geometry import UniformGrid, coordinate_axis
from lsrc_env.registry import Registry

__all__ = [
    "Path",
    "Planner",
    "PlanningMaps",
    "available_planners",
    "get_planner",
    "planning_maps",
    "register_planner",
    "time_parametrise",
    "W_RISK",
]

#: The default weight of P(stuck) in a risk-weighted path cost: metres of safe ground per
#: metre at P(stuck) = 1 (the grid planner's ``w_risk``, the target allocation's and the
#: team mission's, ``science.allocation_w_risk``).
W_RISK = 10.0


def _as_layer(values: Any, name: str, shape: tuple[int, int], lo: float,
              hi: float) -> np.ndarray | None:
    """An optional finite (ny, nx) float layer with values in [lo, hi]."""
    if values is None:
        return None
    layer = np.asarray(values, dtype=float)
    if layer.shape != shape:
        raise ValueError(f"{name} must have the obstacle map's shape {shape}, got {layer.shape}")
    if not _finite_within(layer.ravel(), float(lo), float(hi)):
        raise ValueError(f"{name} must be finite and within [{lo}, {hi}]")
    return layer


@numba.njit(cache=True)
def _finite_within(values: np.ndarray, lo: float, hi: float) -> bool:
    # One pass (planners get new maps every step): every value finite and in [lo, hi].
    for v in values:
        if not (math.isfinite(v) and lo <= v <= hi):
            return False
    return True


@dataclass(frozen=True, eq=False)
class PlanningMaps:
    """What a planner may look at: layers of the estimated map on one grid.

    Attributes:
        x_m: (nx,) cell-centre x coordinates [m], uniformly spaced, increasing.
        y_m: (ny,) cell-centre y coordinates [m], uniformly spaced, increasing.
        obstacle: (ny, nx) bool, the thresholded risk map (True = do not enter).
        p_stuck: optional (ny, nx) probability of immobilisation in [0, 1].
        slip: optional (ny, nx) predicted slip in [0, 1].
        speed_mps: optional (ny, nx) predicted rover speed [m/s], >= 0.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    obstacle: np.ndarray
    p_stuck: np.ndarray | None = None
    slip: np.ndarray | None = None
    speed_mps: np.ndarray | None = None

    def __post_init__(self) -> None:
        x_m = coordinate_axis(self.x_m, "x_m")
        y_m = coordinate_axis(self.y_m, "y_m")
        obstacle = np.asarray(self.obstacle)
        if obstacle.dtype != bool:
            raise TypeError(f"obstacle must be a bool array, got dtype {obstacle.dtype}")
        shape = (y_m.size, x_m.size)
        if obstacle.shape != shape:
            raise ValueError(f"obstacle must have shape (len(y_m), len(x_m)) = {shape}, got "
                             f"{obstacle.shape}")
        object.__setattr__(self, "x_m", x_m)
        object.__setattr__(self, "y_m", y_m)
        object.__setattr__(self, "obstacle", obstacle)
        object.__setattr__(self, "p_stuck", _as_layer(self.p_stuck, "p_stuck", shape, 0.0, 1.0))
        object.__setattr__(self, "slip", _as_layer(self.slip, "slip", shape, 0.0, 1.0))
        object.__setattr__(self, "speed_mps",
                           _as_layer(self.speed_mps, "speed_mps", shape, 0.0, math.inf))

    @classmethod
    def from_risk(cls, x_m: np.ndarray, y_m: np.ndarray, risk: Any) -> PlanningMaps:
        """Planning maps from a risk-map object with ``obstacle``, ``p_stuck``, ``slip`` and
        ``speed_mps`` attributes (``lsrc_env.risk.maps.RiskMaps``)."""
        return cls(x_m, y_m, np.asarray(risk.obstacle, dtype=bool), risk.p_stuck, risk.slip,
                   risk.speed_mps)

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx)."""
        return self.obstacle.shape

    @cached_property
    def grid(self) -> UniformGrid:
        """The maps' :class:`~lsrc_env.geometry.UniformGrid` (extent, cell lookup)."""
        return UniformGrid(self.x_m, self.y_m)

    @property
    def resolution_m(self) -> tuple[float, float]:
        """Cell size (dx, dy) [m]."""
        return self.grid.spacing_m

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the cell edges [m]."""
        return self.grid.extent

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether points (..., 2) [m] lie inside the map extent (edges included)."""
        return self.grid.contains(xy)

    def cell_index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices (iy, ix), each of shape (...), of the cells holding points (..., 2) [m];
        points outside the extent map to the nearest edge cell."""
        return self.grid.cell_index(xy)

    def sample(self, layer: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Nearest-cell values (...) of a (ny, nx) layer at points (..., 2) [m]."""
        layer = np.asarray(layer)
        if layer.shape != self.shape:
            raise ValueError(f"layer must have shape {self.shape}, got {layer.shape}")
        return layer[self.cell_index(xy)]


def planning_maps(maps) -> PlanningMaps:
    """Planner input from a rover's estimated maps (an
    :class:`~lsrc_env.env.belief.EstimatedMaps`: its grid axes, obstacle, P(stuck), slip and
    speed layers).

    Raises:
        ValueError: a scout's maps (no obstacle or P(stuck) layer).
    """
    if maps.obstacle is None:
        raise ValueError("planning needs a rover's maps (obstacle/p_stuck); got a scout's")
    return PlanningMaps(x_m=maps.x_m, y_m=maps.y_m, obstacle=maps.obstacle,
                        p_stuck=maps.p_stuck, slip=maps.slip, speed_mps=maps.speed_mps)


@dataclass(frozen=True, eq=False)
class Path:
    """A time-stamped rover path.

    Attributes:
        t_s: (T,) strictly increasing times [s], starting at 0.
        xy: (T, 2) positions [m].
        goals_reached: how many goals, in order, the path reaches.
        goals_total: how many goals were asked for.
        stalled: True if the planner detected that it stopped making progress (potential-field
            local minimum or oscillation); the path ends there.
        stall_xy: (2,) where it stalled [m], or None.
        planning_time_s: wall-clock time the planner took [s].
        goal_times_s: (goals_reached,) time at which each reached goal was reached [s].
        info: planner-specific details; ``info["reason"]`` says why the path ended.
    """

    t_s: np.ndarray
    xy: np.ndarray
    goals_reached: int
    goals_total: int
    stalled: bool = False
    stall_xy: np.ndarray | None = None
    planning_time_s: float = 0.0
    goal_times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        t_s = np.asarray(self.t_s, dtype=float)
        xy = np.asarray(self.xy, dtype=float)
        if t_s.ndim != 1 or t_s.size < 1:
            raise ValueError(f"t_s must be a non-empty 1-D array, got shape {t_s.shape}")
        if xy.shape != (t_s.size, 2):
            raise ValueError(f"xy must have shape (len(t_s), 2) = {(t_s.size, 2)}, got "
                             f"{xy.shape}")
        if not (np.all(np.isfinite(t_s)) and np.all(np.isfinite(xy))):
            raise ValueError("t_s and xy must be finite")
        if np.any(np.diff(t_s) <= 0):
            raise ValueError("t_s must be strictly increasing")
        if not 0 <= self.goals_reached <= self.goals_total:
            raise ValueError(f"goals_reached must be in [0, goals_total={self.goals_total}], "
                             f"got {self.goals_reached}")
        goal_times_s = np.asarray(self.goal_times_s, dtype=float)
        if goal_times_s.shape != (self.goals_reached,):
            raise ValueError(f"goal_times_s must have shape (goals_reached,) = "
                             f"({self.goals_reached},), got {goal_times_s.shape}")
        if self.stall_xy is not None:
            stall_xy = np.asarray(self.stall_xy, dtype=float)
            if stall_xy.shape != (2,):
                raise ValueError(f"stall_xy must have shape (2,), got {stall_xy.shape}")
            object.__setattr__(self, "stall_xy", stall_xy)
        object.__setattr__(self, "t_s", t_s)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "goal_times_s", goal_times_s)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def success(self) -> bool:
        """All goals reached without a stall."""
        return self.goals_reached == self.goals_total and not self.stalled

    def length_m(self) -> float:
        """Length of the polyline through the samples [m]."""
        return float(np.sum(np.linalg.norm(np.diff(self.xy, axis=0), axis=1)))

    def position_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Linearly interpolated positions (..., 2) [m] at times (...) [s], held constant
        before the first and after the last sample."""
        t = np.asarray(t_s, dtype=float)
        return np.stack([np.interp(t, self.t_s, self.xy[:, 0]),
                         np.interp(t, self.t_s, self.xy[:, 1])], axis=-1)

    def resample(self, dt_s: float) -> Path:
        """The same path sampled every ``dt_s`` seconds (the last sample is the path's end)."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s}")
        t = np.arange(self.t_s[0], self.t_s[-1], dt_s)
        if t[-1] < self.t_s[-1]:
            t = np.append(t, self.t_s[-1])
        return dataclasses.replace(self, t_s=t, xy=self.position_at(t))


def check_plan_inputs(start_xy: Any, goals_xy: Any,
                      maps: PlanningMaps) -> tuple[np.ndarray, np.ndarray]:
    """Validated copies of a plan's inputs: start (2,) and goals (k, 2), inside the map."""
    if not isinstance(maps, PlanningMaps):
        raise TypeError(f"maps must be a PlanningMaps, got {type(maps).__name__}")
    start = np.array(start_xy, dtype=float)
    goals = np.array(goals_xy, dtype=float)
    if start.shape != (2,):
        raise ValueError(f"start_xy must have shape (2,), got {start.shape}")
    if goals.ndim == 1 and goals.size == 2:
        raise ValueError("goals_xy must have shape (k, 2); wrap a single goal as [[x, y]]")
    if goals.ndim != 2 or goals.shape[1] != 2 or goals.shape[0] < 1:
        raise ValueError(f"goals_xy must have shape (k, 2) with k >= 1, got {goals.shape}")
    if not np.all(np.isfinite(start)):
        raise ValueError(f"start_xy must be finite, got {start}")
    if not np.all(np.isfinite(goals)):
        raise ValueError("goals_xy must be finite")
    if not maps.contains(start):
        raise ValueError(f"start_xy {start.tolist()} lies outside the map extent "
                         f"{format_extent(maps.extent)}")
    outside = ~maps.contains(goals)
    if np.any(outside):
        raise ValueError(f"goals_xy rows {np.flatnonzero(outside).tolist()} lie outside the "
                         f"map extent {format_extent(maps.extent)}")
    return start, goals


def check_positive(**values: float) -> None:
    """Raise ValueError naming any argument that is not a positive finite number."""
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


class Planner(abc.ABC):
    """A planner: ``plan(start_xy (2,), goals_xy (k, 2), maps) -> Path``.

    Subclasses implement ``_plan`` and receive validated arrays; goals are visited in the
    given order. ``name`` is set by :func:`register_planner`.
    """

    name: ClassVar[str] = "planner"

    def plan(self, start_xy: np.ndarray, goals_xy: np.ndarray, maps: PlanningMaps) -> Path:
        """Plan a time-stamped path from ``start_xy`` through ``goals_xy`` in order.

        Args:
            start_xy: (2,) start position [m], inside the map; the rover starts at rest.
            goals_xy: (k, 2) goal positions [m], inside the map, visited in row order.
            maps: the estimated maps to plan on.

        Returns:
            The path, with ``planning_time_s`` measured around ``_plan``.

        Raises:
            ValueError: start or goals of the wrong shape, not finite, or outside the map.
            TypeError: ``maps`` is not a :class:`PlanningMaps`.
        """
        start, goals = check_plan_inputs(start_xy, goals_xy, maps)
        tic = time.perf_counter()
        path = self._plan(start, goals, maps)
        return dataclasses.replace(path, planning_time_s=time.perf_counter() - tic)

    @abc.abstractmethod
    def _plan(self, start_xy: np.ndarray, goals_xy: np.ndarray, maps: PlanningMaps) -> Path:
        """The planner itself, on validated inputs (see :meth:`plan`)."""


_REGISTRY = Registry("planner")


def register_planner(name: str) -> Callable[[type[Planner]], type[Planner]]:
    """Class decorator: register a :class:`Planner` subclass under ``name`` (sets
    ``cls.name``). Re-registering the same class (same module and qualified name, as when a
    notebook cell is re-run) replaces it; another class under a taken name is an error."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")

    def decorator(cls: type[Planner]) -> type[Planner]:
        if not (isinstance(cls, type) and issubclass(cls, Planner)):
            raise TypeError(f"only Planner subclasses can be registered, got {cls!r}")
        _REGISTRY.add(name, cls)
        cls.name = name
        return cls

    return decorator


def available_planners() -> list[str]:
    """Registered planner names, sorted."""
    return sorted(_REGISTRY)


def get_planner(name: str, **kwargs: Any) -> Planner:
    """A new instance of the planner registered as ``name``, built with ``kwargs``."""
    return _REGISTRY.lookup(name)(**kwargs)


# Speed caps from a speed map are floored so a zero-speed cell cannot make time infinite.
_MIN_SPEED_FRACTION = 0.01
# Tangential/normal split of the acceleration budget on arcs: 0.8² + 0.6² = 1.
_ARC_TANGENTIAL, _ARC_NORMAL = 0.8, 0.6
# Margin on the acceleration limit so that finite differences of the dt samples, not only
# the continuous profile, respect it.
_ACCEL_MARGIN = 0.98
_EPS = 1e-9


@dataclass(frozen=True, eq=False)
class _Curve:
    """A polyline with circular fillets, as primitives (lines and arcs) in arc length.

    Arrays are per primitive: start arc length ``s0``, ``length``, ``is_arc``; lines use
    ``start`` and ``direction``; arcs use ``centre``, ``radius``, start angle ``phi0`` and
    ``turn`` (+1 counter-clockwise, -1 clockwise). ``vertex_s`` is the arc length at which the
    curve passes each vertex (the arc midpoint for a filleted one).
    """

    s0: np.ndarray
    length: np.ndarray
    is_arc: np.ndarray
    start: np.ndarray
    direction: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    phi0: np.ndarray
    turn: np.ndarray
    vertex_s: np.ndarray

    @property
    def total_m(self) -> float:
        return float(self.s0[-1] + self.length[-1])

    def at(self, s: np.ndarray) -> np.ndarray:
        """Positions (n, 2) [m] at arc lengths (n,) [m]."""
        k = np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, self.s0.size - 1)
        u = np.clip(s - self.s0[k], 0.0, self.length[k])[:, None]
        line = self.start[k] + u * self.direction[k]
        radius = np.where(self.is_arc[k], self.radius[k], 1.0)[:, None]
        phi = self.phi0[k][:, None] + self.turn[k][:, None] * u / radius
        arc = self.centre[k] + radius * np.hstack([np.cos(phi), np.sin(phi)])
        return np.where(self.is_arc[k][:, None], arc, line)


def turning_angles(vertices_xy: np.ndarray) -> np.ndarray:
    """Signed heading change (n,) [rad] at each vertex of a polyline (0 at the ends);
    consecutive vertices must differ."""
    d = np.diff(vertices_xy, axis=0)
    d_in, d_out = d[:-1], d[1:]
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    dot = np.sum(d_in * d_out, axis=1)
    return np.concatenate([[0.0], np.arctan2(cross, dot), [0.0]])


def fillet_tangent_m(radius_m: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Distance from a vertex to where its fillet of ``radius_m`` meets each segment [m]."""
    return np.asarray(radius_m) * np.tan(np.abs(angle_rad) / 2)


def _fillet_curve(vertices: np.ndarray, radii: np.ndarray) -> _Curve:
    """Lines between distinct consecutive vertices with an arc of ``radii[i]`` at vertex i."""
    n = vertices.shape[0]
    seg = np.diff(vertices, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    unit = seg / seg_len[:, None]
    angle = turning_angles(vertices)
    tangent = np.where(np.abs(angle) > _EPS, fillet_tangent_m(radii, angle), 0.0)
    if np.any(tangent[:-1] + tangent[1:] > seg_len * (1 + 1e-9)):
        raise ValueError("fillet_radius_m too large: fillets overlap on a segment")
    rows: list[tuple] = []
    vertex_s = np.zeros(n)
    s = 0.0
    cursor = vertices[0]
    zero = np.zeros(2)
    for i in range(n - 1):
        end = vertices[i + 1] - tangent[i + 1] * unit[i]
        line_len = float(np.linalg.norm(end - cursor))
        if line_len > 0.0:
            rows.append((s, line_len, False, cursor, unit[i], zero, 0.0, 0.0, 0.0))
            s += line_len
        if tangent[i + 1] > 0.0:
            turn = math.copysign(1.0, angle[i + 1])
            centre = end + radii[i + 1] * turn * np.array([-unit[i, 1], unit[i, 0]])
            phi0 = math.atan2(end[1] - centre[1], end[0] - centre[0])
            arc_len = float(radii[i + 1] * abs(angle[i + 1]))
            rows.append((s, arc_len, True, end, zero, centre, float(radii[i + 1]), phi0, turn))
            vertex_s[i + 1] = s + arc_len / 2
            s += arc_len
            cursor = vertices[i + 1] + tangent[i + 1] * unit[i + 1]
        else:
            vertex_s[i + 1] = s
            cursor = vertices[i + 1]
    cols = [np.array(c) for c in zip(*rows, strict=True)]
    return _Curve(s0=cols[0].astype(float), length=cols[1].astype(float),
                  is_arc=cols[2].astype(bool), start=cols[3].astype(float),
                  direction=cols[4].astype(float), centre=cols[5].astype(float),
                  radius=cols[6].astype(float), phi0=cols[7].astype(float),
                  turn=cols[8].astype(float), vertex_s=vertex_s)


def _capped_accumulate(limit_sq: np.ndarray, gain_sq: np.ndarray) -> np.ndarray:
    """u[0] = limit_sq[0], u[i] = min(limit_sq[i], u[i-1] + gain_sq[i-1]), in closed form as
    a running minimum so the speed-profile passes need no Python loop."""
    c = np.concatenate([[0.0], np.cumsum(gain_sq)])
    return c + np.minimum.accumulate(limit_sq - c)


def time_parametrise(vertices_xy: np.ndarray, fillet_radius_m: np.ndarray, max_speed_mps: float,
                     max_accel_mps2: float, dt_s: float, *, goals_total: int,
                     goal_vertex: np.ndarray | None = None,
                     speed_cap: Callable[[np.ndarray], np.ndarray] | None = None) -> Path:
    """Time-optimal motion of a point mass along a filleted polyline, sampled every ``dt_s``.

    The rover starts at rest, stops at every goal and at every sharp corner (radius 0: a
    point mass with bounded acceleration cannot turn on the spot at speed), and ends at rest.
    On a fillet of radius r its speed is at most sqrt(0.6 a r), so that the normal
    acceleration (<= 0.6 a) and the tangential one (<= 0.8 a) stay within a together; on
    lines the whole budget a is tangential. A forward and a backward pass over arc length
    give the fastest speed profile under these limits and under ``speed_cap``.

    Args:
        vertices_xy: (n, 2) polyline vertices [m], n >= 1; repeated consecutive vertices are
            merged.
        fillet_radius_m: (n,) arc radius at each vertex [m], 0 for a sharp corner; ignored at
            the ends and at goals. Tangent lengths r·tan(θ/2) of neighbouring fillets must fit
            on the segment between them.
        max_speed_mps: speed limit [m/s].
        max_accel_mps2: limit on the norm of the acceleration [m/s²].
        dt_s: sample interval [s].
        goals_total: number of goals the path was asked to reach.
        goal_vertex: increasing indices of the vertices that are goals; default all vertices
            after the first.
        speed_cap: optional function of positions (m, 2) [m] returning speed limits (m,)
            [m/s], e.g. the estimated speed map; floored at 1 % of ``max_speed_mps``.

    Returns:
        The path (uniform ``dt_s`` samples, the last at rest at the final vertex), with
        ``goals_reached = len(goal_vertex)`` and the exact arrival times ``goal_times_s``.
    """
    vertices = np.asarray(vertices_xy, dtype=float).reshape(-1, 2)
    radii = np.array(fillet_radius_m, dtype=float)
    n = vertices.shape[0]
    if n < 1 or radii.shape != (n,):
        raise ValueError(f"fillet_radius_m must have shape ({n},) for {n} vertices, got "
                         f"{radii.shape}")
    if np.any(~np.isfinite(radii)) or np.any(radii < 0):
        raise ValueError("fillet_radius_m must be finite and >= 0")
    check_positive(max_speed_mps=max_speed_mps, max_accel_mps2=max_accel_mps2, dt_s=dt_s)
    goal_vertex = np.arange(1, n) if goal_vertex is None else np.asarray(goal_vertex, int)
    if goal_vertex.ndim != 1 or np.any(np.diff(goal_vertex) <= 0) or (
            goal_vertex.size and (goal_vertex[0] < 1 or goal_vertex[-1] >= n)):
        raise ValueError(f"goal_vertex must be increasing indices in [1, {n - 1}], got "
                         f"{goal_vertex}")
    # Merge repeated vertices; goals keep pointing at the merged vertex.
    distinct = np.concatenate([[True], np.any(np.diff(vertices, axis=0) != 0, axis=1)])
    new_index = np.cumsum(distinct) - 1
    vertices, radii, goal_vertex = vertices[distinct], radii[distinct], new_index[goal_vertex]
    if vertices.shape[0] == 1:
        return Path(t_s=np.zeros(1), xy=vertices, goals_reached=goal_vertex.size,
                    goals_total=goals_total, goal_times_s=np.zeros(goal_vertex.size),
                    info={"reason": "complete"})
    radii[[0, -1]] = 0.0
    radii[goal_vertex] = 0.0
    curve = _fillet_curve(vertices, radii)
    sharp = (radii == 0.0) & (np.abs(turning_angles(vertices)) > _EPS)
    sharp[[0, -1]] = True
    sharp[goal_vertex] = True
    stop_s = np.unique(curve.vertex_s[sharp])

    a = _ACCEL_MARGIN * max_accel_mps2
    ds = max_speed_mps * dt_s / 4
    # The grid holds every stop exactly, so the rover is at rest exactly at the vertex.
    pieces = [np.linspace(lo, hi, max(int(math.ceil((hi - lo) / ds)), 2) + 1)[:-1]
              for lo, hi in zip(stop_s[:-1], stop_s[1:], strict=True)]
    s = np.concatenate([*pieces, stop_s[-1:]])
    at_stop = np.isin(s, stop_s)
    vmax_sq = np.full(s.size, float(max_speed_mps) ** 2)
    tangential = np.full(s.size, a)
    for k in np.flatnonzero(curve.is_arc):
        on_arc = (s >= curve.s0[k]) & (s <= curve.s0[k] + curve.length[k])
        vmax_sq[on_arc] = np.minimum(vmax_sq[on_arc], _ARC_NORMAL * a * curve.radius[k])
        tangential[on_arc] = _ARC_TANGENTIAL * a
    if speed_cap is not None:
        cap = np.clip(speed_cap(curve.at(s)), _MIN_SPEED_FRACTION * max_speed_mps,
                      max_speed_mps)
        vmax_sq = np.minimum(vmax_sq, cap**2)
    vmax_sq[at_stop] = 0.0
    gain = 2.0 * np.minimum(tangential[:-1], tangential[1:]) * np.diff(s)
    forward = _capped_accumulate(vmax_sq, gain)
    v_sq = _capped_accumulate(forward[::-1], gain[::-1])[::-1]
    v = np.sqrt(np.maximum(v_sq, 0.0))
    t_grid, s_of_t = _timing(s, v)
    t = np.arange(int(math.ceil(t_grid[-1] / dt_s - _EPS)) + 1) * dt_s
    xy = curve.at(s_of_t(t))
    goal_t = np.interp(curve.vertex_s[goal_vertex], s, t_grid)
    return Path(t_s=t, xy=xy, goals_reached=goal_vertex.size, goals_total=goals_total,
                goal_times_s=goal_t, info={"reason": "complete"})


def _timing(s: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, Callable[[np.ndarray],
                                                                         np.ndarray]]:
    """Times at the profile points and s(t), for constant acceleration between points.

    Linear interpolation of s(t) would turn the start from rest into a velocity jump; the
    quadratic within each interval keeps finite differences within the acceleration limit.
    """
    ds = np.diff(s)
    dt = 2.0 * ds / (v[:-1] + v[1:])
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    accel = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * ds)

    def s_of_t(t: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, ds.size - 1)
        tau = np.clip(t - t_grid[i], 0.0, dt[i])
        return np.minimum(s[i] + v[i] * tau + 0.5 * accel[i] * tau**2, s[i + 1])

    return t_grid, s_of_t

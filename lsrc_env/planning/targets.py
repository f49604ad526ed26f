"""Which rover takes which science target: risk-weighted path costs and their assignment.

The decisions are made on the ESTIMATED maps (the scout-built strength mean and std, turned
into each rover's risk maps), never on the true field.

- :func:`path_costs`: the risk-weighted path cost from each start to each target, the
  grid planner's Dijkstra cost (metres, each metre weighted ``1 + w_risk · P(stuck)``;
  obstacle cells impassable, so an unreachable target costs ``inf``).
- :func:`assign_targets`: sequential rounds of ``scipy.optimize.linear_sum_assignment`` on
  that cost: each round gives every rover at most one more target (from where its previous
  target leaves it), until every reachable target has a rover.
- :func:`split_goals`: the same, every rover given at least one target (what the env does
  at reset with ``science.goal_assignment: allocated``).

The team mission's payload split is :mod:`lsrc_env.missions.allocation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse.csgraph import dijkstra

from lsrc_env.planning.base import W_RISK, PlanningMaps
from lsrc_env.planning.grid import _grid_graph, cost_per_m

__all__ = ["Assignment", "assign_targets", "path_costs", "split_goals"]


def _points(xy, name: str) -> np.ndarray:
    a = np.asarray(xy, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2 or not np.isfinite(a).all():
        raise ValueError(f"{name} must be a finite (k, 2) array of positions [m], got shape "
                         f"{a.shape}" + (" with NaN or inf" if a.ndim == 2 and a.shape[1:] ==
                                         (2,) else ""))
    return a


def path_costs(maps: PlanningMaps, starts_xy, targets_xy, w_risk: float = W_RISK) -> np.ndarray:
    """Risk-weighted path cost (S, T) from each start to each target on one rover's maps.

    The cost of a path is its length with each metre weighted ``1 + w_risk · P(stuck)``
    (the grid planner's cost, :func:`~lsrc_env.planning.grid.cost_per_m`), on the
    8-connected map grid with obstacle cells impassable; ``inf`` where no path exists. A
    start on an obstacle cell (a rover parked on ground newly found soft) leaves it at no
    extra cost; a target on an obstacle cell is unreachable.

    Raises:
        ValueError: starts or targets not finite (k, 2) arrays, or ``w_risk`` < 0.
    """
    starts = _points(starts_xy, "starts_xy")
    targets = _points(targets_xy, "targets_xy")
    if not (math.isfinite(w_risk) and w_risk >= 0):
        raise ValueError(f"w_risk must be a finite number >= 0, got {w_risk!r}")
    if not len(starts) or not len(targets):
        return np.zeros((len(starts), len(targets)))
    nx = maps.shape[1]
    passable = ~maps.obstacle
    s_iy, s_ix = maps.cell_index(starts)
    passable = passable.copy()
    passable[s_iy, s_ix] = True  # a start cell is always left
    graph = _grid_graph(cost_per_m(maps, w_risk, 0.0), passable, maps.resolution_m)
    dist = dijkstra(graph, directed=True, indices=s_iy * nx + s_ix)
    t_iy, t_ix = maps.cell_index(targets)
    out = dist[:, t_iy * nx + t_ix]
    out[:, maps.obstacle[t_iy, t_ix]] = np.inf
    return out


@dataclass
class Assignment:
    """Which rover takes which targets.

    Attributes:
        targets: per rover, the target indices in visiting order.
        cost: per rover, the summed risk-weighted path cost of its legs.
        unassigned: target indices no rover can reach.
    """

    targets: list[list[int]]
    cost: list[float]
    unassigned: list[int] = field(default_factory=list)

    @property
    def n_assigned(self) -> int:
        return sum(len(t) for t in self.targets)

    @property
    def total_cost(self) -> float:
        return float(sum(self.cost))


def assign_targets(cost_fn, starts_xy, targets_xy) -> Assignment:
    """Sequential-round assignment of targets to rovers by risk-weighted path cost.

    Each round solves one linear assignment (``linear_sum_assignment``, minimum total
    cost) between the rovers, each where its last target left it, and the targets still
    free; a rover gets at most one target per round, and pairs of infinite cost (no path)
    are never made. Rounds repeat until every target has a rover or no free target is
    reachable. With no more targets than rovers this is one optimal assignment.

    Args:
        cost_fn: ``cost_fn(rover_index, from_xy (1, 2), targets_xy (k, 2)) -> (1, k)`` path
            costs on that rover's maps (e.g. :func:`path_costs` on its estimated risk maps).
        starts_xy: (R, 2) rover positions [m].
        targets_xy: (T, 2) science targets [m].

    Raises:
        ValueError: starts or targets not finite (k, 2) arrays, or a cost function that
            returns the wrong shape or NaN.
    """
    starts = _points(starts_xy, "starts_xy")
    targets = _points(targets_xy, "targets_xy")
    n_rovers = len(starts)
    pos = [starts[i] for i in range(n_rovers)]
    free = list(range(len(targets)))
    out = Assignment([[] for _ in range(n_rovers)], [0.0] * n_rovers)
    while free and n_rovers:
        cost = np.vstack([np.asarray(cost_fn(i, pos[i][None, :], targets[free]),
                                     dtype=float).reshape(-1) for i in range(n_rovers)])
        if cost.shape != (n_rovers, len(free)) or np.isnan(cost).any():
            raise ValueError(f"cost_fn must return finite-or-inf costs of shape (1, "
                             f"{len(free)}) per rover; got {cost.shape} rows"
                             + (" with NaN" if np.isnan(cost).any() else ""))
        finite = np.isfinite(cost)
        if not finite.any():
            break
        # Unreachable pairs cost more than any reachable set of pairs, so the solver makes
        # them only when it must; they are dropped afterwards.
        big = 1.0 + float(cost[finite].sum()) * (1 + min(cost.shape))
        rows, cols = linear_sum_assignment(np.where(finite, cost, big))
        taken = []
        for i, j in zip(rows.tolist(), cols.tolist()):
            if finite[i, j]:
                out.targets[i].append(free[j])
                out.cost[i] += float(cost[i, j])
                pos[i] = targets[free[j]]
                taken.append(free[j])
        free = [t for t in free if t not in taken]
    out.unassigned = free
    return out


def split_goals(maps: list[PlanningMaps], starts_xy, targets_xy,
                w_risk: float = W_RISK) -> list[np.ndarray]:
    """The targets split among rovers, every rover given at least one: each rover's goals
    (k >= 1, 2) [m] in visiting order.

    :func:`assign_targets` on :func:`path_costs` over each rover's own maps (``maps[i]``
    for rover ``i``); then a target no rover can reach on its map goes to the rover with
    the fewest goals (the nearest, straight line from its last goal, among equals), and a
    rover still without one (fewer targets than rovers, or none reachable for it) is sent
    to the target nearest its start, which it then shares with another rover.

    Raises:
        ValueError: no targets, a number of maps other than of starts, or what
            :func:`path_costs` and :func:`assign_targets` raise.
    """
    starts = _points(starts_xy, "starts_xy")
    targets = _points(targets_xy, "targets_xy")
    if len(maps) != len(starts):
        raise ValueError(f"one map per rover: {len(maps)} maps for {len(starts)} starts")
    if not len(targets):
        raise ValueError("split_goals needs at least one target")
    a = assign_targets(lambda i, p, t: path_costs(maps[i], p, t, w_risk), starts, targets)
    lists = [list(t) for t in a.targets]

    def last(i: int) -> np.ndarray:
        return targets[lists[i][-1]] if lists[i] else starts[i]

    for j in a.unassigned:
        fewest = min(len(t) for t in lists)
        i = min((i for i in range(len(lists)) if len(lists[i]) == fewest),
                key=lambda i: float(np.hypot(*(targets[j] - last(i)))))
        lists[i].append(j)
    for i, t in enumerate(lists):
        if not t:
            t.append(int(np.argmin(np.hypot(*(targets - starts[i]).T))))
    return [targets[t].copy() for t in lists]

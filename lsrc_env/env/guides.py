"""Planner guides for learned rovers: where a grid plan on the rover's own maps goes next.

A learned rover reads its goal vector and an 11 × 11 window (2.75 m at 0.25 m cells); past
the window it is blind, and on a field with soft pockets between it and its goal a policy
that heads for the goal drives into a dead end. ``observation.rover_guide`` adds to each
rover's header what a global planner would tell a local controller (hierarchical
navigation: a global plan, a learned local policy that may leave it):

- ``guide_dx, guide_dy``: the offset to the point ``guide_lookahead_m`` along the rover's
  current plan, ahead of the plan point nearest the rover, by the field diagonal;
- ``guide_clear``: 1 when that plan stays off the rover's obstacle cells (thresholded
  P(stuck), steep ground, grown by ``risk.clearance_m``), 0 when the only way crosses them
  or the rover is done.

The plan is the grid planner's route through the cells
(:func:`~lsrc_env.planning.grid.cell_route`: its Dijkstra chain, risk weight
:data:`~lsrc_env.planning.base.W_RISK`, without the smoothing and timing a rover that
tracks the plan needs) from the rover's position to its current goal on its ESTIMATED maps,
with obstacle cells passable at :data:`OBSTACLE_COST_PER_M` so that a plan always exists (a
map that closes every passage still says which way is least bad). It is made again every
``guide_replan_s`` of simulated time and whenever the rover's goal changes: the plan follows
the scouts' maps as they grow. Everything is read from the estimated maps and the rover's
kinematics, never the truth.
"""

from __future__ import annotations

import math

import numpy as np

from lsrc_env.env.belief import TeamBelief
from lsrc_env.env.types import EpisodeState
from lsrc_env.planning.base import PlanningMaps
from lsrc_env.planning.grid import cell_route

__all__ = ["GUIDE_HEAD", "OBSTACLE_COST_PER_M", "RoverGuides"]

#: What ``observation.rover_guide`` adds to a rover's header.
GUIDE_HEAD = ("guide_dx", "guide_dy", "guide_clear")
#: Cost per metre of an obstacle cell in the guide's plan [m of safe ground per m]: far
#: above any risk-weighted free cell (at most 1 + W_RISK = 11), so a plan crosses obstacles
#: only where no way around them exists on the map.
OBSTACLE_COST_PER_M = 200.0


class RoverGuides:
    """Each rover's guide plan and the guide entries of its observation (module doc).

    Args:
        n_rovers: rovers of the episode.
        lookahead_m: how far along the plan the guide point lies [m] (> 0).
        replan_s: simulated time between plans [s] (> 0); a new goal (the next, or goals
            changed by :meth:`~lsrc_env.env.core.ScoutRoverCore.set_goals`) re-plans at once.

    Raises:
        ValueError: a look-ahead or re-plan interval that is not a finite number > 0.
    """

    def __init__(self, n_rovers: int, lookahead_m: float = 1.0, replan_s: float = 5.0) -> None:
        for name, v in (("guide_lookahead_m", lookahead_m), ("guide_replan_s", replan_s)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        self.lookahead_m = float(lookahead_m)
        self.replan_s = float(replan_s)
        self.n = int(n_rovers)
        self.plans_made = 0
        self.reset()

    def reset(self, state: EpisodeState | None = None) -> None:
        """Forget every plan (a new episode)."""
        self._xy: list[np.ndarray | None] = [None] * self.n   # (T, 2) plan points [m]
        self._arc: list[np.ndarray | None] = [None] * self.n  # (T,) arc length [m]
        self._clear = [False] * self.n
        self._goal: list[np.ndarray | None] = [None] * self.n  # the goal planned to [m]
        self._t = [-math.inf] * self.n
        self._progress = [0] * self.n

    def plan_xy(self, i: int) -> np.ndarray | None:
        """Rover ``i``'s current guide plan ((T, 2) metres: its position when planned, the
        route's cell centres, its goal), or None before its first."""
        return self._xy[i]

    def _replan(self, state: EpisodeState, belief: TeamBelief, i: int) -> None:
        r = state.rovers[i]
        risk = belief.risk[i]
        g = state.grid
        maps = PlanningMaps(x_m=g.x_m, y_m=g.y_m, obstacle=risk.obstacle, p_stuck=risk.p_stuck)
        xy, crosses = cell_route(maps, r.pos_m, r.goals_xy[r.goal_idx],
                                 obstacle_cost_per_m=OBSTACLE_COST_PER_M)
        self.plans_made += 1
        self._xy[i] = xy
        self._arc[i] = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        self._clear[i] = not crosses
        self._goal[i] = r.goals_xy[r.goal_idx].copy()
        self._t[i] = state.t_s
        self._progress[i] = 0

    def head(self, state: EpisodeState, belief: TeamBelief, i: int, diag: float
             ) -> list[float]:
        """Rover ``i``'s :data:`GUIDE_HEAD` entries (unclipped); zeros once it is done."""
        dx, dy, clear = self.offset(state, belief, i)
        return [dx / diag, dy / diag, clear]

    def offset(self, state: EpisodeState, belief: TeamBelief, i: int
               ) -> tuple[float, float, float]:
        """Rover ``i``'s guide point offset from it [m] and ``guide_clear`` (re-planning as
        due; one call a step, as it advances the rover's progress along the plan); zeros once
        it is done."""
        r = state.rovers[i]
        if r.done:
            return 0.0, 0.0, 0.0
        # A new goal (the next one, or goals changed with set_goals) re-plans at once.
        if (self._xy[i] is None or not np.array_equal(self._goal[i], r.goals_xy[r.goal_idx])
                or state.t_s - self._t[i] >= self.replan_s - 1e-9):
            self._replan(state, belief, i)
        xy, arc = self._xy[i], self._arc[i]
        # The nearest plan point at or ahead of the last one (monotone, as a path follower
        # tracks), within the next 4 m of the plan.
        lo = self._progress[i]
        hi = int(np.searchsorted(arc, arc[lo] + 4.0, side="right"))
        d = xy[lo:hi] - r.pos_m
        j = lo + int(np.argmin(np.einsum("ij,ij->i", d, d)))
        self._progress[i] = j
        k = min(int(np.searchsorted(arc, arc[j] + self.lookahead_m)), len(xy) - 1)
        dx, dy = (xy[k] - r.pos_m).tolist()
        return dx, dy, float(self._clear[i])

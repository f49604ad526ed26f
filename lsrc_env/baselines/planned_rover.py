"""Rovers that plan on the estimated maps and follow their plan (pure pursuit).

:class:`PlannedRover` wraps any :class:`~lsrc_env.planning.base.Planner`; the three baselines
are the paper's potential-field rover, the naive straight-line rover and a grid-planner rover.
The plan is made from the rover's own position and the ESTIMATED maps handed to ``act``
(optionally re-planned every ``replan_every`` calls as the scout refines the maps).
"""

from __future__ import annotations

import math

import numpy as np

from lsrc_env.baselines.base import position_from_obs
from lsrc_env.planning import get_planner
from lsrc_env.planning.base import Path, PlanningMaps


def planning_maps(maps) -> PlanningMaps:
    """Planner input from an :class:`~lsrc_env.env.belief.EstimatedMaps` of a rover."""
    if maps.obstacle is None:
        raise ValueError("planning needs a rover's maps (obstacle/p_stuck); got a scout's")
    return PlanningMaps(x_m=maps.x_m, y_m=maps.y_m, obstacle=maps.obstacle,
                        p_stuck=maps.p_stuck, slip=maps.slip, speed_mps=maps.speed_mps)


class PlannedRover:
    """Plan once (or periodically) on the estimated maps, then track the path.

    Args:
        planner: a Planner instance or a registered planner name.
        goals_xy: (k, 2) science goals in visiting order, metres (the mission's task).
        nominal_speed_mps: the rover's top speed; commands are the plan's speed over it.
        lookahead_m: pure-pursuit look-ahead distance along the path.
        max_step_m: distance covered in one env step at full command (slows at the end).
        replan_every: re-plan after this many ``act`` calls (0: plan once).
    """

    def __init__(self, planner, goals_xy, nominal_speed_mps: float, lookahead_m: float = 0.4,
                 max_step_m: float | None = None, replan_every: int = 0) -> None:
        self.planner = get_planner(planner) if isinstance(planner, str) else planner
        self.goals_xy = np.asarray(goals_xy, dtype=float).reshape(-1, 2)
        if nominal_speed_mps <= 0:
            raise ValueError(f"nominal_speed_mps must be > 0, got {nominal_speed_mps}")
        self.nominal_speed_mps = float(nominal_speed_mps)
        self.lookahead_m = float(lookahead_m)
        self.max_step_m = max_step_m
        self.replan_every = int(replan_every)
        self.reset()

    @property
    def name(self) -> str:
        return self.planner.name

    def reset(self) -> None:
        self.path: Path | None = None
        self.plans: list[Path] = []
        self._calls = 0
        self._progress = 0
        self._goal_done = 0

    def _plan(self, pos: np.ndarray, maps) -> None:
        remaining = self.goals_xy[self._goal_done:]
        self.path = self.planner.plan(pos, remaining, planning_maps(maps))
        self.plans.append(self.path)
        self._progress = 0

    @property
    def finished(self) -> bool:
        """The rover has tracked its (current) plan to the end."""
        return self.path is not None and self._progress >= len(self.path.xy) - 1

    def notify_goal_reached(self, goals_reached: int) -> None:
        """Tell the follower how many goals the rover has reached (from its info)."""
        self._goal_done = goals_reached

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        pos = position_from_obs(obs, maps)
        if self.path is None or (self.replan_every and self._calls % self.replan_every == 0
                                 and self._calls > 0):
            self._plan(pos, maps)
        self._calls += 1
        xy = self.path.xy
        # Progress index: the closest path point at or ahead of the last one (monotone).
        window = xy[self._progress:self._progress + 400]
        if len(window) == 0:
            return np.zeros(2)
        j = self._progress + int(np.argmin(np.hypot(*(window - pos).T)))
        self._progress = j
        seg = np.hypot(*np.diff(xy[j:], axis=0).T)
        ahead = np.searchsorted(np.cumsum(seg), self.lookahead_m)
        ti = min(j + ahead + 1, len(xy) - 1)
        d = xy[ti] - pos
        dist = math.hypot(*d)
        if dist < 1e-9:
            return np.zeros(2)
        # The plan's speed at the look-ahead point: a plan starts at rest, and a rover that
        # is held back (soft ground) must keep asking for the speed the plan wants next.
        t = self.path.t_s
        plan_speed = (math.hypot(*(xy[ti] - xy[ti - 1])) / max(t[ti] - t[ti - 1], 1e-9)
                      if ti > 0 else 0.0)
        frac = min(1.0, max(plan_speed, 0.2 * self.nominal_speed_mps) / self.nominal_speed_mps)
        end = math.dist(pos, xy[-1])
        if self.max_step_m:
            frac = min(frac, end / self.max_step_m) if end < self.max_step_m else frac
        return d / dist * frac


def potential_field_rover(goals_xy, nominal_speed_mps: float, **kw) -> PlannedRover:
    """The paper's safe rover: potential-field plan on the thresholded risk map."""
    return PlannedRover("potential_field", goals_xy, nominal_speed_mps, **kw)


def naive_rover(goals_xy, nominal_speed_mps: float, **kw) -> PlannedRover:
    """The paper's baseline: straight to each goal, ignoring risk."""
    return PlannedRover("naive", goals_xy, nominal_speed_mps, **kw)


def grid_rover(goals_xy, nominal_speed_mps: float, **kw) -> PlannedRover:
    """A* on a risk cost (the comparison a planner researcher expects)."""
    return PlannedRover("grid", goals_xy, nominal_speed_mps, **kw)

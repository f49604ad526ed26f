"""Rovers that plan on the estimated maps and follow their plan (pure pursuit).

:class:`PlannedRover` wraps any :class:`~lsrc_env.planning.base.Planner`; the three baselines
are the paper's potential-field rover, the naive straight-line rover and a grid-planner rover.
The plan is made from the rover's own position and the ESTIMATED maps handed to ``act``
(optionally re-planned every ``replan_every`` calls as the scout refines the maps).
"""

from __future__ import annotations

import math

import numpy as np

from lsrc_env.agents.base import EpisodeContext, position_from_obs
from lsrc_env.planning import get_planner
from lsrc_env.planning.base import Path, PlanningMaps, planning_maps

#: A goal on an obstacle cell is approached at a free cell within this fraction of the goal
#: tolerance (the rest is the path follower's tracking margin).
GOAL_APPROACH_FRACTION = 0.8


def approach_points(goals_xy: np.ndarray, maps: PlanningMaps, radius_m: float) -> np.ndarray:
    """``goals_xy`` (k, 2) with each goal on an obstacle cell moved to the nearest free cell
    centre within ``radius_m`` [m] (a goal counts as reached within the env's tolerance, and
    an obstacle grown by the rover's clearance can cover a firm goal); goals without such a
    cell are kept (the planner reports them unreachable)."""
    goals = np.array(goals_xy, dtype=float).reshape(-1, 2)
    if radius_m <= 0 or not maps.obstacle.any():
        return goals
    for k, g in enumerate(goals):
        if not maps.obstacle[maps.cell_index(g)]:
            continue
        near_x = np.abs(maps.x_m - g[0]) <= radius_m
        near_y = np.abs(maps.y_m - g[1]) <= radius_m
        yy, xx = np.meshgrid(maps.y_m[near_y], maps.x_m[near_x], indexing="ij")
        free = ~maps.obstacle[np.ix_(near_y, near_x)]
        d = np.hypot(xx - g[0], yy - g[1])
        ok = free & (d <= radius_m)
        if ok.any():
            j = np.argmin(np.where(ok, d, np.inf))
            goals[k] = [xx.flat[j], yy.flat[j]]
    return goals


class PlannedRover:
    """Plan once (or periodically) on the estimated maps, then track the path.

    Args:
        planner: a Planner instance or a registered planner name.
        goals_xy: (k, 2) science goals in visiting order, metres (the mission's task).
        nominal_speed_mps: the rover's top speed; commands are the plan's speed over it.
        lookahead_m: pure-pursuit look-ahead distance along the path.
        max_step_m: distance covered in one env step at full command (slows at the end).
        replan_every: re-plan after this many ``act`` calls (0: plan once).
        goal_tolerance_m: the env's goal tolerance [m] (``science.goal_tolerance_m``): a
            goal on an obstacle cell is planned to at the nearest free cell within
            :data:`GOAL_APPROACH_FRACTION` of it (:func:`approach_points`); 0: goals as given.
    """

    def __init__(self, planner, goals_xy, nominal_speed_mps: float, lookahead_m: float = 0.4,
                 max_step_m: float | None = None, replan_every: int = 0,
                 goal_tolerance_m: float = 0.0) -> None:
        if not (math.isfinite(goal_tolerance_m) and goal_tolerance_m >= 0):
            raise ValueError(f"goal_tolerance_m must be a finite number >= 0, got "
                             f"{goal_tolerance_m!r}")
        self.goal_tolerance_m = float(goal_tolerance_m)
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

    def reset(self, context: EpisodeContext | None = None) -> None:
        self.path: Path | None = None
        self.plans: list[Path] = []
        self._calls = 0
        self._progress = 0
        self._goal_done = 0
        self._plan_goal0 = 0
        self._goal_index = np.zeros(0, dtype=int)

    def _plan(self, pos: np.ndarray, maps) -> None:
        pm = planning_maps(maps) if not isinstance(maps, PlanningMaps) else maps
        remaining = approach_points(self.goals_xy[self._goal_done:], pm,
                                    GOAL_APPROACH_FRACTION * self.goal_tolerance_m)
        self.path = self.planner.plan(pos, remaining, pm)
        self.plans.append(self.path)
        self._progress = 0
        self._plan_goal0 = self._goal_done  # the path's goal 0 is this task goal
        # Where the path stops at each of its goals (it waits there: the first sample at
        # the goal's time).
        self._goal_index = np.searchsorted(self.path.t_s, self.path.goal_times_s)

    def _stop_index(self, pos: np.ndarray) -> int:
        """The last path index the rover may track to now: the stop at the next goal it has
        not reached (with the env's tolerance known, ``goal_tolerance_m > 0``), else the
        path's end. Without it the closest-point search can jump from the way to a goal
        onto the way back (a goal at the end of a spur) and turn the rover round before it
        is within the tolerance."""
        end = len(self.path.xy) - 1
        if self.goal_tolerance_m <= 0:
            return end
        # Goals reached as the env counts them (notify_goal_reached) or, as the env will at
        # this step's end, by position.
        while (self._goal_done < len(self.goals_xy) and math.dist(
                pos, self.goals_xy[self._goal_done]) <= self.goal_tolerance_m):
            self._goal_done += 1
        k = self._goal_done - self._plan_goal0
        return int(self._goal_index[k]) if 0 <= k < len(self._goal_index) else end

    @property
    def finished(self) -> bool:
        """The rover has tracked its (current) plan to the end."""
        return self.path is not None and self._progress >= len(self.path.xy) - 1

    def notify_goal_reached(self, goals_reached: int) -> None:
        """Tell the follower how many goals the rover has reached (from its info)."""
        self._goal_done = max(self._goal_done, int(goals_reached))

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        pos = position_from_obs(obs, maps)
        if self.path is None or (self.replan_every and self._calls % self.replan_every == 0
                                 and self._calls > 0):
            self._plan(pos, maps)
        self._calls += 1
        xy = self.path.xy
        stop = self._stop_index(pos)
        # Progress index: the closest path point at or ahead of the last one (monotone),
        # not past the stop at the next goal.
        window = xy[self._progress:min(self._progress + 400, stop + 1)]
        if len(window) == 0:
            return np.zeros(2)
        j = self._progress + int(np.argmin(np.hypot(*(window - pos).T)))
        self._progress = j
        seg = np.hypot(*np.diff(xy[j:stop + 1], axis=0).T)
        ahead = np.searchsorted(np.cumsum(seg), self.lookahead_m)
        ti = min(j + ahead + 1, stop)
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
        end = math.dist(pos, xy[stop])
        if self.max_step_m:
            frac = min(frac, end / self.max_step_m) if end < self.max_step_m else frac
        return d / dist * frac


class WaitingRover:
    """Stands still for ``wait_steps`` calls, then follows ``inner`` (a planned rover).

    Args:
        inner: an agent with ``act(obs, maps)`` (and optionally ``notify_goal_reached``).
        wait_steps: calls answered with a zero command first.
    """

    def __init__(self, inner: PlannedRover, wait_steps: int) -> None:
        if wait_steps < 0:
            raise ValueError(f"wait_steps must be >= 0, got {wait_steps}")
        self.inner = inner
        self.wait_steps = int(wait_steps)
        self.calls = 0

    def reset(self, context: EpisodeContext | None = None) -> None:
        self.calls = 0
        self.inner.reset(context)

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        self.calls += 1
        if self.calls <= self.wait_steps:
            return np.zeros(2)
        return self.inner.act(obs, maps)

    def notify_goal_reached(self, goals_reached: int) -> None:
        self.inner.notify_goal_reached(goals_reached)


def potential_field_rover(goals_xy, nominal_speed_mps: float, **kw) -> PlannedRover:
    """The paper's safe rover: potential-field plan on the thresholded risk map."""
    return PlannedRover("potential_field", goals_xy, nominal_speed_mps, **kw)


def naive_rover(goals_xy, nominal_speed_mps: float, **kw) -> PlannedRover:
    """The paper's baseline: straight to each goal, ignoring risk."""
    return PlannedRover("naive", goals_xy, nominal_speed_mps, **kw)


def grid_rover(goals_xy, nominal_speed_mps: float, **kw) -> PlannedRover:
    """A* on a risk cost (the comparison a planner researcher expects)."""
    return PlannedRover("grid", goals_xy, nominal_speed_mps, **kw)

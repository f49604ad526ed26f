"""A planned rover that re-plans on the live map and holds before unknown ground.

:class:`ClosedLoopRover` plans on the live ESTIMATED maps and re-plans when the estimated
∫P(stuck) ds along the rest of its route has changed by more than ``replan_risk_change_m``
since its last plan, or every ``replan_period_s`` while the scouts are still mapping. It
holds (a zero command) while any ground within ``lookahead_m`` ahead on its route, or on the
step it would drive, is unknown (estimated strength std above the threshold); once no scout
is left mapping it detours: a plan with the unknown cells as obstacles; if there is none, it
drives the final map's plan as the scout-first rover would (those steps are logged ``blind``).

With a time limit (``hold="deadline"``) it holds only while the rest of its plan still fits
before the deadline with a margin, then drives on without holding; ``hold="never"`` drives
from the first step (both still re-plan on the live maps; the unknown ground they cross is
logged ``blind``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lsrc_env.agents.base import EpisodeContext, position_from_obs
from lsrc_env.agents.planned_rover import PlannedRover, planning_maps
from lsrc_env.geometry import UniformGrid
from lsrc_env.planning.base import PlanningMaps

#: When a :class:`ClosedLoopRover` holds before unknown ground (its ``hold`` argument).
HOLDS = ("unknown", "deadline", "never")


def route_risk_m(maps: PlanningMaps, xy: np.ndarray) -> np.ndarray:
    """P(stuck) ds of each segment of the polyline ``xy`` (k, 2) on ``maps`` [m], (k - 1,):
    the segment length times P(stuck) at its end point."""
    if len(xy) < 2:
        return np.zeros(0)
    ds = np.hypot(*np.diff(xy, axis=0).T)
    return ds * maps.sample(maps.p_stuck, xy[1:])


def _segment_points(a: np.ndarray, b: np.ndarray, spacing_m: float) -> np.ndarray:
    n = max(2, int(math.ceil(math.dist(a, b) / spacing_m)) + 1)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


@dataclass
class StepRecord:
    """One closed-loop decision of the rover (a row of :attr:`ClosedLoopRover.log`).

    Attributes:
        t_s: env time of the decision. x_m, y_m: where the rover was. command: |command|.
        held: it held before unknown ground. replanned: it planned at this step.
        std_ahead_ncm3: the largest estimated std on the route within the look-ahead and on
            the step it would drive, on the maps of the decision.
        std_arrived_ncm3: the estimated std (same maps) where the step actually took it
            (filled in after the step).
        blind: it drove although the ground ahead was unknown (the scouts were done and no
            detour on known ground existed, or it no longer holds: ``hold`` ``deadline``
            once late, ``never``).
    """

    t_s: float
    x_m: float
    y_m: float
    command: float
    held: bool
    replanned: bool
    std_ahead_ncm3: float
    std_arrived_ncm3: float = math.nan
    blind: bool = False


class ClosedLoopRover:
    """A planned rover that re-plans on the live map and holds before unknown ground.

    Args:
        planner: a registered planner name (or Planner).
        goals_xy: (k, 2) goals in visiting order [m].
        nominal_speed_mps: the rover's top speed. max_step_m: its distance per env step at
            full command [m].
        std_threshold_ncm3: estimated std above which ground is unknown [N/cm³].
        lookahead_m: the known stretch of route needed ahead [m].
        replan_risk_change_m: the ∫P(stuck) ds change along the rest of the route that makes
            it re-plan [m].
        replan_period_s: re-plan at least this often while the scouts map [s].
        publish: called with every new plan's path ((m, 2) metres, or None for a plan of
            fewer than 2 points), e.g. ``lambda xy: env.set_plan(rover, xy)`` so that the
            route-aware scouts see the plan the rover follows; None: plans stay private.
        goal_tolerance_m: the env's goal tolerance (see
            :class:`~lsrc_env.agents.planned_rover.PlannedRover`).
        clock: returns the env time [s] of the decision (the team's clock).
        mapping: returns whether a scout is still mapping this step (the rover then waits
            for ground ahead to be measured; else it detours or drives the final map).
        hold: when it holds before unknown ground: ``"unknown"`` (whenever it is ahead),
            ``"deadline"`` (only while ``clock() + deadline_margin`` × the plan's remaining
            time stays before ``deadline_s``; from the first step at which it does not, it
            drives on for good, still re-planning on the live maps) or ``"never"`` (it drives its
            plans from the first step, no holds and no detours around unknown ground).
        deadline_s: the end of the mission [s] (``hold="deadline"`` needs it).
        deadline_margin: the factor on the plan's remaining time [-], >= 1.
    """

    def __init__(self, planner, goals_xy, nominal_speed_mps: float, max_step_m: float,
                 std_threshold_ncm3: float, lookahead_m: float = 1.0,
                 replan_risk_change_m: float = 0.25, replan_period_s: float = 30.0,
                 publish=None, goal_tolerance_m: float = 0.0, *, clock, mapping,
                 hold: str = "unknown", deadline_s: float | None = None,
                 deadline_margin: float = 2.0) -> None:
        for name, v in (("std_threshold_ncm3", std_threshold_ncm3), ("lookahead_m",
                        lookahead_m), ("replan_period_s", replan_period_s),
                        ("max_step_m", max_step_m)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if not (math.isfinite(replan_risk_change_m) and replan_risk_change_m >= 0):
            raise ValueError(f"replan_risk_change_m must be a finite number >= 0, got "
                             f"{replan_risk_change_m!r}")
        if hold not in HOLDS:
            raise ValueError(f"hold must be one of {list(HOLDS)}, got {hold!r}")
        if hold == "deadline" and not (deadline_s is not None and math.isfinite(deadline_s)):
            raise ValueError(f"hold='deadline' needs a finite deadline_s, got {deadline_s!r}")
        if not (math.isfinite(deadline_margin) and deadline_margin >= 1.0):
            raise ValueError(f"deadline_margin must be a finite number >= 1, got "
                             f"{deadline_margin!r}")
        self.hold = hold
        self.deadline_s = None if deadline_s is None else float(deadline_s)
        self.deadline_margin = float(deadline_margin)
        self.follower = PlannedRover(planner, goals_xy, nominal_speed_mps,
                                     max_step_m=max_step_m, goal_tolerance_m=goal_tolerance_m)
        self.max_step_m = float(max_step_m)
        self.std_threshold_ncm3 = float(std_threshold_ncm3)
        self.lookahead_m = float(lookahead_m)
        self.replan_risk_change_m = float(replan_risk_change_m)
        self.replan_period_s = float(replan_period_s)
        self.publish = publish
        self.clock, self.mapping = clock, mapping
        self.log: list[StepRecord] = []
        self.replans = 0  # plans after the first
        self.detours = 0
        self._risk_at_plan: np.ndarray | None = None
        self._t_plan = -math.inf
        self._detour = False
        # It holds no more: driving the final map's plan over unknown ground (no detour on
        # known ground), late for the deadline, or never holding.
        self._drives_on = hold == "never"
        self._maps_of_step = None  # the maps of the last decision (record_arrival reads them)

    @property
    def name(self) -> str:
        return self.follower.name

    @property
    def plans(self):
        return self.follower.plans

    def notify_goal_reached(self, goals_reached: int) -> None:
        self.follower.notify_goal_reached(goals_reached)

    def _plan(self, pos: np.ndarray, maps: PlanningMaps, t_s: float) -> None:
        f = self.follower
        f._plan(pos, maps)
        self._risk_at_plan = route_risk_m(maps, f.path.xy)
        self._t_plan = t_s
        if len(f.plans) > 1:
            self.replans += 1
        if self.publish is not None:
            xy = f.path.xy
            self.publish(xy if len(xy) >= 2 else None)

    def _unknown(self, maps, pos: np.ndarray, cmd: np.ndarray) -> tuple[bool, float]:
        """Whether unknown ground lies ahead, and the largest std there."""
        f = self.follower
        pm_std = maps.std_ncm3
        grid = UniformGrid(maps.x_m, maps.y_m)
        dx = float(min(grid.spacing_m))
        nxt = pos + cmd * self.max_step_m
        pts = [_segment_points(pos, nxt, 0.5 * dx)]
        xy = f.path.xy[f._progress:]
        if len(xy) > 1:
            s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
            pts.append(xy[s <= self.lookahead_m])
        std = float(pm_std[grid.cell_index(np.vstack(pts))].max())
        return std > self.std_threshold_ncm3, std

    def reset(self, context: EpisodeContext | None = None) -> None:
        """Nothing to reset: a closed-loop rover is built for one episode's goals."""

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        """The command for this step, at ``clock()`` with ``mapping()`` telling whether a scout
        is still mapping.

        Args:
            obs: the rover's observation. maps: its :class:`~lsrc_env.env.belief.EstimatedMaps`.
        """
        t_s, mapping = self.clock(), self.mapping()
        pos = position_from_obs(obs, maps)
        pm = planning_maps(maps)
        f = self.follower
        replanned = False
        if not mapping and not self._detour:
            self._detour = True  # the map is final: plan once on it, then keep to the plan
            if f.path is not None:
                self._plan(pos, pm, t_s)
                replanned = True
        if f.path is None:
            self._plan(pos, pm, t_s)
            replanned = True
        elif mapping:
            rest = slice(f._progress, None)
            then = float(self._risk_at_plan[rest].sum())
            now = float(route_risk_m(pm, f.path.xy)[rest].sum())
            if (abs(now - then) > self.replan_risk_change_m
                    or t_s - self._t_plan >= self.replan_period_s):
                self._plan(pos, pm, t_s)
                replanned = True
        cmd = np.asarray(f.act(obs, maps), dtype=float)
        unknown, std = self._unknown(maps, pos, cmd)
        if self.hold == "deadline" and not self._drives_on:
            # No time left to wait for the scouts: drive the plan on the live maps from now.
            t_path = f.path.t_s
            rest_s = float(t_path[-1] - t_path[min(f._progress, len(t_path) - 1)])
            self._drives_on = t_s + self.deadline_margin * rest_s >= self.deadline_s
        if unknown and not mapping and not replanned and not self._drives_on:
            # Nobody will map it: a detour on known ground (unknown cells as obstacles).
            blocked = replace(pm, obstacle=pm.obstacle | (maps.std_ncm3 > self.std_threshold_ncm3))
            self._plan(pos, blocked, t_s)
            self.detours += 1
            replanned = True
            cmd = np.asarray(f.act(obs, maps), dtype=float)
            unknown, std = self._unknown(maps, pos, cmd)
            if unknown:
                # No way on known ground: the final map's own plan, driven as scout-first
                # drives it (holding longer would wait for a map that no longer changes).
                self._drives_on = True
                self._plan(pos, pm, t_s)
                cmd = np.asarray(f.act(obs, maps), dtype=float)
                unknown, std = self._unknown(maps, pos, cmd)
        held = unknown and not self._drives_on
        if held:
            cmd = np.zeros(2)
        self.log.append(StepRecord(t_s, float(pos[0]), float(pos[1]), float(np.hypot(*cmd)),
                                   held, replanned, std, blind=unknown and self._drives_on))
        self._maps_of_step = (maps, pos)
        return cmd

    def record_arrival(self, pos_xy: np.ndarray) -> None:
        """After the env step: the std (on the decision's maps) where the rover arrived."""
        if self._maps_of_step is None:
            raise RuntimeError("record_arrival() before act(): no decision to record")
        maps, _ = self._maps_of_step
        grid = PlanningMaps(x_m=maps.x_m, y_m=maps.y_m,
                            obstacle=np.zeros(maps.std_ncm3.shape, bool))
        self.log[-1].std_arrived_ncm3 = float(grid.sample(maps.std_ncm3,
                                                          np.asarray(pos_xy, float)))


class StandingRover:
    """A rover standing at its start while the scouts walk (``lsrc evaluate``'s live route
    channel, and cooperative training's ``rover_agent: drive_after``): a closed-loop rover
    that plans on the live maps and publishes every plan, its command dropped (the rover
    drives after the scout).

    Args:
        rover: the :class:`ClosedLoopRover` (e.g.
            :func:`~lsrc_env.missions.closed_loop.closed_loop_rover`).
    """

    def __init__(self, rover: ClosedLoopRover) -> None:
        self.rover = rover

    def plan(self, obs: np.ndarray, maps) -> bool:
        """Look at this step's maps; whether a new plan was published."""
        before = len(self.rover.plans)
        self.rover.act(obs, maps)
        return len(self.rover.plans) != before


"""Closed-loop missions: the scouts keep mapping while the rover drives (the paper's future work).

In the paper's workflow (``scout-first``, :func:`lsrc_env.mission.run_mission`) the scout
maps the whole region, then the rover plans once and drives. In closed loop the scouts and
the rover move in the same env at the same time, from the first step:

- the scouts walk their boustrophedon strips (:func:`lsrc_env.mission.scout_strips`), or,
  route-led (:class:`RouteLedScout`, ``--scout greedy_ig``), pick greedy information-gain
  targets weighted by the rovers' current plans;
- every plan a rover makes is published with ``core.set_plan``, so the route-aware
  observations and the route-led scouts see the plan it follows, and cleared when it is done;
- the rover (:class:`ClosedLoopRover`) plans on the live ESTIMATED maps and re-plans when
  the estimated ∫P(stuck) ds along the rest of its route has changed by more than
  ``replan_risk_change_m`` since its last plan, or every ``replan_period_s`` while the
  scouts are still mapping;
- it holds (a zero command) while any ground within ``lookahead_m`` ahead on its route, or
  on the step it would drive, is unknown (estimated strength std above
  ``unknown_std_fraction`` · √signal_var); once no scout is left mapping it detours: a plan
  with the unknown cells as obstacles; if there is none, it drives the final map's plan as
  the scout-first rover would (those steps are logged ``blind``).

The rover's real progress comes from the env's truth model (the terramechanics truth of the
shipped configs); the rover and the scouts only ever read the estimated maps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lsrc_env.baselines.greedy_ig import GreedyIGScout
from lsrc_env.baselines.planned_rover import PlannedRover, planning_maps
from lsrc_env.env.routes import current_routes
from lsrc_env.planning.base import PlanningMaps

__all__ = ["SCOUTS", "ClosedLoopResult", "ClosedLoopRover", "RouteLedScout",
           "closed_loop_rover", "closed_loop_run"]

#: The closed-loop scouts (``lsrc mission --scout``).
SCOUTS = ("boustrophedon", "greedy_ig")


def thin_polyline(xy: np.ndarray, spacing_m: float) -> np.ndarray:
    """The vertices of ``xy`` (k, 2) kept when at least ``spacing_m`` from the last kept one,
    and always the first and the last."""
    keep = [0]
    for j in range(1, len(xy) - 1):
        if math.dist(xy[j], xy[keep[-1]]) >= spacing_m:
            keep.append(j)
    if len(xy) > 1:
        keep.append(len(xy) - 1)
    return xy[keep]


class RouteLedScout:
    """The greedy information-gain scout (:class:`~lsrc_env.baselines.greedy_ig.GreedyIGScout`)
    weighted by the rovers' current routes, re-read at every pick of a target: the plans the
    closed-loop rovers publish (:meth:`ScoutRoverCore.set_plan`), from each rover on, or its
    straight line to its goals before it has a plan (:func:`lsrc_env.env.routes.current_routes`).

    It reads the estimated maps, its position, the rovers' positions and plans and the map
    model's hyperparameters (config); never the true field. It walks until its budget is
    spent, and is ``finished`` once every rover is done.

    Args:
        core: the env's :class:`~lsrc_env.env.core.ScoutRoverCore`. scout: the scout's index.
    """

    def __init__(self, core, scout: int) -> None:
        cfg = core.cfg
        self._core = core
        self._spacing_m = 0.5 * cfg.map.resolution_m
        self.agent = GreedyIGScout([], cfg.map.length_scale_m, cfg.map.noise_var,
                                   w_route=cfg.rewards.scout.w_route,
                                   max_step_m=core.gaits[scout].speed_mps * cfg.limits.dt_s,
                                   routes_fn=self.routes)

    def routes(self) -> list[np.ndarray]:
        """The current routes, each thinned to vertices at least half a map cell apart
        (the weights' distances change by less than that; a planner's path has a vertex
        every few centimetres)."""
        return [thin_polyline(r, self._spacing_m) for r in current_routes(self._core.episode)]

    @property
    def finished(self) -> bool:
        return all(r.done for r in self._core.rovers)

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        return self.agent.act(obs, maps)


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
            detour on known ground existed).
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
            fewer than 2 points), e.g. ``lambda xy: core.set_plan(rover, xy)`` so that the
            route-aware scouts see the plan the rover follows; None: plans stay private.
        goal_tolerance_m: the env's goal tolerance (see
            :class:`~lsrc_env.baselines.planned_rover.PlannedRover`).
    """

    def __init__(self, planner, goals_xy, nominal_speed_mps: float, max_step_m: float,
                 std_threshold_ncm3: float, lookahead_m: float = 1.0,
                 replan_risk_change_m: float = 0.25, replan_period_s: float = 30.0,
                 publish=None, goal_tolerance_m: float = 0.0) -> None:
        for name, v in (("std_threshold_ncm3", std_threshold_ncm3), ("lookahead_m",
                        lookahead_m), ("replan_period_s", replan_period_s),
                        ("max_step_m", max_step_m)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if not (math.isfinite(replan_risk_change_m) and replan_risk_change_m >= 0):
            raise ValueError(f"replan_risk_change_m must be a finite number >= 0, got "
                             f"{replan_risk_change_m!r}")
        self.follower = PlannedRover(planner, goals_xy, nominal_speed_mps,
                                     max_step_m=max_step_m, goal_tolerance_m=goal_tolerance_m)
        self.max_step_m = float(max_step_m)
        self.std_threshold_ncm3 = float(std_threshold_ncm3)
        self.lookahead_m = float(lookahead_m)
        self.replan_risk_change_m = float(replan_risk_change_m)
        self.replan_period_s = float(replan_period_s)
        self.publish = publish
        self.log: list[StepRecord] = []
        self.replans = 0  # plans after the first
        self.detours = 0
        self._risk_at_plan: np.ndarray | None = None
        self._t_plan = -math.inf
        self._detour = False
        self._final = False  # driving the final map's plan over unknown ground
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
        grid = PlanningMaps(x_m=maps.x_m, y_m=maps.y_m, obstacle=np.zeros(pm_std.shape, bool))
        dx = float(min(grid.resolution_m))
        nxt = pos + cmd * self.max_step_m
        pts = [_segment_points(pos, nxt, 0.5 * dx)]
        xy = f.path.xy[f._progress:]
        if len(xy) > 1:
            s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
            pts.append(xy[s <= self.lookahead_m])
        std = float(grid.sample(pm_std, np.vstack(pts)).max())
        return std > self.std_threshold_ncm3, std

    def act(self, obs: np.ndarray, maps, t_s: float, mapping: bool) -> np.ndarray:
        """The command for this step.

        Args:
            obs: the rover's observation. maps: its :class:`~lsrc_env.env.belief.EstimatedMaps`.
            t_s: env time [s]. mapping: whether a scout is still mapping.
        """
        from lsrc_env.baselines.base import position_from_obs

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
        if unknown and not mapping and not replanned and not self._final:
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
                self._final = True
                self._plan(pos, pm, t_s)
                cmd = np.asarray(f.act(obs, maps), dtype=float)
                unknown, std = self._unknown(maps, pos, cmd)
        held = unknown and not self._final
        if held:
            cmd = np.zeros(2)
        self.log.append(StepRecord(t_s, float(pos[0]), float(pos[1]), float(np.hypot(*cmd)),
                                   held, replanned, std, blind=unknown and self._final))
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


@dataclass
class ClosedLoopResult:
    """One closed-loop mission run (one row of ``results.json``'s ``closed_loop``).

    Attributes:
        planner, rover: names. goals_reached, goals_total: the rover's goals. stuck: it was
            immobilised. mission_time_s: from the first step to the last goal (or to the
            end of the run). scout_distance_m: what the scouts walked meanwhile.
        replans: plans after the first. detours: plans around unknown ground. held_s: time
            the rover held before unknown ground [s]. blind_s: time it drove over unknown
            ground once the scouts were done and no detour existed [s]. path_length_m,
            max_slip: the rover's. footsteps: mapped by the end.
    """

    planner: str
    rover: str
    goals_reached: int
    goals_total: int
    stuck: bool
    mission_time_s: float
    scout_distance_m: float
    replans: int
    detours: int
    held_s: float
    blind_s: float
    path_length_m: float
    max_slip: float
    footsteps: int = 0
    scout: str = "boustrophedon"


def closed_loop_rover(core, rover: str, planner: str, settings) -> ClosedLoopRover:
    """The :class:`ClosedLoopRover` of ``rover`` in ``core`` (a ScoutRoverCore) for its
    current goals: its model's speed, the env's step and goal tolerance, the ``settings``
    (a :class:`~lsrc_env.mission.ClosedLoopConfig`), and every plan published with
    ``core.set_plan``."""
    cfg = core.cfg
    model = core.rover_models[core.rover_names.index(rover)]
    speed = model.nominal_speed_mps
    return ClosedLoopRover(
        planner, core.rover_state(rover).goals_xy, speed, max_step_m=speed * cfg.limits.dt_s,
        std_threshold_ncm3=settings.unknown_std_fraction * math.sqrt(cfg.map.signal_var),
        lookahead_m=settings.lookahead_m, replan_risk_change_m=settings.replan_risk_change_m,
        replan_period_s=settings.replan_period_s,
        publish=lambda xy: core.set_plan(rover, xy),
        goal_tolerance_m=cfg.science.goal_tolerance_m)


def closed_loop_run(env, rover: str, planner: str, goals_xy: np.ndarray, settings,
                    scouts: list, progress: bool = False, scout: str = "boustrophedon"
                    ) -> tuple[ClosedLoopResult, ClosedLoopRover]:
    """Run one closed-loop mission in a freshly reset ``env`` (a ScoutRoverParallelEnv).

    The scouts walk and ``rover`` drives to ``goals_xy`` at the same time, until the rover
    is done (all goals, or immobilised) or the episode ends.

    Args:
        env: a ScoutRoverParallelEnv just reset.
        rover: the rover's agent name. planner: a registered planner name.
        goals_xy: (k, 2) goals in visiting order [m].
        settings: a :class:`~lsrc_env.mission.ClosedLoopConfig`.
        scouts: one walking agent per scout (``act(obs, maps)``, ``finished``), e.g.
            :func:`lsrc_env.mission.scout_strips` or :class:`RouteLedScout`.
        progress: show a progress bar.
        scout: the scouts' kind, recorded in the result (one of :data:`SCOUTS`).

    Raises:
        ValueError: unknown rover, a scout list of the wrong length, or ``env`` not at the
            start of an episode.
    """
    results, agents = closed_loop_team_run(env, planner, {rover: goals_xy}, settings, scouts,
                                           progress=progress, scout=scout)
    return results[rover], agents[rover]


def closed_loop_team_run(env, planner: str, goals: dict, settings, scouts: list,
                         progress: bool = False, scout: str = "boustrophedon"
                         ) -> tuple[dict[str, ClosedLoopResult], dict[str, ClosedLoopRover]]:
    """Closed loop for several rovers: every rover of ``goals`` ({name: (k, 2) goals in
    visiting order [m]}) is a :class:`ClosedLoopRover` (each publishing its plans), all
    drive at the same time while the scouts walk, until each is done or the episode ends.
    The other configured rovers stand still. Arguments and errors as
    :func:`closed_loop_run` (also: an empty ``goals``); returns the per-rover results and
    agents."""
    from tqdm.auto import tqdm

    core = env.core
    if len(scouts) != len(core.scout_names):
        raise ValueError(f"scouts must hold one agent per scout ({len(core.scout_names)}), "
                         f"got {len(scouts)}")
    if not goals:
        raise ValueError("goals must name at least one rover")
    for rover in goals:
        if rover not in core.rover_names:
            raise ValueError(f"unknown rover {rover!r}; rovers are {core.rover_names}")
    if scout not in SCOUTS:
        raise ValueError(f"scout must be one of {', '.join(SCOUTS)}, got {scout!r}")
    if core.cycle != 0 or not env.agents:
        raise ValueError(f"closed_loop_run needs a freshly reset env (cycle {core.cycle})")
    cfg = core.cfg
    dt = cfg.limits.dt_s
    agents: dict[str, ClosedLoopRover] = {}
    for rover, goals_xy in goals.items():
        core.set_goals(rover, goals_xy)
        agents[rover] = closed_loop_rover(core, rover, planner, settings)
    names = core.scout_names
    obs = {a: core.observe(a) for a in env.agents}
    bar = tqdm(total=cfg.limits.max_cycles, desc=f"closed loop ({planner})", unit="step",
               disable=not progress, leave=False)
    while any(rover in env.agents for rover in agents):
        acts = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
        mapping = False
        for name, s in zip(names, scouts):
            if name in env.agents and not s.finished:
                acts[name] = s.act(obs[name], core.estimated_maps(name))
                mapping = True
        driving = [r for r in agents if r in env.agents]
        for rover in driving:
            acts[rover] = agents[rover].act(obs[rover], core.estimated_maps(rover), core.t_s,
                                            mapping)
        obs, _, _, _, infos = env.step(acts)
        for rover in driving:
            agent = agents[rover]
            agent.record_arrival(core.rover_state(rover).pos_m)
            agent.notify_goal_reached(infos[rover]["goals_reached"])
            if core.rover_state(rover).done:
                core.set_plan(rover, None)  # a done rover has no route
        bar.update(1)
    bar.close()
    walked = float(sum(s.walked_m for s in core.scouts))
    results = {}
    for rover, agent in agents.items():
        r = core.rover_state(rover)
        model = core.rover_models[core.rover_names.index(rover)]
        end = r.goal_times_s[-1] if (r.done and not r.stuck) else core.t_s
        results[rover] = ClosedLoopResult(
            planner=agent.name, rover=model.name, goals_reached=r.goals_reached,
            goals_total=len(r.goals_xy), stuck=r.stuck, mission_time_s=float(end),
            scout_distance_m=walked, replans=agent.replans, detours=agent.detours,
            held_s=float(sum(rec.held for rec in agent.log) * dt),
            blind_s=float(sum(rec.blind for rec in agent.log) * dt),
            path_length_m=float(r.path_length_m), max_slip=float(r.max_slip),
            footsteps=core.mapper.n_measurements, scout=scout)
    return results, agents

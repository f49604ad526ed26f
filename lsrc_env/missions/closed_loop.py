"""Closed-loop missions: the scouts keep mapping while the rover drives (the paper's future work).

In the paper's workflow (``scout-first``, :mod:`lsrc_env.missions.scout_first`) the scout
maps the whole region, then the rover plans once and drives. In closed loop the scouts and
the rover move in the same env at the same time, from the first step:

- the scouts walk their boustrophedon strips
  (:func:`~lsrc_env.missions.scout_first.scout_strips`), or, route-led
  (:class:`~lsrc_env.agents.route_led_scout.RouteLedScout`, ``--scout greedy_ig``), pick
  greedy information-gain targets weighted by the rovers' current plans;
- every plan a rover makes is published with ``core.set_plan``, so the route-aware
  observations and the route-led scouts see the plan it follows, and cleared when it is done;
- the rover (:class:`~lsrc_env.agents.closed_loop_rover.ClosedLoopRover`) plans on the live
  ESTIMATED maps and re-plans when the estimated ∫P(stuck) ds along the rest of its route
  has changed by more than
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
from dataclasses import dataclass

import numpy as np

from lsrc_env.agents.closed_loop_rover import ClosedLoopRover
from lsrc_env.env.routes import current_routes
from lsrc_env.missions.config import MissionConfig
from lsrc_env.missions.scout_first import scout_strips

#: The closed-loop scouts (``lsrc mission --scout``).
SCOUTS = ("boustrophedon", "greedy_ig")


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


def closed_loop_rover(core, rover: str, planner: str, settings, mapping) -> ClosedLoopRover:
    """The :class:`~lsrc_env.agents.closed_loop_rover.ClosedLoopRover` of ``rover`` in
    ``core`` (a ScoutRoverCore) for its current goals: its model's speed, the env's step,
    clock and goal tolerance, the ``settings`` (a
    :class:`~lsrc_env.missions.config.ClosedLoopConfig`), ``mapping`` (a callable: whether a
    scout is still mapping this step), and every plan published with ``core.set_plan``."""
    cfg = core.cfg
    model = core.rover_models[core.rover_names.index(rover)]
    speed = model.nominal_speed_mps
    return ClosedLoopRover(
        planner, core.rover_state(rover).goals_xy, speed, max_step_m=speed * cfg.limits.dt_s,
        std_threshold_ncm3=settings.unknown_std_fraction * math.sqrt(cfg.map.signal_var),
        lookahead_m=settings.lookahead_m, replan_risk_change_m=settings.replan_risk_change_m,
        replan_period_s=settings.replan_period_s,
        publish=lambda xy: core.set_plan(rover, xy),
        goal_tolerance_m=cfg.science.goal_tolerance_m,
        clock=lambda: core.episode.t_s, mapping=mapping, hold=settings.hold,
        deadline_s=cfg.limits.max_cycles * cfg.limits.dt_s,
        deadline_margin=settings.deadline_margin)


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
        settings: a :class:`~lsrc_env.missions.config.ClosedLoopConfig`.
        scouts: one walking agent per scout (``act(obs, maps)``, ``finished``), e.g.
            :func:`lsrc_env.missions.scout_first.scout_strips` or :class:`RouteLedScout`.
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
    if core.episode.cycle != 0 or not env.agents:
        raise ValueError(f"closed_loop_run needs a freshly reset env (cycle {core.episode.cycle})")
    cfg = core.cfg
    dt = cfg.limits.dt_s
    agents: dict[str, ClosedLoopRover] = {}
    mapping = [False]  # whether a scout mapped this step (the rovers' decisions read it)
    for rover, goals_xy in goals.items():
        core.set_goals(rover, goals_xy)
        agents[rover] = closed_loop_rover(core, rover, planner, settings, lambda: mapping[0])
    names = core.scout_names
    obs = {a: core.observe(a) for a in env.agents}
    bar = tqdm(total=cfg.limits.max_cycles, desc=f"closed loop ({planner})", unit="step",
               disable=not progress, leave=False)
    while any(rover in env.agents for rover in agents):
        acts = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
        mapping[0] = False
        for name, s in zip(names, scouts):
            if name in env.agents and not s.finished:
                acts[name] = s.act(obs[name], core.estimated_maps(name))
                mapping[0] = True
        driving = [r for r in agents if r in env.agents]
        for rover in driving:
            acts[rover] = agents[rover].act(obs[rover], core.estimated_maps(rover))
        obs, _, _, _, infos = env.step(acts)
        for rover in driving:
            agent = agents[rover]
            agent.record_arrival(core.rover_state(rover).pos_m)
            agent.notify_goal_reached(infos[rover]["goals_reached"])
            if core.rover_state(rover).done:
                core.set_plan(rover, None)  # a done rover has no route
        bar.update(1)
    bar.close()
    walked = float(sum(s.walked_m for s in core.episode.scouts))
    results = {}
    for rover, agent in agents.items():
        r = core.rover_state(rover)
        model = core.rover_models[core.rover_names.index(rover)]
        end = r.goal_times_s[-1] if (r.done and not r.stuck) else core.episode.t_s
        results[rover] = ClosedLoopResult(
            planner=agent.name, rover=model.name, goals_reached=r.goals_reached,
            goals_total=len(r.goals_xy), stuck=r.stuck, mission_time_s=float(end),
            scout_distance_m=walked, replans=agent.replans, detours=agent.detours,
            held_s=float(sum(rec.held for rec in agent.log) * dt),
            blind_s=float(sum(rec.blind for rec in agent.log) * dt),
            path_length_m=float(r.path_length_m), max_slip=float(r.max_slip),
            footsteps=core.episode.mapper.n_measurements, scout=scout)
    return results, agents


def closed_loop_scouts(core, mission: MissionConfig, scout: str) -> list:
    """The closed-loop scouts of kind ``scout``: :func:`scout_strips` (``boustrophedon``) or
    one :class:`~lsrc_env.agents.route_led_scout.RouteLedScout` per scout (``greedy_ig``)."""
    from lsrc_env.agents.route_led_scout import RouteLedScout

    if scout == "boustrophedon":
        return scout_strips(core, mission)
    if scout == "greedy_ig":
        return [RouteLedScout(core.cfg, core.gaits[i].speed_mps * core.cfg.limits.dt_s,
                              lambda: current_routes(core.episode),
                              lambda: all(r.done for r in core.episode.rovers))
                for i in range(len(core.scout_names))]
    raise ValueError(f"scout must be boustrophedon or greedy_ig, got {scout!r}")

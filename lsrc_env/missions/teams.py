"""Team missions: several rovers, the targets and the payload allocated among them.

:func:`run_team_mission` scouts, allocates the payload and the targets on the scouted maps
(:mod:`lsrc_env.missions.allocation`), and drives every assigned rover at the same time, once
per planner, beside the one-rover comparison.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from lsrc_env.agents.planned_rover import PlannedRover, planning_maps
from lsrc_env.config import (
    EnvConfig,
)
from lsrc_env.missions.closed_loop import closed_loop_scouts
from lsrc_env.missions.config import MissionConfig
from lsrc_env.missions.scout_first import (
    MissionError,
    NoTargetError,
    align_table,
    choose_targets,
    order_nearest_first,
    rover_run,
    scout_phase,
    zero_actions,
)
from lsrc_env.views.pettingzoo import ScoutRoverParallelEnv


@dataclass
class TeamRun:
    """One planner's team run (one row of ``results.json``'s ``team.runs``).

    Attributes:
        planner: the planner every rover used. goals_reached, goals_total: summed over the
            rovers. immobilised: rovers immobilised. time_s: until the last rover finished
            (or the time limit) [s]. per_rover: each rover's ``{rover, type, payload_kg,
            targets, goals_reached, stuck, path_length_m}``. single: the one-rover
            comparison (the mission rover carrying the whole payload to every target in
            the same time limit): ``{rover, payload_kg, goals_reached, goals_total, stuck,
            time_s}``.
        mode: ``scout-first`` (the scouts map, then the rovers drive; ``time_s`` counts the
            drive) or ``closed-loop`` (every rover a ClosedLoopRover while the scouts map,
            the one-rover comparison in closed loop too; ``time_s`` counts from the start).
        scout: the closed-loop scouts' kind (scout-first: the boustrophedon).
    """

    planner: str
    goals_reached: int
    goals_total: int
    immobilised: int
    time_s: float
    per_rover: list[dict]
    single: dict
    mode: str = "scout-first"
    scout: str = "boustrophedon"


def _with_payloads(env_cfg: EnvConfig, payloads: list[float]) -> EnvConfig:
    from lsrc_env.config import merge_overrides

    rovers = env_cfg.model_dump()["rovers"]
    for r, p in zip(rovers, payloads):
        r["payload_kg"] = float(p)
    return merge_overrides(env_cfg, {"rovers": rovers})


def _scouted(env_cfg: EnvConfig, seed: int, mission: MissionConfig,
             progress: bool) -> ScoutRoverParallelEnv:
    env = ScoutRoverParallelEnv(config=env_cfg)
    env.reset(seed=seed)
    mission.check_against(env.core.cfg, env.core.extent)
    scout_phase(env, mission, progress=progress)
    return env


def team_drive(env: ScoutRoverParallelEnv, planner: str, goals: dict[str, np.ndarray],
               time_limit_s: float) -> dict[str, PlannedRover]:
    """Drive every rover of ``goals`` on its own plan at the same time (the others wait)
    until each is done or the time is up; returns the followers."""
    core = env.core
    agents = {}
    for name, g in goals.items():
        core.set_goals(name, g)
        model = core.rover_models[core.rover_names.index(name)]
        agents[name] = PlannedRover(planner, g, model.nominal_speed_mps,
                                    max_step_m=model.nominal_speed_mps * core.cfg.limits.dt_s,
                                    goal_tolerance_m=core.cfg.science.goal_tolerance_m)
    obs = {a: core.observe(a) for a in env.agents}
    for _ in range(int(math.ceil(time_limit_s / core.cfg.limits.dt_s))):
        active = [n for n in agents if n in env.agents and not agents[n].finished]
        if not active:
            break
        acts = zero_actions(env)
        for name in active:
            acts[name] = agents[name].act(obs[name], core.estimated_maps(name))
        obs, _, _, _, infos = env.step(acts)
        for name in active:
            if name in infos:
                agents[name].notify_goal_reached(infos[name]["goals_reached"])
    return agents


def run_team_mission(env_cfg: EnvConfig, seed: int, mission: MissionConfig,
                     progress: bool = True, mode: str = "scout-first",
                     scout: str = "boustrophedon") -> dict:
    """The team mission: scouts map, the payload and the targets are allocated among the
    rovers on the scouted maps, then all rovers drive at the same time, once per planner.

    1. the scouts walk their strips (:func:`scout_phase`); the science targets are chosen on
       the mission rover's maps (:func:`choose_targets`);
    2. the payload split (:func:`lsrc_env.missions.allocation.allocate_payload`) is searched on the
       estimated mean and std; the env is rebuilt with it and scouted again from the same
       seed (the same footsteps: the rovers wait while the scouts map);
    3. the targets are assigned (:func:`lsrc_env.missions.allocation.assign_targets`) on each loaded
       rover's estimated risk maps; each planner's run drives every assigned rover at once;
    4. the comparison: the mission rover alone, carrying the whole payload, to every target
       (nearest first) in the same time limit.

    In ``mode`` ``closed-loop`` (or ``both``: the scout-first runs, then these) the
    allocation of steps 1-3 is kept (the same task), and each planner's run starts a fresh
    episode of the loaded config from ``seed``: the scouts (``scout``, as
    :func:`closed_loop_scouts`) map while every assigned rover drives at once as a
    :class:`~lsrc_env.agents.closed_loop_rover.ClosedLoopRover`
    (:func:`~lsrc_env.missions.closed_loop.closed_loop_team_run`) until each is done or the episode
    ends; the one-rover comparison is the closed loop of the mission rover alone.

    Returns:
        The :func:`run_mission` dict with ``results`` empty and ``"team"``: ``{"payload_kg",
        "assignment" {rover: [target index...]}, "unassigned", "candidates", "runs":
        [TeamRun...]}``.
    """
    from lsrc_env.missions.allocation import allocate_payload, assign_targets, path_costs

    team = mission.team
    assert team is not None
    first = _scouted(env_cfg, seed, mission, progress)
    core = first.core
    lead = core.rover_names[mission.rover_index]
    targets = choose_targets(first, lead)
    if len(targets) == 0:
        raise NoTargetError("no science target could be chosen on ground the mission rover "
                            "may enter; give the scouts a larger budget_m")
    maps = core.estimated_maps(lead)
    starts = np.array([r.pos_m for r in core.episode.rovers])
    types = [r.type for r in core.cfg.rovers]
    split = allocate_payload(maps.mean_ncm3, maps.std_ncm3, maps.x_m, maps.y_m, types, starts,
                             targets, team.payload_total_kg, team.payload_step_kg,
                             team.bounds(len(types)), threshold=core.cfg.risk.threshold,
                             w_risk=team.w_risk, steep=core.belief.steep)
    loaded_cfg = _with_payloads(env_cfg, list(split.payload_kg))
    snapshot = _scouted(loaded_cfg, seed, mission, progress=False)
    snap = snapshot.core
    if snap.episode.mapper.n_measurements != core.episode.mapper.n_measurements:
        raise MissionError("the second scouting pass measured another number of footsteps "
                           f"({snap.episode.mapper.n_measurements}, first "
                           f"{core.episode.mapper.n_measurements})")
    rmaps = {n: planning_maps(snap.estimated_maps(n)) for n in snap.rover_names}
    names = snap.rover_names
    assignment = assign_targets(
        lambda i, p, t: path_costs(rmaps[names[i]], p, t, team.w_risk), starts, targets)
    left_s = (snap.cfg.limits.max_cycles - snap.episode.cycle) * snap.cfg.limits.dt_s
    if left_s <= 0:
        raise MissionError("scouting used the whole episode: raise limits.max_cycles")
    goals = {names[i]: targets[idx] for i, idx in enumerate(assignment.targets) if idx}
    single_cfg = _with_payloads(env_cfg, [team.payload_total_kg if i == mission.rover_index
                                          else 0.0 for i in range(len(names))])
    single_env = _scouted(single_cfg, seed, mission, progress=False)
    single_targets = order_nearest_first(starts[mission.rover_index], targets)
    runs = []
    for planner in mission.planners if mode in ("scout-first", "both") else []:
        run_env = copy.deepcopy(snapshot)
        t0 = run_env.core.episode.t_s
        team_drive(run_env, planner, goals, left_s)
        rc = run_env.core
        per = []
        ends = []
        for i, name in enumerate(names):
            r = rc.rover_state(name)
            assigned = name in goals
            per.append({"rover": name, "type": types[i], "payload_kg": split.payload_kg[i],
                        "targets": assignment.targets[i],
                        "goals_reached": r.goals_reached if assigned else 0,
                        "stuck": bool(r.stuck), "path_length_m": float(r.path_length_m)})
            if assigned:
                ends.append((r.goal_times_s[-1] if r.done and not r.stuck else rc.episode.t_s) - t0)
        s_env = copy.deepcopy(single_env)
        s_env.core.set_goals(lead, single_targets)
        s_res, _ = rover_run(s_env, lead, planner, single_targets, left_s, progress=False)
        runs.append(TeamRun(
            planner=planner, goals_reached=sum(p["goals_reached"] for p in per),
            goals_total=len(targets), immobilised=sum(p["stuck"] for p in per),
            time_s=float(max(ends, default=0.0)), per_rover=per,
            single={"rover": lead, "payload_kg": team.payload_total_kg,
                    "goals_reached": s_res.goals_reached, "goals_total": s_res.goals_total,
                    "stuck": s_res.stuck, "time_s": s_res.time_s}))
    if mode in ("closed-loop", "both"):
        runs += _team_closed_loop(loaded_cfg, single_cfg, seed, mission, goals, split,
                                  assignment, types, lead, single_targets, len(targets), scout,
                                  progress)
    team_out = {"payload_kg": list(split.payload_kg),
                "assignment": {names[i]: t for i, t in enumerate(assignment.targets)},
                "unassigned": assignment.unassigned,
                "candidates": [{"payload_kg": list(c[0]), "targets_reachable": c[1],
                                "cost": c[2]} for c in split.candidates],
                "runs": runs}
    return {"results": [], "targets_xy": targets, "seed": seed, "env": snapshot,
            "rover": lead, "mission": mission, "runs": {}, "agents": {},
            "mode": mode, "scout": scout, "closed_loop": [], "comparison": [],
            "team": team_out}


def _team_closed_loop(loaded_cfg: EnvConfig, single_cfg: EnvConfig, seed: int,
                      mission: MissionConfig, goals: dict, split, assignment, types: list,
                      lead: str, single_targets: np.ndarray, n_targets: int, scout: str,
                      progress: bool) -> list[TeamRun]:
    """The closed-loop team runs of :func:`run_team_mission`, one per planner."""
    from lsrc_env.missions.closed_loop import closed_loop_run, closed_loop_team_run

    runs = []
    for planner in mission.planners:
        env = ScoutRoverParallelEnv(config=loaded_cfg)
        env.reset(seed=seed)
        res, _ = closed_loop_team_run(env, planner, goals, mission.closed_loop,
                                      closed_loop_scouts(env.core, mission, scout),
                                      progress=progress, scout=scout)
        core = env.core
        per = []
        for i, name in enumerate(core.rover_names):
            r = core.rover_state(name)
            assigned = name in goals
            per.append({"rover": name, "type": types[i], "payload_kg": split.payload_kg[i],
                        "targets": assignment.targets[i],
                        "goals_reached": r.goals_reached if assigned else 0,
                        "stuck": bool(r.stuck), "path_length_m": float(r.path_length_m),
                        "replans": res[name].replans if assigned else 0})
        s_env = ScoutRoverParallelEnv(config=single_cfg)
        s_env.reset(seed=seed)
        s_res, _ = closed_loop_run(s_env, lead, planner, single_targets, mission.closed_loop,
                                   closed_loop_scouts(s_env.core, mission, scout),
                                   progress=progress, scout=scout)
        runs.append(TeamRun(
            planner=planner, goals_reached=sum(p["goals_reached"] for p in per),
            goals_total=n_targets, immobilised=sum(p["stuck"] for p in per),
            time_s=float(max(r.mission_time_s for r in res.values())), per_rover=per,
            single={"rover": lead, "payload_kg": mission.team.payload_total_kg,
                    "goals_reached": s_res.goals_reached, "goals_total": s_res.goals_total,
                    "stuck": s_res.stuck, "time_s": s_res.mission_time_s},
            mode="closed-loop", scout=scout))
    return runs


def format_team(team: dict) -> str:
    """The team runs as an aligned text table (the one-rover comparison beside)."""
    head = ["planner", "payload_kg", "team_goals", "immobilised", "team_time_s",
            "one_rover_goals", "one_rover_time_s"]
    closed = any(r.mode != "scout-first" for r in team["runs"])
    if closed:  # the mode and scout columns (a scout-first table reads as before)
        head = ["mode", "scout", *head]
    rows = [([r.mode, r.scout] if closed else [])
            + [r.planner, "/".join(f"{p:g}" for p in team["payload_kg"]),
             f"{r.goals_reached}/{r.goals_total}", str(r.immobilised), f"{r.time_s:.1f}",
             f"{r.single['goals_reached']}/{r.single['goals_total']}"
             + (" (stuck)" if r.single["stuck"] else ""), f"{r.single['time_s']:.1f}"]
            for r in team["runs"]]
    return align_table(head, rows)

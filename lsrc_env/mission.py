"""The main job: a complete scout -> map -> risk -> plan -> rover mission (paper, Fig. planning).

:func:`run_mission` plays the paper's field workflow inside the environment:

1. the scout walks a boustrophedon over the scouting region and measures at every footstep
   (the rover waits);
2. the strength, uncertainty and fitness maps, the rover's risk map and the science reward
   map are read from the environment; science targets are chosen from the reward map
   (peaks with a minimum spacing, on ground the rover's risk map allows), visited nearest
   first;
3. from the same scouted state, the same rover runs each planner's plan (naive straight
   line, the paper's potential field, ...) in the environment, where its real progress comes
   from the TRUE field;
4. a results table is printed and ``results.json``, figures and the scout's measurement log
   (scout export format) are written.

``lsrc mission [--config configs/white_sands.yaml] [--seed S] [--out DIR]`` runs it.
"""

from __future__ import annotations

import copy
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage
from tqdm.auto import tqdm

from agents.boustrophedon import BoustrophedonScout
from agents.planned_rover import PlannedRover
from lsrc_env.config import EnvConfig
from lsrc_env.science import select_targets
from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv
from lsrc_env.sensing.footstep import SPIRIT_TOE
from lsrc_env.sensing.logs import atomic_write_text, write_scout_log


@dataclass
class RunResult:
    """One rover run of the mission (one row of ``results.json``)."""

    planner: str
    rover: str
    goals_reached: int
    goals_total: int
    stuck: bool
    time_s: float
    path_length_m: float
    max_slip: float
    mean_speed_mps: float
    planning_time_s: float
    plan_stalled: bool


def order_nearest_first(start_xy: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Targets in greedy nearest-neighbour order from ``start_xy``."""
    left = [np.asarray(t, dtype=float) for t in targets]
    out, p = [], np.asarray(start_xy, dtype=float)
    while left:
        i = int(np.argmin([math.dist(p, t) for t in left]))
        p = left.pop(i)
        out.append(p)
    return np.asarray(out, dtype=float).reshape(-1, 2)


def choose_targets(env: ScoutRoverParallelEnv, rover: str) -> np.ndarray:
    """Science targets from the scouted maps (configured targets win), nearest first."""
    core = env.core
    cfg = core.cfg
    start = core.rovers[core.rover_names.index(rover)].pos_m
    if cfg.science.targets_xy is not None:
        return np.asarray(cfg.science.targets_xy, dtype=float)
    maps = core.estimated_maps(rover)
    reward = core.science_map()
    # Only ground the scout has measured, at a clearance from every obstacle (low fitness at
    # a hazard's rim is the hazard's noisy soft-sand fits, not a science target).
    dx = float(maps.x_m[1] - maps.x_m[0])
    clear = ndimage.distance_transform_edt(~maps.obstacle) * dx >= cfg.science.clearance_m
    mask = clear & (maps.std_ncm3 < 0.5 * math.sqrt(cfg.map.signal_var))
    targets = select_targets(reward, maps.x_m, maps.y_m, cfg.science.n_targets,
                             cfg.science.min_spacing_m, mask=mask)
    return order_nearest_first(start, targets)


def _zero_actions(env) -> dict:
    return {a: np.zeros(2, dtype=np.float32) for a in env.agents}


def scout_phase(env: ScoutRoverParallelEnv, progress: bool = True) -> BoustrophedonScout:
    """Walk the boustrophedon until its lanes or the scout's budget are done."""
    core = env.core
    cfg = core.cfg
    scout_name = core.scout_names[0]
    gait = core.gaits[0]
    agent = BoustrophedonScout(cfg.mission.region_within(core.field.extent),
                               cfg.mission.lane_spacing_m,
                               max_step_m=gait.speed_mps * cfg.limits.dt_s)
    total = int(math.ceil(agent.length_m / (gait.speed_mps * cfg.limits.dt_s))) + 50
    obs = {a: core.observe(a) for a in env.agents}
    bar = tqdm(total=total, desc="scouting", unit="step", disable=not progress, leave=False)
    while scout_name in env.agents and not agent.finished:
        acts = _zero_actions(env)
        acts[scout_name] = agent.act(obs[scout_name], core.estimated_maps(scout_name))
        obs, *_ = env.step(acts)
        bar.update(1)
        if not env.agents:
            break
    bar.close()
    return agent


def rover_run(env: ScoutRoverParallelEnv, rover: str, planner: str, goals: np.ndarray,
              time_limit_s: float, progress: bool = True) -> tuple[RunResult, PlannedRover]:
    """Plan on the estimated maps and drive the rover in the env until done or out of time."""
    core = env.core
    i = core.rover_names.index(rover)
    model = core.rover_models[i]
    agent = PlannedRover(planner, goals, model.nominal_speed_mps,
                         max_step_m=model.nominal_speed_mps * core.cfg.limits.dt_s)
    obs = {a: core.observe(a) for a in env.agents}
    t0 = core.t_s
    steps = int(math.ceil(time_limit_s / core.cfg.limits.dt_s))
    bar = tqdm(total=steps, desc=f"rover ({planner})", unit="step", disable=not progress,
               leave=False)
    infos: dict = {}
    for _ in range(steps):
        if rover not in env.agents:
            break
        acts = _zero_actions(env)
        acts[rover] = agent.act(obs[rover], core.estimated_maps(rover))
        obs, _, _, _, infos = env.step(acts)
        agent.notify_goal_reached(infos[rover]["goals_reached"])
        bar.update(1)
        if agent.finished and rover in env.agents:
            break  # the plan ended short of the goals (a planner stall): the rover waits
    bar.close()
    r = core.rover_state(rover)
    speeds = r.log.table(after_s=t0)["speed_mps"]
    elapsed = (r.goal_times_s[-1] - t0) if (r.done and not r.stuck) else (core.t_s - t0)
    plan = agent.plans[0]
    return RunResult(
        planner=planner, rover=model.name, goals_reached=r.goals_reached,
        goals_total=len(r.goals_xy), stuck=r.stuck, time_s=float(elapsed),
        path_length_m=float(r.path_length_m), max_slip=float(r.max_slip),
        mean_speed_mps=float(speeds.mean()) if len(speeds) else 0.0,
        planning_time_s=float(plan.planning_time_s), plan_stalled=bool(plan.stalled),
    ), agent


class NoTargetError(RuntimeError):
    """No science target could be chosen on ground the rover may enter."""


def scouted_episode(config: EnvConfig | str | dict | None, seed: int, progress: bool = True
                    ) -> tuple[ScoutRoverParallelEnv, str, np.ndarray, float]:
    """Steps 1-2 of the mission: reset, scout, choose the targets and give them to the rover.

    Args:
        config: an EnvConfig, a YAML path or a dict.
        seed: episode seed (field texture, sensor noise).
        progress: show the scouting progress bar.

    Returns:
        ``(env, rover, targets_xy (k, 2) [m], time_limit_s)``: the scouted env (copy it
        before each rover run), the mission rover's agent name, its goals in visiting order
        and the simulated time left in the episode [s].

    Raises:
        ValueError: the config has no scout or no rover.
        NoTargetError: no science target on ground the rover may enter.
    """
    env = ScoutRoverParallelEnv(config=config)
    core = env.core
    cfg = core.cfg
    if not core.scout_names or not core.rover_names:
        raise ValueError("a mission needs at least one scout and one rover in the config")
    env.reset(seed=seed)
    scout_phase(env, progress=progress)
    rover = core.rover_names[cfg.mission.rover_index]
    targets = choose_targets(env, rover)
    if len(targets) == 0:
        raise NoTargetError("no science target could be chosen on ground the rover may enter")
    core.set_goals(rover, targets)
    return env, rover, targets, (cfg.limits.max_cycles - core.cycle) * cfg.limits.dt_s


def format_table(results: list[RunResult]) -> str:
    """The results as an aligned text table."""
    head = ["planner", "rover", "goals", "stuck", "time_s", "path_m", "max_slip",
            "mean_v_mps", "plan_ms"]
    rows = [[r.planner, r.rover, f"{r.goals_reached}/{r.goals_total}",
             "yes" if r.stuck else "no", f"{r.time_s:.1f}", f"{r.path_length_m:.2f}",
             f"{r.max_slip:.2f}", f"{r.mean_speed_mps:.2f}", f"{1e3 * r.planning_time_s:.0f}"]
            for r in results]
    widths = [max(len(h), *(len(row[c]) for row in rows)) for c, h in enumerate(head)]
    line = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths]), *map(line, rows)])


def run_mission(config: EnvConfig | str | dict | None = None, seed: int = 0,
                out_dir: str | Path | None = "out/mission", progress: bool = True,
                figures: bool = True) -> dict:
    """Run the whole mission; see the module docstring.

    Args:
        config: an EnvConfig, a YAML path or a dict (default: White Sands defaults).
        seed: episode seed (field texture, sensor noise).
        out_dir: output folder (results.json, figures, measurement log); None writes nothing.
        progress: show progress bars.
        figures: write the PNG figures.

    Returns:
        ``{"results": [RunResult...], "targets_xy": (k, 2), "seed", "env": scouted snapshot,
        "runs": {planner: env after the run}, "agents": {planner: PlannedRover}}``.
    """
    t_start = time.perf_counter()
    snapshot, rover, targets, time_limit = scouted_episode(config, seed, progress=progress)
    results, runs, agents = [], {}, {}
    for planner in snapshot.core.cfg.mission.planners:
        run_env = copy.deepcopy(snapshot)
        res, agent = rover_run(run_env, rover, planner, targets, time_limit, progress=progress)
        results.append(res)
        runs[planner] = run_env
        agents[planner] = agent
    out = {"results": results, "targets_xy": targets, "seed": seed, "env": snapshot, "runs": runs,
           "agents": agents, "wall_time_s": time.perf_counter() - t_start}
    if out_dir is not None:
        write_outputs(out, Path(out_dir), figures=figures)
    return out


def write_outputs(out: dict, out_dir: Path, figures: bool = True) -> None:
    """results.json, the scout measurement log and (optionally) the figures."""
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "results.json",
                      json.dumps([asdict(r) for r in out["results"]], indent=2) + "\n")
    steps = out["env"].core.footstep_log().table()
    write_scout_log(out_dir / "measurements.csv", np.column_stack([steps["x_m"], steps["y_m"]]),
                    steps["alpha_ncm3"] * 100.0 * SPIRIT_TOE.area_cm2, r2=steps["r2"],
                    unix_time_s=steps["t_s"])
    if figures:
        from lsrc_env.mission_plots import save_mission_figures

        save_mission_figures(out, out_dir)


def register(sub) -> None:
    """Add ``lsrc mission`` to the CLI."""
    p = sub.add_parser("mission", help="the main job: scout -> map -> risk -> plan -> rover")
    p.add_argument("--config", default="configs/white_sands.yaml",
                   help="scenario config (YAML), default configs/white_sands.yaml")
    p.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    p.add_argument("--out", default="out/mission", help="output folder (default out/mission)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=_cmd_mission)


def _cmd_mission(args) -> int:
    out = run_mission(args.config, seed=args.seed, out_dir=args.out,
                      figures=not args.no_figures)
    print(format_table(out["results"]))
    print(f"targets (m): {np.round(out['targets_xy'], 2).tolist()}")
    figs = "" if args.no_figures else ", maps.png, risk.png, paths.png, speed.png"
    print(f"wrote {args.out}/: results.json, measurements.csv{figs} "
          f"({out['wall_time_s']:.1f} s)")
    return 0

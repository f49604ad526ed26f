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

``lsrc mission [--config white_sands] [--seed S] [--out DIR] [--snapshots]`` runs it. The
mission's own settings (scouting region and lanes, the planners compared, the mission rover) are the
``mission:`` section of a config file (:class:`MissionConfig`), not part of the environment's
config.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, field_validator
from scipy import ndimage
from tqdm.auto import tqdm

from lsrc_env.baselines.boustrophedon import BoustrophedonScout, boustrophedon_scout
from lsrc_env.baselines.planned_rover import PlannedRover
from lsrc_env.config import (
    ConfigError,
    EnvConfig,
    PlannerName,
    Pos,
    StrictModel,
    config_from_dict,
    find_config,
    load_sections,
    validate,
)
from lsrc_env.errors import check_memory, format_extent
from lsrc_env.fileio import atomic_write_text, check_distinct, staged_outputs
from lsrc_env.planning.coverage import DEFAULT_LANE_SPACING_M, inset_region
from lsrc_env.science import select_targets
from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv
from lsrc_env.sensing.estimator import slope_from_alpha
from lsrc_env.sensing.footstep import SPIRIT_TOE
from lsrc_env.sensing.logs import write_scout_log


class MissionConfig(StrictModel):
    """The mission runner's settings (the ``mission:`` section of a config file).

    Attributes:
        scout_region: [xmin, xmax, ymin, ymax] to scout [m]; None: the field inset by 0.25 m.
        lane_spacing_m: boustrophedon lane spacing [m].
        planners: registered planner names, run in this order from the same scouted state.
        rover_index: which configured rover the mission drives.
    """

    scout_region: Annotated[list[float], Field(min_length=4, max_length=4)] | None = None
    lane_spacing_m: Pos = DEFAULT_LANE_SPACING_M
    planners: Annotated[list[PlannerName], Field(min_length=1)] = ["naive", "potential_field"]
    rover_index: Annotated[int, Field(ge=0)] = 0

    @field_validator("scout_region")
    @classmethod
    def _ordered(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and not (v[0] < v[1] and v[2] < v[3]):
            raise ValueError("must be [xmin, xmax, ymin, ymax] with xmin < xmax and ymin < ymax")
        return v

    def check_against(self, env: EnvConfig, extent: tuple[float, float, float, float] | None
                      = None) -> None:
        """Raise ValueError if the settings do not fit ``env`` (its rovers; the field
        ``extent`` [m] if known: the scouting region must lie on the field, and its lanes
        must fit in the memory limit)."""
        if not env.scouts or not env.rovers:
            raise ValueError("a mission needs at least one scout and one rover in the config")
        if self.rover_index >= len(env.rovers):
            raise ValueError(f"mission.rover_index {self.rover_index} names no rover (the "
                             f"config has {len(env.rovers)}: 0..{len(env.rovers) - 1})")
        if extent is None:
            return
        field = format_extent(extent)
        if self.scout_region is not None:
            xmin, xmax, ymin, ymax = self.scout_region
            # The extent comes from cell arithmetic (10.000000000000002): a micrometre of slack.
            tol = 1e-6
            if (xmin < extent[0] - tol or xmax > extent[1] + tol or ymin < extent[2] - tol
                    or ymax > extent[3] + tol):
                raise ValueError(f"mission.scout_region {format_extent(self.scout_region)} "
                                 f"must lie on the field {field} (the scout measures only "
                                 "there)")
        region = inset_region(extent, self.scout_region)
        lanes = (region[1] - region[0]) / self.lane_spacing_m + 1
        check_memory(lanes * _LANE_BYTES, f"a boustrophedon of {lanes:.3g} lanes over "
                     f"{region[1] - region[0]:g} m", "use a larger mission.lane_spacing_m")


#: Memory of one boustrophedon lane while its waypoints are built [bytes] (two Python
#: tuples of floats, then two rows of an array).
_LANE_BYTES = 256




def mission_config_from_dict(data: dict | None, source: str = "<dict>") -> MissionConfig:
    """Validate a ``mission:`` section (raises ConfigError naming each bad key)."""
    return validate(MissionConfig, data, f"{source} (mission)")


def load_mission(config: EnvConfig | str | os.PathLike | dict | None,
                 mission: MissionConfig | dict | None = None
                 ) -> tuple[EnvConfig, MissionConfig]:
    """The environment and mission configs of a mission.

    Args:
        config: a YAML path or shipped config name (its ``mission:`` section is read too), an
            EnvConfig, a dict of env sections (a ``mission`` key in it is the mission
            section), or None (the defaults: White Sands).
        mission: mission settings that replace the file's section.
    """
    section: Any = None
    source = "<dict>"
    if config is None:
        env = config_from_dict({})
    elif isinstance(config, EnvConfig):
        env = config
    elif isinstance(config, dict):
        data = dict(config)
        section = data.pop("mission", None)
        env = config_from_dict(data)
    else:
        data, apps, source = load_sections(config)
        env = config_from_dict(data, source=source)
        section = apps.get("mission")
    if isinstance(mission, MissionConfig):
        cfg = mission
    elif mission is not None:
        cfg = mission_config_from_dict(mission)
    else:
        cfg = mission_config_from_dict(section, source=source if section is not None
                                       else "<dict>")
    try:
        cfg.check_against(env)
    except ValueError as err:
        raise ConfigError(f"invalid configuration {source}: {err}") from None
    return env, cfg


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
    start = core.rover_state(rover).pos_m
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


def scout_phase(env: ScoutRoverParallelEnv, mission: MissionConfig,
                progress: bool = True) -> BoustrophedonScout:
    """Walk the boustrophedon until its lanes or the scout's budget are done."""
    core = env.core
    scout_name = core.scout_names[0]
    agent = boustrophedon_scout(core, scout_name, mission.lane_spacing_m, mission.scout_region)
    total = int(math.ceil(agent.length_m / agent.max_step_m)) + 50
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


class MissionError(ValueError):
    """A mission that cannot be run as configured (the message says why and what to change)."""


class NoTargetError(MissionError):
    """No science target could be chosen on ground the rover may enter."""


def rover_run(env: ScoutRoverParallelEnv, rover: str, planner: str, goals: np.ndarray,
              time_limit_s: float, progress: bool = True) -> tuple[RunResult, PlannedRover]:
    """Plan on the estimated maps and drive the rover in the env until done or out of time.

    Raises:
        MissionError: the rover is not active in ``env`` (immobilised, done, or the episode
            is over), or ``time_limit_s`` leaves it no step.
        ValueError: ``goals`` is not a finite (k >= 1, 2) array, ``time_limit_s`` is not a
            finite number > 0, an unknown rover or planner.
    """
    core = env.core
    if rover not in core.rover_names:
        raise ValueError(f"unknown rover {rover!r}; rovers are {core.rover_names}")
    goals = np.asarray(goals, dtype=float)
    if goals.ndim != 2 or goals.shape[1] != 2 or len(goals) == 0 or not np.all(
            np.isfinite(goals)):
        raise ValueError(f"goals must be a finite (k >= 1, 2) array of positions [m], got "
                         f"shape {goals.shape}" + ("" if goals.ndim != 2 or not goals.size
                                                   else " with NaN or inf"))
    if isinstance(time_limit_s, bool) or not (isinstance(time_limit_s, int | float | np.number)
                                              and math.isfinite(time_limit_s)
                                              and time_limit_s > 0):
        raise ValueError(f"time_limit_s must be a finite number of seconds > 0, got "
                         f"{time_limit_s!r}")
    steps = int(math.ceil(time_limit_s / core.cfg.limits.dt_s))
    if rover not in env.agents:
        raise MissionError(f"{rover} is not active (immobilised, at its goals, or the episode "
                           f"ended at cycle {core.cycle} of limits.max_cycles = "
                           f"{core.cfg.limits.max_cycles}): nothing to run")
    i = core.rover_names.index(rover)
    model = core.rover_models[i]
    agent = PlannedRover(planner, goals, model.nominal_speed_mps,
                         max_step_m=model.nominal_speed_mps * core.cfg.limits.dt_s)
    obs = {a: core.observe(a) for a in env.agents}
    t0 = core.t_s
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


def scouted_episode(config: EnvConfig | str | dict | None, seed: int, progress: bool = True,
                    mission: MissionConfig | dict | None = None
                    ) -> tuple[ScoutRoverParallelEnv, str, np.ndarray, float]:
    """Steps 1-2 of the mission: reset, scout, choose the targets and give them to the rover.

    Args:
        config: an EnvConfig, a YAML path or shipped config name, or a dict
            (:func:`load_mission`).
        seed: episode seed (field texture, sensor noise).
        progress: show the scouting progress bar.
        mission: the mission settings (default: the file's ``mission:`` section).

    Returns:
        ``(env, rover, targets_xy (k, 2) [m], time_limit_s)``: the scouted env (copy it
        before each rover run), the mission rover's agent name, its goals in visiting order
        and the simulated time left in the episode [s].

    Raises:
        ValueError: the config has no scout or no rover, or the mission settings do not fit
            the field.
        NoTargetError: no science target on ground the rover may enter.
        MissionError: scouting used the whole episode (no time left for the rover).
    """
    env_cfg, mission = load_mission(config, mission)
    env = ScoutRoverParallelEnv(config=env_cfg)
    core = env.core
    cfg = core.cfg
    env.reset(seed=seed)
    mission.check_against(cfg, core.extent)
    scout_phase(env, mission, progress=progress)
    rover = core.rover_names[mission.rover_index]
    left_s = (cfg.limits.max_cycles - core.cycle) * cfg.limits.dt_s
    if left_s <= 0 or rover not in env.agents:
        raise MissionError(f"scouting used the whole episode ({core.cycle} of "
                           f"limits.max_cycles = {cfg.limits.max_cycles} cycles): no time left "
                           "for the rover; raise limits.max_cycles or give the scout a "
                           "smaller budget or scout_region")
    targets = choose_targets(env, rover)
    if len(targets) == 0:
        raise NoTargetError(f"no science target could be chosen on ground the rover may "
                            f"enter (measured, {cfg.science.clearance_m:g} m from any "
                            f"obstacle) after {core.mapper.n_measurements} footsteps; give "
                            "the scout a larger budget_m, or set science.targets_xy")
    core.set_goals(rover, targets)
    return env, rover, targets, left_s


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
                figures: bool = True, mission: MissionConfig | dict | None = None,
                snapshots: bool = False) -> dict:
    """Run the whole mission; see the module docstring.

    Args:
        config: an EnvConfig, a YAML path or shipped config name, or a dict (default: the
            White Sands defaults); a file's ``mission:`` section gives the mission settings.
        mission: mission settings replacing the file's section.
        seed: episode seed (field texture, sensor noise).
        out_dir: output folder (results.json, figures, measurement log); None writes nothing.
        progress: show progress bars.
        figures: write the PNG figures.
        snapshots: also write ``snapshots.png``: the strength mean, its std and the fitness
            map after 25, 50, 75 and 100 % of the scout's footsteps (the paper's Fig. 3).

    Returns:
        ``{"results": [RunResult...], "targets_xy": (k, 2), "seed", "env": scouted snapshot,
        "rover": the mission rover's name, "mission": MissionConfig, "runs": {planner: env
        after the run}, "agents": {planner: PlannedRover}}``.
    """
    t_start = time.perf_counter()
    env_cfg, mission = load_mission(config, mission)
    snapshot, rover, targets, time_limit = scouted_episode(env_cfg, seed, progress=progress,
                                                           mission=mission)
    results, runs, agents = [], {}, {}
    for planner in mission.planners:
        run_env = copy.deepcopy(snapshot)
        res, agent = rover_run(run_env, rover, planner, targets, time_limit, progress=progress)
        results.append(res)
        runs[planner] = run_env
        agents[planner] = agent
    out = {"results": results, "targets_xy": targets, "seed": seed, "env": snapshot,
           "rover": rover, "mission": mission, "runs": runs, "agents": agents,
           "wall_time_s": time.perf_counter() - t_start}
    if out_dir is not None:
        inputs = (find_config(config),) if isinstance(config, str | os.PathLike) else ()
        write_outputs(out, Path(out_dir), figures=figures, inputs=inputs, snapshots=snapshots)
    return out


def results_record(out: dict) -> dict:
    """What ``results.json`` holds: enough to rerun and to compare runs. The seed, the
    resolved environment and mission configs, the mission rover, the targets in visiting
    order [m], and one object per planner run (:class:`RunResult`)."""
    import lsrc_env

    core = out["env"].core
    return {"lsrc_env_version": lsrc_env.__version__, "seed": int(out["seed"]),
            "rover": out["rover"], "targets_xy": np.asarray(out["targets_xy"]).tolist(),
            "config": core.cfg.model_dump(mode="json"),
            "mission": out["mission"].model_dump(mode="json"),
            "runs": [asdict(r) for r in out["results"]]}


def write_outputs(out: dict, out_dir: Path, figures: bool = True,
                  inputs: tuple[str | os.PathLike, ...] = (), snapshots: bool = False) -> None:
    """results.json, the scout measurement log and (optionally) the figures and
    ``snapshots.png`` (:func:`~lsrc_env.mission_plots.save_mission_snapshots`), all together or
    none: they are made in a work folder inside ``out_dir`` and renamed into place only when
    every one is complete (an existing earlier result stays as it was on a failure).

    Raises:
        ValueError: an output would overwrite one of ``inputs`` (the config file).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=".mission.") as work_dir:
        work = Path(work_dir)
        atomic_write_text(work / "results.json",
                          json.dumps(results_record(out), indent=2) + "\n")
        steps = out["env"].core.footstep_log().table()
        write_scout_log(work / "measurements.csv",
                        np.column_stack([steps["x_m"], steps["y_m"]]),
                        slope_from_alpha(steps["alpha_ncm3"], SPIRIT_TOE.area_cm2),
                        r2=steps["r2"], unix_time_s=steps["t_s"])
        names = ["results.json", "measurements.csv"]
        if figures:
            from lsrc_env.mission_plots import save_mission_figures

            names += [p.name for p in save_mission_figures(out, work)]
        if snapshots:
            from lsrc_env.mission_plots import save_mission_snapshots

            names.append(save_mission_snapshots(out, work).name)
        dests = [out_dir / name for name in names]
        check_distinct(dests, inputs)
        with staged_outputs(*dests) as staged:
            for name, tmp in zip(names, staged):
                os.replace(work / name, tmp)

"""The scout-rover world: one regolith field, scouts that measure it, rovers that cross it.

:class:`ScoutRoverCore` wires the environment's parts together and runs reset and step in
pipeline order; the views (:mod:`lsrc_env.views`) wrap it. The parts, each injectable with a
default (Jumanji style):

- ``generator`` (:mod:`~lsrc_env.env.generator`): the true field, starts and goals (the
  configured scenario's);
- ``scout_dynamics`` (:mod:`~lsrc_env.env.dynamics`): the scouts' walk and footstep sensing;
- ``rover_dynamics``: the rovers' ground truth (a
  :class:`~lsrc_env.env.dynamics.RoverDynamics`), driven with the shared bookkeeping of
  :class:`~lsrc_env.env.dynamics.RoverDrive`;
- the team's belief (:mod:`~lsrc_env.env.belief`): the kriging maps and the layers derived
  from them (never the truth);
- ``observer`` (:mod:`~lsrc_env.env.observer`): observations, state and their named layouts;
- ``reward`` (:mod:`~lsrc_env.env.reward`): the registered reward terms.

The episode's mutable state is one :class:`~lsrc_env.env.types.EpisodeState`
(:attr:`ScoutRoverCore.episode`, public and typed: read it, never write it).

One step of length ``dt_s`` (:meth:`ScoutRoverCore.step`):

1. actions are validated (shape (2,), finite) and clipped to the unit disc;
2. scouts walk their command (footsteps noted on the way); each moving rover names its
   contact points;
3. the TRUE ground is read at every footstep and contact point at once (:meth:`read_ground`);
4. every footstep is measured there (a simulated press and fit) and mapped (one exact
   incremental GP update), and the map layers are refreshed;
5. rovers move as the truth model lets them on the ground under their contacts; goals and
   immobilisation are checked;
6. the reward terms, terminations and infos.

Randomness: one ``numpy.random.SeedSequence`` per ``reset(seed=...)``, spawned into child
generators for the field and the spawns/goals and the key of the counter-based footstep
noise (:func:`~lsrc_env.env.generator.episode_streams`), so episodes are reproducible to the
bit.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from lsrc_env.config import EnvConfig, resolve_config
from lsrc_env.env.actions import check_action, check_actions
from lsrc_env.env.belief import EstimatedMaps, TeamBelief
from lsrc_env.env.dynamics import (
    Footsteps,
    RiskModelTruth,
    RoverDrive,
    RoverDynamics,
    ScoutDynamics,
    clamp_xy,
    goal_distance,
)
from lsrc_env.env.generator import FieldGenerator, ScenarioGenerator, episode_streams
from lsrc_env.env.ground import GroundStack
from lsrc_env.env.observer import ObservationLayout, Observer
from lsrc_env.env.reward import Reward, StepOutcome
from lsrc_env.env.types import (
    EpisodeContext,
    EpisodeState,
    FootstepLog,
    RoverState,
    ScoutState,
)
from lsrc_env.geometry import points_xy
from lsrc_env.mapping.batched_maps import BatchedStrengthMapper
from lsrc_env.mapping.maps import MapGrid, StrengthMapper
from lsrc_env.robots import get_robot
from lsrc_env.science import ScienceWeights
from lsrc_env.sensing.footstep import GAITS

__all__ = ["EstimatedMaps", "ScoutRoverCore", "StepPlan", "resolve_config"]


@dataclass
class StepPlan:
    """A step between :meth:`ScoutRoverCore.begin_step` and :meth:`ScoutRoverCore.end_step`.

    Attributes:
        live: agents alive before the step. acts: their validated actions (2,).
        off_field: per scout whose command points out of the field, True.
        steps: the footsteps walked. movers: indices of the rovers that move.
        contacts: per mover, how many contact points it reads.
        points_xy: (F + C, 2) the F footsteps, then the C contact points of the movers:
            where the TRUE ground must be read.
    """

    live: list
    acts: dict
    off_field: dict
    steps: Footsteps
    movers: list
    contacts: list
    points_xy: np.ndarray


class ScoutRoverCore:
    """Episode state and step logic shared by the PettingZoo and Gymnasium views.

    The core is built in the seed-0 episode, so that spaces, ``observe``, ``state`` and
    rendering work before the first ``reset``; the first ``reset()`` without a seed still
    draws fresh OS entropy.

    Args:
        config: an :class:`~lsrc_env.config.EnvConfig`, a dict, a YAML path or name, or
            None (defaults).
        overrides: nested dict applied on top of ``config`` (re-validated).
        field_generator: callable ``rng -> RegolithField`` drawing the true field of each
            episode; None uses the configured scenario (ignored when ``generator`` is given).
        simulate_rovers: False keeps the configured rovers *virtual*: their starts, goals
            and risk maps exist (routes weight the scout reward, the worst-rover risk is a
            scout channel) but they are not agents and never move.
        generator: the episode generator (default :class:`ScenarioGenerator`).
        rover_dynamics: the rovers' ground truth (default: ``truth.model`` of the config:
            the robots' truth vehicles, :class:`~lsrc_env.env.truth.TerramechanicsTruth`, or
            their own risk models, :class:`RiskModelTruth`).
        observer: the observation builder (default :class:`Observer`).
        reward: the reward terms (default :class:`Reward`).

    Attributes:
        mapper_factory: None (each episode builds its own mapper from ``map``), or
            ``(grid, prior_mean, capacity) -> mapper`` called by every :meth:`reset` (a batch
            of episodes hands each core the mapper of its field of shared maps,
            :mod:`lsrc_env.views.team_batch`).
    """

    mapper_factory = None

    def __init__(self, config: EnvConfig | dict | str | None = None,
                 overrides: dict | None = None, field_generator: FieldGenerator | None = None,
                 simulate_rovers: bool = True, generator: Any = None,
                 rover_dynamics: RoverDynamics | None = None, observer: Observer | None = None,
                 reward: Reward | None = None) -> None:
        self.cfg = cfg = resolve_config(config, overrides)
        self.simulate_rovers = bool(simulate_rovers)
        self.scout_names = [f"scout_{i}" for i in range(len(cfg.scouts))]
        self.rover_names = ([f"rover_{i}" for i in range(len(cfg.rovers))]
                            if self.simulate_rovers else [])
        self.agent_names = self.scout_names + self.rover_names
        if not self.agent_names:
            raise ValueError("simulate_rovers=False needs at least one scout in the config")
        self.gaits = [GAITS[s.gait] for s in cfg.scouts]
        robots = [get_robot(r.type) for r in cfg.rovers]
        self.rover_models = [b.risk_model(r.payload_kg) for b, r in zip(robots, cfg.rovers)]
        # Rovers of one type and payload share α*, hence P(stuck): computed once per value.
        self._critical_alpha, alpha_index = np.unique(
            [m.critical_alpha_ncm3 for m in self.rover_models], return_inverse=True)
        self._rover_alpha_index = alpha_index.tolist()  # ints: keys of the window cache
        self._v_max = [m.nominal_speed_mps for m in self.rover_models]
        # agent -> (is_scout, index): list.index() on every observe/info call adds up.
        self._index = {**{a: (True, i) for i, a in enumerate(self.scout_names)},
                       **{a: (False, i) for i, a in enumerate(self.rover_names)}}
        self.window = cfg.observation.window_cells
        firm = 2.0 * max([m.critical_alpha_ncm3 for m in self.rover_models], default=0.0)
        self.generator = generator or ScenarioGenerator(cfg, field_generator, firm)
        self.scout_dynamics = ScoutDynamics(self.gaits, [s.position_noise for s in cfg.scouts])
        if rover_dynamics is None:
            if cfg.truth.model == "terramechanics":
                from lsrc_env.env.truth import TerramechanicsTruth

                rover_dynamics = TerramechanicsTruth(
                    [b.truth_vehicle(r.payload_kg, cfg.truth.soil)
                     for b, r in zip(robots, cfg.rovers)])
            else:
                rover_dynamics = RiskModelTruth(self.rover_models)
        self.rover_dynamics = rover_dynamics
        lim = cfg.limits
        self._drive = RoverDrive(rover_dynamics, self._v_max, cfg.science.goal_tolerance_m,
                                 lim.stuck_min_progress_m)
        obs = cfg.observation
        self.observer = observer or Observer(
            self.window, [g.speed_mps for g in self.gaits], self._v_max, self._rover_alpha_index,
            obs.layout, route_aware=obs.route_aware, route_corridor_m=obs.route_corridor_m,
            route_unmapped_std=obs.route_unmapped_std, rover_guide=obs.rover_guide,
            guide_lookahead_m=obs.guide_lookahead_m, guide_replan_s=obs.guide_replan_s,
            rover_approach_m=obs.rover_approach_m)
        self.reward = reward or Reward(cfg.rewards, cfg.map.signal_var)
        s = cfg.science
        self._science_weights = ScienceWeights(discrepancy=s.w_discrepancy,
                                               fitness=s.w_fitness, information=s.w_information)
        self._ground = GroundStack(1)  # the episode's field, read in one call per step
        self._master: np.random.Generator | None = None
        self.reset(seed=0)
        self._master = None

    def __repr__(self) -> str:
        return (f"ScoutRoverCore(agents={self.agent_names}, generator={self.generator!r}, "
                f"rover_dynamics={type(self.rover_dynamics).__name__}, "
                f"observer={type(self.observer).__name__}, reward={type(self.reward).__name__})")

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the field [m]: the testbed's boundary, known to the
        team (not the truth about its ground)."""
        return self._extent

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None) -> None:
        """Start an episode; the same ``seed`` gives the same episode for the same actions.

        ``seed=None`` continues the generator of the last seeded reset (fresh OS entropy on
        the first), so a seeded sequence of episodes repeats as a whole.
        """
        if seed is not None or self._master is None:
            self._master = np.random.default_rng(seed)
        field_rng, sensor_key, spawn_rng = episode_streams(self._master)
        start = self.generator(field_rng, spawn_rng)
        field, cfg, m = start.field, self.cfg, self.cfg.map
        grid = MapGrid.from_extent(*field.extent, m.resolution_m)
        # The state's size follows the map grid of the first episode (its space is fixed).
        self._state_grid_shape = getattr(self, "_state_grid_shape", grid.shape)
        self._ground.load(0, field)
        self._extent = field.extent
        prior_mean = field.prior_mean_ncm3 if m.prior_mean == "scenario" else m.prior_mean
        if self.mapper_factory is not None:
            mapper = self.mapper_factory(grid, prior_mean, self.map_capacity())
        elif m.gp == "batched":
            # The batched engine's arithmetic; room for every scout's footsteps.
            mapper = BatchedStrengthMapper(grid, m.length_scale_m, m.signal_var, m.noise_var,
                                           prior_mean, m.noise_from_r2, self.map_capacity())
        else:
            mapper = StrengthMapper(grid, length_scale_m=m.length_scale_m,
                                    signal_var=m.signal_var, noise_var=m.noise_var,
                                    prior_mean=prior_mean, noise_from_r2=m.noise_from_r2,
                                    method=m.method)
        scouts = [ScoutState(pos_m=p, budget_m=s.budget_m,
                             step_length_m=self.gaits[i].step_length_m)
                  for i, (p, s) in enumerate(zip(start.scout_starts, cfg.scouts))]
        goals = start.goals_xy
        self._targets_xy = goals.copy()
        history_steps = max(1, round(cfg.limits.stuck_window_s / cfg.limits.dt_s))
        rovers = ([RoverState(pos_m=p, goals_xy=goals.copy(),
                              history=deque(maxlen=history_steps))
                   for p in start.rover_starts] if self.simulate_rovers else [])
        slope = field.slope_at(grid.xy).reshape(grid.shape)
        self.episode = st = EpisodeState(
            field=field, grid=grid, mapper=mapper, scouts=scouts, rovers=rovers,
            routes_xy=[np.vstack([p, goals]) for p in start.rover_starts],
            sensor_key=sensor_key, slope_deg=slope,
            footsteps=FootstepLog(), plans_xy=[None] * len(start.rover_starts))
        for s in scouts:
            s.log.append(0.0, *s.pos_m.tolist(), 0.0, 0)
        for r in rovers:
            r.log.append(0.0, *r.pos_m.tolist(), 0.0, 0.0, math.nan, math.nan)
        self.belief = TeamBelief(grid, mapper, self.window, m.signal_var, self._critical_alpha,
                                 self.rover_models, cfg.risk.threshold,
                                 slope > cfg.risk.max_slope_deg, self._science_weights,
                                 clearance_m=cfg.risk.clearance_m)
        self.observer.reset(st)
        self.reward.set_routes(st)
        self.rover_dynamics.reset(st)
        self.belief.refresh()
        for r in rovers:
            r.prev_goal_dist_m = goal_distance(r)
        self._last_terms: dict[str, dict[str, float]] = {
            a: dict.fromkeys(self.reward.term_names("scout" if a in self.scout_names
                                                    else "rover"), 0.0)
            for a in self.agent_names}
        if cfg.science.goal_assignment == "allocated" and rovers:
            self.allocate_goals()

    def map_capacity(self) -> int:
        """The most footsteps an episode can map: every scout's budget over its step length,
        plus two each (>= 1)."""
        return max(sum(int(s.budget_m / g.step_length_m) + 2
                       for s, g in zip(self.cfg.scouts, self.gaits)), 1)

    # ------------------------------------------------------------------ the task
    @property
    def targets_xy(self) -> np.ndarray:
        """The episode's science targets (k, 2) [m] as drawn at reset (every rover's goals
        with ``science.goal_assignment: every``; :meth:`set_goals` does not change them)."""
        return self._targets_xy.copy()

    def set_goals(self, rover: str, goals_xy) -> None:
        """Assign a rover new science goals (visited in order), e.g. from the science map.

        Raises:
            KeyError: unknown rover. ValueError: not a finite (k >= 1, 2) array.
        """
        i = self._rover(rover)
        goals = points_xy(goals_xy, "goals_xy", min_points=1)
        r = self.episode.rovers[i]
        r.goals_xy = goals.copy()
        r.goal_idx = 0
        r.goal_times_s.clear()
        self.episode.routes_xy[i] = np.vstack([r.pos_m, goals])
        self.reward.set_routes(self.episode)
        self.episode.plans_xy[i] = None  # a plan to the old goals is void
        r.prev_goal_dist_m = goal_distance(r)

    def allocate_goals(self, w_risk: float | None = None) -> dict[str, np.ndarray]:
        """Split the episode's targets among the rovers on their estimated maps as they are
        now and give each rover its share (:meth:`set_goals`): sequential rounds of a
        minimum-cost assignment of risk-weighted path costs, every rover given at least one
        target (:func:`~lsrc_env.planning.targets.split_goals`); what reset does with
        ``science.goal_assignment: allocated``. ``w_risk``: the weight of P(stuck) per
        metre (None: ``science.allocation_w_risk``). Returns ``{rover: (k, 2) goals [m]}``.

        Raises:
            ValueError: the env has no simulated rovers.
        """
        from lsrc_env.planning.base import planning_maps
        from lsrc_env.planning.targets import split_goals

        names = self.rover_names
        if not names:
            raise ValueError("allocate_goals needs simulated rovers; this env has none")
        w = self.cfg.science.allocation_w_risk if w_risk is None else w_risk
        targets = self.targets_xy
        maps = [planning_maps(self.estimated_maps(n)) for n in names]
        starts = np.array([r.pos_m for r in self.episode.rovers])
        out = dict(zip(names, split_goals(maps, starts, targets, w)))
        for name, goals in out.items():
            self.set_goals(name, goals)
        return out

    def set_plan(self, rover: str, path_xy) -> None:
        """Tell the team the path ``rover`` is following ((m >= 2, 2) metres), or None to
        clear it; route-aware scouts see it as the rover's route (:mod:`lsrc_env.env.routes`).
        A virtual rover (``simulate_rovers=False``) is named ``rover_<i>`` too.

        Raises:
            KeyError: unknown rover. ValueError: not a finite (m >= 2, 2) array.
        """
        names = [f"rover_{i}" for i in range(len(self.episode.routes_xy))]
        if rover not in names:
            raise KeyError(f"unknown rover {rover!r}; rovers are {names}")
        self.episode.plans_xy[names.index(rover)] = (
            None if path_xy is None else points_xy(path_xy, f"path_xy of {rover}", 2).copy())

    # ------------------------------------------------------------------ what agents know
    def estimated_maps(self, agent: str) -> EstimatedMaps:
        """The estimated maps an agent may use (never the truth)."""
        is_scout, i = self._agent(agent)
        return self.belief.estimated_maps(None if is_scout else i)

    def episode_context(self, agent: str, seed: int | None = None) -> EpisodeContext:
        """What ``agent`` knows as the episode starts (an agent's ``reset(context)``): the
        config, its estimated maps, ``seed``, its step at full command, its observation
        layout and the rovers' routes. Never the truth."""
        is_scout, i = self._agent(agent)
        speed = self.gaits[i].speed_mps if is_scout else self._v_max[i]
        return EpisodeContext(self.cfg, self.estimated_maps(agent), seed,
                              speed * self.cfg.limits.dt_s, self.observation_layout(agent),
                              tuple(r.copy() for r in self.episode.routes_xy))

    def rover_state(self, rover: str) -> RoverState:
        """The :class:`~lsrc_env.env.types.RoverState` of ``rover`` (position, goals, log)."""
        return self.episode.rovers[self._rover(rover)]

    def scout_state(self, scout: str) -> ScoutState:
        """The :class:`~lsrc_env.env.types.ScoutState` of ``scout`` (position, walk, log)."""
        if scout not in self.scout_names:
            raise KeyError(f"unknown scout {scout!r}; scouts are {self.scout_names}")
        return self.episode.scouts[self.scout_names.index(scout)]

    def _rover(self, rover: str) -> int:
        if rover not in self.rover_names:
            raise KeyError(f"unknown rover {rover!r}; rovers are {self.rover_names}")
        return self.rover_names.index(rover)

    def _agent(self, agent: str) -> tuple[bool, int]:
        try:
            return self._index[agent]
        except (KeyError, TypeError):
            raise KeyError(f"unknown agent {agent!r}; agents are {self.agent_names}") from None

    # ------------------------------------------------------------------ observations
    def observation_layout(self, agent: str) -> ObservationLayout:
        """Name, slice and shape of every block of ``agent``'s observation."""
        return self.observer.layout(self._agent(agent)[0])

    def state_layout(self) -> ObservationLayout:
        """Name, slice and shape of every block of :meth:`state`."""
        return self.observer.state_layout(self.agent_names, self.episode.grid.shape)

    def obs_size(self, agent: str) -> int:
        """Length of ``agent``'s observation vector (:meth:`observation_layout`)."""
        return self.observer.obs_size(self._agent(agent)[0])

    def observe(self, agent: str, out: np.ndarray | None = None) -> np.ndarray:
        """``agent``'s observation (float32 in [-1, 1]; :meth:`observation_layout`);
        ``out``: a float32 buffer of :meth:`obs_size` to fill instead of a new array."""
        is_scout, i = self._agent(agent)
        return self.observer.observe(self.episode, self.belief, is_scout, i, out)

    def state(self) -> np.ndarray:
        """Global view for centralised critics (:meth:`state_layout`).

        Raises:
            ValueError: this episode's field (from a ``field_generator``) has another map
                grid than the first episode's, which the state's fixed space was built for.
        """
        shape, first = self.episode.grid.shape, self._state_grid_shape
        if shape != first:
            raise ValueError(f"this episode's map is {shape[1]} x {shape[0]} cells, the state "
                             f"space was built for the first episode's {first[1]} x {first[0]}:"
                             f" a field_generator that changes the field's size has no fixed "
                             f"state (the observations are unaffected)")
        return self.observer.state(self.episode, self.belief)

    def state_size(self) -> int:
        return self.observer.state_size(len(self.agent_names), self._state_grid_shape)

    def agent_info(self, agent: str) -> dict:
        """Diagnostics of ``agent`` and its last step's reward terms (``reward/<term>``).

        Scout: distance walked, footsteps, budget left; rover: goals reached and total,
        stuck, the TRUE slip and speed of its last step, path length, max slip.
        """
        is_scout, i = self._index[agent]
        terms = {f"reward/{k}": v for k, v in self._last_terms[agent].items()}
        if is_scout:
            s = self.episode.scouts[i]
            return {"walked_m": s.walked_m, "footsteps": s.footsteps,
                    "budget_left_m": s.budget_m - s.walked_m, **terms}
        r = self.episode.rovers[i]
        last = r.log.rows[-1]
        return {"goals_reached": r.goals_reached, "goals_total": len(r.goals_xy),
                "stuck": r.stuck, "slip": last[4], "speed_mps": last[3],
                "path_length_m": r.path_length_m, "max_slip": r.max_slip, **terms}

    # ------------------------------------------------------------------ step
    def alive(self, agent: str) -> bool:
        """Whether ``agent`` still acts (scout: budget left; rover: not stuck, goals left)."""
        is_scout, i = self._index[agent]
        st = self.episode
        return not (st.scouts[i].done if is_scout else st.rovers[i].done)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict]:
        """Advance the world by ``dt_s``.

        Args:
            actions: ``{agent: (2,) array in [-1, 1]}`` for every live agent (normalised
                velocity commands; the norm is clipped to 1).

        Returns:
            ``(rewards, terminations, infos)`` dicts over the agents alive before the step.

        Actions for agents that have already finished are ignored (the AEC convention
        passes None for them).

        Raises:
            TypeError: ``actions`` is not a dict, or an action is not numeric.
            ValueError: an action of the wrong shape, a NaN/inf action, an unknown agent, or
                a live agent without an action.
        """
        plan = self.begin_step(actions)
        return self.end_step(plan, self.read_ground(plan.points_xy))

    def begin_step(self, actions: dict[str, Any]) -> StepPlan:
        """First half of :meth:`step`: validate, walk the scouts (their footsteps noted, not
        measured), collect the moving rovers' contact points. :meth:`read_ground` at
        ``plan.points_xy`` and :meth:`end_step` finish it; a batch of episodes
        (:mod:`lsrc_env.views.vector_loop`) reads the ground of all of them at once."""
        live = [a for a in self.agent_names if self.alive(a)]
        acts = check_actions(actions, live, self._index)
        st, dt = self.episode, self.cfg.limits.dt_s
        steps = Footsteps()
        off_field = {}
        for i, name in enumerate(self.scout_names):
            if name in acts:
                off_field[name] = self.scout_dynamics.move(st, i, acts[name], dt, self._extent,
                                                           steps)
        movers = [i for i, name in enumerate(self.rover_names) if name in acts]
        dyn, points = self.rover_dynamics, list(steps.xy)
        contacts = []
        for i in movers:
            c = dyn.contact_points(st.rovers[i], i)
            contacts.append(len(c))
            points += c
        return StepPlan(live, acts, off_field, steps, movers, contacts,
                        np.array(points).reshape(-1, 2))

    def read_ground(self, points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The TRUE field at ``points_xy`` (k, 2): ``(alpha_ncm3, crust_strength_ncm2,
        crust_thickness_cm)``, each (k,)."""
        if not len(points_xy):
            return np.empty(0), np.empty(0), np.empty(0)
        if self._ground.stacked(0):
            values = self._ground.read(points_xy, 0)  # the floats of alpha_at / crust_at
            return values[:, 0], values[:, 1], values[:, 2]
        field = self.episode.field
        return (field.alpha_at(points_xy), *field.crust_at(points_xy))

    def end_step(self, plan: StepPlan, ground: tuple[np.ndarray, np.ndarray, np.ndarray]
                 ) -> tuple[dict, dict, dict]:
        """Second half of :meth:`step` on the ground :meth:`read_ground` returned for
        ``plan.points_xy``: measure, map, move the rovers, rewards; returns what
        :meth:`step` returns."""
        return self.finish_step(plan, self.stage_step(plan, ground))

    def stage_step(self, plan: StepPlan, ground: tuple[np.ndarray, np.ndarray, np.ndarray]
                   ) -> tuple:
        """The first part of :meth:`end_step`: measure the footsteps and hand them to the map
        (staged, with a mapper of shared maps: a batch of episodes maps every field's
        footsteps in one call, then calls :meth:`finish_step`). Returns what
        :meth:`finish_step` takes."""
        st, dt, steps = self.episode, self.cfg.limits.dt_s, plan.steps
        contacts = self.scout_dynamics.measure(st, steps, *ground)
        var_before, before = None, None
        if steps.xy:
            times = [st.t_s + dt] * len(steps.xy)
            if self.belief.incremental:  # kept by the refresh, where the map changed
                self._map(steps, times)
                var_before = self.belief.var_before
            else:
                var_before = self.belief.var.copy()
                before = self._stage_map(steps, times)
        return contacts, var_before, before

    def finish_step(self, plan: StepPlan, staged: tuple) -> tuple[dict, dict, dict]:
        """The rest of :meth:`end_step` after :meth:`stage_step` (and, for shared maps, the
        batch's map update): refresh the layers, move the rovers, rewards."""
        jobs = self.begin_rovers(plan, staged)
        st = self.episode
        return self.end_rovers(plan, staged, jobs,
                               [self._drive.advance(st, job) for job in jobs])

    def begin_rovers(self, plan: StepPlan, staged: tuple) -> list[tuple]:
        """The first part of :meth:`finish_step`: finish the map update, advance the clock,
        and begin every moving rover's step (:meth:`RoverDrive.begin`); returns the rovers'
        jobs (``job[0]`` the rover's index). Their truth physics
        (:meth:`RoverDrive.advance`, or a batch's one call for many fields) and
        :meth:`end_rovers` finish the step."""
        contacts, _, before = staged
        st, dt = self.episode, self.cfg.limits.dt_s
        if before is not None:
            self.belief.finish_footsteps(before, self.cfg.map.fit_every)
        st.t_s += dt
        st.cycle += 1
        jobs, start = [], 0
        for i, n in zip(plan.movers, plan.contacts):
            act = plan.acts[self.rover_names[i]]
            jobs.append(self._drive.begin(st, i, act, dt, self._extent,
                                          tuple(c[start:start + n] for c in contacts)))
            start += n
        return jobs

    @property
    def rover_drive(self) -> RoverDrive:
        """The rovers' step on the truth (:class:`~lsrc_env.env.dynamics.RoverDrive`)."""
        return self._drive

    def end_rovers(self, plan: StepPlan, staged: tuple, jobs: list[tuple], results: list
                   ) -> tuple[dict, dict, dict]:
        """The rest of :meth:`finish_step` once the truth's physics gave ``results`` (one
        per job of :meth:`begin_rovers`): the rovers' moves, layers, rewards; returns what
        :meth:`step` returns."""
        _, var_before, _ = staged
        st, dt = self.episode, self.cfg.limits.dt_s
        n_rovers = len(self.rover_names)
        progress, p_stuck = np.zeros(n_rovers), np.zeros(n_rovers)
        goals, stuck = np.zeros(n_rovers, dtype=int), np.zeros(n_rovers, dtype=bool)
        p = self.window // 2
        for job, result in zip(jobs, results):
            i = job[0]
            progress[i], goals[i], stuck[i] = self._drive.end(st, job, result)
            # P(stuck) under the rover: the centre of the window its observation reads next.
            x, y = st.rovers[i].pos_m.tolist()
            p_stuck[i] = self.belief.risk_window(self._rover_alpha_index[i],
                                                 *self.observer.cells.cell_of(x, y))[p, p]
        scouts = self.scout_names
        rover_acted = np.zeros(n_rovers, dtype=bool)
        rover_acted[plan.movers] = True
        outcome = StepOutcome(
            dt_s=dt, scout_acted=np.array([s in plan.off_field for s in scouts], dtype=bool),
            scout_command=np.array([plan.acts[s].tolist() if s in plan.acts else (0.0, 0.0)
                                    for s in scouts], dtype=float).reshape(-1, 2),
            scout_off_field=np.array([plan.off_field.get(s, False) for s in scouts], bool),
            map_var_before=var_before, map_var_after=self.belief.var,
            map_var_boxes=self.belief.var_changed if var_before is not None else None,
            rover_acted=rover_acted, rover_progress_m=progress, rover_p_stuck=p_stuck,
            rover_goals=goals, rover_immobilised=stuck)
        paid = self.reward(st, outcome)
        rewards = {}
        for names, role, acted in ((scouts, "scout", plan.off_field),
                                   (self.rover_names, "rover", plan.acts)):
            total, parts = paid[role]
            total, parts = total.tolist(), {k: v.tolist() for k, v in parts.items()}
            for i, name in enumerate(names):
                if name in acted:
                    rewards[name] = total[i]
                    self._last_terms[name] = {k: v[i] for k, v in parts.items()}
        live = plan.live
        terminations = {a: not self.alive(a) for a in live}
        infos = {a: self.agent_info(a) for a in live}
        return {a: rewards[a] for a in live}, terminations, infos

    def _map(self, steps: Footsteps, times_s: list[float]) -> None:
        """Map the measured footsteps at the positions the scouts believe."""
        self.belief.finish_footsteps(self._stage_map(steps, times_s), self.cfg.map.fit_every)

    def _stage_map(self, steps: Footsteps, times_s: list[float]) -> int:
        """Hand the measured footsteps to the map at the positions the scouts believe
        (:meth:`TeamBelief.stage_footsteps`); returns the footsteps mapped before."""
        st = self.episode
        return self.belief.stage_footsteps(st, self.scout_dynamics.localise(st, steps),
                                           steps.alpha_ncm3, steps.r2, steps.scout, times_s)

    def check_action(self, agent: str, action: Any) -> np.ndarray:
        """``action`` of ``agent`` as a float (2,) command inside the unit disc
        (:func:`lsrc_env.env.actions.check_action`)."""
        return check_action(agent, action)

    # ------------------------------------------------------------------ scripted survey
    def survey(self, scout: str, waypoints_xy) -> int:
        """Walk ``scout`` along a polyline at its gait speed while every rover waits.

        The scout measures at every footstep as in :meth:`step` and stops early when its
        budget is spent; the maps are updated once at the end (the same exact posterior as
        step by step, without the per-step overhead). The clock advances by the walking
        time; ``cycle`` (env steps) does not. No rewards are paid.

        Args:
            scout: a scout name.
            waypoints_xy: (k, 2) points in metres, visited in order (clamped to the field).

        Returns:
            The number of footsteps measured.

        Raises:
            KeyError: unknown scout. ValueError: waypoints not a finite (k, 2) array.
        """
        s = self.scout_state(scout)
        pts = points_xy(waypoints_xy, "waypoints_xy")
        i = self.scout_names.index(scout)
        st = self.episode
        speed = self.gaits[i].speed_mps
        walked_before = s.walked_m
        steps = Footsteps()
        for p in pts.tolist():
            if s.done:
                break
            self.scout_dynamics.walk(st, i, *clamp_xy(self._extent, *p)[:2], steps)
            s.log.append(st.t_s + (s.walked_m - walked_before) / speed, *s.pos_m.tolist(),
                         s.walked_m, s.footsteps)
        self.scout_dynamics.measure(st, steps, *self.read_ground(
            np.array(steps.xy).reshape(-1, 2)))
        s.vel_mps = np.zeros(2)
        if steps.xy:
            self._map(steps, [st.t_s + (w - walked_before) / speed for w in steps.walked_m])
        st.t_s += (s.walked_m - walked_before) / speed
        return len(steps.xy)

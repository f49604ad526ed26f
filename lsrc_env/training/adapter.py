"""PettingZoo parallel env -> stable-baselines3 ``VecEnv`` for one learning role.

:class:`ScoutRoleVecEnv` runs ``n`` copies of ``scout_rover_v0`` (in this process). In each
copy one agent, the learner (``scout_0``), is driven by the SB3 policy; every other agent is
scripted inside the adapter: rovers wait while the scout maps, then plan on the LIVE
estimated maps and re-plan as the scout refines them
(:class:`~lsrc_env.agents.planned_rover.WaitingRover` around
:class:`~lsrc_env.agents.planned_rover.PlannedRover`); extra scouts walk a boustrophedon. The
learner's reward is its own plus ``w_team`` times the rovers' rewards of the step, so the
scout is paid when the rovers it maps for make progress and avoid getting stuck.

Agent death: a rover that terminates early (immobilised, or all goals reached) leaves
``env.agents`` and is no longer asked for actions; the copy runs on with the scout. When the
learner terminates (budget spent) or is truncated, that copy's ``done`` is True, its info
holds ``terminal_observation`` and ``TimeLimit.truncated``, and the copy is reset at once
(SB3's auto-reset convention); the returned observation is the new episode's first.

With ``rover_agent="drive_after"`` the copy's episode is the one ``lsrc evaluate`` scores:
the rovers stand at their starts while the learner walks, planning on the live maps and
publishing every plan (:class:`StandingRover`; a new plan shows in the learner's observation
at once), and when the learner's episode ends (budget spent, or ``max_learner_steps``) each
rover drives its plan on the final map
(:func:`~lsrc_env.missions.scout_first.rover_run`); the learner's last reward adds
``w_outcome`` × (goals reached / goals − immobilised) summed over the rovers, and its info
holds ``rover_success`` and ``rover_stuck``. That episode end is terminal (the outcome is
paid), never ``TimeLimit.truncated``. With ``w_plan > 0`` the learner is also paid, as the
standing rovers re-plan, potential-based shaping (Ng, Harada & Russell 1999) ``w_plan ×
(γ Φ(s') − Φ(s))`` with Φ = 0 at the end (so the best policy is unchanged): Φ is the outcome
each rover's current plan would have if the truth stranded it at the first point within
``plan_clearance_m`` of truly impassable ground (below the truth's critical strength) —
goals planned before that point / goals − 1 if there is one (:func:`plan_potential`). The
shaping reads the true field (a training reward may; the learner's observation does not).

Episode seeds come from one :mod:`~lsrc_env.training.seeds` split (stream ``i`` for copy
``i``); ``VecEnv.seed(s)`` re-keys the streams to run seed ``s + i``, never a raw seed.

:class:`ScoutRoleBatchVecEnv` is the same VecEnv on one
:class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv` of ``n`` fields (``env.vectorization:
batched``, the default of cooperative training): the fields' ground reads and kriging updates
are one call a step, the scripted agents still decide per field. Its episodes are the copies'
bit for bit with ``maps="per_field"``, and with ``maps="batched"`` those of copies configured
with ``map.gp: batched`` (tested).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from lsrc_env.agents.closed_loop_rover import StandingRover
from lsrc_env.agents.planned_rover import PlannedRover, WaitingRover
from lsrc_env.missions.closed_loop import closed_loop_rover
from lsrc_env.missions.config import ClosedLoopConfig
from lsrc_env.missions.scout_first import boustrophedon_scout, rover_run
from lsrc_env.training.seeds import SlotSeeds, Split

__all__ = ["ROVER_AGENTS", "ScoutRoleBatchVecEnv", "ScoutRoleVecEnv", "StandingRover",
           "TrueHazard", "default_scripted_agent", "plan_potential"]

#: The scripted rovers of cooperative training (``env.cooperative.rover_agent``).
ROVER_AGENTS = ("waiting", "closed_loop", "drive_after")


class TrueHazard:
    """Where the truth strands a rover: the true field's cells below its critical strength,
    grown by ``clearance_m`` (a disc), for :func:`plan_potential`.

    Args:
        core: a reset ScoutRoverCore. rover_index: the rover. clearance_m: the growth [m].
    """

    def __init__(self, core, rover_index: int, clearance_m: float) -> None:
        from lsrc_env.env.belief import clearance_footprint, grow
        from lsrc_env.training.evaluate import true_critical_alpha_ncm3

        f = core.episode.field
        critical = true_critical_alpha_ncm3(core, rover_index)
        self.mask = grow(f.alpha_ncm3 < critical, clearance_footprint(clearance_m,
                                                                       f.resolution_m))
        self.grid = f.grid

    def at(self, xy: np.ndarray) -> np.ndarray:
        """(T,) bool: the nearest true cell of each point (T, 2) [m] strands the rover."""
        return self.mask[self.grid.cell_index(xy)]


def plan_potential(path, hazard: TrueHazard) -> float:
    """The outcome a plan would have if the truth stranded the rover at its first point on
    ``hazard``: goals the path reaches before that point / its goals, minus 1 if there is
    such a point (the outcome's own scale, ``goals reached / goals − immobilised``); a rover
    without a plan scores 0."""
    if path is None or path.goals_total == 0:
        return 0.0
    bad = np.flatnonzero(hazard.at(np.asarray(path.xy, dtype=float)))
    if not len(bad):
        return path.goals_reached / path.goals_total
    t_hit = float(path.t_s[bad[0]])
    before = int(np.sum(np.asarray(path.goal_times_s) < t_hit))
    return before / path.goals_total - 1.0


def default_scripted_agent(env, name: str, rover_planner: str = "grid",
                           rover_wait_steps: int = 100, replan_every: int = 40,
                           rover_agent: str = "waiting", unknown_std_fraction: float = 0.75):
    """The scripted agent for a non-learning ``name`` of a freshly reset ``env``: for rovers
    a waiting planned rover (``rover_agent="waiting"``) or a closed-loop rover driving from
    the first step while the learner maps (``"closed_loop"``: it plans on the live maps,
    publishes every plan, re-plans when the risk along its route changes and holds before
    unknown ground), a boustrophedon for extra scouts."""
    core = env.core
    if name in core.rover_names:
        if rover_agent in ("closed_loop", "drive_after"):
            rover = closed_loop_rover(core, name, rover_planner,
                                      ClosedLoopConfig(unknown_std_fraction=unknown_std_fraction),
                                      mapping=lambda: True)
            return rover if rover_agent == "closed_loop" else StandingRover(rover)
        if rover_agent != "waiting":
            raise ValueError(f"rover_agent must be one of {', '.join(ROVER_AGENTS)}, got "
                             f"{rover_agent!r}")
        speed = core.rover_models[core.rover_names.index(name)].nominal_speed_mps
        rover = PlannedRover(rover_planner, core.rover_state(name).goals_xy, speed,
                             max_step_m=speed * core.cfg.limits.dt_s, replan_every=replan_every,
                             goal_tolerance_m=core.cfg.science.goal_tolerance_m)
        return WaitingRover(rover, rover_wait_steps)
    return boustrophedon_scout(core, name)


class ScoutRoleVecEnv(VecEnv):
    """``n`` parallel scout-rover envs seen by SB3 as a VecEnv of the learner (module doc).

    Args:
        env_fns: callables building :class:`~lsrc_env.scout_rover_v0.ScoutRoverParallelEnv`
            copies (one per VecEnv slot).
        rover_planner, rover_wait_steps, replan_every, rover_agent, unknown_std_fraction:
            the scripted rovers (see :func:`default_scripted_agent`).
        w_team: weight of the rovers' summed step reward in the learner's reward (>= 0).
        w_outcome: ``rover_agent="drive_after"``: weight of the rovers' drive outcome in the
            learner's last reward (>= 0). rover_time_s: the drive's time limit [s] (> 0).
        w_plan, plan_clearance_m, gamma: ``drive_after``: weight of the plan shaping (>= 0;
            0 = none), the growth of the true hazard it uses [m], its discount (PPO's).
        max_learner_steps: the learner's episode ends (truncated, or with
            ``drive_after`` the drives) after this many steps; None: the env's limits.
        split: seed split of the episodes; run_seed: its run key.
        learner: the agent the policy drives (a scout of the config).
        scripted_agent: optional ``(env, name) -> agent`` replacing the default scripted
            agents (e.g. in tests).

    Attributes:
        slot_seeds: the copies' episode-seed streams (copy ``i`` draws stream ``i``, as
            env ``i`` of a vector env of :class:`~lsrc_env.training.seeds.SplitSeeds`).
        last_seeds: (n,) the episode seed of each copy's current episode.
    """

    def __init__(self, env_fns: Sequence[Callable[[], Any]], rover_planner: str = "grid",
                 rover_wait_steps: int = 100, replan_every: int = 40, w_team: float = 0.0,
                 split: Split | int = Split.TRAIN, run_seed: int = 0, learner: str = "scout_0",
                 scripted_agent: Callable[[Any, str], Any] | None = None,
                 rover_agent: str = "waiting", unknown_std_fraction: float = 0.75,
                 w_outcome: float = 10.0, rover_time_s: float = 120.0,
                 max_learner_steps: int | None = None, w_plan: float = 0.0,
                 plan_clearance_m: float = 0.3, gamma: float = 0.99) -> None:
        if not env_fns:
            raise ValueError("env_fns must hold at least one env constructor")
        if not w_team >= 0:
            raise ValueError(f"w_team must be >= 0, got {w_team}")
        for name, v in (("w_outcome", w_outcome), ("w_plan", w_plan),
                        ("plan_clearance_m", plan_clearance_m)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {gamma}")
        if not (np.isfinite(rover_time_s) and rover_time_s > 0):
            raise ValueError(f"rover_time_s must be a finite number > 0, got {rover_time_s}")
        if max_learner_steps is not None and not (isinstance(max_learner_steps, int | np.integer)
                                                  and max_learner_steps >= 1):
            raise ValueError(f"max_learner_steps must be an int >= 1 or None, got "
                             f"{max_learner_steps!r}")
        self.envs = [fn() for fn in env_fns]
        env0 = self.envs[0]
        if learner not in env0.possible_agents or not learner.startswith("scout"):
            raise ValueError(f"learner must be one of the scouts "
                             f"{[a for a in env0.possible_agents if a.startswith('scout')]}, "
                             f"got {learner!r}")
        self.learner = learner
        self.w_team = float(w_team)
        self.split = Split(split)
        if rover_agent not in ROVER_AGENTS:
            raise ValueError(f"rover_agent must be one of {', '.join(ROVER_AGENTS)}, got "
                             f"{rover_agent!r}")
        self.rover_agent = rover_agent
        self.rover_planner = rover_planner
        self.w_outcome, self.rover_time_s = float(w_outcome), float(rover_time_s)
        self.max_learner_steps = max_learner_steps
        self.w_plan, self.plan_clearance_m, self.gamma = (float(w_plan),
                                                          float(plan_clearance_m), float(gamma))
        self._scripted_factory = scripted_agent or (
            lambda env, name: default_scripted_agent(env, name, rover_planner,
                                                     rover_wait_steps, replan_every,
                                                     rover_agent, unknown_std_fraction))
        n = len(self.envs)
        self.slot_seeds = SlotSeeds(self.split, run_seed, n)  # copy i draws stream i
        self._agent_obs: list[dict] = [{} for _ in range(n)]
        self._scripted: list[dict] = [{} for _ in range(n)]
        self._steps = [0] * n
        self._hazards: list[dict] = [{} for _ in range(n)]
        self._potential = [0.0] * n
        self._actions: np.ndarray | None = None
        super().__init__(n, env0.observation_space(learner), env0.action_space(learner))

    @property
    def last_seeds(self) -> list[int | None]:
        """Each copy's current episode seed (None before its first episode)."""
        return self.slot_seeds.last

    # ------------------------------------------------------------------ episodes
    def _reset_copy(self, i: int) -> tuple[np.ndarray, dict]:
        env = self.envs[i]
        seed = self.slot_seeds.next([i])[i]
        obs, info = self._reset_env(i, seed)
        self._agent_obs[i] = obs
        self._steps[i] = 0
        self._scripted[i] = {a: self._scripted_factory(env, a) for a in env.possible_agents
                             if a != self.learner}
        if self.w_plan > 0:
            core = env.core
            self._hazards[i] = {
                name: TrueHazard(core, core.rover_names.index(name), self.plan_clearance_m)
                for name, agent in self._scripted[i].items() if isinstance(agent, StandingRover)}
        self._standing_plans(i)
        self._potential[i] = self._plan_potential(i)
        return self._agent_obs[i][self.learner], info

    def _plan_potential(self, i: int) -> float:
        """Φ of copy ``i``: the standing rovers' current plans scored on the true hazard."""
        if self.w_plan <= 0:
            return 0.0
        return sum(plan_potential(self._scripted[i][name].rover.follower.path, hazard)
                   for name, hazard in self._hazards[i].items())

    def _standing_plans(self, i: int) -> None:
        """Copy ``i``'s standing rovers look at the maps before the learner decides; a new
        plan is in the learner's observation at once (as ``lsrc evaluate``'s live channel)."""
        env, obs = self.envs[i], self._agent_obs[i]
        new = False
        for name, agent in self._scripted[i].items():
            if isinstance(agent, StandingRover) and name in env.agents:
                new |= agent.plan(obs[name], env.estimated_maps(name))
        if new and self.learner in env.agents:
            obs[self.learner] = env.core.observe(self.learner)

    def _drive_after(self, i: int) -> dict:
        """Copy ``i``'s standing rovers drive their plans on the final map, one after the
        other; their outcome (module docstring)."""
        env = self.envs[i]
        core = env.core
        outcome, success, stuck = 0.0, [], []
        for name, agent in self._scripted[i].items():
            if not isinstance(agent, StandingRover):
                continue
            if name in env.agents:
                rover_run(env, name, self.rover_planner, core.rover_state(name).goals_xy,
                          self.rover_time_s, progress=False)
            r = core.rover_state(name)
            reached, total = r.goals_reached, len(r.goals_xy)
            outcome += reached / total - float(r.stuck)
            success.append(reached == total and not r.stuck)
            stuck.append(bool(r.stuck))
        return {"outcome": outcome, "rover_success": float(np.mean(success)) if success else 0.0,
                "rover_stuck": float(np.mean(stuck)) if stuck else 0.0}

    def _reset_env(self, i: int, seed: int) -> tuple[dict, dict]:
        """Reset copy ``i`` with ``seed``: every agent's observation, the learner's info."""
        obs, infos = self.envs[i].reset(seed=seed)
        return obs, infos[self.learner]

    def _scripted_actions(self, i: int) -> dict[str, np.ndarray]:
        """Copy ``i``'s actions of this step: the learner's and its live scripted agents'."""
        env = self.envs[i]
        acts = {self.learner: self._actions[i]}
        for name, agent in self._scripted[i].items():
            if name not in env.agents:  # finished agents are not asked any more
                continue
            acts[name] = (np.zeros(2) if isinstance(agent, StandingRover) else
                          agent.act(self._agent_obs[i][name], env.estimated_maps(name)))
        return acts

    def _after_step(self, i: int, obs: dict, rew: dict, term: dict, trunc: dict,
                    inf: dict, obs_out: np.ndarray, rewards: np.ndarray,
                    dones: np.ndarray) -> dict:
        """Copy ``i``'s step as SB3 sees it (``rew``/``term``/``trunc``/``inf`` over the
        agents that acted, ``obs`` every agent's the scripted ones read next): the scripted
        rovers told their goals, the learner's reward with the team's, its done and info,
        the copy reset if it ended. Fills row ``i`` of the outputs; returns the info."""
        env = self.envs[i]
        self._agent_obs[i] = obs
        rover_reward = sum(r for a, r in rew.items() if a.startswith("rover_"))
        for name, agent in self._scripted[i].items():
            if name in inf and hasattr(agent, "notify_goal_reached"):
                agent.notify_goal_reached(inf[name]["goals_reached"])
                if env.core.rover_state(name).done:
                    env.core.set_plan(name, None)  # a done rover has no route
        rewards[i] = rew[self.learner] + self.w_team * rover_reward
        info = dict(inf[self.learner], rover_reward=rover_reward,
                    rovers_alive=sum(a.startswith("rover_") for a in env.agents))
        self._steps[i] += 1
        limit = self.max_learner_steps is not None and self._steps[i] >= self.max_learner_steps
        dones[i] = bool(term[self.learner] or trunc[self.learner] or limit)
        if not dones[i]:
            self._standing_plans(i)
        if self.w_plan > 0:  # potential-based shaping, Φ = 0 at the end
            phi = 0.0 if dones[i] else self._plan_potential(i)
            rewards[i] += self.w_plan * (self.gamma * phi - self._potential[i])
            self._potential[i] = phi
        if dones[i]:
            info["terminal_observation"] = obs[self.learner]
            truncated = bool((trunc[self.learner] or limit) and not term[self.learner])
            if self.rover_agent == "drive_after":
                drive = self._drive_after(i)
                rewards[i] += self.w_outcome * drive.pop("outcome")
                info.update(drive)
                truncated = False  # the episode's outcome is paid: a true end
            info["TimeLimit.truncated"] = truncated
            obs_out[i], self.reset_infos[i] = self._reset_copy(i)
        else:
            obs_out[i] = self._agent_obs[i][self.learner]
        return info

    def reset(self) -> np.ndarray:
        out = np.empty((self.num_envs, *self.observation_space.shape), dtype=np.float32)
        for i in range(self.num_envs):
            if self._seeds[i] is not None:
                self.slot_seeds.rekey(i, int(self._seeds[i]))
            out[i], self.reset_infos[i] = self._reset_copy(i)
        self._reset_seeds()
        self._reset_options()
        return out

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, *self.action_space.shape):
            raise ValueError(f"actions must have shape {(self.num_envs, *self.action_space.shape)}"
                             f", got {actions.shape}")
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs_out = np.empty((self.num_envs, *self.observation_space.shape), dtype=np.float32)
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict] = []
        for i, env in enumerate(self.envs):
            obs, rew, term, trunc, inf = env.step(self._scripted_actions(i))
            infos.append(self._after_step(i, obs, rew, term, trunc, inf, obs_out, rewards,
                                          dones))
        self._actions = None
        return obs_out, rewards, dones, infos

    # ------------------------------------------------------------------ VecEnv plumbing
    def close(self) -> None:
        for env in self.envs:
            env.close()

    def _targets(self, indices) -> list:
        return [self.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        return [getattr(env, method_name)(*method_args, **method_kwargs)
                for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._targets(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [env.render() for env in self.envs]


class ScoutRoleBatchVecEnv(ScoutRoleVecEnv):
    """:class:`ScoutRoleVecEnv` on one :class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv`
    of ``num_envs`` fields (module docstring): the same VecEnv, episodes and scripted agents,
    every field stepped by one batch step.

    Args:
        config: every field's env config (a name, path, dict or ``EnvConfig``).
        num_envs: the number of fields, >= 1.
        maps: the batch's ``maps`` (``"auto"``: one BatchedMaps for every field's kriging
            where the config allows it, else ``"per_field"``).
        overrides: nested config overrides applied to ``config`` (as ``scout_rover_v0``).
        **kwargs: :class:`ScoutRoleVecEnv`'s keywords (``rover_planner``, ``w_team``,
            ``split``, ``run_seed``, ``learner``, ``scripted_agent``, ...).

    Attributes:
        batch: the ScoutRoverBatchEnv. envs: its fields' parallel envs (the scripted agents
            read them; the batch steps them).
    """

    def __init__(self, config: Any, num_envs: int, *, maps: str = "auto",
                 overrides: dict | None = None, **kwargs: Any) -> None:
        from lsrc_env.views.team_batch import ScoutRoverBatchEnv

        self.batch = ScoutRoverBatchEnv(num_envs, config, maps=maps, overrides=overrides)
        super().__init__([lambda env=env: env for env in self.batch.envs], **kwargs)
        self._zeros = {a: np.zeros((self.num_envs, 2)) for a in self.batch.agents}

    def _reset_env(self, i: int, seed: int) -> tuple[dict, dict]:
        obs = self.batch.reset_at(i, seed)
        return obs, self.batch.info_at(i, self.learner)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        n, batch = self.num_envs, self.batch
        actions = {a: z.copy() for a, z in self._zeros.items()}  # finished agents' rows: 0
        for i in range(n):
            for name, act in self._scripted_actions(i).items():
                actions[name][i] = act
        batch.advance(batch.check_actions(actions))
        obs_out = np.empty((n, *self.observation_space.shape), dtype=np.float32)
        rewards = np.zeros(n, dtype=np.float32)
        dones = np.zeros(n, dtype=bool)
        infos: list[dict] = []
        rows = batch.observations()  # copies: the next step rewrites the batch's own
        for i in range(n):
            rew, term, trunc, inf = batch.field_steps[i]
            obs = {a: rows[a][i] for a in batch.agents}
            infos.append(self._after_step(i, obs, rew, term, trunc, inf, obs_out, rewards,
                                          dones))
        self._actions = None
        return obs_out, rewards, dones, infos

    def close(self) -> None:
        self.batch.close()

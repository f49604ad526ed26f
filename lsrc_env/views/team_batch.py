"""Many scout-rover fields as one batch, VMAS-style: every agent's observations as an (N, obs)
array, rewards (N,), done flags (N,).

:class:`ScoutRoverBatchEnv` runs N independent ``scout_rover_v0`` episodes (the parallel
PettingZoo env's semantics, every field the same config) behind one array API, the
convention of VMAS and of TorchRL's multi-agent environments:

- ``reset(seed)`` and ``step(actions)`` take and give one array per agent with a leading
  field axis: ``actions[agent]`` (N, 2) normalised velocity commands, ``obs[agent]``
  (N, obs_size(agent)) float32, ``rewards[agent]`` (N,) float64, ``terminated[agent]`` and
  ``truncated[agent]`` (N,) bool, and :meth:`~ScoutRoverBatchEnv.done` (N,) bool: the field's
  episode is over (every agent terminated or truncated);
- an agent that finished while its field goes on keeps its flag, earns 0 and its action is
  ignored (PettingZoo removes it from ``agents``; an array keeps its slot); its observation is
  still written (the world it sees goes on);
- a finished field is not stepped again until it is reset (:meth:`~ScoutRoverBatchEnv.reset_at`
  or ``reset(options={"reset_mask": mask})``, as TorchRL's partial resets ask), unless
  ``autoreset_mode="next_step"``: then the step after a field ends resets it (reward 0,
  flags False, the new episode's first observation), as ``gymnasium.vector``'s default.

The fields are stepped by a loop over their :class:`~lsrc_env.env.core.ScoutRoverCore`
instances with three stages as one call over the fields: the TRUE ground of every footstep
and rover contact of the step (one bilinear read from a stack,
:func:`~lsrc_env.views.vector_loop.read_grounds`), and, with ``maps="batched"`` (the default
where the config allows it), the kriging update of every field's footsteps (one
:class:`~lsrc_env.mapping.batched_maps.BatchedMaps` of N fields, one ``BatchedGP`` call a
step), and the rovers' terramechanics truth (one compiled ``advance_many`` call per rover
slot over the fields, ``ScoutRoverBatchEnv._rover_physics``). The walk, the presses, the
layers, the rovers' bookkeeping and the rewards run per field. (The scout-coverage task has
an array engine, :mod:`lsrc_env.batched`; the team's fields are not held as arrays.) Field
``i`` is bit for bit the episode of ``scout_rover_v0.parallel_env(config)`` reset with the
same seed and given the same actions, whatever the other fields do (tested): with
``maps="per_field"`` that env as configured, with ``maps="batched"`` that env with ``map.gp:
batched`` (BatchedGP's arithmetic, equal to the default incremental GP to round-off,
~1e-14).

TorchRL: :class:`lsrc_env.training.torchrl_team.ScoutRoverTorchRLEnv` wraps this class as an
``EnvBase`` of batch size (N,) with one group per role.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from lsrc_env.batched.engine import check_field_actions, check_reset_mask, check_seeds
from lsrc_env.config import episode_bytes
from lsrc_env.env.ground import GroundStack
from lsrc_env.errors import check_memory, shown
from lsrc_env.mapping.batched_maps import BatchedMaps, BatchedStrengthMapper
from lsrc_env.views.pettingzoo import ScoutRoverParallelEnv, check_reset_arguments
from lsrc_env.views.vector_loop import read_grounds

__all__ = ["AUTORESET_MODES", "MAPS", "ScoutRoverBatchEnv"]

#: ``disabled`` (VMAS, TorchRL: the caller resets finished fields) or ``next_step``.
AUTORESET_MODES = ("disabled", "next_step")
#: ``auto`` (``batched`` where the config allows it), ``batched`` or ``per_field``.
MAPS = ("auto", "batched", "per_field")


def shared_maps_unsupported(cfg) -> str | None:
    """Why N fields of ``cfg`` cannot share one BatchedMaps (a message naming the option), or
    None."""
    m = cfg.map
    if m.method != "exact":
        return f"map.method: {m.method} (one BatchedGP maps exactly)"
    if m.fit_every:
        return f"map.fit_every = {m.fit_every} (BatchedGP keeps the configured kernel)"
    return None


def _rover_slots_batched(envs: list) -> bool:
    """Whether one ``advance_jobs`` call of the first field's truth can step every field's
    rover of a slot (see :meth:`ScoutRoverBatchEnv._rover_physics`)."""
    drives = [env.core.rover_drive for env in envs]
    if not all(d.split() and hasattr(d.truth, "advance_jobs") for d in drives):
        return False
    first = drives[0].truth.vehicles
    return all(len(d.truth.vehicles) == len(first)
               and all(v.same_kernel(w) for v, w in zip(first, d.truth.vehicles))
               for d in drives)


def _check_seed(seed: Any) -> None:
    check_reset_arguments(seed, None)


class ScoutRoverBatchEnv:
    """N scout-rover fields behind one array API (module docstring).

    Args:
        num_envs: N, the number of fields, >= 1.
        config: a config name, path, dict or ``EnvConfig`` (as ``scout_rover_v0``).
        autoreset_mode: ``"disabled"`` (default) or ``"next_step"``.
        maps: ``"batched"`` (every field's kriging in one BatchedMaps, one update call a
            step; the fields must share one map grid), ``"per_field"`` (each field's own
            mapper, as configured) or ``"auto"`` (default: ``batched`` unless the config
            asks for the local mapper or kernel refits).
        **env_kwargs: the keywords of :class:`~lsrc_env.views.pettingzoo.ScoutRoverParallelEnv`
            (``overrides``, ``max_cycles``, ``n_scouts``, ``n_rovers``, ``obs_layout``, ...;
            not ``render_mode``), every field the same.

    Attributes:
        envs: the N parallel envs (read them, do not step them). agents: every agent's name,
            scouts first. num_envs: N. observation_spaces / action_spaces: one agent's
            (single-field) Box per name.

    Raises:
        TypeError: ``num_envs`` not an int. ValueError: ``num_envs`` < 1, an unknown
            ``autoreset_mode`` or ``maps``, ``maps="batched"`` on a config it cannot map
            (named), or ``render_mode`` given; a field drawn on another map grid than the
            first with ``maps="batched"`` (at that reset).
        TooLargeError: the N episodes' estimated memory exceeds the limit
            (:func:`lsrc_env.errors.check_memory`), before the fields are built.
    """

    def __init__(self, num_envs: int, config: Any = None, *,
                 autoreset_mode: str = "disabled", maps: str = "auto",
                 **env_kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an int, got {shown(num_envs)}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode must be one of {list(AUTORESET_MODES)}, got "
                             f"{autoreset_mode!r}")
        if maps not in MAPS:
            raise ValueError(f"maps must be one of {list(MAPS)}, got {maps!r}")
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("ScoutRoverBatchEnv does not render; render one field with "
                             "scout_rover_v0.parallel_env(render_mode=...)")
        env_kwargs.pop("render_mode", None)
        first = ScoutRoverParallelEnv(config, **env_kwargs)
        check_memory(float(num_envs) * episode_bytes(first.core.cfg), f"{int(num_envs)} fields",
                     "use fewer num_envs (or a coarser map.resolution_m or "
                     "scenario.resolution_m)")
        why = shared_maps_unsupported(first.core.cfg)
        if maps == "batched" and why is not None:
            raise ValueError(f"maps='batched' cannot map {why}; use maps='per_field'")
        self.maps = "batched" if maps == "batched" or (maps == "auto" and why is None) \
            else "per_field"
        self.envs = [first] + [ScoutRoverParallelEnv(first.core.cfg, **{
            k: v for k, v in env_kwargs.items() if k in ("field_generator",)})
            for _ in range(int(num_envs) - 1)]
        self.num_envs = len(self.envs)
        #: the fields' shared BatchedMaps (``maps="batched"``; made at the first reset).
        self.shared_maps = None
        if self.maps == "batched":
            for i, env in enumerate(self.envs):
                env.core.mapper_factory = self._field_mapper(i)
        self.autoreset_mode = autoreset_mode
        self.agents = list(first.possible_agents)
        self.observation_spaces = {a: first.observation_space(a) for a in self.agents}
        self.action_spaces = {a: first.action_space(a) for a in self.agents}
        self.max_cycles = first.max_cycles
        n = self.num_envs
        self._obs = {a: np.zeros((n, first.core.obs_size(a)), dtype=np.float32)
                     for a in self.agents}
        self._term = {a: np.zeros(n, dtype=bool) for a in self.agents}
        self._trunc = {a: np.zeros(n, dtype=bool) for a in self.agents}
        self._rewards = {a: np.zeros(n) for a in self.agents}
        # Per agent, per info key, an (N,) array (the keys of the agent's agent_info).
        self._info = {a: {k: np.zeros(n, dtype=float if isinstance(v, float) else type(v))
                          for k, v in first.core.agent_info(a).items()} for a in self.agents}
        self._started = np.zeros(n, dtype=bool)
        #: per agent (N,) bool: it acted on the last step (live before it, field stepped).
        self.acted = {a: np.zeros(n, dtype=bool) for a in self.agents}
        #: (N,) bool: the field was reset by the last step (``next_step`` autoreset).
        self.autoreset = np.zeros(n, dtype=bool)
        #: per field, what the last step gave it as the parallel env's ``step`` does: dicts
        #: ``(rewards, terminations, truncations, infos)`` over the agents that acted, or None
        #: (not stepped).
        self.field_steps: list[tuple | None] = [None] * n
        self._ground = GroundStack(n)
        #: the rovers' truth physics is one call per rover slot over the fields: every
        #: field's truth steps in parts and a slot's vehicles are one kind in every field.
        self._rover_slots_batched = _rover_slots_batched(self.envs)

    def __repr__(self) -> str:
        return (f"ScoutRoverBatchEnv(num_envs={self.num_envs}, agents={self.agents}, "
                f"autoreset_mode={self.autoreset_mode!r})")

    # ------------------------------------------------------------------ spaces
    def _field_mapper(self, i: int):
        """Field ``i``'s mapper factory: its field of the shared maps (made on the first
        call, on that episode's map grid)."""
        def make(grid, prior_mean, capacity):
            m = self.envs[0].core.cfg.map
            if self.shared_maps is None:
                self.shared_maps = BatchedMaps(self.num_envs, grid, capacity,
                                               m.length_scale_m, m.signal_var, m.noise_var,
                                               m.noise_from_r2)
            elif not (np.array_equal(grid.x_m, self.shared_maps.grid.x_m)
                      and np.array_equal(grid.y_m, self.shared_maps.grid.y_m)):
                raise ValueError(f"field {i} was drawn on a map grid of shape {grid.shape} "
                                 f"unlike the first field's {self.shared_maps.grid.shape}: "
                                 f"maps='batched' needs one grid; use maps='per_field'")
            return BatchedStrengthMapper.field_of(self.shared_maps, i, prior_mean)
        return make

    def observation_space(self, agent: str) -> spaces.Box:
        """One field's observation space of ``agent``: Box(-1, 1, (obs,), float32)."""
        return self.observation_spaces[self._name(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """One field's action space of ``agent``: Box(-1, 1, (2,), float32)."""
        return self.action_spaces[self._name(agent)]

    def _name(self, agent: str) -> str:
        if agent not in self._obs:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.agents}")
        return agent

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | list | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, np.ndarray]]]:
        """Reset the fields ``options["reset_mask"]`` selects (all without one).

        Args:
            seed: None (each field continues its own seed sequence), an int s (field i gets
                s + i) or a list of N ints/None.
            options: ``{"reset_mask": (N,) bool}`` or None.

        Returns:
            ``(obs, infos)``: ``obs[agent]`` (N, obs) float32 (copies), ``infos[agent]`` a
            dict of (N,) arrays (:meth:`infos`).
        """
        mask = check_reset_mask(options, self.num_envs, "field")
        seeds = check_seeds(seed, self.num_envs, _check_seed)
        for i in np.flatnonzero(mask).tolist():
            self.reset_at(i, seeds[i], _copy=False)
        return self.observations(), self.infos()

    def reset_at(self, index: int, seed: int | None = None, _copy: bool = True) -> dict:
        """Reset field ``index`` (VMAS's ``reset_at``); returns its observations
        ``{agent: (obs,) float32}``."""
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not (
                0 <= index < self.num_envs):
            raise IndexError(f"field index must be an int in [0, {self.num_envs}), got "
                             f"{shown(index)}")
        _check_seed(seed)
        env = self.envs[index]
        _, infos = env.reset(seed=seed)
        self._ground.load(index, env.core.episode.field)
        for a in self.agents:
            env.core.observe(a, out=self._obs[a][index])
            self._term[a][index] = self._trunc[a][index] = False
            self._rewards[a][index] = 0.0
        self._write_infos(index, infos)
        self._started[index] = True
        return {a: (self._obs[a][index].copy() if _copy else self._obs[a][index])
                for a in self.agents}

    # ------------------------------------------------------------------ step
    def check_actions(self, actions: Any) -> dict[str, np.ndarray]:
        """``actions`` as ``{agent: (N, 2) float}``: a dict with every agent, each an array
        of real, finite numbers of shape (N, 2).

        Raises:
            TypeError: not a dict, or an action array that is not real numbers.
            ValueError: an unknown or missing agent, another shape, NaN/inf (naming the
                agent and the fields).
        """
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict {{agent: (N, 2) array}}, got "
                            f"{type(actions).__name__}")
        unknown = [a for a in actions if a not in self._obs]
        if unknown:
            raise ValueError(f"actions for unknown agent(s) {unknown}; agents are "
                             f"{self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no actions for agent(s) {missing}: every agent needs an "
                             f"({self.num_envs}, 2) array (finished agents' rows are "
                             f"ignored)")
        out = {}
        for a in self.agents:
            raw = actions[a]
            if hasattr(raw, "detach"):  # a torch tensor
                raw = raw.detach().cpu().numpy()
            try:
                out[a] = check_field_actions(raw, self.num_envs, "field")
            except (TypeError, ValueError) as err:  # the check's message, naming the agent
                raise type(err)(str(err).replace("actions", f"actions[{a!r}]", 1)) from None
        return out

    def step(self, actions: dict[str, Any]):
        """Step every field that is not finished by one ``dt_s``.

        Args:
            actions: ``{agent: (N, 2)}`` for every agent (numpy arrays, lists or torch
                tensors); rows of finished agents and fields are ignored.

        Returns:
            ``(obs, rewards, terminated, truncated, infos)``: dicts over the agents of (N,
            obs) float32, (N,) float64, (N,) bool, (N,) bool and per-agent dicts of (N,)
            arrays (copies). A field not stepped (finished, autoreset disabled) has reward 0
            and keeps its flags.

        Raises:
            RuntimeError: a field was never reset.
            TypeError / ValueError: bad actions (:meth:`check_actions`), before any field
                moves.
        """
        self.advance(self.check_actions(actions))
        return (self.observations(), {a: r.copy() for a, r in self._rewards.items()},
                *self.flags(), self.infos())

    def advance(self, acts: dict[str, np.ndarray]) -> None:
        """:meth:`step` without its returns: ``acts`` as :meth:`check_actions` returns them.
        What the step gave each field is then in :attr:`field_steps` (and in the arrays the
        read methods copy).

        Raises:
            RuntimeError: a field was never reset.
        """
        if not self._started.all():
            raise RuntimeError(f"field(s) {np.flatnonzero(~self._started).tolist()} were never "
                               f"reset; call reset() first")
        finished = self.done()
        self.field_steps = [None] * self.num_envs
        for a in self.agents:
            self._rewards[a][:] = 0.0
            self.acted[a][:] = False
        self.autoreset[:] = False
        if self.autoreset_mode == "next_step":
            self.autoreset[:] = finished
            for i in np.flatnonzero(finished).tolist():
                self.reset_at(i, _copy=False)
        plans = {}
        for i in np.flatnonzero(~finished).tolist():
            env = self.envs[i]
            plans[i] = env.core.begin_step({a: acts[a][i] for a in env.agents})
        grounds = read_grounds(self._ground, self.envs, plans)
        staged = {i: self.envs[i].core.stage_step(plan, grounds[i])
                  for i, plan in plans.items()}
        if self.shared_maps is not None:
            self.shared_maps.flush()  # every field's footsteps of the step: one update
        jobs = {i: self.envs[i].core.begin_rovers(plan, staged[i])
                for i, plan in plans.items()}
        results = self._rover_physics(jobs)
        for i, plan in plans.items():
            env = self.envs[i]
            core = env.core
            rewards, terms, infos = core.end_rovers(plan, staged[i], jobs[i], results[i])
            trunc = core.episode.cycle >= self.max_cycles
            truncs = {a: trunc and not terms[a] for a in env.agents}
            for a in env.agents:
                self.acted[a][i] = True
                self._rewards[a][i] = rewards[a]
                self._term[a][i] = terms[a]
                self._trunc[a][i] = truncs[a]
            for a in self.agents:
                core.observe(a, out=self._obs[a][i])
            env.agents = [a for a in env.agents if not (terms[a] or truncs[a])]
            self._write_infos(i, infos)
            self.field_steps[i] = (rewards, terms, truncs, infos)

    def _rover_physics(self, jobs: dict[int, list[tuple]]) -> dict[int, list]:
        """The truth's physics of every field's moving rovers (``jobs``: per field its
        :meth:`~lsrc_env.env.core.ScoutRoverCore.begin_rovers` jobs): with the
        terramechanics truth one compiled call per rover slot over the fields (the slot's
        vehicles are one kind in every field), else each rover on its own; results per
        field in its jobs' order."""
        if not self._rover_slots_batched:
            return {i: [self.envs[i].core.rover_drive.advance(self.envs[i].core.episode, job)
                        for job in js] for i, js in jobs.items()}
        by_slot: dict[int, list[tuple[int, int]]] = {}
        for i, js in jobs.items():
            for k, job in enumerate(js):
                by_slot.setdefault(job[0], []).append((i, k))
        results = {i: [None] * len(js) for i, js in jobs.items()}
        truth = self.envs[0].core.rover_drive.truth
        for slot, where in by_slot.items():
            got = truth.advance_jobs(slot, [jobs[i][k][-1] for i, k in where])
            for (i, k), result in zip(where, got):
                results[i][k] = result
        return results

    # ------------------------------------------------------------------ read
    def done(self) -> np.ndarray:
        """(N,) bool: the field's episode is over (every agent terminated or truncated)."""
        out = np.ones(self.num_envs, dtype=bool)
        for a in self.agents:
            out &= self._term[a] | self._trunc[a]
        return out

    def flags(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``(terminated, truncated)``: per agent (N,) bool copies, as the last step or reset
        left them (a field not reset keeps its flags)."""
        return ({a: t.copy() for a, t in self._term.items()},
                {a: t.copy() for a, t in self._trunc.items()})

    def observations(self) -> dict[str, np.ndarray]:
        """``{agent: (N, obs) float32}``, copies of the current observations."""
        return {a: o.copy() for a, o in self._obs.items()}

    def infos(self) -> dict[str, dict[str, np.ndarray]]:
        """``{agent: {key: (N,) array}}`` (copies): each agent's latest
        :meth:`~lsrc_env.env.core.ScoutRoverCore.agent_info` per field (a finished agent's
        last one)."""
        return {a: {k: v.copy() for k, v in keys.items()} for a, keys in self._info.items()}

    def info_at(self, index: int, agent: str) -> dict:
        """Field ``index``'s latest info of ``agent`` as the parallel env gives it: a dict of
        Python scalars (:meth:`~lsrc_env.env.core.ScoutRoverCore.agent_info`'s keys)."""
        return {k: v[index].item() for k, v in self._info[self._name(agent)].items()}

    def _write_infos(self, i: int, infos: dict[str, dict]) -> None:
        for a, info in infos.items():
            arrays = self._info[a]
            for k, v in info.items():
                arrays[k][i] = v

    def close(self) -> None:
        for env in self.envs:
            env.close()

"""Many ``lsrc/ScoutCoverage-v0`` fields stepped together (Gymnasium vector API).

:class:`ScoutCoverageVectorEnv` is a :class:`gymnasium.vector.VectorEnv` of ``num_envs``
independent scout episodes, each on its own field: the observations, rewards, terminations,
truncations and infos of :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv`, batched. Sub-env
``i`` is a ``ScoutCoverageEnv`` built with the same arguments, and ``reset(seed=s)`` seeds it
with ``s + i`` as :class:`gymnasium.vector.SyncVectorEnv` does, so the batch equals a
``SyncVectorEnv`` of the single env value for value (``tests/test_vector.py``).

What is batched and what is not:

- the TRUE ground under every footstep of every field is read in one bilinear lookup of a
  stack of all fields (:class:`~lsrc_env.env.ground.GroundStack`: strength, crust strength
  and thickness, the floats of ``RegolithField.alpha_at`` / ``crust_at``; fields on another
  grid than the first are read one by one);
- actions are checked (shape ``(num_envs, 2)``, finite) once for the batch, and the
  observations are written straight into one ``(num_envs, obs)`` float32 buffer; infos are
  built as arrays (no per-env dict merging), and autoreset bookkeeping is array masks;
- each field keeps its exact kriging (its own incremental GP: the measurements differ per
  field) and its own footstep simulation and fit. Their work is vectorised within a field
  (G-cell array operations for the GP row and the map layers, G = 2400 by default; the
  trace's samples for the press and the fit); stacking fields would add copies without
  removing arithmetic, and the traces have field-dependent lengths
  (``docs/performance.md`` has the measured split).

Autoreset follows Gymnasium 1.x: ``metadata["autoreset_mode"]`` is the mode in use,
:attr:`~gymnasium.vector.AutoresetMode.NEXT_STEP` by default (the step after an episode
ends resets that sub-env, ignores its action and returns its first observation with reward
0, not terminated, not truncated); ``SAME_STEP`` resets within the ending step and puts the
last observation and info in ``infos["final_obs"]``, ``infos["final_info"]``; ``DISABLED``
leaves resets to ``reset(options={"reset_mask": mask})``.

Example::

    from lsrc_env.views.vector import ScoutCoverageVectorEnv

    envs = ScoutCoverageVectorEnv(16, max_episode_steps=500)
    obs, infos = envs.reset(seed=0)            # (16, 489) float32
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from lsrc_env.config import episode_bytes
from lsrc_env.env.ground import GroundStack
from lsrc_env.errors import check_memory
from lsrc_env.views.gymnasium import ScoutCoverageEnv
from lsrc_env.views.pettingzoo import check_reset_arguments

__all__ = ["ScoutCoverageVectorEnv"]

# ScoutRoverCore.agent_info of a scout, with their dtypes (and its reward terms, floats).
_INFO_KEYS = {"walked_m": float, "footsteps": int, "budget_left_m": float}


def _read_grounds(stack: GroundStack, envs: list, plans: dict) -> dict[int, tuple]:
    """``{i: ScoutRoverCore.read_ground(...)}`` for every plan, the fields in ``stack`` in
    one :meth:`GroundStack.read` (the others through their own core)."""
    out: dict[int, tuple] = {}
    stacked = [i for i, plan in plans.items() if stack.stacked(i) and len(plan.points_xy)]
    for i, plan in plans.items():
        if i not in stacked:
            out[i] = envs[i].core.read_ground(plan.points_xy)
    if not stacked:
        return out
    counts = [len(plans[i].points_xy) for i in stacked]
    values = stack.read(np.concatenate([plans[i].points_xy for i in stacked]),
                        np.repeat(stacked, counts))
    start = 0
    for i, count in zip(stacked, counts):
        out[i] = tuple(values[start:start + count, c] for c in range(3))
        start += count
    return out


class ScoutCoverageVectorEnv(VectorEnv):
    """``num_envs`` ScoutCoverage-v0 episodes stepped as one batch (module docstring).

    Args:
        num_envs: number of fields, >= 1.
        config, overrides, max_episode_steps, field_generator: as for
            :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` (every sub-env gets the same).
        autoreset_mode: an :class:`~gymnasium.vector.AutoresetMode` or its value
            (``"NextStep"``, ``"SameStep"``, ``"Disabled"``).
        route_aware: route-aware scout observations (``observation.route_aware``).

    Raises:
        ValueError: ``num_envs`` < 1 or an unknown autoreset mode.
        TypeError: ``num_envs`` not an int.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int, config: Any = None, overrides: dict | None = None,
                 max_episode_steps: int | None = None, field_generator: Any = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 route_aware: bool | None = None) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an int, got {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of "
                             f"{[m.value for m in AutoresetMode]}, got {autoreset_mode!r}"
                             ) from None
        def make() -> ScoutCoverageEnv:
            return ScoutCoverageEnv(config=config, overrides=overrides,
                                    max_episode_steps=max_episode_steps,
                                    field_generator=field_generator,
                                    route_aware=route_aware)

        first = make()
        check_memory(float(num_envs) * episode_bytes(first.core.cfg),
                     f"{num_envs if num_envs < 10**6 else float(num_envs):.6g} sub-envs",
                     "use fewer num_envs (or a coarser "
                     "map.resolution_m or scenario.resolution_m)")
        self.envs = [first] + [make() for _ in range(int(num_envs) - 1)]
        self.num_envs = len(self.envs)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        self._rewards = np.zeros(self.num_envs)
        self._terminations = np.zeros(self.num_envs, dtype=bool)
        self._truncations = np.zeros(self.num_envs, dtype=bool)
        self._finished = np.zeros(self.num_envs, dtype=bool)  # ended on the last step
        self._reset_done = False
        self._ground = GroundStack(self.num_envs)
        for i, env in enumerate(self.envs):
            self._ground.load(i, env.core.episode.field)

    # ------------------------------------------------------------------ helpers
    def _reset_env(self, i: int, seed: int | None) -> dict:
        """Reset sub-env ``i`` into row ``i`` of the batch; returns its info."""
        env = self.envs[i]
        env.start_episode(seed)
        self._ground.load(i, env.core.episode.field)
        env.core.observe(env.agent, out=self._obs[i])
        return env.core.agent_info(env.agent)

    def _infos(self, rows: list[dict | None]) -> dict[str, np.ndarray]:
        """Per-key arrays with ``_key`` masks from one info dict (or None) per sub-env, as
        :meth:`VectorEnv._add_info` builds them."""
        present = np.array([r is not None for r in rows])
        infos: dict[str, np.ndarray] = {}
        terms = self.envs[0].core.reward.term_names("scout")
        for key, dtype in {**_INFO_KEYS, **{f"reward/{t}": float for t in terms}}.items():
            infos[key] = np.array([0 if r is None else r[key] for r in rows], dtype=dtype)
            infos[f"_{key}"] = present.copy()
        return infos

    def _check_actions(self, actions: Any) -> np.ndarray:
        what = (f"a numeric ({self.num_envs}, 2) array of real numbers (normalised vx, vy per "
                "field)")
        try:
            raw = np.asarray(actions)
        except (TypeError, ValueError):  # ragged nested lists
            raise TypeError(f"actions must be {what}, got {type(actions).__name__}") from None
        # Real numbers only, as the single env: numpy would read "0.5" as 0.5, True as 1 and
        # drop an imaginary part.
        if raw.dtype.kind not in "iuf":
            raise TypeError(f"actions must be {what}, got {type(actions).__name__} of dtype "
                            f"{raw.dtype}")
        acts = raw.astype(float, copy=False)
        if acts.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2) (normalised vx, vy "
                             f"per field), got shape {acts.shape}")
        bad = np.flatnonzero(~np.isfinite(acts).all(axis=1))
        if bad.size:
            raise ValueError(f"actions must be finite; sub-env(s) {bad.tolist()} got "
                             f"{acts[bad].tolist()}")
        return acts

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-env (or those of ``options["reset_mask"]``).

        Args:
            seed: None (fresh entropy), an int ``s`` (sub-env ``i`` gets ``s + i``) or a list
                of ``num_envs`` ints/None.
            options: ``{"reset_mask": bool (num_envs,)}`` resets only the masked sub-envs
                (the others keep their state and observation).

        Returns:
            ``(observations (num_envs, obs), infos)``; the infos of sub-envs not reset are
            masked out.
        """
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            check_reset_arguments(seed, None)
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            if not isinstance(seed, (list, tuple)):
                raise TypeError(f"seed must be None, an int or a list of {self.num_envs} "
                                f"seeds, got {type(seed).__name__}")
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be None, an int or a list of {self.num_envs} "
                                 f"seeds, got a list of {len(seeds)}")
            for s in seeds:
                check_reset_arguments(s, None)
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = sorted(map(str, set(options or ()) - {"reset_mask"}))
        if unknown:
            import warnings

            warnings.warn(f"reset() takes only the option 'reset_mask'; ignoring {unknown}",
                          UserWarning, stacklevel=2)
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = options["reset_mask"]
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_
                    and mask.shape == (self.num_envs,)):
                raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape "
                                 f"({self.num_envs},), got {mask!r}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one sub-env")
        rows = [self._reset_env(i, seeds[i]) if mask[i] else None for i in range(self.num_envs)]
        self._terminations[mask] = self._truncations[mask] = self._finished[mask] = False
        self._reset_done = True
        return self._obs.copy(), self._infos(rows)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """Step every sub-env with its row of ``actions`` (num_envs, 2).

        Raises:
            TypeError: actions that are not real numbers (strings, bools, complex).
            ValueError: wrong shape or NaN/inf (naming the sub-envs).
            RuntimeError: before :meth:`reset`, or with ``autoreset_mode`` DISABLED a
                sub-env that ended and was not reset.
        """
        if not self._reset_done:
            raise RuntimeError("step() called before reset()")
        acts = self._check_actions(actions)
        mode = self.autoreset_mode
        if mode is AutoresetMode.DISABLED and self._finished.any():
            raise RuntimeError(f"sub-env(s) {np.flatnonzero(self._finished).tolist()} ended; "
                               f"with autoreset_mode DISABLED reset them with "
                               f"reset(options={{'reset_mask': mask}})")
        rows: list[dict | None] = [None] * self.num_envs
        plans = {}
        for i, env in enumerate(self.envs):
            if mode is AutoresetMode.NEXT_STEP and self._finished[i]:
                rows[i] = self._reset_env(i, None)
                self._rewards[i] = 0.0
                self._terminations[i] = self._truncations[i] = False
            else:
                plans[i] = env.begin_step(acts[i])
        grounds = _read_grounds(self._ground, self.envs, plans)
        finals: dict[str, Any] = {}
        for i, plan in plans.items():
            env = self.envs[i]
            reward, terminated, truncated, info = env.end_step(plan, grounds[i])
            env.core.observe(env.agent, out=self._obs[i])
            self._rewards[i], self._terminations[i], self._truncations[i] = (
                reward, terminated, truncated)
            if mode is AutoresetMode.SAME_STEP and (terminated or truncated):
                finals = self._add_info(finals, {"final_obs": self._obs[i].copy(),
                                                 "final_info": info}, i)
                info = self._reset_env(i, None)
            rows[i] = info
        self._finished = self._terminations | self._truncations
        if mode is AutoresetMode.SAME_STEP:
            self._finished[:] = False
        return (self._obs.copy(), self._rewards.copy(), self._terminations.copy(),
                self._truncations.copy(), {**self._infos(rows), **finals})

    def close_extras(self, **kwargs: Any) -> None:
        # Also called from VectorEnv.__del__ after a constructor that raised before the
        # sub-envs existed (a bad config): nothing to close then.
        for env in getattr(self, "envs", ()):
            env.close()

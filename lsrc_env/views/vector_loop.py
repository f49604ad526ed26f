"""The per-env fallback of :class:`~lsrc_env.views.vector.ScoutCoverageVectorEnv`: a
Python loop over ``num_envs`` single :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv`
instances (their true grounds read from one stack), for what the batched engine
(:mod:`lsrc_env.batched`) does not step: route-aware observations, kernel refits
(``map.fit_every``), registered reward terms beyond the built-in ones, fields of different
grids in one batch. ``ScoutCoverageVectorEnv(..., backend="auto")`` picks it for the first
three; ``backend="loop"`` asks for it. Its ``envs`` are the single envs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from lsrc_env.batched.engine import check_field_actions, check_reset_mask, check_seeds
from lsrc_env.config import episode_bytes
from lsrc_env.env.ground import GroundStack
from lsrc_env.errors import check_memory
from lsrc_env.views.gymnasium import ScoutCoverageEnv
from lsrc_env.views.pettingzoo import check_reset_arguments

__all__ = ["LoopScoutCoverageVectorEnv", "check_not_ended", "read_grounds"]

# ScoutRoverCore.agent_info of a scout, with their dtypes (and its reward terms, floats).
_INFO_KEYS = {"walked_m": float, "footsteps": int, "budget_left_m": float}


def read_grounds(stack: GroundStack, envs: list, plans: dict) -> dict[int, tuple]:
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


def check_not_ended(mode: AutoresetMode, finished: np.ndarray) -> None:
    """Raise ``RuntimeError`` where a vector env with autoreset DISABLED is stepped while
    sub-envs that ended (``finished`` (N,) bool) are not reset."""
    if mode is AutoresetMode.DISABLED and finished.any():
        raise RuntimeError(f"sub-env(s) {np.flatnonzero(finished).tolist()} ended; "
                           f"with autoreset_mode DISABLED reset them with "
                           f"reset(options={{'reset_mask': mask}})")


class LoopScoutCoverageVectorEnv(VectorEnv):
    """``num_envs`` :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` instances stepped one
    by one (module docstring): the vector env for what the batched engine does not step.
    ``ScoutCoverageVectorEnv(...)`` returns one of these when its ``backend`` asks for the
    loop (the arguments are ScoutCoverageVectorEnv's).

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
                 route_aware: bool | None = None, backend: str = "loop") -> None:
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
    @property
    def layout(self):
        """The named blocks of a sub-env's observation."""
        env = self.envs[0]
        return env.core.observation_layout(env.agent)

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
        seeds = check_seeds(seed, self.num_envs, lambda s: check_reset_arguments(s, None))
        mask = check_reset_mask(options, self.num_envs, "sub-env")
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
        acts = check_field_actions(actions, self.num_envs, "sub-env")
        mode = self.autoreset_mode
        check_not_ended(mode, self._finished)
        rows: list[dict | None] = [None] * self.num_envs
        plans = {}
        for i, env in enumerate(self.envs):
            if mode is AutoresetMode.NEXT_STEP and self._finished[i]:
                rows[i] = self._reset_env(i, None)
                self._rewards[i] = 0.0
                self._terminations[i] = self._truncations[i] = False
            else:
                plans[i] = env.begin_step(acts[i])
        grounds = read_grounds(self._ground, self.envs, plans)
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

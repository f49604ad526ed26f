"""The PettingZoo view of the scout-rover world: :class:`ScoutRoverParallelEnv` and its AEC form.

Users import it as ``from lsrc_env import scout_rover_v0`` (the MPE2-style versioned path,
:mod:`lsrc_env.scout_rover_v0`, whose docstring is the environment's documentation page).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from lsrc_env.config import LimitsConfig, keyword_overrides, merge, resolve_config
from lsrc_env.env.core import ScoutRoverCore
from lsrc_env.env.render import SimTimeMetadata, Viewer, warn_no_render_mode
from lsrc_env.errors import shown

__all__ = ["ScoutRoverParallelEnv", "env", "parallel_env", "raw_env"]


class ScoutRoverParallelEnv(ParallelEnv, EzPickle):
    """The parallel PettingZoo environment (see the module docstring)."""

    # render_fps is the sim time of the instance's config, 1 / limits.dt_s.
    metadata = SimTimeMetadata(LimitsConfig().dt_s, render_modes=["rgb_array", "human"],
                               name="scout_rover_v0", is_parallelizable=True)

    def __init__(self, config: Any = None, max_cycles: int | None = None,
                 render_mode: str | None = None, overrides: dict | None = None,
                 field_generator: Any = None, *, n_scouts: int | None = None,
                 n_rovers: int | None = None, rover: str | None = None,
                 payload_kg: float | None = None, width_m: float | None = None,
                 height_m: float | None = None, obs_layout: str | None = None,
                 route_aware: bool | None = None, rover_guide: bool | None = None,
                 rover_approach_m: float | None = None) -> None:
        keywords = dict(n_scouts=n_scouts, n_rovers=n_rovers, rover=rover,
                        payload_kg=payload_kg, width_m=width_m, height_m=height_m,
                        route_aware=route_aware, rover_guide=rover_guide,
                        rover_approach_m=rover_approach_m)
        EzPickle.__init__(self, config=config, max_cycles=max_cycles, render_mode=render_mode,
                          overrides=overrides, field_generator=field_generator,
                          obs_layout=obs_layout, **keywords)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        cfg = resolve_config(config, overrides)
        flat = keyword_overrides(cfg, max_cycles=max_cycles, **keywords)
        if obs_layout is not None:  # validated by the config: one of observer.LAYOUTS
            flat.setdefault("observation", {})["layout"] = obs_layout
        self.core = ScoutRoverCore(merge(cfg, flat, source="<keyword arguments>")
                                   if flat else cfg, field_generator=field_generator)
        self.render_mode = render_mode
        self.max_cycles = self.core.cfg.limits.max_cycles
        self.possible_agents = list(self.core.agent_names)
        self.agents: list[str] = []
        # Spaces are fixed at construction (the map grid depends only on the field extent).
        # One action space object per agent: seeding one must not shift another's samples.
        self._action_spaces = {a: spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
                               for a in self.possible_agents}
        self._observation_spaces = {
            a: spaces.Box(-1.0, 1.0, (self.core.obs_size(a),), dtype=np.float32)
            for a in self.possible_agents
        }
        self.state_space = spaces.Box(-1.0, 1.0, (self.core.state_size(),), dtype=np.float32)
        self._viewer: Viewer | None = None  # made on the first render()

    def __deepcopy__(self, memo: dict) -> ScoutRoverParallelEnv:
        """An independent copy of the current episode state (pickling instead rebuilds the
        env from its constructor arguments, as EzPickle does)."""
        import copy

        new = object.__new__(type(self))
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            setattr(new, k, None if k == "_viewer" else copy.deepcopy(v, memo))
        return new

    def observation_space(self, agent: str) -> spaces.Box:
        """The (fixed) observation space of ``agent``; the same object on every call."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The (fixed) action space of ``agent``: Box(-1, 1, (2,), float32)."""
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        check_reset_arguments(seed, options)
        self.core.reset(seed=seed)
        self.agents = list(self.possible_agents)
        obs = {a: self.core.observe(a) for a in self.agents}
        infos = {a: self.core.agent_info(a) for a in self.agents}
        return obs, infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        rewards, terms, infos = self.core.step(actions)
        trunc = self.core.episode.cycle >= self.max_cycles
        truncs = {a: trunc and not terms[a] for a in self.agents}
        obs = {a: self.core.observe(a) for a in self.agents}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        return self.core.state()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """``rgb_array``: the current frame, (H, W, 3) uint8 (:mod:`lsrc_env.env.render`).
        ``human``: show it in a window, at most ``metadata["render_fps"]`` frames per second
        (sim time; no window without a display: a warning, once), and return None. Without a
        render mode: a UserWarning and None.

        Args:
            mode: None, or the env's own ``render_mode`` (the old ``render(mode)`` call that
                RLlib's ``ParallelPettingZooEnv.render()`` makes); the mode is chosen when
                the env is made and cannot change here.

        Raises:
            ValueError: ``mode`` is another mode than the env's ``render_mode``.
        """
        if mode is not None and mode != self.render_mode:
            raise ValueError(f"render(mode={mode!r}) differs from this env's render_mode "
                             f"{self.render_mode!r}; the mode is set when the env is made "
                             f"(render_mode={mode!r})")
        if self.render_mode is None:
            warn_no_render_mode(type(self).__name__)
            return None
        if self._viewer is None:
            self._viewer = Viewer(self.render_mode, self.metadata["render_fps"],
                                  title="scout_rover_v0")
        return self._viewer.render(self.core)

    def close(self) -> None:
        """Close the ``human`` window, if one is open."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def estimated_maps(self, agent: str):
        """What ``agent`` may know: the scout-built maps (and its own risk if a rover)."""
        return self.core.estimated_maps(agent)

    def episode_context(self, agent: str, seed: int | None = None):
        """What ``agent`` knows as the episode starts, for an agent's ``reset(context)``
        (:meth:`~lsrc_env.env.core.ScoutRoverCore.episode_context`)."""
        return self.core.episode_context(agent, seed)

    def observation_layout(self, agent: str):
        """Name, slice and shape of every block of ``agent``'s observation
        (:class:`~lsrc_env.env.observer.ObservationLayout`)."""
        return self.core.observation_layout(agent)

    def state_layout(self):
        """Name, slice and shape of every block of :meth:`state`."""
        return self.core.state_layout()

    def rover_log(self, rover: str):
        """The rover's :class:`~lsrc_env.env.types.RoverLog` (one row per step)."""
        return self.core.rover_state(rover).log

    def scout_log(self, scout: str):
        """The scout's :class:`~lsrc_env.env.types.ScoutLog`."""
        return self.core.scout_state(scout).log

    def footstep_log(self):
        """The team's :class:`~lsrc_env.env.types.FootstepLog` (every mapped footstep)."""
        return self.core.episode.footsteps


def check_reset_arguments(seed: Any, options: dict | None) -> None:
    """Raise on a seed that is not an int >= 0 (or None): a ``TypeError`` for another type,
    a ``ValueError`` for a negative int; warn on any reset option (the environment takes
    none: an unknown option is named, not silently ignored; PettingZoo's and Gymnasium's
    checkers pass options, so it is not an error)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
        raise TypeError(f"seed must be None or an int >= 0, got {shown(seed)}")
    if seed is not None and seed < 0:
        raise ValueError(f"seed must be None or an int >= 0, got {int(seed)}")
    if options:
        import warnings

        warnings.warn(f"reset() takes no options; ignoring {sorted(map(str, options))}",
                      UserWarning, stacklevel=3)


def parallel_env(config: Any = None, **kwargs) -> ScoutRoverParallelEnv:
    """The parallel environment; arguments as in the module docstring (``config`` may be a
    shipped config's name: ``parallel_env("ames_lhs1")``)."""
    return ScoutRoverParallelEnv(config, **kwargs)


class _CheckedAEC(parallel_to_aec_wrapper):
    """PettingZoo's AEC view of the parallel env, checking each action when it is given
    (the plain wrapper holds the actions until the last agent of the cycle has acted, so a
    bad first action would only be refused, under another agent's turn, at the end)."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            self.env.core.check_action(agent, action)
        elif action is not None:
            raise ValueError(f"{agent} has finished: its action must be None, got "
                             f"{shown(action)}")
        super().step(action)


def raw_env(config: Any = None, **kwargs):
    """The AEC environment (agents act in turn; steps once all live agents have acted).
    Each action is checked when it is given (TypeError / ValueError as the parallel env's
    ``step``)."""
    return OrderEnforcingWrapper(_CheckedAEC(ScoutRoverParallelEnv(config, **kwargs)))


env = raw_env

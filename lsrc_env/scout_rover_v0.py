"""Scout-rover cooperation on a regolith field (PettingZoo, version 0).

| Property | Value |
|---|---|
| Import | ``from lsrc_env import scout_rover_v0`` |
| API | Parallel (``parallel_env``) and AEC (``env``, ``raw_env``) |
| Agents | ``scout_0 … scout_{S-1}``, ``rover_0 … rover_{R-1}`` (S, R: config) |
| Action space (every agent) | ``Box(-1, 1, (2,), float32)``: normalised (vx, vy) |
| Scout observation | ``Box(-1, 1, (5 + 4·k²,), float32)`` |
| Rover observation | ``Box(-1, 1, (7 + 4·k²,), float32)`` |
| Shared observation | ``Box(-1, 1, (10 + 4·k²,), float32)``, every agent (``layout: shared``) |
| Route-aware | scout ``(11 + 5·k²,)``, shared ``(16 + 5·k²,)`` (``route_aware=True``) |
| State | ``Box(-1, 1, (5·(S+R) + 4·G,), float32)``, G = map cells |
| Render modes | ``rgb_array`` (uint8 H×W×3), ``human``; ``render_fps`` = 1 / ``limits.dt_s`` |

**Description.** A legged scout walks ahead of rovers and measures regolith strength α_z with
every footstep (simulated force-depth trace at the true field, least-squares α̂_z and R²).
Measurements update, exactly and incrementally, Gaussian-process kriging maps of strength
(mean, latent std) and model fitness (R²). Each rover's locomotion model (RHex rotary
walking, wheeled RFT) turns the *estimated* maps into slip, speed and P(stuck) maps. Rovers
move as the *true* ground lets them: a rover's velocity is its command reduced by its
model's slip at the true strength under it, so a bad plan really strands a rover.

**Observation layout.** Scout: ``[x, y, vx, vy, budget_left]`` then four k×k egocentric map
windows (k = ``observation.window_cells``, map cells of ``map.resolution_m``), channel-major:
strength mean (log10 α over [-2, 2] mapped to [-1, 1]), latent std / √C, fitness R², and the
worst rover's P(stuck). Rover: ``[x, y, vx, vy, goal_dx, goal_dy, goals_left]`` then the same
windows with its own P(stuck) as the fourth channel. Positions are normalised by the field
half-extent, velocities by the agent's top speed, goal vectors by the field diagonal. Outside
the field the windows read the prior strength, full uncertainty, fitness 1 and P(stuck) 1.
Every entry comes from the scout-built maps; none from the true field.

**Shared layout** (``observation.layout: shared``, or ``obs_layout="shared"``): every agent's
observation has one layout, for parameter-sharing policies (SuperSuit, RLlib, TorchRL):
``[is_scout, is_rover, x, y, vx, vy, budget_left, goal_dx, goal_dy, goals_left]`` then the
same four windows; a role's missing entries are 0 (``budget_left`` for rovers, the goal
entries for scouts). ``env.observation_layout(agent)`` names the blocks in either layout.

**Route-aware scouts** (``observation.route_aware: true``, or ``route_aware=True``; off by
default): a scout's header gains ``route_dx, route_dy, scout_dx, scout_dy, rover_dx,
rover_dy`` (the offsets to the nearest unmapped stretch of a rover route, the nearest other
scout and the nearest rover, by the field diagonal; 0 when there is none) and its windows a
fifth, ``map/route`` (the std channel inside a corridor around each rover's current route, 0
elsewhere). A rover's route is the plan it follows (``env.core.set_plan``) from its nearest
vertex on, or else the straight line from the rover through its remaining goals. In the
shared layout every agent carries these blocks, 0 for rovers.

**Actions.** ``(vx, vy)`` in [-1, 1]², the norm clipped to 1, times the agent's top speed
(scout: its gait's speed; rover: its model's zero-slip speed). A live agent without an
action, an action of another shape, or a NaN/inf action raises ``ValueError``.

**Rewards** (weights in ``rewards``). Scout: ``w_info`` × percent of route-weighted map
variance removed this step (cells near the rovers' start→goal routes count 1 + ``w_route``
times more; a team reward, every scout receives it) minus ``w_effort``·|a|², minus
``w_out_of_bounds`` when its command points out of the field. Rover: ``w_progress`` × metres
gained toward its goal, ``w_science`` per goal reached, minus ``w_risk`` × estimated
P(stuck) under it per second, minus ``w_stuck`` once when immobilised.

**Termination.** A scout terminates when its walking budget is spent; a rover when it is
immobilised (drove less than ``limits.stuck_min_progress_m`` in total over the last
``limits.stuck_window_s`` while commanded at ≥ half speed on average, counting only the part
of the command the field edge allows) or has reached all its goals. Every agent is truncated
at ``max_cycles``.

**Arguments** of ``env``, ``parallel_env`` and ``raw_env``:

- ``config`` (also positional): an :class:`~lsrc_env.config.EnvConfig`, a dict, a YAML path,
  or the name of a shipped config (``"white_sands"``, ``"ames_lhs1"``, ``"ames_chrono"``,
  ``"procedural"``); None is the shipped ``white_sands`` config.
- ``max_cycles``: episode length in steps (overrides ``limits.max_cycles``; an int).
- Flat keywords (MPE2 style) for the common changes, validated like the config:
  ``n_scouts``, ``n_rovers`` (new agents copy the first), ``rover`` (the type of every
  rover), ``payload_kg`` (of every rover), ``width_m``, ``height_m`` (the procedural field),
  ``obs_layout`` (``"per_role"`` or ``"shared"``: ``observation.layout``), ``route_aware``
  (a bool: ``observation.route_aware``).
- ``render_mode``: None, ``"rgb_array"`` or ``"human"``.
- ``overrides``: nested dict merged into the config, e.g.
  ``{"scenario": {"name": "ames_lhs1"}, "rovers": [{"type": "rhex", "payload_kg": 40}]}``.
- ``field_generator``: a callable ``rng -> RegolithField`` drawing each episode's true field
  (Jumanji style); None uses the configured scenario. Must be picklable for pickling.

Deterministic under ``reset(seed=...)`` over whole episodes; picklable (``EzPickle``).
``reset`` takes no options (any given is ignored with a ``UserWarning`` naming it).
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
from lsrc_env.errors import shown
from lsrc_env.render import SimTimeMetadata, Viewer, warn_no_render_mode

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
                 route_aware: bool | None = None) -> None:
        keywords = dict(n_scouts=n_scouts, n_rovers=n_rovers, rover=rover,
                        payload_kg=payload_kg, width_m=width_m, height_m=height_m,
                        route_aware=route_aware)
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
        trunc = self.core.cycle >= self.max_cycles
        truncs = {a: trunc and not terms[a] for a in self.agents}
        obs = {a: self.core.observe(a) for a in self.agents}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        return self.core.state()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """``rgb_array``: the current frame, (H, W, 3) uint8 (:mod:`lsrc_env.render`).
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

    def observation_layout(self, agent: str):
        """Name, slice and shape of every block of ``agent``'s observation
        (:class:`~lsrc_env.env.observer.ObservationLayout`)."""
        return self.core.observation_layout(agent)

    def state_layout(self):
        """Name, slice and shape of every block of :meth:`state`."""
        return self.core.state_layout()

    def rover_log(self, rover: str):
        """The rover's :class:`~lsrc_env.env.types.RoverLog` (one row per step)."""
        return self.core.rover_log(rover)

    def scout_log(self, scout: str):
        """The scout's :class:`~lsrc_env.env.types.ScoutLog`."""
        return self.core.scout_log(scout)

    def footstep_log(self):
        """The team's :class:`~lsrc_env.env.types.FootstepLog` (every mapped footstep)."""
        return self.core.footstep_log()


def check_reset_arguments(seed: Any, options: dict | None) -> None:
    """Raise on a seed that is not an int >= 0 (or None); warn on any reset option (the
    environment takes none: an unknown option is named, not silently ignored; PettingZoo's
    and Gymnasium's checkers pass options, so it is not an error)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or seed < 0):
        raise TypeError(f"seed must be None or an int >= 0, got {seed!r}")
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

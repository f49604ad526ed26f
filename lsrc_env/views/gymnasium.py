"""Single-agent Gymnasium views of the scout-rover world (registered by ``import lsrc_env``).

| Id | Agent | Observation (float32) |
|---|---|---|
| ``lsrc/ScoutCoverage-v0`` | one scout, virtual rovers | ``Box(-1, 1, (5 + 4·k²,))`` (†) |
| ``lsrc/RoverNav-v0`` | one rover on a scouted map | ``Box(-1, 1, (7 + 4·k²,))`` |

(†) ``(11 + 5·k²,)`` with ``route_aware=True`` (the route-aware scout observation).

Actions of both: ``Box(-1, 1, (2,), float32)``, normalised (vx, vy).

Both wrap :class:`~lsrc_env.env.core.ScoutRoverCore`; the observation layouts, action
scaling, rewards and physics are those of ``scout_rover_v0`` (see its module docstring).

**ScoutCoverage-v0** (learning to scout). One scout (the config's first) walks the field; the
configured rovers are *virtual*: their starts and goals define the routes that weight the
reward, and their risk maps fill the scout's fourth observation channel, but they do not move.
Reward: informative coverage, ``w_info`` × percent of the route-weighted map variance removed
this step, minus ``w_effort``·|a|² and ``w_out_of_bounds`` for commands out of the field.
Terminates when the walking budget is spent; truncated at ``max_episode_steps``. Small and
picklable, for vectorised training (``SubprocVecEnv``); many fields in one process:
:class:`lsrc_env.views.vector.ScoutCoverageVectorEnv`.

**RoverNav-v0** (learning to drive). At reset a scripted boustrophedon scout (lanes
``survey_lane_spacing_m`` apart, default 1 m, over ``survey_region``, default the field inset
by 0.25 m) maps the field in one exact batch update (:meth:`ScoutRoverCore.survey`, no per-step
overhead), within its budget; then one rover (the config's first) drives to its goals on the
scouted maps, moving as the TRUE ground lets it. Reward: the rover reward of
``scout_rover_v0`` (progress, science per goal, risk, immobilisation). Terminates when the
rover is immobilised or has reached every goal; truncated at ``max_episode_steps``.

**Arguments** (also through ``gymnasium.make(id, ...)``): ``config`` (EnvConfig, dict, YAML
path, a shipped config's name, or None: ``white_sands``), ``overrides`` (nested dict), the
flat keywords ``rover``, ``payload_kg``, ``width_m``, ``height_m`` (as ``scout_rover_v0``;
ScoutCoverage also ``route_aware``: the route-aware scout observation, its virtual rovers'
start→goal lines the routes),
``max_episode_steps`` (overrides ``limits.max_cycles``; ``gymnasium.make`` consumes this
keyword itself and adds a ``TimeLimit``), ``render_mode`` (None or ``"rgb_array"``; the
views' ``render_fps`` is their sim time, 1 / ``limits.dt_s``), ``field_generator`` (a
callable ``rng -> RegolithField``, e.g. a procedural curriculum; None:
the configured scenario);
RoverNav also ``survey_lane_spacing_m`` and ``survey_region`` ((xmin, xmax, ymin, ymax) m).
Deterministic under ``reset(seed=...)``: the episode seed is drawn from the view's
``np_random``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from lsrc_env.config import (
    EnvConfig,
    LimitsConfig,
    RoverConfig,
    ScoutConfig,
    keyword_overrides,
    merge,
    merge_overrides,
    resolve_config,
)
from lsrc_env.env.core import ScoutRoverCore, StepPlan
from lsrc_env.env.render import SimTimeMetadata, Viewer, warn_no_render_mode
from lsrc_env.errors import format_extent
from lsrc_env.planning.coverage import DEFAULT_LANE_SPACING_M, boustrophedon_waypoints, inset_region
from lsrc_env.views.pettingzoo import check_reset_arguments

__all__ = ["RoverNavEnv", "ScoutCoverageEnv"]


def _single_agent_config(config: Any, overrides: dict | None, max_episode_steps: int | None,
                         rover: bool, keywords: dict) -> EnvConfig:
    """The config with only its first scout (and, for ``rover``, only its first rover), the
    flat ``keywords`` (``rover``, ``payload_kg``, ``width_m``, ``height_m``) applied."""
    cfg = resolve_config(config, overrides)
    flat = keyword_overrides(cfg, max_cycles=max_episode_steps, **keywords)
    if flat:
        cfg = merge(cfg, flat, source="<keyword arguments>")
    scout = cfg.scouts[0] if cfg.scouts else ScoutConfig()
    keep: dict[str, Any] = {"scouts": [scout.model_dump()]}
    if rover:
        keep["rovers"] = [(cfg.rovers[0] if cfg.rovers else RoverConfig()).model_dump()]
    return merge_overrides(cfg, keep)


class _CoreView(gym.Env, EzPickle):
    """A single-agent view of a :class:`ScoutRoverCore` (shared reset/step plumbing)."""

    # render_fps is the sim time of the instance's config, 1 / limits.dt_s.
    metadata = SimTimeMetadata(LimitsConfig().dt_s, render_modes=["rgb_array"])
    _viewer: Viewer | None = None  # made on the first render()
    _agent: str

    def __init__(self, core: ScoutRoverCore, agent: str, render_mode: str | None) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.core = core
        self.agent = agent
        self.render_mode = render_mode
        self.max_episode_steps = core.cfg.limits.max_cycles
        self.observation_space = spaces.Box(-1.0, 1.0, (core.obs_size(agent),),
                                            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

    def _pickled_core(self, config: Any, overrides: dict | None, max_episode_steps: int | None,
                      render_mode: str | None, field_generator: Any, rover: bool,
                      keywords: dict, view_kwargs: dict | None = None,
                      **core_kwargs: Any) -> ScoutRoverCore:
        """Record the view's constructor arguments for pickling (EzPickle; ``keywords``: the
        flat config keywords, ``view_kwargs``: the view's own) and build its core on the
        single-agent config (``rover``: keep the first rover too)."""
        EzPickle.__init__(self, config=config, overrides=overrides,
                          max_episode_steps=max_episode_steps, render_mode=render_mode,
                          field_generator=field_generator, **keywords, **(view_kwargs or {}))
        cfg = _single_agent_config(config, overrides, max_episode_steps, rover, keywords)
        return ScoutRoverCore(cfg, field_generator=field_generator, **core_kwargs)

    def __deepcopy__(self, memo: dict):
        """An independent copy of the current episode (as the PettingZoo env; pickling
        instead rebuilds the view from its constructor arguments, as EzPickle does)."""
        import copy

        new = object.__new__(type(self))
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            setattr(new, k, copy.deepcopy(v, memo))
        return new

    def start_episode(self, seed: int | None) -> None:
        """:meth:`reset` without building the observation and info: seeds the view's
        ``np_random`` (Gymnasium's convention) and starts the core's episode from it (and,
        for RoverNav, scouts the field). ``reset`` is this, then ``core.observe`` and
        ``core.agent_info`` of :attr:`agent`."""
        super().reset(seed=seed)
        self.core.reset(seed=int(self.np_random.integers(2**63)))

    def _actions(self, action: Any) -> dict[str, Any]:
        return {self.agent: action}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_reset_arguments(seed, options)
        self.start_episode(seed)
        return self.core.observe(self.agent), self.core.agent_info(self.agent)

    def step(self, action):
        plan = self.begin_step(action)
        reward, terminated, truncated, info = self.end_step(
            plan, self.core.read_ground(plan.points_xy))
        return self.core.observe(self.agent), reward, terminated, truncated, info

    def begin_step(self, action) -> StepPlan:
        """The first half of :meth:`step` (:meth:`ScoutRoverCore.begin_step` of this agent's
        action); a batch of views (``lsrc_env.views.vector_loop``) reads the ground of every field
        at once between this and :meth:`end_step`."""
        if not self.core.alive(self.agent):
            raise RuntimeError("step() called on a finished episode; call reset() first")
        return self.core.begin_step(self._actions(action))

    def end_step(self, plan: StepPlan, ground) -> tuple[float, bool, bool, dict]:
        """The second half of :meth:`step` on ``ground`` (:meth:`ScoutRoverCore.read_ground`
        at ``plan.points_xy``): ``(reward, terminated, truncated, info)``, no observation."""
        rewards, terms, infos = self.core.end_step(plan, ground)
        terminated = bool(terms[self.agent])
        truncated = not terminated and self.core.episode.cycle >= self.max_episode_steps
        return float(rewards[self.agent]), terminated, truncated, infos[self.agent]

    def render(self) -> np.ndarray | None:
        """The current frame, (H, W, 3) uint8 (:mod:`lsrc_env.env.render`); without a render mode
        a UserWarning and None (Gymnasium's convention)."""
        if self.render_mode is None:
            warn_no_render_mode(type(self).__name__)
            return None
        if self._viewer is None:
            self._viewer = Viewer(self.render_mode, self.metadata["render_fps"],
                                  title=type(self).__name__)
        return self._viewer.render(self.core)

    def close(self) -> None:
        """Drop the renderer and its caches."""
        self._viewer = None
        super().close()


class ScoutCoverageEnv(_CoreView):
    """``lsrc/ScoutCoverage-v0``: one scout, informative-coverage reward (module docstring)."""

    def __init__(self, config: Any = None, overrides: dict | None = None,
                 max_episode_steps: int | None = None, render_mode: str | None = None,
                 field_generator: Any = None, *, rover: str | None = None,
                 payload_kg: float | None = None, width_m: float | None = None,
                 height_m: float | None = None, route_aware: bool | None = None) -> None:
        keywords = dict(rover=rover, payload_kg=payload_kg, width_m=width_m, height_m=height_m,
                        route_aware=route_aware)
        core = self._pickled_core(config, overrides, max_episode_steps, render_mode,
                                  field_generator, False, keywords, simulate_rovers=False)
        super().__init__(core, core.scout_names[0], render_mode)


class RoverNavEnv(_CoreView):
    """``lsrc/RoverNav-v0``: one rover on a map scouted at reset (module docstring)."""

    def __init__(self, config: Any = None, overrides: dict | None = None,
                 max_episode_steps: int | None = None, render_mode: str | None = None,
                 field_generator: Any = None,
                 survey_lane_spacing_m: float = DEFAULT_LANE_SPACING_M,
                 survey_region: Any = None, *, rover: str | None = None,
                 payload_kg: float | None = None, width_m: float | None = None,
                 height_m: float | None = None) -> None:
        keywords = dict(rover=rover, payload_kg=payload_kg, width_m=width_m, height_m=height_m)
        view_kwargs = dict(survey_lane_spacing_m=survey_lane_spacing_m,
                           survey_region=survey_region)
        # Checked now, not at the first reset.
        boustrophedon_waypoints(inset_region((0.0, 1.0, 0.0, 1.0), survey_region),
                                survey_lane_spacing_m)
        core = self._pickled_core(config, overrides, max_episode_steps, render_mode,
                                  field_generator, True, keywords, view_kwargs=view_kwargs)
        self._scout = core.scout_names[0]
        self.survey_lane_spacing_m = float(survey_lane_spacing_m)
        self.survey_region = survey_region
        super().__init__(core, core.rover_names[0], render_mode)

    def start_episode(self, seed: int | None) -> None:
        super().start_episode(seed)
        region = inset_region(self.core.extent, self.survey_region)
        xmin, xmax, ymin, ymax = self.core.extent
        if self.survey_region is not None and not (
                xmin <= region[0] and region[1] <= xmax and ymin <= region[2]
                and region[3] <= ymax):
            raise ValueError(f"survey_region {format_extent(region)} must lie on the field "
                             f"{format_extent(self.core.extent)}")
        self.core.survey(self._scout, boustrophedon_waypoints(region, self.survey_lane_spacing_m))

    def _actions(self, action: Any) -> dict[str, Any]:
        # The scout has finished its survey and stands still while the rover drives.
        acts = {self.agent: action}
        if self.core.alive(self._scout):
            acts[self._scout] = np.zeros(2)
        return acts

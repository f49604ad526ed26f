"""Many ``lsrc/ScoutCoverage-v0`` fields stepped together (Gymnasium vector API).

:class:`ScoutCoverageVectorEnv` is a :class:`gymnasium.vector.VectorEnv` of ``num_envs``
independent scout episodes, each on its own field: the observations, rewards, terminations,
truncations and infos of :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv`, batched. It is
a view of the batched engine (:class:`~lsrc_env.batched.BatchedScoutCoverage`): the state of
all fields is arrays with a leading field axis, and one step is one compiled or array call
per stage over every field (the walk, the ground read, the press and fit, the map update,
the layers, the rewards, the observation windows; ``docs/batched.md``), no Python loop over
the fields. ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` as
:class:`gymnasium.vector.SyncVectorEnv` does, and sub-env ``i`` seeded ``s`` is the episode
of ``ScoutCoverageEnv().reset(seed=s)``, so the batch equals a ``SyncVectorEnv`` of the
single env value for value (``tests/views/test_vector.py``), and a sub-env's values do not
depend on the others in its batch (``tests/batched/``).

The fields of one batch share one grid (a ``field_generator`` must draw fields of one size
and resolution; another grid is an error naming the sub-env). What the engine does not step
(route-aware observations, ``map.fit_every`` refits, registered reward terms beyond the
built-in ones) runs on the per-env fallback
(:class:`~lsrc_env.views.vector_loop.LoopScoutCoverageVectorEnv`, a loop over single envs):
``backend="auto"`` (the default) picks it for those configs, ``backend="loop"`` asks for it
(e.g. fields of different grids), ``backend="batched"`` refuses them. Actions ``(num_envs, 2)`` are
checked once for the batch (a NaN names the sub-envs); observations are one
``(num_envs, obs)`` float32 array, infos are arrays with ``_key`` masks, and autoreset
bookkeeping is array masks.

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
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from lsrc_env.batched.engine import BatchedScoutCoverage, check_seeds, scout_coverage_config
from lsrc_env.views.pettingzoo import check_reset_arguments
from lsrc_env.views.vector_loop import LoopScoutCoverageVectorEnv, check_not_ended

__all__ = ["BACKENDS", "ScoutCoverageVectorEnv"]

#: The vector env's backends (:class:`ScoutCoverageVectorEnv`'s ``backend``).
BACKENDS = ("auto", "batched", "loop", "batched-loop-maps", "torch")


def _host(x: Any) -> Any:
    """A torch tensor (the torch engine's outputs) as a numpy array; anything else as is."""
    return x.detach().cpu().numpy() if hasattr(x, "detach") else x


def _engine_supports(num_envs: Any = None, config: Any = None, overrides: dict | None = None,
                     max_episode_steps: int | None = None, field_generator: Any = None,
                     autoreset_mode: Any = None, route_aware: bool | None = None,
                     **_: Any) -> bool:
    """Whether the batched engine steps this config (a bad config is left to the engine's
    constructor to name)."""
    try:
        cfg = scout_coverage_config(config, overrides, max_episode_steps, route_aware)
    except Exception:  # noqa: BLE001 - the engine's constructor raises it with its message
        return True
    return BatchedScoutCoverage.unsupported(cfg) is None


class ScoutCoverageVectorEnv(VectorEnv):
    """``num_envs`` ScoutCoverage-v0 episodes stepped as one batch (module docstring).

    Args:
        num_envs: number of fields, >= 1.
        config, overrides, max_episode_steps, field_generator: as for
            :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` (every sub-env gets the same).
        autoreset_mode: an :class:`~gymnasium.vector.AutoresetMode` or its value
            (``"NextStep"``, ``"SameStep"``, ``"Disabled"``).
        route_aware: route-aware scout observations (``observation.route_aware``).
        backend: ``"auto"`` (the batched engine where it supports the config, else the
            per-env loop), ``"batched"``, ``"loop"``
            (:class:`~lsrc_env.views.vector_loop.LoopScoutCoverageVectorEnv`) or
            ``"batched-loop-maps"`` (the batched engine with one StrengthMapper per field,
            the single env's maps to the bit: a reference, a loop over fields) or
            ``"torch"`` (:class:`~lsrc_env.batched.torch_engine.TorchScoutCoverage` on
            ``device``, its outputs handed back as numpy arrays; within 1e-10 of the batched
            engine in float64).
        device, dtype: the torch engine's device (``"cpu"``, ``"cuda"``) and map dtype
            (``torch.float64`` default, or ``torch.float32``); only with ``backend="torch"``.

    Attributes:
        engine: the :class:`~lsrc_env.batched.BatchedScoutCoverage` it views.

    Raises:
        ValueError: ``num_envs`` < 1, an unknown autoreset mode, or an option the batched
            engine does not support (the error names it).
        TypeError: ``num_envs`` not an int.
        TooLargeError: the batch's estimated memory exceeds the limit.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __new__(cls, *args: Any, backend: str = "auto", **kwargs: Any):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
        if backend != "torch":
            for key in ("device", "dtype"):
                if kwargs.pop(key, None) is not None:
                    raise ValueError(f"{key}= is the torch engine's; pass backend='torch' "
                                     f"(got backend={backend!r})")
        if cls is ScoutCoverageVectorEnv and (backend == "loop" or (
                backend == "auto" and not _engine_supports(*args, **kwargs))):
            # Not an instance of cls, so Python does not call __init__ again.
            loop = object.__new__(LoopScoutCoverageVectorEnv)
            loop.__init__(*args, **kwargs)
            return loop
        return super().__new__(cls)

    def __init__(self, num_envs: int, config: Any = None, overrides: dict | None = None,
                 max_episode_steps: int | None = None, field_generator: Any = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 route_aware: bool | None = None, *, backend: str = "auto",
                 device: Any = None, dtype: Any = None) -> None:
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
        self.backend = "batched" if backend == "auto" else backend
        if backend == "torch":
            from lsrc_env.batched.torch_engine import TorchScoutCoverage, import_torch

            torch = import_torch()
            self.engine = TorchScoutCoverage(
                num_envs, config, overrides, max_episode_steps, field_generator, route_aware,
                device="cpu" if device is None else device,
                dtype=torch.float64 if dtype is None else dtype, noun="sub-env")
        else:
            self.engine = BatchedScoutCoverage(
                num_envs, config, overrides, max_episode_steps, field_generator, route_aware,
                maps="loop" if backend == "batched-loop-maps" else "batched",
                noun="sub-env")
        self.num_envs = self.engine.num_fields
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = spaces.Box(-1.0, 1.0, (self.engine.obs_size,),
                                                   dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._finished = np.zeros(self.num_envs, dtype=bool)  # ended on the last step
        self._reset_done = False

    @property
    def layout(self):
        """The named blocks of a sub-env's observation
        (:class:`~lsrc_env.env.observer.ObservationLayout`)."""
        return self.engine.layout

    def _infos(self, infos: dict[str, np.ndarray], present: np.ndarray) -> dict[str, Any]:
        """The engine's info arrays with ``_key`` masks (zeros where not ``present``), as
        :meth:`VectorEnv._add_info` builds them."""
        out: dict[str, Any] = {}
        if present.all():  # the engine's infos are fresh arrays: nothing to mask out
            for key, value in infos.items():
                out[key] = value
                out[f"_{key}"] = present.copy()
            return out
        for key, value in infos.items():
            out[key] = np.where(present, value, 0).astype(value.dtype)
            out[f"_{key}"] = present.copy()
        return out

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
        mask = self.engine.reset_mask(options)
        self.engine.reset_fields(np.flatnonzero(mask), seeds)
        self._finished[mask] = False
        self._reset_done = True
        infos = {k: _host(v) for k, v in self.engine.infos().items()}
        return _host(self.engine.observations).copy(), self._infos(infos, mask)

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
        engine, mode = self.engine, self.autoreset_mode
        acts = engine.check_actions(actions)
        check_not_ended(mode, self._finished)
        stepping = None
        if mode is AutoresetMode.NEXT_STEP and self._finished.any():
            engine.reset_fields(np.flatnonzero(self._finished))
            stepping = ~self._finished
        obs, rewards, terminations, truncations, infos = engine.step_checked(acts, stepping)
        obs, rewards, terminations, truncations = (_host(x) for x in (
            obs, rewards, terminations, truncations))
        infos = {k: _host(v) for k, v in infos.items()}
        finals: dict[str, Any] = {}
        ended = terminations | truncations
        if mode is AutoresetMode.SAME_STEP and ended.any():
            for i in np.flatnonzero(ended).tolist():
                finals = self._add_info(finals, {
                    "final_obs": obs[i].copy(),
                    "final_info": {k: v[i].item() for k, v in infos.items()}}, i)
            engine.reset_fields(np.flatnonzero(ended))
            infos = {k: _host(v) for k, v in engine.infos().items()}
        self._finished = ended if mode is not AutoresetMode.SAME_STEP else \
            np.zeros(self.num_envs, dtype=bool)
        present = np.ones(self.num_envs, dtype=bool)
        return (_host(engine.observations).copy(), rewards, terminations, truncations,
                {**self._infos(infos, present), **finals})

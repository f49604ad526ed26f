"""The batched ScoutCoverage engine: N fields stepped by one call, no Python loop over fields.

:class:`BatchedScoutCoverage` runs N independent ``lsrc/ScoutCoverage-v0`` episodes
(:class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv`'s semantics: one scout, the config's
first; virtual rovers whose start→goal routes weight the info reward and whose worst P(stuck)
fills the fourth window; the same observation layout, reward terms, terminations and infos)
with the state of all fields in arrays with a leading field axis (:class:`FieldState`).

One :meth:`~BatchedScoutCoverage.step`, each stage one compiled or array call over the fields:

1. the (N, 2) actions are checked once (shape, finite; errors name the fields) and each row
   is clipped to the unit disc;
2. every stepping scout walks (:func:`~lsrc_env.batched.kernels.step_scouts`), its
   footsteps appended to one flat list of the step's F footsteps, in field order;
3. the TRUE ground under all F footsteps, one bilinear read of the stack of fields
   (:meth:`~lsrc_env.env.ground.GroundStack.read`);
4. all F presses and fits (:func:`~lsrc_env.sensing.batched.press_and_fit`), their noise at
   each footstep's counter (:mod:`lsrc_env.random`), so a field's readings do not depend on
   its batch;
5. the footstep localisation of all F (:func:`~lsrc_env.env._scout_kernels.localise`);
6. the map update of the fields with footsteps (one call of the map backend,
   :mod:`lsrc_env.batched.maps`);
7. of the fields whose maps changed, every cell's variance
   (:func:`~lsrc_env.batched.kernels.refresh_var`) and its route-weighted sum, which the info
   reward differences;
8. the reward terms (``effort``, ``out_of_bounds``, ``info``) as (N,) arrays, in the
   config's summation order;
9. the observations into one (N, obs) float32 buffer
   (:func:`~lsrc_env.batched.kernels.observe_maps`: the windows' mean, std, fitness and their
   layers computed from the maps' weights for the k·k cells read, where the single env
   refreshes every cell of its grid: the same floats per cell; channel 0, the normalised
   log10 of the clamped mean, with numpy's ``log10`` of those cells; then P(stuck) of the
   worst virtual rover from the windows' mean and std with
   :func:`~lsrc_env.risk.maps.stuck_probability`). :meth:`BatchedScoutCoverage.field_maps`
   computes a field's whole maps and layers on demand;
10. terminations (budget spent) and truncations (``max_episode_steps``) as masks.

Resets (:meth:`~BatchedScoutCoverage.reset`) draw each reset field from the configured
scenario's generator (per-field Python: not the step path).

The **bit rule**: every stage does per field the floating-point operations of the single env
on that field (the same compiled kernels where they exist), sums are sequential per field and
the numpy calls between passes are elementwise, so field i of a batch of N is bit for bit the
same episode as field i alone, whatever the other fields do.

Not supported on the batched path (an error names the key): ``map.fit_every`` > 0, a
``reward_term`` registered beyond the built-in scout terms, fields of different grids in one
batch, rendering.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from lsrc_env.batched import kernels
from lsrc_env.batched.maps import BatchedMaps, LoopMaps, MapBackend, make_maps
from lsrc_env.batched.state import FieldState
from lsrc_env.config import EnvConfig, ScoutConfig, keyword_overrides, merge, merge_overrides
from lsrc_env.config import resolve_config as _resolve
from lsrc_env.env._layers import LOG_ALPHA_RANGE, refresh_layers, write_log_channel
from lsrc_env.env._scout_kernels import localise
from lsrc_env.env.dynamics import MIN_READING_NCM3
from lsrc_env.env.generator import ScenarioGenerator, episode_streams
from lsrc_env.env.ground import GroundStack
from lsrc_env.env.observer import ObservationLayout, Observer
from lsrc_env.env.reward import REWARD_TERMS, Reward, route_weights
from lsrc_env.errors import check_memory, format_bytes
from lsrc_env.mapping.maps import MapGrid
from lsrc_env.random import split_key
from lsrc_env.risk.maps import stuck_probability
from lsrc_env.robots import get_robot
from lsrc_env.sensing.batched import press_and_fit, press_parameters
from lsrc_env.sensing.footstep import GAITS, SPIRIT_TOE

__all__ = ["BUILT_IN_TERMS", "BatchedScoutCoverage", "check_field_actions", "check_reset_mask",
           "check_seeds", "scout_coverage_config"]

#: The scout reward terms the engine computes (any other registered term is refused).
BUILT_IN_TERMS = ("effort", "out_of_bounds", "info")
#: Info keys of a field and their dtypes (ScoutRoverCore.agent_info of a scout), before the
#: ``reward/<term>`` keys.
INFO_KEYS = {"walked_m": float, "footsteps": int, "budget_left_m": float}


def scout_coverage_config(config: Any = None, overrides: dict | None = None,
                          max_episode_steps: int | None = None,
                          route_aware: bool | None = None, **keywords: Any) -> EnvConfig:
    """The ScoutCoverage-v0 config: ``config`` with ``overrides`` and the flat keywords
    (``max_episode_steps``, ``route_aware``, ``rover``, ``payload_kg``, ``width_m``,
    ``height_m``) applied, and only its first scout (as
    :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` builds it)."""
    cfg = _resolve(config, overrides)
    flat = keyword_overrides(cfg, max_cycles=max_episode_steps, route_aware=route_aware,
                             **keywords)
    if flat:
        cfg = merge(cfg, flat, source="<keyword arguments>")
    scout = cfg.scouts[0] if cfg.scouts else ScoutConfig()
    return merge_overrides(cfg, {"scouts": [scout.model_dump()]})


def check_seeds(seed: Any, n: int, check) -> list[int | None]:
    """Per-field seeds from a vector ``reset(seed=...)``: None (every field continues its
    generator), an int s (field i gets s + i, as ``gymnasium.vector.SyncVectorEnv``) or a
    list of n ints/None; ``check(s)`` validates one."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        check(seed)
        return [int(seed) + i for i in range(n)]
    if not isinstance(seed, (list, tuple)):
        raise TypeError(f"seed must be None, an int or a list of {n} seeds, got "
                        f"{type(seed).__name__}")
    if len(seed) != n:
        raise ValueError(f"seed must be None, an int or a list of {n} seeds, got a list of "
                         f"{len(seed)}")
    for s in seed:
        check(s)
    return list(seed)


def check_reset_mask(options: dict | None, n: int, noun: str, stacklevel: int = 3
                     ) -> np.ndarray:
    """The fields (N,) bool a vector ``reset(options=...)`` selects: all without a
    ``reset_mask``; unknown options are warned about and ignored.

    Raises:
        TypeError: ``options`` not a dict or None.
        ValueError: a ``reset_mask`` that is not a bool array of shape (n,) or selects none.
    """
    if options is not None and not isinstance(options, dict):
        raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(map(str, set(options or ()) - {"reset_mask"}))
    if unknown:
        warnings.warn(f"reset() takes only the option 'reset_mask'; ignoring {unknown}",
                      UserWarning, stacklevel=stacklevel)
    if not options or "reset_mask" not in options:
        return np.ones(n, dtype=bool)
    mask = options["reset_mask"]
    if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
        raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape "
                         f"({n},), got {mask!r}")
    if not mask.any():
        raise ValueError(f"options['reset_mask'] must select at least one {noun}")
    return mask


def check_field_actions(actions: Any, n: int, noun: str) -> np.ndarray:
    """``actions`` of n fields as a contiguous float (n, 2) array: real numbers, shape
    (n, 2), finite (normalised vx, vy per field).

    Raises:
        TypeError: not real numbers (strings, bools, complex, ragged lists).
        ValueError: another shape, or NaN/inf (naming the fields, each called ``noun``).
    """
    what = f"a numeric ({n}, 2) array of real numbers (normalised vx, vy per field)"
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
    if acts.shape != (n, 2):
        raise ValueError(f"actions must have shape ({n}, 2) (normalised vx, vy per "
                         f"field), got shape {acts.shape}")
    finite = np.isfinite(acts).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise ValueError(f"actions must be finite; {noun}(s) {bad.tolist()} got "
                         f"{acts[bad].tolist()}")
    return np.ascontiguousarray(acts)


class BatchedScoutCoverage:
    """N ScoutCoverage-v0 episodes as arrays, stepped by one call (module docstring).

    Args:
        num_fields: N, >= 1.
        config, overrides, max_episode_steps, field_generator, route_aware: as for
            :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` (every field gets the same).
        maps: the map backend: ``"batched"`` (default,
            :class:`~lsrc_env.batched.maps.BatchedMaps`, one BatchedGP call per step) or
            ``"loop"`` (:class:`~lsrc_env.batched.maps.LoopMaps`, one StrengthMapper per
            field: the single env's maps to the bit, a Python loop over fields).
        noun: how errors name a field (``"field"``; the vector env says ``"sub-env"``).

    Attributes:
        cfg: the ScoutCoverage config. num_fields: N. layout: the observation's named
            blocks. obs_size: its length. state: the :class:`FieldState`.
        observations: (N, obs) float32, the batch's current observations (overwritten by
            every step and reset; copy to keep).

    Raises:
        ValueError: ``num_fields`` < 1, or an unsupported option (module docstring).
        TypeError: ``num_fields`` not an int.
        TooLargeError: the fields' estimated memory exceeds the limit
            (:func:`lsrc_env.errors.check_memory`), before anything is allocated.
    """

    def __init__(self, num_fields: int, config: Any = None, overrides: dict | None = None,
                 max_episode_steps: int | None = None, field_generator: Any = None,
                 route_aware: bool | None = None, *, maps: str = "batched",
                 noun: str = "field") -> None:
        if isinstance(num_fields, bool) or not isinstance(num_fields, (int, np.integer)):
            raise TypeError(f"num_fields must be an int, got {type(num_fields).__name__}")
        if num_fields < 1:
            raise ValueError(f"num_fields must be >= 1, got {num_fields}")
        self.noun = noun
        self.cfg = cfg = scout_coverage_config(config, overrides, max_episode_steps,
                                               route_aware)
        self._check_supported(cfg)
        n = self.num_fields = int(num_fields)
        self.max_episode_steps = cfg.limits.max_cycles
        scout = cfg.scouts[0]
        self.gait = gait = GAITS[scout.gait]
        robots = [get_robot(r.type) for r in cfg.rovers]
        self.rover_models = [b.risk_model(r.payload_kg) for b, r in zip(robots, cfg.rovers)]
        self.critical_alpha = np.unique([m.critical_alpha_ncm3 for m in self.rover_models])
        firm = 2.0 * max([m.critical_alpha_ncm3 for m in self.rover_models], default=0.0)
        self.generator = ScenarioGenerator(cfg, field_generator, firm)
        obs = cfg.observation
        self.window = k = obs.window_cells
        observer = Observer(k, [gait.speed_mps], [m.nominal_speed_mps for m in
                                                  self.rover_models], [], obs.layout)
        self.layout: ObservationLayout = observer.layout(True)
        self.obs_size = self.layout.size
        self._shared = obs.layout == "shared"
        self._head = self.layout["map/mean"].start
        reward = Reward(cfg.rewards, cfg.map.signal_var)
        self.term_names = reward.term_names("scout")
        self._scales = {t.name: s for t, s in reward.terms["scout"]}
        self._press = press_parameters(gait, SPIRIT_TOE)
        # The map grid of the first field (seed 0, as the single env builds its spaces): every
        # field of the batch must share it.
        probe = self.generator(*episode_streams(np.random.default_rng(0))[::2]).field
        m = cfg.map
        self.grid = MapGrid.from_extent(*probe.extent, m.resolution_m)
        self._field_shape = (probe.y_m.size, probe.x_m.size)
        self.capacity = int(scout.budget_m / gait.step_length_m) + 2
        if maps not in ("batched", "loop"):
            raise ValueError(f"maps must be 'batched' or 'loop', got {maps!r}")
        self.maps_kind = maps
        parts = self.estimate_parts()
        per_field = sum(parts.values()) / n
        factors = 2 * 8.0 * self.capacity * (self.capacity + 1) / 2  # BatchedGP's packed
        check_memory(sum(parts.values()),
                     f"{n if n < 10**6 else float(n):.6g} {noun}s "
                     f"({format_bytes(per_field)} per {noun}, of which the exact maps' two "
                     f"Cholesky factors for n_max = {self.capacity} footsteps (budget_m / "
                     f"step length) are {format_bytes(factors)})",
                     f"use fewer {noun}s (num_fields, num_envs), or a shorter budget_m "
                     f"(fewer footsteps per episode), or a coarser map.resolution_m or "
                     f"scenario.resolution_m")
        # Per field (one state row each): the scout's localisation σ, τ and speed (allocated
        # after the memory check: num_fields may be absurd).
        sigma, tau = scout.position_noise
        self._sigma, self._tau = np.full(n, float(sigma)), np.full(n, float(tau))
        self._speed = np.full(n, gait.speed_mps)
        self.state = FieldState.allocate(n, self.grid.shape, k, len(self.term_names))
        self.maps: MapBackend = self._make_maps(maps, n, self.grid, m, self.capacity)
        self.ground = GroundStack(n)
        self.observations = np.zeros((n, self.obs_size), dtype=np.float32)
        self._np_random: list[np.random.Generator | None] = [None] * n
        self._reset_done = np.zeros(n, dtype=bool)
        self._all = np.arange(n)
        self._extent = probe.extent  # the field's (the single env clamps to it)
        self._total = np.zeros(n)
        xmin, xmax, ymin, ymax = self._extent
        self._norm = np.array([0.5 * (xmin + xmax), 0.5 * (xmax - xmin), 0.5 * (ymin + ymax),
                               0.5 * (ymax - ymin), math.hypot(xmax - xmin, ymax - ymin)])
        per_step = int(gait.speed_mps * cfg.limits.dt_s / gait.step_length_m) + 2
        self._steps_cap = per_step
        self._buffers(n * per_step)
        self._mean_w = np.empty((n, k, k))
        self._std_w = np.empty((n, k, k))
        self._clamped_w = np.empty((n, k, k))
        self._cells = np.empty((n, 2), dtype=np.int64)
        self._wvar = np.empty((n, 1, 1))

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def unsupported(cfg: EnvConfig) -> str | None:
        """Why the engine does not step ``cfg`` (a message naming the option), or None."""
        if cfg.map.fit_every:
            return (f"map.fit_every = {cfg.map.fit_every}: the batched engine keeps the "
                    f"configured kernel (map.fit_every: 0); refitting per field is "
                    f"ScoutCoverageEnv's")
        if cfg.map.method != "exact":
            return (f"map.method: {cfg.map.method}: the batched engine maps exactly "
                    f"(BatchedGP); the local mapper runs on ScoutCoverageEnv (or the vector "
                    f"env's backend='loop')")
        if cfg.observation.route_aware:
            return ("observation.route_aware: the batched engine has no route observation "
                    "yet; use ScoutCoverageEnv (or the vector env's backend='loop')")
        obs = cfg.observation
        rover_entries = [name for name, on in (
            ("rover_guide", obs.rover_guide),
            ("rover_approach_m", obs.rover_approach_m is not None)) if on]
        if rover_entries and obs.layout == "shared":
            keys = " and ".join(f"observation.{n}" for n in rover_entries)
            return (f"{keys} with layout: shared: the batched engine has no rover entries "
                    f"in its scouts' shared header; use ScoutCoverageEnv (or the vector "
                    f"env's backend='loop')")
        extra = [name for name in REWARD_TERMS["scout"] if name not in BUILT_IN_TERMS]
        if extra:
            return (f"the scout reward terms {extra} are registered, and the batched engine "
                    f"computes only the built-in {list(BUILT_IN_TERMS)} (a term is a "
                    f"function of one episode's state); use ScoutCoverageEnv")
        if not cfg.scouts:
            return "ScoutCoverage needs a scout in the config"
        return None

    @classmethod
    def _check_supported(cls, cfg: EnvConfig) -> None:
        why = cls.unsupported(cfg)
        if why:
            raise ValueError(why)

    def _make_maps(self, kind: str, n: int, grid: MapGrid, map_config, capacity: int
                   ) -> MapBackend:
        """The map backend of ``kind`` (:func:`~lsrc_env.batched.maps.make_maps`; the torch
        engine's override keeps its maps on its device)."""
        return make_maps(kind, n, grid, map_config, capacity)

    def _buffers(self, cap: int) -> None:
        """Flat footstep arrays of one step for up to ``cap`` footsteps."""
        self._f_field = np.empty(cap, dtype=np.int64)
        self._f_x, self._f_y, self._f_walked = np.empty(cap), np.empty(cap), np.empty(cap)
        self._f_index = np.empty(cap, dtype=np.int64)

    def estimate_parts(self) -> dict[str, float]:
        """Memory the engine's arrays need with every field's maps full, by part [bytes]:
        ``state`` (:class:`FieldState`), ``ground`` (the stacked true fields, 3 float64 per
        field cell), ``maps`` (the map backend's ``estimate_bytes``: BatchedGP's factors,
        tables and grid state), ``buffers`` (observations, windows, step footsteps)."""
        n = self.num_fields
        ny, nx = self._field_shape
        backend = BatchedMaps if self.maps_kind == "batched" else LoopMaps
        per_step = int(self.gait.speed_mps * self.cfg.limits.dt_s / self.gait.step_length_m) + 2
        return {
            "state": FieldState.estimate_bytes(n, self.grid.shape, self.window,
                                               len(self.term_names)),
            "ground": 24.0 * n * ny * nx,
            "maps": backend.estimate_bytes(n, self.grid, self.cfg.map.prior_mean == "running",
                                           self.capacity),
            "buffers": n * (4.0 * self.obs_size + 24.0 * self.window**2 + 16.0
                            + 40.0 * per_step),
        }

    def estimate_bytes(self) -> float:
        """Memory the engine's arrays need with every field's maps full [bytes] (the sum of
        :meth:`estimate_parts`; checked against :func:`lsrc_env.errors.check_memory` before
        anything is allocated)."""
        return float(sum(self.estimate_parts().values()))

    def nbytes(self) -> int:
        """Bytes the engine's arrays hold now (state, ground stack, maps, buffers)."""
        cells = self.ground._cells
        own = (self.observations, self._mean_w, self._std_w, self._clamped_w, self._cells)
        return int(self.state.nbytes() + (0 if cells is None else cells.nbytes)
                   + self.maps.nbytes() + sum(a.nbytes for a in own))

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | list | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reset every field (or those of ``options["reset_mask"]``).

        Args:
            seed: None (each field continues its generator; fresh entropy the first time),
                an int ``s`` (field i gets ``s + i``) or a list of N ints/None. Field i
                seeded s is the episode of ``ScoutCoverageEnv().reset(seed=s)``.
            options: ``{"reset_mask": bool (N,)}``: only those fields (the others keep their
                state and observation).

        Returns:
            ``(observations (N, obs), infos)``: the observation buffer and the info arrays
            (the fields not reset hold their current values).
        """
        from lsrc_env.views.pettingzoo import check_reset_arguments

        seeds = check_seeds(seed, self.num_fields, lambda s: check_reset_arguments(s, None))
        mask = self.reset_mask(options)
        self.reset_fields(np.flatnonzero(mask), seeds)
        return self.observations, self.infos()

    def reset_mask(self, options: dict | None) -> np.ndarray:
        """The fields a reset's ``options`` select (all without a ``reset_mask``)."""
        return check_reset_mask(options, self.num_fields, self.noun, stacklevel=4)

    def reset_fields(self, fields: np.ndarray, seeds: list | None = None) -> None:
        """Start new episodes in ``fields`` (indices); ``seeds[i]`` for field i (None or
        absent: continue its generator)."""
        fields = np.asarray(fields, dtype=np.int64)
        for i in fields.tolist():
            self._reset_field(i, None if seeds is None else seeds[i])
        self._refresh(fields)
        self._observe(fields)

    def _reset_field(self, i: int, seed: int | None) -> None:
        """Field ``i``'s new episode, drawn as ``ScoutCoverageEnv.reset(seed)`` draws it."""
        if seed is not None or self._np_random[i] is None:
            self._np_random[i], _ = seeding.np_random(seed)
        master = np.random.default_rng(int(self._np_random[i].integers(2**63)))
        field_rng, key, spawn_rng = episode_streams(master)
        start = self.generator(field_rng, spawn_rng)
        field, cfg, st = start.field, self.cfg, self.state
        self.ground.load(i, field)
        grid = MapGrid.from_extent(*field.extent, cfg.map.resolution_m)
        if not (self.ground.stacked(i) and np.array_equal(grid.x_m, self.grid.x_m)
                and np.array_equal(grid.y_m, self.grid.y_m)):
            raise ValueError(
                f"{self.noun} {i}'s field is {field.x_m.size} x {field.y_m.size} cells over "
                f"{field.extent}, the batch's {self._field_shape[1]} x {self._field_shape[0]} "
                f"over {self._extent}: the batched engine steps fields of one grid (a "
                f"field_generator must draw fields of one size and resolution; "
                f"ScoutCoverageVectorEnv(..., backend='loop') steps fields of any grid)")
        m = cfg.map
        self.maps.reset(i, field.prior_mean_ncm3 if m.prior_mean == "scenario"
                        else m.prior_mean)
        routes = [np.vstack([p, start.goals_xy]) for p in start.rover_starts]
        w = route_weights(self.grid.xy, routes, cfg.rewards.scout.w_route)
        st.route_weight[i] = w
        st.route_norm[i] = m.signal_var * float(w.sum())
        st.pos_m[i] = start.scout_starts[0]
        st.vel_mps[i] = st.command[i] = st.error_m[i] = 0.0
        st.walked_m[i] = st.to_next_m[i] = st.t_s[i] = st.error_walked_m[i] = 0.0
        st.budget_m[i] = cfg.scouts[0].budget_m
        st.footsteps[i] = st.cycle[i] = 0
        st.done[i] = st.off_field[i] = False
        st.key0[i], st.key1[i] = split_key(key)
        st.nugget[i] = float(field.meta.get("nugget_sigma_log", 0.0))
        st.terms[:, i] = 0.0
        p = self.window // 2
        ny, nx = self.grid.shape
        st.layers[i] = 1.0
        st.layers[i, 3, p:p + ny, p:p + nx] = 0.0  # no rovers: nothing to get stuck on
        st.mean_p[i] = -np.inf
        st.std_p[i] = 1.0
        st.border_prior[i] = np.nan
        self._reset_done[i] = True

    # ------------------------------------------------------------------ step
    def check_actions(self, actions: Any) -> np.ndarray:
        """``actions`` as a float (N, 2) array (:func:`check_field_actions`)."""
        return check_field_actions(actions, self.num_fields, self.noun)

    def step(self, actions: Any, mask: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Step every field (or those of ``mask``) by its row of ``actions`` (N, 2).

        Returns:
            ``(observations (N, obs) float32, rewards (N,), terminated (N,), truncated (N,),
            infos)``: the observation buffer (overwritten by the next call), the fields not
            stepped reward 0, neither terminated nor truncated, their observation unchanged.

        Raises:
            TypeError, ValueError: bad actions (:meth:`check_actions`).
            RuntimeError: a field never reset, or stepped after its episode ended.
        """
        return self.step_checked(self.check_actions(actions), mask)

    def step_checked(self, acts: np.ndarray, mask: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                dict[str, np.ndarray]]:
        """:meth:`step` of actions :meth:`check_actions` has returned (a contiguous float
        (N, 2) array; the vector env checks them once, before its autoreset)."""
        st = self.state
        fields = self._all if mask is None else np.flatnonzero(mask)
        if not self._reset_done[fields].all():
            bad = fields[~self._reset_done[fields]]
            raise RuntimeError(f"step() called before reset() of {self.noun}(s) "
                               f"{bad.tolist()}")
        ended = self.finished()[fields]
        if ended.any():
            raise RuntimeError(f"step() called on finished episodes of {self.noun}(s) "
                               f"{fields[ended].tolist()}; reset them first")
        if fields.size * self._steps_cap > self._f_x.size:
            self._buffers(fields.size * self._steps_cap)
        xmin, xmax, ymin, ymax = self._extent
        dt = self.cfg.limits.dt_s
        gait = self.gait
        f = kernels.step_scouts(fields, acts, st.pos_m, st.vel_mps, st.walked_m, st.budget_m,
                                st.to_next_m, st.footsteps, st.done, st.off_field, st.command,
                                gait.step_length_m, gait.speed_mps, dt, xmin, xmax, ymin, ymax,
                                self._f_field, self._f_x, self._f_y, self._f_walked,
                                self._f_index)
        st.t_s[fields] += dt
        st.cycle[fields] += 1
        before = st.weighted_var.copy()
        changed = np.empty(0, dtype=np.int64)
        if f:
            changed = self._measure_and_map(f)
        self._rewards(fields, changed, before)
        self._observe(fields)
        rewards = np.zeros(self.num_fields)
        rewards[fields] = self._total[fields]
        terminated = np.zeros(self.num_fields, dtype=bool)
        truncated = np.zeros(self.num_fields, dtype=bool)
        terminated[fields] = st.done[fields]
        truncated[fields] = ~st.done[fields] & (st.cycle[fields] >= self.max_episode_steps)
        return self.observations, rewards, terminated, truncated, self.infos()

    def _measure_and_map(self, f: int) -> np.ndarray:
        """Measure the step's ``f`` footsteps and map them; returns the changed fields."""
        st = self.state
        field = self._f_field[:f]
        x, y, walked, index = (self._f_x[:f], self._f_y[:f], self._f_walked[:f],
                               self._f_index[:f])
        xy = np.stack([x, y], axis=1)
        ground = self.ground.read(xy, field)
        k0, k1 = st.key0[field], st.key1[field]
        lane = np.zeros(f, dtype=np.int64)
        alpha, r2 = press_and_fit(np.ascontiguousarray(ground[:, 0]),
                                  np.ascontiguousarray(ground[:, 1]),
                                  np.ascontiguousarray(ground[:, 2]), k0, k1, index, lane,
                                  st.nugget[field], self._press, MIN_READING_NCM3)
        believed = np.empty((f, 2))
        # One state row per field: owner = field, the counters' lane 0 (one scout).
        localise(x, y, walked, index, field, lane, k0, k1, self._sigma, self._tau,
                 self._speed, st.error_m, st.error_walked_m, believed)
        changed = self.maps.update(field, believed, alpha, r2)
        self._refresh(changed)
        return changed

    def _refresh(self, fields: np.ndarray) -> None:
        """The layers of ``fields`` from their maps (``TeamBelief.refresh`` of each)."""
        if not fields.size:
            return
        st, maps = self.state, self.maps
        lo, hi = LOG_ALPHA_RANGE
        prior = maps.prior_alpha[fields]
        prior = np.where(np.isfinite(prior), prior, 1.0)  # TeamBelief.prior_value
        moved = prior != st.border_prior[fields]
        if moved.any():
            # normalised_log_alpha of each moved prior, its border filled (channel 0 of the
            # interior is rewritten below).
            log_prior = np.minimum(np.maximum(prior[moved], 10.0**lo), 10.0**hi)
            np.log10(log_prior, out=log_prior)
            kernels.fill_border(fields[moved], log_prior, lo, hi, st.layers)
            st.border_prior[fields[moved]] = prior[moved]
        # Every cell's max(var, 0) (the info reward's sum) and the std > 0 flag; the mean,
        # std and fitness layers are computed for the windows a step reads (_observe).
        kernels.refresh_var(fields, maps.var_alpha, st.var, st.std_positive)
        # Σ w·max(var, 0) per field, the info reward's: matmul of stacked vectors is one
        # BLAS dot per field (the single env's ``w @ var``, the same floats). Over a quarter
        # of the fields, the dots of all N (a field's var is unchanged since its last dot,
        # so is its dot) cost less than gathering the changed rows.
        if 4 * fields.size >= self.num_fields:
            out = self._wvar
            np.matmul(st.route_weight[:, None, :], st.var[:, :, None], out=out)
            st.weighted_var[fields] = out[fields, 0, 0]
        else:
            w, var = st.route_weight[fields], st.var[fields]
            st.weighted_var[fields] = np.matmul(w[:, None, :], var[:, :, None])[:, 0, 0]

    def _rewards(self, fields: np.ndarray, changed: np.ndarray, before: np.ndarray) -> None:
        """The scaled reward terms of the stepped ``fields`` into ``state.terms`` and their
        totals into ``self._total`` (the config's term order)."""
        st = self.state
        c = st.command[fields]
        values = {"effort": -(c[:, 0] * c[:, 0] + c[:, 1] * c[:, 1]),
                  "out_of_bounds": -st.off_field[fields].astype(float)}
        info = np.zeros(self.num_fields)
        gain = before[changed] - st.weighted_var[changed]
        info[changed] = 100.0 * gain / st.route_norm[changed]
        values["info"] = info[fields]
        total = None
        for t, name in enumerate(self.term_names):
            part = self._scales[name] * values[name]
            st.terms[t, fields] = part
            total = part if total is None else total + part
        self._total[fields] = total

    def _observe(self, fields: np.ndarray) -> None:
        """The observations of ``fields`` into their rows of :attr:`observations`."""
        if not fields.size:
            return
        st, k, g = self.state, self.window, self.grid
        crit = self.critical_alpha
        channels = 3 if crit.size else 4
        (x0, y0), (dx, dy) = (g.x_m[0], g.y_m[0]), g.spacing_m
        ny, nx = g.shape
        n = fields.size
        mean_w, std_w = self._mean_w[:n], self._std_w[:n]
        maps, lo, hi = self.maps, *LOG_ALPHA_RANGE
        t = self._clamped_w[:n]
        kernels.observe_maps(fields, st.pos_m, st.vel_mps, st.walked_m, st.budget_m,
                             self._norm, self.gait.speed_mps, self._shared, float(x0),
                             float(y0), dx, dy, nx, ny, maps.w_alpha, maps.prior_alpha,
                             st.var, maps.w_fitness, maps.prior_fitness,
                             1.0 / math.sqrt(self.cfg.map.signal_var), lo, hi, st.layers, k,
                             channels, self._head, self.observations, mean_w, std_w, t,
                             self._cells[:n])
        # Channel 0 of the windows' map cells: numpy's log10 of the clamped mean (of a
        # contiguous array, as the single env takes it over its grid) and
        # write_log_channel's affine map, for the k·k cells read instead of every cell.
        # Border cells (mean −inf) keep the prior's value the kernel copied.
        np.log10(t, out=t)
        t -= lo
        t *= 2.0 / (hi - lo)
        t -= 1.0
        head = self.observations[fields, self._head:self._head + k * k]
        inside = np.isfinite(mean_w).reshape(n, k * k)
        self.observations[fields, self._head:self._head + k * k] = np.where(
            inside, t.reshape(n, k * k).astype(np.float32), head)
        if crit.size:
            # The worst virtual rover's P(stuck): rounding to float32 commutes with max.
            p = stuck_probability(mean_w, std_w, crit[:, None, None, None])
            start = self._head + 3 * k * k
            self.observations[fields, start:start + k * k] = p.max(axis=0).reshape(n, k * k)

    def field_maps(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Field ``i``'s whole maps as the single env holds them (copies, computed on
        demand: a step computes the mean, std and layers only for the windows it reads):
        the float64 mean [N/cm³] and latent std, each (ny, nx), and the padded float32
        observation layers (4, ny + k − 1, nx + k − 1), the floats of ``TeamBelief``'s
        ``mean_ncm3``, ``std_ncm3`` and ``padded`` (``refresh_layers``, numpy's ``log10``,
        ``write_log_channel``)."""
        st, maps, pad = self.state, self.maps, self.window // 2
        ny, nx = self.grid.shape
        lo, hi = LOG_ALPHA_RANGE
        mean, std = np.empty((ny, nx)), np.empty((ny, nx))
        var, clamped = np.empty(ny * nx), np.empty(ny * nx)
        layers = st.layers[i].copy()
        refresh_layers(maps.w_alpha[i], maps.var_alpha[i], float(maps.prior_alpha[i]),
                       maps.w_fitness[i], float(maps.prior_fitness[i]),
                       1.0 / math.sqrt(self.cfg.map.signal_var), lo, hi, mean, std, var,
                       clamped, layers, pad)
        np.log10(clamped, out=clamped)
        write_log_channel(clamped, lo, hi, layers, pad)
        return mean, std, layers

    # ------------------------------------------------------------------ results
    def finished(self) -> np.ndarray:
        """(N,) bool: the fields whose episode has ended (terminated or truncated)."""
        st = self.state
        return st.done | (st.cycle >= self.max_episode_steps)

    def infos(self) -> dict[str, np.ndarray]:
        """Every field's info as arrays (N,): ``walked_m``, ``footsteps``, ``budget_left_m``
        and ``reward/<term>`` of its last step (0 after a reset)."""
        st = self.state
        out = {"walked_m": st.walked_m.copy(), "footsteps": st.footsteps.copy(),
               "budget_left_m": st.budget_m - st.walked_m}
        for t, name in enumerate(self.term_names):
            out[f"reward/{name}"] = st.terms[t].copy()
        return out

    def __repr__(self) -> str:
        return (f"BatchedScoutCoverage(num_fields={self.num_fields}, "
                f"generator={self.generator!r}, maps={type(self.maps).__name__}, "
                f"grid={self.grid.shape[1]}x{self.grid.shape[0]})")

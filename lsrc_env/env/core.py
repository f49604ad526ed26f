"""The scout-rover world: one regolith field, scouts that measure it, rovers that cross it.

:class:`ScoutRoverCore` owns the episode state and the order of one step; the physics and
estimators it calls live in the pipeline packages (``terrain`` -> ``sensing`` -> ``mapping``
-> ``risk`` -> ``science``); it adds no physics of its own. The PettingZoo and Gymnasium
views (``lsrc_env.scout_rover_v0``, ``lsrc_env.gym_views``) wrap it.

One step of length ``dt_s``:

1. actions are validated (shape (2,), finite) and clipped to the unit disc;
2. each scout walks ``action * gait speed`` and measures at every footstep it passes (a
   simulated force-depth trace at the TRUE field, the estimator, then the exact incremental
   GP update of the strength and fitness maps);
3. if the maps changed, the observation layers are recomputed from the ESTIMATED mean and
   std (closed loop: the scout keeps mapping while rovers move); each rover's P(stuck) is
   evaluated where it is read (the agents' observation windows, the cell under a rover), and
   a rover's full risk maps (P(stuck), slip, speed, obstacles, torque) from the same maps
   when first read (:attr:`ScoutRoverCore.risk`);
4. each rover moves with its command reduced by the slip its locomotion model gives at the
   TRUE strength under it; sustained near-zero motion at a firm command is immobilisation;
5. rewards, terminations and observations.

Speed (``docs/notes/performance.md``, ``benchmarks/env_throughput.py``): per step the core
does the exact GP update of each footstep (both maps at once), one read of the true ground
for all footsteps and rovers (:class:`~lsrc_env.env.ground.GroundStack`), the rover models
in Python floats, P(stuck) only in the windows read, and window slices of preallocated
padded layers; everything else is computed when read.

Randomness: one ``numpy.random.SeedSequence`` per ``reset(seed=...)``, spawned into child
generators for the field, the sensor noise and the spawns/goals, so episodes are
reproducible to the bit. The field comes from a generator (``rng -> RegolithField``): the
configured scenario by default, or any callable passed as ``field_generator`` (Jumanji
style), e.g. a hand-built field for a test.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import ndtr

from lsrc_env.config import EnvConfig, config_from_dict, load_config, merge_overrides
from lsrc_env.env._layers import refresh_layers, write_log_channel
from lsrc_env.env.ground import GroundStack
from lsrc_env.env.state import RoverState, ScoutState
from lsrc_env.mapping.maps import MapGrid, StrengthMapper
from lsrc_env.risk.maps import RiskMaps, get_rover, risk_maps, stuck_probability
from lsrc_env.science import ScienceWeights, science_reward
from lsrc_env.sensing.footstep import GAITS, SPIRIT_TOE, measure_ground
from lsrc_env.terrain.fields import RegolithField

N_MAP_CHANNELS = 4  # strength mean, latent std, fitness, risk (own rover or worst rover)
_LOG_ALPHA_RANGE = (-2.0, 2.0)  # log10 N/cm³ range mapped onto [-1, 1] in observations
_ROUTE_WIDTH_M = 1.0  # Gaussian half-width of the band around a rover route (scout reward)
_EDGE_M = 1e-6  # agents stay this far inside the field edge

FieldGenerator = Callable[[np.random.Generator], RegolithField]


@dataclass(frozen=True)
class EstimatedMaps:
    """What a robot team can know at a moment: the scout-built maps and a rover's risk.

    Handed to baseline agents and planners; it never contains the true field.

    Attributes:
        x_m: (nx,) and y_m: (ny,) map cell centres.
        mean_ncm3, std_ncm3, fitness: (ny, nx) kriging maps (std is the latent std).
        slip, speed_mps, p_stuck: (ny, nx) the rover's predicted slip, speed and P(stuck),
            or None for a scout.
        obstacle: (ny, nx) bool, p_stuck above the configured threshold (None for a scout).
        n_measurements: footsteps behind the maps.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    mean_ncm3: np.ndarray
    std_ncm3: np.ndarray
    fitness: np.ndarray
    slip: np.ndarray | None
    speed_mps: np.ndarray | None
    p_stuck: np.ndarray | None
    obstacle: np.ndarray | None
    n_measurements: int


def resolve_config(config: EnvConfig | dict | str | None, overrides: dict | None) -> EnvConfig:
    """An :class:`EnvConfig` from a config object, a dict, a YAML path or None (defaults)."""
    if config is None:
        cfg = config_from_dict({})
    elif isinstance(config, EnvConfig):
        cfg = config
    elif isinstance(config, dict):
        cfg = config_from_dict(config)
    elif isinstance(config, (str, bytes)) or hasattr(config, "__fspath__"):
        cfg = load_config(config)
    else:
        raise TypeError(f"config must be an EnvConfig, dict, YAML path or None, got "
                        f"{type(config).__name__}")
    return merge_overrides(cfg, overrides) if overrides else cfg


def make_field(cfg: EnvConfig, rng: np.random.Generator) -> RegolithField:
    """The true field of the configured scenario (fine texture from ``rng``)."""
    from lsrc_env.terrain.scenarios import make_scenario

    sc = cfg.scenario
    if sc.name == "procedural":
        return procedural_generator(sc.procedural, sc.resolution_m or 0.1)(rng)
    return make_scenario(sc.name, rng=rng, resolution_m=sc.resolution_m)


def procedural_generator(pc, resolution_m: float):
    """The :mod:`lsrc_env.terrain.procedural` generator a ``ProceduralConfig`` describes."""
    from lsrc_env.terrain import procedural as P

    grid = P.GridSpec(pc.width_m, pc.height_m, resolution_m)
    if pc.kind == "grf":
        base = P.GaussianRandomField(grid, median_ncm3=pc.median_alpha_ncm3,
                                     sigma_log=pc.sigma_log, length_scale_m=pc.length_scale_m,
                                     name="procedural")
    else:
        base = P.CellPatchwork(grid, cell_size_m=pc.cell_size_m, name="procedural")
    layers = [P.SoftPockets(count=pc.soft_pockets, radius_m=tuple(pc.soft_radius_m),
                            alpha_ncm3=tuple(pc.soft_alpha_ncm3)),
              P.Crusts(count=pc.crusts)]
    if pc.elevation:
        layers.append(P.Elevation())
    return P.Layered(base, tuple(layers))


@dataclass
class _Footsteps:
    """Footstep measurements gathered during one step (or one survey), not yet mapped."""

    xy: list = field(default_factory=list)
    scout: list = field(default_factory=list)  # index of the scout that made each footstep
    alpha_ncm3: list = field(default_factory=list)
    r2: list = field(default_factory=list)
    walked_m: list = field(default_factory=list)  # scout odometer at each footstep


@dataclass
class StepPlan:
    """A step between :meth:`ScoutRoverCore.begin_step` and :meth:`ScoutRoverCore.end_step`.

    Attributes:
        live: agents alive before the step. acts: their validated actions (2,).
        rewards: rewards so far (the scouts' effort terms). steps: the footsteps walked.
        movers: indices of the rovers that move. points_xy: (F + R, 2) the F footsteps, then
            the R moving rovers: where the TRUE ground must be read.
    """

    live: list
    acts: dict
    rewards: dict
    steps: _Footsteps
    movers: list
    points_xy: np.ndarray


def _unit_disc(x: float, y: float) -> tuple[float, float]:
    """(x, y) clipped to [-1, 1]² and then to the unit disc, in Python floats.

    ``np.hypot`` rather than ``math.hypot``: they round differently in the last bit, and the
    norm decides the commanded velocity.
    """
    x, y = min(max(x, -1.0), 1.0), min(max(y, -1.0), 1.0)
    n = float(np.hypot(x, y))
    return (x / n, y / n) if n > 1.0 else (x, y)


def _point_segment_distance(p, a, b) -> float:
    """Distance from one point p (2,) to the segment a-b, in Python floats (per-step use)."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    denom = abx * abx + aby * aby
    t = 0.0 if denom == 0 else min(max(((p[0] - a[0]) * abx + (p[1] - a[1]) * aby) / denom,
                                       0.0), 1.0)
    return math.hypot(p[0] - a[0] - t * abx, p[1] - a[1] - t * aby)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p (G, 2) to the segment a-b."""
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(p)) if denom == 0 else np.clip((p - a) @ ab / denom, 0.0, 1.0)
    return np.hypot(*(p - (a + t[:, None] * ab)).T)


class ScoutRoverCore:
    """Episode state and step logic shared by the PettingZoo and Gymnasium views.

    The core is built in the seed-0 episode, so that spaces, ``observe``, ``state`` and
    rendering work before the first ``reset``; the first ``reset()`` without a seed still
    draws fresh OS entropy.

    Args:
        config: an :class:`~lsrc_env.config.EnvConfig`, a dict, a YAML path, or None.
        overrides: nested dict applied on top of ``config`` (re-validated).
        field_generator: callable ``rng -> RegolithField`` drawing the true field of each
            episode; None uses the configured scenario.
        simulate_rovers: False keeps the configured rovers *virtual*: their starts, goals
            and risk maps exist (routes weight the scout reward, the worst-rover risk is a
            scout channel) but they are not agents and never move.
    """

    def __init__(self, config: EnvConfig | dict | str | None = None,
                 overrides: dict | None = None, field_generator: FieldGenerator | None = None,
                 simulate_rovers: bool = True) -> None:
        if field_generator is not None and not callable(field_generator):
            raise TypeError(f"field_generator must be a callable rng -> RegolithField or "
                            f"None, got {type(field_generator).__name__}")
        self.cfg = resolve_config(config, overrides)
        self.field_generator = field_generator
        self.simulate_rovers = bool(simulate_rovers)
        self.scout_names = [f"scout_{i}" for i in range(len(self.cfg.scouts))]
        self.rover_names = ([f"rover_{i}" for i in range(len(self.cfg.rovers))]
                            if self.simulate_rovers else [])
        self.agent_names = self.scout_names + self.rover_names
        if not self.agent_names:
            raise ValueError("simulate_rovers=False needs at least one scout in the config")
        self.gaits = [GAITS[s.gait] for s in self.cfg.scouts]
        self.rover_models = [get_rover(r.type, payload_kg=r.payload_kg) for r in self.cfg.rovers]
        # Rovers of one type and payload share α*, hence P(stuck): computed once per value.
        self._critical_alpha, alpha_index = np.unique(
            [m.critical_alpha_ncm3 for m in self.rover_models], return_inverse=True)
        self._rover_alpha_index = alpha_index.tolist()  # ints: keys of the window cache
        self._v_max = [m.nominal_speed_mps for m in self.rover_models]
        # agent -> (is_scout, index): list.index() on every observe/info call adds up.
        self._index = {**{a: (True, i) for i, a in enumerate(self.scout_names)},
                       **{a: (False, i) for i, a in enumerate(self.rover_names)}}
        self.window = self.cfg.observation.window_cells
        self._ground = GroundStack(1)  # the episode's field, read in one call per step
        self._master: np.random.Generator | None = None
        self.reset(seed=0)
        self._master = None

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None) -> None:
        """Start an episode; the same ``seed`` gives the same episode for the same actions.

        ``seed=None`` continues the generator of the last seeded reset (fresh OS entropy on
        the first), so a seeded sequence of episodes repeats as a whole.
        """
        if seed is not None or self._master is None:
            self._master = np.random.default_rng(seed)
        ss = np.random.SeedSequence(self._master.integers(2**63))
        field_ss, sensor_ss, spawn_ss = ss.spawn(3)
        self.rng_sensor = np.random.default_rng(sensor_ss)
        rng_spawn = np.random.default_rng(spawn_ss)
        cfg = self.cfg
        rng_field = np.random.default_rng(field_ss)
        self.field = (make_field(cfg, rng_field) if self.field_generator is None
                      else self.field_generator(rng_field))
        if not isinstance(self.field, RegolithField):
            raise TypeError(f"field_generator must return a RegolithField, got "
                            f"{type(self.field).__name__}")
        self._ground.load(0, self.field)
        xmin, xmax, ymin, ymax = self._extent = self.field.extent
        # Observation normalisation: field centre, half-extent, diagonal.
        self._norm = (0.5 * (xmin + xmax), 0.5 * (xmax - xmin), 0.5 * (ymin + ymax),
                      0.5 * (ymax - ymin), math.hypot(xmax - xmin, ymax - ymin))
        self.grid = MapGrid.from_extent(xmin, xmax, ymin, ymax, cfg.map.resolution_m)
        self._alloc_layers()
        prior = cfg.map.prior_mean
        prior_mean = self.field.prior_mean_ncm3 if prior == "scenario" else prior
        self.mapper = StrengthMapper(
            self.grid, length_scale_m=cfg.map.length_scale_m, signal_var=cfg.map.signal_var,
            noise_var=cfg.map.noise_var, prior_mean=prior_mean,
        )
        self.t_s = 0.0
        self.cycle = 0
        self.footstep_times_s: list[float] = []
        self.scouts = [
            ScoutState(pos_m=self._spawn(s.start_xy, "scout_start_xy", i, rng_spawn),
                       budget_m=s.budget_m, step_length_m=self.gaits[i].step_length_m)
            for i, s in enumerate(cfg.scouts)
        ]
        starts = [self._spawn(r.start_xy, "start_xy", i, rng_spawn)
                  for i, r in enumerate(cfg.rovers)]
        goals = self._goals(starts, rng_spawn)
        self.routes_xy = [np.vstack([p, goals]) for p in starts]
        history_steps = max(1, round(cfg.limits.stuck_window_s / cfg.limits.dt_s))
        self.rovers = ([RoverState(pos_m=p, goals_xy=goals.copy(),
                                   history=deque(maxlen=history_steps)) for p in starts]
                       if self.simulate_rovers else [])
        for s in self.scouts:
            s.trail_xy.append(s.pos_m.copy())
        for r in self.rovers:
            r.trail.append((0.0, *r.pos_m, 0.0, 0.0))
        self._set_route_weights()
        self.slope_deg = self.field.slope_at(self.grid.xy).reshape(self.grid.shape)
        self._steep = self.slope_deg > cfg.risk.max_slope_deg
        self._maps_dirty = True
        self._refresh_maps()
        self._prev_goal_dist = [self._goal_distance(r) for r in self.rovers]

    def _spawn(self, xy, meta_key: str, i: int, rng: np.random.Generator) -> np.ndarray:
        """Configured start, else the scenario's intended start, else a random interior point."""
        xmin, xmax, ymin, ymax = self.field.extent
        if xy is not None:
            p = np.asarray(xy, dtype=float)
            if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
                raise ValueError(f"start_xy {list(p)} lies outside the field extent "
                                 f"{self.field.extent}")
            return p
        meta = self.field.meta.get(meta_key)
        if meta is not None:
            return np.asarray(meta, dtype=float).reshape(-1, 2)[i % len(np.atleast_2d(meta))]
        if meta_key == "scout_start_xy":
            # Scouts line up along the southern edge, the first in the south-west corner.
            frac = i / max(len(self.cfg.scouts) - 1, 1)
            return self._clamp(np.array([xmin + 0.5 + frac * (xmax - xmin - 1.0),
                                         ymin + 0.5]))[0]
        margin = 0.1 * min(xmax - xmin, ymax - ymin)
        return np.array([rng.uniform(xmin + margin, xmax - margin),
                         rng.uniform(ymin + margin, ymin + 0.3 * (ymax - ymin))])

    def _goals(self, starts: list[np.ndarray], rng: np.random.Generator) -> np.ndarray:
        """Science goals: configured, else a designed scenario's crust patches (a scenario with
        an intended ``start_xy``), else random firm cells.

        Random goals are drawn where the true strength is at least twice every rover's
        critical strength: the task generator makes sure a goal is worth reaching; the
        agents only ever learn the goal positions.
        """
        sci = self.cfg.science
        if sci.targets_xy is not None:
            return np.asarray(sci.targets_xy, dtype=float).reshape(-1, 2)
        meta = self.field.meta.get("crust_centres_xy")
        if meta is not None and len(meta) >= 1 and "start_xy" in self.field.meta:
            return np.asarray(meta, dtype=float).reshape(-1, 2)[: sci.n_targets]
        f = self.field
        firm = max([m.critical_alpha_ncm3 for m in self.rover_models], default=0.0) * 2.0
        yy, xx = np.meshgrid(f.y_m, f.x_m, indexing="ij")
        ok = f.alpha_ncm3 >= firm
        cand = np.column_stack([xx[ok], yy[ok]])
        if len(cand) == 0:
            cand = np.column_stack([xx.ravel(), yy.ravel()])
        goals: list[np.ndarray] = []
        for _ in range(sci.n_targets):
            away = np.ones(len(cand), dtype=bool)
            for g in goals + starts:
                away &= np.hypot(*(cand - g).T) >= sci.min_spacing_m
            pool = cand[away] if away.any() else cand
            goals.append(pool[rng.integers(len(pool))])
        return np.asarray(goals, dtype=float)

    def _set_route_weights(self) -> None:
        """The scout reward's cell weights and their normaliser (after the routes change)."""
        self._route_weight = self._route_weights()
        self._route_norm = self.cfg.map.signal_var * float(self._route_weight.sum())

    def _route_weights(self) -> np.ndarray:
        """Per-cell weight (G,) = 1 + w_route * closeness to the rovers' start->goal routes
        (``routes_xy``: simulated or virtual rovers)."""
        w = np.ones(self.grid.size)
        if not self.routes_xy:
            return w
        xy = self.grid.xy
        d = np.full(self.grid.size, np.inf)
        for route in self.routes_xy:
            for a, b in zip(route[:-1], route[1:]):
                d = np.minimum(d, _segment_distance(xy, a, b))
        return w + self.cfg.rewards.scout.w_route * np.exp(-0.5 * (d / _ROUTE_WIDTH_M) ** 2)

    def set_goals(self, rover: str, goals_xy) -> None:
        """Assign a rover new science goals (visited in order), e.g. from the science map."""
        if rover not in self.rover_names:
            raise KeyError(f"unknown rover {rover!r}; rovers are {self.rover_names}")
        goals = np.asarray(goals_xy, dtype=float)
        if goals.ndim != 2 or goals.shape[1] != 2 or len(goals) == 0 or not np.isfinite(
                goals).all():
            raise ValueError(f"goals_xy must be a finite (k >= 1, 2) array, got shape "
                             f"{goals.shape}")
        i = self.rover_names.index(rover)
        r = self.rovers[i]
        r.goals_xy = goals.copy()
        r.goal_idx = 0
        r.goal_times_s.clear()
        self.routes_xy[i] = np.vstack([r.pos_m, goals])
        self._set_route_weights()
        self._prev_goal_dist[i] = self._goal_distance(r)

    # ------------------------------------------------------------------ maps
    def _alloc_layers(self) -> None:
        """Observation layers padded by half a window, so a window is one slice.

        Outside the field the layers read the prior strength, full uncertainty, fitness 1
        and P(stuck) 1 (impassable); only the interior is rewritten when the maps change.
        The risk channel (3) is filled only when :meth:`state` reads it; observations take
        their P(stuck) windows from the padded float64 mean and std (:meth:`_risk_window`),
        whose border (mean −inf, std 1) gives P(stuck) 1.
        """
        p = self.window // 2
        ny, nx = self.grid.shape
        self._interior = (slice(p, p + ny), slice(p, p + nx))
        self._padded = np.ones((N_MAP_CHANNELS, ny + 2 * p, nx + 2 * p), dtype=np.float32)
        self._padded[(3, *self._interior)] = 0.0  # no rovers: nothing to get stuck on
        self._padded_mean = np.full((ny + 2 * p, nx + 2 * p), -np.inf)
        self._padded_std = np.ones((ny + 2 * p, nx + 2 * p))
        self._var = np.empty(ny * nx)  # max(var, 0) of the strength GP, what the reward reads
        self._log_mean = np.empty(ny * nx)  # scratch of the refresh: log10 of the clamped mean
        self._risk_windows: dict[tuple[int, int, int], np.ndarray] = {}
        self._state_risk_stale = True
        self._border_prior: float | None = None  # the prior the border of channel 0 holds
        # Cell lookup of a point: the map grid is uniform (MapGrid.from_extent).
        self._cell_origin = (float(self.grid.x_m[0]), float(self.grid.y_m[0]))
        self._cell_size = (float(self.grid.x_m[1] - self.grid.x_m[0]) if nx > 1 else 1.0,
                           float(self.grid.y_m[1] - self.grid.y_m[0]) if ny > 1 else 1.0)

    @property
    def _mean_ncm3(self) -> np.ndarray:
        """(ny, nx) view of the mean map behind the layers (a view, not an attribute: a deep
        copy of the core must keep it inside its own padded array)."""
        return self._padded_mean[self._interior]

    @property
    def _std_ncm3(self) -> np.ndarray:
        """(ny, nx) view of the latent std map behind the layers."""
        return self._padded_std[self._interior]

    def _cell_of(self, xy) -> tuple[int, int]:
        """``(iy, ix)`` of the map cell holding the point ``xy`` (2,) (clamped to the grid)."""
        ny, nx = self.grid.shape
        ix = round((float(xy[0]) - self._cell_origin[0]) / self._cell_size[0])
        iy = round((float(xy[1]) - self._cell_origin[1]) / self._cell_size[1])
        return min(max(iy, 0), ny - 1), min(max(ix, 0), nx - 1)

    def _normalised_log_alpha(self, alpha_ncm3):
        """log10 α over ``_LOG_ALPHA_RANGE`` onto [-1, 1] (ufuncs in place: runs per refresh)."""
        lo, hi = _LOG_ALPHA_RANGE
        out = np.maximum(alpha_ncm3, 10.0**lo, out=np.empty(np.shape(alpha_ncm3)))
        np.minimum(out, 10.0**hi, out=out)
        np.log10(out, out=out)
        out -= lo
        out *= 2.0 / (hi - lo)
        out -= 1.0
        return out

    def _refresh_maps(self) -> None:
        """Recompute map-derived layers after new measurements (closed loop).

        Per refresh the mean, std and fitness layers and nothing of P(stuck): Φ over every
        cell costs more than the rest of the refresh, and a step reads it only in the agents'
        windows (:meth:`_risk_window`, cached until the maps change; a rover's reward reads the
        centre of its own). :meth:`state` and :attr:`risk` compute it in full.
        """
        if not self._maps_dirty:
            return
        gp, fit = self.mapper.alpha_gp, self.mapper.fitness_gp
        prior = self._prior_value()
        if prior != self._border_prior:
            # The border reads the prior, which moves with a running prior mean (this fills
            # the interior of channel 0 too; the refresh below rewrites it).
            self._padded[0] = self._normalised_log_alpha(prior)
            self._border_prior = prior
        # Compiled passes (env/_layers.py): mean, std, max(var, 0), channels 1-2, then the
        # normalised log10 mean in channel 0.
        pad, log_mean = self.window // 2, self._log_mean
        self._std_positive = refresh_layers(
            *gp.grid_weights, gp.prior_mean_value, fit.grid_weights[0], fit.prior_mean_value,
            1.0 / math.sqrt(self.cfg.map.signal_var), *_LOG_ALPHA_RANGE, self._mean_ncm3,
            self._std_ncm3, self._var, log_mean, self._padded, pad)
        np.log10(log_mean, out=log_mean)
        write_log_channel(log_mean, *_LOG_ALPHA_RANGE, self._padded, pad)
        self._risk: list[RiskMaps] | None = None
        self._risk_windows.clear()
        self._state_risk_stale = True
        self._maps_dirty = False

    def _risk_window(self, u: int, iy: int, ix: int) -> np.ndarray:
        """(k, k) float64 P(stuck) at the ``u``-th distinct critical strength in the window
        centred on cell ``(iy, ix)`` (1 outside the field); cached until the maps change."""
        key = (u, iy, ix)
        win = self._risk_windows.get(key)
        if win is None:
            k = self.window
            mean = self._padded_mean[iy:iy + k, ix:ix + k]
            std = self._padded_std[iy:iy + k, ix:ix + k]
            if self._std_positive:
                # stuck_probability without its zero-std case: Φ((α* − mean) / std).
                win = np.subtract(self._critical_alpha[u], mean)
                win /= std
                ndtr(win, out=win)
            else:
                win = stuck_probability(mean, std, self._critical_alpha[u])
            self._risk_windows[key] = win
        return win

    @property
    def risk(self) -> list[RiskMaps]:
        """Each configured rover's risk maps from the current estimated maps.

        Computed on the first read after the maps change (the step itself needs only
        P(stuck)). Obstacles: P(stuck) above ``risk.threshold``, or slopes above
        ``risk.max_slope_deg`` (LiDAR, known before scouting; the paper's rover corridors are
        where slope < 15°).
        """
        if self._risk is None:
            thr = self.cfg.risk.threshold
            self._risk = [dataclasses.replace(r, obstacle=r.obstacle | self._steep)
                          for r in (risk_maps(self._mean_ncm3, self._std_ncm3, m, threshold=thr)
                                    for m in self.rover_models)]
        return self._risk

    def estimated_maps(self, agent: str) -> EstimatedMaps:
        """The estimated maps an agent may use (never the truth)."""
        g = self.grid
        common = dict(x_m=g.x_m.copy(), y_m=g.y_m.copy(), mean_ncm3=self.mapper.mean_map(),
                      std_ncm3=self.mapper.std_map(), fitness=self.mapper.fitness_map(),
                      n_measurements=self.mapper.n_measurements)
        if agent in self.rover_names:
            r = self.risk[self.rover_names.index(agent)]
            return EstimatedMaps(slip=r.slip.copy(), speed_mps=r.speed_mps.copy(),
                                 p_stuck=r.p_stuck.copy(), obstacle=r.obstacle.copy(), **common)
        if agent in self.scout_names:
            return EstimatedMaps(slip=None, speed_mps=None, p_stuck=None, obstacle=None,
                                 **common)
        raise KeyError(f"unknown agent {agent!r}; agents are {self.agent_names}")

    def science_map(self) -> np.ndarray:
        """Science reward (ny, nx) from the current maps; the hypothesis is the GP's prior mean
        (the scenario prior, or the running mean of the measurements)."""
        s = self.cfg.science
        w = ScienceWeights(discrepancy=s.w_discrepancy, fitness=s.w_fitness,
                           information=s.w_information)
        return science_reward(self.mapper.mean_map(), self.mapper.std_map(),
                              fitness=self.mapper.fitness_map(),
                              hypothesis=np.full(self.grid.shape, self._prior_value()),
                              weights=w)

    def _prior_value(self) -> float:
        v = self.mapper.alpha_gp.prior_mean_value
        return 1.0 if not np.isfinite(v) else float(v)

    # ------------------------------------------------------------------ step
    def alive(self, agent: str) -> bool:
        """Whether ``agent`` still acts (scout: budget left; rover: not stuck, goals left)."""
        is_scout, i = self._index[agent]
        return not (self.scouts[i].done if is_scout else self.rovers[i].done)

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
        return self.end_step(plan, self.read_ground(plan.points_xy, len(plan.steps.xy)))

    def begin_step(self, actions: dict[str, Any]) -> StepPlan:
        """First half of :meth:`step`: validate, walk the scouts (their footsteps noted, not
        measured). :meth:`read_ground` at ``plan.points_xy`` and :meth:`end_step` finish it;
        a batch of episodes (``lsrc_env.vector``) reads the ground of all of them at once."""
        live = [a for a in self.agent_names if self.alive(a)]
        acts = self._validate_actions(actions, live)
        dt = self.cfg.limits.dt_s
        w_scout = self.cfg.rewards.scout
        rewards = {a: 0.0 for a in live}
        steps = _Footsteps()
        for i, name in enumerate(self.scout_names):
            if name not in acts:
                continue
            a = acts[name]
            off_field = self._move_scout(i, a, dt, steps)
            rewards[name] -= w_scout.w_effort * float(a @ a) + w_scout.w_out_of_bounds * off_field
        movers = [i for i, name in enumerate(self.rover_names) if name in acts]
        # The footsteps, then the moving rovers: one lookup of the TRUE field for all.
        points = np.array(steps.xy + [self.rovers[i].pos_m.tolist() for i in movers]
                          ).reshape(-1, 2)
        return StepPlan(live, acts, rewards, steps, movers, points)

    def read_ground(self, points_xy: np.ndarray, n_footsteps: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The TRUE field at ``points_xy`` (k, 2): ``(alpha (k,), crust strength, crust
        thickness)``, the crust only at the first ``n_footsteps`` points (footsteps)."""
        if not len(points_xy):
            return np.empty(0), np.empty(0), np.empty(0)
        if self._ground.stacked(0):
            values = self._ground.read(points_xy, 0)  # the floats of alpha_at / crust_at
            return values[:, 0], values[:n_footsteps, 1], values[:n_footsteps, 2]
        alpha = self.field.alpha_at(points_xy)
        if not n_footsteps:
            return alpha, np.empty(0), np.empty(0)
        strength, thickness = self.field.crust_at(points_xy[:n_footsteps])
        return alpha, strength, thickness

    def end_step(self, plan: StepPlan, ground: tuple[np.ndarray, np.ndarray, np.ndarray]
                 ) -> tuple[dict, dict, dict]:
        """Second half of :meth:`step` on the ground :meth:`read_ground` returned for
        ``plan.points_xy``: measure, map, move the rovers, rewards; returns what
        :meth:`step` returns."""
        live, acts, rewards = plan.live, plan.acts, plan.rewards
        steps, movers = plan.steps, plan.movers
        dt = self.cfg.limits.dt_s
        w_scout = self.cfg.rewards.scout
        alpha_rovers = self._measure(steps, *ground)
        # A team reward: every scout is paid for all the uncertainty removed this step
        # (exactly 0 without footsteps: the maps did not change).
        gain = 0.0
        if steps.xy:
            var_before = float(self._route_weight @ self._var)
            self._add_footsteps(steps, [self.t_s + dt] * len(steps.xy))
            gain = var_before - float(self._route_weight @ self._var)
        for name in self.scout_names:
            if name in acts:
                rewards[name] += w_scout.w_info * 100.0 * gain / self._route_norm

        self.t_s += dt
        self.cycle += 1
        for i, alpha_ncm3 in zip(movers, alpha_rovers.tolist()):
            name = self.rover_names[i]
            rewards[name] += self._move_rover(i, acts[name], dt, alpha_ncm3)

        terminations = {a: not self.alive(a) for a in live}
        infos = {a: self.agent_info(a) for a in live}
        return rewards, terminations, infos

    def _validate_actions(self, actions: dict[str, Any], live: list[str]) -> dict[str, np.ndarray]:
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict {{agent: action}}, got "
                            f"{type(actions).__name__}")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"actions for unknown agent(s) {unknown}; agents are "
                             f"{self.agent_names}")
        missing = [a for a in live if a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {missing}")
        out = {}
        for a in live:
            try:
                act = np.asarray(actions[a], dtype=float)
            except (TypeError, ValueError):
                raise TypeError(f"action for {a} must be a numeric (2,) array (normalised vx, "
                                f"vy), got {actions[a]!r}") from None
            if act.shape != (2,):
                raise ValueError(f"action for {a} must have shape (2,) (normalised vx, vy), "
                                 f"got shape {act.shape}")
            x, y = act.tolist()
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"action for {a} must be finite, got {[x, y]}")
            out[a] = np.array(_unit_disc(x, y))
        return out

    def _clamp(self, p) -> tuple[np.ndarray, bool]:
        """The point ``p`` (2,) moved inside the field, and whether it had to be moved."""
        x, y, moved = self._clamp_xy(float(p[0]), float(p[1]))
        return np.array([x, y]), moved

    def _clamp_xy(self, x: float, y: float) -> tuple[float, float, bool]:
        """:meth:`_clamp` in Python floats: ``(x, y, moved)``."""
        xmin, xmax, ymin, ymax = self._extent
        qx = min(max(x, xmin + _EDGE_M), xmax - _EDGE_M)
        qy = min(max(y, ymin + _EDGE_M), ymax - _EDGE_M)
        return qx, qy, qx != x or qy != y

    def _walk(self, i: int, tx: float, ty: float, steps: _Footsteps) -> None:
        """Walk scout ``i`` straight toward ``(tx, ty)`` (inside the field) until it is reached
        or the budget is spent, noting a footstep every step length on the way."""
        s = self.scouts[i]
        px, py = s.pos_m.tolist()
        sx, sy = tx - px, ty - py
        length = math.hypot(sx, sy)
        dist = min(length, s.budget_m - s.walked_m)
        if dist <= 0:
            return
        ux, uy = sx / length, sy / length
        walked = 0.0
        while s.to_next_step_m <= dist - walked:
            walked += s.to_next_step_m
            steps.xy.append((px + ux * walked, py + uy * walked))
            steps.scout.append(i)
            steps.walked_m.append(s.walked_m + walked)
            s.footsteps += 1
            s.to_next_step_m = s.step_length_m
        s.to_next_step_m -= dist - walked
        s.pos_m = np.array([px + ux * dist, py + uy * dist])
        s.walked_m += dist
        if s.walked_m >= s.budget_m - 1e-9:
            s.done = True

    def _measure(self, steps: _Footsteps, alpha: np.ndarray, strength: np.ndarray,
                 thickness: np.ndarray) -> np.ndarray:
        """Measure the TRUE ground (:meth:`read_ground`) at the noted footsteps: one simulated
        trace and fit each, the sensor noise drawn in footstep order. ``alpha`` may go on
        past the footsteps (the rovers' points); that rest is returned."""
        feet = len(steps.xy)
        if feet:
            start = 0
            for i, run in itertools.groupby(steps.scout):
                stop = start + len(list(run))
                for est in measure_ground(alpha[start:stop], strength[start:stop],
                                          thickness[start:stop], self.rng_sensor,
                                          gait=self.gaits[i], toe=SPIRIT_TOE):
                    steps.alpha_ncm3.append(est.alpha_ncm3)
                    steps.r2.append(est.r2)
                start = stop
        return alpha[feet:]

    def _move_scout(self, i: int, act: np.ndarray, dt: float, steps: _Footsteps) -> bool:
        """One step of scout ``i`` at ``act`` × gait speed (its footsteps noted in ``steps``,
        measured by :meth:`_measure`); True if the command left the field."""
        s = self.scouts[i]
        ax, ay = act.tolist()
        v = self.gaits[i].speed_mps
        px, py = s.pos_m.tolist()
        tx, ty, off_field = self._clamp_xy(px + ax * v * dt, py + ay * v * dt)
        self._walk(i, tx, ty, steps)
        qx, qy = s.pos_m.tolist()
        s.vel_mps = np.array([(qx - px) / dt, (qy - py) / dt])
        s.trail_xy.append(s.pos_m.copy())
        return off_field

    def _add_footsteps(self, steps: _Footsteps, times_s: list[float]) -> None:
        """Map the gathered footsteps (one exact update) and refresh the map layers."""
        if not steps.xy:
            return
        self.footstep_times_s.extend(times_s)
        if len(steps.xy) == 1:
            self.mapper.add_measurement(np.array(steps.xy[0]), steps.alpha_ncm3[0],
                                        steps.r2[0])
        else:
            self.mapper.add_measurements(np.array(steps.xy), np.array(steps.alpha_ncm3),
                                         np.array(steps.r2))
        self._maps_dirty = True
        self._refresh_maps()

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
        if scout not in self.scout_names:
            raise KeyError(f"unknown scout {scout!r}; scouts are {self.scout_names}")
        pts = np.asarray(waypoints_xy, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.isfinite(pts).all():
            raise ValueError(f"waypoints_xy must be a finite (k, 2) array, got shape "
                             f"{pts.shape}")
        i = self.scout_names.index(scout)
        s = self.scouts[i]
        speed = self.gaits[i].speed_mps
        walked_before = s.walked_m
        steps = _Footsteps()
        for p in pts.tolist():
            if s.done:
                break
            self._walk(i, *self._clamp_xy(*p)[:2], steps)
            s.trail_xy.append(s.pos_m.copy())
        self._measure(steps, *self.read_ground(np.array(steps.xy).reshape(-1, 2),
                                               len(steps.xy)))
        s.vel_mps = np.zeros(2)
        self._add_footsteps(steps, [self.t_s + (w - walked_before) / speed
                                    for w in steps.walked_m])
        self.t_s += (s.walked_m - walked_before) / speed
        return len(steps.xy)

    def _goal_distance(self, r: RoverState) -> float:
        if r.goal_idx >= len(r.goals_xy):
            return 0.0
        gx, gy = r.goals_xy[r.goal_idx].tolist()
        px, py = r.pos_m.tolist()
        return float(np.hypot(gx - px, gy - py))  # np.hypot's rounding, see _unit_disc

    def _move_rover(self, i: int, act: np.ndarray, dt: float, alpha_ncm3: float) -> float:
        """One step of rover ``i`` on TRUE strength ``alpha_ncm3``; returns its reward."""
        r = self.rovers[i]
        w = self.cfg.rewards.rover
        v_max = self._v_max[i]
        perf = self.rover_models[i].performance(alpha_ncm3)
        # Where the command takes the rover on firm ground (the field edge stops it), then
        # the slip at the TRUE strength under it shortens that.
        ax, ay = act.tolist()
        px, py = r.pos_m.tolist()
        fx, fy, _ = self._clamp_xy(px + ax * v_max * dt, py + ay * v_max * dt)
        dx, dy = fx - px, fy - py
        ratio = perf.speed_mps / v_max
        qx, qy = px + dx * ratio, py + dy * ratio
        r.pos_m = np.array([qx, qy])
        r.vel_mps = np.array([(qx - px) / dt, (qy - py) / dt])
        step_m = math.hypot(qx - px, qy - py)
        r.path_length_m += step_m
        if math.hypot(ax, ay) > 0.05:
            r.max_slip = max(r.max_slip, perf.slip)
        r.trail.append((self.t_s, qx, qy, step_m / dt, perf.slip))
        # What the ground let the rover do against what its command (minus the edge) asked.
        r.history.append((step_m, math.hypot(dx, dy) / (v_max * dt)))

        dist = self._goal_distance(r)
        reward = w.w_progress * (self._prev_goal_dist[i] - dist)
        # P(stuck) under the rover: the centre of the window its observation reads next.
        p = self.window // 2
        p_stuck = self._risk_window(self._rover_alpha_index[i], *self._cell_of((qx, qy)))[p, p]
        reward -= w.w_risk * float(p_stuck) * dt
        tol = self.cfg.science.goal_tolerance_m
        goals = r.goal_idx
        # A goal counts when the step's segment passes within tolerance (no overshooting).
        while (r.goal_idx < len(r.goals_xy) and _point_segment_distance(
                r.goals_xy[r.goal_idx].tolist(), (px, py), (qx, qy)) <= tol):
            r.goal_idx += 1
            r.goal_times_s.append(self.t_s)
            reward += w.w_science
            r.history.clear()
        self._prev_goal_dist[i] = dist if r.goal_idx == goals else self._goal_distance(r)
        if not r.done and self._immobilised(r):
            r.stuck = True
            reward -= w.w_stuck
        return reward

    def _immobilised(self, r: RoverState) -> bool:
        """Sustained near-zero motion over the window while commanded firmly.

        Motion is the distance driven (summed over steps), not the net displacement: a rover
        that turns back and forth on firm ground is badly steered, not immobilised. The
        command counts as far as the field edge lets it: pushing against the edge is not
        immobilisation either.
        """
        h = r.history
        if len(h) < h.maxlen:
            return False
        if sum(row[0] for row in h) >= self.cfg.limits.stuck_min_progress_m:
            return False  # a moving rover: decided by the first sum alone
        return sum(row[1] for row in h) / len(h) >= 0.5

    # ------------------------------------------------------------------ observations
    def obs_size(self, agent: str) -> int:
        """Length of ``agent``'s observation vector (layout in ``scout_rover_v0``)."""
        if agent not in self.agent_names:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.agent_names}")
        extra = 5 if agent in self.scout_names else 7
        return extra + N_MAP_CHANNELS * self.window**2

    def observe(self, agent: str, out: np.ndarray | None = None) -> np.ndarray:
        """Observation vector (float32, every entry in [-1, 1]); layout in scout_rover_v0.

        ``out``: a float32 array of :meth:`obs_size` to fill (e.g. a row of a batch buffer)
        instead of a new one; it is returned.
        """
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.agent_names}")
        cx, sx, cy, sy, diag = self._norm
        k = self.window
        is_scout, i = self._index[agent]
        if is_scout:
            s = self.scouts[i]
            vmax = self.gaits[i].speed_mps
            px, py = s.pos_m.tolist()
            vx, vy = s.vel_mps.tolist()
            head = [(px - cx) / sx, (py - cy) / sy, vx / vmax, vy / vmax,
                    1.0 - s.walked_m / s.budget_m]
            risks = range(len(self._critical_alpha))  # the worst rover's risk
        else:
            r = self.rovers[i]
            vmax = self._v_max[i]
            px, py = r.pos_m.tolist()
            vx, vy = r.vel_mps.tolist()
            gx = gy = 0.0
            if r.goal_idx < len(r.goals_xy):
                gx, gy = r.goals_xy[r.goal_idx].tolist()
                gx, gy = (gx - px) / diag, (gy - py) / diag
            head = [(px - cx) / sx, (py - cy) / sy, vx / vmax, vy / vmax, gx, gy,
                    1.0 - r.goal_idx / max(len(r.goals_xy), 1)]
            risks = (self._rover_alpha_index[i],)
        iy, ix = self._cell_of((px, py))
        size = len(head) + N_MAP_CHANNELS * k * k
        if out is None:
            out = np.empty(size, dtype=np.float32)
        elif out.shape != (size,) or out.dtype != np.float32:
            raise ValueError(f"out must be a float32 array of shape ({size},), got "
                             f"{out.dtype} {out.shape}")
        # Clipping in float64 and then rounding to float32 is rounding and then clipping (±1
        # are float32 numbers), so the list is clipped in Python.
        out[:len(head)] = [min(max(h, -1.0), 1.0) for h in head]
        # Window k×k centred on the agent's cell: the layers are padded by k // 2.
        win = out[len(head):].reshape(N_MAP_CHANNELS, k, k)
        win[:] = self._padded[:, iy:iy + k, ix:ix + k]
        if len(risks) == 1:
            win[3] = self._risk_window(risks[0], iy, ix)
        elif risks:  # rounding to float32 commutes with max
            win[3] = np.max([self._risk_window(u, iy, ix) for u in risks], axis=0)
        return out

    def state(self) -> np.ndarray:
        """Global view for centralised critics: every agent's pose, velocity, alive flag and
        the full map stack (mean, std, fitness, worst-rover risk) at map resolution."""
        xmin, xmax, ymin, ymax = self.field.extent
        cx, sx = 0.5 * (xmin + xmax), 0.5 * (xmax - xmin)
        cy, sy = 0.5 * (ymin + ymax), 0.5 * (ymax - ymin)
        rows = []
        for i, s in enumerate(self.scouts):
            v = self.gaits[i].speed_mps
            rows += [(s.pos_m[0] - cx) / sx, (s.pos_m[1] - cy) / sy, s.vel_mps[0] / v,
                     s.vel_mps[1] / v, float(not s.done)]
        for i, r in enumerate(self.rovers):
            v = self.rover_models[i].nominal_speed_mps
            rows += [(r.pos_m[0] - cx) / sx, (r.pos_m[1] - cy) / sy, r.vel_mps[0] / v,
                     r.vel_mps[1] / v, float(not r.done)]
        maps = self._padded[(slice(None), *self._interior)]
        if self._state_risk_stale and len(self._critical_alpha):
            # The worst rover's P(stuck); rounding to float32 commutes with max.
            maps[3] = stuck_probability(self._mean_ncm3, self._std_ncm3,
                                        self._critical_alpha[:, None, None]).max(axis=0)
        self._state_risk_stale = False
        return np.concatenate([np.clip(np.asarray(rows, dtype=np.float32), -1, 1),
                               maps.ravel()]).astype(np.float32)

    def state_size(self) -> int:
        return 5 * len(self.agent_names) + N_MAP_CHANNELS * self.grid.size

    def agent_info(self, agent: str) -> dict:
        """Diagnostics of ``agent`` (scout: distance, footsteps, budget; rover: goals, stuck,
        true slip and speed of the last step, path length, max slip)."""
        is_scout, i = self._index[agent]
        if is_scout:
            s = self.scouts[i]
            return {"walked_m": s.walked_m, "footsteps": s.footsteps,
                    "budget_left_m": s.budget_m - s.walked_m}
        r = self.rovers[i]
        return {"goals_reached": r.goals_reached, "goals_total": len(r.goals_xy),
                "stuck": r.stuck, "slip": r.trail[-1][4], "speed_mps": r.trail[-1][3],
                "path_length_m": r.path_length_m, "max_slip": r.max_slip}

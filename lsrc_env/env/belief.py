"""What the robot team knows: the scout-built maps and every layer derived from them.

:class:`TeamBelief` holds one episode's derived layers of the team's kriging maps (the
:class:`~lsrc_env.mapping.maps.StrengthMapper` of the :class:`~lsrc_env.env.types.EpisodeState`):
the observation layers padded by half a window (so an agent's window is one slice), the
float64 mean and std behind P(stuck), the strength variance the scout reward reads, P(stuck)
windows, each rover's full risk maps and the science map. Nothing here reads the true field.

Cost model (``docs/performance.md``): after each footstep :meth:`TeamBelief.refresh`
rewrites the mean, std and fitness layers in one compiled pass (``env/_layers.py``); with a
local mapper (``map.method: local``) only the cells of the tiles it changed, and, when a
running prior mean moves, the tiles that hold data (the cells of no tile read the prior:
one fill of the mean layers, ``docs/big_fields.md``); P(stuck)
is evaluated only where it is read (the agents' windows, cached until the maps change), and
a rover's full risk maps and the state's risk channel only on their first read.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from lsrc_env.env._layers import (
    LOG_ALPHA_RANGE,
    normalised_log_alpha,
    refresh_block,
    refresh_layers,
    write_log_block,
    write_log_channel,
)
from lsrc_env.env.types import EpisodeState
from lsrc_env.mapping.local import Box
from lsrc_env.mapping.maps import MapGrid, StrengthMapper
from lsrc_env.risk.maps import RiskMaps, RoverModel, risk_maps, stuck_probability
from lsrc_env.science import ScienceWeights, science_reward

__all__ = ["N_MAP_CHANNELS", "EstimatedMaps", "TeamBelief"]

#: Map channels of the observation windows and the state: strength mean (normalised log10 α),
#: latent std / √C, fitness R², P(stuck) (the agent's own rover or the worst rover).
N_MAP_CHANNELS = 4
MAP_CHANNELS = ("mean", "std", "fitness", "p_stuck")


@dataclass(frozen=True)
class EstimatedMaps:
    """What a robot team can know at a moment: the scout-built maps and a rover's risk.

    Handed to baseline agents and planners; it never contains the true field.

    Attributes:
        x_m: (nx,) and y_m: (ny,) map cell centres (read-only).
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


def clearance_footprint(clearance_m: float, resolution_m: float) -> np.ndarray | None:
    """The disc of map cells (spacing ``resolution_m`` [m]) within ``clearance_m`` [m] of a
    cell: a bool structuring element (2r+1, 2r+1), or None for no clearance (or less than
    one cell)."""
    if not clearance_m > 0 or not math.isfinite(resolution_m):
        return None
    res = float(resolution_m)
    r = int(math.floor(clearance_m / res + 1e-9))
    if r < 1:
        return None
    dy, dx = np.mgrid[-r:r + 1, -r:r + 1]
    return np.hypot(dx, dy) * res <= clearance_m + 1e-9


def grow(obstacle: np.ndarray, footprint: np.ndarray | None) -> np.ndarray:
    """``obstacle`` (ny, nx) bool with every cell within the ``footprint`` of an obstacle set."""
    if footprint is None or not obstacle.any():
        return obstacle
    from scipy.ndimage import binary_dilation

    return binary_dilation(obstacle, structure=footprint)


def pad_box(iy0: int, iy1: int, ix0: int, ix1: int, pad: int) -> tuple[slice, slice]:
    """The padded layers' slices of the map cells ``[iy0, iy1) × [ix0, ix1)``."""
    return slice(iy0 + pad, iy1 + pad), slice(ix0 + pad, ix1 + pad)


class TeamBelief:
    """Derived layers of one episode's maps (module docstring).

    Args:
        grid: the map grid.
        mapper: the team's mapper (footsteps go in through :meth:`add_footsteps`).
        window_cells: k, the side of the observation windows (odd).
        signal_var: the strength GP's signal variance C (channel 1 is std/√C).
        critical_alpha_ncm3: (u,) the distinct critical strengths of the configured rovers.
        rover_models: one model per configured rover (risk maps).
        risk_threshold: P(stuck) above which a cell is an obstacle.
        steep: (ny, nx) bool, cells whose slope exceeds the rovers' limit (obstacles too).
        science_weights: the science reward's weights.

    Outside the field the layers read the prior strength, full uncertainty, fitness 1 and
    P(stuck) 1 (impassable): the float64 border is mean −inf, std 1.
    """

    def __init__(self, grid: MapGrid, mapper: StrengthMapper, window_cells: int,
                 signal_var: float, critical_alpha_ncm3: np.ndarray,
                 rover_models: list[RoverModel], risk_threshold: float, steep: np.ndarray,
                 science_weights: ScienceWeights, clearance_m: float = 0.0) -> None:
        self.grid = grid
        self.mapper = mapper
        self.window = k = window_cells
        self.inv_sqrt_signal_var = 1.0 / math.sqrt(signal_var)
        self.critical_alpha = critical_alpha_ncm3
        self.rover_models = rover_models
        self.risk_threshold = risk_threshold
        self.steep = steep
        self.science_weights = science_weights
        steps = [float(a[1] - a[0]) for a in (grid.x_m, grid.y_m) if len(a) > 1]
        self.clearance = clearance_footprint(clearance_m, min(steps, default=math.inf))
        p = k // 2
        ny, nx = grid.shape
        self.interior = (slice(p, p + ny), slice(p, p + nx))
        self.padded = np.ones((N_MAP_CHANNELS, ny + 2 * p, nx + 2 * p), dtype=np.float32)
        self.padded[(3, *self.interior)] = 0.0  # no rovers: nothing to get stuck on
        self.padded_mean = np.full((ny + 2 * p, nx + 2 * p), -np.inf)
        self.padded_std = np.ones((ny + 2 * p, nx + 2 * p))
        self.var = np.empty(ny * nx)  # max(var, 0) of the strength GP (the scout reward's)
        self._log_mean = np.empty(ny * nx)  # scratch: log10 of the clamped mean
        self._risk_windows: dict[tuple[int, int, int], np.ndarray] = {}
        self._risk: list[RiskMaps] | None = None
        self._state_risk_stale = True
        self._border_prior: float | None = None  # the prior the border of channel 0 holds
        # A local mapper's running prior: the cells of no tile read the prior, written when
        # read (sync_window, sync), not on every footstep (a full-grid write at 1 km).
        self._covered = np.zeros((ny + 2 * p, nx + 2 * p), dtype=bool)  # inside a data tile
        self._inside = np.zeros((ny + 2 * p, nx + 2 * p), dtype=bool)  # the field's cells
        self._inside[self.interior] = True
        self._lazy_prior: tuple[np.float32, float] | None = None  # (channel 0, mean) pending
        self._std_positive = False
        self.version = 0  # refreshes so far (layers derived from the maps key on it)
        # A local mapper reports the box of cells each update changed: refresh only those.
        self.incremental = (getattr(mapper, "method", "exact") == "local"
                            and mapper.fitness_gp.prior_mean != "running")
        self._var_before: np.ndarray | None = None  # incremental: var before the last refresh
        self._synced: list[Box] | None = []  # blocks where _var_before lags var (None: all)
        # The disjoint boxes the last refresh changed var in (None: anywhere).
        self.var_changed: list[Box] | None = None

    @property
    def mean_ncm3(self) -> np.ndarray:
        """(ny, nx) view of the float64 mean map behind the layers (a view into the padded
        array, so that a deep copy keeps it there; every cell current, :meth:`sync`)."""
        self.sync()
        return self.padded_mean[self.interior]

    def sync(self) -> None:
        """Write the prior into the cells of no tile where a running prior moved since they
        were written (a local mapper defers that write to the reads: :meth:`sync_window`
        for a window, this for whole maps). A no-op otherwise. :attr:`padded` and
        :attr:`padded_mean` are current after it."""
        if self._lazy_prior is None:
            return
        channel0, mean = self._lazy_prior
        outside = ~self._covered
        self.padded[0][outside] = channel0
        self.padded_mean[outside & self._inside] = mean
        self._lazy_prior = None

    def sync_window(self, iy: int, ix: int) -> None:
        """:meth:`sync` for the k×k window of the padded layers at padded cell ``(iy, ix)``
        (its top-left corner: the window centred on map cell ``(iy, ix)``)."""
        if self._lazy_prior is None:
            return
        channel0, mean = self._lazy_prior
        k = self.window
        outside = ~self._covered[iy:iy + k, ix:ix + k]
        self.padded[0, iy:iy + k, ix:ix + k][outside] = channel0
        self.padded_mean[iy:iy + k, ix:ix + k][outside & self._inside[iy:iy + k, ix:ix + k]] \
            = mean

    @property
    def std_ncm3(self) -> np.ndarray:
        """(ny, nx) view of the float64 latent std map behind the layers."""
        return self.padded_std[self.interior]

    def prior_value(self) -> float:
        """The strength prior in effect [N/cm³] (1 before a running prior has data)."""
        v = self.mapper.alpha_gp.prior_mean_value
        return 1.0 if not np.isfinite(v) else float(v)

    def add_footsteps(self, state: EpisodeState, believed_xy: list[tuple[float, float]],
                      alpha_ncm3: list[float], r2: list[float], scouts: list[int],
                      times_s: list[float], fit_every: int = 0) -> None:
        """Map measured footsteps where the scouts believe they are (one exact update), log
        them in ``state.footsteps``, refit the kernel when due (every ``fit_every``
        footsteps; 0: never), refresh the layers (:meth:`stage_footsteps`, then
        :meth:`finish_footsteps`).

        Args:
            state: the episode. believed_xy: per footstep where its scout believes it is
                [m]. alpha_ncm3, r2: its estimated strength [N/cm³] and fit. scouts: the
                scout that measured it. times_s: its time [s].
        """
        before = self.stage_footsteps(state, believed_xy, alpha_ncm3, r2, scouts, times_s)
        self.finish_footsteps(before, fit_every)

    def stage_footsteps(self, state: EpisodeState, believed_xy: list[tuple[float, float]],
                        alpha_ncm3: list[float], r2: list[float], scouts: list[int],
                        times_s: list[float]) -> int:
        """The first half of :meth:`add_footsteps`: log the footsteps and hand them to the
        mapper (a mapper of shared maps only stages them: a batch of episodes maps every
        field's footsteps in one call before :meth:`finish_footsteps`). Returns the
        footsteps mapped before."""
        for t, (x, y), a, q, i in zip(times_s, believed_xy, alpha_ncm3, r2, scouts):
            state.footsteps.append(t, x, y, a, q, i)
        mapper = self.mapper
        before = mapper.n_measurements
        if len(believed_xy) == 1:
            mapper.add_measurement(np.array(believed_xy[0]), alpha_ncm3[0], r2[0])
        else:
            mapper.add_measurements(np.array(believed_xy), np.array(alpha_ncm3), np.array(r2))
        return before

    def finish_footsteps(self, before: int, fit_every: int = 0) -> None:
        """The second half of :meth:`add_footsteps`: refit the kernel when due (``before``:
        the footsteps mapped before the new ones), refresh the layers."""
        mapper = self.mapper
        # A fit needs two footsteps (fit_every: 1 is due at the first).
        if (fit_every and mapper.n_measurements >= 2
                and mapper.n_measurements // fit_every > before // fit_every):
            # Deterministic: one start from the current values, a seeded subset above the
            # fit's size limit.
            mapper.fit_hyperparameters(n_restarts=0, rng=np.random.default_rng(0),
                                       subsample=True)
        self.refresh()

    def refresh(self) -> None:
        """Recompute the map layers after new measurements (one compiled pass; with a local
        mapper, over the cells its updates changed, :meth:`_refresh_changed`)."""
        gp, fit = self.mapper.alpha_gp, self.mapper.fitness_gp
        if self.incremental:
            changed = [gp.take_changed_tiles(), fit.take_changed_tiles()]
            if None not in changed and self.version > 0:
                self._refresh_changed(sorted(set(changed[0]) | set(changed[1])))
                return
            self._keep_var_before(None)
        self.var_changed = None
        prior = self.prior_value()
        self._lazy_prior = None  # every cell is written below
        if prior != self._border_prior:
            # The border reads the prior, which moves with a running prior mean (this fills
            # the interior of channel 0 too; the refresh below rewrites it).
            self.padded[0] = normalised_log_alpha(prior)
            self._border_prior = prior
        pad, log_mean = self.window // 2, self._log_mean
        self._std_positive = refresh_layers(
            *gp.grid_weights, gp.prior_mean_value, fit.grid_weights[0], fit.prior_mean_value,
            self.inv_sqrt_signal_var, *LOG_ALPHA_RANGE, self.padded_mean[self.interior],
            self.std_ncm3, self.var, log_mean, self.padded, pad)
        np.log10(log_mean, out=log_mean)
        write_log_channel(log_mean, *LOG_ALPHA_RANGE, self.padded, pad)
        self._stale()

    def _stale(self) -> None:
        self.version += 1
        self._risk = None
        self._risk_windows.clear()
        self._state_risk_stale = True

    def _keep_var_before(self, blocks: list[Box] | None) -> None:
        """Make :attr:`var_before` the variance now, before ``blocks`` (None: every cell)
        are rewritten: copy back the blocks the last refresh changed, then these."""
        vb, var = self._var_before, self.var
        if vb is None or self._synced is None or blocks is None:
            if vb is None:
                self._var_before = vb = np.empty_like(var)
            np.copyto(vb, var)
        else:
            grid_vb, grid_var = vb.reshape(self.grid.shape), var.reshape(self.grid.shape)
            for iy0, iy1, ix0, ix1 in self._synced + blocks:
                grid_vb[iy0:iy1, ix0:ix1] = grid_var[iy0:iy1, ix0:ix1]
        self._synced = blocks

    @property
    def var_before(self) -> np.ndarray:
        """(G,) the strength variance before the last refresh (incremental refreshes keep it
        up to date; a buffer rewritten by the next refresh, not a copy)."""
        if self._var_before is None:
            return self.var.copy()
        return self._var_before

    def _refresh_changed(self, changed: list[Box]) -> None:
        """Refresh the layers of a local mapper after an update that changed the weights and
        variance in the (disjoint) tile boxes ``changed`` only. A running prior mean that
        moved moves every mean: the cells of no tile (weights 0) read exactly the prior,
        written where and when they are read (:meth:`sync_window`, :meth:`sync`), and every
        tile holding data is recomputed. The floats per cell, as read, are those of a full
        refresh."""
        if not changed:
            return
        gp, fit = self.mapper.alpha_gp, self.mapper.fitness_gp
        prior = self.prior_value()
        blocks = changed
        if prior != self._border_prior:
            self._border_prior = prior
            # Weights 0 give (m + 0) - m·0 = m: the cells outside every tile (and the
            # border of channel 0) read the prior, written where and when they are read
            # (sync, sync_window); every tile holding data is recomputed below.
            self._lazy_prior = (np.float32(normalised_log_alpha(prior)), gp.prior_mean_value)
            blocks = gp.tile_boxes()
        covered = self._covered  # cells a tile holding data covers (the lazy prior skips)
        for iy0, iy1, ix0, ix1 in blocks:
            covered[pad_box(iy0, iy1, ix0, ix1, self.window // 2)] = True
        self._keep_var_before(blocks)
        self.var_changed = changed
        pad, log_mean = self.window // 2, self._log_mean
        w_alpha, var_alpha = gp.grid_weights
        w_fit, prior_alpha, prior_fit = fit.grid_weights[0], gp.prior_mean_value, \
            fit.prior_mean_value
        grid_log = log_mean.reshape(self.grid.shape)
        positive = self._std_positive
        for iy0, iy1, ix0, ix1 in blocks:
            positive &= refresh_block(
                w_alpha, var_alpha, prior_alpha, w_fit, prior_fit, self.inv_sqrt_signal_var,
                *LOG_ALPHA_RANGE, self.padded_mean[self.interior], self.std_ncm3, self.var,
                log_mean, self.padded, pad, iy0, iy1, ix0, ix1)
            part = grid_log[iy0:iy1, ix0:ix1]
            np.log10(part, out=part)
            write_log_block(log_mean, *LOG_ALPHA_RANGE, self.padded, pad, iy0, iy1, ix0, ix1)
        self._std_positive = positive
        self._stale()

    def risk_window(self, u: int, iy: int, ix: int) -> np.ndarray:
        """(k, k) float64 P(stuck) at the ``u``-th distinct critical strength in the window
        centred on cell ``(iy, ix)`` (1 outside the field); cached until the maps change."""
        key = (u, iy, ix)
        win = self._risk_windows.get(key)
        if win is None:
            self.sync_window(iy, ix)
            k = self.window
            win = stuck_probability(self.padded_mean[iy:iy + k, ix:ix + k],
                                    self.padded_std[iy:iy + k, ix:ix + k],
                                    self.critical_alpha[u], std_positive=self._std_positive)
            self._risk_windows[key] = win
        return win

    def state_maps(self) -> np.ndarray:
        """(4, ny, nx) float32 view of the map channels at map resolution, the risk channel
        the worst configured rover's P(stuck) (filled on the first read after a refresh)."""
        self.sync()
        maps = self.padded[(slice(None), *self.interior)]
        if self._state_risk_stale and len(self.critical_alpha):
            # Rounding to float32 commutes with max.
            maps[3] = stuck_probability(self.mean_ncm3, self.std_ncm3,
                                        self.critical_alpha[:, None, None]).max(axis=0)
        self._state_risk_stale = False
        return maps

    @property
    def risk(self) -> list[RiskMaps]:
        """Each configured rover's risk maps from the current estimated maps.

        Computed on the first read after the maps change. Obstacles: P(stuck) above the
        threshold, or slopes above the rovers' limit (LiDAR, known before scouting; the
        paper's rover corridors are where slope < 15°), grown by ``risk.clearance_m`` (a
        rover's body must clear them, not only its centre).
        """
        if self._risk is None:
            self._risk = [dataclasses.replace(r, obstacle=grow(r.obstacle | self.steep,
                                                              self.clearance))
                          for r in (risk_maps(self.mean_ncm3, self.std_ncm3, m,
                                              threshold=self.risk_threshold)
                                    for m in self.rover_models)]
        return self._risk

    def estimated_maps(self, rover_index: int | None) -> EstimatedMaps:
        """The maps a scout (``rover_index`` None) or rover ``rover_index`` may use."""
        g, mapper = self.grid, self.mapper
        # The layers' float64 maps: the mapper's to the bit once there are footsteps, and the
        # placeholder 1 N/cm³ (not NaN) before a running prior has data. The axes are the
        # grid's own (read-only): planners built from them do not validate them again.
        common = dict(x_m=g.x_m, y_m=g.y_m, mean_ncm3=self.mean_ncm3.copy(),
                      std_ncm3=self.std_ncm3.copy(), fitness=mapper.fitness_map(),
                      n_measurements=mapper.n_measurements)
        if rover_index is None:
            return EstimatedMaps(slip=None, speed_mps=None, p_stuck=None, obstacle=None,
                                 **common)
        r = self.risk[rover_index]
        return EstimatedMaps(slip=r.slip.copy(), speed_mps=r.speed_mps.copy(),
                             p_stuck=r.p_stuck.copy(), obstacle=r.obstacle.copy(), **common)

    def science_map(self) -> np.ndarray:
        """Science reward (ny, nx) from the current maps; the hypothesis is the GP's prior
        mean (the scenario prior, or the running mean of the measurements)."""
        mapper = self.mapper
        return science_reward(self.mean_ncm3, self.std_ncm3, fitness=mapper.fitness_map(),
                              hypothesis=np.full(self.grid.shape, self.prior_value()),
                              weights=self.science_weights)

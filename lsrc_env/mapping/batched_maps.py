"""Strength and fitness kriging maps of N fields in one BatchedGP, and a single field's
:class:`~lsrc_env.mapping.maps.StrengthMapper` on the same arithmetic.

- :class:`BatchedMaps`: N fields' maps, one footstep list per step added in one call
  (the batched engine's map update, :mod:`lsrc_env.batched`);
- :class:`BatchedStrengthMapper`: one field's maps through a :class:`BatchedMaps` of N = 1,
  with the parts of :class:`~lsrc_env.mapping.maps.StrengthMapper` the environment reads
  (the single env's ``map.gp: batched``). By BatchedGP's bit rule a field's maps are the
  same floats alone and in a batch, so a single env with ``map.gp: batched`` and the field
  of a batched engine are the same episode to the bit.
"""

from __future__ import annotations

import copy as _copy

import numpy as np

from lsrc_env.mapping.batched import BatchedGP, batched_gp_bytes
from lsrc_env.mapping.maps import (
    FITNESS_NOISE_VAR,
    FITNESS_PRIOR_MEAN,
    FITNESS_SIGNAL_VAR,
    R2_NOISE_FLOOR,
    MapGrid,
    r2_noise_scale,
)

__all__ = ["BatchedMaps", "BatchedStrengthMapper"]


class BatchedMaps:
    """N fields' strength and fitness maps in one :class:`~lsrc_env.mapping.batched.BatchedGP`
    (module docstring).

    The strength map is kept with two weight rows ``[w_y, w_1]`` (BatchedGP's running-prior
    layout) whatever the configured prior, so each field may have its own prior mean: the
    data mean (``"running"``: ``sum / n``, BatchedGP's own formula) or the field's fixed
    prior (``"scenario"`` or a number), mean = (m + w_y) − m·w_1. The fitness map has the
    fixed prior :data:`~lsrc_env.mapping.maps.FITNESS_PRIOR_MEAN` (one row).

    Args:
        num_fields: N. grid: the fields' map grid. capacity: footsteps a field can map.
        length_scale_m, signal_var, noise_var: the strength map's kernel (as
            :class:`~lsrc_env.mapping.maps.StrengthMapper`; the fitness map follows the
            length scale).
        noise_from_r2: each footstep's strength noise ``noise_var`` ·
            :func:`~lsrc_env.mapping.maps.r2_noise_scale` of its R².
    """

    def __init__(self, num_fields: int, grid: MapGrid, capacity: int,
                 length_scale_m: float = 0.5, signal_var: float = 5.0,
                 noise_var: float = 0.2, noise_from_r2: bool = False) -> None:
        self.grid = grid
        self.noise_var = float(noise_var)
        self.noise_from_r2 = bool(noise_from_r2)
        self.capacity = max(int(capacity), 1)
        self.num_fields = n = int(num_fields)
        self.gp = BatchedGP(grid.x_m, grid.y_m, n, length_scale_m=length_scale_m,
                            signal_var=(signal_var, FITNESS_SIGNAL_VAR),
                            noise_var=(noise_var, FITNESS_NOISE_VAR),
                            prior_mean=("running", FITNESS_PRIOR_MEAN),
                            capacity=self.capacity, backend="numpy", share_factor=False)
        eng = self.gp._engine
        # Views of the GP's state: rows 0-1 the strength map's [w_y, w_1], row 2 fitness.
        self.w_alpha = eng.w[:, 0:2]
        self.var_alpha = eng.latent[:, 0]
        self.w_fitness = eng.w[:, 2:3]
        self.prior_alpha = np.full(n, np.nan)
        self.prior_fitness = np.full(n, float(FITNESS_PRIOR_MEAN))
        self._fixed = np.full(n, np.nan)  # each field's fixed prior (NaN: running)
        self._all = np.arange(n)
        self._staged: list[tuple] = []  # (field, xy, alpha, r2) held for flush()

    @classmethod
    def from_config(cls, num_fields: int, grid: MapGrid, map_config, capacity: int
                    ) -> BatchedMaps:
        """The maps of the config's ``map`` section (:class:`~lsrc_env.config.MapConfig`)."""
        m = map_config
        return cls(num_fields, grid, capacity, m.length_scale_m, m.signal_var, m.noise_var,
                   m.noise_from_r2)

    @staticmethod
    def estimate_bytes(num_fields: int, grid: MapGrid, running_prior: bool,
                       capacity: int) -> float:
        """Bytes :class:`BatchedMaps` holds for N fields [bytes]: the BatchedGP
        (:func:`~lsrc_env.mapping.batched.batched_gp_bytes`, three weight rows) and the
        per-field priors; plus the inputs of one step (N × 2 footsteps)."""
        ny, nx = grid.shape
        gp = batched_gp_bytes(num_fields, max(int(capacity), 1), nx, ny, 2,
                              running_maps=1)
        return gp + float(num_fields) * (3 * 8.0 + 2 * (2 + 2 + 2) * 8.0 + 2.0)

    def reset(self, i: int, prior_mean: float | str) -> None:
        mask = np.zeros(self.num_fields, dtype=bool)
        mask[i] = True
        self.gp.reset(mask)
        self._fixed[i] = np.nan if prior_mean == "running" else float(prior_mean)
        self.prior_alpha[i] = self._fixed[i]

    def reset_many(self, fields: np.ndarray, priors: np.ndarray) -> None:
        """:meth:`reset` of ``fields`` with ``priors`` (NaN: running) in one call."""
        mask = np.zeros(self.num_fields, dtype=bool)
        mask[fields] = True
        self.gp.reset(mask)
        self._fixed[fields] = priors
        self.prior_alpha[fields] = priors

    def update(self, field: np.ndarray, xy: np.ndarray, alpha_ncm3: np.ndarray,
               r2: np.ndarray) -> np.ndarray:
        n = self.num_fields
        changed, starts, counts = np.unique(field, return_index=True, return_counts=True)
        k = int(counts.max())
        # Column of each footstep within its field's run (footsteps come grouped by field).
        col = np.arange(field.size) - np.repeat(starts, counts)
        mask = np.zeros((n, k), dtype=bool)
        mask[field, col] = True
        pos = np.zeros((n, k, 2))
        pos[field, col] = xy
        values = np.zeros((n, k, 2))
        values[field, col, 0] = alpha_ncm3
        values[field, col, 1] = np.maximum(r2, 0.0)
        noise = None
        if self.noise_from_r2:
            noise = np.zeros((n, k, 2))
            noise[field, col, 0] = self.noise_var * r2_noise_scale(r2, R2_NOISE_FLOOR)
            noise[field, col, 1] = FITNESS_NOISE_VAR
        self.gp.add_many(mask, pos, values, noise)
        eng = self.gp._engine
        running = np.isnan(self._fixed[changed])
        # BatchedGP.mean's data mean: sum / n (float64).
        data_mean = eng.sum[changed, 0] / self.gp._n[changed].astype(float)
        self.prior_alpha[changed] = np.where(running, data_mean, self._fixed[changed])
        return changed

    def stage(self, i: int, xy: np.ndarray, alpha_ncm3: np.ndarray, r2: np.ndarray) -> None:
        """Hold field ``i``'s footsteps of this step for :meth:`flush` (one update of every
        field that staged some)."""
        self._staged.append((int(i), xy, alpha_ncm3, r2))

    def flush(self) -> np.ndarray:
        """:meth:`update` of the staged footsteps of every field in one call (fields in
        ascending order, each field's footsteps in the order staged); returns the fields
        that changed (none staged: an empty array)."""
        staged, self._staged = sorted(self._staged, key=lambda t: t[0]), []
        if not staged:
            return np.zeros(0, dtype=np.int64)
        field = np.concatenate([np.full(len(t[3]), t[0], dtype=np.int64) for t in staged])
        return self.update(field, np.concatenate([t[1] for t in staged]),
                           np.concatenate([t[2] for t in staged]),
                           np.concatenate([t[3] for t in staged]))

    def nbytes(self) -> int:
        return int(self.gp.nbytes + sum(a.nbytes for a in (self.prior_alpha,
                                                           self.prior_fitness, self._fixed)))


class _GridState:
    """What the layer refresh reads of one map of a :class:`BatchedStrengthMapper` (as
    :class:`~lsrc_env.mapping.gp.IncrementalGP`'s ``grid_weights`` and
    ``prior_mean_value``)."""

    def __init__(self, maps: BatchedMaps, which: str, field: int = 0) -> None:
        self._maps, self._which, self._i = maps, which, int(field)

    @property
    def grid_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(w (r, G), var (G,))`` of the field, views of the GP state."""
        maps, eng, i = self._maps, self._maps.gp._engine, self._i
        if self._which == "alpha":
            return maps.w_alpha[i], maps.var_alpha[i]
        return maps.w_fitness[i], eng.latent[i, 1]

    @property
    def prior_mean_value(self) -> float:
        """The prior mean in effect (NaN: a running prior without data)."""
        maps = self._maps
        return float((maps.prior_alpha if self._which == "alpha"
                      else maps.prior_fitness)[self._i])


class BatchedStrengthMapper:
    """One field's strength and fitness maps on BatchedGP's arithmetic (module docstring).

    Args:
        grid: the map grid. length_scale_m, signal_var, noise_var, noise_from_r2: as
            :class:`~lsrc_env.mapping.maps.StrengthMapper`.
        prior_mean: a strength > 0 [N/cm³] or ``"running"``.
        capacity: the most footsteps it maps (fixed: allocated up front).

    What it does not do (a ``ValueError`` naming ``map.gp``): hyperparameter fits
    (``map.fit_every``), footsteps without an R².
    """

    def __init__(self, grid: MapGrid, length_scale_m: float = 0.5, signal_var: float = 5.0,
                 noise_var: float = 0.2, prior_mean: float | str = "running",
                 noise_from_r2: bool = False, capacity: int = 256) -> None:
        self.grid = grid
        self.maps = BatchedMaps(1, grid, capacity, length_scale_m, signal_var, noise_var,
                                noise_from_r2)
        self._bind(0, prior_mean, staged=False)

    @classmethod
    def field_of(cls, maps: BatchedMaps, field: int,
                 prior_mean: float | str) -> BatchedStrengthMapper:
        """The mapper of field ``field`` of ``maps`` (N fields' maps shared by a batch of
        episodes), reset to ``prior_mean``. Its footsteps are staged, not mapped:
        :meth:`BatchedMaps.flush` maps every field's footsteps of a step in one call (the
        same floats as a mapper of its own: BatchedGP's bit rule)."""
        new = object.__new__(cls)
        new.grid = maps.grid
        new.maps = maps
        new._bind(field, prior_mean, staged=True)
        return new

    def _bind(self, field: int, prior_mean: float | str, staged: bool) -> None:
        self._i = int(field)
        self._staged = staged
        self.maps.reset(self._i, prior_mean)
        self.alpha_gp = _GridState(self.maps, "alpha", self._i)
        self.fitness_gp = _GridState(self.maps, "fitness", self._i)

    @property
    def n_measurements(self) -> int:
        """Number of footsteps mapped (staged ones count once flushed)."""
        return int(self.maps.gp._n[self._i])

    def add_measurement(self, xy: np.ndarray, alpha_ncm3: float, r2: float) -> None:
        """Add one footstep: position (2,) [m], strength [N/cm³], R² (finite)."""
        self.add_measurements(np.asarray(xy, dtype=float)[None], [alpha_ncm3], [r2])

    def add_measurements(self, xy: np.ndarray, alpha_ncm3, r2) -> None:
        """Add m footsteps in order (xy (m, 2) [m], α (m,) [N/cm³], R² (m,) finite)."""
        r2 = np.asarray(r2, dtype=float)
        if r2.size and not np.isfinite(r2).all():
            raise ValueError("map.gp 'batched' maps footsteps with a finite R² only")
        m = r2.size
        if not m:
            return
        xy, alpha = np.asarray(xy, dtype=float), np.asarray(alpha_ncm3, dtype=float)
        if self._staged:
            self.maps.stage(self._i, xy, alpha, r2)
        else:
            self.maps.update(np.full(m, self._i, dtype=np.int64), xy, alpha, r2)

    def fit_hyperparameters(self, *args, **kwargs):
        raise ValueError("map.gp 'batched' keeps the configured kernel: hyperparameter fits "
                         "(map.fit_every) need map.gp 'incremental'")

    def mean_map(self) -> np.ndarray:
        """(ny, nx) strength posterior mean [N/cm³] (NaN: running prior without data):
        (m + w_y) − m·w_1 with m the prior in effect (fixed, or the data mean)."""
        m = float(self.maps.prior_alpha[self._i])
        w = self.maps.w_alpha[self._i]
        return ((m + w[0]) - m * w[1]).reshape(self.grid.shape)

    def std_map(self) -> np.ndarray:
        """(ny, nx) strength latent posterior std [N/cm³]."""
        return self.maps.gp.std(self._i)[0].copy()

    def fitness_map(self) -> np.ndarray:
        """(ny, nx) R² fitness map clipped to [0, 1]."""
        return np.clip(self.maps.gp.mean(self._i)[1], 0.0, 1.0)

    def copy(self) -> BatchedStrengthMapper:
        """Independent snapshot (a field of shared maps is copied with all of them).

        Raises:
            RuntimeError: footsteps staged and not yet flushed.
        """
        if self.maps._staged:
            raise RuntimeError("the shared maps hold staged footsteps; flush() them first")
        return _copy.deepcopy(self)

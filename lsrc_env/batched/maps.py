"""The map update of N fields behind one call: the engine's only per-field arithmetic of
any size, isolated so that another backend (a batched GP, a torch one) drops in.

A backend holds each field's strength and fitness kriging maps and exposes their grid state
as stacked arrays, which the observation windows
(:func:`lsrc_env.batched.kernels.observe_maps`) read:

- ``w_alpha`` (N, r, G), ``var_alpha`` (N, G), ``prior_alpha`` (N,): the strength GP's mean
  weights, latent variance and prior mean in effect (NaN for a running prior without data),
  as :attr:`~lsrc_env.mapping.gp.IncrementalGP.grid_weights` and
  :attr:`~lsrc_env.mapping.gp.IncrementalGP.prior_mean_value`;
- ``w_fitness`` (N, 1, G), ``prior_fitness`` (N,): the fitness GP's.

:meth:`MapBackend.reset` starts field i's maps empty; :meth:`MapBackend.update` adds one
step's footsteps of every field (flat arrays, grouped by field in ascending order). The
footsteps of one field in one step are added as the single env adds them (one measurement:
the shared row append of both maps; several: one exact block update), so a field's maps are
the single env's (:class:`LoopMaps`) or its kriging to round-off (:class:`BatchedMaps`).

- :class:`~lsrc_env.mapping.batched_maps.BatchedMaps` (the default): one
  :class:`~lsrc_env.mapping.batched.BatchedGP` of N fields × 2 maps, numpy backend; a
  step's footsteps go in by one ``add_many`` (a loop over the k ≤ 2 footsteps a field makes
  in a step, never over fields). Its stacked weight arrays are views of the GP's state (no
  copy). A field's maps are bit-identical whatever its batch (BatchedGP's bit rule), and
  the single env's with ``map.gp: batched``
  (:class:`~lsrc_env.mapping.batched_maps.BatchedStrengthMapper`); they equal the single
  env's default ``IncrementalGP`` pair to round-off (~1e-13 measured), not to the bit.
- :class:`LoopMaps`, the reference: one :class:`~lsrc_env.mapping.maps.StrengthMapper` per
  field (the single env's mapper), its weights copied into the stacked arrays after each
  update — a Python loop over the fields that stepped, bit-identical to the single env.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from lsrc_env.mapping.batched_maps import BatchedMaps
from lsrc_env.mapping.gp import storage_bytes
from lsrc_env.mapping.maps import MapGrid, StrengthMapper

__all__ = ["BatchedMaps", "LoopMaps", "MapBackend", "make_maps"]


class MapBackend(Protocol):
    """N fields' kriging maps (module docstring)."""

    w_alpha: np.ndarray
    var_alpha: np.ndarray
    prior_alpha: np.ndarray
    w_fitness: np.ndarray
    prior_fitness: np.ndarray

    def reset(self, i: int, prior_mean: float | str) -> None:
        """Start field ``i``'s maps with no footsteps, the strength prior ``prior_mean``
        (a float [N/cm³] or ``"running"``)."""

    def update(self, field: np.ndarray, xy: np.ndarray, alpha_ncm3: np.ndarray,
               r2: np.ndarray) -> np.ndarray:
        """Add the F footsteps (``field`` (F,) ascending, believed ``xy`` (F, 2) [m], α̂
        (F,) [N/cm³], R² (F,)); returns the fields that changed (ascending, unique)."""

    def nbytes(self) -> int:
        """Bytes the backend holds now."""


class LoopMaps:
    """One :class:`~lsrc_env.mapping.maps.StrengthMapper` per field (module docstring).

    Args:
        num_fields: N.
        grid: the fields' map grid.
        map_config: the config's ``map`` section (kernel, noise, prior, R² weighting).
        capacity: footsteps an episode can map (each GP is allocated for them at reset).
    """

    def __init__(self, num_fields: int, grid: MapGrid, map_config, capacity: int) -> None:
        m = map_config
        self.grid = grid
        self.config = m
        self.capacity = max(int(capacity), 1)
        g = grid.size
        rows = 2 if m.prior_mean == "running" else 1
        self.w_alpha = np.zeros((num_fields, rows, g))
        self.var_alpha = np.full((num_fields, g), float(m.signal_var))
        self.prior_alpha = np.full(num_fields, np.nan)
        self.w_fitness = np.zeros((num_fields, 1, g))
        self.prior_fitness = np.ones(num_fields)
        self.mappers: list[StrengthMapper | None] = [None] * num_fields

    @staticmethod
    def estimate_bytes(num_fields: int, grid: MapGrid, running_prior: bool,
                       capacity: int) -> float:
        """Bytes :class:`LoopMaps` holds for N fields whose GPs are full [bytes]."""
        g = grid.size
        ny, nx = grid.shape
        per_gp = storage_bytes(max(int(capacity), 1), g, nx + ny)
        stacked = 8.0 * g * ((2 if running_prior else 1) + 1 + 1)
        return float(num_fields) * (2 * per_gp + 8.0 * max(int(capacity), 1) + stacked)

    def reset(self, i: int, prior_mean: float | str) -> None:
        m = self.config
        self.mappers[i] = StrengthMapper(
            self.grid, length_scale_m=m.length_scale_m, signal_var=m.signal_var,
            noise_var=m.noise_var, prior_mean=prior_mean, noise_from_r2=m.noise_from_r2,
            capacity=self.capacity)
        self._copy(i)

    def update(self, field: np.ndarray, xy: np.ndarray, alpha_ncm3: np.ndarray,
               r2: np.ndarray) -> np.ndarray:
        changed, starts = np.unique(field, return_index=True)
        stops = [*starts[1:].tolist(), field.size]
        for i, start, stop in zip(changed.tolist(), starts.tolist(), stops):
            mapper = self.mappers[i]
            if stop - start == 1:  # as TeamBelief.add_footsteps
                mapper.add_measurement(xy[start], float(alpha_ncm3[start]), float(r2[start]))
            else:
                mapper.add_measurements(xy[start:stop], alpha_ncm3[start:stop],
                                        r2[start:stop])
            self._copy(i)
        return changed

    def _copy(self, i: int) -> None:
        mapper = self.mappers[i]
        gp, fit = mapper.alpha_gp, mapper.fitness_gp
        w, var = gp.grid_weights
        self.w_alpha[i], self.var_alpha[i] = w, var
        self.prior_alpha[i] = gp.prior_mean_value
        self.w_fitness[i] = fit.grid_weights[0]
        self.prior_fitness[i] = fit.prior_mean_value

    def nbytes(self) -> int:
        arrays = (self.w_alpha, self.var_alpha, self.prior_alpha, self.w_fitness,
                  self.prior_fitness)
        total = sum(a.nbytes for a in arrays)
        for mapper in self.mappers:
            if mapper is None:
                continue
            for gp in (mapper.alpha_gp, mapper.fitness_gp):
                total += sum(getattr(gp, name).nbytes for name in (*gp._tables(), "_chol",
                                                                    "_w", "_var"))
            total += mapper._r2.nbytes
        return int(total)


def make_maps(kind: str, num_fields: int, grid: MapGrid, map_config, capacity: int):
    """The map backend ``kind`` (``"batched"``: :class:`BatchedMaps`, ``"loop"``:
    :class:`LoopMaps`)."""
    if kind == "batched":
        return BatchedMaps.from_config(num_fields, grid, map_config, capacity)
    if kind == "loop":
        return LoopMaps(num_fields, grid, map_config, capacity)
    raise ValueError(f"maps must be one of ['batched', 'loop'], got {kind!r}")

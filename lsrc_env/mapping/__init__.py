"""Mapping stage of the LSRC pipeline (SPEC §4): online kriging of the scout's footsteps.

- :class:`IncrementalGP` — exact incremental GP regression on a fixed grid (paper kernel
  C·RBF(l) + White(n), l = 0.5 m, n = 0.2, C = 5), latent std, explicit prior mean, optional
  noise variance per measurement.
- :class:`BatchedGP` — the same kriging for N independent fields × M maps in one call (the
  map update of a batched engine; numpy or torch backend), :func:`batched_gp_bytes` its
  memory (:mod:`lsrc_env.mapping.batched`).
- :class:`LocalGP` — local kriging for big fields: each tile of the grid exact on the
  measurements within a radius of it (14 length scales), so a measurement's cost and storage
  do not grow with the field; the mean within 1e-3 of the exact GP (``docs/local_mapper.md``).
- :class:`MapGrid`, :class:`StrengthMapper` — the α strength/uncertainty maps and the R² model
  fitness map, with atomic npz output (:func:`load_map_npz` reads it back); optional
  R²-weighted footstep noise (:func:`r2_noise_scale`) and hyperparameter fitting.
- :func:`fit_hyperparameters`, :func:`cross_validate_hyperparameters` — l, C, n by maximum
  marginal likelihood on any (xy, values) set, and their k-fold held-out check
  (:mod:`lsrc_env.mapping.hyperparameters`).
- ``lsrc_env.mapping.plots.save_map_figure`` — PNG of the maps (imports matplotlib, so it is
  not imported here).
"""

from lsrc_env.mapping.batched import BatchedGP, batched_gp_bytes
from lsrc_env.mapping.gp import IncrementalGP
from lsrc_env.mapping.hyperparameters import (
    PAPER_HYPERPARAMETERS,
    CrossValidation,
    HyperparameterFit,
    Hyperparameters,
    cross_validate_hyperparameters,
    fit_hyperparameters,
    log_marginal_likelihood,
)
from lsrc_env.mapping.local import LocalGP
from lsrc_env.mapping.maps import (
    MapData,
    MapFileError,
    MapGrid,
    StrengthMapper,
    load_map_npz,
    r2_noise_scale,
)

__all__ = ["PAPER_HYPERPARAMETERS", "BatchedGP", "CrossValidation", "HyperparameterFit",
           "Hyperparameters", "IncrementalGP", "LocalGP", "MapData", "MapFileError", "MapGrid",
           "StrengthMapper", "batched_gp_bytes", "cross_validate_hyperparameters",
           "fit_hyperparameters", "load_map_npz", "log_marginal_likelihood",
           "r2_noise_scale"]

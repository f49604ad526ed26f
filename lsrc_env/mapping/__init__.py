"""Mapping stage of the LSRC pipeline (SPEC §4): online kriging of the scout's footsteps.

- :class:`IncrementalGP` — exact incremental GP regression on a fixed grid (paper kernel
  C·RBF(l) + White(n), l = 0.5 m, n = 0.2, C = 5), latent std, explicit prior mean.
- :class:`MapGrid`, :class:`StrengthMapper` — the α strength/uncertainty maps and the R² model
  fitness map, with atomic npz output (:func:`load_map_npz` reads it back).
- ``lsrc_env.mapping.plots.save_map_figure`` — PNG of the maps (imports matplotlib, so it is
  not imported here).
"""

from lsrc_env.mapping.gp import IncrementalGP
from lsrc_env.mapping.maps import MapData, MapFileError, MapGrid, StrengthMapper, load_map_npz

__all__ = ["IncrementalGP", "MapData", "MapFileError", "MapGrid", "StrengthMapper",
           "load_map_npz"]

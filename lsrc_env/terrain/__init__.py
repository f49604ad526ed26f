"""terrain stage of the LSRC pipeline: the true regolith field (see docs/DESIGN.md).

- :class:`RegolithField`: strength α [N/cm³], crusts, elevation on a uniform grid, with
  cheap bilinear look-ups used inside ``env.step``.
- :func:`make_scenario` / :data:`SCENARIOS`: the paper's scenarios (``ames_lhs1``,
  ``ames_chrono``, ``white_sands``) and the default ``procedural`` one.
- :mod:`~lsrc_env.terrain.procedural`: generator objects (``__call__(rng) -> RegolithField``)
  and layers for procedural fields.
"""

from lsrc_env.terrain.fields import RegolithField
from lsrc_env.terrain.procedural import (
    CellPatchwork,
    Crusts,
    Elevation,
    FieldGenerator,
    GaussianRandomField,
    GridSpec,
    Layer,
    Layered,
    SoftPockets,
    default_generator,
    gaussian_random_field,
)
from lsrc_env.terrain.scenarios import AMES_LHS1_TABLE_NCM3, SCENARIOS, make_scenario

__all__ = [
    "AMES_LHS1_TABLE_NCM3",
    "SCENARIOS",
    "CellPatchwork",
    "Crusts",
    "Elevation",
    "FieldGenerator",
    "GaussianRandomField",
    "GridSpec",
    "Layer",
    "Layered",
    "RegolithField",
    "SoftPockets",
    "default_generator",
    "gaussian_random_field",
    "make_scenario",
]

"""The Project Chrono twin of the Ames LHS-1 testbed (paper, App. A.2): every 1 m cell scaled to
a uniform 3 m × 3 m cell, a 12 m (x) × 18 m (y) field, flat; nothing is random.

Its cell values (``scenario.ames_chrono.cells``): ``paper`` (default), the Traveler means of
Table A.1; ``twin``, the values the lab's public twin actually sets
(QianLabUSC/kinematic_soft_terrain_simulator, ``VariableSoilParams::getMatrixValues``), which
differ from the table in three cells: y = 1–2 m, x = 1–2 m reads 1.14 (table 1.04); y = 2–3 m
and 3–4 m, x = 3–4 m read 2.35 and 2.41 (table 1.65, 1.71). ``cells: twin`` with
``truth.soil: chrono_twin`` is the twin verbatim (``configs/ames_chrono_twin.yaml``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3, _ames_preparation_names
from lsrc_env.scenarios.base import Scenario, register_scenario
from lsrc_env.schema import StrictModel
from lsrc_env.terrain.fields import RegolithField
from lsrc_env.terrain.procedural import GridSpec, whole_cells

__all__ = ["CHRONO_CELL_M", "CHRONO_TWIN_TABLE_NCM3", "AmesChrono", "Params"]

#: The twin's cell [m].
CHRONO_CELL_M = 3.0
#: The twin's own cell values [N/cm³], rows y = 0–1 … 5–6 m, columns x = 0–1 … 3–4 m
#: (``VariableSoilParams::getMatrixValues``, to the digits it carries).
CHRONO_TWIN_TABLE_NCM3 = np.array([
    [4.168627199610553, 1.1639668053843606, 0.30710529885675586, 0.7411819632794852],
    [4.932041832944858, 1.141251517039624, 0.297053272411554, 0.2773089503787785],
    [4.461092501564501, 5.7528175636322985, 1.4108898440679434, 2.3547419484909445],
    [1.225502430363438, 4.037080618643726, 3.927288882222732, 2.4097770750500039],
    [0.35158336758125375, 0.35430858539762444, 5.984094557388797, 4.867289332822818],
    [1.0330253761084038, 0.5566564093020394, 8.3833557993208, 4.156732259680446],
])
CHRONO_TWIN_TABLE_NCM3.setflags(write=False)


class Params(StrictModel):
    """The twin's parameters (config section ``scenario.ames_chrono``).

    Attributes:
        cells: ``paper`` (Table A.1) or ``twin`` (the values the lab's twin sets).
    """

    cells: Literal["paper", "twin"] = "paper"


def _ames_chrono(rng: np.random.Generator, resolution_m: float, params: Params) -> RegolithField:
    # The Chrono SCM terrain is parameterised by the cell averages (paper, Appendix A.2):
    # each 3 m cell is uniform, the surface flat. Nothing here is random.
    del rng
    table = CHRONO_TWIN_TABLE_NCM3 if params.cells == "twin" else AMES_LHS1_TABLE_NCM3
    ny_cells, nx_cells = table.shape
    grid = GridSpec(nx_cells * CHRONO_CELL_M, ny_cells * CHRONO_CELL_M, resolution_m)
    cell_px = whole_cells(CHRONO_CELL_M, resolution_m, "the 3 m Chrono cell")
    return RegolithField(
        name="ames_chrono", x_m=grid.x_m, y_m=grid.y_m,
        alpha_ncm3=np.kron(table, np.ones((cell_px, cell_px))),
        prior_mean_ncm3=float(table.mean()),
        meta={"cell_size_m": CHRONO_CELL_M, "preparation": _ames_preparation_names(),
              "cells": params.cells})


@register_scenario
class AmesChrono(Scenario):
    """The Chrono twin of ames_lhs1 (module docstring); default starts and goals."""

    name = "ames_chrono"
    summary = "Chrono twin of ames_lhs1, uniform 3 m cells, 12 m × 18 m"
    default_resolution_m = 0.1
    Params = Params

    def make_field(self, rng, resolution_m, params=None) -> RegolithField:
        return _ames_chrono(rng, resolution_m, params or Params())

    def size_m(self, params=None) -> tuple[float, float]:
        ny, nx = AMES_LHS1_TABLE_NCM3.shape
        return nx * CHRONO_CELL_M, ny * CHRONO_CELL_M

"""Procedural fields (SPEC §8): a Gaussian random field of log strength (the GP's own kernel
family, so map error measures the estimator, not kernel mismatch) or an Ames-like patchwork
of prepared cells, with soft pockets, crust patches and optional relief; every seed draws a
new field. Its size and texture are parameters (:class:`Params`, the config section
``scenario.procedural``); starts and goals are the defaults of
:class:`~lsrc_env.scenarios.base.Scenario`.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from lsrc_env.errors import check_memory
from lsrc_env.scenarios.base import Scenario, register_scenario
from lsrc_env.schema import LengthScale, Pos, StrictModel
from lsrc_env.terrain import procedural as P
from lsrc_env.terrain.fields import RegolithField

__all__ = ["Params", "Procedural", "procedural_generator"]

#: Memory of the generator's FFT torus per cell [bytes] (about 64 measured per cell of each
#: Gaussian random field's torus, with a margin).
TORUS_CELL_BYTES = 96
#: The most soft pockets, and the most crust patches, a field may hold.
MAX_PATCHES = 100_000


class Params(StrictModel):
    """The procedural scenario's parameters (the config section ``scenario.procedural``).

    ``kind: grf`` draws log α from the GP's RBF kernel family (median, sigma_log,
    length_scale_m); ``patchwork`` draws Ames-like prepared cells of ``cell_size_m``. Soft
    pockets, crust patches and relief are layered on top.
    """

    width_m: Pos = 10.0
    height_m: Pos = 10.0
    kind: Literal["grf", "patchwork"] = "grf"
    median_alpha_ncm3: Annotated[float, Field(gt=0.0, le=1e4)] = 1.5
    # exp(±5 sigma_log) around the median: 5 spans strengths 1e-11 to 1e11 times it.
    sigma_log: Annotated[float, Field(ge=0.0, le=5.0)] = 0.7
    length_scale_m: LengthScale = 0.5
    cell_size_m: LengthScale = 1.0
    # Each pocket or crust costs its own box of cells (terrain.procedural.patch_window), so a
    # 1 km field may hold thousands.
    soft_pockets: Annotated[int, Field(ge=0, le=MAX_PATCHES)] = 3
    soft_alpha_ncm3: Annotated[list[Pos], Field(min_length=2, max_length=2)] = [0.05, 0.3]
    soft_radius_m: Annotated[list[Pos], Field(min_length=2, max_length=2)] = [0.3, 0.8]
    crusts: Annotated[int, Field(ge=0, le=MAX_PATCHES)] = 2
    elevation: bool = True


def procedural_generator(pc: Params, resolution_m: float) -> P.Layered:
    """The :mod:`lsrc_env.terrain.procedural` generator the parameters ``pc`` describe."""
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


@register_scenario
class Procedural(Scenario):
    """Procedural fields (module docstring); default starts and goals."""

    name = "procedural"
    summary = "10 m × 10 m RBF log-normal GRF with soft pockets, crusts and relief"
    default_resolution_m = 0.1
    Params = Params

    def make_field(self, rng, resolution_m, params=None) -> RegolithField:
        return procedural_generator(params or Params(), resolution_m)(rng)

    def size_m(self, params=None) -> tuple[float, float]:
        pc = params or Params()
        return pc.width_m, pc.height_m

    def memory_knob(self) -> str:
        return ("use a larger scenario.resolution_m or a smaller scenario.procedural.width_m / "
                "height_m")

    def check_memory(self, params, resolution_m: float) -> None:
        """The field, then the generator's FFT tori (padded by a few length scales)."""
        super().check_memory(params, resolution_m)
        pc = params or Params()
        nx, ny = pc.width_m / resolution_m, pc.height_m / resolution_m
        # The generator pads each random field by _PAD_LENGTH_SCALES of its length scale; the
        # relief layer has its own, longer one.
        scales = [pc.length_scale_m] + ([P.Elevation().length_scale_m] if pc.elevation else [])
        pad = P._PAD_LENGTH_SCALES * max(scales) / resolution_m
        torus = max(nx + pad, 2 * pad) * max(ny + pad, 2 * pad)
        check_memory(torus * TORUS_CELL_BYTES,
                     f"the procedural field's FFT torus of {torus:.3g} cells (length scale "
                     f"{max(scales):g} m at {resolution_m:g} m cells)",
                     "use a smaller scenario.procedural.length_scale_m or a larger "
                     "scenario.resolution_m")

    def resized(self, params, width_m, height_m) -> dict:
        return {k: v for k, v in (("width_m", width_m), ("height_m", height_m)) if v is not None}

"""The paper's scenarios (SPEC §8) and the scenario registry.

- ``ames_lhs1``: the NASA Ames SSERVI LHS-1 testbed, 4 m (x) × 6 m (y) of 1 m prepared cells.
- ``ames_chrono``: its Project Chrono twin, every cell scaled to 3 m × 3 m (12 m × 18 m).
- ``white_sands``: a 10 m (x) × 15 m (y) barchan slip face and interdune with crusts.
- ``procedural``: the default procedural generator (:func:`procedural.default_generator`).

``make_scenario(name, rng, resolution_m)`` builds one; ``SCENARIOS`` lists them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lsrc_env.terrain.fields import RegolithField
from lsrc_env.terrain.procedural import (
    AMES_PREPARATIONS,
    LOOSE_SAND_ALPHA_NCM3,
    WHITE_SANDS_ALPHA_NCM3,
    WHITE_SANDS_CRUST_STRENGTH_NCM2,
    WHITE_SANDS_CRUST_THICKNESS_CM,
    WHITE_SANDS_NUGGET_SIGMA_LOG,
    WHITE_SANDS_SPATIAL_SIGMA_LOG,
    GridSpec,
    crust_patches,
    default_generator,
    gaussian_random_field,
    preparation_of,
    taper,
    textured_cells,
    whole_cells,
)

# ---------------------------------------------------------------------------------------------
# NASA Ames LHS-1 testbed and its Chrono twin
# ---------------------------------------------------------------------------------------------

#: Mean Traveler strength per 1 m cell [N/cm³] (paper, Table "Stiffness parameter matrix"):
#: rows y = 0-1 ... 5-6 m, columns x = 0-1 ... 3-4 m.
AMES_LHS1_TABLE_NCM3 = np.array([
    [4.17, 1.16, 0.31, 0.74],
    [4.93, 1.04, 0.30, 0.28],
    [4.46, 5.75, 1.41, 1.65],
    [1.23, 4.04, 3.93, 1.71],
    [0.35, 0.35, 5.98, 4.87],
    [1.03, 0.56, 8.38, 4.16],
])
AMES_LHS1_TABLE_NCM3.setflags(write=False)

AMES_CELL_M = 1.0
CHRONO_CELL_M = 3.0
# Texture of a prepared cell: raking and tamping leave structure at the tool scale.
AMES_TEXTURE_LENGTH_M = 0.15
# The LiDAR scan after preparation: height std 1.66 cm (paper). The length scale of that
# roughness is not reported; 0.5 m keeps the surface visibly flat (slopes of a few degrees).
AMES_HEIGHT_STD_M = 0.0166
AMES_HEIGHT_LENGTH_M = 0.5


def _ames_preparation_names() -> np.ndarray:
    return np.array([[preparation_of(v).name for v in row] for row in AMES_LHS1_TABLE_NCM3])


def _ames_lhs1(rng: np.random.Generator, resolution_m: float) -> RegolithField:
    ny_cells, nx_cells = AMES_LHS1_TABLE_NCM3.shape
    grid = GridSpec(nx_cells * AMES_CELL_M, ny_cells * AMES_CELL_M, resolution_m)
    cell_px = whole_cells(AMES_CELL_M, resolution_m, "the 1 m Ames cell")
    class_cv = {prep.name: prep.cv for prep in AMES_PREPARATIONS}
    names = _ames_preparation_names()
    texture = gaussian_random_field(grid.shape, resolution_m, AMES_TEXTURE_LENGTH_M, rng)
    relief = gaussian_random_field(grid.shape, resolution_m, AMES_HEIGHT_LENGTH_M, rng)
    return RegolithField(
        name="ames_lhs1", x_m=grid.x_m, y_m=grid.y_m,
        alpha_ncm3=textured_cells(AMES_LHS1_TABLE_NCM3, np.vectorize(class_cv.get)(names),
                                  cell_px, texture),
        elevation_m=AMES_HEIGHT_STD_M * (relief - relief.mean()) / relief.std(),
        # The design mean of the prepared cells: what the team knew before scouting.
        prior_mean_ncm3=float(AMES_LHS1_TABLE_NCM3.mean()),
        meta={"cell_size_m": AMES_CELL_M, "preparation": names})


def _ames_chrono(rng: np.random.Generator, resolution_m: float) -> RegolithField:
    # The Chrono SCM terrain is parameterised by the cell averages (paper, Appendix A.2):
    # each 3 m cell is uniform, the surface flat. Nothing here is random.
    del rng
    ny_cells, nx_cells = AMES_LHS1_TABLE_NCM3.shape
    grid = GridSpec(nx_cells * CHRONO_CELL_M, ny_cells * CHRONO_CELL_M, resolution_m)
    cell_px = whole_cells(CHRONO_CELL_M, resolution_m, "the 3 m Chrono cell")
    return RegolithField(
        name="ames_chrono", x_m=grid.x_m, y_m=grid.y_m,
        alpha_ncm3=np.kron(AMES_LHS1_TABLE_NCM3, np.ones((cell_px, cell_px))),
        prior_mean_ncm3=float(AMES_LHS1_TABLE_NCM3.mean()),
        meta={"cell_size_m": CHRONO_CELL_M, "preparation": _ames_preparation_names()})


# ---------------------------------------------------------------------------------------------
# White Sands: barchan slip face, loose-sand tongue, firm interdune, crusts
# ---------------------------------------------------------------------------------------------

WHITE_SANDS_SIZE_M = (10.0, 15.0)
#: Intended rover start [m], on a firm pad: within this radius the texture is never softer than
#: the interdune's median (a rover is set down where the team knows the ground carries it),
#: tapering to the plain texture over the last 0.3 m.
WHITE_SANDS_START_XY = (2.0, 1.2)
WHITE_SANDS_START_PAD_M = 0.9
#: Centres of the two interdune crust patches [m], the science targets in visiting order.
WHITE_SANDS_CRUST_CENTRES_XY = ((1.8, 6.3), (8.2, 3.4))
WHITE_SANDS_CRUST_RADIUS_M = 0.7
#: Granular strength under a crust [N/cm³]: the moist, uncemented sand the crust caps, taken
#: as the lab's dense packing (Traveler GB_V0625 traces: 1.05-1.40 N/cm³). A crust on rigid
#: ground would carry no load and leave no mark in the force trace; on this substrate it
#: breaks under the scout's toe and the force drops (the non-linear response of the paper).
WHITE_SANDS_SUBCRUST_ALPHA_NCM3 = 1.2
WHITE_SANDS_CRUST_EDGE_M = 0.2
# Loose-sand tongue (avalanche apron of the slip face running out onto the interdune): a
# capsule around this axis, loose core radius, and the width over which it grades to firm.
WHITE_SANDS_TONGUE_AXIS_XY = ((5.0, 4.4), (5.0, 9.0))
WHITE_SANDS_TONGUE_CORE_M = 1.2
WHITE_SANDS_TONGUE_EDGE_M = 0.8
# Slip face: its toe, the horizontal run from toe to brink, the dune height above the toe, and
# the rounding of toe and brink. With the interdune's regional rise the slip face stands at
# about 34° (gypsum sand's angle of repose) and the transect spans 1184-1189 m (LiDAR).
WHITE_SANDS_TOE_Y_M = 8.3
WHITE_SANDS_SLIP_RUN_M = 6.0
WHITE_SANDS_DUNE_HEIGHT_M = 3.5
WHITE_SANDS_ROUNDING_M = 0.6
WHITE_SANDS_DATUM_M = 1184.0
WHITE_SANDS_RISE_PER_M = 0.1
WHITE_SANDS_APRON_HEIGHT_M = 0.15
WHITE_SANDS_APRON_WIDTH_M = 1.0
# Fine texture (the only random part): log α and crust stress are GRFs at these scales.
WHITE_SANDS_TEXTURE_LENGTH_M = 0.3
WHITE_SANDS_CRUST_TEXTURE_LENGTH_M = 0.2


def _distance_to_segment(x: np.ndarray, y: np.ndarray, a: tuple[float, float],
                         b: tuple[float, float]) -> np.ndarray:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(x - (ax + t * dx), y - (ay + t * dy))


def _softplus(u: np.ndarray, width: float) -> np.ndarray:
    return width * np.logaddexp(0.0, u / width)


@dataclass(frozen=True)
class WhiteSandsLayout:
    """The deterministic part of the White Sands scenario on a grid.

    Attributes:
        looseness: (ny, nx) in [0, 1]; 1 = loose slip-face sand, 0 = firm interdune. log α
            and its spread blend linearly between the two classes with it.
        elevation_m: (ny, nx) surface elevation [m].
    """

    looseness: np.ndarray
    elevation_m: np.ndarray

    @property
    def median_alpha_ncm3(self) -> np.ndarray:
        """(ny, nx) median α [N/cm³], the field without its fine texture."""
        return np.exp((1.0 - self.looseness) * np.log(WHITE_SANDS_ALPHA_NCM3.median)
                      + self.looseness * np.log(LOOSE_SAND_ALPHA_NCM3.median))

    @property
    def sigma_log(self) -> np.ndarray:
        """(ny, nx) std of log α of the fine texture (the interdune's spatial part: its
        nugget is in ``meta["nugget_sigma_log"]``)."""
        return ((1.0 - self.looseness) * WHITE_SANDS_SPATIAL_SIGMA_LOG
                + self.looseness * LOOSE_SAND_ALPHA_NCM3.sigma_log)


def white_sands_layout(x: np.ndarray, y: np.ndarray) -> WhiteSandsLayout:
    """Looseness and elevation of the White Sands transect at cell centres.

    Args:
        x, y: (ny, nx) cell-centre coordinates [m].
    """
    tongue_distance = _distance_to_segment(x, y, *WHITE_SANDS_TONGUE_AXIS_XY)
    tongue = taper(tongue_distance, WHITE_SANDS_TONGUE_CORE_M, WHITE_SANDS_TONGUE_EDGE_M)
    # The slip face is loose from its toe up; it grades to firm over the rounding below the toe.
    slip_face = taper(WHITE_SANDS_TOE_Y_M - y, 0.0, WHITE_SANDS_ROUNDING_M)
    above_toe = y - WHITE_SANDS_TOE_Y_M
    # A ramp with rounded ends: 0 below the toe, 1 above the brink, slope 1/run in between.
    ramp = (_softplus(above_toe, WHITE_SANDS_ROUNDING_M)
            - _softplus(above_toe - WHITE_SANDS_SLIP_RUN_M, WHITE_SANDS_ROUNDING_M)
            ) / WHITE_SANDS_SLIP_RUN_M
    apron = WHITE_SANDS_APRON_HEIGHT_M * np.exp(
        -0.5 * (tongue_distance / WHITE_SANDS_APRON_WIDTH_M) ** 2)
    elevation = (WHITE_SANDS_DATUM_M + WHITE_SANDS_RISE_PER_M * y
                 + WHITE_SANDS_DUNE_HEIGHT_M * ramp + apron)
    return WhiteSandsLayout(looseness=np.maximum(tongue, slip_face), elevation_m=elevation)


def _white_sands(rng: np.random.Generator, resolution_m: float) -> RegolithField:
    grid = GridSpec(*WHITE_SANDS_SIZE_M, resolution_m)
    x, y = grid.mesh()
    layout = white_sands_layout(x, y)
    texture = gaussian_random_field(grid.shape, resolution_m, WHITE_SANDS_TEXTURE_LENGTH_M, rng)
    crust_texture = gaussian_random_field(grid.shape, resolution_m,
                                          WHITE_SANDS_CRUST_TEXTURE_LENGTH_M, rng)
    centres = np.array(WHITE_SANDS_CRUST_CENTRES_XY)
    strength, thickness = crust_patches(
        x, y, centres, np.full(len(centres), WHITE_SANDS_CRUST_RADIUS_M),
        np.full(len(centres), WHITE_SANDS_CRUST_THICKNESS_CM), WHITE_SANDS_CRUST_STRENGTH_NCM2,
        WHITE_SANDS_CRUST_EDGE_M, crust_texture)
    # Under a crust the granular strength blends to the sub-crust sand with the crust's
    # thickness (full inside the patch, tapering over its rim).
    capped = thickness / WHITE_SANDS_CRUST_THICKNESS_CM
    log_alpha = np.log(layout.median_alpha_ncm3) + layout.sigma_log * texture
    log_alpha = (1.0 - capped) * log_alpha + capped * (
        np.log(WHITE_SANDS_SUBCRUST_ALPHA_NCM3) + LOOSE_SAND_ALPHA_NCM3.sigma_log * texture)
    pad = np.clip((WHITE_SANDS_START_PAD_M - np.hypot(x - WHITE_SANDS_START_XY[0],
                                                     y - WHITE_SANDS_START_XY[1])) / 0.3, 0, 1)
    log_alpha += pad * np.maximum(np.log(WHITE_SANDS_ALPHA_NCM3.median) - log_alpha, 0.0)
    return RegolithField(
        name="white_sands", x_m=grid.x_m, y_m=grid.y_m,
        alpha_ncm3=np.exp(log_alpha),
        crust_strength_ncm2=strength, crust_thickness_cm=thickness,
        elevation_m=layout.elevation_m,
        # The site's Traveler campaign: what a random interdune spot reads before scouting.
        prior_mean_ncm3=WHITE_SANDS_ALPHA_NCM3.median,
        meta={"start_xy": np.array(WHITE_SANDS_START_XY), "crust_centres_xy": centres,
              "nugget_sigma_log": WHITE_SANDS_NUGGET_SIGMA_LOG})


# ---------------------------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------------------------


def _procedural(rng: np.random.Generator, resolution_m: float) -> RegolithField:
    return default_generator(resolution_m)(rng)


@dataclass(frozen=True)
class Scenario:
    """A registered scenario.

    Attributes:
        name: registry key. build: ``(rng, resolution_m) -> RegolithField``.
        default_resolution_m: grid cell size used when none is given [m].
        summary: one line for listings.
    """

    name: str
    build: Callable[[np.random.Generator, float], RegolithField]
    default_resolution_m: float
    summary: str


SCENARIOS: dict[str, Scenario] = {
    s.name: s for s in (
        Scenario("ames_lhs1", _ames_lhs1, 0.05,
                 "NASA Ames LHS-1 testbed, 4 m × 6 m, 1 m tamped/raked/sifted cells"),
        Scenario("ames_chrono", _ames_chrono, 0.1,
                 "Chrono twin of ames_lhs1, uniform 3 m cells, 12 m × 18 m"),
        Scenario("white_sands", _white_sands, 0.1,
                 "White Sands barchan slip face + interdune, 10 m × 15 m, loose tongue, crusts"),
        Scenario("procedural", _procedural, 0.1,
                 "10 m × 10 m RBF log-normal GRF with soft pockets, crusts and relief"),
    )
}


def make_scenario(name: str, rng: np.random.Generator | int | None = None,
                  resolution_m: float | None = None) -> RegolithField:
    """Build a scenario's true field.

    Args:
        name: a key of :data:`SCENARIOS`.
        rng: source of the fine texture: a Generator, an int seed, or None for seed 0 (the
            canonical instance). The layouts of the paper scenarios do not depend on it.
        resolution_m: grid cell size [m]; must divide the scenario's cells and extents.
            None: the scenario's ``default_resolution_m``.

    Returns:
        The :class:`RegolithField`.

    Raises:
        ValueError: unknown name or a resolution that does not divide the scenario.
        TypeError: ``rng`` of another type.
    """
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; allowed: {sorted(SCENARIOS)}")
    scenario = SCENARIOS[name]
    if rng is None:
        rng = np.random.default_rng(0)
    elif isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        rng = np.random.default_rng(int(rng))
    elif not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, an int seed or None, got "
                        f"{type(rng).__name__}")
    if resolution_m is None:
        resolution_m = scenario.default_resolution_m
    if (not isinstance(resolution_m, (int, float)) or isinstance(resolution_m, bool)
            or not np.isfinite(resolution_m) or resolution_m <= 0):
        raise ValueError(f"resolution_m must be a finite number > 0 (metres), got "
                         f"{resolution_m!r}")
    return scenario.build(rng, float(resolution_m))

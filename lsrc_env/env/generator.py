"""Episode generators: the true field, the agents' starts and the rovers' goals.

A generator turns the config and two random streams into the initial world of an episode
(Jumanji style): :class:`ScenarioGenerator` draws the configured scenario's field (or calls
any ``field_generator``: a callable ``rng -> RegolithField``), places the scouts and rovers,
and picks the science goals. Scenario variants are generator objects, not flags: a hand-built
field for a test, a procedural curriculum, or a subclass that overrides :meth:`starts` or
:meth:`goals`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lsrc_env.config import EnvConfig, ProceduralConfig
from lsrc_env.env.dynamics import clamp_xy
from lsrc_env.errors import format_extent
from lsrc_env.terrain.fields import RegolithField

__all__ = ["EpisodeStart", "FieldGenerator", "ScenarioGenerator", "make_field",
           "procedural_generator"]

FieldGenerator = Callable[[np.random.Generator], RegolithField]


def procedural_generator(pc: ProceduralConfig, resolution_m: float):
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


def make_field(cfg: EnvConfig, rng: np.random.Generator) -> RegolithField:
    """The true field of the configured scenario (fine texture from ``rng``)."""
    from lsrc_env.terrain.scenarios import make_scenario

    sc = cfg.scenario
    if sc.name == "procedural":
        return procedural_generator(sc.procedural, sc.resolution_m or 0.1)(rng)
    return make_scenario(sc.name, rng=rng, resolution_m=sc.resolution_m)


@dataclass(frozen=True)
class EpisodeStart:
    """The initial world of an episode.

    Attributes:
        field: the TRUE field.
        scout_starts: one (2,) start per scout [m]. rover_starts: one (2,) per configured
            rover [m]. goals_xy: (k, 2) the rovers' science goals in visiting order [m].
    """

    field: RegolithField
    scout_starts: list[np.ndarray]
    rover_starts: list[np.ndarray]
    goals_xy: np.ndarray


#: Half-width of the firm square around a random rover start [m] (about a rover's half length).
START_CLEARANCE_M = 0.3


def _firm_cells(field: RegolithField, firm_alpha_ncm3: float, clearance_m: float) -> np.ndarray:
    """(n, 2) centres [m] of the field cells whose square of half-width ``clearance_m`` holds
    no strength below ``firm_alpha_ncm3`` [N/cm³] (clearance 0: the cells themselves)."""
    from scipy.ndimage import minimum_filter

    dx = float(abs(field.x_m[1] - field.x_m[0])) if len(field.x_m) > 1 else 1.0
    size = 2 * int(round(clearance_m / dx)) + 1
    alpha = field.alpha_ncm3
    ok = (minimum_filter(alpha, size=size, mode="nearest") if size > 1 else alpha) \
        >= firm_alpha_ncm3
    yy, xx = np.meshgrid(field.y_m, field.x_m, indexing="ij")
    return np.column_stack([xx[ok], yy[ok]])


class ScenarioGenerator:
    """The configured scenario, its starts and its goals.

    Args:
        cfg: the env config (scenario, agents' ``start_xy``, science targets).
        field_generator: callable ``rng -> RegolithField`` drawing each episode's field;
            None uses the configured scenario.
        firm_alpha_ncm3: random goals are drawn where the true strength is at least this
            [N/cm³] (the env passes twice the largest critical strength of its rovers: the
            task generator makes sure a goal is worth reaching; the agents only ever learn
            the goal positions), and random rover starts where the ground within
            :data:`START_CLEARANCE_M` is that firm.
    """

    def __init__(self, cfg: EnvConfig, field_generator: FieldGenerator | None = None,
                 firm_alpha_ncm3: float = 0.0) -> None:
        if field_generator is not None and not callable(field_generator):
            raise TypeError(f"field_generator must be a callable rng -> RegolithField or "
                            f"None, got {type(field_generator).__name__}")
        self.cfg = cfg
        self.field_generator = field_generator
        self.firm_alpha_ncm3 = float(firm_alpha_ncm3)

    def __repr__(self) -> str:
        src = (self.cfg.scenario.name if self.field_generator is None
               else getattr(self.field_generator, "__name__", repr(self.field_generator)))
        return f"ScenarioGenerator({src})"

    def __call__(self, rng_field: np.random.Generator, rng_spawn: np.random.Generator
                 ) -> EpisodeStart:
        """Draw an episode: the field from ``rng_field``, starts and goals from ``rng_spawn``."""
        field = (make_field(self.cfg, rng_field) if self.field_generator is None
                 else self.field_generator(rng_field))
        if not isinstance(field, RegolithField):
            raise TypeError(f"field_generator must return a RegolithField, got "
                            f"{type(field).__name__}")
        scouts, rovers = self.starts(field, rng_spawn)
        return EpisodeStart(field, scouts, rovers, self.goals(field, rovers, rng_spawn))

    def starts(self, field: RegolithField, rng: np.random.Generator
               ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Scout and rover starts: configured, else the scenario's intended start
        (``field.meta``), else scouts along the southern edge and rovers at random firm interior
        points of the southern third."""
        cfg = self.cfg
        scouts = [self._spawn(field, s.start_xy, "scout_start_xy", i, len(cfg.scouts), rng)
                  for i, s in enumerate(cfg.scouts)]
        # The firm start cells, found once per field and only if a rover needs them.
        firm = (functools.cache(lambda: _firm_cells(field, self.firm_alpha_ncm3,
                                                    START_CLEARANCE_M))
                if self.firm_alpha_ncm3 > 0 else None)
        rovers = [self._spawn(field, r.start_xy, "start_xy", i, len(cfg.scouts), rng,
                              firm_cells=firm)
                  for i, r in enumerate(cfg.rovers)]
        return scouts, rovers

    @staticmethod
    def _spawn(field: RegolithField, xy, meta_key: str, i: int, n_scouts: int,
               rng: np.random.Generator,
               firm_cells: Callable[[], np.ndarray] | None = None) -> np.ndarray:
        xmin, xmax, ymin, ymax = extent = field.extent
        if xy is not None:
            p = np.asarray(xy, dtype=float)
            if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
                raise ValueError(f"start_xy {p.tolist()} lies outside the field extent "
                                 f"{format_extent(extent)}")
            return p
        meta = field.meta.get(meta_key)
        if meta is not None:
            return np.asarray(meta, dtype=float).reshape(-1, 2)[i % len(np.atleast_2d(meta))]
        if meta_key == "scout_start_xy":
            # Scouts line up along the southern edge, the first in the south-west corner.
            frac = i / max(n_scouts - 1, 1)
            x, y, _ = clamp_xy(extent, float(xmin + 0.5 + frac * (xmax - xmin - 1.0)),
                               float(ymin + 0.5))
            return np.array([x, y])
        margin = 0.1 * min(xmax - xmin, ymax - ymin)
        lo = np.array([xmin + margin, ymin + margin])
        hi = np.array([xmax - margin, ymin + 0.3 * (ymax - ymin)])
        if firm_cells is not None:
            # A rover is deployed on firm ground: ``firm_cells()`` gives the cells with every
            # cell within START_CLEARANCE_M firm (a rover set down in a soft pocket is
            # stranded before any plan, whatever the scouts map). Without one in the box,
            # anywhere in it.
            cand = firm_cells()
            cand = cand[np.all((cand >= lo) & (cand <= hi), axis=1)]
            if len(cand):
                return cand[rng.integers(len(cand))].copy()
        return np.array([rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1])])

    def goals(self, field: RegolithField, starts: list[np.ndarray],
              rng: np.random.Generator) -> np.ndarray:
        """Science goals: configured, else a designed scenario's crust patches (a scenario
        with an intended ``start_xy``), else random firm points at least
        ``science.min_spacing_m`` from each other and from the rover starts."""
        sci = self.cfg.science
        if sci.targets_xy is not None:
            goals = np.asarray(sci.targets_xy, dtype=float).reshape(-1, 2)
            xmin, xmax, ymin, ymax = field.extent
            off = np.flatnonzero((goals[:, 0] < xmin) | (goals[:, 0] > xmax)
                                 | (goals[:, 1] < ymin) | (goals[:, 1] > ymax))
            if off.size:
                raise ValueError(f"science.targets_xy {goals[off].tolist()} lie outside the "
                                 f"field {format_extent(field.extent)}")
            return goals
        meta = field.meta.get("crust_centres_xy")
        if meta is not None and len(meta) >= 1 and "start_xy" in field.meta:
            return np.asarray(meta, dtype=float).reshape(-1, 2)[: sci.n_targets]
        cand = _firm_cells(field, self.firm_alpha_ncm3, 0.0)
        if len(cand) == 0:
            cand = _firm_cells(field, 0.0, 0.0)  # every cell (α > 0)
        goals: list[np.ndarray] = []
        for _ in range(sci.n_targets):
            away = np.ones(len(cand), dtype=bool)
            for g in goals + starts:
                away &= np.hypot(*(cand - g).T) >= sci.min_spacing_m
            pool = cand[away] if away.any() else cand
            goals.append(pool[rng.integers(len(pool))])
        return np.asarray(goals, dtype=float)

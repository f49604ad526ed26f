"""A scenario is one class: its true field, where the robots start, its goals, its defaults.

A :class:`Scenario` (VMAS style: one scenario file, its hooks beside its field) is registered
by name with :func:`register_scenario`; a config's ``scenario.name`` picks it. Its hooks:

- :meth:`Scenario.make_field` ``(rng, resolution_m, params) -> RegolithField``: the TRUE
  field of one episode (the fine texture from ``rng``);
- :meth:`Scenario.size_m`: the field's width and height [m] without building it (memory
  checks, the state's grid);
- :meth:`Scenario.scout_start`, :meth:`Scenario.rover_start`, :meth:`Scenario.goals`: where
  an agent without a configured ``start_xy`` starts, and the science goals when the config
  names none. The defaults: scouts along the southern edge, rovers at random firm points of
  the southern third, goals at random firm points ``min_spacing_m`` apart;
- :attr:`Scenario.Params`: a :class:`~lsrc_env.schema.StrictModel` of the scenario's own
  parameters, read from the config section named after it (``scenario.procedural: {...}``);
  None for a fixed testbed.

The environment's generator (:class:`lsrc_env.env.generator.ScenarioGenerator`) applies the
config's own starts and goals first and asks the scenario for the rest.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from lsrc_env.errors import check_memory
from lsrc_env.registry import Registry, same_definition
from lsrc_env.terrain.fields import RegolithField

__all__ = ["FIELD_CELL_BYTES", "SCENARIOS", "START_CLEARANCE_M", "Scenario", "available_scenarios",
           "firm_cells", "get_scenario", "make_scenario", "register_scenario"]

#: Memory of a true field per cell [bytes], with a margin over the measured peak (195 per
#: cell of a paper scenario's field).
FIELD_CELL_BYTES = 256
#: Half-width of the firm square around a random rover start [m] (about a rover's half length).
START_CLEARANCE_M = 0.3
#: Agents start this far inside the field edge [m] (the env's edge margin).
_EDGE_M = 1e-6


def firm_cells(field: RegolithField, firm_alpha_ncm3: float, clearance_m: float) -> np.ndarray:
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


class Scenario:
    """A registered scenario (module docstring). Subclasses set :attr:`name`,
    :attr:`summary`, :attr:`default_resolution_m` and implement :meth:`make_field`; the rest
    has defaults."""

    #: The registry key (``scenario.name``).
    name: ClassVar[str] = "custom"
    #: One line for listings.
    summary: ClassVar[str] = ""
    #: Field grid cell size when the config gives none [m].
    default_resolution_m: ClassVar[float] = 0.1
    #: The scenario's own parameters (a StrictModel), or None.
    Params: ClassVar[type | None] = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"

    # ------------------------------------------------------------------ the field
    def make_field(self, rng: np.random.Generator, resolution_m: float,
                   params: Any = None) -> RegolithField:
        """The TRUE field of one episode, on cells of ``resolution_m`` [m]."""
        raise NotImplementedError(f"{type(self).__name__} does not build a field")

    def size_m(self, params: Any = None) -> tuple[float, float]:
        """``(width, height)`` of the field [m]. The default builds it once at the default
        resolution and reads its extent."""
        xmin, xmax, ymin, ymax = self._extent(params)
        return xmax - xmin, ymax - ymin

    def _extent(self, params: Any) -> tuple[float, float, float, float]:
        # One build per parameter set and process (~50 ms for a paper testbed).
        key = None if params is None else params.model_dump_json()
        cache = self.__dict__.setdefault("_extents", {})
        if key not in cache:
            cache[key] = self.make_field(np.random.default_rng(0), self.default_resolution_m,
                                         params).extent
        return cache[key]

    def check_memory(self, params: Any, resolution_m: float) -> None:
        """Refuse a field whose memory estimate exceeds the limit, before it is built
        (:func:`lsrc_env.errors.check_memory`)."""
        width, height = self.size_m(params)
        nx, ny = width / resolution_m, height / resolution_m
        check_memory(nx * ny * FIELD_CELL_BYTES,
                     f"the true field of {nx:.3g} x {ny:.3g} cells ({width:g} m x {height:g} m "
                     f"at {resolution_m:g} m)", self.memory_knob())

    def memory_knob(self) -> str:
        """What makes the field smaller (a memory refusal names it)."""
        return "use a larger scenario.resolution_m"

    def resized(self, params: Any, width_m: float | None, height_m: float | None) -> dict:
        """The parameter overrides that give the field this size (the envs' ``width_m`` /
        ``height_m`` keywords).

        Raises:
            ValueError: the scenario has a fixed size (a testbed).
        """
        raise ValueError(f"width_m/height_m resize a field of adjustable size (the procedural "
                         f"scenario only); {self.name!r} has its testbed's size")

    # ------------------------------------------------------------------ starts and goals
    def scout_start(self, field: RegolithField, i: int, n_scouts: int,
                    rng: np.random.Generator) -> np.ndarray:
        """Scout ``i``'s start (of ``n_scouts``) [m]: along the southern edge, the first in
        the south-west corner."""
        xmin, xmax, ymin, _ = field.extent
        frac = i / max(n_scouts - 1, 1)
        return np.array(_inside(field.extent, xmin + 0.5 + frac * (xmax - xmin - 1.0),
                                ymin + 0.5))

    def rover_start(self, field: RegolithField, i: int, rng: np.random.Generator,
                    firm: Callable[[], np.ndarray] | None) -> np.ndarray:
        """Rover ``i``'s start [m]: a random point of the southern third (inset by a tenth
        of the field), on a cell ``firm()`` names (cells whose ground within
        :data:`START_CLEARANCE_M` carries the rovers) where there is one."""
        xmin, xmax, ymin, ymax = field.extent
        margin = 0.1 * min(xmax - xmin, ymax - ymin)
        lo = np.array([xmin + margin, ymin + margin])
        hi = np.array([xmax - margin, ymin + 0.3 * (ymax - ymin)])
        if firm is not None:
            # A rover is deployed on firm ground: a rover set down in a soft pocket is
            # stranded before any plan, whatever the scouts map. Without one in the box,
            # anywhere in it.
            cand = firm()
            cand = cand[np.all((cand >= lo) & (cand <= hi), axis=1)]
            if len(cand):
                return cand[rng.integers(len(cand))].copy()
        return np.array([rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1])])

    def goals(self, field: RegolithField, starts: list[np.ndarray], rng: np.random.Generator,
              n_targets: int, min_spacing_m: float, firm_alpha_ncm3: float) -> np.ndarray:
        """``n_targets`` science goals (k, 2) [m] in visiting order: random cells at least
        ``firm_alpha_ncm3`` strong, ``min_spacing_m`` from each other and the rover starts
        where the field allows."""
        cand = firm_cells(field, firm_alpha_ncm3, 0.0)
        if len(cand) == 0:
            cand = firm_cells(field, 0.0, 0.0)  # every cell (α > 0)
        goals: list[np.ndarray] = []
        for _ in range(n_targets):
            away = np.ones(len(cand), dtype=bool)
            for g in goals + starts:
                away &= np.hypot(*(cand - g).T) >= min_spacing_m
            pool = cand[away] if away.any() else cand
            goals.append(pool[rng.integers(len(pool))])
        return np.asarray(goals, dtype=float)


def _inside(extent, x: float, y: float) -> tuple[float, float]:
    xmin, xmax, ymin, ymax = extent
    return (min(max(float(x), xmin + _EDGE_M), xmax - _EDGE_M),
            min(max(float(y), ymin + _EDGE_M), ymax - _EDGE_M))


#: Every registered scenario (one instance of its class) by name, in registration order.
SCENARIOS = Registry("scenario")


def register_scenario(cls: type[Scenario]) -> type[Scenario]:
    """Class decorator: register one instance of a :class:`Scenario` subclass under its
    ``name`` (configs then accept it as ``scenario.name``).

    Raises:
        TypeError: not a Scenario subclass. ValueError: the name is taken by another class.
    """
    if not (isinstance(cls, type) and issubclass(cls, Scenario)):
        raise TypeError(f"register_scenario decorates a Scenario subclass, got {cls!r}")
    SCENARIOS.add(cls.name, cls(), same=lambda a, b: same_definition(type(a), type(b)))
    return cls


def available_scenarios() -> list[str]:
    """The registered scenarios' names."""
    return SCENARIOS.names()


def get_scenario(name: str) -> Scenario:
    """The registered scenario ``name``.

    Raises:
        ValueError: an unknown name (the message lists the registered ones).
    """
    return SCENARIOS.lookup(name)


def make_scenario(name: str, rng: np.random.Generator | int | None = None,
                  resolution_m: float | None = None, params: Any = None) -> RegolithField:
    """Build a scenario's true field.

    Args:
        name: a registered scenario (:data:`SCENARIOS`).
        rng: source of the fine texture: a Generator, an int seed, or None for seed 0 (the
            canonical instance). The layouts of the paper scenarios do not depend on it.
        resolution_m: grid cell size [m]; must divide the scenario's cells and extents.
            None: the scenario's ``default_resolution_m``.
        params: the scenario's parameters (an instance of its ``Params``, or a dict of
            them); None: its defaults.

    Returns:
        The :class:`~lsrc_env.terrain.fields.RegolithField`.

    Raises:
        ValueError: unknown name, bad parameters, or a resolution that does not divide the
            scenario. TypeError: ``rng`` of another type.
    """
    scenario = get_scenario(name)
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
    if scenario.Params is not None and not isinstance(params, scenario.Params):
        from lsrc_env.schema import validate

        params = validate(scenario.Params, params, source=f"<{name} parameters>")
    return scenario.make_field(rng, float(resolution_m), params)

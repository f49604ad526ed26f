"""Episode generators: the true field, the agents' starts and the rovers' goals.

A generator turns the config and two random streams into the initial world of an episode
(Jumanji style): :class:`ScenarioGenerator` asks the configured scenario
(:mod:`lsrc_env.scenarios`) for the field, the starts and the goals the config does not give
itself (an agent's ``start_xy``, ``science.targets_xy``). Any ``field_generator`` (a callable
``rng -> RegolithField``) stands in for the scenario's field, with the default starts and goals
of :class:`~lsrc_env.scenarios.base.Scenario`. Scenario variants are scenario classes or
generator objects, not flags.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lsrc_env.config import EnvConfig
from lsrc_env.errors import format_extent
from lsrc_env.random import episode_key
from lsrc_env.scenarios.base import START_CLEARANCE_M, Scenario, firm_cells
from lsrc_env.terrain.fields import RegolithField

__all__ = ["START_CLEARANCE_M", "EpisodeStart", "FieldGenerator", "ScenarioGenerator",
           "episode_streams"]

FieldGenerator = Callable[[np.random.Generator], RegolithField]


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


def episode_streams(master: np.random.Generator
                    ) -> tuple[np.random.Generator, int, np.random.Generator]:
    """An episode's randomness from the env's master generator: one SeedSequence drawn from
    it, spawned into the field's generator, the 64-bit key of the counter-based footstep
    noise (:func:`lsrc_env.random.episode_key`) and the spawns' and goals' generator, in that
    order (the first and third are the streams of the earlier four-way spawn, so fields,
    starts and goals of a seed are unchanged)."""
    ss = np.random.SeedSequence(master.integers(2**63))
    field_ss, sensor_ss, spawn_ss = ss.spawn(3)
    return (np.random.default_rng(field_ss), episode_key(sensor_ss),
            np.random.default_rng(spawn_ss))


class ScenarioGenerator:
    """The configured scenario, its starts and its goals.

    Args:
        cfg: the env config (scenario, agents' ``start_xy``, science targets).
        field_generator: callable ``rng -> RegolithField`` drawing each episode's field
            (with the default starts and goals); None uses the configured scenario.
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
        # A field generator's fields get the default starts and goals.
        self.scenario = cfg.scenario.scenario if field_generator is None else Scenario()
        self.firm_alpha_ncm3 = float(firm_alpha_ncm3)

    def __repr__(self) -> str:
        src = (self.cfg.scenario.name if self.field_generator is None
               else getattr(self.field_generator, "__name__", repr(self.field_generator)))
        return f"ScenarioGenerator({src})"

    def __call__(self, rng_field: np.random.Generator, rng_spawn: np.random.Generator
                 ) -> EpisodeStart:
        """Draw an episode: the field from ``rng_field``, starts and goals from ``rng_spawn``."""
        sc = self.cfg.scenario
        field = (self.scenario.make_field(rng_field, sc.field_resolution_m, sc.params)
                 if self.field_generator is None else self.field_generator(rng_field))
        if not isinstance(field, RegolithField):
            raise TypeError(f"field_generator must return a RegolithField, got "
                            f"{type(field).__name__}")
        scouts, rovers = self.starts(field, rng_spawn)
        return EpisodeStart(field, scouts, rovers, self.goals(field, rovers, rng_spawn))

    def starts(self, field: RegolithField, rng: np.random.Generator
               ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Scout and rover starts: configured, else the scenario's."""
        cfg, scenario = self.cfg, self.scenario
        n = len(cfg.scouts)
        scouts = [_configured(field, s.start_xy) if s.start_xy is not None
                  else scenario.scout_start(field, i, n, rng) for i, s in enumerate(cfg.scouts)]
        # The firm start cells, found once per field and only if a rover needs them.
        firm = (functools.cache(lambda: firm_cells(field, self.firm_alpha_ncm3,
                                                   START_CLEARANCE_M))
                if self.firm_alpha_ncm3 > 0 else None)
        rovers = [_configured(field, r.start_xy) if r.start_xy is not None
                  else scenario.rover_start(field, i, rng, firm) for i, r in enumerate(cfg.rovers)]
        return scouts, rovers

    def goals(self, field: RegolithField, starts: list[np.ndarray],
              rng: np.random.Generator) -> np.ndarray:
        """Science goals: configured (``science.targets_xy``, on the field), else the
        scenario's."""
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
        return self.scenario.goals(field, starts, rng, sci.n_targets, sci.min_spacing_m,
                                   self.firm_alpha_ncm3)


def _configured(field: RegolithField, xy) -> np.ndarray:
    """A configured start [m], on the field."""
    p = np.asarray(xy, dtype=float)
    xmin, xmax, ymin, ymax = extent = field.extent
    if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
        raise ValueError(f"start_xy {p.tolist()} lies outside the field extent "
                         f"{format_extent(extent)}")
    return p

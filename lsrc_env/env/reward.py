"""Rewards as named terms: one function each, its scale in the config, logged as ``reward/<term>``.

A reward term is a function ``term(state, step) -> array`` registered with
:func:`reward_term` (mujoco_playground style): from the episode's typed state
(:class:`~lsrc_env.env.types.EpisodeState`) and what happened in the step just taken
(:class:`StepOutcome`) it returns one unscaled value per agent of its role, scouts (S,) or
rovers (R,). Its scale is the config key ``rewards.<role>.w_<term>`` (a registered term's key
is accepted by every config; unset, the term's default scale). An agent's reward is the sum of
``scale × term`` over its role's terms, in registration order, and every scaled term is
reported in its info as ``reward/<term>``.

Built-in terms (the table in ``docs/env.md`` is generated from this registry):

- scout ``effort``: −|a|² of the command;
- scout ``out_of_bounds``: −1 when the command points out of the field;
- scout ``info``: percent of the route-weighted map variance removed this step (cells near
  the rovers' routes count 1 + ``w_route`` times more, a Gaussian band of
  :data:`ROUTE_WIDTH_M`: :func:`route_weights`); a team reward, every scout receives it;
- rover ``progress``: metres gained toward the current goal;
- rover ``risk``: −(the ESTIMATED P(stuck) under the rover) × dt [s];
- rover ``science``: goals reached this step;
- rover ``stuck``: −1 once, when immobilised.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lsrc_env.env.types import EpisodeState
from lsrc_env.geometry import polyline_distance
from lsrc_env.registry import Registry, same_definition

__all__ = ["REWARD_TERMS", "ROLES", "ROUTE_WIDTH_M", "Reward", "RewardTerm", "StepOutcome",
           "reward_term", "route_weights"]

#: Gaussian half-width [m] of the band around a rover route in the scout reward.
ROUTE_WIDTH_M = 1.0
#: The roles a term pays.
ROLES = ("scout", "rover")


def route_weights(xy: np.ndarray, routes_xy, w_route: float,
                  route_width_m: float = ROUTE_WIDTH_M) -> np.ndarray:
    """Per-point weights (G,) ``1 + w_route · exp(-d² / 2 route_width_m²)``, d the distance
    [m] from each point of ``xy`` (G, 2) to the nearest route (each (k, 2) metres); 1
    everywhere without routes. The scout reward's weighting; the informative-path-planning
    scouts weigh their targets with it."""
    w = np.ones(len(xy))
    if len(routes_xy):
        d = np.min([polyline_distance(xy, np.asarray(r, dtype=float)) for r in routes_xy],
                   axis=0)
        w += w_route * np.exp(-0.5 * (d / route_width_m) ** 2)
    return w


@dataclass(eq=False, slots=True)
class StepOutcome:
    """What happened in one step, for the reward terms: per agent of a role, in agent order
    (an agent that did not act this step reads zeros and False).

    Attributes:
        dt_s: the step [s].
        scout_acted: (S,) bool, the scouts that acted. scout_command: (S, 2) their commands
            (unit disc). scout_off_field: (S,) bool, commands pointing out of the field.
        map_var_before: (G,) the strength map's variance before this step's footsteps, or
            None when no footstep was mapped (the maps did not change); with a local mapper
            a buffer the next mapped step rewrites (copy it to keep it).
        map_var_after: (G,) the variance after them (the current maps).
        map_var_boxes: disjoint boxes ``(iy0, iy1, ix0, ix1)`` of map cells outside which
            the two are equal (the tiles a local mapper's update changed), or None
            (anywhere).
        rover_acted: (R,) bool, the rovers that acted. rover_progress_m: (R,) metres gained
            toward the current goal. rover_p_stuck: (R,) the ESTIMATED P(stuck) under each
            rover after its step. rover_goals: (R,) goals reached this step.
            rover_immobilised: (R,) bool, immobilised this step.
    """

    dt_s: float
    scout_acted: np.ndarray
    scout_command: np.ndarray
    scout_off_field: np.ndarray
    map_var_before: np.ndarray | None
    map_var_after: np.ndarray
    rover_acted: np.ndarray
    rover_progress_m: np.ndarray
    rover_p_stuck: np.ndarray
    rover_goals: np.ndarray
    rover_immobilised: np.ndarray
    map_var_boxes: list[tuple[int, int, int, int]] | None = None


@dataclass(frozen=True)
class RewardTerm:
    """A registered reward term (module docstring).

    Attributes:
        name: the term (``reward/<name>`` in infos; ``w_<name>`` its scale key).
        role: ``"scout"`` or ``"rover"``.
        fn: ``(state, step) -> (n,)`` unscaled values, one per agent of the role.
        default_scale: the scale where the config sets none.
        summary: one line for the docs (the function's docstring).
    """

    name: str
    role: str
    fn: Callable[[EpisodeState, StepOutcome], np.ndarray]
    default_scale: float
    summary: str

    @property
    def key(self) -> str:
        """The scale's config key (``w_<name>``)."""
        return f"w_{self.name}"


#: The registered terms per role, in summation order.
REWARD_TERMS: dict[str, Registry] = {role: Registry(f"{role} reward term") for role in ROLES}


def reward_term(name: str, role: str, scale: float = 1.0):
    """Decorator: register ``fn(state, step) -> array`` as the reward term ``name`` of
    ``role`` with a default ``scale`` (the config key ``rewards.<role>.w_<name>``).

    Raises:
        ValueError: an unknown role, a name that is not an identifier, or a name taken by
            another function.
    """
    if role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    if not name.isidentifier():
        raise ValueError(f"a reward term's name must be an identifier, got {name!r}")

    def register(fn):
        doc = (fn.__doc__ or "").strip().split("\n\n")[0]
        REWARD_TERMS[role].add(name, RewardTerm(name, role, fn, float(scale),
                                                " ".join(doc.split())),
                               same=lambda a, b: same_definition(a.fn, b.fn))
        return fn

    return register


# ---------------------------------------------------------------------------------- scouts
@reward_term("effort", "scout", scale=0.01)
def effort(state: EpisodeState, step: StepOutcome) -> np.ndarray:
    """−|a|² of the scout's command."""
    c = step.scout_command
    return -(c[:, 0] * c[:, 0] + c[:, 1] * c[:, 1])


@reward_term("out_of_bounds", "scout", scale=0.1)
def out_of_bounds(state: EpisodeState, step: StepOutcome) -> np.ndarray:
    """−1 when the command points out of the field."""
    return -step.scout_off_field.astype(float)


@reward_term("info", "scout", scale=1.0)
def info(state: EpisodeState, step: StepOutcome) -> np.ndarray:
    """Percent of the route-weighted map variance removed this step, for every scout (a team
    reward; cells near the rovers' routes weigh 1 + ``w_route`` times more)."""
    if step.map_var_before is None:
        return np.zeros(len(step.scout_acted))
    w = state.route_weight
    boxes = step.map_var_boxes
    if boxes is None:
        gain = float(w @ step.map_var_before) - float(w @ step.map_var_after)
    else:  # only the boxes changed: O(their cells), not O(G)
        shape = state.grid.shape
        gain = 0.0
        for iy0, iy1, ix0, ix1 in boxes:
            cells = (slice(iy0, iy1), slice(ix0, ix1))
            before, after = (v.reshape(shape)[cells]
                             for v in (step.map_var_before, step.map_var_after))
            gain += float(np.sum(w.reshape(shape)[cells] * (before - after)))
    return np.full(len(step.scout_acted), 100.0 * gain / state.route_norm)


# ---------------------------------------------------------------------------------- rovers
@reward_term("progress", "rover", scale=1.0)
def progress(state: EpisodeState, step: StepOutcome) -> np.ndarray:
    """Metres gained toward the current goal."""
    return step.rover_progress_m


@reward_term("risk", "rover", scale=0.1)
def risk(state: EpisodeState, step: StepOutcome) -> np.ndarray:
    """−(the estimated P(stuck) under the rover) × dt [s]."""
    return -(step.rover_p_stuck * step.dt_s)


@reward_term("science", "rover", scale=10.0)
def science(state: EpisodeState, step: StepOutcome) -> np.ndarray:
    """Science goals reached this step."""
    return step.rover_goals.astype(float)


@reward_term("stuck", "rover", scale=10.0)
def stuck(state: EpisodeState, step: StepOutcome) -> np.ndarray:
    """−1 once, when the rover is immobilised."""
    return -step.rover_immobilised.astype(float)


class Reward:
    """The env's reward part: the registered terms at the config's scales, and the route
    weighting the scout terms read.

    Args:
        config: the reward config (``rewards``: each term's ``w_<name>``, ``w_route``).
        signal_var: the strength GP's signal variance C (the route-weighted variance is
            normalised by C × the total weight: 100 = a field's prior variance removed).
    """

    def __init__(self, config, signal_var: float) -> None:
        self.config = config
        self.signal_var = float(signal_var)
        # Bound at construction: a term registered later joins envs built later.
        self.terms = {role: [(t, config.scale(role, t.name)) for t in REWARD_TERMS[role].values()]
                      for role in ROLES}

    def term_names(self, role: str) -> list[str]:
        """The terms of ``role`` in summation order."""
        return [t.name for t, _ in self.terms[role]]

    def set_routes(self, state: EpisodeState) -> None:
        """Recompute the route weights of the map cells (``state.route_weight``, (G,)) and
        their normalisation, after the rovers' routes change (``state.routes_xy``)."""
        w = route_weights(state.grid.xy, state.routes_xy, self.config.scout.w_route)
        state.route_weight = w
        state.route_norm = self.signal_var * float(w.sum())

    def __call__(self, state: EpisodeState, step: StepOutcome
                 ) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
        """Per role ``(totals (n,), {term: scaled values (n,)})`` of this step."""
        out = {}
        for role, terms in self.terms.items():
            total = None
            parts = {}
            for term, scale in terms:
                parts[term.name] = value = scale * term.fn(state, step)
                total = value if total is None else total + value
            if total is None:  # a role without terms
                total = np.zeros(len(step.scout_acted if role == "scout" else step.rover_acted))
            out[role] = (total, parts)
        return out

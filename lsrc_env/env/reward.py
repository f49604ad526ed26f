"""Rewards as named terms (each reported in the agent's info as ``reward/<term>``).

Scout terms (weights in ``rewards.scout``):

- ``info``: ``w_info`` × percent of the route-weighted map variance removed this step (cells
  near the rovers' start→goal routes count 1 + ``w_route`` times more, a Gaussian band of
  :data:`ROUTE_WIDTH_M`); a team reward, every scout receives it;
- ``effort``: −``w_effort``·|a|²;
- ``out_of_bounds``: −``w_out_of_bounds`` when the command points out of the field.

Rover terms (weights in ``rewards.rover``):

- ``progress``: ``w_progress`` × metres gained toward the current goal;
- ``risk``: −``w_risk`` × the ESTIMATED P(stuck) under the rover × dt;
- ``science``: ``w_science`` per goal reached;
- ``stuck``: −``w_stuck`` once, when immobilised.

An agent's reward is the sum of its terms, added in the order listed (the order is part of
the floats: recorded episodes are compared to the bit across versions).
"""

from __future__ import annotations

import numpy as np

from lsrc_env.config import RewardConfig
from lsrc_env.env.types import EpisodeState
from lsrc_env.geometry import segment_distance

__all__ = ["ROUTE_WIDTH_M", "ROVER_TERMS", "SCOUT_TERMS", "Reward"]

#: Gaussian half-width [m] of the band around a rover route in the scout reward.
ROUTE_WIDTH_M = 1.0
SCOUT_TERMS = ("info", "effort", "out_of_bounds")
ROVER_TERMS = ("progress", "risk", "science", "stuck")


class Reward:
    """The reward terms of scouts and rovers (module docstring).

    Args:
        config: the reward weights.
        signal_var: the strength GP's signal variance C (the prior variance of a cell: the
            route-weighted variance is normalised by C × the total weight).
    """

    def __init__(self, config: RewardConfig, signal_var: float) -> None:
        self.scout = config.scout
        self.rover = config.rover
        self.signal_var = signal_var
        self.route_weight = np.ones(0)
        self._route_norm = 1.0

    def set_routes(self, state: EpisodeState) -> None:
        """Per-cell weights (G,) = 1 + w_route × closeness to the rovers' routes
        (``state.routes_xy``: simulated or virtual rovers), after the routes change."""
        grid = state.grid
        w = np.ones(grid.size)
        if state.routes_xy:
            xy = grid.xy
            d = np.full(grid.size, np.inf)
            for route in state.routes_xy:
                for a, b in zip(route[:-1], route[1:]):
                    d = np.minimum(d, segment_distance(xy, a, b))
            w = w + self.scout.w_route * np.exp(-0.5 * (d / ROUTE_WIDTH_M) ** 2)
        self.route_weight = w
        self._route_norm = self.signal_var * float(w.sum())

    def route_variance(self, var: np.ndarray) -> float:
        """Route-weighted sum of the strength variance ``var`` (G,)."""
        return float(self.route_weight @ var)

    def scout_effort(self, act: np.ndarray, off_field: bool) -> tuple[float, float]:
        """``(effort, out_of_bounds)`` terms of one scout command."""
        return (-(self.scout.w_effort * float(act @ act)),
                -(self.scout.w_out_of_bounds * off_field))

    def scout_total(self, effort: float, out_of_bounds: float, gain: float
                    ) -> tuple[float, dict[str, float]]:
        """A scout's step reward and its terms from its effort terms and the variance
        ``gain`` the team removed this step."""
        info = self.scout.w_info * 100.0 * gain / self._route_norm
        total = (0.0 - (-effort + -out_of_bounds)) + info
        return total, {"info": info, "effort": effort, "out_of_bounds": out_of_bounds}

    def rover_total(self, progress_m: float, p_stuck: float, dt: float, goals: int,
                    stuck: bool) -> tuple[float, dict[str, float]]:
        """A rover's step reward and its terms."""
        w = self.rover
        total = progress = w.w_progress * progress_m
        risk = w.w_risk * p_stuck * dt
        total -= risk
        for _ in range(goals):
            total += w.w_science
        if stuck:
            total -= w.w_stuck
        return total, {"progress": progress, "risk": -risk, "science": goals * w.w_science,
                       "stuck": -w.w_stuck if stuck else 0.0}

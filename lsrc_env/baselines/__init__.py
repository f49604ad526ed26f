"""Baseline agents: they act from observations and estimated maps only, never the truth.

The library's own home of the baselines (the mission runner, the benchmark, training and
evaluation use them); the top-level ``agents`` package re-exports them for users.
"""

from lsrc_env.baselines.boustrophedon import (
    BoustrophedonScout,
    boustrophedon_scout,
    boustrophedon_waypoints,
)
from lsrc_env.baselines.greedy_ig import GreedyIGScout, route_weights
from lsrc_env.baselines.planned_rover import (
    PlannedRover,
    grid_rover,
    naive_rover,
    planning_maps,
    potential_field_rover,
)
from lsrc_env.baselines.random_agent import RandomAgent
from lsrc_env.baselines.route_leader import RouteLeaderScout

__all__ = [
    "BoustrophedonScout",
    "GreedyIGScout",
    "PlannedRover",
    "RandomAgent",
    "RouteLeaderScout",
    "boustrophedon_scout",
    "boustrophedon_waypoints",
    "grid_rover",
    "naive_rover",
    "planning_maps",
    "potential_field_rover",
    "route_weights",
]

"""Baseline agents: they act from observations and estimated maps only, never the truth."""

from agents.boustrophedon import BoustrophedonScout, boustrophedon_waypoints
from agents.planned_rover import (
    PlannedRover,
    grid_rover,
    naive_rover,
    planning_maps,
    potential_field_rover,
)
from agents.random_agent import RandomAgent

__all__ = [
    "BoustrophedonScout",
    "PlannedRover",
    "RandomAgent",
    "boustrophedon_waypoints",
    "grid_rover",
    "naive_rover",
    "planning_maps",
    "potential_field_rover",
]

"""Agents: every policy of the package, one protocol (``reset(context)``, ``act(obs, maps)``).

They act from observations and estimated maps only, never the truth
(:mod:`~lsrc_env.agents.base`). The top-level ``agents`` package re-exports them for users.

- scouts: :class:`BoustrophedonScout` (the paper's zig-zag), :class:`GreedyIGScout` (greedy
  information gain along the rovers' routes), :class:`RouteLeaderScout` (to the rover, then
  along the unmapped stretch of its route), :class:`RouteLedScout` (greedy information gain
  along the rovers' live plans), :class:`RandomAgent`;
- rovers: :class:`PlannedRover` (plan on the estimated maps, track the plan;
  :func:`potential_field_rover`, :func:`naive_rover`, :func:`grid_rover`),
  :class:`WaitingRover` (waits, then plans: a learning scout's teammate),
  :class:`ClosedLoopRover` (re-plans on the live map, holds before unknown ground);
- policies built anew for every episode from its context (:mod:`~lsrc_env.agents.policies`).
"""

from lsrc_env.agents.base import Agent, EpisodeContext, heading_command, position_from_obs
from lsrc_env.agents.boustrophedon import BoustrophedonScout, boustrophedon_waypoints
from lsrc_env.agents.closed_loop_rover import ClosedLoopRover
from lsrc_env.agents.greedy_ig import GreedyIGScout
from lsrc_env.agents.planned_rover import (
    PlannedRover,
    WaitingRover,
    grid_rover,
    naive_rover,
    planning_maps,
    potential_field_rover,
)
from lsrc_env.agents.random_agent import RandomAgent
from lsrc_env.agents.route_leader import RouteLeaderScout
from lsrc_env.agents.route_led_scout import RouteLedScout

__all__ = [
    "Agent",
    "BoustrophedonScout",
    "ClosedLoopRover",
    "EpisodeContext",
    "GreedyIGScout",
    "PlannedRover",
    "RandomAgent",
    "RouteLeaderScout",
    "RouteLedScout",
    "WaitingRover",
    "boustrophedon_waypoints",
    "grid_rover",
    "heading_command",
    "naive_rover",
    "planning_maps",
    "position_from_obs",
    "potential_field_rover",
]

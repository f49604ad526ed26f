"""The route-leading scout (:mod:`lsrc_env.baselines.route_leader`)."""

from lsrc_env.baselines.route_leader import RouteLeaderScout

__all__ = ["RouteLeaderScout"]

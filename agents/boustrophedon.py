"""The paper's zig-zag scout (:mod:`lsrc_env.baselines.boustrophedon`)."""

from lsrc_env.baselines.boustrophedon import (
    BoustrophedonScout,
    boustrophedon_length_m,
    boustrophedon_scout,
    boustrophedon_waypoints,
)

__all__ = ["BoustrophedonScout", "boustrophedon_length_m", "boustrophedon_scout",
           "boustrophedon_waypoints"]

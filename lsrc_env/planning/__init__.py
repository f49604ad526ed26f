"""Planning stage of the LSRC pipeline: from the estimated risk maps to time-stamped paths.

Planners see only :class:`PlanningMaps` built from the scout's estimated maps and return a
:class:`Path`; the environment executes it on the true field. Registered planners:
``potential_field`` (the paper's), ``naive`` (the paper's baseline) and ``grid``
(risk-weighted Dijkstra). Add your own with :func:`register_planner` (see ``base``).
"""

from lsrc_env.planning.base import (
    Path,
    Planner,
    PlanningMaps,
    available_planners,
    get_planner,
    register_planner,
    time_parametrise,
)
from lsrc_env.planning.grid import GridPlanner
from lsrc_env.planning.naive import NaivePlanner
from lsrc_env.planning.obstacles import ObstacleSet, grid_polygons
from lsrc_env.planning.potential_field import PotentialFieldPlanner

__all__ = [
    "GridPlanner",
    "NaivePlanner",
    "ObstacleSet",
    "Path",
    "Planner",
    "PlanningMaps",
    "PotentialFieldPlanner",
    "available_planners",
    "get_planner",
    "grid_polygons",
    "register_planner",
    "time_parametrise",
]

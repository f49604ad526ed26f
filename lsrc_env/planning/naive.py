"""The naive planner (paper baseline): straight to each goal in order, ignoring all risk."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lsrc_env.planning.base import (
    Path,
    Planner,
    PlanningMaps,
    check_positive,
    register_planner,
    time_parametrise,
)

__all__ = ["NaivePlanner"]


@register_planner("naive")
@dataclass(frozen=True)
class NaivePlanner(Planner):
    """Straight lines from goal to goal, as fast as the point-mass limits allow.

    The rover starts at rest, accelerates at ``max_accel_mps2`` up to ``max_speed_mps``
    and stops at each goal (it cannot turn on the spot at speed). The maps are not used.

    Args:
        max_speed_mps: speed limit [m/s] (paper: 1).
        max_accel_mps2: acceleration limit [m/s²] (paper: 1).
        dt_s: sample interval [s] (paper: 0.01).
    """

    max_speed_mps: float = 1.0
    max_accel_mps2: float = 1.0
    dt_s: float = 0.01

    def __post_init__(self) -> None:
        check_positive(max_speed_mps=self.max_speed_mps, max_accel_mps2=self.max_accel_mps2,
                       dt_s=self.dt_s)

    def _plan(self, start_xy: np.ndarray, goals_xy: np.ndarray, maps: PlanningMaps) -> Path:
        vertices = np.vstack([start_xy, goals_xy])
        return time_parametrise(vertices, np.zeros(len(vertices)), self.max_speed_mps,
                                self.max_accel_mps2, self.dt_s, goals_total=len(goals_xy))

"""The baseline-agent interface.

An agent maps what a robot could know to a normalised velocity command:
``act(obs, maps) -> (2,) array in [-1, 1]``. ``obs`` is the agent's observation vector of
``scout_rover_v0`` and ``maps`` an :class:`~lsrc_env.env.belief.EstimatedMaps` (the
scout-built maps, and the rover's own risk). Neither ever holds the true field.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from lsrc_env.geometry import cell_edges


class Agent(Protocol):
    """A policy for one robot."""

    def reset(self) -> None: ...

    def act(self, obs: np.ndarray, maps) -> np.ndarray: ...


def extent_of(maps) -> tuple[float, float, float, float]:
    """Field extent (cell edges, metres) from a map's cell centres (public knowledge)."""
    return (*cell_edges(maps.x_m), *cell_edges(maps.y_m))


def position_from_obs(obs: np.ndarray, maps) -> np.ndarray:
    """World position (2,) in metres decoded from the first two observation entries."""
    xmin, xmax, ymin, ymax = extent_of(maps)
    return np.array([0.5 * (xmin + xmax) + float(obs[0]) * 0.5 * (xmax - xmin),
                     0.5 * (ymin + ymax) + float(obs[1]) * 0.5 * (ymax - ymin)])


def heading_command(pos: np.ndarray, target: np.ndarray, speed_frac: float = 1.0,
                    slow_radius_m: float = 0.0) -> np.ndarray:
    """Unit-disc command toward ``target``, slowing linearly inside ``slow_radius_m``."""
    d = target - pos
    dist = math.hypot(d[0], d[1])
    if dist < 1e-9:
        return np.zeros(2)
    frac = speed_frac if slow_radius_m <= 0 else speed_frac * min(1.0, dist / slow_radius_m)
    return d / dist * frac

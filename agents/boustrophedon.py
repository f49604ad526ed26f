"""Boustrophedon (lawnmower) scout: the paper's zig-zag coverage walk."""

from __future__ import annotations

import math

import numpy as np

from agents.base import heading_command, position_from_obs


def boustrophedon_waypoints(region: tuple[float, float, float, float], lane_spacing_m: float,
                            along: str = "y") -> np.ndarray:
    """Lane end points of a zig-zag over a rectangle.

    Args:
        region: (xmin, xmax, ymin, ymax) in metres.
        lane_spacing_m: distance between lanes, metres (> 0).
        along: lanes run along ``"y"`` (stepping in x) or ``"x"``.

    Returns:
        (2·L, 2) waypoints: start and end of each of the L lanes, alternating direction;
        the lanes span the region evenly, at most ``lane_spacing_m`` apart.
    """
    xmin, xmax, ymin, ymax = region
    if not (xmax > xmin and ymax > ymin):
        raise ValueError(f"region must be (xmin, xmax, ymin, ymax) with xmin < xmax and "
                         f"ymin < ymax, got {region}")
    if not lane_spacing_m > 0:
        raise ValueError(f"lane_spacing_m must be > 0, got {lane_spacing_m}")
    if along not in ("x", "y"):
        raise ValueError(f"along must be 'x' or 'y', got {along!r}")
    lo, hi = (xmin, xmax) if along == "y" else (ymin, ymax)
    # Enough lanes that neighbours are at most lane_spacing_m apart (the sensor footprint).
    n = max(1, int(math.ceil((hi - lo) / lane_spacing_m - 1e-9)) + 1)
    offsets = np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])
    pts = []
    for i, c in enumerate(offsets):
        a, b = (ymin, ymax) if along == "y" else (xmin, xmax)
        if i % 2:
            a, b = b, a
        pts += [(c, a), (c, b)] if along == "y" else [(a, c), (b, c)]
    return np.asarray(pts, dtype=float)


def boustrophedon_length_m(waypoints: np.ndarray) -> float:
    """Walking distance along the waypoints, metres."""
    return float(np.hypot(*np.diff(waypoints, axis=0).T).sum())


class BoustrophedonScout:
    """Walks a zig-zag over ``region`` at full gait speed, lane after lane.

    Args:
        region: (xmin, xmax, ymin, ymax) to cover, metres.
        lane_spacing_m: lane spacing, metres.
        along: lane direction, ``"y"`` or ``"x"``.
        tolerance_m: distance at which a waypoint counts as reached.
        max_step_m: distance the scout covers in one env step at full command (gait speed
            times dt); the command is scaled down so a step never overshoots a waypoint.
    """

    def __init__(self, region, lane_spacing_m: float = 1.0, along: str = "y",
                 tolerance_m: float = 0.02, max_step_m: float | None = None) -> None:
        self.waypoints = boustrophedon_waypoints(tuple(region), lane_spacing_m, along)
        self.tolerance_m = tolerance_m
        self.max_step_m = max_step_m
        self.reset()

    def reset(self) -> None:
        self.index = 0

    @property
    def length_m(self) -> float:
        return boustrophedon_length_m(self.waypoints)

    @property
    def finished(self) -> bool:
        return self.index >= len(self.waypoints)

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        pos = position_from_obs(obs, maps)
        while not self.finished and math.dist(pos, self.waypoints[self.index]) < self.tolerance_m:
            self.index += 1
        if self.finished:
            return np.zeros(2)
        return heading_command(pos, self.waypoints[self.index],
                               slow_radius_m=self.max_step_m or 0.0)

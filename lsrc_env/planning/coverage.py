"""Coverage paths for a scout: the boustrophedon (lawnmower) zig-zag of the paper's walks."""

from __future__ import annotations

import math

import numpy as np

from lsrc_env.errors import check_memory, shown

__all__ = ["DEFAULT_LANE_SPACING_M", "boustrophedon_length_m", "boustrophedon_waypoints",
           "inset_region"]

#: Lane spacing of the paper's scouting walks on Ames [m] (one lane per 1 m cell column).
DEFAULT_LANE_SPACING_M = 1.0


def inset_region(extent: tuple[float, float, float, float], region=None,
                 margin_m: float = 0.25) -> tuple[float, float, float, float]:
    """The rectangle to scout: ``region`` (xmin, xmax, ymin, ymax) if given, else
    ``extent`` inset by ``margin_m`` so the footsteps stay off the field edge [m]."""
    if region is not None:
        try:
            values = tuple(float(v) for v in region)
        except (TypeError, ValueError):
            values = ()
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError(f"region must be 4 finite numbers (xmin, xmax, ymin, ymax), got "
                             f"{shown(region)}")
        return values
    xmin, xmax, ymin, ymax = extent
    return (xmin + margin_m, xmax - margin_m, ymin + margin_m, ymax - margin_m)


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
                         f"ymin < ymax, got {tuple(float(v) for v in region)}")
    if not (math.isfinite(lane_spacing_m) and lane_spacing_m > 0):
        raise ValueError(f"lane_spacing_m must be finite and > 0, got {lane_spacing_m}")
    if along not in ("x", "y"):
        raise ValueError(f"along must be 'x' or 'y', got {along!r}")
    lo, hi = (xmin, xmax) if along == "y" else (ymin, ymax)
    # Enough lanes that neighbours are at most lane_spacing_m apart (the sensor footprint).
    lanes = (hi - lo) / lane_spacing_m - 1e-9 + 1  # a float: inf for a region of 1e308 m
    # Two points a lane, as Python tuples while the list is built (~150 bytes each).
    check_memory(300.0 * lanes, f"the boustrophedon of {lanes:.3g} lanes "
                 f"({hi - lo:g} m at {lane_spacing_m:g} m)",
                 "use a wider lane spacing or a smaller region")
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

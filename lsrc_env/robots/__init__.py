"""Robots: one module per rover type, each its hardware facts once and its two physics.

- :mod:`~lsrc_env.robots.wheeled`: a fixed-axle four-wheel rover (RFT risk model,
  Bekker/Wong–Reece truth);
- :mod:`~lsrc_env.robots.rhex`: the full-scale RHex rover (rotary-walking risk model,
  C-leg truth);
- :mod:`~lsrc_env.robots.rhex_lab`: the paper's 0.4 kg lab RHex prototype;
- :mod:`~lsrc_env.robots.base`: :class:`Robot` and the registry (:func:`get_robot`,
  :func:`get_rover`, :func:`make_vehicle`, :func:`register_robot`).

A new robot is one new module that builds a :class:`Robot` and registers it
(``docs/extending.md``).
"""

from lsrc_env.robots import rhex, rhex_lab, wheeled  # noqa: F401 (registers the built-ins; rhex_lab first, whose facts rhex reads)
from lsrc_env.robots.base import (
    ROBOTS,
    Robot,
    available_robots,
    get_robot,
    get_rover,
    make_vehicle,
    register_robot,
)

__all__ = ["ROBOTS", "Robot", "available_robots", "get_robot", "get_rover", "make_vehicle",
           "register_robot"]

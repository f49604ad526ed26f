"""Agents for scout_rover_v0: they act from observations and estimated maps only.

The user-facing import path of :mod:`lsrc_env.agents` (the library never imports this
top-level package); each module here re-exports its part of it.
"""

from lsrc_env.agents import *  # noqa: F403 (the public import path)
from lsrc_env.agents import __all__  # noqa: F401

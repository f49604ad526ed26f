"""Uniformly random commands (:mod:`lsrc_env.baselines.random_agent`)."""

from lsrc_env.baselines.random_agent import RandomAgent

__all__ = ["RandomAgent"]

"""Pieces the other multi-agent clients need with this environment (SuperSuit).

SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns a parallel env into a vector env with one
slot per agent, so every agent must stay present until the episode ends: ``black_death_v3``
keeps finished agents with zero observations and zero rewards. In SuperSuit 3.11.0 (the
newest release) that wrapper ends an episode only when every agent is terminated *and*
truncated at once, which never happens here (an agent that finishes is terminated or
truncated), so the vector env never resets and steps the finished env. The fix (an OR, in
SuperSuit's unreleased pull request 265) is :func:`black_death` below; with a SuperSuit
release that has it, ``supersuit.black_death_v3`` does the same.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from supersuit.multiagent_wrappers.black_death import black_death_par

__all__ = ["BlackDeath", "black_death"]


class BlackDeath(black_death_par):
    """``supersuit.black_death_v3`` whose episode ends when the last agent finishes.

    Every agent of the reset stays in :attr:`agents` until the episode ends: a finished
    agent observes zeros (its observation space's shape), gets reward 0 and an empty info,
    and its action is dropped. At the end every agent is reported finished as it finished:
    terminated if it was terminated, truncated if it was truncated.
    """

    def __init__(self, env) -> None:
        super().__init__(env)
        self._ended_by: dict[str, str] = {}  # agent -> "terminated" or "truncated"

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._ended_by = {}
        return super().reset(seed=seed, options=options)

    def step(self, actions: dict[str, Any]):
        live = list(self.env.agents)
        obs, rewards, terms, truncs, infos = self.env.step({a: actions[a] for a in live})
        for a in live:
            if terms.get(a) or truncs.get(a):
                self._ended_by[a] = "terminated" if terms.get(a) else "truncated"
        ended = not self.env.agents
        out_obs = {a: obs[a] if a in obs else np.zeros_like(self.observation_space(a).low)
                   for a in self.agents}
        out_rew = {a: rewards.get(a, 0.0) for a in self.agents}
        out_info = {a: infos.get(a, {}) for a in self.agents}
        out_term = {a: ended and self._ended_by.get(a) == "terminated" for a in self.agents}
        out_trunc = {a: ended and self._ended_by.get(a) == "truncated" for a in self.agents}
        if ended:
            self.agents = []
        return out_obs, out_rew, out_term, out_trunc, out_info


def black_death(env) -> BlackDeath:
    """``env`` (a PettingZoo parallel env) wrapped in :class:`BlackDeath`."""
    return BlackDeath(env)

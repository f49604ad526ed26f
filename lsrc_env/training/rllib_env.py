"""RLlib's ``ParallelPettingZooEnv`` for ``scout_rover_v0`` (imports Ray; the rest of
:mod:`lsrc_env.training.rllib` imports it only when an env is made)."""

from __future__ import annotations

from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

__all__ = ["RLlibParallelEnv"]


class RLlibParallelEnv(ParallelPettingZooEnv):
    """RLlib's ``ParallelPettingZooEnv`` that ends every episode the env ends.

    RLlib ends an episode when every agent of a step is terminated (``terminateds["__all__"]``)
    or every one is truncated (``truncateds["__all__"]``). At ``max_cycles`` an agent that
    finishes on that very step (a scout whose budget runs out, a rover immobilised or at its
    last goal) is terminated while the others are truncated: neither holds, and RLlib would
    step the finished env. Here ``truncateds["__all__"]`` is also true whenever the env has
    no agent left and not every one of the step was terminated.
    """

    def step(self, action_dict: dict):
        obs, rewards, terms, truncs, infos = self.par_env.step(action_dict)
        all_terminated = all(terms.values())
        over = not self.par_env.agents
        terms["__all__"] = all_terminated
        truncs["__all__"] = all(truncs.values()) or (over and not all_terminated)
        return obs, rewards, terms, truncs, infos

"""RLlib's vector path on the batch of scout-rover fields: one
:class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv` per env runner instead of N separate
envs.

RLlib's multi-agent env runner builds a ``SyncVectorMultiAgentEnv`` of
``num_envs_per_env_runner`` separate envs (its only vectorisation for multi-agent envs).
:class:`BatchedEnvRunner` is that runner with one change: :meth:`~BatchedEnvRunner.make_env`
builds a :class:`BatchedVectorMultiAgentEnv`, which steps all of the runner's fields through
one ``ScoutRoverBatchEnv`` (one ground read for every field, next-step autoreset) and hands
RLlib the per-field dicts its episodes are built from, as ``SyncVectorMultiAgentEnv`` does:
observations of the agents that acted, rewards, ``terminateds``/``truncateds`` with
``"__all__"`` (the field's episode ended:
:class:`~lsrc_env.training.rllib_env.RLlibParallelEnv`'s rule), and on the step after an end,
the new episode's first observations with rewards 0 and flags False.

``RLlibSettings(vectorization="batched")`` (``lsrc train-rllib --vectorization batched``)
selects it; ``"sync"`` keeps RLlib's own. Field i of a runner is seeded as RLlib seeds its
i-th env, so both give the same episodes (tested).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
from ray.rllib.env.vector.vector_multi_agent_env import VectorMultiAgentEnv

from lsrc_env.training.rllib_env import RLlibParallelEnv
from lsrc_env.views.team_batch import ScoutRoverBatchEnv

__all__ = ["BatchedEnvRunner", "BatchedVectorMultiAgentEnv"]


class BatchedVectorMultiAgentEnv(VectorMultiAgentEnv):
    """``num_envs`` scout-rover fields as RLlib's ``VectorMultiAgentEnv`` (module docstring).

    Args:
        num_envs: fields, >= 1.
        env_config: ``scout_rover_v0.parallel_env`` keywords (what
            :func:`~lsrc_env.training.rllib.resolved_env_config` returns).

    Attributes:
        batch: the :class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv`. envs: per field an
            :class:`~lsrc_env.training.rllib_env.RLlibParallelEnv` over the batch's parallel
            env, for RLlib's spaces and episodes (the batch steps them, not these).
    """

    def __init__(self, num_envs: int, env_config: dict) -> None:
        super().__init__()
        self.batch = ScoutRoverBatchEnv(num_envs, autoreset_mode="next_step",
                                        **dict(env_config))
        self.envs = [RLlibParallelEnv(env) for env in self.batch.envs]
        self.num_envs = self.batch.num_envs
        first = self.envs[0]
        self.metadata = {**first.metadata, "autoreset_mode": "next_step"}
        self.render_mode = None
        self.single_observation_spaces = dict(self.batch.observation_spaces)
        self.single_action_spaces = dict(self.batch.action_spaces)
        self.single_observation_space = gym.spaces.Dict(self.single_observation_spaces)
        self.single_action_space = gym.spaces.Dict(self.single_action_spaces)

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset every field (seed as ``SyncVectorMultiAgentEnv``: None, an int s giving
        field i s + i, or a list). Returns ``(observations, infos)``: one dict per field."""
        super().reset(seed=seed if isinstance(seed, int) else None)
        obs, _ = self.batch.reset(seed=seed, options=options)
        infos = self.batch.infos()
        agents = self.batch.agents
        for env in self.batch.envs:
            env.agents = list(env.possible_agents)
        return ([{a: obs[a][i] for a in agents} for i in range(self.num_envs)],
                [{a: {k: v[i].item() for k, v in infos[a].items()} for a in agents}
                 for i in range(self.num_envs)])

    def step(self, actions: list[dict[str, Any]]):
        """Step every field with ``actions[i] = {agent: (2,)}`` (agents that do not act are
        given zeros); returns the per-field dicts (module docstring)."""
        if len(actions) != self.num_envs:
            raise ValueError(f"actions must be a list of {self.num_envs} dicts (one per "
                             f"field), got {len(actions)}")
        b, n = self.batch, self.num_envs
        zero = np.zeros(2)
        arrays = {a: np.stack([np.asarray(act.get(a, zero), dtype=float) for act in actions])
                  for a in b.agents}
        obs, rewards, terms, truncs, infos = b.step(arrays)
        done = b.done()
        out_obs, out_rew, out_term, out_trunc, out_info = [], [], [], [], []
        for i in range(n):
            if b.autoreset[i]:
                out_obs.append({a: obs[a][i] for a in b.agents})
                out_rew.append({a: 0.0 for a in b.agents})
                out_term.append({**{a: False for a in b.agents}, "__all__": False})
                out_trunc.append({**{a: False for a in b.agents}, "__all__": False})
                out_info.append({a: {k: v[i].item() for k, v in infos[a].items()}
                                 for a in b.agents})
                continue
            acted = [a for a in b.agents if b.acted[a][i]]
            t = {a: bool(terms[a][i]) for a in acted}
            u = {a: bool(truncs[a][i]) for a in acted}
            all_terminated = all(t.values())
            over = bool(done[i])
            out_obs.append({a: obs[a][i] for a in acted})
            out_rew.append({a: float(rewards[a][i]) for a in acted})
            out_term.append({**t, "__all__": all_terminated})
            out_trunc.append({**u, "__all__": all(u.values()) or (over and not all_terminated)})
            out_info.append({a: {k: v[i].item() for k, v in infos[a].items()} for a in acted})
        return (out_obs, np.array(out_rew, dtype=object), np.array(out_term, dtype=object),
                np.array(out_trunc, dtype=object), np.array(out_info, dtype=object))

    def close_extras(self, **kwargs: Any) -> None:
        self.batch.close()


class BatchedEnvRunner(MultiAgentEnvRunner):
    """RLlib's ``MultiAgentEnvRunner`` whose env is a :class:`BatchedVectorMultiAgentEnv` of
    ``num_envs_per_env_runner`` fields (set with ``config.env_runners(env_runner_cls=...)``;
    :func:`~lsrc_env.training.rllib.ppo_config` does with ``vectorization="batched"``)."""

    def make_env(self) -> None:
        from ray.rllib.utils.framework import try_import_torch  # noqa: F401 (RLlib's setup)

        from lsrc_env import limit_blas_threads

        if self.env is not None:
            self.env.close()
            self.env = None
        limit_blas_threads(1)
        self.env = BatchedVectorMultiAgentEnv(self.config.num_envs_per_env_runner,
                                              dict(self.config.env_config))
        self.num_envs = self.env.num_envs
        self._needs_initial_reset = True

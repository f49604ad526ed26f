"""TorchRL over many scout-rover fields: :class:`ScoutRoverTorchRLEnv`, an ``EnvBase`` of batch
size (N,) on :class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv`.

The keys follow TorchRL's multi-agent convention (those of its ``PettingZooWrapper`` and
``VmasEnv``), one group per role, or one group of every agent:

- ``(group, "observation")`` (N, n_group, obs) float32, ``(group, "action")`` (N, n_group, 2)
  in [-1, 1], ``(group, "mask")`` (N, n_group) bool: the agent still acts;
- ``("next", group, "reward")`` (N, n_group, 1) float32, ``(group, "done" | "terminated" |
  "truncated")`` (N, n_group, 1) bool per agent, and the field's ``"done" | "terminated" |
  "truncated"`` (N, 1) bool (done: every agent finished; terminated: every agent terminated;
  truncated: done and not terminated).

Partial resets are TorchRL's: a collector or ``rollout(break_when_any_done=False)`` resets the
fields whose ``"_reset"`` is set (:meth:`ScoutRoverBatchEnv.reset_at`), so N fields run their
episodes independently. Tensors live on ``device`` (the batch env itself runs on the host,
numpy).

Groups (``group_map``): ``"per_role"`` (default) gives ``"scout"`` and ``"rover"``, each
agent with its role's observation size; ``"all_in_one"`` gives one group ``"agents"``, which
needs one observation size for all (``obs_layout="shared"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from lsrc_env.views.team_batch import ScoutRoverBatchEnv

__all__ = ["GROUP_MAPS", "ScoutRoverTorchRLEnv"]

#: How agents are grouped: one group per role, or every agent in ``"agents"``.
GROUP_MAPS = ("per_role", "all_in_one")


def _groups(agents: list[str], group_map: str) -> dict[str, list[str]]:
    if group_map == "all_in_one":
        return {"agents": list(agents)}
    groups: dict[str, list[str]] = {}
    for a in agents:
        groups.setdefault(a.partition("_")[0], []).append(a)
    return groups


class ScoutRoverTorchRLEnv(EnvBase):
    """N scout-rover fields as one TorchRL environment (module docstring).

    Args:
        num_envs: N, >= 1.
        config: as ``scout_rover_v0`` (a name, path, dict or EnvConfig).
        group_map: ``"per_role"`` or ``"all_in_one"``.
        device: where the tensors live (``"cpu"``, ``"cuda"``, a ``torch.device``).
        seed: the first reset's seed (field i gets seed + i), or None.
        **env_kwargs: :class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv`'s keywords
            (``overrides``, ``max_cycles``, ``obs_layout``, ...).

    Raises:
        ValueError: an unknown ``group_map``, or ``all_in_one`` over agents whose
            observation sizes differ (naming them).
    """

    def __init__(self, num_envs: int, config: Any = None, *, group_map: str = "per_role",
                 device: Any = "cpu", seed: int | None = None, **env_kwargs: Any) -> None:
        if group_map not in GROUP_MAPS:
            raise ValueError(f"group_map must be one of {list(GROUP_MAPS)}, got "
                             f"{group_map!r}")
        env_kwargs.pop("autoreset_mode", None)  # TorchRL resets finished fields itself
        self.batch_env = ScoutRoverBatchEnv(num_envs, config, autoreset_mode="disabled",
                                            **env_kwargs)
        n = self.batch_env.num_envs
        super().__init__(device=device, batch_size=torch.Size([n]))
        self.group_map = _groups(self.batch_env.agents, group_map)
        sizes = {a: self.batch_env.observation_space(a).shape[0] for a in self.batch_env.agents}
        for g, names in self.group_map.items():
            if len({sizes[a] for a in names}) > 1:
                raise ValueError(f"group {g!r} mixes observation sizes "
                                 f"{ {a: sizes[a] for a in names} }; use obs_layout="
                                 f"'shared' for one group, or group_map='per_role'")
        self._seed = seed
        self._make_specs(n, sizes)

    # ------------------------------------------------------------------ specs
    def _make_specs(self, n: int, sizes: dict[str, int]) -> None:
        dev = self.device
        obs, act, rew, done = {}, {}, {}, {}
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)
        for g, names in self.group_map.items():
            k, size = len(names), sizes[names[0]]
            obs[g] = Composite(
                observation=Unbounded(shape=(n, k, size), dtype=torch.float32, device=dev),
                mask=Categorical(2, shape=(n, k), dtype=torch.bool, device=dev),
                shape=(n, k), device=dev)
            act[g] = Composite(action=Bounded(-1.0, 1.0, shape=(n, k, 2), dtype=torch.float32,
                                              device=dev), shape=(n, k), device=dev)
            rew[g] = Composite(reward=Unbounded(shape=(n, k, 1), dtype=torch.float32,
                                                device=dev), shape=(n, k), device=dev)
            agent_flag = Categorical(2, shape=(n, k, 1), dtype=torch.bool, device=dev)
            done[g] = Composite(done=agent_flag.clone(), terminated=agent_flag.clone(),
                                truncated=agent_flag.clone(), shape=(n, k), device=dev)
        self.observation_spec = Composite(obs, shape=(n,), device=dev)
        self.action_spec = Composite(act, shape=(n,), device=dev)
        self.reward_spec = Composite(rew, shape=(n,), device=dev)
        self.done_spec = Composite(done=flag.clone(), terminated=flag.clone(),
                                   truncated=flag.clone(), **done, shape=(n,), device=dev)

    # ------------------------------------------------------------------ helpers
    def _td(self, obs: dict, term: dict, trunc: dict, rewards: dict | None) -> TensorDict:
        """One step's (or reset's) tensordict from the batch env's per-agent arrays."""
        n, dev = self.batch_env.num_envs, self.device
        out: dict[str, Any] = {}
        all_term = np.ones(n, dtype=bool)
        all_done = np.ones(n, dtype=bool)
        for g, names in self.group_map.items():
            t = np.stack([term[a] for a in names], axis=1)
            u = np.stack([trunc[a] for a in names], axis=1)
            d = t | u
            all_term &= t.all(axis=1)
            all_done &= d.all(axis=1)
            group = {
                "observation": torch.as_tensor(np.stack([obs[a] for a in names], axis=1),
                                               device=dev),
                "mask": torch.as_tensor(~d, device=dev),
                "done": torch.as_tensor(d[..., None], device=dev),
                "terminated": torch.as_tensor(t[..., None], device=dev),
                "truncated": torch.as_tensor(u[..., None], device=dev)}
            if rewards is not None:
                group["reward"] = torch.as_tensor(
                    np.stack([rewards[a] for a in names], axis=1)[..., None],
                    dtype=torch.float32, device=dev)
            out[g] = TensorDict(group, batch_size=(n, len(names)), device=dev)
        out["done"] = torch.as_tensor(all_done[:, None], device=dev)
        out["terminated"] = torch.as_tensor(all_term[:, None], device=dev)
        out["truncated"] = torch.as_tensor((all_done & ~all_term)[:, None], device=dev)
        return TensorDict(out, batch_size=(n,), device=dev)

    # ------------------------------------------------------------------ EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDict:
        env, n = self.batch_env, self.batch_env.num_envs
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(n).cpu().numpy().astype(bool)
        if mask is None or not env._started.all():
            mask = np.ones(n, dtype=bool)
        seed, self._seed = self._seed, None
        obs, _ = env.reset(seed=seed, options={"reset_mask": mask})
        return self._td(obs, *env.flags(), None)

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        actions = {}
        for g, names in self.group_map.items():
            a = tensordict.get((g, "action")).detach().to("cpu", torch.float64).numpy()
            for j, name in enumerate(names):
                actions[name] = a[:, j]
        obs, rewards, term, trunc, _ = self.batch_env.step(actions)
        return self._td(obs, term, trunc, rewards)

    def _set_seed(self, seed: int | None) -> None:
        """The next reset's seed (field i gets ``seed + i``)."""
        self._seed = None if seed is None else int(seed)

    def close(self, *, raise_if_closed: bool = True) -> None:  # noqa: D102
        self.batch_env.close()
        super().close(raise_if_closed=raise_if_closed)

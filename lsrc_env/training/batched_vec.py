"""An SB3 ``VecEnv`` over the batched engine: ``n_envs`` coverage episodes in one step call.

:class:`BatchedCoverageVecEnv` is the training env of ``env.mode: coverage`` with
``env.vectorization: batched`` (``train.py``'s default): the ``n_envs`` slots are the fields
of one :class:`~lsrc_env.batched.BatchedScoutCoverage`, stepped together in this process,
instead of ``n_envs`` :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` copies in
subprocesses. It keeps the subprocess path's data: slot ``i`` draws its episodes from the
stream ``i`` of the training split exactly as :class:`~lsrc_env.training.seeds.SplitSeeds`
does (an explicit seed from :meth:`seed` re-keys the stream, as ``DummyVecEnv`` passes
``seed + i`` to env ``i``), and a field seeded ``s`` is the episode of
``ScoutCoverageEnv().reset(seed=s)`` (bit for bit with ``map.gp: batched``, to round-off
with the default ``map.gp: incremental``; ``docs/batched.md``).

SB3 conventions: :meth:`reset` returns the observations only (the infos are in
``reset_infos``); :meth:`step_wait` returns ``(obs, rewards float32, dones, infos)`` with
``dones = terminated | truncated``, ``infos[i]["TimeLimit.truncated"]``, and a finished slot
reset at once, its last observation in ``infos[i]["terminal_observation"]`` (what
``DummyVecEnv`` returns, value for value). No rendering.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from lsrc_env.batched import BatchedScoutCoverage
from lsrc_env.config import EnvConfig
from lsrc_env.training.seeds import SlotSeeds, Split

__all__ = ["BatchedCoverageVecEnv"]


class BatchedCoverageVecEnv(VecEnv):
    """``n_envs`` ScoutCoverage-v0 slots on one batched engine, seeds from ``split``.

    Args:
        env_cfg: the env config of every slot (``lsrc_env.training.config.env_config``).
        n_envs: number of slots (fields), >= 1.
        split: the split the episode seeds come from.
        run_seed: the run seed keying every slot's stream until :meth:`seed` re-keys it.
        maps: the engine's map backend (``"batched"``, or ``"loop"``: the default single
            env's kriging to the bit, a loop over the fields).

    Attributes:
        engine: the :class:`~lsrc_env.batched.BatchedScoutCoverage`.
        slot_seeds: the slots' episode seeds (:class:`~lsrc_env.training.seeds.SlotSeeds`).
        last_seed: (``get_attr("last_seed")``) each slot's current episode seed.

    Raises:
        ValueError: an option the engine does not step (the error names it).
    """

    def __init__(self, env_cfg: EnvConfig, n_envs: int, split: Split | int = Split.TRAIN,
                 run_seed: int = 0, maps: str = "batched") -> None:
        self.engine = BatchedScoutCoverage(n_envs, config=env_cfg, maps=maps)
        n = self.engine.num_fields
        self.slot_seeds = SlotSeeds(split, run_seed, n)
        self.split = self.slot_seeds.split
        self._actions: np.ndarray | None = None
        self.render_mode = None
        super().__init__(n, spaces.Box(-1.0, 1.0, (self.engine.obs_size,), dtype=np.float32),
                         spaces.Box(-1.0, 1.0, (2,), dtype=np.float32))

    @property
    def last_seed(self) -> list[int | None]:
        """Each slot's current episode seed."""
        return self.slot_seeds.last

    def _info(self, infos: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        return {k: v[i].item() for k, v in infos.items()}

    def reset(self) -> np.ndarray:
        for i, s in enumerate(self._seeds):
            if s is not None:  # SplitSeeds.reset(seed=s): re-key the stream, restart it
                self.slot_seeds.rekey(i, s)
        slots = list(range(self.num_envs))
        self.engine.reset_fields(np.arange(self.num_envs), self.slot_seeds.next(slots))
        infos = self.engine.infos()
        self.reset_infos = [self._info(infos, i) for i in slots]
        self._reset_seeds()
        self._reset_options()
        return self.engine.observations.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async(actions)")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, infos = self.engine.step(actions)
        dones = terminated | truncated
        out = [self._info(infos, i) for i in range(self.num_envs)]
        for i in range(self.num_envs):
            out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        ended = np.flatnonzero(dones).tolist()
        if ended:
            for i in ended:
                out[i]["terminal_observation"] = obs[i].copy()
            self.engine.reset_fields(np.asarray(ended), self.slot_seeds.next(ended))
            infos = self.engine.infos()
            for i in ended:
                self.reset_infos[i] = self._info(infos, i)
        return (self.engine.observations.copy(), rewards.astype(np.float32), dones.copy(),
                out)

    def close(self) -> None:
        pass

    def _slots(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [int(indices)] if isinstance(indices, (int, np.integer)) else list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """``last_seed`` per slot, ``render_mode`` (None) and ``split``; the slots are
        fields of one engine, not env objects, so other names raise AttributeError."""
        slots = self._slots(indices)
        if attr_name == "last_seed":
            return [self.last_seed[i] for i in slots]
        if attr_name in ("render_mode", "split"):
            return [getattr(self, attr_name)] * len(slots)
        raise AttributeError(f"BatchedCoverageVecEnv has no per-env attribute {attr_name!r} "
                             f"(its slots are fields of one batched engine; "
                             f"env.vectorization: subprocess has env objects)")

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"BatchedCoverageVecEnv cannot set {attr_name!r} per env (its "
                             f"slots are fields of one batched engine)")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        raise AttributeError(f"BatchedCoverageVecEnv has no per-env method {method_name!r} "
                             f"(its slots are fields of one batched engine)")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._slots(indices))

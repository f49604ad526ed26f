"""Other clients of the environment: the shared observation layout, SuperSuit, TorchRL and
RLlib.

The per-role layout (the default) is compared with an episode recorded before the shared
layout existed (``tests/fixtures/per_role_episode.npz``; re-record it with
``python tests/test_clients.py --record`` only when the observations change on purpose).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from lsrc_env import scout_rover_v0

FIXTURES = Path(__file__).parent / "fixtures"
REFERENCE_EPISODE = FIXTURES / "per_role_episode.npz"
#: The recorded episode: Ames LHS-1 (one crawling scout, two RHex rovers), 5 × 5 windows,
#: seed 3, 60 steps of uniform random actions from ``default_rng(0)``; rover_1 is
#: immobilised at step 20.
REFERENCE_ENV = dict(config="ames_lhs1", n_rovers=2,
                     overrides={"observation": {"window_cells": 5}})


def record_episode(env, seed: int = 3, steps: int = 60) -> dict[str, np.ndarray]:
    """Every agent's observations (T_a + 1, n_a) and rewards (T_a,), and the final state,
    of ``steps`` steps of seeded uniform random actions."""
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=seed)
    observations = {a: [o] for a, o in obs.items()}
    rewards: dict[str, list[float]] = {a: [] for a in obs}
    for _ in range(steps):
        if not env.agents:
            break
        obs, rew, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        for a in obs:
            observations[a].append(obs[a])
            rewards[a].append(rew[a])
    return {**{f"obs/{a}": np.array(v) for a, v in observations.items()},
            **{f"reward/{a}": np.array(v) for a, v in rewards.items()},
            "state": env.state()}


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    from lsrc_env.fileio import atomic_write

    episode = record_episode(scout_rover_v0.parallel_env(**REFERENCE_ENV))
    atomic_write(REFERENCE_EPISODE, lambda fh: np.savez_compressed(fh, **episode))
    print(f"wrote {REFERENCE_EPISODE}: {sorted(episode)}")

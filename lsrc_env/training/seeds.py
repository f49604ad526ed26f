"""Episode seeds split into disjoint training, validation and test sets.

Every episode seed is a 63-bit integer whose two top bits name its split (train 0,
validation 1, test 2), so seeds of different splits can never be equal; the low 61 bits
come from a ``numpy.random.SeedSequence`` branch keyed by ``(split, run_seed, stream,
episode)``. Training envs draw their episodes from the train split only
(:class:`SplitSeeds`), the evaluation callback from the validation split, and
``lsrc evaluate`` from the test split: the held-out fields are never seen in training.

A seed is what ``ScoutCoverageEnv.reset(seed=...)`` takes; :func:`core_seed` maps it to the
seed of the underlying :class:`~lsrc_env.env.core.ScoutRoverCore` exactly as the view does,
so a PettingZoo episode can be put on the same field.
"""

from __future__ import annotations

from enum import IntEnum

import gymnasium as gym
import numpy as np

__all__ = ["SlotSeeds", "Split", "SplitSeeds", "core_seed", "episode_seed", "episode_seeds",
           "split_of"]

_ROOT_ENTROPY = 0x15C5C0_0715  # fixed: the splits are the same on every machine
_LOW_BITS = 61
_LOW_MASK = (1 << _LOW_BITS) - 1


class Split(IntEnum):
    """Which set an episode seed belongs to (its two top bits)."""

    TRAIN = 0
    VALIDATION = 1
    TEST = 2


def _check_index(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


def episode_seed(split: Split | int, run_seed: int, stream: int, episode: int) -> int:
    """The seed of one episode.

    Args:
        split: :class:`Split` (or its value 0, 1, 2).
        run_seed: the training run's seed (>= 0); other runs get other fields.
        stream: which environment copy (vector-env index), >= 0.
        episode: episode number within the stream, >= 0.

    Returns:
        An int in [0, 2**63) with ``split_of(seed) == split``.
    """
    split = Split(split)
    key = tuple(_check_index(n, v) for n, v in
                (("run_seed", run_seed), ("stream", stream), ("episode", episode)))
    ss = np.random.SeedSequence(_ROOT_ENTROPY, spawn_key=(int(split), *key))
    low = int(ss.generate_state(1, np.uint64)[0]) & _LOW_MASK
    return (int(split) << _LOW_BITS) | low


def episode_seeds(split: Split | int, n: int, run_seed: int = 0, stream: int = 0) -> list[int]:
    """The first ``n`` episode seeds of one stream of ``split``."""
    return [episode_seed(split, run_seed, stream, k) for k in range(_check_index("n", n))]


def split_of(seed: int) -> Split:
    """The split an episode seed belongs to.

    Raises:
        ValueError: ``seed`` is not an int in [0, 2**63) with a valid split tag.
    """
    seed = _check_index("seed", seed)
    if seed >> 63:
        raise ValueError(f"seed must be < 2**63, got {seed}")
    tag = seed >> _LOW_BITS
    if tag not in set(Split):
        raise ValueError(f"seed {seed} has split tag {tag}; allowed tags: 0 (train), "
                         "1 (validation), 2 (test)")
    return Split(tag)


def core_seed(seed: int) -> int:
    """The core seed ``ScoutCoverageEnv.reset(seed=seed)`` draws (gymnasium seeds its
    ``np_random`` as ``default_rng(seed)``, then the view draws one integer below 2**63)."""
    return int(np.random.default_rng(_check_index("seed", seed)).integers(2**63))


class SlotSeeds:
    """The episode seeds of ``n`` slots of one batch of fields: slot ``i`` draws stream ``i``
    of ``split``, the seeds :class:`SplitSeeds` gives env ``i`` of a vector env, until
    :meth:`rekey` restarts it at another run seed.

    Attributes:
        split: the split drawn from.
        last: (n,) each slot's current episode seed (None before its first episode).
    """

    def __init__(self, split: Split | int, run_seed: int, n: int) -> None:
        self.split = Split(split)
        self._run = [_check_index("run_seed", run_seed)] * n
        self._episode = [0] * n
        self.last: list[int | None] = [None] * n

    def rekey(self, i: int, seed: int) -> None:
        """Slot ``i``'s stream from run seed ``seed``, restarted (``SplitSeeds.reset(seed=)``)."""
        self._run[i], self._episode[i] = _check_index("seed", seed), 0

    def next(self, slots) -> list[int | None]:
        """The next episode seed of each slot in ``slots``, as a per-slot list (None for the
        others: what the engines' ``reset_fields`` take)."""
        seeds: list[int | None] = [None] * len(self.last)
        for i in slots:
            seeds[i] = self.last[i] = episode_seed(self.split, self._run[i], i,
                                                   self._episode[i])
            self._episode[i] += 1
        return seeds


class SplitSeeds(gym.Wrapper):
    """Every reset draws the next episode seed of one stream of ``split``.

    An explicit ``reset(seed=s)`` (as SB3 passes after ``VecEnv.seed``) re-keys the stream
    to run seed ``s`` and restarts it; it is never passed through as a raw seed, so the
    wrapped env only ever sees seeds of ``split``.

    Args:
        env: a Gymnasium env taking ``reset(seed=...)``.
        split: the split to draw from.
        run_seed: the run seed keying the stream until an explicit reset seed replaces it.
        stream: the stream (vector-env index).

    Attributes:
        last_seed: the seed of the current episode (None before the first reset).
    """

    def __init__(self, env: gym.Env, split: Split | int, run_seed: int = 0,
                 stream: int = 0) -> None:
        super().__init__(env)
        self.split = Split(split)
        self.run_seed = _check_index("run_seed", run_seed)
        self.stream = _check_index("stream", stream)
        self.episode = 0
        self.last_seed: int | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.run_seed, self.episode = _check_index("seed", seed), 0
        self.last_seed = episode_seed(self.split, self.run_seed, self.stream, self.episode)
        self.episode += 1
        return self.env.reset(seed=self.last_seed, options=options)

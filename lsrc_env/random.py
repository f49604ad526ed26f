"""Counter-based random normals (Philox-4x32-10 and Box–Muller), compiled (numba).

Why not a ``numpy.random.Generator``: a generator is a stream, drawn in order, so the noise
of one footstep depends on how many numbers were drawn before it, and N fields stepped as
one batch cannot draw their noise in one call without making each field's numbers depend on
the batch. A counter-based generator has no stream: a number is a pure function of a *key*
and a *counter*, so any set of numbers is drawn in any order, in one call, and is the same
whatever else is drawn with it.

**Philox-4x32-10** (Salmon, Moraes, Dror & Shaw, "Parallel random numbers: as easy as 1, 2,
3", SC'11; the Random123 library's ``philox4x32`` with 10 rounds, the variant that passes
TestU01's BigCrush with a safety margin): a 128-bit counter ``(c0, c1, c2, c3)`` and a 64-bit
key ``(k0, k1)`` give four 32-bit words. Ten rounds of two 32 × 32 → 64-bit multiplications
and XORs with a Weyl-sequence key schedule; only integer arithmetic, so the words are the same
on every machine. ``tests/test_random.py`` checks the Random123 known-answer vectors.

**Box–Muller** turns the four words into two independent standard normals: two 53-bit
uniforms ``u = ((a >> 5)·2²⁶ + (b >> 6) + ½) / 2⁵³`` in the open interval (0, 1) (never 0, so
the logarithm is finite), then ``r = √(−2 ln u₁)`` and ``(r cos 2πu₂, r sin 2πu₂)``. Chosen
over an inverse CDF: it is exact in distribution (an inverse CDF needs a rational
approximation of Φ⁻¹), costs one ``log``, one ``sqrt`` and a ``cos``/``sin`` pair per two
normals, and needs no table. Its largest value is √(−2 ln 2⁻⁵⁴) ≈ 8.7σ, far beyond what
any sensor noise here reaches. ``log``, ``cos`` and ``sin`` are the C library's (numba calls
them; no fast-math), the same floats in every call on a machine.

**Counters.** Normal ``j`` of a stream is component ``j % 2`` of the Box–Muller pair of
counter ``(j // 2, index, stream, lane)``: ``index`` is the footstep index (a scout's
footsteps so far), ``stream`` one of the ``STREAM_*`` ids below and ``lane`` the scout of a
team (0 for a single scout). **Keys**: one 64-bit key per episode, from the episode's
``numpy.random.SeedSequence`` (:func:`episode_key`). The sensing of a footstep then depends
only on (key, scout, footstep index, ground): not on the batch it is stepped in, nor on how
many numbers other footsteps drew.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["STREAM_LOCALISATION", "STREAM_NUGGET", "STREAM_PACKING", "STREAM_TRACE",
           "episode_key", "fill_normals", "normal_at", "normal_pair", "normals", "philox4x32",
           "split_key"]

#: Stream ids (the third counter word): the press's packing factor (one normal per
#: footstep), the trace's sensor noise (2T + 1 per footstep: force, depth, ground plane),
#: the field's nugget under the toe (one per footstep) and the footstep localisation error
#: (two per footstep: x, y).
STREAM_PACKING = 0
STREAM_TRACE = 1
STREAM_NUGGET = 2
STREAM_LOCALISATION = 3

_KW = dict(cache=True, error_model="numpy")
_MASK32 = np.uint64(0xFFFFFFFF)
_M0 = np.uint64(0xD2511F53)
_M1 = np.uint64(0xCD9E8D57)
_W0 = np.uint64(0x9E3779B9)
_W1 = np.uint64(0xBB67AE85)
_S32 = np.uint64(32)
_S5 = np.uint64(5)
_S6 = np.uint64(6)
_TWO_PI = 2.0 * math.pi


@numba.njit(inline="always", **_KW)
def philox4x32(c0: np.uint64, c1: np.uint64, c2: np.uint64, c3: np.uint64, k0: np.uint64,
               k1: np.uint64) -> tuple[np.uint64, np.uint64, np.uint64, np.uint64]:
    """Philox-4x32-10 of the counter ``(c0, c1, c2, c3)`` under the key ``(k0, k1)``: four
    32-bit words (each argument and result a uint64 holding 32 bits)."""
    for _ in range(10):
        p0 = _M0 * c0
        p1 = _M1 * c2
        hi0, lo0 = p0 >> _S32, p0 & _MASK32
        hi1, lo1 = p1 >> _S32, p1 & _MASK32
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
        k0 = (k0 + _W0) & _MASK32
        k1 = (k1 + _W1) & _MASK32
    return c0, c1, c2, c3


@numba.njit(inline="always", **_KW)
def _uniform(a: np.uint64, b: np.uint64) -> float:
    """A 53-bit uniform in the open interval (0, 1) from two 32-bit words."""
    return (float(a >> _S5) * 67108864.0 + float(b >> _S6) + 0.5) / 9007199254740992.0


@numba.njit(inline="always", **_KW)
def _pair(k0: np.uint64, k1: np.uint64, pair: int, index: int, stream: int, lane: int
          ) -> tuple[float, float]:
    """The two Box–Muller normals of counter ``(pair, index, stream, lane)``."""
    w0, w1, w2, w3 = philox4x32(np.uint64(pair) & _MASK32, np.uint64(index) & _MASK32,
                                np.uint64(stream) & _MASK32, np.uint64(lane) & _MASK32, k0, k1)
    r = math.sqrt(-2.0 * math.log(_uniform(w0, w1)))
    theta = _TWO_PI * _uniform(w2, w3)
    return r * math.cos(theta), r * math.sin(theta)


@numba.njit(**_KW)
def normal_pair(k0: np.uint64, k1: np.uint64, index: int, stream: int, lane: int
                ) -> tuple[float, float]:
    """Normals 0 and 1 of a stream (:func:`normal_at` ``j = 0, 1``) from one Philox call."""
    return _pair(k0, k1, 0, index, stream, lane)


@numba.njit(**_KW)
def normal_at(k0: np.uint64, k1: np.uint64, index: int, stream: int, lane: int, j: int
              ) -> float:
    """Standard normal ``j`` of stream ``stream`` at footstep ``index`` of scout ``lane``
    (module docstring) under the key ``(k0, k1)`` (:func:`split_key`)."""
    z0, z1 = _pair(k0, k1, j >> 1, index, stream, lane)
    return z0 if (j & 1) == 0 else z1


@numba.njit(**_KW)
def fill_normals(out: np.ndarray, k0: np.uint64, k1: np.uint64, index: int, stream: int,
                 lane: int) -> None:
    """``out[j]`` = :func:`normal_at` ``(k0, k1, index, stream, lane, j)`` for every j of the
    (n,) float64 ``out`` (one Philox call per two normals)."""
    n = out.size
    for p in range((n + 1) >> 1):
        z0, z1 = _pair(k0, k1, p, index, stream, lane)
        out[2 * p] = z0
        if 2 * p + 1 < n:
            out[2 * p + 1] = z1


def split_key(key: int) -> tuple[np.uint64, np.uint64]:
    """A 64-bit key as Philox's two 32-bit key words ``(k0, k1)`` (low, high)."""
    key = int(key)
    if not 0 <= key < 2**64:
        raise ValueError(f"a key must be an int in [0, 2**64), got {key}")
    return np.uint64(key & 0xFFFFFFFF), np.uint64(key >> 32)


def episode_key(seed_sequence: np.random.SeedSequence) -> int:
    """The 64-bit key of an episode's counter-based streams, from its SeedSequence."""
    return int(seed_sequence.generate_state(1, np.uint64)[0])


@numba.njit(**_KW)
def _normals(k0: np.ndarray, k1: np.ndarray, index: np.ndarray, stream: int,
             lane: np.ndarray, out: np.ndarray) -> None:
    for i in range(out.shape[0]):
        fill_normals(out[i], k0[i], k1[i], index[i], stream, lane[i])


def normals(keys, index, stream: int, count: int, lane=0) -> np.ndarray:
    """Standard normals ``0 … count − 1`` of ``stream`` at footstep ``index[i]`` of scout
    ``lane[i]`` under ``keys[i]`` (64-bit ints): ``(*shape, count)`` for the broadcast shape
    of ``keys``, ``index`` and ``lane`` (``(count,)`` for three scalars)."""
    keys, index, lane = np.broadcast_arrays(np.asarray(keys, dtype=np.uint64),
                                            np.asarray(index, dtype=np.int64),
                                            np.asarray(lane, dtype=np.int64))
    if (index < 0).any() or (lane < 0).any() or not 0 <= int(stream) < 2**32:
        raise ValueError("index, stream and lane must be >= 0")
    k = keys.ravel()
    out = np.empty((k.size, int(count)))
    _normals(k & np.uint64(0xFFFFFFFF), k >> np.uint64(32), np.ascontiguousarray(
        index.ravel()), int(stream), np.ascontiguousarray(lane.ravel()), out)
    return out.reshape(*keys.shape, int(count))

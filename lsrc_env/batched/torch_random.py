"""Counter-based normals of :mod:`lsrc_env.random` as torch tensor operations (any device).

The same Philox-4x32-10 and Box–Muller as the numba functions, elementwise over tensors of
keys and counters, for the torch engine (:mod:`lsrc_env.batched.torch_engine`):

- :func:`philox4x32`: the four 32-bit words of each counter under each key, in int64
  tensors holding 32-bit values. A 32 × 32 → 64-bit product does not fit a signed int64,
  so each product ``a · M`` (M a round constant) is formed from ``a`` times M's two 16-bit
  halves (each below 2⁴⁸, exact in int64) and recombined: ``s = a·M_hi + (a·M_lo >> 16)``,
  ``hi = s >> 16``, ``lo = (s & 0xFFFF) << 16 | (a·M_lo & 0xFFFF)``. Only integer operations,
  so the words equal :func:`lsrc_env.random.philox4x32`'s bit for bit on every device
  (``tests/batched/test_torch_engine.py`` checks the Random123 known answers);
- :func:`uniforms`: the two 53-bit uniforms of a counter, exact (the integer-to-float
  conversions and the scaling by powers of two round nothing): bit for bit;
- :func:`normal_pair`, :func:`normals`: Box–Muller of those uniforms with torch's ``log``,
  ``cos`` and ``sin`` and a correctly rounded square root
  (:func:`~lsrc_env.batched.torch_math.sqrt_rn`). torch's ``log``, ``cos`` and ``sin`` are
  not the C library's (on the CPU build measured here, 2026-12-24, torch 2.13 with
  MKL/AVX2, about 0.1 % of their results on uniform arguments differ from glibc's in the
  last bit; CUDA's are libdevice's), so a normal equals :func:`lsrc_env.random.normal_at`'s
  to a few units in the last place (tested within 1e-14; over 90 % bit-equal), not always
  to the bit.
"""

from __future__ import annotations

import math

from lsrc_env.batched.torch_math import sqrt_rn

__all__ = ["normal_pair", "normals", "philox4x32", "uniforms"]

_MASK32 = 0xFFFFFFFF
_M0 = 0xD2511F53
_M1 = 0xCD9E8D57
_W0 = 0x9E3779B9
_W1 = 0xBB67AE85
_TWO_PI = 2.0 * math.pi


def _mulhilo(a, m: int):
    """``(hi, lo)`` 32-bit words of ``a · m`` for int64 ``a`` < 2³² and a constant ``m`` <
    2³², exact in int64 (module docstring)."""
    t = a * (m >> 16)
    u = a * (m & 0xFFFF)
    s = t + (u >> 16)
    return s >> 16, ((s & 0xFFFF) << 16) | (u & 0xFFFF)


def philox4x32(c0, c1, c2, c3, k0, k1):
    """Philox-4x32-10 of the counters ``(c0, c1, c2, c3)`` under the keys ``(k0, k1)``:
    int64 tensors (or ints) holding 32-bit words, broadcast together; returns four int64
    tensors of 32-bit words (:func:`lsrc_env.random.philox4x32` elementwise)."""
    for _ in range(10):
        hi0, lo0 = _mulhilo(c0, _M0)
        hi1, lo1 = _mulhilo(c2, _M1)
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
        k0 = (k0 + _W0) & _MASK32
        k1 = (k1 + _W1) & _MASK32
    return c0, c1, c2, c3


def uniforms(k0, k1, pair, index, stream: int, lane):
    """The two 53-bit uniforms in (0, 1) (float64) of counter ``(pair, index, stream,
    lane)`` under ``(k0, k1)`` (int64 tensors broadcast together; ``stream`` an int)."""
    import torch

    k0, k1, pair, index, lane = (torch.as_tensor(v, dtype=torch.int64) if not isinstance(
        v, torch.Tensor) else v for v in (k0, k1, pair, index, lane))
    w0, w1, w2, w3 = philox4x32(pair & _MASK32, index & _MASK32,
                                torch.full_like(index, int(stream) & _MASK32),
                                lane & _MASK32, k0, k1)
    scale = 1.0 / 9007199254740992.0  # 2⁻⁵³: multiplying is dividing, exactly
    u1 = ((w0 >> 5).to(torch.float64) * 67108864.0 + (w1 >> 6).to(torch.float64) + 0.5) * scale
    u2 = ((w2 >> 5).to(torch.float64) * 67108864.0 + (w3 >> 6).to(torch.float64) + 0.5) * scale
    return u1, u2


def normal_pair(k0, k1, index, stream: int, lane, pair=0):
    """Normals ``2·pair`` and ``2·pair + 1`` of ``stream`` at footstep ``index`` of scout
    ``lane`` under ``(k0, k1)`` (:func:`lsrc_env.random.normal_pair` for ``pair = 0``),
    float64 tensors of the broadcast shape."""
    import torch

    if not isinstance(index, torch.Tensor):
        index = torch.as_tensor(index, dtype=torch.int64)
    pair = torch.as_tensor(pair, dtype=torch.int64, device=index.device)
    pair, index = torch.broadcast_tensors(pair, index)
    u1, u2 = uniforms(k0, k1, pair, index, stream, lane)
    r = sqrt_rn(-2.0 * torch.log(u1))
    theta = _TWO_PI * u2
    return r * torch.cos(theta), r * torch.sin(theta)


def normals(keys, index, stream: int, count: int, lane=0, device=None):
    """Standard normals ``0 … count − 1`` of ``stream`` at footstep ``index[i]`` of scout
    ``lane[i]`` under ``keys[i]`` (64-bit ints), as :func:`lsrc_env.random.normals`:
    a float64 tensor ``(*shape, count)`` on ``device``."""
    import numpy as np
    import torch

    keys, index, lane = np.broadcast_arrays(np.asarray(keys, dtype=np.uint64),
                                            np.asarray(index, dtype=np.int64),
                                            np.asarray(lane, dtype=np.int64))
    if (index < 0).any() or (lane < 0).any() or not 0 <= int(stream) < 2**32:
        raise ValueError("index, stream and lane must be >= 0")

    def t(a):
        return torch.as_tensor(np.ascontiguousarray(a).astype(np.int64), device=device)

    k0 = t(keys & np.uint64(_MASK32))[..., None]
    k1 = t(keys >> np.uint64(32))[..., None]
    pairs = torch.arange((int(count) + 1) // 2, device=device)
    z0, z1 = normal_pair(k0, k1, t(index)[..., None], stream, t(lane)[..., None], pairs)
    out = torch.stack([z0, z1], dim=-1).reshape(*keys.shape, -1)
    return out[..., :int(count)]

"""Correctly rounded ``sqrt`` and the C library's ``hypot`` as torch tensor operations.

torch's own ``sqrt`` and ``hypot`` on the CPU are vectorised approximations that differ in
the last bit from the correctly rounded square root and from glibc's ``hypot`` (measured
2026-12-24, torch 2.13 CPU with MKL/AVX2: 1.4 % of ``sqrt`` and 0.6 % of ``hypot`` results
of random inputs). The walk compares distances with footstep lengths, so a last-bit
difference in a norm can move a footstep by one step (a different episode), and the torch
engine (:mod:`lsrc_env.batched.torch_engine`) takes its norms from here:

- :func:`sqrt_rn`: torch's square root corrected to the nearest double: of it and its two
  neighbours the one whose square is closest to the argument (squares exact by Dekker's
  product, residuals exact by Sterbenz's lemma);
- :func:`hypot`: glibc's (2.35+) ``__hypot`` for finite arguments without FMA: the larger
  and smaller magnitude, ``ax + ay`` when ``ay <= ax·2⁻⁵⁴``, otherwise the square root of
  ``ax² + ay²`` refined by one correction step; numba's ``np.hypot`` (the numpy engine's) is
  the same function (equal on 3·10⁶ random pairs at three scales, tested). Not covered: the
  rescaling of glibc for ``ax > 2⁵¹¹`` or ``0 < ay < 2⁻⁵¹¹`` (never met by positions in
  metres).

Only IEEE basic operations (+, −, ×, ÷, comparisons, ``nextafter``), each correctly rounded
on every device, besides torch's ``sqrt`` that is corrected: the results are the same on a
GPU.
"""

from __future__ import annotations

__all__ = ["hypot", "sqrt_rn"]

_SPLIT = 134217729.0  # 2²⁷ + 1, Veltkamp's splitting constant for float64
_EPS = 2.0**-54


def _square_error(c, s):
    """``|s − c²|`` with ``c²`` exact (Dekker's product; ``s − p`` exact near ``p``)."""
    p = c * c
    t = _SPLIT * c
    hi = t - (t - c)
    lo = c - hi
    e = ((hi * hi - p) + 2.0 * hi * lo) + lo * lo
    return ((s - p) - e).abs()


def sqrt_rn(s):
    """Correctly rounded square root of a float64 tensor ``s`` >= 0 (module docstring)."""
    import torch

    r = torch.sqrt(s)
    up = torch.nextafter(r, torch.full_like(r, float("inf")))
    down = torch.nextafter(r, torch.zeros_like(r))
    e_up, e_r, e_down = _square_error(up, s), _square_error(r, s), _square_error(down, s)
    out = torch.where(e_up < e_r, up, r)
    return torch.where((e_down < e_r) & (e_down < e_up), down, out)


def hypot(x, y):
    """√(x² + y²) of float64 tensors as glibc's ``hypot`` rounds it (module docstring)."""
    import torch

    x, y = x.abs(), y.abs()
    ax, ay = torch.maximum(x, y), torch.minimum(x, y)
    h = sqrt_rn(ax * ax + ay * ay)
    near = h <= 2.0 * ay
    d1 = h - ay
    d2 = h - ax
    t1 = torch.where(near, ax * (2.0 * d1 - ax), 2.0 * d2 * (ax - 2.0 * ay))
    t2 = torch.where(near, (d1 - 2.0 * (ax - ay)) * d1, (4.0 * d2 - ay) * ay + d2 * d2)
    h = h - (t1 + t2) / (2.0 * h)
    return torch.where(ay <= ax * _EPS, ax + ay, h)

"""Confidence intervals shared by the planner benchmark and the scout evaluation.

- :func:`wilson_interval`: a binomial rate (success rates); stays in [0, 1] and does not
  collapse at 0/n or n/n.
- :func:`t_interval`: Student-t interval of a mean over episodes or seeds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from scipy import stats

__all__ = ["t_interval", "wilson_interval"]


def _check_confidence(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return 0.5 + 0.5 * confidence


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate.

    Args:
        successes: k, 0 <= k <= n.
        n: trials, >= 0.
        confidence: coverage, in (0, 1).

    Returns:
        ``(lo, hi)`` within [0, 1]; ``(nan, nan)`` for n = 0.

    Raises:
        ValueError: k or n out of range.
    """
    if not (isinstance(n, int | np.integer) and isinstance(successes, int | np.integer)
            and 0 <= successes <= n):
        raise ValueError(f"need integers 0 <= successes <= n, got successes={successes!r}, "
                         f"n={n!r}")
    z = stats.norm.ppf(_check_confidence(confidence))
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # At 0/n and n/n the outer end is exactly 0 or 1 (rounding would put it beside p).
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return float(lo), float(hi)


def t_interval(values: Iterable[float], confidence: float = 0.95
               ) -> tuple[float, float, float, int]:
    """Student-t interval of a mean over the finite values (NaNs are skipped).

    Returns:
        ``(mean, lo, hi, n)``; mean NaN for n = 0, lo = hi = NaN for n < 2.
    """
    q = _check_confidence(confidence)
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(x.mean())
    if n < 2:
        return mean, math.nan, math.nan, n
    half = float(stats.t.ppf(q, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half, n
